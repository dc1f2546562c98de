r"""Monte Carlo robustness of a fixed nominal controller under parameter uncertainty.

Modules, by responsibility:

* :mod:`.problem` -- the run settings (``[montecarlo]``) and the problem (nominal model, fixed controller);
* :mod:`.evaluate` -- the one evaluator: N samples through the array-valued model, trim, linearization,
  closed-loop poles and exact step metrics, and the nonlinear runs (N = 1 is one sample);
* :mod:`.nonlinear` -- the settings and columns of the closed-loop nonlinear runs (``--nonlinear``);
* :mod:`.runner` -- chunked execution in process or on dask.distributed, resume, progress, sizing;
* :mod:`.chunks` -- the chunk files: stamped, checked before reuse, replaced only after a run succeeded;
* :mod:`.summary` -- summary.json (Wilson intervals, percentiles, worst samples, invalid counts) and the
  Parquet/CSV table.

The uncertainty description and the samplers are :mod:`supercav.uncertainty`; the configuration
sections are read by :mod:`supercav.io.config`; the figures are :mod:`supercav.io.plotting_montecarlo`.

Examples
--------
>>> from supercav.io.config import loads_config, dumps_config
>>> from supercav.jobs.spec import Config
>>> from supercav.jobs.montecarlo import nominal_controller, problem_from_config
>>> from supercav.vehicle import preset
>>> from supercav.montecarlo import run_montecarlo, Progress
>>> text = dumps_config(Config(*preset("dk2003")))
>>> text += '[uncertainty."operating_point.speed"]\ndistribution = "normal"\nrel_std = 0.05\n'
>>> cfg = loads_config(text)
>>> prob = problem_from_config(cfg, nominal_controller(cfg))
>>> res = run_montecarlo(prob, 20, seed=1, progress=Progress(20, enabled=False))
>>> len(res.columns["index"])
20
"""

from supercav._lazy import lazy_names

#: The public names and the module of each, imported on first use: the configuration reader needs
#: :class:`MonteCarloSettings` only, not the evaluator.
_LAZY = {
    **dict.fromkeys(("evaluate_chunk", "evaluate_sample", "evaluate_values", "make_problem"),
                    "supercav.montecarlo.evaluate"),
    **dict.fromkeys(("MonteCarloProblem", "MonteCarloSettings", "record_columns"), "supercav.montecarlo.problem"),
    **dict.fromkeys(("Progress", "RunResult", "run_montecarlo"), "supercav.montecarlo.runner"),
    **dict.fromkeys(("summarize", "wilson_interval"), "supercav.montecarlo.summary"),
}

__all__ = ["MonteCarloSettings", "MonteCarloProblem", "make_problem", "evaluate_chunk", "evaluate_values",
           "evaluate_sample", "record_columns", "Progress", "RunResult", "run_montecarlo", "summarize",
           "wilson_interval"]

__getattr__, __dir__ = lazy_names("supercav.montecarlo", _LAZY, globals())

"""The jobs as functions: typed specs in (:mod:`.spec`), typed results out; no TOML, no printing.

- :func:`~supercav.jobs.analyze.run_analysis`: ``supercav analyze``, trim, linearize, the configured controller, steps;
- :func:`~supercav.jobs.reproduce.run_reproduction`: ``supercav reproduce``, the paper end to end;
- :func:`~supercav.jobs.identify.run_identification`: ``supercav identify``, unprinted parameters from A, B;
- :func:`~supercav.jobs.simulate.run_simulation`: ``supercav simulate``, the nonlinear closed loop, checked;
- :func:`~supercav.jobs.schedule.run_schedule`: ``supercav schedule``, a gain schedule over a grid;
- :func:`~supercav.jobs.montecarlo.run_montecarlo_study`: ``supercav montecarlo``, robustness under
  uncertainty.

Each is imported from its module (``from supercav.jobs.simulate import run_simulation``) or from here, on first
use (``supercav.jobs.run_simulation``); each is named ``run_<what it runs>``, never after its module.
"""

from supercav._lazy import lazy_names

_LAZY = {
    "run_analysis": "supercav.jobs.analyze",
    "run_reproduction": "supercav.jobs.reproduce",
    "run_identification": "supercav.jobs.identify",
    "run_simulation": "supercav.jobs.simulate",
    "run_schedule": "supercav.jobs.schedule",
    "run_montecarlo_study": "supercav.jobs.montecarlo",
}

__all__ = list(_LAZY)

__getattr__, __dir__ = lazy_names("supercav.jobs", _LAZY, globals())

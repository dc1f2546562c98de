"""``supercav montecarlo`` as a job: a configuration in, the Monte Carlo problem out (run by
:func:`supercav.montecarlo.runner.run_montecarlo`).

The controller is designed once on the nominal model: the configuration's design
(``[simulation] controller``, ``[design]``), ``"place"`` or ``"lqr"``, or read from a gain or gain
schedule file (``--controller FILE``).
"""

from __future__ import annotations

import dataclasses

from supercav._validate import brief
from supercav.control.design import Controller, controller_from_data, design_controller
from supercav.eom import PitchModel
from supercav.jobs.spec import Config
from supercav.linearization import linearize
from supercav.montecarlo.evaluate import make_problem
from supercav.montecarlo.problem import MonteCarloProblem, MonteCarloSettings
from supercav.montecarlo.runner import RunResult, run_montecarlo
from supercav.trimming import trim

__all__ = ["nominal_controller", "problem_from_config", "run_montecarlo_study"]


def nominal_controller(cfg: Config, choice: str | None = None, *, schedule=None, file_data: dict | None = None,
                       source: str = "controller file") -> Controller:
    """The fixed controller of a Monte Carlo run, designed on the nominal model of ``cfg``.

    Parameters
    ----------
    cfg : Config
    choice : {"place", "lqr"} or None
        None: the configuration's design (``[simulation] controller``; ``"schedule"`` needs ``schedule``).
    schedule : GainSchedule, optional
        The configuration's gain schedule, read (:func:`supercav.io.config.load_schedule`).
    file_data : dict, optional
        The content of a gain or gain schedule file (``--controller FILE``), in place of a design.
    """
    lm = linearize(trim(PitchModel(cfg.vehicle.without_cavity_memory(), cfg.op)))
    if file_data is not None:
        return controller_from_data(file_data, lm, source)
    spec = cfg.design
    if choice is not None:
        if choice not in ("place", "lqr"):
            raise ValueError(f"--controller must be 'place', 'lqr' or a gain file, got {brief(choice)}")
        spec = dataclasses.replace(spec, controller=choice)
    return design_controller(lm, spec, schedule=schedule)  # [design] poles of the wrong count: its one-line error


def problem_from_config(cfg: Config, controller: Controller, *, nonlinear: bool = False) -> MonteCarloProblem:
    """The Monte Carlo problem of a configuration with an ``[uncertainty]`` section."""
    if cfg.uncertainty is None or not cfg.uncertainty.distributions:
        raise ValueError("no [uncertainty] section: nothing varies (see supercav.io.config_uncertainty)")
    return make_problem(cfg.vehicle, cfg.op, cfg.uncertainty, cfg.montecarlo or MonteCarloSettings(), controller,
                        actuators=cfg.actuators or (), nonlinear=nonlinear, initial=cfg.simulation.initial_offsets)




def run_montecarlo_study(cfg: Config, n: int, seed: int, *, controller: str | None = None, schedule=None,
                         nonlinear: bool = False, **run) -> tuple[MonteCarloProblem, RunResult]:
    """A Monte Carlo study of a configuration, from Python in one call: the nominal controller
    (:func:`nominal_controller`), the problem (:func:`problem_from_config`) and the run
    (:func:`supercav.montecarlo.runner.run_montecarlo`, whose keywords ``run`` takes: ``out``, ``resume``,
    ``workers``, ``chunk_size``, ``progress``, ...).

    Parameters
    ----------
    cfg : Config
        A configuration with an ``[uncertainty]`` section (:func:`supercav.io.config.load_config`).
    n, seed : int
        Samples and run seed.
    controller : {"place", "lqr"} or None
        None: the configuration's design.
    schedule : GainSchedule, optional
        The configuration's gain schedule, read (:func:`supercav.io.config.load_schedule`), for a design
        ``"schedule"``.
    nonlinear : bool
        Also a nonlinear closed-loop run per sample.

    Returns
    -------
    (MonteCarloProblem, RunResult)

    Examples
    --------
    >>> from supercav.io.config import dumps_config, loads_config
    >>> from supercav._progress import Progress
    >>> from supercav.vehicle import preset
    >>> text = dumps_config(Config(*preset("dk2003")))
    >>> cfg = loads_config(text + '[uncertainty."operating_point.speed"]\\ndistribution = "normal"\\nrel_std = 0.05\\n')
    >>> problem, res = run_montecarlo_study(cfg, 20, seed=1, progress=Progress(20, enabled=False))
    >>> len(res.columns["index"]), problem.controller.name
    (20, 'lqr')
    """
    problem = problem_from_config(cfg, nominal_controller(cfg, controller, schedule=schedule), nonlinear=nonlinear)
    return problem, run_montecarlo(problem, n, seed, **run)

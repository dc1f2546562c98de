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
from supercav.trimming import trim

__all__ = ["nominal_controller", "problem_from_config"]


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



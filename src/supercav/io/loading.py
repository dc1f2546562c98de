"""A configuration file read into what a job takes: the controller it asks for (with the command line's choice
merged in) and the Monte Carlo problem.

The command line and a Python user share these: ``supercav simulate --controller/--schedule`` and
``supercav montecarlo --controller`` are :func:`configured_design` and :func:`load_problem` with those
arguments.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

from supercav._validate import brief
from supercav.io.config import load_config, load_controller_data, load_schedule
from supercav.jobs.montecarlo import nominal_controller, problem_from_config

__all__ = ["configured_design", "load_problem"]


def configured_design(cfg, controller: str | None = None, schedule=None):
    """``(DesignSpec, GainSchedule or None)``: the configuration's design with a command-line choice merged in.

    Parameters
    ----------
    cfg : Config
    controller : str, optional
        A controller name (``"place"``, ``"lqr"``, ``"gain"``, ``"none"``, ``"schedule"``) in place of the
        configuration's ``[simulation] controller``.
    schedule : str or Path, optional
        A gain schedule file (sets the controller to ``"schedule"``).
    """
    design = cfg.design
    if schedule:
        design = dataclasses.replace(design, controller="schedule", schedule=str(schedule))
    if controller:
        if controller == "gain" and design.gain is None:
            raise ValueError("--controller gain needs [design] gain in the configuration")
        if controller == "schedule" and design.schedule is None:
            raise ValueError('--controller schedule needs a gain schedule file: --schedule FILE or [simulation] '
                             'schedule = "FILE" in the configuration')
        design = dataclasses.replace(design, controller=controller)
    return design, (load_schedule(design.schedule) if design.controller == "schedule" else None)


def load_problem(path, controller: str | None = None, nonlinear: bool = False):
    """``(config, problem)`` of a configuration file with an ``[uncertainty]`` section.

    ``controller``: ``"place"``, ``"lqr"``, the path of a gain or gain schedule file, or None (the
    configuration's design).
    """
    cfg = load_config(path)
    schedule = load_schedule(cfg.design.schedule) if cfg.design.controller == "schedule" else None
    if controller is not None and controller not in ("place", "lqr") and not Path(controller).exists() \
            and Path(controller).suffix.lower() not in (".toml", ".json"):
        raise ValueError(f"--controller must be 'place', 'lqr' or a controller file (.toml or .json), got "
                         f"{brief(controller)}: no such design and no such file")
    if controller is not None and controller not in ("place", "lqr"):
        ctrl = nominal_controller(cfg, file_data=load_controller_data(controller), source=str(controller))
    else:
        ctrl = nominal_controller(cfg, controller, schedule=schedule)
    return cfg, problem_from_config(cfg, ctrl, nonlinear=nonlinear)

"""The documented entry points exist where the README and the package docstrings say: the top-level names, the job
functions of ``supercav.jobs`` (each named ``run_<what it runs>``, none after its module), and a Monte Carlo study
from Python in one call, equal to the five-step path it replaces."""

from __future__ import annotations

import numpy as np

import supercav
import supercav.jobs


def test_the_top_level_names_are_the_objects_of_their_modules():
    from supercav.control.design import Controller, DesignSpec, design_controller
    from supercav.io.config import load_config
    from supercav.simulate.closedloop import Actuator, SimulationSpec, simulate_closed_loop
    from supercav.simulate.response import TimeResponse

    for obj in (Controller, DesignSpec, design_controller, load_config, Actuator, SimulationSpec,
                simulate_closed_loop, TimeResponse):
        assert getattr(supercav, obj.__name__) is obj
    assert set(supercav.__all__) <= set(dir(supercav))


def test_every_job_is_run_something_and_no_job_shadows_its_module():
    import importlib

    for name in supercav.jobs.__all__:
        assert name.startswith("run_"), name
        fn = getattr(supercav.jobs, name)
        assert callable(fn) and not isinstance(fn, type(importlib))  # a function, not a module
        module = importlib.import_module(fn.__module__)
        assert getattr(module, name) is fn and module.__name__.rpartition(".")[2] != name


def test_a_montecarlo_study_in_one_call_equals_the_five_step_path():
    from supercav._progress import Progress
    from supercav.io.config import dumps_config, loads_config
    from supercav.jobs.montecarlo import nominal_controller, problem_from_config
    from supercav.jobs.spec import Config
    from supercav.montecarlo.runner import run_montecarlo
    from supercav.vehicle import preset

    text = dumps_config(Config(*preset("dk2003")))
    text += '[uncertainty."operating_point.speed"]\ndistribution = "normal"\nrel_std = 0.05\n'
    cfg = loads_config(text)
    problem, res = supercav.jobs.run_montecarlo_study(cfg, 12, 3, progress=Progress(12, enabled=False))
    ref = run_montecarlo(problem_from_config(cfg, nominal_controller(cfg)), 12, 3, progress=Progress(12, enabled=False))
    assert problem.controller.name == "lqr" and set(res.columns) == set(ref.columns)
    for c in ref.columns:
        a, b = np.asarray(res.columns[c]), np.asarray(ref.columns[c])
        assert a.shape == b.shape and (np.array_equal(a, b, equal_nan=True) if a.dtype.kind == "f"
                                       else a.tolist() == b.tolist()), c

"""``supercav simulate``: trim -> linearize -> design -> nonlinear closed-loop run -> tail-slap analysis.

The controller is the configuration's design (:class:`supercav.control.design.DesignSpec`: robust
placement, LQR, a given gain, the open loop, or a gain schedule re-evaluated at the vehicle's current
speed); the run is the package's one closed-loop run (:func:`supercav.runs.run_closed_loop`) with the
actuators, sample-and-hold and noise of the configuration: its step rule (:func:`supercav.runs.choose_step`),
its half-step check (``check_step``: the outcome compared, :func:`supercav.runs.compare_runs`) and its check
against the range of its model (:func:`supercav.runs.check_run`: deflections beyond the force model, the hull
through the cavity wall without a planing force, planing beyond its formula); each finding is a sentence of
``SimJob.warnings`` and a :class:`SimulationWarning`.  No plotting here.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, replace

import numpy as np

from supercav.control.design import Controller, DesignSpec, design_controller
from supercav.control.schedule import GainSchedule
from supercav.eom import PitchModel
from supercav.jobs.spec import SimulationSettings
from supercav.linearization import LinearModel, linearize
from supercav.runs import RunCheck, StepCheck, StepChoice, initial_state, run_closed_loop
from supercav.simulate.closedloop import LimitCycleSearch, TimeResponse, find_limit_cycle
from supercav.trimming import TrimError, TrimPoint, trim

__all__ = ["SimJob", "VariantCheck", "SimulationWarning", "run_simulation", "variant_check", "CAVITATOR_VARIANTS"]

#: The benchmark cavitator's two readings (docs/benchmark.md): with the body-axis heave term -qSC w/V (V1,
#: ``"linear"``) and without it (V2, ``"linear-v2"``); each run is told what the other gives.
CAVITATOR_VARIANTS = {"linear": "linear-v2", "linear-v2": "linear"}


class SimulationWarning(RuntimeWarning):
    """A closed-loop run left the range of its model or of its integrator (``SimJob.warnings``)."""


@dataclass(frozen=True)
class VariantCheck:
    """The same vehicle and the same gain under the other reading of a reconstruction choice (linear only).

    Attributes
    ----------
    component : str
        The component whose reading differs (``"cavitator"``).
    reading, other : str
        The reading of the run and the other one (:data:`CAVITATOR_VARIANTS`).
    open_loop, closed_loop : ndarray or None
        Eigenvalues [rad/s] of ``A`` and of ``A - B K`` (the run's gain ``K``) linearized at the other
        reading's trim; None when it has no trim (``message`` says why).
    message : str
    """

    component: str
    reading: str
    other: str
    open_loop: np.ndarray | None
    closed_loop: np.ndarray | None
    message: str = ""

    @property
    def stable(self) -> bool | None:
        """Every closed-loop eigenvalue in the open left half-plane (None without a trim)."""
        return None if self.closed_loop is None else bool(np.all(self.closed_loop.real < 0))


def variant_check(vehicle, op, K) -> VariantCheck | None:
    """The linear open and closed loop (gain ``K`` over all states) under the other benchmark cavitator reading.

    None for a cavitator with no such variant.  The delay of ``cavity_memory`` is dropped, as for the design.
    """
    other = CAVITATOR_VARIANTS.get(vehicle.components.cavitator)
    if other is None:
        return None
    v = vehicle.without_cavity_memory()
    v = replace(v, components=replace(v.components, cavitator=other))
    try:
        lm = linearize(trim(PitchModel(v, op)))
    except TrimError as exc:
        return VariantCheck("cavitator", vehicle.components.cavitator, other, None, None, f"no trim: {exc}")
    if not (np.all(np.isfinite(lm.A)) and np.all(np.isfinite(lm.B))):
        return VariantCheck("cavitator", vehicle.components.cavitator, other, None, None,
                            "no finite linearization at its trim")
    return VariantCheck("cavitator", vehicle.components.cavitator, other, np.linalg.eigvals(lm.A),
                        np.linalg.eigvals(lm.A - lm.B @ np.asarray(K, dtype=float)))


@dataclass(frozen=True)
class SimJob:
    """Everything ``supercav simulate`` computes.

    ``step`` is the integration step and why; ``step_check`` the run repeated at half the step (with
    ``check_step``); ``check`` the run against the range of its model (:class:`RunCheck`); ``warnings``
    one sentence per finding (an unsafe given step, deflections beyond the force model, the hull through
    the cavity wall, planing beyond its formula, an outcome that changes at half the step), each also
    issued as a :class:`SimulationWarning`; ``variant`` the same gain under the other reading of the
    benchmark cavitator (:func:`variant_check`; None for the paper's cavitator).
    """

    trim: TrimPoint
    linear: LinearModel
    controller: Controller
    design_spec: DesignSpec
    settings: SimulationSettings
    actuators: tuple | None
    x0: np.ndarray
    result: TimeResponse
    limit_cycle: LimitCycleSearch
    step: StepChoice
    step_check: StepCheck | None = None
    check: RunCheck | None = None
    warnings: tuple = ()
    variant: VariantCheck | None = None


def run_simulation(vehicle, op, design: DesignSpec, settings: SimulationSettings, actuators=None, *,
                   schedule: GainSchedule | None = None, check_step: bool = False) -> SimJob:
    """Trim, linearize, design and simulate a vehicle.

    Parameters
    ----------
    vehicle, op : Vehicle, OperatingPoint
    design : DesignSpec
        The controller (``[design]`` and ``[simulation] controller``).
    settings : SimulationSettings
        The run: ``[simulation]``.
    actuators : tuple of Actuator, optional
        ``[actuators]``, one per input.
    schedule : GainSchedule, optional
        The gain schedule of ``design.controller = "schedule"``.
    check_step : bool
        Also run at half the step and compare the outcome (:class:`StepCheck`).

    Raises
    ------
    ValueError
        When the initial condition has the tail in contact with the cavity wall, or on any invalid setting.
    """
    model = PitchModel(vehicle, op)
    tp = trim(model)
    # a delay model has no finite-dimensional linearization: design on the same vehicle without memory
    lm = linearize(tp if model.delay is None else
                   replace(tp, model=replace(tp.model, vehicle=tp.model.vehicle.without_cavity_memory())))
    ctrl = design_controller(lm, design, schedule=schedule)
    if model.planing:
        x0 = initial_state(model.state_names, tp.x, settings.initial)
        if model.switching(x0) > 0:
            raise ValueError(
                f"the initial condition puts the tail in contact with the cavity wall (immersion "
                f"h' = {model.switching(x0):.3g}); start inside the clearance")
    run = run_closed_loop(tp.model, tp.x, tp.u, ctrl, settings.t_end, offsets=settings.initial, actuators=actuators,
                          dt=settings.dt, control_period=settings.control_period, noise_std=settings.noise_std,
                          seed=settings.seed, speed=op.speed, sigma=op.sigma, records=20000, check_step=check_step)
    res = run.result
    lc = find_limit_cycle(res, "w", planing_output="planing_force_N" if model.planing else None)
    for note in run.warnings:
        warnings.warn(note, SimulationWarning, stacklevel=2)
    return SimJob(tp, lm, ctrl, design, settings, actuators, run.x0, res, lc, run.step, run.step_check, run.check,
                  run.warnings, variant_check(vehicle, op, ctrl.K))

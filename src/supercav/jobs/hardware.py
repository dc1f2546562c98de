"""The paper's design on real hardware (``supercav reproduce``, section 8; docs/hardware.md).

The gain (37) on the nonlinear model of the paper preset: ideal, with actuators (position and rate limits,
a first-order lag), with a sampled controller, and both; the least control rate of a zero-order hold (exact
discretisation of the loop, without and with one sample of computation delay) and
the heave disturbance at which the deflection reaches its limit.  Each run is the package's one closed-loop
run (:func:`supercav.runs.run_closed_loop`, the gain as a :class:`supercav.control.design.Controller`): its
step rule (:func:`supercav.runs.choose_step`: the fastest pole of the loop closed around the full model, the
actuator lag, a tenth of the control period), repeated at half the step (:func:`supercav.runs.compare_runs`)
and checked against the range of its model (:func:`supercav.runs.check_run`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from supercav._validate import brief
from supercav.control.analysis import sampled_period_limit
from supercav.control.design import DesignSpec, design_controller
from supercav.eom import PitchModel
from supercav.linearization import linearize
from supercav.runs import RunCheck, StepCheck, divergence, run_closed_loop, run_outcome
from supercav.simulate.closedloop import Actuator
from supercav.simulate.response import TimeResponse
from supercav.trimming import trim

__all__ = ["HARDWARE_DEFAULTS", "HardwareCase", "HardwareStudy", "hardware_study"]


#: Defaults of the hardware check of the paper's design (``supercav reproduce``), see docs/hardware.md:
#: a fast electromechanical fin actuator (mechanical stops +-20 deg, 400 deg/s no-load rate, first-order
#: lag of 5 ms, i.e. about 30 Hz bandwidth) driven by a 1 kHz digital controller, and a heave
#: disturbance of 0.01 m/s (0.005 deg of angle of attack at 124 m/s), below the 0.03 m/s at which (37) saturates.
HARDWARE_DEFAULTS = {"deflection_limit_deg": 20.0, "rate_limit_deg": 400.0, "time_constant_s": 0.005,
                     "control_rate_hz": 1000.0, "disturbance_w": 0.01}


@dataclass(frozen=True)
class HardwareCase:
    """One run of the paper's gain on the nonlinear model, its step and its checks.

    Attributes
    ----------
    label : str
    control_period : float or None
        [s]; None: continuous control.
    actuators : tuple of Actuator or None
    result : TimeResponse
    dt : float
        Integration step [s].
    dt_reason : str
        The constraint that set it (:func:`supercav.runs.choose_step`).
    step_check : StepCheck
        The same run at half the step (:func:`supercav.runs.compare_runs`).
    run_check : RunCheck
        Peak deflections, the hull against the cavity wall (:func:`supercav.runs.check_run`).
    bounds : ndarray
        Divergence bounds per state [state units].
    grid : str
        The step grid in words (:meth:`supercav.runs.StepChoice.grid_text`).
    """

    label: str
    control_period: float | None
    actuators: tuple | None
    result: TimeResponse
    dt: float = float("nan")
    dt_reason: str = ""
    step_check: StepCheck | None = None
    run_check: RunCheck | None = None
    bounds: np.ndarray | None = None
    grid: str = ""

    @property
    def saturated(self) -> bool:
        return any(s.position_time > 0 or s.rate_time > 0 for s in self.result.saturation)

    def outcome(self, x_trim, names, disturbance: float) -> dict:
        """A short verdict and what was measured: for a run that completed, the peak and final heave and
        pitch-rate deviations; for one that diverged, when and which bound it passed (its peak is that
        bound, not a measurement).  A run that completed after leaving its model (a deflection beyond the
        force model, the hull through the cavity wall) is "left its model", whatever it did after."""
        r = self.result
        iw, iq = names.index("w"), names.index("q")
        dw = np.abs(r.x[:, iw] - x_trim[iw])
        dq = np.abs(r.x[:, iq] - x_trim[iq])
        last = r.t >= 0.75 * r.t[-1]
        div = divergence(r, self.bounds) if self.bounds is not None and r.stopped else None
        rc = self.run_check
        left = None if rc is None else rc.left_model_t
        verdict = run_outcome(r.stopped, left)
        if verdict == "completed":  # a completed run within its model: what its heave did
            verdict = ("settled" if np.max(dw[last]) < 0.1 * disturbance else
                       "departing" if np.max(dw[last]) > disturbance else "not settled")
        measured = not r.stopped
        return {"verdict": verdict, "message": r.message, "t_end_s": float(r.t[-1]),
                "divergence": None if div is None else {"t_s": div[0], "state": div[1] or None,
                                                        "bound": div[2] if math.isfinite(div[2]) else None},
                "peak_dw_m_s": float(dw.max()) if measured else None,
                "final_dw_m_s": float(dw[-1]) if measured else None,
                "peak_dq_rad_s": float(dq.max()) if measured else None,
                "peak_deflection_deg": None if rc is None else rc.peak_deflection_deg,
                "cavity_wall_crossing_t_s": None if rc is None else rc.wall_crossing_t,
                "left_model_t_s": left,
                "warnings": [] if rc is None else list(rc.warnings),
                "dt_s": self.dt, "dt_reason": self.dt_reason, "grid": self.grid,
                "step_check": None if self.step_check is None else {
                    "same_outcome": self.step_check.same_outcome, "message": self.step_check.message},
                "saturated": self.saturated,
                "saturation": {s.input_name: {"position_time_s": s.position_time, "rate_time_s": s.rate_time}
                               for s in r.saturation}}


@dataclass(frozen=True)
class HardwareStudy:
    """The paper's K (37) on the nonlinear model with real actuators and a sampled controller."""

    K: np.ndarray  # over all states of the model
    poles: np.ndarray  # linear closed loop of the model with K
    margins: list
    zoh_rate_hz: float  # least rate of a zero-order hold that keeps the linear loop stable (exact discretisation)
    zoh_delay_rate_hz: float  # the same with one sample of computation delay
    delay_margin_rate_hz: float  # 1 / (smallest delay margin): a scale, not a sampling requirement
    printed_plant_rates_hz: tuple | None  # (zoh, zoh with one sample delay) on the printed (33)-(34), if given
    bandwidth_rate_hz: float  # 20 x the fastest closed-loop pole frequency
    saturation_disturbance_w: float  # heave disturbance [m/s] at which |K x| first reaches the limit
    settings: dict
    cases: list
    x_trim: np.ndarray

    def outcomes(self) -> dict:
        """Case label -> :meth:`HardwareCase.outcome`."""
        return {c.label: c.outcome(self.x_trim, c.result.state_names, self.settings["disturbance_w"])
                for c in self.cases}


def hardware_study(model: PitchModel, K2: np.ndarray, *, deflection_limit_deg=None, rate_limit_deg=None,
                   time_constant_s=None, control_rate_hz=None, disturbance_w=None, t_end=0.04,
                   printed_plant=None) -> HardwareStudy:
    """Run a (w, q) gain on the nonlinear model: ideal, with actuators, sampled, and both.

    Parameters
    ----------
    model : PitchModel
        The vehicle (the paper preset).
    K2 : ndarray, shape (2, 2)
        Gain on ``(w, q)`` (the paper's (37)).
    deflection_limit_deg, rate_limit_deg, time_constant_s, control_rate_hz, disturbance_w
        Hardware settings; defaults :data:`HARDWARE_DEFAULTS`.
    t_end : float
        Simulated time [s] (the ideal closed loop settles in about 1 ms).
    printed_plant : (A, B) or None
        A printed (w, q) plant (the paper's (33)-(34)) on which the sampling limits are computed too.
    """
    hw = dict(HARDWARE_DEFAULTS)
    for key, val in (("deflection_limit_deg", deflection_limit_deg), ("rate_limit_deg", rate_limit_deg),
                     ("time_constant_s", time_constant_s), ("control_rate_hz", control_rate_hz),
                     ("disturbance_w", disturbance_w)):
        if val is not None:
            hw[key] = float(val)
    if not (hw["control_rate_hz"] > 0 and math.isfinite(hw["control_rate_hz"])):
        raise ValueError(f"control rate must be > 0 [Hz], got {brief(hw['control_rate_hz'])}")
    tp = trim(model)
    lm = linearize(tp)
    ctrl = design_controller(lm, DesignSpec(controller="gain", gain=tuple(map(tuple, np.asarray(K2, dtype=float))),
                                            feedback_states=("w", "q")))
    K = ctrl.K
    sub = lm.reduced(("w", "q"))
    poles = np.linalg.eigvals(sub.A - sub.B @ K2)
    margins = list(ctrl.margins)
    if not margins:   # the controller leaves them empty for an unstable loop
        raise ValueError(f"the gain on (w, q) leaves the linear loop unstable (poles {np.round(poles, 4).tolist()}): "
                         "no margins and no sampling limits")
    dmin = min(m.delay_margin_s for m in margins)

    def rates(A, B):  # least control rates [Hz]: zero-order hold, and with one sample of computation delay
        return tuple(1.0 / sampled_period_limit(A, B, K2, d) for d in (0, 1))

    zoh, zoh_delay = rates(sub.A, sub.B)
    printed = None if printed_plant is None else rates(*printed_plant)
    bandwidth = 20.0 * float(np.max(np.abs(poles))) / (2 * np.pi)
    lim = math.radians(hw["deflection_limit_deg"])
    gain_w = float(np.max(np.abs(K2[:, 0])))
    act = Actuator(deflection_limit=lim, rate_limit=math.radians(hw["rate_limit_deg"]),
                   time_constant=hw["time_constant_s"])
    div = model.bounds()
    T = 1.0 / hw["control_rate_hz"]
    cases = []
    for label, period, acts in (("ideal, continuous", None, None),
                                ("actuators, continuous", None, (act, act)),
                                (f"ideal, sampled at {hw['control_rate_hz']:g} Hz", T, None),
                                (f"actuators, sampled at {hw['control_rate_hz']:g} Hz", T, (act, act))):
        t_run = max(t_end, 20 * period) if period is not None else t_end
        run = run_closed_loop(tp.model, tp.x, tp.u, ctrl, t_run, offsets=(("w", hw["disturbance_w"]),),
                              actuators=acts, control_period=period, check_step=True, ideal_actuators=False)
        cases.append(HardwareCase(label, period, acts, run.result, run.step.dt, run.step.reason, run.step_check,
                                  run.check, div, run.step.grid_text(t_run)))
    return HardwareStudy(K, poles, margins, zoh, zoh_delay, 1.0 / dmin, printed, bandwidth, lim / gain_w, hw, cases,
                         tp.x.copy())

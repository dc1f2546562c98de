"""``supercav simulate``: trim -> linearize -> design -> nonlinear closed-loop run -> tail-slap analysis.

The controller is the configuration's design (:class:`supercav.control.design.DesignSpec`: robust
placement, LQR, a given gain, the open loop, or a gain schedule re-evaluated at the vehicle's current
speed); the run is :func:`supercav.simulate.closedloop.simulate_closed_loop` with the actuators,
sample-and-hold and noise of the configuration.  The integration step is chosen from the closed loop
when the configuration gives none (:func:`choose_step`) and checked against the stability interval of
RK4 when it does; ``check_step`` reruns at half the step and compares the outcome (completed or diverged,
the divergence time, the peak values).  Every run is checked against the range of its model
(:func:`supercav.jobs.runcheck.check_run`: deflections beyond the force model, the hull through the cavity
wall without a planing force, planing beyond its formula); each finding is a sentence of ``SimJob.warnings``
and a :class:`SimulationWarning`.  No plotting here.
"""

from __future__ import annotations

import dataclasses
import math
import warnings
from dataclasses import dataclass, replace

import numpy as np
from scipy.interpolate import PchipInterpolator

from supercav.control.design import Controller, DesignSpec, design_controller
from supercav.control.schedule import GainSchedule
from supercav.eom import PitchModel
from supercav.jobs.runcheck import RunCheck, check_run, divergence
from supercav.jobs.spec import SimulationSettings
from supercav.linearization import LinearModel, linearize
from supercav.simulate.closedloop import (DT_GROWTH, DT_MAX_FACTOR, HOLD_STEPS, RK4_STABILITY, LimitCycleSearch,
                                          SimulationSpec, TimeResponse, default_step, find_limit_cycle,
                                          simulate_closed_loop)
from supercav.trimming import TrimError, TrimPoint, trim

__all__ = ["SimJob", "StepChoice", "StepCheck", "VariantCheck", "SimulationWarning", "run_simulation", "choose_step",
           "contact_poles", "compare_runs", "variant_check", "PEAK_TOLERANCE", "CAVITATOR_VARIANTS"]

#: Immersion ``h'`` of the contact state whose linearization gives the contact dynamics (:func:`contact_poles`).
CONTACT_IMMERSION = 0.5
#: Relative change [-] of a peak value at half the step beyond which the step check calls the outcome
#: changed.  An outcome test, not an accuracy test: at the default step (``|lambda| dt = 0.25``) RK4 moves
#: the peaks by about 1e-5 relative (supercav.simulate.closedloop._grid); a step that decides the outcome
#: moves them by tens of percent.
PEAK_TOLERANCE = 0.01


#: The benchmark cavitator's two readings (docs/benchmark.md): with the body-axis heave term -qSC w/V (V1,
#: ``"linear"``) and without it (V2, ``"linear-v2"``); each run is told what the other gives.
CAVITATOR_VARIANTS = {"linear": "linear-v2", "linear-v2": "linear"}


class SimulationWarning(RuntimeWarning):
    """A closed-loop run left the range of its model or of its integrator (``SimJob.warnings``)."""


@dataclass(frozen=True)
class StepChoice:
    """The integration step of a run and why it was chosen.

    Attributes
    ----------
    dt : float
        First (or every) step [s].
    reason : str
        The constraint that set it, or ``"given in the configuration"``.
    growing : bool
        The steps grow after the initial transient (no actuator state, no planing model), up to
        ``DT_MAX_FACTOR`` times ``dt``.
    fastest : float
        Largest ``|lambda|`` of the closed loop [rad/s] (the contact dynamics included).
    lam_dt : float
        ``|lambda| dt`` of the largest step on that pole [-] (RK4 is stable below 2.785).
    warning : str
        Why a given step is unsafe (beyond the stability interval of RK4), or ``""``.
    """

    dt: float
    reason: str
    growing: bool
    fastest: float
    lam_dt: float
    warning: str = ""


@dataclass(frozen=True)
class StepCheck:
    """The run repeated at half the step: does the outcome change?

    Attributes
    ----------
    dt_half : float
    same_outcome : bool
        Both completed, or both stopped within two steps of each other; and every peak value within
        :data:`PEAK_TOLERANCE` of the other run's.
    max_difference : dict
        Largest difference of each state over the common recorded times [state units].
    peaks : dict
        Name -> ``(peak at dt, peak at dt/2)``: the deviation of each state from trim [state units], each
        deflection [deg] and the planing force [N], over the time both runs cover (before a stop).
    t_stop : tuple
        Divergence times [s] at dt and dt/2 (None: completed), where a state passed its bound
        (:func:`supercav.jobs.runcheck.divergence`).
    message : str
    """

    dt_half: float
    same_outcome: bool
    max_difference: dict
    message: str
    peaks: dict = None
    t_stop: tuple = (None, None)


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


def contact_poles(tp: TrimPoint, lm_model, K) -> np.ndarray:
    """Closed-loop eigenvalues with the tail planing (a state of immersion :data:`CONTACT_IMMERSION`).

    The planing force adds stiffness that the linearization at trim (no contact) does not see; the step
    must resolve it too.  Empty without a planing model.
    """
    model = lm_model
    if not model.planing:
        return np.zeros(0, dtype=complex)
    v = model.vehicle
    iw = model.state_names.index("w")
    R = v.body.radius
    rp = (model.cavity_radius_transom - R) / R
    w_c = (CONTACT_IMMERSION + rp) * R * model.op.speed / v.transom_distance  # |d| = L_t w_c / V
    x = tp.x.copy()
    x[iw] += w_c
    A, B = model.jacobian(x, tp.u)
    return np.linalg.eigvals(A - B @ K)


def choose_step(settings: SimulationSettings, tp: TrimPoint, model: PitchModel, ctrl: Controller,
                actuators) -> StepChoice:
    """The step of :func:`run_simulation`: the configuration's, checked, or the default of the closed loop."""
    poles = np.concatenate([ctrl.poles, contact_poles(tp, tp.model, ctrl.K)])
    fastest = float(np.max(np.abs(poles))) if poles.size else 0.0
    lags = [a.time_constant for a in actuators or () if np.ndim(a.time_constant) == 0]
    state = any(a.time_constant > 0 or a.rate_limit is not None for a in actuators or ())
    if settings.dt is not None:
        lam = fastest * settings.dt
        why = ""
        if lam > RK4_STABILITY:
            why = (f"[simulation] dt = {settings.dt:g} s puts |lambda| dt = {lam:.3g} on the fastest closed-loop pole "
                   f"({fastest:.4g} rad/s), beyond the stability interval of RK4 ({RK4_STABILITY:g}, [Hairer1993, "
                   "sec. IV.2]): a divergence may be numerical, not the vehicle's; leave dt out for the default")
        return StepChoice(settings.dt, "given in the configuration", False, fastest, lam, why)
    dt, why = default_step(poles, settings.t_end, lags=lags, control_period=settings.control_period)
    growing = not state and not model.planing and settings.control_period is None
    return StepChoice(dt, why, growing, fastest, fastest * dt * (DT_MAX_FACTOR if growing else 1.0))


def _spec(settings, step: StepChoice, dt, actuators, model, tp) -> SimulationSpec:
    grow = dict(dt_growth=DT_GROWTH, dt_max_factor=DT_MAX_FACTOR, hold_steps=HOLD_STEPS) if step.growing else {}
    n_est = settings.t_end / (dt * (DT_MAX_FACTOR if step.growing else 1.0))
    return SimulationSpec(t_end=settings.t_end, dt=dt, control_period=settings.control_period, actuators=actuators,
                          noise_std=settings.noise_std, seed=settings.seed, divergence_limit=tuple(model.bounds()),
                          record_every=max(1, int(round(n_est / 20000))),
                          history=tp.x if model.delay is not None else None, **grow)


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
    x0 = tp.x.copy()
    for name, val in settings.initial:
        if name not in model.state_names:
            raise ValueError(f"initial offset for unknown state {name!r}; states are {model.state_names}")
        x0[model.state_names.index(name)] += float(val)
    if model.planing and model.switching(x0) > 0:
        raise ValueError(
            f"the initial condition puts the tail in contact with the cavity wall (immersion "
            f"h' = {model.switching(x0):.3g}); start inside the clearance")
    step = choose_step(settings, tp, model, ctrl, actuators)
    policy = ctrl.policy(tp.x, tp.u, speed=op.speed, sigma=op.sigma)
    spec = _spec(settings, step, step.dt, actuators, model, tp)
    res = simulate_closed_loop(tp.model, x0, policy, spec, u_trim=tp.u)
    planing = "planing_force_N" if model.planing else None
    lc = find_limit_cycle(res, "w", planing_output=planing)
    check = None
    if check_step:
        half = simulate_closed_loop(tp.model, x0, policy, _spec(settings, step, step.dt / 2, actuators, model, tp),
                                    u_trim=tp.u)
    run_check = check_run(tp.model, res, ideal_actuators=actuators is None)
    if check_step:
        left = (run_check.left_model_t, check_run(tp.model, half, ideal_actuators=actuators is None).left_model_t)
        check = compare_runs(res, half, spec.nodes, tp.x, model.bounds(), step.dt, left=left)
    notes = ([step.warning] if step.warning else []) + list(run_check.warnings)
    if check is not None and not check.same_outcome:
        notes.append(f"the outcome changes when the step is halved: {check.message}")
    for note in notes:
        warnings.warn(note, SimulationWarning, stacklevel=2)
    return SimJob(tp, lm, ctrl, design, settings, actuators, x0, res, lc, step, check, run_check, tuple(notes),
                  variant_check(vehicle, op, ctrl.K))


def _local_step(nodes, t) -> float:
    """The grid step [s] that contains ``t``."""
    k = int(np.clip(np.searchsorted(nodes, t), 1, len(nodes) - 1))
    return float(nodes[k] - nodes[k - 1])


def _refined_max(t, y) -> float:
    """Largest value of ``y`` sampled at ``t``: at an interior sample, the vertex of the parabola through it
    and its neighbours (the peak between samples, not the sample nearest to it)."""
    k = int(np.argmax(y))
    if 0 < k < len(y) - 1 and t[k - 1] < t[k] < t[k + 1]:
        a, b, c = np.polyfit(t[k - 1:k + 2] - t[k], y[k - 1:k + 2], 2)
        if a < 0 and t[k - 1] - t[k] <= -b / (2 * a) <= t[k + 1] - t[k]:
            return float(max(y[k], c - b * b / (4 * a)))
    return float(y[k])


def _peak_values(r: TimeResponse, x_trim, t_max: float) -> dict:
    """Peaks of ``|y|`` over ``t <= t_max``: refined between samples (:func:`_refined_max`), the value at
    ``t_max`` included (shape-preserving cubic between records, scipy PCHIP), so that runs recorded at
    different instants are compared on the same interval and not on their sampling."""
    keep = r.t <= t_max
    tt, first = np.unique(r.t, return_index=True)

    def peak(y):
        at = PchipInterpolator(tt, y[first])(t_max) if tt.size > 1 else y[0]
        tk, yk = r.t[keep], y[keep]
        return float(max(_refined_max(tk, yk), _refined_max(tk, -yk), abs(float(at))))

    out = {s: peak(r.x[:, k] - x_trim[k]) for k, s in enumerate(r.state_names)}
    out.update({f"{n} [deg]": math.degrees(peak(r.u[:, j])) for j, n in enumerate(r.input_names)})
    if "planing_force_N" in r.outputs:
        out["planing force [N]"] = peak(r.outputs["planing_force_N"])
    return out


def compare_runs(a: TimeResponse, b: TimeResponse, nodes, x_trim, bounds, dt: float | None = None,
                 left=(None, None)) -> StepCheck:
    """The outcome of run ``a`` (grid ``nodes``) against ``b`` at half its step (:class:`StepCheck`).

    Same outcome: both completed, or both diverged with divergence times
    (:func:`supercav.jobs.runcheck.divergence`) within two steps of ``a`` where it stopped; and every peak
    value (over the time both runs cover, less two steps when one stopped) within :data:`PEAK_TOLERANCE` of
    the other's.  ``left``: the times [s] each run left the range of its model
    (:attr:`supercav.jobs.runcheck.RunCheck.left_model_t`, None where it did not); what a run does after
    that is no property of the vehicle, so when both left, the outcome is "left its model" with the two
    times within two steps of each other, and the peaks are compared before the earlier one.
    """
    la, lb = left
    if la is not None or lb is not None:
        return _compare_inside(a, b, nodes, x_trim, bounds, dt, la, lb)
    dt_half = (float(nodes[1] - nodes[0]) if dt is None else float(dt)) / 2  # the first step of a, or the given one
    t = np.intersect1d(np.round(a.t, 12), np.round(b.t, 12))
    ia = np.searchsorted(np.round(a.t, 12), t)
    ib = np.searchsorted(np.round(b.t, 12), t)
    diff = {s: float(np.max(np.abs(a.x[ia, k] - b.x[ib, k]))) if t.size else float("nan")
            for k, s in enumerate(a.state_names)}
    stops = tuple(None if d is None else d[0] for d in (divergence(a, bounds), divergence(b, bounds)))
    t_max = min(a.t[-1], b.t[-1])
    h = _local_step(nodes, t_max)
    if a.stopped or b.stopped:
        # a record of the coarse run two steps before the first stop: the last steps are the divergence
        # itself (the state grows by a large factor per step), timed by the divergence times above
        t_max = float(a.t[max(0, np.searchsorted(a.t, t_max - 2 * h, side="right") - 1)])
    pa, pb = _peak_values(a, x_trim, t_max), _peak_values(b, x_trim, t_max)
    peaks = {k: (pa[k], pb[k]) for k in pa}

    # below a millionth of its divergence bound (of a radian for a deflection, of a newton for planing) a
    # peak is nil: its relative change means nothing
    bnd = np.broadcast_to(np.asarray(bounds, dtype=float), (len(a.state_names),))
    floor = {s: 1e-6 * float(bnd[k]) for k, s in enumerate(a.state_names)}

    def rel(key):
        p, q = peaks[key]
        scale = max(abs(p), abs(q), floor.get(key, math.degrees(1e-6) if key.endswith("[deg]") else 1e-6))
        return abs(p - q) / scale

    worst = max(peaks, key=rel)
    peak_ok = rel(worst) <= PEAK_TOLERANCE
    peak_msg = (f"largest peak change {100 * rel(worst):.2g} % ({worst}: {peaks[worst][0]:.6g} at dt, "
                f"{peaks[worst][1]:.6g} at dt/2)")
    if bool(a.stopped) != bool(b.stopped):
        same = False
        msg = (f"the outcome depends on the step: at dt it {'diverged' if a.stopped else 'completed'}, at dt/2 it "
               f"{'diverged' if b.stopped else 'completed'}: {b.message if b.stopped else a.message}")
    elif a.stopped:
        same = abs(stops[0] - stops[1]) <= 2 * h and peak_ok
        msg = (f"both runs diverged, at t = {stops[0]:.6g} s and at dt/2 at t = {stops[1]:.6g} s (apart by "
               f"{abs(stops[0] - stops[1]):.2g} s, {'within' if abs(stops[0] - stops[1]) <= 2 * h else 'more than'} "
               f"two steps of {h:.3g} s); " + peak_msg)
    else:
        same = peak_ok
        msg = ("both runs completed; " + peak_msg + "; largest state differences "
               + ", ".join(f"{k} {v:.2g}" for k, v in diff.items()))
    return StepCheck(dt_half, same, diff, msg, peaks, stops)


def _cut(r: TimeResponse, t_max: float) -> TimeResponse:
    """The records of ``r`` up to ``t_max`` (the part inside the model)."""
    k = max(2, int(np.searchsorted(r.t, t_max, side="right")))
    return TimeResponse(t=r.t[:k], x=r.x[:k], u=None if r.u is None else r.u[:k], state_names=r.state_names,
                        input_names=r.input_names,
                        outputs={n: v[:k] for n, v in r.outputs.items()}, message="completed", stopped=False)


def _compare_inside(a, b, nodes, x_trim, bounds, dt, la, lb) -> StepCheck:
    """:func:`compare_runs` of runs of which at least one left its model (at ``la``, ``lb``)."""
    if la is None or lb is None:
        chk = compare_runs(_cut(a, la if la is not None else lb), _cut(b, la if la is not None else lb), nodes,
                           x_trim, bounds, dt)
        which = "dt" if la is not None else "dt/2"
        t_left = la if la is not None else lb
        return dataclasses.replace(chk, same_outcome=False, message=(
            f"the outcome depends on the step: at {which} the run left its model at t = {t_left:.6g} s, at the other "
            f"step it stayed inside; before that, {chk.message}"))
    t_in = min(la, lb)
    h = _local_step(nodes, t_in)
    close = abs(la - lb) <= max(2 * h, 1e-3 * t_in)
    head = (f"both runs left their model, at t = {la:.6g} s and at dt/2 at t = {lb:.6g} s (apart by "
            f"{abs(la - lb):.2g} s, {'within' if close else 'more than'} two steps of {h:.3g} s)")
    tail = " (the runs after that time are no property of the vehicle)"
    if t_in < 4 * h:   # left within its first steps: nothing inside the model to compare
        chk = compare_runs(_cut(a, 4 * h), _cut(b, 4 * h), nodes, x_trim, bounds, dt)
        return dataclasses.replace(chk, same_outcome=close, t_stop=(la, lb),
                                   message=head + "; within its first steps, nothing to compare inside it" + tail)
    chk = compare_runs(_cut(a, t_in), _cut(b, t_in), nodes, x_trim, bounds, dt)
    return dataclasses.replace(chk, same_outcome=close and chk.same_outcome, t_stop=(la, lb),
                               message=f"{head}; inside the model, {chk.message}{tail}")


"""One closed-loop run set up once: the step rule, the initial state, the integrator's spec, the run and its checks.

Every closed loop of the package (``simulate``, the hardware study of ``reproduce``, the gain schedule's
speed ramp, the Monte Carlo's ``--nonlinear`` runs) is built here, from the model and its trim, the
:class:`supercav.control.design.Controller` (its :meth:`~supercav.control.design.Controller.policy`), the
actuators, the initial offsets and the step rule:

- **The step rule** (:func:`choose_step`).  The first step resolves the fastest pole of the loop closed
  around the full model and, with a planing model, of the contact dynamics (:func:`contact_poles`) at
  ``|lambda| dt = 0.25`` (:data:`supercav.simulate.closedloop.RK4_LAMBDA_DT`), every actuator lag (the
  explicit step must not exceed one), a tenth of the control period and a hundredth of the run
  (:func:`supercav.simulate.closedloop.default_step`).  The grid then grows (40 steps held, 5 % a step,
  up to 6 times) where nothing excites the fast modes after the start; it stays equal with an actuator state
  (a lag or a rate limit), sample-and-hold or cavity memory; with a planing model it grows to at most
  :data:`PLANING_MAX_FACTOR` times (each contact re-excites the contact dynamics, a tail-slap cycle every
  period).  A given step is taken as it is, in equal steps, and checked against the stability interval of
  RK4.  Equal steps divide the run evenly.
- **The initial state** (:func:`initial_state`): the trim plus offsets by state name; an unknown name is
  refused with the model's states.
- **The run's checks**: against the range of its model (:func:`supercav.runs.check.check_run`) and,
  when asked, repeated at half the step with the outcome compared
  (:func:`supercav.runs.compare.compare_runs`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from supercav.runs.check import RunCheck, check_run
from supercav.runs.compare import StepCheck, compare_runs
from supercav.simulate.closedloop import (DT_GROWTH, DT_MAX_FACTOR, HOLD_STEPS, RK4_STABILITY, SimulationSpec,
                                          default_step, simulate_closed_loop, step_nodes)
from supercav.simulate.response import TimeResponse

__all__ = ["CONTACT_IMMERSION", "PLANING_MAX_FACTOR", "StepChoice", "choose_step", "contact_poles", "initial_state",
           "run_spec", "ClosedLoopRun", "run_closed_loop", "lag_shorter_than_step"]

#: Immersion ``h'`` of the contact state whose linearization gives the contact dynamics (:func:`contact_poles`).
CONTACT_IMMERSION = 0.5
#: Largest step of the growing grid of a planing model, in first steps (``|lambda| h <= 0.5`` on the fastest
#: pole).  Measured on examples/dk2003.toml (16 located contacts in 3 s, a tail-slap cycle): the final heave
#: rate moves by 3.5e-3 (relative) when the step is halved with the usual 6 times, 3.9e-4 with 3, 4.7e-5 with
#: 2 (the accuracy the Monte Carlo benchmark accepts, about 5e-5 on the peak pitch rate), 1.9e-7 with
#: equal steps (2,000 steps instead of 1,000).
PLANING_MAX_FACTOR = 2.0


@dataclass(frozen=True)
class StepChoice:
    """The integration step of a run and why it was chosen (:func:`choose_step`).

    Attributes
    ----------
    dt : float
        First (or every) step [s].
    reason : str
        The constraint that set it, or ``"given in the configuration"``.
    growing : bool
        The steps grow after the initial transient, up to ``dt_max_factor`` times ``dt``.
    fastest : float
        Largest ``|lambda|`` of the closed loop [rad/s] (the contact dynamics included).
    lam_dt : float
        ``|lambda| dt`` of the largest step on that pole [-] (RK4 is stable below 2.785).
    warning : str
        Why a given step is unsafe (beyond the stability interval of RK4), or ``""``.
    dt_growth, dt_max_factor, hold_steps : float, float, int
        The growing grid (:func:`supercav.simulate.closedloop.step_nodes`); 1, 1, 0 for equal steps.
    equal_reason : str
        Why the steps are equal (``""`` for a growing grid).
    """

    dt: float
    reason: str
    growing: bool
    fastest: float
    lam_dt: float
    warning: str = ""
    dt_growth: float = 1.0
    dt_max_factor: float = 1.0
    hold_steps: int = 0
    equal_reason: str = ""

    def grid_text(self, t_end: float) -> str:
        """The grid in words, for reports: its steps and, for equal steps, why."""
        n = len(self.nodes(t_end)) - 1
        if self.growing:
            return (f"{n} steps from {self.dt:.3g} s growing after {self.hold_steps} steps by {self.dt_growth:g} a step "
                    f"to {self.dt * self.dt_max_factor:.3g} s, set by {self.reason}")
        return (f"{n} equal steps of {self._grid(t_end)[0]:.3g} s, set by {self.reason}, equal because of "
                f"{self.equal_reason}")

    def halved(self) -> "StepChoice":
        """The same grid at half the first step (the step check)."""
        return StepChoice(self.dt / 2, f"half of {self.dt:.4g} s", self.growing, self.fastest, self.lam_dt / 2,
                          "", self.dt_growth, self.dt_max_factor, self.hold_steps, self.equal_reason)

    def nodes(self, t_end: float) -> np.ndarray:
        """The step ends [s] of a run of ``t_end`` on this grid (equal steps divide ``t_end`` evenly)."""
        return step_nodes(t_end, *self._grid(t_end))

    def _grid(self, t_end: float) -> tuple:
        if not self.growing:
            return _even(t_end, self.dt), 1.0, 1.0, 0
        return self.dt, self.dt_growth, self.dt_max_factor, int(self.hold_steps)


def _even(t_end: float, dt: float) -> float:
    """The largest step <= ``dt`` that divides ``t_end`` into equal steps [s]."""
    return t_end / max(1, math.ceil(t_end / dt - 1e-9))


def _lag_values(actuators) -> list:
    """Every positive time constant [s] of the actuators (per-run arrays included)."""
    out = []
    for a in actuators or ():
        tau = np.asarray(a.time_constant, dtype=float)
        out.extend(float(t) for t in np.ravel(tau) if t > 0)
    return out


def _actuator_state(actuators) -> bool:
    """Some actuator has a state: a lag or a rate limit."""
    return any(np.any(np.asarray(a.time_constant, dtype=float) > 0) or a.rate_limit is not None
               for a in actuators or ())


def choose_step(poles, t_end: float, *, dt: float | None = None, actuators=None, lags=(), control_period=None,
                planing: bool = False, delay: bool = False, dt_growth: float = DT_GROWTH,
                dt_max_factor: float = DT_MAX_FACTOR, hold_steps: int = HOLD_STEPS) -> StepChoice:
    """The one step rule of every closed-loop run (see the module text).

    Parameters
    ----------
    poles : array_like
        Eigenvalues [rad/s] of the loop closed around the full model (and of the contact dynamics,
        :func:`contact_poles`, with a planing model).
    t_end : float
        Simulated time [s].
    dt : float, optional
        A given step [s]: equal steps of it, with a warning beyond the stability interval of RK4.
    actuators : tuple of Actuator, optional
        Their lags bound the step; a lag or a rate limit keeps the steps equal.
    lags : sequence of float
        Further time constants [s] the step must resolve (the low end of an uncertain lag).
    control_period : float, optional
        Sample-and-hold period [s] (its tenth bounds the step; the steps stay equal).
    planing, delay : bool
        The model has a planing force (the grid grows to at most :data:`PLANING_MAX_FACTOR` times), a cavity
        memory (the steps stay equal).
    dt_growth, dt_max_factor, hold_steps
        The growing grid where it applies (``dt_growth = 1`` or ``dt_max_factor = 1``: equal steps).
    """
    poles = np.asarray(poles, dtype=complex).ravel()
    fastest = float(np.max(np.abs(poles))) if poles.size else 0.0
    if dt is not None:
        dt = _even(t_end, float(dt))
        lam = fastest * dt
        why = ""
        if lam > RK4_STABILITY:
            why = (f"[simulation] dt = {dt:g} s puts |lambda| dt = {lam:.3g} on the fastest closed-loop pole "
                   f"({fastest:.4g} rad/s), beyond the stability interval of RK4 ({RK4_STABILITY:g}, [Hairer1993, "
                   "sec. IV.2]): a divergence may be numerical, not the vehicle's; leave dt out for the default")
        return StepChoice(dt, "given in the configuration", False, fastest, lam, why, equal_reason="a given step")
    first, why = default_step(poles, t_end, lags=_lag_values(actuators) + [float(t) for t in lags],
                              control_period=control_period)
    causes = [text for cond, text in (
        (_actuator_state(actuators), "an actuator lag or rate limit"), (control_period is not None, "sample-and-hold"),
        (delay, "cavity memory"), (not (dt_growth > 1.0 and dt_max_factor > 1.0), "no growth asked")) if cond]
    if causes:
        first = _even(t_end, first)
        return StepChoice(first, why, False, fastest, fastest * first, equal_reason=", ".join(causes))
    factor = min(float(dt_max_factor), PLANING_MAX_FACTOR) if planing else float(dt_max_factor)
    why_grid = why + (f"; with a planing model at most {factor:g} times (each contact re-excites the contact "
                      "dynamics)" if planing and factor < dt_max_factor else "")
    return StepChoice(first, why_grid, True, fastest, fastest * first * factor, "", float(dt_growth), factor,
                      int(hold_steps))


def lag_shorter_than_step(time_constant, step: float):
    """Mask of lags (> 0) shorter than the explicit RK4 step [s]: the lag is then neither stable nor resolved
    (the integrator refuses such a run; the Monte Carlo makes such a drawn sample invalid)."""
    tau = np.asarray(time_constant, dtype=float)
    return (tau > 0) & (tau < step)


def contact_poles(model, x_trim, u_trim, K) -> np.ndarray:
    """Closed-loop eigenvalues with the tail planing (a state of immersion :data:`CONTACT_IMMERSION`).

    The planing force adds stiffness that the linearization at trim (no contact) does not see; the step
    must resolve it too.  Empty without a planing model.
    """
    if not model.planing:
        return np.zeros(0, dtype=complex)
    iw = model.state_names.index("w")
    w_c = model.offset_at(CONTACT_IMMERSION) * model.op.speed / model.vehicle.transom_distance  # |d| = L_t w_c / V
    x = np.array(x_trim, dtype=float)
    x[iw] += w_c
    A, B = model.jacobian(x, u_trim)
    return np.linalg.eigvals(A - B @ K)


def initial_state(names, x_trim, offsets, *, what: str = "initial offset for") -> np.ndarray:
    """The trim state(s) ``x_trim`` ((n,) or (N, n)) plus ``offsets`` ``((name, value), ...)`` [state units];
    an unknown name is refused (``ValueError``: ``what`` names the setting)."""
    x0 = np.array(x_trim, dtype=float)
    names = tuple(names)
    for name, val in offsets:
        if name not in names:
            raise ValueError(f"{what} unknown state {name!r}; states are {names}")
        x0[..., names.index(name)] += float(val)
    return x0


def run_spec(step: StepChoice, t_end: float, *, actuators=None, bounds=1e6, control_period=None, noise_std=None,
             seed: int = 0, records: int | None = None, history=None, locate_kinks: bool = True,
             event_tol: float = 1e-12) -> SimulationSpec:
    """The :class:`SimulationSpec` of a run on the grid of ``step`` (every node recorded, or about ``records``)."""
    dt, growth, factor, hold = step._grid(t_end)
    every = 1
    if records is not None:
        every = max(1, int(round((len(step.nodes(t_end)) - 1) / records)))
    return SimulationSpec(t_end=t_end, dt=dt, control_period=control_period, actuators=actuators, noise_std=noise_std,
                          seed=seed, divergence_limit=bounds, record_every=every, history=history, dt_growth=growth,
                          dt_max_factor=factor, hold_steps=hold, locate_kinks=locate_kinks, event_tol=event_tol)


@dataclass(frozen=True)
class ClosedLoopRun:
    """One closed-loop run of one vehicle, as :func:`run_closed_loop` set it up, and its checks.

    Attributes
    ----------
    x0 : ndarray
        Initial state [state units].
    step : StepChoice
    spec : SimulationSpec
    result : TimeResponse
    check : RunCheck
        The run against the range of its model.
    step_check : StepCheck or None
        The run at half the step, its outcome compared (with ``check_step``).
    warnings : tuple of str
        An unsafe given step, each finding of ``check``, an outcome that changes at half the step.
    """

    x0: np.ndarray
    step: StepChoice
    spec: SimulationSpec
    result: TimeResponse
    check: RunCheck
    step_check: StepCheck | None = None
    warnings: tuple = ()


def run_closed_loop(model, x_trim, u_trim, controller, t_end: float, *, offsets=(), x0=None, u0=None,
                    actuators=None, dt: float | None = None, control_period=None, noise_std=None, seed: int = 0,
                    speed=None, sigma=None, records: int | None = None, check_step: bool = False,
                    step: StepChoice | None = None, policy=None,
                    ideal_actuators: bool | None = None) -> ClosedLoopRun:
    """Set up and run one closed loop of ``model`` under ``controller`` (:class:`Controller`), checked.

    Parameters
    ----------
    model : PitchModel
        One vehicle (its trim thrust set).
    x_trim, u_trim : ndarray
        The trim: the controller's reference, and (``u_trim``) the initial actuator positions.
    controller : Controller
        Its :meth:`~supercav.control.design.Controller.policy` closes the loop (gain schedules at the
        measured speed, ``speed`` and ``sigma`` at constant speed); its poles and gain set the step.
    t_end : float
        Simulated time [s].
    offsets : sequence of (str, float)
        Initial offsets from the trim by state name (:func:`initial_state`); or ``x0`` the initial state.
    u0 : ndarray, optional
        Initial actuator positions [rad] (default ``u_trim``).
    actuators, dt, control_period, noise_std, seed
        The run (:class:`SimulationSpec`); ``dt`` a given step (:func:`choose_step`).
    records : int, optional
        About how many nodes to record (default every node).
    check_step : bool
        Also run at half the step and compare the outcome (:class:`StepCheck`).
    step : StepChoice, optional
        The grid, when it is shared with other runs (the pieces of a ramp); default :func:`choose_step`.
    policy : callable, optional
        The controller's policy as already built (default ``controller.policy(x_trim, u_trim, ...)``).
    ideal_actuators : bool, optional
        The run's deflection warnings add that the actuators are ideal (default: without ``actuators``).
    """
    x_trim = np.asarray(x_trim, dtype=float)
    start = initial_state(model.state_names, x_trim, offsets) if x0 is None else np.asarray(x0, dtype=float)
    if step is None:
        poles = np.concatenate([np.asarray(controller.poles, dtype=complex),
                                contact_poles(model, x_trim, u_trim, controller.K)])
        step = choose_step(poles, t_end, dt=dt, actuators=actuators, control_period=control_period,
                           planing=bool(model.planing), delay=model.delay is not None)
    if policy is None:
        policy = controller.policy(x_trim, u_trim, speed=speed, sigma=sigma)
    bounds = tuple(model.bounds())
    history = x_trim if model.delay is not None else None
    ideal = actuators is None if ideal_actuators is None else bool(ideal_actuators)

    def one(choice):
        spec = run_spec(choice, t_end, actuators=actuators, bounds=bounds, control_period=control_period,
                        noise_std=noise_std, seed=seed, records=records, history=history)
        res = simulate_closed_loop(model, start, policy, spec, u_trim=u_trim if u0 is None else u0)
        return spec, res, check_run(model, res, ideal_actuators=ideal)

    spec, res, chk = one(step)
    cmp = None
    if check_step:
        _, half, half_chk = one(step.halved())
        cmp = compare_runs(res, half, spec.nodes, x_trim, bounds, step._grid(t_end)[0],
                           left=(chk.left_model_t, half_chk.left_model_t))
    notes = ([step.warning] if step.warning else []) + list(chk.warnings)
    if cmp is not None and not cmp.same_outcome:
        notes.append(f"the outcome changes when the step is halved: {cmp.message}")
    return ClosedLoopRun(start, step, spec, res, chk, cmp, tuple(notes))

"""Model contract, actuator and simulation specifications, and the saturation summary.

Every specification is a frozen dataclass validated in ``__post_init__``:
a bad value raises ``ValueError`` naming the field, its unit and the allowed
range.  Nothing is clipped.  The result of a run is the package's one
time-response type, :class:`supercav.simulate.response.TimeResponse`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from numbers import Integral
from typing import Callable, Protocol, runtime_checkable

import numpy as np

from supercav._validate import brief, finite, nonnegative, positive
from supercav.limits import MAX_SPEED_M_S
from supercav.simulate.closedloop._grid import step_nodes

__all__ = ["ClosedLoopModel", "DelayedModel", "Actuator", "SimulationSpec", "SaturationSummary", "INITIAL_BOUNDS",
           "check_initial"]

#: Largest initial offset from trim per state: (bound, unit, reason).
INITIAL_BOUNDS = {
    "u": (MAX_SPEED_M_S, "m/s", "the speed of sound in water"), "w": (MAX_SPEED_M_S, "m/s", "the speed of sound in water"),
    "q": (1e4, "rad/s", "a pitch rate of 1600 turns per second"), "theta": (math.pi, "rad", "a half turn"),
    "z": (1e4, "m", "deeper than any ocean"),
}


def check_initial(owner: str, initial) -> tuple:
    """Initial offsets from trim (a dict or ``(state, value)`` pairs) as sorted ``(str, float)`` pairs; a
    ValueError naming ``owner``, the state, its range (:data:`INITIAL_BOUNDS`) and the value for one that is
    not a finite number in range.  The one check of the offsets of ``simulate`` and ``montecarlo --nonlinear``.

    Examples
    --------
    >>> check_initial("[simulation]", {"w": 1.0, "q": 0})
    (('q', 0.0), ('w', 1.0))
    """
    items = initial.items() if isinstance(initial, dict) else initial
    out = []
    for k, v in items:
        bound, unit, why = INITIAL_BOUNDS.get(str(k), (1e6, "state units", "far from any trim"))
        ok = not isinstance(v, (bool, np.bool_)) and isinstance(v, (int, float, np.integer, np.floating))
        if not ok or not abs(float(v)) <= bound:  # NaN fails the comparison
            raise ValueError(f"{owner} initial offset of {str(k)[:60]!r} must be a number in [-{bound:g}, {bound:g}] "
                             f"[{unit}] ({why}), got {brief(v)}")
        out.append((str(k), float(v)))
    return tuple(sorted(out))


@runtime_checkable
class ClosedLoopModel(Protocol):
    """What :func:`~supercav.simulate.closedloop.simulate_closed_loop` needs from a model.

    Required
    --------
    state_names, input_names : tuple of str
    rhs(t, x, u) -> ndarray
        Pure state derivative; ``x`` shape ``(n,)``, ``u`` shape ``(m,)`` [rad].

    Optional hooks (looked up with ``getattr``)
    -------------------------------------------
    switching(x) -> float
        Continuous function whose sign change marks a contact or mode
        boundary (planing on/off).  Sign changes are located inside the step
        and the step is restarted from the event.  ``rhs`` must be
        continuous across the boundary (a kink is fine, as with a planing
        force that vanishes at zero immersion): a jump there costs the
        method its order at each event, because the Runge-Kutta stages of the
        step that ends on the event may fall on either side.
    outputs(x, u) -> dict[str, float]
        Auxiliary quantities (e.g. the planing force [N]) recorded with the
        states.
    delay : float
        Positive delay [s]; the model then provides ``rhs_delayed`` instead
        of ``rhs`` (see :class:`DelayedModel`).
    batched : bool
        True when the hooks take a sample axis: ``rhs(t, x, u)`` with ``x``
        ``(N, n)`` and ``u`` ``(N, m)`` returns ``(N, n)``, ``switching(x)``
        returns ``(N,)`` and ``outputs(x, u)`` a dict of ``(N,)`` arrays, for
        any number ``N`` of rows; ``t`` is then a float, or an array ``(N,)``
        of per-run times inside a step with a located event.  Every operation
        must act row by row, so that a run's bits do not depend on the other
        rows.  A model without it is called run by run with 1-D arrays.
    take(idx) -> model (batched models only)
        The model restricted to the runs ``idx`` of the batch (in that
        order), for a model that holds per-run parameters; without it, the
        model holds none and any number of rows is accepted.
    """

    state_names: tuple
    input_names: tuple

    def rhs(self, t: float, x: np.ndarray, u: np.ndarray) -> np.ndarray: ...


@runtime_checkable
class DelayedModel(Protocol):
    """A model whose derivative also depends on its own state ``delay`` seconds ago.

    Required
    --------
    state_names, input_names : tuple of str
    delay : float
        Delay ``tau`` [s], > 0, shared by every run of a batch.
    rhs_delayed(t, x, u, x_delayed) -> ndarray
        Pure derivative, ``x_delayed`` the state at ``t - tau``.

    Optional hooks
    --------------
    switching_delayed(x, x_delayed) -> float, else switching(x) -> float
    outputs_delayed(x, u, x_delayed) -> dict, else outputs(x, u) -> dict
    batched, take
        As :class:`ClosedLoopModel` (``x_delayed`` then has the shape of ``x``).
    """

    state_names: tuple
    input_names: tuple
    delay: float

    def rhs_delayed(self, t: float, x: np.ndarray, u: np.ndarray,
                    x_delayed: np.ndarray) -> np.ndarray: ...


def _per_run(owner: str, name: str, value, unit: str, meaning: str, *, allow_none: bool):
    """None, a finite number > 0, or a 1-D array (N,) of them (read-only)."""
    if value is None and allow_none:
        return None
    if isinstance(value, np.ndarray) and value.ndim == 1:
        arr = np.array(value, dtype=float)
        if arr.size == 0 or not np.all(np.isfinite(arr) & (arr > 0)):
            raise ValueError(f"{owner}.{name} per run must be a non-empty array of finite values > 0"
                             f" [{unit}] ({meaning}), got {brief(value)}")
        arr.setflags(write=False)
        return arr
    try:
        v = finite(owner, name, value, unit)
        if isinstance(v, np.ndarray) and v.ndim == 0:
            v = float(v)
        elif isinstance(v, np.ndarray):  # a 2-D (or deeper) array: one value per run is a 1-D array
            raise ValueError
    except ValueError:
        raise ValueError(f"{owner}.{name} must be a finite number > 0 [{unit}], an array (N,) of them"
                         f" or None ({meaning}), got {brief(value)}") from None
    if v <= 0.0:
        raise ValueError(f"{owner}.{name} must be > 0 [{unit}] or None ({meaning}), got {brief(v)}:"
                         " a limit of zero would lock the actuator; a negative limit has no meaning")
    return v


@dataclass(frozen=True)
class Actuator:
    """One control surface actuator: position limit, rate limit and first-order lag.

    Parameters
    ----------
    deflection_limit : float, ndarray (N,) or None
        Position limit ``delta_max`` [rad], > 0; the deflection stays in
        ``[-delta_max, delta_max]``.  None: unlimited.
    rate_limit : float, ndarray (N,) or None
        Rate limit ``r`` [rad/s], > 0.  None: unlimited.
    time_constant : float or ndarray (N,)
        First-order lag ``tau_a`` [s], >= 0; 0 means no lag (an array: one
        lag > 0 per run).

    Each value may be an array with one entry per run of a batch of ``N``
    runs (:func:`~supercav.simulate.closedloop.simulate_closed_loop` with
    ``x0`` of shape ``(N, n)``); which inputs are limited, rate-limited or
    lagged is the same for every run.  An actuator holding arrays is not
    hashable.

    Notes
    -----
    With a lag, the deflection ``delta`` is a state integrated with the
    vehicle:

    .. math:: \\dot\\delta = \\mathrm{sat}_r\\big((\\mathrm{sat}_{\\delta_{max}}(c) - \\delta)/\\tau_a\\big)

    where ``c`` is the commanded deflection.  Without a lag and with a rate
    limit, the deflection moves toward the saturated command at the rate
    ``r`` and stops on it (the ``tau_a -> 0`` limit, integrated exactly
    within each step).  Without lag and rate limit it is the saturated
    command.  The saturation is the modelled hardware, not a correction of
    the input: the time spent saturated is reported.

    Examples
    --------
    >>> Actuator(deflection_limit=0.35, rate_limit=5.0, time_constant=0.01).rate_limit
    5.0
    """

    deflection_limit: float | np.ndarray | None = None
    rate_limit: float | np.ndarray | None = None
    time_constant: float | np.ndarray = 0.0

    def __post_init__(self):
        object.__setattr__(self, "deflection_limit", _per_run(
            "Actuator", "deflection_limit", self.deflection_limit, "rad", "None = unlimited", allow_none=True))
        object.__setattr__(self, "rate_limit", _per_run(
            "Actuator", "rate_limit", self.rate_limit, "rad/s", "None = unlimited", allow_none=True))
        tc = self.time_constant
        if isinstance(tc, np.ndarray) and tc.ndim == 1:
            tc = _per_run("Actuator", "time_constant", tc, "s", "one lag > 0 per run", allow_none=False)
        else:
            tc = nonnegative("Actuator", "time_constant", tc, "s")
            if isinstance(tc, np.ndarray) and tc.ndim == 0:
                tc = float(tc)
            elif isinstance(tc, np.ndarray):  # two or more dimensions: not one lag per run
                raise ValueError(f"Actuator.time_constant must be a number >= 0 [s] or an array (N,) of lags > 0, "
                                 f"one per run, got {brief(self.time_constant)}")
        object.__setattr__(self, "time_constant", tc)

    @property
    def has_lag(self) -> bool:
        """True when the deflection is a state with a first-order lag."""
        return np.ndim(self.time_constant) > 0 or self.time_constant > 0.0

    @property
    def has_state(self) -> bool:
        """True when the deflection has a state: a lag or a rate limit."""
        return self.has_lag or self.rate_limit is not None

    @property
    def ideal(self) -> bool:
        """True when the actuator neither limits nor lags."""
        return self.deflection_limit is None and not self.has_state


def _vector_or_scalar(owner, name, value, unit, *, allow_zero: bool, max_ndim: int = 1):
    if isinstance(value, (str, bytes)):
        arr = None
    else:
        try:
            arr = np.asarray(value, dtype=float)
        except (TypeError, ValueError):
            arr = None
    if arr is None or arr.ndim > max_ndim:
        shapes = "a number or a 1-D sequence" + (" or a 2-D array (N, n)" if max_ndim > 1 else "")
        raise ValueError(f"{owner}.{name} must be {shapes} [{unit}], got {brief(value)}")
    bad = ~np.isfinite(arr) | ((arr < 0) if allow_zero else (arr <= 0))
    if np.any(bad):
        rng = ">= 0" if allow_zero else "> 0"
        raise ValueError(f"{owner}.{name} must be finite and {rng} [{unit}], got {brief(value)}")
    if arr.ndim == 2:
        arr = arr.copy()
        arr.setflags(write=False)
        return arr
    return float(arr) if arr.ndim == 0 else tuple(float(v) for v in arr)


def _integer(owner, name, value, low):
    if isinstance(value, bool) or not isinstance(value, Integral) or value < low:
        raise ValueError(f"{owner}.{name} must be an integer >= {low}, got {brief(value)}")
    return int(value)


@dataclass(frozen=True)
class SimulationSpec:
    """How to run a closed-loop simulation (one run or a batch of N runs).

    Parameters
    ----------
    t_end : float
        Final time [s], > 0.
    dt : float
        Integration step [s], ``0 < dt <= t_end``: fixed-step classical
        Runge-Kutta (order 4) on the node grid (:attr:`nodes`), shortened to
        land on control sample instants, located events and delay
        breakpoints.
    control_period : float or None
        Sample-and-hold period ``T`` [s] of the controller, ``0 < T <=
        t_end``; None: continuous control (the policy is called at every
        Runge-Kutta stage and must then be pure).
    actuators : tuple of Actuator or None
        One per model input, in ``input_names`` order; None: ideal.
    noise_std : float, sequence of float or None
        Standard deviation of additive Gaussian measurement noise on each
        state [state units], >= 0; a scalar applies to every state.  Drawn
        at each control sample (continuous control: at every step node,
        held over the Runge-Kutta stages and any event restart).  None: no
        noise.
    seed : int
        Seed of the noise generator (``numpy.random.SeedSequence``), >= 0.
    divergence_limit : float, sequence of float or ndarray (N, n)
        Bound on ``|x_i|`` [state units], > 0 (scalar, one per state, or one
        per run and state).  A run stops cleanly, with ``stopped=True`` and a
        message naming the state and the time, when a state exceeds it or a
        value stops being finite.  Default 1e6, far above any physical state
        of these vehicles in SI units.
    record_every : int
        Record every ``k``-th grid node, >= 1; the final point is always
        recorded.
    history : ndarray, callable or None
        State for ``t < 0`` of a model with a delay: a constant array of
        shape ``(n,)`` (or ``(N, n)``, one per run) or a callable ``h(t) ->
        x`` of shape ``(n,)``.  Required for such a model, an error for any
        other.
    dt_growth, dt_max_factor, hold_steps : float, float, int
        A growing grid: ``hold_steps`` steps of ``dt``, then each step
        ``dt_growth`` (>= 1) times the last, up to ``dt_max_factor * dt``
        (>= 1), all scaled by one factor <= 1 so that the last node is
        ``t_end``.  Default 1, 1, 0: equal steps ``dt`` (the last one
        shorter).  Only without actuator lags or rate limits (the explicit
        step must stay below every lag).
    locate_kinks : bool
        Under continuous control, also locate (as a switching event, but not
        reported as one) each crossing of an actuator's position limit by
        its command, ``|c_j| - delta_max,j``: the right-hand side has a kink
        there.  Under sample-and-hold the command is constant over a step.
    event_tol : float
        Event location stops when the bracket on the step fraction is this
        narrow, or when its far side lies within it of the secant root, in
        (0, 0.5).  Default 1e-12 (the event time is known to about 1e-12 of
        a step); a looser one costs fewer trial steps (a kink crossed by
        ``event_tol * h`` leaves a local error of order ``(event_tol h)^2``
        times the jump of the derivative).
    """

    t_end: float
    dt: float
    control_period: float | None = None
    actuators: tuple | None = None
    noise_std: float | tuple | None = None
    seed: int = 0
    divergence_limit: float | tuple | np.ndarray = 1e6
    record_every: int = 1
    history: object = field(default=None, compare=False)
    dt_growth: float = 1.0
    dt_max_factor: float = 1.0
    hold_steps: int = 0
    locate_kinks: bool = True
    event_tol: float = 1e-12

    def __post_init__(self):
        o = "SimulationSpec"
        t_end = positive(o, "t_end", self.t_end, "s")
        dt = positive(o, "dt", self.dt, "s")
        if dt > t_end:
            raise ValueError(f"{o}.dt must be <= t_end = {t_end:g} [s], got {dt:g}")
        object.__setattr__(self, "t_end", t_end)
        object.__setattr__(self, "dt", dt)
        if self.control_period is not None:
            period = positive(o, "control_period", self.control_period, "s")
            if period > t_end:
                raise ValueError(
                    f"{o}.control_period must be <= t_end = {t_end:g} [s] (or None for continuous"
                    f" control), got {period:g}: the controller would never update after t = 0")
            object.__setattr__(self, "control_period", period)
        if self.actuators is not None:
            acts = tuple(self.actuators) if not isinstance(self.actuators, Actuator) else (self.actuators,)
            for i, a in enumerate(acts):
                if not isinstance(a, Actuator):
                    raise ValueError(f"{o}.actuators[{i}] must be an Actuator, got {brief(a)}")
            object.__setattr__(self, "actuators", acts)
        if self.noise_std is not None:
            object.__setattr__(self, "noise_std", _vector_or_scalar(
                o, "noise_std", self.noise_std, "state units", allow_zero=True))
        object.__setattr__(self, "seed", _integer(o, "seed", self.seed, 0))
        object.__setattr__(self, "divergence_limit", _vector_or_scalar(
            o, "divergence_limit", self.divergence_limit, "state units", allow_zero=False, max_ndim=2))
        object.__setattr__(self, "record_every", _integer(o, "record_every", self.record_every, 1))
        if self.history is not None and not callable(self.history):
            h = np.asarray(self.history, dtype=float)
            if h.ndim not in (1, 2) or not np.all(np.isfinite(h)):
                raise ValueError(f"{o}.history must be a finite state array (n,) or (N, n) or a callable"
                                 f" h(t) -> x, got {brief(self.history)}")
            object.__setattr__(self, "history", h.copy())
        for name in ("dt_growth", "dt_max_factor"):
            v = finite(o, name, getattr(self, name), "-")
            if v < 1.0:
                raise ValueError(f"{o}.{name} must be >= 1 [-], got {brief(v)}")
            object.__setattr__(self, name, v)
        object.__setattr__(self, "hold_steps", _integer(o, "hold_steps", self.hold_steps, 0))
        if not isinstance(self.locate_kinks, (bool, np.bool_)):
            raise ValueError(f"{o}.locate_kinks must be True or False, got {brief(self.locate_kinks)}")
        tol = finite(o, "event_tol", self.event_tol, "-")
        if not 0.0 < tol < 0.5:
            raise ValueError(f"{o}.event_tol must be in (0, 0.5) [fraction of a step], got {brief(tol)}")
        object.__setattr__(self, "event_tol", tol)
        if self.growing and any(a.has_state for a in self.actuators or ()):
            raise ValueError(f"{o}: a growing grid (dt_growth, dt_max_factor > 1) needs actuators without"
                             " lag or rate limit: the explicit step must stay below every time constant,"
                             " use equal steps")

    @property
    def growing(self) -> bool:
        """True when the grid grows (``dt_growth > 1`` and ``dt_max_factor > 1``)."""
        return self.dt_growth > 1.0 and self.dt_max_factor > 1.0

    @property
    def nodes(self) -> np.ndarray:
        """The grid nodes [s], ``0 = t_0 < ... < t_K = t_end`` (before the sample instants,
        event and delay breakpoints are merged in)."""
        return step_nodes(self.t_end, self.dt, self.dt_growth, self.dt_max_factor, self.hold_steps)

    @property
    def n_grid(self) -> int:
        """Number of grid intervals (``ceil(t_end / dt)`` with equal steps; the last may be shorter)."""
        if not self.growing:
            return max(1, math.ceil(self.t_end / self.dt - 1e-9))
        return len(self.nodes) - 1


@dataclass(frozen=True)
class SaturationSummary:
    """Time one actuator spent at its limits (one run, or N runs as arrays).

    Attributes
    ----------
    input_name : str
    position_time : float or ndarray (N,)
        Total time [s] during which the command exceeded the deflection limit.
    rate_time : float or ndarray (N,)
        Total time [s] during which the actuator moved at its rate limit.
    position_intervals, rate_intervals : tuple of (float, float)
        ``(start, end)`` [s] of each saturated interval; for N runs, one such
        tuple per run.

    Notes
    -----
    The state of saturation is evaluated at the start of each integration
    step, so times are resolved to the step ``dt``, or to the located
    position-limit crossings under continuous control
    (:attr:`SimulationSpec.locate_kinks`).
    """

    input_name: str
    position_time: float | np.ndarray
    rate_time: float | np.ndarray
    position_intervals: tuple
    rate_intervals: tuple

    def run(self, i: int) -> "SaturationSummary":
        """Run ``i`` of a summary of N runs, as a single-run summary."""
        if np.ndim(self.position_time) == 0:
            raise ValueError("run(i) needs a summary of N runs; this is a single run")
        return SaturationSummary(self.input_name, float(self.position_time[i]), float(self.rate_time[i]),
                                 self.position_intervals[i], self.rate_intervals[i])


Policy = Callable[[float, np.ndarray], np.ndarray]

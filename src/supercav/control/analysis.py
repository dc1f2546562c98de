"""Open-loop analysis and closed-loop step responses with their metrics (the paper's Figs. 1 and 2).

Step metrics are those of :func:`supercav.simulate.metrics.step_info` (MATLAB ``stepinfo``,
python-control ``step_info``) with the exact DC gain ``-A_cl^-1 B`` as the steady state.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg

from supercav._validate import brief
from supercav.control.core import Controllability, controllability
from supercav.simulate.linear import first_crossing, step_response
from supercav.simulate.metrics import exact_step_info
from supercav.simulate.response import TimeResponse

__all__ = ["OpenLoop", "open_loop", "ClosedLoopSteps", "closed_loop_steps", "time_unit", "STEP_T_END_FACTOR",
           "FrozenTimeStability", "frozen_time_stability", "GROWTH_LIMIT", "FAST_TIME_CONSTANTS",
           "sampled_closed_loop", "sampled_period_limit"]

#: Closed-loop step window ``STEP_T_END_FACTOR / min|Re(pole)|`` [s]: about 2.5 settling times of the
#: slowest mode.
STEP_T_END_FACTOR = 10.0


def sampled_closed_loop(A, B, K, period: float, delay_samples: int = 0) -> np.ndarray:
    """Transition matrix of ``u = -K x`` through a zero-order hold of period ``period`` [s], exactly.

    ``x[k+1] = Phi x[k] + Gamma u[k]`` with ``[[Phi, Gamma], [0, I]] = expm([[A, B], [0, 0]] T)`` (Franklin,
    Powell and Workman, *Digital Control of Dynamic Systems*, 3rd ed., sec. 4.3).  With ``delay_samples = 1``
    the control computed from ``x[k]`` is applied at ``k + 1`` (one sample of computation): the state is
    ``(x[k], u[k])`` and ``u[k+1] = -K x[k]``.  The loop is stable when every eigenvalue has modulus < 1.
    """
    A, B, K = (np.atleast_2d(np.asarray(a, dtype=float)) for a in (A, B, K))
    n, m = B.shape
    if delay_samples not in (0, 1):
        raise ValueError(f"delay_samples must be 0 or 1, got {brief(delay_samples)}")
    if not (period > 0 and math.isfinite(period)):
        raise ValueError(f"sample period must be > 0 [s], got {brief(period)}")
    M = np.zeros((n + m, n + m))
    M[:n, :n], M[:n, n:] = A, B
    E = scipy.linalg.expm(M * period)
    Phi, Gam = E[:n, :n], E[:n, n:]
    if delay_samples == 0:
        return Phi - Gam @ K
    return np.block([[Phi, Gam], [-K, np.zeros((m, m))]])


def sampled_period_limit(A, B, K, delay_samples: int = 0, *, rtol: float = 1e-9) -> float:
    """The longest sample period [s] up to which ``u = -K x`` through a zero-order hold stays stable.

    The continuous loop ``A - B K`` must be stable: the sampled loop is then stable for short periods, and
    the limit is the first period at which an eigenvalue of :func:`sampled_closed_loop` reaches the unit
    circle, found on a logarithmic scan (8 points per octave from ``1e-6 / max|pole|``; for a loop already
    unstable there, halving down to ``1e-14 / max|pole|``) and bisected to ``rtol``.  The minimum control rate
    is its inverse.  ``inf`` when no period up to ``1e6 / min|pole|`` destabilises the loop; a ``ValueError``
    when none down to the rounding level keeps it stable.
    """
    A, B, K = (np.atleast_2d(np.asarray(a, dtype=float)) for a in (A, B, K))
    poles = np.linalg.eigvals(A - B @ K)
    if not np.all(poles.real < 0):
        raise ValueError("the continuous closed loop A - B K is not stable: no sample period keeps it stable")

    def unstable(T):
        return np.max(np.abs(np.linalg.eigvals(sampled_closed_loop(A, B, K, T, delay_samples)))) >= 1.0

    lo = 1e-6 / np.max(np.abs(poles))
    if unstable(lo):  # a loop damped below ~ omega T: the limit is shorter than the scan's start, scanned down
        floor = 1e-14 / np.max(np.abs(poles))
        hi = lo
        while unstable(lo):
            if lo <= floor:
                zeta = float(np.min(-poles.real / np.abs(poles)))
                raise ValueError(f"no sample period keeps the loop stable down to T = {lo:.3g} s (1e-14 of the fastest "
                                 f"closed-loop time constant): the least damping ratio of A - B K, {zeta:.3g}, leaves "
                                 "no margin for the lag of a zero-order hold")
            hi, lo = lo, lo / 2.0
        while hi - lo > rtol * hi:
            mid = 0.5 * (lo + hi)
            lo, hi = (lo, mid) if unstable(mid) else (mid, hi)
        return float(lo)
    top = 1e6 / np.min(np.abs(poles))
    while lo < top:
        hi = lo * 2.0 ** 0.125
        if unstable(hi):
            while hi - lo > rtol * hi:
                mid = 0.5 * (lo + hi)
                lo, hi = (lo, mid) if unstable(mid) else (mid, hi)
            return float(lo)
        lo = hi
    return math.inf


def time_unit(t_end: float) -> tuple[str, float]:
    """Plot/report unit for a time span: ``("s", 1)``, ``("ms", 1e3)`` or ``("us", 1e6)``."""
    if t_end >= 1.0:
        return "s", 1.0
    if t_end >= 1e-3:
        return "ms", 1e3
    return "us", 1e6


@dataclass(frozen=True)
class OpenLoop:
    """Open-loop analysis of a linear model (the paper's Fig. 1)."""

    eigenvalues: np.ndarray
    controllability: Controllability
    response: TimeResponse
    crossing_level: float
    t_reach: dict  # state name -> first time [s] |x| reaches crossing_level, or None


def _named(model, what: str):
    """``(A, B, state_names, input_names)`` of one linear model (:class:`supercav.linearization.LinearModel`)."""
    if not all(hasattr(model, k) for k in ("A", "B", "state_names", "input_names")):
        raise ValueError(f"{what} needs a LinearModel (A, B and the names of their states and inputs), got "
                         f"{type(model).__name__}; for bare matrices: LinearModel(A, B, state_names, input_names)")
    A, B = np.asarray(model.A, dtype=float), np.asarray(model.B, dtype=float)
    if A.ndim != 2:
        raise ValueError(f"{what} needs one linear model, not a batch of {A.shape[0]}")
    return A, B, tuple(model.state_names), tuple(model.input_names)


def open_loop(model, *, step, t_end: float = 1.2, level: float = 1e30, samples: int = 1201) -> OpenLoop:
    """Eigenvalues, controllability and the exact response to a step of all inputs.

    Parameters
    ----------
    model : LinearModel
        One linear model: ``A``, ``B`` and the names of their states and inputs.
    step : array_like, shape (m,)
        Input step [rad] (the paper's Fig. 1: 1 deg on both surfaces).
    t_end : float
        Simulated time [s] (Fig. 1: 1.2 s).
    level : float
        Threshold for the first-crossing times (the paper: 1e30).
    """
    A, B, state_names, input_names = _named(model, "open_loop")
    step = np.asarray(step, dtype=float)
    t = np.linspace(0.0, t_end, samples)
    resp = step_response(A, B, step, t, state_names=state_names, input_names=input_names)
    reach = {name: first_crossing(A, B, step, i, level, t_end) for i, name in enumerate(state_names)}
    return OpenLoop(eigenvalues=np.linalg.eigvals(A), controllability=controllability(A, B), response=resp,
                    crossing_level=level, t_reach=reach)


@dataclass(frozen=True)
class ClosedLoopSteps:
    """Unit-step responses of ``A - B K`` to each input ``v`` of ``u = -K x + v`` (Fig. 2)."""

    A_cl: np.ndarray
    poles: np.ndarray
    responses: dict  # input name -> TimeResponse
    metrics: dict  # (state, input) -> StepInfo
    dc_gain: np.ndarray  # (n, m)
    t_end: float


def closed_loop_steps(model, K, *, t_end: float | None = None, samples: int = 2001) -> ClosedLoopSteps:
    """Closed-loop unit steps and their metrics (per rad of the input) of ``model`` (:class:`LinearModel`) under
    ``u = -K x + v``.

    ``t_end`` defaults to :data:`STEP_T_END_FACTOR` ``/ min|Re(pole)|``.
    """
    A, B, state_names, input_names = _named(model, "closed_loop_steps")
    Acl = A - B @ np.asarray(K, dtype=float)
    poles = np.linalg.eigvals(Acl)
    if np.any(poles.real >= 0):
        raise ValueError(f"closed loop is not asymptotically stable (poles {poles}); no step metrics")
    if t_end is None:
        t_end = STEP_T_END_FACTOR / float(np.min(np.abs(poles.real)))
    t = np.linspace(0.0, t_end, samples)
    dc = -np.linalg.solve(Acl, B)
    responses, metrics = {}, {}
    for j, name in enumerate(input_names):
        e = np.zeros(B.shape[1])
        e[j] = 1.0
        r = step_response(Acl, B, e, t, state_names=state_names, input_names=input_names)
        responses[name] = r
        for i, s in enumerate(state_names):
            c = np.zeros(A.shape[0])
            c[i] = 1.0
            metrics[(s, name)] = exact_step_info(Acl, B[:, j], c, t_end=t_end)
    return ClosedLoopSteps(A_cl=Acl, poles=poles, responses=responses, metrics=metrics, dc_gain=dc, t_end=t_end)


# -- frozen-time stability of a slowly varying closed loop (a speed ramp) -------------------------------

#: Growth of a frozen-time mode over the judged horizon above which it counts as unstable [-]: its
#: time to double amplitude is shorter than the horizon (:func:`frozen_time_stability`).
GROWTH_LIMIT = 2.0
#: The judged horizon is at least this many time constants ``1 / max|pole|`` of the fastest closed-loop
#: mode (:func:`frozen_time_stability`).
FAST_TIME_CONSTANTS = 1000.0


@dataclass(frozen=True)
class FrozenTimeStability:
    """The verdict on the frozen-time closed loops along a path of operating points.

    Attributes
    ----------
    stable : bool
        No frozen-time pole has ``Re(p) > tolerance``.
    strictly_stable : bool
        Every frozen-time pole has ``Re(p) < 0`` (the textbook test, which a neutral mode fails).
    tolerance : float
        [rad/s]: ``ln(GROWTH_LIMIT) / horizon``.
    horizon : float
        [s]: ``max(duration, FAST_TIME_CONSTANTS / max|p|)``.
    deciding : dict
        The pole with the largest real part over the path: ``pole`` ``[re, im]`` [rad/s], the ``point``
        (index) and its ``label`` (e.g. the speed and sigma), ``state`` (the state of largest
        participation), ``growth_over_horizon`` ``exp(Re(p) horizon)`` [-], ``time_to_double_s`` (None
        unless ``Re(p) > 0``), ``time_constant_s`` ``1 / |Re(p)|`` (None at 0).
    message : str
        One line: the verdict and the pole that decides it.
    """

    stable: bool
    strictly_stable: bool
    tolerance: float
    horizon: float
    deciding: dict
    message: str

    def as_dict(self) -> dict:
        """JSON-ready."""
        return {"stable": self.stable, "strictly_stable": self.strictly_stable, "tolerance_rad_s": self.tolerance,
                "horizon_s": self.horizon, "growth_limit": GROWTH_LIMIT,
                "fast_time_constants": FAST_TIME_CONSTANTS, "deciding": dict(self.deciding), "message": self.message}


def _participation(A):
    """Eigenvalues of ``A`` and the participation factors ``|l_ik r_ik|`` (columns normalised to sum 1)."""
    lam, L, R = scipy.linalg.eig(A, left=True, right=True)
    P = np.abs(np.conj(L) * R)
    P /= np.maximum(P.sum(axis=0, keepdims=True), np.finfo(float).tiny)
    return lam, P


def frozen_time_stability(A_cl, duration: float, state_names, labels=None) -> FrozenTimeStability:
    """Judge the frozen-time closed loops ``A_cl[k]`` of a slowly varying system over ``duration``.

    Parameters
    ----------
    A_cl : array_like, shape (P, n, n)
        Closed-loop matrices ``A - B K`` at the ``P`` points of the path (e.g. the pieces of a speed ramp).
    duration : float
        Time spent on the path [s], > 0.
    state_names : sequence of str
    labels : sequence of str, optional
        How to name each point in the message (e.g. ``"speed 118.1 m/s, sigma 0.02"``).

    Returns
    -------
    FrozenTimeStability

    Notes
    -----
    A pole counts as unstable when its mode grows by more than :data:`GROWTH_LIMIT` = 2 (its time to
    double amplitude, ``ln 2 / Re(p)``, is shorter than the horizon) within the horizon
    ``H = max(duration, FAST_TIME_CONSTANTS / max|p|)``, i.e. when ``Re(p) > ln 2 / H``.

    Why not ``Re(p) < 0``: a model with states that are not fed back has neutral or nearly neutral
    modes (the depth ``z`` integrates the heave, exactly 0; the pitch attitude of a ``(w, q)`` design
    drifts at about 1e-5 rad/s on the paper's vehicle, on either side of 0 with the speed).  The
    strict test calls a mode at +2e-5 rad/s, a time constant of 14 hours, an instability, while the
    same run ends within 3e-8 m/s of trim.  Over the horizon such a mode changes a deviation by the
    factor ``exp(Re(p) H)`` (1.00002 over a 1 s ramp): it cannot decide the outcome of the run, and
    grows no faster than rounding would show.  A mode that doubles within the horizon does, and is
    called unstable whatever its size: time to double is the measure of handling-qualities
    specifications for slow divergent modes (the spiral mode of MIL-F-8785C).

    Why the floor of ``FAST_TIME_CONSTANTS`` time constants of the fastest mode: a ramp much shorter
    than the loop's time scales would otherwise hide a mode that grows at a rate comparable to the
    loop's own (a 10 ms ramp and a pole at +50 rad/s: growth 1.6).  With the floor, a pole counts as
    unstable when ``Re(p) > ln 2 / 1000 * max|p|`` (7e-4 of the bandwidth) even on a short ramp, and
    the frozen-time approximation itself needs a path slow beside the loop's dynamics.

    Examples
    --------
    >>> A = np.array([[[-10.0, 0.0], [0.0, 2e-5]]])
    >>> v = frozen_time_stability(A, 1.0, ("a", "b"))
    >>> v.stable, v.strictly_stable, v.deciding["state"]
    (True, False, 'b')
    >>> frozen_time_stability(A, 14 * 3600.0, ("a", "b")).stable
    False
    """
    A = np.asarray(A_cl, dtype=float)
    if A.ndim == 2:
        A = A[None]
    duration = float(duration)
    if not (np.isfinite(duration) and duration > 0):
        raise ValueError(f"frozen_time_stability: duration must be > 0 [s], got {brief(duration)}")
    names = tuple(state_names)
    best = None
    fastest = 0.0
    for k in range(A.shape[0]):
        lam, P = _participation(A[k])
        fastest = max(fastest, float(np.max(np.abs(lam))))
        i = int(np.argmax(lam.real))
        if best is None or lam.real[i] > best[1].real:
            best = (k, complex(lam[i]), names[int(np.argmax(P[:, i]))])
    horizon = max(duration, FAST_TIME_CONSTANTS / fastest) if fastest > 0 else duration
    tol = math.log(GROWTH_LIMIT) / horizon
    k, p, state = best
    label = labels[k] if labels is not None else f"point {k}"
    stable = p.real <= tol
    growth = math.exp(min(p.real * horizon, 700.0))
    deciding = {"pole": [p.real, p.imag], "point": k, "label": label, "state": state,
                "growth_over_horizon": growth,
                "time_to_double_s": (math.log(2.0) / p.real) if p.real > 0 else None,
                "time_constant_s": (1.0 / abs(p.real)) if p.real != 0 else None}
    how = (f"largest Re(pole) {p.real:+.3g} rad/s ({state} mode, at {label}): "
           + (f"time to double {_duration(math.log(2.0) / p.real)}, " if p.real > 0 else "")
           + f"growth x{growth:.6g} over {horizon:.4g} s")
    if stable:
        message = (f"stable: no frozen-time pole doubles within {horizon:.4g} s (Re(p) <= {tol:.3g} rad/s); " + how)
    else:
        message = f"NOT stable: a frozen-time pole doubles within {horizon:.4g} s (Re(p) > {tol:.3g} rad/s); " + how
    return FrozenTimeStability(stable=bool(stable), strictly_stable=bool(p.real < 0), tolerance=tol,
                               horizon=horizon, deciding=deciding, message=message)


def _duration(seconds: float) -> str:
    if seconds >= 7200:
        return f"{seconds / 3600:.3g} h"
    if seconds >= 120:
        return f"{seconds / 60:.3g} min"
    return f"{seconds:.3g} s"

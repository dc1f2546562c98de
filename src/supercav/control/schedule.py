"""Gain schedule over speed and cavitation number (``supercav schedule``).

On a grid of operating points ``speeds x sigmas`` the model is trimmed and linearized
(one batched model, :func:`linear_grid`), and at every point a design is made on the feedback states: robust
pole placement of the nominal closed-loop poles by :func:`supercav.control.placement.place_batch`
(``place``, default) or an LQR with the Bryson's-rule weights of
:func:`supercav.control.core.bryson_weights` (``lqr``).  The gains are interpolated
bilinearly in ``(speed, sigma)``, held at the edge values outside the grid, and checked
at the cell midpoints (off the grid): closed-loop poles of the interpolated gain on
the model linearized there, against the requested poles.

The schedule file (TOML) holds ``speeds``, ``sigmas``, ``feedback_states`` and
``gains[i][j]`` (the ``m x n_fb`` gain at ``speeds[i], sigmas[j]``); ``supercav
montecarlo --controller schedule.toml`` evaluates every sample with the gain scheduled
at its own speed and cavitation number.

:func:`ramp_check` (``supercav schedule --ramp A:B:T``) checks the schedule on the
nonlinear model while the operating speed changes from ``A`` to ``B`` over ``T`` seconds;
``supercav simulate`` with ``[simulation] controller = "schedule"`` flies it at one
operating point with the gain re-evaluated at the current speed.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np

from supercav._validate import brief, collecting
from supercav.control.core import bryson_weights, lqr
from supercav.control.placement import match_poles, place_batch, pole_error
from supercav.eom import INPUT_NAMES, PitchModel
from supercav.linearization import linearize
from supercav.simulate.closedloop import gain_product
from supercav.trimming import trim

__all__ = ["GainSchedule", "ScheduleResult", "build_schedule", "schedule_from_data", "linear_grid",
           "ScheduledStateFeedback"]


def _cell(grid, v):
    g = np.asarray(grid, dtype=float)
    if g.size == 1:
        return np.zeros(np.shape(v), dtype=int), np.zeros(np.shape(v))
    i = np.clip(np.searchsorted(g, v, side="right") - 1, 0, g.size - 2)
    t = np.clip((v - g[i]) / (g[i + 1] - g[i]), 0.0, 1.0)  # held at the edge outside the grid
    return i, t


@dataclass(frozen=True)
class GainSchedule:
    """Gains on a ``speeds x sigmas`` grid, bilinear in between, held at the edges.

    Attributes
    ----------
    speeds : tuple of float
        [m/s], increasing.
    sigmas : tuple of float
        [-], increasing.
    feedback_states : tuple of str
    gains : ndarray, shape (S, G, m, n_fb)
        [rad per state unit].
    """

    speeds: tuple
    sigmas: tuple
    feedback_states: tuple
    gains: np.ndarray = field(compare=False)

    def __post_init__(self):
        g = np.asarray(self.gains, dtype=float)
        shape = (len(self.speeds), len(self.sigmas), len(INPUT_NAMES), len(self.feedback_states))
        if g.shape != shape:
            raise ValueError(f"gain schedule: gains must have the shape {shape} (speeds x sigmas x inputs x "
                             f"feedback states), got {g.shape}")
        if not np.all(np.isfinite(g)):
            bad = tuple(int(k) for k in np.argwhere(~np.isfinite(g))[0])
            raise ValueError(f"gain schedule: gains must be finite, got {brief(g[bad].item())} at index {bad} "
                             "(speed, sigma, input, feedback state)")
        for name in ("speeds", "sigmas"):
            v = np.asarray(getattr(self, name), dtype=float)
            if v.size == 0 or np.any(np.diff(v) <= 0):
                raise ValueError(f"gain schedule: {name} must be a non-empty increasing list")
        object.__setattr__(self, "gains", g)

    def gain_at(self, speed, sigma) -> np.ndarray:
        """Interpolated gains over the feedback states, shape ``(N, m, n_fb)``."""
        speed = np.atleast_1d(np.asarray(speed, dtype=float))
        sigma = np.atleast_1d(np.asarray(sigma, dtype=float))
        i, ts = _cell(self.speeds, speed)
        j, tg = _cell(self.sigmas, sigma)
        i1 = np.minimum(i + 1, len(self.speeds) - 1)
        j1 = np.minimum(j + 1, len(self.sigmas) - 1)
        G = self.gains
        ts, tg = ts[:, None, None], tg[:, None, None]
        return ((1 - ts) * (1 - tg) * G[i, j] + ts * (1 - tg) * G[i1, j] + (1 - ts) * tg * G[i, j1]
                + ts * tg * G[i1, j1])

    def full_gain_at(self, speed, sigma, state_names) -> np.ndarray:
        """Interpolated gains over all states ``state_names``, shape ``(N, m, n)`` (zeros elsewhere)."""
        Kf = self.gain_at(speed, sigma)
        K = np.zeros((Kf.shape[0], Kf.shape[1], len(state_names)))
        K[:, :, [list(state_names).index(s) for s in self.feedback_states]] = Kf
        return K


def schedule_from_data(data: dict, source: str = "schedule") -> GainSchedule:
    """A :class:`GainSchedule` from the parsed schedule file."""
    try:
        return GainSchedule(tuple(float(v) for v in data["speeds"]), tuple(float(v) for v in data["sigmas"]),
                            tuple(str(s) for s in data["feedback_states"]), np.array(data["gains"], dtype=float))
    except KeyError as exc:
        raise ValueError(f"{source}: a gain schedule needs speeds, sigmas, feedback_states and gains "
                         f"(missing {exc})") from None
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{source}: {exc}") from None


@dataclass(frozen=True)
class ScheduleResult:
    """A gain schedule and its off-grid check."""

    schedule: GainSchedule
    controller: str
    target_poles: np.ndarray
    grid_pole_error: np.ndarray  # (S, G) relative pole error of each grid design
    grid_cond: np.ndarray  # (S, G) kappa_2(X) (place) or nan (lqr)
    checks: dict


def linear_grid(vehicle, op, speeds, sigmas, fb):
    """Trim and linearize ``vehicle`` at every ``(speed, sigma)`` pair at once (one batched model).

    Returns ``(A, B, state_names)`` on the states ``fb`` (shapes (P, n_fb, n_fb), (P, n_fb, m));
    ``ValueError`` naming the first point that cannot be analysed.
    """
    speeds = np.asarray(speeds, dtype=float)
    sigmas = np.asarray(sigmas, dtype=float)
    ops = dataclasses.replace(op, speed=speeds, sigma=sigmas)
    with collecting() as col:
        pm = PitchModel(vehicle, ops)
    reasons = col.reasons(speeds.size)
    if np.any(reasons != ""):
        k = int(np.flatnonzero(reasons != "")[0])
        raise ValueError(f"{int(np.sum(reasons != ''))} grid point(s) cannot be analysed, e.g. speed "
                         f"{speeds[k]:g} m/s, sigma {sigmas[k]:g}: {reasons[k]}")
    with collecting() as col:
        tp = trim(pm)
    reasons = col.reasons(speeds.size)
    if np.any(reasons != ""):
        k = int(np.flatnonzero(reasons != "")[0])
        raise ValueError(f"no trim at speed {speeds[k]:g} m/s, sigma {sigmas[k]:g}: {reasons[k]}")
    lm = linearize(tp).reduced(fb)
    return lm.A, lm.B, tp.model.state_names


def build_schedule(vehicle, op, nominal, speeds, sigmas, controller: str = "place", *, poles=None, Q=None,
                   R=None) -> ScheduleResult:
    """Design a gain schedule on the ``speeds x sigmas`` grid of a vehicle.

    Parameters
    ----------
    vehicle, op : Vehicle, OperatingPoint
        The vehicle (without cavity memory) and its nominal operating point.
    nominal : Controller
        The nominal design at ``op``: its feedback states, and for ``"place"`` without ``poles`` its
        closed-loop poles, are requested at every grid point.
    speeds, sigmas : array_like
        Grid [m/s], [-], increasing.
    controller : {"place", "lqr"}
        Design at each grid point: robust placement of the requested poles (:func:`place_batch`) or an
        LQR.
    poles : array_like of complex, optional
        The poles placed at every grid point [rad/s], one per feedback state (default: the nominal
        closed loop's on the feedback states).
    Q, R : array_like, optional
        LQR weights on the feedback states and the inputs (default: Bryson's rule,
        :func:`supercav.control.core.bryson_weights`).
    """
    if controller not in ("place", "lqr"):
        raise ValueError(f"schedule --controller must be 'place' or 'lqr', got {brief(controller)}")
    speeds = np.asarray(speeds, dtype=float)
    sigmas = np.asarray(sigmas, dtype=float)
    fb = nominal.feedback_states
    vehicle = vehicle.without_cavity_memory()
    S, G = len(speeds), len(sigmas)
    A, B, names = linear_grid(vehicle, op, np.repeat(speeds, G), np.tile(sigmas, S), fb)
    m, nf = B.shape[2], len(fb)
    if poles is not None:
        target = np.asarray(poles, dtype=complex).ravel()
        if target.size != nf:
            raise ValueError(f"schedule: {target.size} poles requested for {nf} feedback states {tuple(fb)}")
    else:
        A0, B0, _ = linear_grid(vehicle, op, np.array([op.speed]), np.array([op.sigma]), fb)
        target = np.linalg.eigvals(A0[0] - B0[0] @ nominal.feedback_gain)
    if controller == "place":
        res = place_batch(A, B, np.tile(target, (S * G, 1)))
        K, err, cond = res.K, res.pole_error, res.cond_X
    else:
        Qb, Rb = bryson_weights(fb, m)
        Q = Qb if Q is None else np.asarray(Q, dtype=float)
        R = Rb if R is None else np.asarray(R, dtype=float)
        if Q.shape != (nf, nf) or R.shape != (m, m):
            raise ValueError(f"schedule: LQR weights must be {nf}x{nf} (Q) and {m}x{m} (R)")
        K = np.array([lqr(A[k], B[k], Q, R).K for k in range(S * G)])
        err, cond = np.full(S * G, np.nan), np.full(S * G, np.nan)
    sched = GainSchedule(tuple(speeds.tolist()), tuple(sigmas.tolist()), tuple(fb), K.reshape(S, G, m, nf))
    # off-grid check at the cell midpoints (along the single axis when the other has one point)
    ms = 0.5 * (speeds[1:] + speeds[:-1]) if S > 1 else speeds
    mg = 0.5 * (sigmas[1:] + sigmas[:-1]) if G > 1 else sigmas
    checks = {"points": 0}
    if S > 1 or G > 1:
        cs, cg = np.repeat(ms, len(mg)), np.tile(mg, len(ms))
        Ac, Bc, _ = linear_grid(vehicle, op, cs, cg, fb)
        Ki = sched.gain_at(cs, cg)
        poles = np.linalg.eigvals(Ac - Bc @ Ki)
        tgt = np.tile(target, (cs.size, 1))
        perr = pole_error(match_poles(poles, tgt), tgt) if controller == "place" else np.full(cs.size, np.nan)
        checks = {"points": int(cs.size), "speeds": cs.tolist(), "sigmas": cg.tolist(),
                  "stable": np.all(poles.real < 0, axis=1).tolist(), "abscissa": poles.real.max(axis=1).tolist(),
                  "pole_error_vs_target": perr.tolist(),
                  "all_stable": bool(np.all(poles.real < 0))}
    return ScheduleResult(sched, controller, target, np.asarray(err).reshape(S, G), np.asarray(cond).reshape(S, G),
                          checks)


class ScheduledStateFeedback:
    """``u = u_trim - K(speed, sigma) (x - x_trim)`` with the gain of a schedule at the current speed.

    Parameters
    ----------
    schedule : GainSchedule
    x_trim, u_trim : ndarray, shape (n,), (m,) or (N, n), (N, m)
        Trim reference [state units], [rad] (one per run for a batch of runs).
    state_names : tuple of str
    speed, sigma : float or ndarray (N,)
        Operating speed [m/s] (used when the model has no ``u`` state) and cavitation number [-].

    Notes
    -----
    The scheduling variable is the measured speed state ``u`` when the model has one
    (dynamic speed), else the operating speed; sigma is the operating point's (the model
    holds it constant).  The gain is bilinear in ``(speed, sigma)`` and held at the edge
    values outside the grid (:meth:`GainSchedule.gain_at`).  A batched policy
    (:mod:`supercav.simulate.closedloop.policies`): called on states ``(N, n)`` it
    interpolates the gain of each run at its own measured speed and accumulates the product
    column by column, so a run's command does not depend on its batch.
    """

    batched = True

    def __init__(self, schedule, x_trim, u_trim, state_names, speed, sigma):
        names = tuple(state_names)
        unknown = [s for s in schedule.feedback_states if s not in names]
        if unknown:
            raise ValueError(f"gain schedule: feedback states {unknown} are not states of the model {names}")
        self.schedule, self.names = schedule, names
        self.x_trim = np.asarray(x_trim, dtype=float).copy()
        self.u_trim = np.asarray(u_trim, dtype=float).copy()
        self.idx = [names.index(s) for s in schedule.feedback_states]
        self.iu = names.index("u") if "u" in names else None
        self.speed = np.asarray(speed, dtype=float).copy() if np.ndim(speed) else float(speed)
        self.sigma = np.asarray(sigma, dtype=float).copy() if np.ndim(sigma) else float(sigma)

    @property
    def n_runs(self) -> int | None:
        """Number of runs of the per-run data, or None when everything is shared."""
        runs = [np.shape(a)[0] for a, nd in ((self.x_trim, 2), (self.u_trim, 2), (self.speed, 1), (self.sigma, 1))
                if np.ndim(a) == nd]
        return int(runs[0]) if runs else None

    def take(self, idx) -> "ScheduledStateFeedback":
        """The policy of the runs ``idx`` (itself when nothing is per run)."""
        if self.n_runs is None:
            return self
        p = object.__new__(ScheduledStateFeedback)
        p.__dict__.update(self.__dict__)
        for k, nd in (("x_trim", 2), ("u_trim", 2), ("speed", 1), ("sigma", 1)):
            a = getattr(self, k)
            if np.ndim(a) == nd:
                setattr(p, k, a[idx])
        return p

    def speed_of(self, x):
        """The scheduling speed [m/s] at state(s) ``x``: float for one state, (N,) for N."""
        x = np.asarray(x, dtype=float)
        if self.iu is not None:
            return x[..., self.iu] if x.ndim == 2 else float(x[self.iu])
        return np.broadcast_to(self.speed, (x.shape[0],)) if x.ndim == 2 else self.speed

    def __call__(self, t, x) -> np.ndarray:
        x = np.asarray(x, dtype=float)
        if x.ndim == 1:
            return self(t, x[None, :])[0]
        sigma = np.broadcast_to(self.sigma, (x.shape[0],))
        K = self.schedule.gain_at(self.speed_of(x), sigma)
        dx = x[:, self.idx] - self.x_trim[..., self.idx]
        return self.u_trim - gain_product(K, dx)

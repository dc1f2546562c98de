"""Exact responses of linear models, for one model or N at once.

``dx/dt = A x + B u`` with a constant input ``u`` from ``t = 0`` is evaluated in closed form from the
eigen-decomposition ``A = V diag(lambda) V^-1``:

.. math::

    x(t) = V\\left[e^{\\Lambda t} V^{-1} x_0 + \\varphi(\\Lambda t)\\, t\\, V^{-1} B u\\right],
    \\qquad \\varphi(z) = (e^z - 1)/z

(``expm1`` keeps ``phi`` exact near ``lambda t = 0``), so growth to 1e30 and beyond (the paper's
Fig. 1) is exact to rounding; there is no time stepping to overflow or to accumulate error.  Where
``V`` is too ill-conditioned (a nearly defective matrix, :data:`EIG_COND_LIMIT`) the matrix exponential
of the augmented system ``[[A, B u], [0, 0]]`` is used instead (:func:`scipy.linalg.expm`).  ``A``
may carry a leading sample axis ``(N, n, n)``: every model is evaluated by the same code, row by row.
"""

from __future__ import annotations

import math

import numpy as np
import scipy.linalg as sla
from scipy.optimize import brentq

from supercav._validate import brief, finite_array
from supercav.simulate.response import TimeResponse

__all__ = ["step_values", "step_response", "first_crossing", "EIG_COND_LIMIT"]

#: Largest condition number of the eigenvector matrix for which a response is evaluated from the
#: eigen-decomposition; beyond it that model goes through the matrix exponential.
EIG_COND_LIMIT = 1e8


def _phi_t(lam, t):
    """``(exp(lam t) - 1) / lam`` for arrays ``lam`` (..., n, 1) and ``t`` (..., 1, T); ``t`` where ``lam = 0``."""
    z = lam * t
    small = lam == 0
    return np.where(small, t, np.expm1(z) / np.where(small, 1.0, lam))


def _expm_values(A, b, x0, W, t):
    """Rows ``W x(t)`` by the matrix exponential of the augmented system, one model: (k, T)."""
    n = A.shape[0]
    M = np.zeros((n + 1, n + 1))
    M[:n, :n] = A
    M[:n, n] = b
    z0 = np.append(x0, 1.0)
    return np.array([W @ (sla.expm(M * ti) @ z0)[:n] for ti in t]).T


def step_values(A, b, t, *, W=None, x0=None) -> np.ndarray:
    """Exact ``y(t) = W x(t)`` of ``dx/dt = A x + b``, ``x(0) = x0``: one model or N.

    Parameters
    ----------
    A : ndarray, shape (n, n) or (N, n, n)
    b : ndarray, shape (n,) or (N, n)
        Constant forcing ``B u`` [state units / s].
    t : ndarray, shape (T,) or (N, T)
        Times [s], >= 0 (a grid per model, or one shared).
    W : ndarray, shape (k, n), optional
        Output rows (default: the identity, every state).
    x0 : ndarray, shape (n,) or (N, n), optional
        Initial state (default 0).

    Returns
    -------
    ndarray, shape (k, T) or (N, k, T)
    """
    A = np.asarray(A, dtype=float)
    one = A.ndim == 2
    A3 = A[None] if one else A
    N, n = A3.shape[0], A3.shape[1]
    b2 = np.broadcast_to(np.asarray(b, dtype=float), (N, n))
    t2 = np.broadcast_to(np.asarray(t, dtype=float), (N, np.shape(t)[-1]))
    W = np.eye(n) if W is None else np.asarray(W, dtype=float)
    x02 = None if x0 is None else np.broadcast_to(np.asarray(x0, dtype=float), (N, n))
    lam, V = np.linalg.eig(A3)
    with np.errstate(all="ignore"):
        cond = np.linalg.cond(V)
    ok = np.isfinite(cond) & (cond < EIG_COND_LIMIT)
    Vs = np.where(ok[:, None, None], V, np.eye(n))
    c1 = np.linalg.solve(Vs, b2[:, :, None].astype(complex))[:, :, 0]       # V^-1 b
    WV = np.einsum("kn,Nnj->Nkj", W.astype(complex), Vs)                     # W V
    with np.errstate(over="ignore", invalid="ignore"):
        y = np.einsum("Nkj,Nj,NjT->NkT", WV, c1, _phi_t(lam[:, :, None], t2[:, None, :])).real
        if x02 is not None:
            c0 = np.linalg.solve(Vs, x02[:, :, None].astype(complex))[:, :, 0]
            y = y + np.einsum("Nkj,Nj,NjT->NkT", WV, c0, np.exp(lam[:, :, None] * t2[:, None, :])).real
    for r in np.flatnonzero(~ok):  # nearly defective: the matrix exponential
        y[r] = _expm_values(A3[r], b2[r], np.zeros(n) if x02 is None else x02[r], W, t2[r])
    return y[0] if one else y


def step_response(A, B, u, t, *, x0=None, state_names=None, input_names=None) -> TimeResponse:
    """Exact response of ``dx/dt = A x + B u`` to a constant input from ``t = 0`` (one model or N).

    Parameters
    ----------
    A : array_like, shape (n, n) or (N, n, n)
    B : array_like, shape (n, m) or (N, n, m)
    u : array_like, shape (m,)
        Input step [input units, e.g. rad].
    t : array_like, shape (T,)
        Times [s], >= 0, shared by all models.
    x0 : array_like, shape (n,) or (N, n), optional
        Initial state (default 0).

    Returns
    -------
    TimeResponse
        ``x`` of shape (T, n), or (N, T, n) for N models.

    Examples
    --------
    >>> r = step_response([[-1.0]], [[1.0]], [1.0], [0.0, 1.0])
    >>> round(float(r.x[1, 0]), 12)
    0.632120558829
    """
    A = finite_array("A", A)
    B = finite_array("B", B)
    u = finite_array("u", u, ndim=1)
    t = finite_array("t", t, ndim=1)
    if A.ndim not in (2, 3) or A.shape[-1] != A.shape[-2] or B.ndim != A.ndim or B.shape[-2] != A.shape[-1] \
            or B.shape[-1] != u.size:
        raise ValueError(f"step_response: A (n, n), B (n, m) and u (m,) (or with a leading sample axis) do not fit: "
                         f"{A.shape}, {B.shape}, {u.shape}")
    if np.any(t < 0):
        raise ValueError("times must be >= 0 [s]")
    n = A.shape[-1]
    x0a = None if x0 is None else finite_array("x0", x0)
    y = step_values(A, B @ u, t, x0=x0a)
    x = np.swapaxes(y, -1, -2)
    ub = np.broadcast_to(u, x.shape[:-1] + (u.size,))
    return TimeResponse(t=t, x=x, state_names=tuple(state_names or (f"x{i}" for i in range(n))),
                        input_names=tuple(input_names or (f"u{j}" for j in range(len(u)))), u=ub,
                        info={"method": "exact (eigen-decomposition; matrix exponential where nearly defective)"})


def first_crossing(A, B, u, index: int, level: float, t_max: float, *, samples: int = 4001):
    """First time [s] at which ``|x_index(t)|`` reaches ``level`` for a step ``u`` from rest.

    The exact response is sampled on ``samples`` equal and ``samples`` geometric points of
    ``[0, t_max]`` (down to ``1e-12 t_max``: the bracket does not depend on the window, however
    long) to bracket the first crossing, which is then refined by Brent's method on the exact
    response (to 1e-14 s relative).  A value that overflows the floating-point range counts as
    beyond the level.  Returns ``None`` when the level is not reached by ``t_max``.
    """
    A = finite_array("A", A, ndim=2)
    B = finite_array("B", B, ndim=2)
    u = finite_array("u", u, ndim=1)
    b = B @ u
    n = A.shape[0]
    W = np.zeros((1, n))
    W[0, index] = 1.0
    t_max = float(t_max)
    if not (math.isfinite(t_max) and t_max > 0):
        raise ValueError(f"first_crossing: t_max must be a finite time > 0 [s], got {brief(t_max)}")
    grid = np.union1d(np.linspace(0.0, t_max, samples), np.geomspace(1e-12 * t_max, t_max, samples))
    with np.errstate(over="ignore", invalid="ignore"):
        vals = np.abs(step_values(A, b, grid, W=W)[0])
    hit = np.nonzero((vals >= level) | ~np.isfinite(vals))[0]
    if hit.size == 0:
        return None
    k = int(hit[0])
    if k == 0:
        return 0.0

    def g(ti):
        with np.errstate(over="ignore", invalid="ignore"):
            v = abs(float(step_values(A, b, np.array([ti]), W=W)[0, 0]))
        if not math.isfinite(v):
            return 1e3   # beyond the floating-point range: beyond any finite level
        return np.log(v + np.finfo(float).tiny) - np.log(level)

    return float(brentq(g, grid[k - 1], grid[k], xtol=1e-15, rtol=1e-14))

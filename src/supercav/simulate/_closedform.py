"""The closed-form step response of a stable linear system and its Newton refinements (rows of N systems).

``y(t) = Re(sum_k q_k (exp(lambda_k t) - 1))`` from the eigen-decomposition, on a uniform grid by powers of
``exp(lambda dt)`` (:func:`modal_grid`) or at given times (:func:`head_values`, :class:`Closed` with the first two
derivatives), and the safeguarded Newton iterations that refine a crossing (:func:`refine_root`) or an extremum
(:func:`refine_extremum`) to rounding.  Private to :mod:`supercav.simulate.metrics`
(:func:`~supercav.simulate.metrics.exact_step_info`).
"""

from __future__ import annotations

import numpy as np

__all__ = ["REFINE_ITERATIONS", "modal_grid", "head_values", "rowsum", "Closed", "refine_root", "refine_extremum",
           "value"]

#: Newton iterations of the refinement (each safeguarded to its bracket; quadratic convergence makes a
#: handful enough for times exact to rounding).
REFINE_ITERATIONS = 8


def modal_grid(lam, r, t):
    """Rows: the response on a uniform grid ``t`` (N, T) starting at 0, by powers of ``exp(lam dt)``.

    ``y = Re(sum_k q_k (E_k - 1))`` with ``q = r / lam`` and ``E_k(t_j) = exp(lam_k dt)^j`` (a cumulative
    product: relative rounding about ``j eps``, far below what bracketing needs; the refinement uses
    ``exp`` itself).
    """
    N, T = t.shape
    q = r / lam
    real = not np.any(lam.imag)  # every mode real: the same products in real arithmetic (the same bits, half the work)
    e = np.exp((lam.real if real else lam) * (t[:, 1] - t[:, 0])[:, None])
    E = np.empty((N, T, lam.shape[1]), dtype=float if real else complex)
    E[:, 0] = 1.0
    np.cumprod(np.broadcast_to(e[:, None, :], (N, T - 1, lam.shape[1])), axis=1, out=E[:, 1:])
    y = np.zeros((N, T))
    for k in range(lam.shape[1]):
        Ek = E[:, :, k]
        if real:
            y += q.real[:, k, None] * (Ek - 1.0)
        else:
            y += q.real[:, k, None] * (Ek.real - 1.0) - q.imag[:, k, None] * Ek.imag
    return y


def head_values(lam, r, t):
    """Rows: the response at the times ``t`` (N, H) by the closed form ``Re(sum_k q_k (exp(lam_k t) - 1))`` (in real
    arithmetic when every mode is real)."""
    q = r / lam
    if not np.any(lam.imag):
        return np.sum(q.real[:, None, :] * np.expm1(lam.real[:, None, :] * t[:, :, None]), axis=2)
    e = np.exp(lam[:, None, :] * t[:, :, None])
    return np.sum((q[:, None, :] * (e - 1.0)).real, axis=2)


def rowsum(a):
    """Sum over the (few) modes of each row, in a fixed order."""
    out = a[:, 0].copy()
    for k in range(1, a.shape[1]):
        out += a[:, k]
    return out


class Closed:
    """The closed-form response of rows at one time each: value and first two derivatives."""

    def __init__(self, lam, r):
        self.real = not np.any(lam.imag)  # every mode real: real arithmetic, the same bits
        self.lam = lam.real if self.real else lam
        self.r = r.real if self.real else r
        self.q = self.r / self.lam

    def terms(self, t, orders=(0, 1, 2), idx=None):
        """Value and derivatives at ``t`` of every row, or of the rows ``idx`` (``t`` then one per row of ``idx``)."""
        lam, r, q = (self.lam, self.r, self.q) if idx is None else (self.lam[idx], self.r[idx], self.q[idx])
        e = np.exp(lam * t[:, None])
        out = []
        for k in orders:
            v = q * (e - 1.0) if k == 0 else r * e if k == 1 else r * e * lam
            out.append(rowsum(v if self.real else v.real))
        return out


def refine_root(cf, level, t0, t1, guess):
    """Rows: root of ``y(t) = level`` in ``[t0, t1]`` (a sign change there), Newton safeguarded by bisection.

    Each pass works on the rows still moving only: a converged row is frozen (its bits do not depend on the
    others) and leaves the passes."""
    a, b = t0.copy(), t1.copy()
    level = np.broadcast_to(np.asarray(level, dtype=float), a.shape)
    fa = cf.terms(a, (0,))[0] - level
    t = np.clip(guess, a, b)
    idx = np.arange(t.size)
    for _ in range(REFINE_ITERATIONS):
        ti, ai, bi, fai = t[idx], a[idx], b[idx], fa[idx]
        f, d = cf.terms(ti, (0, 1), idx)
        f = f - level[idx]
        left = np.sign(f) == np.sign(fai)
        ai, fai = np.where(left, ti, ai), np.where(left, f, fai)
        bi = np.where(left, bi, ti)
        with np.errstate(divide="ignore", invalid="ignore"):
            tn = ti - f / d
        bad = ~np.isfinite(tn) | (tn < ai) | (tn > bi)
        tn = np.where(bad, 0.5 * (ai + bi), tn)
        a[idx], b[idx], fa[idx], t[idx] = ai, bi, fai, tn
        idx = idx[~(np.abs(tn - ti) <= 4 * np.finfo(float).eps * np.abs(ti))]
        if not idx.size:
            break
    return t


def refine_extremum(cf, t0, t1, guess):
    """Rows: stationary point of ``y`` near ``guess`` in ``[t0, t1]`` (Newton on ``y' = 0``), kept only where it
    is inside the bracket; else the guess.  The passes work on the rows still moving only."""
    t = guess.copy()
    idx = np.arange(t.size)
    for _ in range(REFINE_ITERATIONS):
        ti = t[idx]
        d1, d2 = cf.terms(ti, (1, 2), idx)
        with np.errstate(divide="ignore", invalid="ignore"):
            tn = ti - d1 / d2
        tn = np.where(np.isfinite(tn) & (tn > t0[idx]) & (tn < t1[idx]), tn, ti)
        t[idx] = tn
        idx = idx[~(np.abs(tn - ti) <= 4 * np.finfo(float).eps * np.abs(ti))]
        if not idx.size:
            break
    return t


def value(cf, t, deriv=0):
    return cf.terms(t, (deriv,))[0]

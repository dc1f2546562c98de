"""Controllability, robust pole placement, LQR and loop margins; u = -K x (closed loop A - B K).

Robust pole allocation in the sense of Kautsky, Nichols and Van Dooren
[KNV1985]: among the gains that place the requested poles, prefer the one
whose closed-loop eigenvector matrix ``X`` (unit columns) is best conditioned,
``kappa_2(X)`` small, which bounds the sensitivity of the poles to
perturbations of ``A`` and ``B`` (Bauer-Fike).  The engine is
:mod:`supercav.control.placement`.  With ``rank(B) = n`` (the paper's 2-state,
2-input case) every ``X`` is admissible and ``kappa_2(X) = 1`` is reached by a
*normal* closed loop; for ``n = 2`` and a complex pair ``a +- b i`` there are
exactly two, ``[[a, b], [-b, a]]`` and ``[[a, -b], [b, a]]``, both returned and
ranked by ``||K||_F``; for distinct real poles they form a one-parameter family
and the member of least ``||K||_F`` is returned.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import math

import numpy as np
import scipy.linalg as sla

from supercav._validate import brief, finite_array
from supercav.control.placement import Placement
from supercav.control.placement._common import check_real, maxabs

__all__ = ["Controllability", "Placement", "controllability", "closed_loop",
           "normal_form_poles", "LQRResult", "lqr", "LoopMargins", "loop_margins", "bryson_weights",
           "BRYSON_STATE_SCALE", "BRYSON_INPUT_SCALE"]


@dataclass(frozen=True)
class Controllability:
    """Controllability of ``(A, B)``.

    Attributes
    ----------
    rank : int
        Rank of the controllability matrix ``[B, AB, ..., A^(n-1) B]``.
    n : int
    controllable : bool
        True when no eigenvalue of A fails the PBH test.
    cond : float
        2-norm condition number of the column-scaled controllability matrix.
    pbh_margin : float
        ``min_lambda sigma_min([A - lambda I, B]) / ||[A, B]||_2`` over the
        eigenvalues of A: a relative distance to an uncontrollable mode at that
        eigenvalue (0: uncontrollable).
    uncontrollable_modes : list of complex
    """

    rank: int
    n: int
    controllable: bool
    cond: float
    pbh_margin: float
    uncontrollable_modes: list = field(default_factory=list)


def _check_ab(A, B):
    A = finite_array("A", A, ndim=2)
    B = finite_array("B", B)
    if B.ndim == 1:
        B = B[:, None]
    if A.shape[0] != A.shape[1]:
        raise ValueError(f"A must be square, got shape {A.shape}")
    if B.ndim != 2 or B.shape[0] != A.shape[0]:
        raise ValueError(f"B must have {A.shape[0]} rows like A, got shape {B.shape}")
    return A, B


def controllability(A, B, *, tol: float = 1e-10) -> Controllability:
    """Rank, PBH test and a conditioning figure for ``(A, B)``.

    Parameters
    ----------
    A : array_like, shape (n, n)
        Real.
    B : array_like, shape (n, m)
        Real.
    tol : float
        Relative threshold of the PBH test on ``sigma_min([A - lambda I, B])``; >= 0.

    Returns
    -------
    Controllability

    Raises
    ------
    ValueError
        Bad shapes or values, complex A or B, or a bad ``tol``.

    Notes
    -----
    Every figure is relative to the scales of A and B: both are first divided by their
    largest entry, so the rank, the condition number and the PBH margin (computed for the
    scaled pair; eigenvalues reported in the user's units) do not change, up to rounding,
    when A or B is multiplied by a constant, and a controllable system scaled by 1e14 or
    1e-16 stays controllable.  The controllability matrix is built with its columns
    normalised block by block (the rank test is invariant to column scaling), so no power
    of A overflows.

    Examples
    --------
    >>> c = controllability([[0, 1], [0, 0]], [[0], [1]])
    >>> c.controllable, c.rank
    (True, 2)
    """
    A, B = _check_ab(check_real("A", A), check_real("B", B))
    if isinstance(tol, bool) or not isinstance(tol, (int, float, np.integer, np.floating)) or not tol >= 0:
        raise ValueError(f"tol must be a number >= 0 (relative PBH threshold), got {brief(tol)}")
    n = A.shape[0]
    fa, fb = float(maxabs(A)) or 1.0, float(maxabs(B)) or 1.0     # exact scale invariance, up to rounding
    As, Bs = A / fa, B / fb

    def unit_cols(M):
        nm = np.linalg.norm(M, axis=0)
        return np.where(nm > 0, M / np.where(nm > 0, nm, 1.0), 0.0)

    blocks = [unit_cols(Bs)]
    for _ in range(n - 1):
        blocks.append(unit_cols(As @ blocks[-1]))
    ctrb = np.hstack(blocks)
    norms = np.linalg.norm(ctrb, axis=0)
    scaled = ctrb[:, norms > 0]
    sv = np.linalg.svd(scaled, compute_uv=False) if scaled.size else np.zeros(1)
    rank = int(np.sum(sv > sv[0] * n * np.finfo(float).eps)) if sv[0] > 0 else 0
    cond = float(sv[0] / sv[n - 1]) if rank >= n else float("inf")
    scale = max(np.linalg.norm(np.hstack([As, Bs]), 2), np.finfo(float).tiny)
    margins, bad = [], []
    for mu in np.linalg.eigvals(As):
        s = np.linalg.svd(np.hstack([As - mu * np.eye(n), Bs]), compute_uv=False)[-1] / scale
        margins.append(s)
        if s <= tol:
            bad.append(complex(mu * fa))
    return Controllability(rank=rank, n=n, controllable=not bad, cond=cond,
                           pbh_margin=float(min(margins)), uncontrollable_modes=bad)


def closed_loop(A, B, K) -> np.ndarray:
    """``A - B K``."""
    return np.asarray(A) - np.asarray(B) @ np.asarray(K)


def normal_form_poles(A, B, K, *, decimals: int | None = None):
    """Poles ``a +- b i`` of the normal closed loop nearest to ``A - B K`` in gain space (n = m = 2).

    Recovers the poles an author placed from a printed gain: the printed K is
    rounded, so ``eig(A - B K_printed)`` is perturbed by ``B`` times the rounding;
    this fits ``(a, b)`` of ``K(a, b) = B^-1 (A - a I - b J)`` to the printed K by
    linear least squares, where the rounding error actually lives.

    Parameters
    ----------
    A, B, K : array_like, shape (2, 2)
    decimals : int, optional
        Decimals printed in K; if given, the standard deviations of ``(a, b)``
        implied by rounding errors uniform in half a unit of the last decimal
        are returned as well.

    Returns
    -------
    poles : ndarray, shape (2,)
        ``a + |b| i, a - |b| i`` [rad/s].
    (a, b) : tuple of float
        The fitted closed loop is ``a I + b J``, ``J = [[0, 1], [-1, 0]]``.
    (std_a, std_b) : tuple of float
        Only when ``decimals`` is given [rad/s].
    """
    A, B = _check_ab(A, B)
    K = finite_array("K", K, ndim=2)
    if A.shape != (2, 2) or B.shape != (2, 2) or K.shape != (2, 2):
        raise ValueError("normal_form_poles needs n = m = 2")
    J = np.array([[0.0, 1.0], [-1.0, 0.0]])
    K0 = sla.solve(B, A)
    Ka, Kb = -sla.solve(B, np.eye(2)), -sla.solve(B, J)
    M = np.column_stack([Ka.ravel(), Kb.ravel()])
    (a, b), *_ = np.linalg.lstsq(M, (K - K0).ravel(), rcond=None)
    poles = np.array([a + 1j * abs(b), a - 1j * abs(b)])
    if decimals is None:
        return poles, (float(a), float(b))
    var = (10.0 ** -decimals) ** 2 / 12.0  # uniform rounding error of one printed entry
    std = np.sqrt(np.diag(np.linalg.inv(M.T @ M)) * var)
    return poles, (float(a), float(b)), (float(std[0]), float(std[1]))


#: Bryson's-rule scales of the default LQR [state units]: the deviations considered "large" (depth
#: 0.1 m, pitch 2 deg, heave 0.5 m/s, pitch rate 10 deg/s, speed 1 m/s) and a 10 deg deflection.
BRYSON_STATE_SCALE = {"z": 0.1, "theta": math.radians(2.0), "w": 0.5, "q": math.radians(10.0), "u": 1.0}
BRYSON_INPUT_SCALE = math.radians(10.0)


def bryson_weights(states, m: int) -> tuple[np.ndarray, np.ndarray]:
    """LQR weights by Bryson's rule from :data:`BRYSON_STATE_SCALE`."""
    Q = np.diag([1.0 / BRYSON_STATE_SCALE[s] ** 2 for s in states])
    return Q, np.eye(m) / BRYSON_INPUT_SCALE**2


@dataclass(frozen=True)
class LQRResult:
    """Continuous-time LQR: ``u = -K x`` minimising ``int x'Qx + u'Ru dt``.

    Attributes
    ----------
    K : ndarray, shape (m, n)
        ``R^-1 B' P``.
    P : ndarray, shape (n, n)
        Stabilising solution of the algebraic Riccati equation.
    poles : ndarray
        ``eig(A - B K)``.
    Q, R : ndarray
        The weights used.
    """

    K: np.ndarray
    P: np.ndarray
    poles: np.ndarray
    Q: np.ndarray
    R: np.ndarray


def lqr(A, B, Q=None, R=None) -> LQRResult:
    """LQR gain from the continuous algebraic Riccati equation (:func:`scipy.linalg.solve_continuous_are`).

    Parameters
    ----------
    A : array_like, shape (n, n)
    B : array_like, shape (n, m)
    Q : array_like, shape (n, n), optional
        State weight, symmetric positive semidefinite (default identity).
    R : array_like, shape (m, m), optional
        Input weight, symmetric positive definite (default identity).

    Examples
    --------
    >>> r = lqr([[0.0, 1.0], [0.0, 0.0]], [[0.0], [1.0]])
    >>> r.K.round(6).tolist()
    [[1.0, 1.732051]]
    """
    A, B = _check_ab(A, B)
    n, m = B.shape
    Q = np.eye(n) if Q is None else finite_array("Q", Q, ndim=2)
    R = np.eye(m) if R is None else finite_array("R", R, ndim=2)
    if Q.shape != (n, n) or R.shape != (m, m):
        raise ValueError(f"Q must be {n}x{n} and R {m}x{m}, got {Q.shape} and {R.shape}")
    if not np.allclose(Q, Q.T) or np.min(np.linalg.eigvalsh(Q)) < -1e-12 * max(1.0, np.abs(Q).max()):
        raise ValueError("Q must be symmetric positive semidefinite")
    if not np.allclose(R, R.T) or np.min(np.linalg.eigvalsh(R)) <= 0:
        raise ValueError("R must be symmetric positive definite")
    ctr = controllability(A, B)
    if not ctr.controllable:
        modes = ", ".join(f"{z:.6g}" for z in ctr.uncontrollable_modes)
        raise ValueError(f"uncontrollable mode(s) at {modes}: no LQR gain stabilises them")
    try:
        P = sla.solve_continuous_are(A, B, Q, R)
    except (np.linalg.LinAlgError, ValueError) as exc:
        raise ValueError(f"the Riccati equation has no stabilising solution: {exc}") from None
    K = np.linalg.solve(R, B.T @ P)
    return LQRResult(K=K, P=P, poles=np.linalg.eigvals(A - B @ K), Q=Q, R=R)


@dataclass(frozen=True)
class LoopMargins:
    """Classical margins of one input loop, the other loops closed.

    Attributes
    ----------
    input_name : str
    gain_margin_upper, gain_margin_lower : float
        The closed loop stays stable for gain factors ``k`` on this loop in
        ``(gain_margin_lower, gain_margin_upper)`` (``inf`` / ``0`` when unbounded
        within ``[1e-6, 1e6]``).
    phase_margin_deg : float
        Smallest extra phase lag at a gain crossover that destabilises (``inf``
        when ``|L(jw)|`` never crosses 1).
    crossover_rad_s : float or None
        Gain crossover frequency of that phase margin.
    delay_margin_s : float
        ``phase margin / crossover``: the pure delay the loop tolerates.
    """

    input_name: str
    gain_margin_upper: float
    gain_margin_lower: float
    phase_margin_deg: float
    crossover_rad_s: float | None
    delay_margin_s: float


def _stable(M) -> bool:
    return bool(np.all(np.linalg.eigvals(M).real < 0))


def _gain_limit(Aj, bk, k0, k1, n=60):
    """Boundary between a stable gain k0 and an unstable gain k1 by bisection in log k."""
    lo, hi = np.log(k0), np.log(k1)
    for _ in range(n):
        mid = 0.5 * (lo + hi)
        if _stable(Aj - np.exp(mid) * bk):
            lo = mid
        else:
            hi = mid
    return float(np.exp(0.5 * (lo + hi)))


def loop_margins(A, B, K, input_names=None) -> list:
    """Gain, phase and delay margins of each input loop of ``u = -K x`` (others closed).

    The loop transfer at input ``j`` is ``L_j(s) = K_j (sI - A + B_o K_o)^-1 B_j``
    (``o``: the other inputs).  Gain margins are found on the closed-loop
    eigenvalues directly (valid for open-loop unstable plants); the phase margin
    at the gain crossovers ``|L_j(jw)| = 1``, located on a log grid and refined
    by Brent's method.

    Examples
    --------
    >>> r = lqr([[0.0, 1.0], [0.0, 0.0]], [[0.0], [1.0]])
    >>> lm = loop_margins([[0.0, 1.0], [0.0, 0.0]], [[0.0], [1.0]], r.K)[0]
    >>> bool(lm.phase_margin_deg >= 60.0), bool(lm.gain_margin_lower <= 0.5)
    (True, True)
    """
    from scipy.optimize import brentq

    A, B = _check_ab(A, B)
    K = finite_array("K", K, ndim=2)
    n, m = B.shape
    if K.shape != (m, n):
        raise ValueError(f"K must be {m}x{n}, got {K.shape}")
    names = list(input_names) if input_names is not None else [f"input {j}" for j in range(m)]
    Acl = A - B @ K
    if not _stable(Acl):
        raise ValueError("the nominal closed loop is unstable: margins are undefined")
    scale = max(float(np.max(np.abs(np.linalg.eigvals(Acl)))), 1e-6)
    omega = np.logspace(np.log10(scale) - 5, np.log10(scale) + 4, 4000)
    out = []
    for j in range(m):
        others = [i for i in range(m) if i != j]
        Aj = A - B[:, others] @ K[others]
        bk = np.outer(B[:, j], K[j])
        # gain margins
        up = np.inf
        for k in np.logspace(0.001, 6, 300):
            if not _stable(Aj - k * bk):
                up = _gain_limit(Aj, bk, 1.0, k)
                break
        low = 0.0
        for k in np.logspace(-0.001, -6, 300):
            if not _stable(Aj - k * bk):
                low = _gain_limit(Aj, bk, 1.0, k)
                break

        def L(w):
            return complex(K[j] @ np.linalg.solve(1j * w * np.eye(n) - Aj, B[:, j]))

        mag = np.array([abs(L(w)) for w in omega]) - 1.0
        pm, wc = np.inf, None
        for i in np.nonzero(np.sign(mag[:-1]) != np.sign(mag[1:]))[0]:
            w0 = brentq(lambda w: abs(L(w)) - 1.0, omega[i], omega[i + 1], xtol=1e-12 * omega[i])
            phase = np.degrees(np.angle(L(w0)))  # in (-180, 180]
            margin = 180.0 - abs(phase)  # distance of L(jw) from -1 on the unit circle
            if margin < pm:
                pm, wc = float(margin), float(w0)
        delay = np.radians(pm) / wc if wc else np.inf
        out.append(LoopMargins(names[j], float(up), float(low), pm, wc, float(delay)))
    return out

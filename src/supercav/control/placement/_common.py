"""Shared pieces of the placement engine: input checks (real, finite, shaped), the
power-of-two scaling helpers, pole bookkeeping (realness and equality relative to the
scaled problem), admissible subspaces, the gain from an eigenvector matrix, pole
matching, the pole error and the controllability staircase.

All array routines here take a leading batch axis ``N`` so that :func:`place`
(``N = 1``) and :func:`place_batch` run the very same arithmetic.
"""

from __future__ import annotations

import itertools

import numpy as np
import scipy.linalg as sla
from scipy.optimize import linear_sum_assignment

from supercav._validate import brief

EPS = np.finfo(float).eps

#: PBH screen of :func:`bases`, relative; generous, since it only selects the systems
#: that the staircase test of :func:`staircase` then decides.
PBH_SCREEN = 1e-6


# ----------------------------------------------------------------------------- input checks
def fmt_pole(z, unit: float = 1.0) -> str:
    """A pole (times ``unit``) for a message: ``-2`` for a real one, ``-1+2j`` otherwise."""
    z = complex(z) * unit
    return f"{z.real:.6g}" if z.imag == 0 else f"{z:.6g}"


def check_real(name: str, value, sfx: str = "") -> np.ndarray:
    """``value`` as a float array; a complex input with a nonzero imaginary part is refused
    (a cast would drop it silently, with only numpy's ComplexWarning)."""
    try:
        arr = np.asarray(value)
        if np.iscomplexobj(arr):
            im = np.abs(arr.imag)
            if np.any(im != 0):
                raise ValueError(f"{name} must be real: it has imaginary parts up to {float(np.nanmax(im)):.3g} "
                                 f"(state feedback for complex systems is not supported){sfx}")
            arr = arr.real
        return np.asarray(arr, dtype=float)
    except (TypeError, ValueError) as exc:
        if str(exc).startswith(f"{name} must be real"):
            raise
        raise ValueError(f"{name} must be an array of real numbers{sfx}, got {brief(value)}") from None


def check_system(A, B, where: str = ""):
    """Return ``(A, B)`` as float arrays after checking realness, shapes and finiteness."""
    sfx = f" ({where})" if where else ""
    A = check_real("A", A, sfx)
    B = check_real("B", B, sfx)
    if B.ndim == 1:
        B = B[:, None]
    if A.ndim != 2 or A.shape[0] != A.shape[1] or A.shape[0] == 0:
        raise ValueError(f"A must be a non-empty square matrix, got shape {A.shape}{sfx}")
    if B.ndim != 2 or B.shape[0] != A.shape[0] or B.shape[1] == 0:
        raise ValueError(f"B must have {A.shape[0]} rows like A (shape (n, m)), got shape {B.shape}{sfx}")
    if not np.all(np.isfinite(A)):
        raise ValueError(f"A contains NaN or inf{sfx}")
    if not np.all(np.isfinite(B)):
        raise ValueError(f"B contains NaN or inf{sfx}")
    return A, B


def parse_poles(poles, where: str = "") -> np.ndarray:
    """A requested pole set as a finite complex 1-D array (no count or pairing check yet)."""
    sfx = f" ({where})" if where else ""
    try:
        p = np.atleast_1d(np.asarray(poles, dtype=complex))
    except (TypeError, ValueError):
        raise ValueError(f"poles must be numbers, got {brief(poles)}{sfx}") from None
    if p.ndim != 1:
        raise ValueError(f"poles must be a 1-D sequence, got shape {p.shape}{sfx}")
    if not np.all(np.isfinite(p)):
        raise ValueError(f"poles contain NaN or inf{sfx}")
    return p


# ----------------------------------------------------------------------------- scaling
def pow2(x):
    """Power of two nearest to ``x > 0`` on a log scale (``1`` where ``x`` is 0), kept inside
    the floating-point range; elementwise.  Scaling by it is exact."""
    x = np.asarray(x, dtype=float)
    m, e = np.frexp(np.where(x > 0, x, 1.0))
    e = np.where(m >= np.sqrt(0.5), e, e - 1)
    return np.ldexp(1.0, np.clip(e, -1074, 1023))


def maxabs(X, axes=(-2, -1)):
    """Largest absolute entry (no overflow, unlike a 2-norm of huge entries)."""
    X = np.asarray(X)
    return np.max(np.abs(X), axis=axes, initial=0.0) if X.size else np.zeros(X.shape[:-2])


#: poles (of the scaled problem, where A and the poles are of order 1) count as real, or
#: as equal, when their imaginary part, or their distance, is below
#: ``POLE_RTOL |p| + POLE_ATOL_EPS eps``: relative to ``|p|``, with a floor at the
#: rounding level of the system's scale
POLE_RTOL = 1e-10
POLE_ATOL_EPS = 4.0


def real_tol(p):
    """Per pole of the scaled problem: an imaginary part up to this counts as zero, and
    two poles closer than it as equal (see ``POLE_RTOL``)."""
    return POLE_RTOL * np.abs(p) + POLE_ATOL_EPS * EPS


def snap_poles(P):
    """Batched pole bookkeeping, ``P`` (N,n) of the scaled problem: imaginary parts below
    :func:`real_tol` made zero, and conjugate pairs made exact (the member with positive
    imaginary part kept, its partner set to the conjugate, as in :func:`check_poles`).
    Returns the snapped poles and a flag (N,) per row whose pairing could not be made by
    sorting (those rows go through :func:`check_poles`, which pairs or names the culprit)."""
    P = np.asarray(P, dtype=complex)
    tol = real_tol(P)
    P = np.where(np.abs(P.imag) <= tol, P.real + 0j, P)
    key = np.lexsort((P.imag, P.real), axis=1)
    keyc = np.lexsort((-P.imag, P.real), axis=1)
    Ps, Pc = np.take_along_axis(P, key, 1), np.take_along_axis(P.conj(), keyc, 1)
    bad = np.any(np.abs(Ps - Pc) > np.take_along_axis(tol, key, 1), axis=1)
    out = P.copy()
    src = np.where(Ps.imag > 0, Ps, np.nan)
    rows, cols = np.nonzero(~np.isnan(src.real) & ~bad[:, None])
    out[rows, keyc[rows, cols]] = np.conj(Ps[rows, cols])
    return out, bad


def check_poles(poles, n: int, where: str = "", unit: float = 1.0) -> np.ndarray:
    """Validate a requested pole set of the scaled problem (user order kept): near-real
    poles made real, conjugates made exact (the member with positive imaginary part kept).
    ``unit`` converts poles back to the user's units for messages."""
    sfx = f" ({where})" if where else ""
    p = parse_poles(poles, where)
    if p.size != n:
        raise ValueError(f"need {n} poles for a {n}-state system, got {p.size}{sfx}")
    tol = real_tol(p)
    p = np.where(np.abs(p.imag) <= tol, p.real + 0j, p)
    out = p.copy()
    free = [i for i in range(n) if p[i].imag != 0]
    while free:
        i = free.pop(0)
        d = [abs(p[k] - np.conj(p[i])) for k in free]
        k = int(np.argmin(d)) if d else -1
        if k < 0 or d[k] > max(tol[i], tol[free[k]]):
            raise ValueError(f"poles must come in conjugate pairs: {fmt_pole(p[i], unit)} has no conjugate "
                             f"in the list{sfx}")
        j = free.pop(k)
        up, dn = (i, j) if p[i].imag > 0 else (j, i)
        out[dn] = np.conj(out[up])
    return out


def _equal_counts(P):
    P = np.asarray(P, dtype=complex)
    a = np.abs(P)
    tol = POLE_RTOL * np.maximum(a[:, :, None], a[:, None, :]) + POLE_ATOL_EPS * EPS
    return np.sum(np.abs(P[:, :, None] - P[:, None, :]) <= tol, axis=2)


def multiplicity(P):
    """Per row of ``P`` (N,n): the largest number of poles within :func:`real_tol` of one."""
    return np.max(_equal_counts(P), axis=1)


def most_repeated(p):
    """The pole of a 1-D set with the most others within :func:`real_tol` of it."""
    return p[int(np.argmax(_equal_counts(np.asarray(p)[None])[0]))]


# ----------------------------------------------------------------------------- input space
def input_space(B: np.ndarray, r: int):
    """Batched SVD split ``B = U0 Z`` with ``U0`` (N,n,r) orthonormal, the complement ``U1``
    (N,n,n-r), and ``Zp = pinv(Z)`` (N,m,r), so that the least-norm gain is
    ``K = Zp U0^T (A - M)`` for a closed loop ``M`` [KNV1985, eq. 2.3]."""
    U, s, Vt = np.linalg.svd(B, full_matrices=True)
    U0, U1 = U[..., :, :r], U[..., :, r:]
    Zp = np.swapaxes(Vt[..., :r, :], -1, -2) / s[..., None, :r]
    return U0, U1, Zp


def bases(A, U1, lam, r, pbh=False):
    """Orthonormal bases ``S`` (N,k,n,r) of the admissible subspaces
    ``S_l = null(U1^T (A - l I))`` [KNV1985, eq. 2.5] for the poles ``lam`` (N,k).

    With ``pbh=True`` also returns the PBH screen (N,) bool: some ``l`` with
    ``sigma_min(U1^T (A - l I)) <= PBH_SCREEN ||A - l I||_F``.  A left null vector of
    ``U1^T (A - l I)`` gives ``y = U1 z`` with ``y^H (A - l I) = 0`` and ``y^H B = 0``,
    so the matrix loses row rank exactly when ``l`` is an uncontrollable mode (the
    singular values come with the bases at no extra cost)."""
    N, n = A.shape[0], A.shape[1]
    k = lam.shape[1]
    if k == 0:
        S = np.zeros((N, 0, n, r), dtype=lam.dtype)
        return (S, np.zeros(N, dtype=bool)) if pbh else S
    U1t = np.swapaxes(U1, -1, -2)
    M = (U1t @ A)[:, None] - lam[:, :, None, None] * U1t[:, None]
    if M.shape[-2] == 0:
        S = np.broadcast_to(np.eye(n, dtype=lam.dtype), (N, k, n, n)).copy()
        return (S, np.zeros(N, dtype=bool)) if pbh else S
    _, sv, Vh = np.linalg.svd(M, full_matrices=True)
    S = np.swapaxes(Vh[..., n - r:, :], -1, -2).conj()
    if not pbh:
        return S
    scale = np.linalg.norm(A, axis=(-2, -1))[:, None] + np.sqrt(n) * np.abs(lam)
    return S, np.any(sv[..., -1] <= PBH_SCREEN * scale, axis=1)


def real_form(X, lam, nr):
    """Real eigen-basis ``Xr`` and block-diagonal ``Lr`` with ``X Lambda X^-1 = Xr Lr Xr^-1``.

    A pair ``x = u + i v`` for ``l = a + i b`` gives columns ``(u, v)`` and the block
    ``[[a, b], [-b, a]]`` since ``A [u v] = [u v] [[a, b], [-b, a]]``.
    """
    N, n = X.shape[0], X.shape[1]
    Xr = np.array(X.real, copy=True)
    Lr = np.zeros((N, n, n))
    idx = np.arange(nr)
    Lr[:, idx, idx] = lam[:, :nr].real
    for k in range(nr, n, 2):
        Xr[:, :, k + 1] = X[:, :, k].imag
        a, b = lam[:, k].real, lam[:, k].imag
        Lr[:, k, k] = a
        Lr[:, k + 1, k + 1] = a
        Lr[:, k, k + 1] = b
        Lr[:, k + 1, k] = -b
    return Xr, Lr


def gain_from_X(A, U0, Zp, X, lam, nr):
    """``K = Zp U0^T (A - Xr Lr Xr^-1)`` in real arithmetic [KNV1985, eq. 2.3]."""
    Xr, Lr = real_form(X, lam, nr)
    Mt = np.linalg.solve(np.swapaxes(Xr, -1, -2), np.swapaxes(Xr @ Lr, -1, -2))
    M = np.swapaxes(Mt, -1, -2)
    return Zp @ (np.swapaxes(U0, -1, -2) @ (A - M))


# ----------------------------------------------------------------------------- matching
PERMS = {n: np.array(list(itertools.permutations(range(n)))) for n in range(1, 6)}


def match(w, p):
    """Reorder achieved poles ``w`` (N,n) to requested ``p`` (N,n) one to one
    (least total distance; exhaustive for n <= 5, assignment problem above)."""
    N, n = p.shape
    if n in PERMS:
        P = PERMS[n]
        d = np.abs(w[:, None, :] - p[:, :, None])          # (N, i_req, j_ach)
        tot = d[:, np.arange(n)[None, :], P].sum(-1)       # (N, nperm)
        best = P[np.argmin(tot, axis=1)]                    # (N, n): req i -> ach best[i]
        return np.take_along_axis(w, best, axis=1)
    out = np.empty_like(w)
    for k in range(N):
        d = np.abs(w[k][None, :] - p[k][:, None])
        _, cols = linear_sum_assignment(d)
        out[k] = w[k][cols]
    return out


#: a requested pole with ``|p| <= ZERO_POLE_EPS * n * eps * scale`` is numerically zero
#: against the scale of the system (that of A and the poles): its error is measured
#: absolutely, against that scale, instead of relatively
ZERO_POLE_EPS = 1.0


def rel_error(w, p, scale=1.0):
    """Max over poles of ``|w - p| / |p|``: relative, except for a requested pole that is
    numerically zero at the scale of the system (``|p| <= n eps scale``; ``scale`` about 1
    in the scaled problem, where A and the poles are of order 1), whose error is divided by
    ``max(scale, max|p|)`` instead, so that a zero mode computed as 1e-32 does not divide
    by 1e-32."""
    n = p.shape[-1]
    scale = np.asarray(scale, dtype=float)
    if scale.ndim:
        scale = scale[..., None]
    den = np.abs(p)
    big = np.maximum(np.max(den, axis=-1, keepdims=True), scale)
    den = np.where(den > ZERO_POLE_EPS * n * EPS * scale, den, big)
    return np.max(np.abs(w - p) / den, axis=-1)


# ----------------------------------------------------------------------------- controllability
def staircase(A, B):
    """Uncontrollable modes of ``(A, B)`` by the orthogonal staircase reduction
    [VanDooren1981]; no controllability-matrix rank test, which fails on badly
    scaled but controllable systems.

    Returns ``(modes, Q, k)``: eigenvalues of the uncontrollable block, the
    orthogonal transformation and the size ``k`` of the controllable part of
    ``Q^T A Q = [[Ac, *], [0, Auc]]``, ``Q^T B = [[Bc], [0]]``.
    """
    n = A.shape[0]
    fa = float(pow2(maxabs(A)))           # A to order 1 (exact): the tolerance is relative to it
    try:
        Ab, (sc, _) = sla.matrix_balance(A / fa, permute=False, separate=True)
    except Exception:  # pragma: no cover - matrix_balance is robust for finite input
        Ab, sc = A / fa, np.ones(n)
    Bb = B / sc[:, None]
    Bb = Bb / pow2(maxabs(Bb))            # B to order 1 as well (column norms without overflow)
    cn = np.linalg.norm(Bb, axis=0)
    Bb = Bb[:, cn > 0] / cn[cn > 0]
    nrm = max(np.linalg.norm(Ab), np.linalg.norm(Bb), np.finfo(float).tiny)
    tol = max(n, 10) * n * EPS * nrm
    Aw, Q = Ab.copy(), np.eye(n)
    blk, k = Bb, 0
    while k < n and blk.size:
        U, s, _ = np.linalg.svd(blk, full_matrices=True)
        rho = int(np.sum(s > tol))
        if rho == 0:
            break
        Aw[k:, :] = U.T @ Aw[k:, :]
        Aw[:, k:] = Aw[:, k:] @ U
        Q[:, k:] = Q[:, k:] @ U
        blk = Aw[k + rho:, k:k + rho]
        k += rho
    modes = fa * np.linalg.eigvals(Aw[k:, k:]) if k < n else np.zeros(0, dtype=complex)
    Qfull = np.diag(sc) @ Q  # maps staircase coordinates back (not orthogonal if scaled)
    return modes, Qfull, k

""":func:`place_batch`: many small systems at once, vectorised over the batch."""

from __future__ import annotations

import warnings

import numpy as np

from supercav.control.placement._api import SMALL_N, _engine, _pinv_full, _rank, _robust_group, _structure_batch
from supercav.control.placement._options import check_options, exp2, system_scales
from supercav.control.placement._result import BatchPlacement
from supercav.control.placement._common import check_poles, check_real, match, maxabs, rel_error, snap_poles
from supercav.control.placement._special import normal_2x2

#: a batch member whose vectorised result misses its poles by more than this is
#: re-run through :func:`place`, which names the cause (e.g. an uncontrollable mode).
RECHECK_TOL = 1e-6
BATCH_METHODS = ("auto", "robust", "knv")


def _vectorised(As, Bs, Ps, Pn, perm, nr, mult, method, maxiter, rtol, sweeps, starts, K, w, cond, err, conv, meth):
    """The vectorised part of :func:`place_batch` on the scaled problems; fills ``K, w, cond,
    err, conv, meth`` in place and returns the members to run through :func:`place`."""
    N, n = Pn.shape
    lam = np.take_along_axis(Pn, perm, 1)
    r = _rank(Bs)
    pbh = np.zeros(N, dtype=bool)
    loop = (mult > r) | (r == 1) | (r == 0)
    if n == 2:
        fast = ~loop & (r == 2)
        for v in (0, 2):
            rows = np.flatnonzero(fast & (nr == v))
            if rows.size:
                Bp = _pinv_full(Bs[rows])
                M = normal_2x2(As[rows], Bp, lam[rows], v)[:, 0]
                K[rows] = Bp @ (As[rows] - M)
                cond[rows], meth[rows] = 1.0, "normal"
        done = fast
    else:
        loop |= (r == n) | (n > SMALL_N)
        done = np.zeros(N, dtype=bool)
    todo = ~loop & ~done
    w_int = np.zeros((N, n), dtype=complex)    # achieved poles in the internal order
    if done.any():
        w_int[done] = match(np.linalg.eigvals(As[done] - Bs[done] @ K[done]), lam[done])
    for v in np.unique(nr[todo]):
        for rv in np.unique(r[todo & (nr == v)]):
            rows = np.flatnonzero(todo & (nr == v) & (r == rv))
            mth = "robust" if method == "auto" else method
            try:
                g = _robust_group(As[rows], Bs[rows], lam[rows], int(v), int(rv), mth, maxiter, rtol, sweeps, starts)
            except np.linalg.LinAlgError:      # a degenerate member: each goes through place instead
                loop[rows] = True
                continue
            K[rows], cond[rows], conv[rows], meth[rows] = g["K"], g["kap"], g["conv"], mth
            w_int[rows] = g["w"]
            pbh[rows] = g["pbh"]
    vec = ~loop
    if vec.any():
        wv = w_int[vec]
        inv = np.argsort(perm[vec], axis=1)
        w[vec] = np.take_along_axis(wv, inv, 1)
        err[vec] = rel_error(w[vec], Ps[vec])
    return loop | pbh   # pbh: a requested pole near an uncontrollable mode, the staircase of place decides


def place_batch(A, B, poles, *, method="auto", maxiter=1000, rtol=1e-6, sweeps=5,
                starts=None, uncontrollable="error") -> BatchPlacement:
    """Robust pole placement for N systems at once, ``eig(A_k - B_k K_k) = poles_k``.

    The result equals a loop of :func:`place` over the batch (same algorithm, same
    starting points); the common cases (n <= 6 with a shared pole structure) run
    vectorised over N, the others fall back to :func:`place` one by one.

    Each system is scaled like in :func:`place` (powers of two per system), so the
    members may differ in scale by any factor.

    Parameters
    ----------
    A : array_like, shape (N, n, n)
        State matrices [1/s]; real.
    B : array_like, shape (N, n, m)
        Input matrices; real.
    poles : array_like, shape (N, n)
        Requested poles per system [rad/s], complex ones in conjugate pairs.
    method : {"auto", "robust", "knv"}
    maxiter, rtol, sweeps, starts, uncontrollable
        As for :func:`place` (``uncontrollable="keep"``: ``poles`` lists all n poles,
        the kept modes among them); validated the same way.

    Returns
    -------
    BatchPlacement
        ``pole_error`` is measured against the poles as given, like in :func:`place`.

    Raises
    ------
    ValueError
        Bad shapes or values (complex A or B included), bad options, or an uncontrollable
        mode (with ``uncontrollable="error"``), naming the first offending system.  Every
        member whose vectorised result misses its poles, that has a requested pole near an
        uncontrollable mode (a PBH screen), or whose vectorised computation failed, is
        re-run through :func:`place`, so a batch raises where a loop would.

    Warns
    -----
    RuntimeWarning
        One for all members that did not converge; the warnings of the members that are
        computed by :func:`place` (a Schur-type fallback, poor accuracy, kept unstable
        modes), each prefixed with the system's index.

    Examples
    --------
    >>> import numpy as np
    >>> A = np.array([[[0.0, 1.0], [0.0, 0.0]]] * 3)
    >>> B = np.array([np.eye(2)] * 3)
    >>> res = place_batch(A, B, [[-1 + 1j, -1 - 1j]] * 3)
    >>> res.K.shape, bool(np.all(res.cond_X < 1 + 1e-12))
    ((3, 2, 2), True)
    """
    opts = check_options("place_batch", BATCH_METHODS, method, maxiter, rtol, sweeps, starts, uncontrollable)
    maxiter, rtol, sweeps, starts = opts["maxiter"], opts["rtol"], opts["sweeps"], opts["starts"]
    A = check_real("A", A)
    B = check_real("B", B)
    try:
        P = np.asarray(poles, dtype=complex)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"poles must be a numeric array: {exc}") from None
    if A.ndim != 3 or A.shape[1] != A.shape[2] or A.shape[1] == 0:
        raise ValueError(f"A must have shape (N, n, n), got {A.shape}")
    N, n = A.shape[0], A.shape[1]
    if B.ndim != 3 or B.shape[0] != N or B.shape[1] != n or B.shape[2] == 0:
        raise ValueError(f"B must have shape ({N}, {n}, m) like A, got {B.shape}")
    if P.shape != (N, n):
        raise ValueError(f"poles must have shape ({N}, {n}), got {P.shape}")
    for name, arr in (("A", A), ("B", B), ("poles", P)):
        bad = ~np.all(np.isfinite(arr.reshape(N, -1)), axis=1)
        if bad.any():
            raise ValueError(f"{name} of system {int(np.argmax(bad))} contains NaN or inf")
    m = B.shape[2]
    zero = maxabs(B) == 0
    if zero.any():
        raise ValueError(f"system {int(np.argmax(zero))}: B is zero: no input reaches any state, so no pole "
                         f"can be moved")
    # the scaled problems (see place): A, poles / fa, B / fb, exact powers of two per system
    fa, fb = system_scales(A, B, P)
    As, Bs, Ps = A / fa[:, None, None], B / fb[:, None, None], P / fa[:, None]
    Pn, bad = snap_poles(Ps)
    for k in np.flatnonzero(bad):
        Pn[k] = check_poles(Ps[k], n, where=f"system {k}", unit=fa[k])   # raises with the reason
    perm, nr, mult = _structure_batch(Pn)
    K = np.zeros((N, m, n))
    w = np.zeros((N, n), dtype=complex)
    cond = np.zeros(N)
    err = np.zeros(N)
    conv = np.ones(N, dtype=bool)
    meth = np.empty(N, dtype=object)
    try:
        with np.errstate(all="ignore"):     # non-finite members are re-run through place below
            loop = _vectorised(As, Bs, Ps, Pn, perm, nr, mult, method, maxiter, rtol, sweeps, starts,
                               K, w, cond, err, conv, meth)
    except np.linalg.LinAlgError:           # a failed decomposition somewhere: each member through place
        loop = np.ones(N, dtype=bool)
        redo = loop
    else:
        redo = loop | ~(err <= RECHECK_TOL) | ~np.all(np.isfinite(K), axis=(1, 2))
    # back to the user's units (the members re-run below are computed there directly)
    bigs = maxabs(K)
    with np.errstate(over="ignore", under="ignore", invalid="ignore"):
        K = np.ldexp(K, (exp2(fa) - exp2(fb)).astype(int)[:, None, None])
    w = w * fa[:, None]
    out = ~redo & (~np.all(np.isfinite(K), axis=(1, 2)) | ((maxabs(K) < np.finfo(float).tiny) & (bigs > 0)))
    if out.any():
        k = int(np.argmax(out))
        raise ValueError(f"system {k}: place_batch: the gain is out of floating-point range (A and the poles are "
                         f"of order {fa[k]:.3g}, B of order {fb[k]:.3g})")
    for k in np.flatnonzero(redo):
        with warnings.catch_warnings(record=True) as rec:
            warnings.simplefilter("always")
            try:
                pl = _engine(A[k], B[k], P[k], method=method, maxiter=maxiter, rtol=rtol, sweeps=sweeps,
                           starts=starts, uncontrollable=uncontrollable)
            except ValueError as exc:
                raise ValueError(f"system {k}: {exc}") from None
        if loop[k]:
            for wr in rec:
                if issubclass(wr.category, RuntimeWarning) and "did not converge" not in str(wr.message):
                    warnings.warn(f"place_batch: system {k}: {wr.message}", RuntimeWarning, stacklevel=2)
        K[k], w[k], cond[k], err[k], conv[k], meth[k] = pl.K, pl.poles, pl.cond_X, pl.pole_error, \
            pl.converged, pl.method
    if not np.all(conv):
        bad = np.flatnonzero(~conv)
        warnings.warn(f"place_batch: {bad.size} of {N} systems did not converge (first: system "
                      f"{bad[0]}, kappa_2(X) = {cond[bad[0]]:.6g})", RuntimeWarning, stacklevel=2)
    return BatchPlacement(K=K, poles=w, cond_X=cond, pole_error=err, converged=conv,
                          method=meth.astype(str))

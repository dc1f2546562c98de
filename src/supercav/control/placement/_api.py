"""The one public :func:`place` (names, the check that every input acts) and the robust-placement engine
:func:`_engine` shared with :func:`place_batch`."""

from __future__ import annotations

import dataclasses
import warnings

import numpy as np

from supercav.control.placement import _kernel as kn
from supercav.control.placement import _refine as rf
from supercav.control.placement._common import (EPS, bases, check_poles, check_system, fmt_pole, input_space, match,
                                                 maxabs, most_repeated, multiplicity, parse_poles, pow2, rel_error,
                                                 staircase)
from supercav.control.placement._options import KEEP_TOL, check_options, system_scales, unscale
from supercav.control.placement._result import Placement, checks, departure, eig_figures, make
from supercav.control.placement._special import eigvecs_normal, normal_2x2, normal_general, schur_place

#: systems with at most this many states use the batched gradient refinement (so that
#: :func:`place_batch` runs them vectorised); larger ones use L-BFGS, one at a time.
SMALL_N = 6
METHODS = ("auto", "robust", "knv", "normal", "schur")


# ----------------------------------------------------------------------------- helpers
def _sv2(B):
    """Singular values (descending) of 2 x 2 matrices in closed form:
    ``s_max^2 = (F + sqrt(F^2 - 4 D^2)) / 2`` with ``F = ||B||_F^2``, ``D = det B``, and
    ``s_min = |D| / s_max`` (no cancellation; absolute accuracy ``eps s_max`` like an SVD)."""
    F = np.sum(B * B, axis=(-2, -1))
    D = B[..., 0, 0] * B[..., 1, 1] - B[..., 0, 1] * B[..., 1, 0]
    smax = np.sqrt(0.5 * (F + np.sqrt(np.maximum(F * F - 4 * D * D, 0.0))))
    smin = np.abs(D) / np.where(smax > 0, smax, 1.0)
    return np.stack([smax, smin], -1)


def _rank(B):
    s = _sv2(B) if B.shape[-2:] == (2, 2) else np.linalg.svd(B, compute_uv=False)
    return np.sum(s > max(B.shape[-2:]) * EPS * s[..., :1], axis=-1) if s.size else 0


def _pinv_full(B):
    """``pinv(B)`` for ``rank(B) = n``: the inverse in closed form for 2 x 2 (the batch
    kernel of the 2-state case), else ``numpy.linalg.pinv``."""
    if B.shape[-2:] != (2, 2):
        return np.linalg.pinv(B)
    D = B[..., 0, 0] * B[..., 1, 1] - B[..., 0, 1] * B[..., 1, 0]
    adj = np.stack([np.stack([B[..., 1, 1], -B[..., 0, 1]], -1),
                    np.stack([-B[..., 1, 0], B[..., 0, 0]], -1)], -2)
    return adj / D[..., None, None]


def _structure_batch(p):
    """Internal order per row: reals ascending, then conjugate pairs ``(l, conj l)``
    ascending by (real, imag).  Returns ``perm`` (N,n), ``nr`` (N,), ``mult`` (N,)."""
    N, n = p.shape
    cls = np.where(p.imag == 0, 0, np.where(p.imag > 0, 1, 2))
    order = np.lexsort((np.abs(p.imag), p.real, cls), axis=1)
    nr = np.sum(cls == 0, axis=1)
    perm = order.copy()
    for v in np.unique(nr):
        rows = nr == v
        nc = (n - v) // 2
        up, dn = order[rows, v:v + nc], order[rows, v + nc:]
        perm[rows, v::2] = up
        perm[rows, v + 1::2] = dn
    return perm, nr, multiplicity(p)


def _seeded_start(s, cr0, cp0):
    """Start ``s >= 1``: coordinates drawn from ``default_rng(s)``, the same for every
    system (so that a batch equals a loop)."""
    g = np.random.default_rng(s)
    a = np.broadcast_to(g.standard_normal((1,) + cr0.shape[1:]), cr0.shape)
    b = np.broadcast_to(g.standard_normal((1,) + cp0.shape[1:])
                        + 1j * g.standard_normal((1,) + cp0.shape[1:]), cp0.shape)
    return a, b


#: KNV method-0 sweeps of the probe start (see ``_robust_group``)
PROBE_SWEEPS = 2


def _robust_group(A, B, lam, nr, r, method, maxiter, rtol, sweeps=5, starts=None):
    """The kernel on a group with a common structure (``nr`` real poles, rank r).

    ``method="robust"``: from each start, KNV method-0 sweeps (``|det X|``, the measure of
    scipy's KNV0/YT) then the ``kappa_2`` refinement; the best start wins.  Start 0 is the
    greedy start, start s >= 1 uses coordinates drawn from ``default_rng(s)`` (the same
    for every system, so a batch equals a loop).  With ``starts=None`` (default), start 0
    is followed by a cheap probe of start 1: ``PROBE_SWEEPS`` sweeps only, refined only
    on the systems where its swept ``kappa_2`` already beats the refined result of start
    0 (a sign that start 0 ended in a poorer local minimum).  ``method="knv"``:
    Frobenius sweeps only.
    """
    N, n = lam.shape
    probe = starts is None and method != "knv" and r > 1
    if starts is None:
        starts = 1
    U0, U1, Zp = input_space(B, r)
    Sr, pr = bases(A, U1, lam[:, :nr].real, r, pbh=True)
    Sp, pp = bases(A, U1, lam[:, nr::2], r, pbh=True)
    cr0, cp0 = kn.greedy_start(Sr, Sp)
    k0 = kn.kappa(kn.build_Xr(Sr, Sp, cr0, cp0))
    its = np.zeros(N, dtype=int)
    conv = np.ones(N, dtype=bool)
    cr, cp, kap = cr0, cp0, k0
    refine = rf.refine_lean if n <= SMALL_N else rf.refine_lbfgs

    if r > 1 and method == "knv":
        cr, cp, its, conv = kn.knv_sweeps(Sr, Sp, cr0, cp0, maxiter, rtol, rule="frob")
    elif r > 1:
        for s in range(int(starts)):
            a, b = (cr0, cp0) if s == 0 else _seeded_start(s, cr0, cp0)
            a, b, sw, c1 = kn.det_sweeps(Sr, Sp, a, b, sweeps, rtol)
            a, b, it2, c2 = refine(Sr, Sp, a, b, maxiter, rtol)
            if n > SMALL_N:
                c2 = np.array([c2])
            ks = kn.kappa(kn.build_Xr(Sr, Sp, a, b))
            better = ks < kap
            cr = np.where(better[:, None, None], a, cr)
            cp = np.where(better[:, None, None], b, cp)
            conv = np.where(better, c2, conv) if s else c2
            kap = np.minimum(ks, kap)
            its = its + sw + it2
        if probe:
            a, b = _seeded_start(1, cr0, cp0)
            a, b, sw, _ = kn.det_sweeps(Sr, Sp, a, b, PROBE_SWEEPS, rtol)
            its = its + sw
            rows = np.flatnonzero(kn.kappa(kn.build_Xr(Sr, Sp, a, b)) < kap)
            if rows.size:
                a, b, it2, c2 = refine(Sr[rows], Sp[rows], a[rows], b[rows], maxiter, rtol)
                if n > SMALL_N:
                    c2 = np.array([c2])
                ks = kn.kappa(kn.build_Xr(Sr[rows], Sp[rows], a, b))
                better = ks < kap[rows]
                sel = rows[better]
                cr, cp = cr.copy(), cp.copy()
                cr[sel], cp[sel], kap[sel], conv[sel] = a[better], b[better], ks[better], c2[better]
                its[rows] += it2
    K, X, w, err, kap = rf.finish(A, B, U0, Zp, Sr, Sp, cr, cp, lam, nr, do_polish=True)
    return dict(K=K, X=X, w=w, err=err, kap=kap, k0=k0, its=its, conv=conv, pbh=pr | pp)


def _finish_plain(A, B, K, lam):
    w = match(np.linalg.eigvals(A - B @ K)[None], lam[None])[0]
    return w, float(rel_error(w[None], lam[None])[0])


def place(A, B, poles, *, state_names=None, input_names=None, **options) -> Placement:
    """Robust pole placement for ``u = -K x``: ``eig(A - B K) = poles``.

    KNV/Tits-Yang-type sweeps in
    subspace coordinates, a kappa_2 refinement, the exact rank(B) = n and
    rank(B) = 1 cases, a flagged Schur-type fallback for a pole repeated more
    than rank(B) times; every input must act on the model (its name in the
    message).  The options and their meaning: :func:`_engine`.

    Parameters
    ----------
    A : array_like, shape (n, n)
    B : array_like, shape (n, m)
    poles : sequence of complex
        Requested closed-loop poles [rad/s]; complex ones in conjugate pairs.
    state_names, input_names : sequence of str, optional
        Names of the states and inputs: kept on the result (with its alternatives) and used in
        error messages.
    **options
        ``method``, ``maxiter``, ``rtol``, ``pole_tol``, ``sweeps``, ``starts``,
        ``uncontrollable="keep"`` for partial placement (:func:`_engine` documents each).

    Returns
    -------
    Placement
        The most robust gain; ``alternatives`` holds any other equally robust one
        (ranked by ``||K||_F``, the secondary criterion: least control effort).

    Raises
    ------
    ValueError
        Bad shapes or values, poles not in conjugate pairs or of the wrong
        number, an input with no effect (a zero column of B), or an
        uncontrollable mode (named).

    Examples
    --------
    >>> pl = place([[0, 1], [0, 0]], [[0], [1]], [-1, -2])
    >>> pl.K.round(6).tolist()
    [[2.0, 3.0]]
    """
    A, B = check_system(A, B)
    n, m = B.shape
    names = list(input_names) if input_names is not None else [f"input {j}" for j in range(m)]
    if len(names) != m:
        raise ValueError(f"input_names must name the {m} inputs (columns of B), got {len(names)} names")
    # a column at the rounding level of B's largest entries acts on nothing (relative test: the
    # engine's rank of B ignores it too); B scaled by a power of two first, so no norm overflows
    Bs = B / pow2(maxabs(B))
    cn = np.linalg.norm(Bs, axis=0)
    floor = max(n, m) * np.finfo(float).eps * (np.linalg.norm(Bs, 2) if Bs.any() else 0.0)
    for j in range(m if B.any() else 0):   # a B of zeros: the engine's "B is zero" says it of all inputs at once
        if not cn[j] > floor:
            raise ValueError(
                f"{names[j]} has no effect on the model (its column of B is zero"
                f"{'' if cn[j] == 0 else f' at the rounding level of B, norm {np.linalg.norm(B[:, j]):.3g}'}): "
                f"the system is not controllable by {names[j]}"
            )
    with warnings.catch_warnings(record=True) as rec:    # the engine's warnings, re-issued at the caller
        warnings.simplefilter("always")
        pl = _engine(A, B, poles, **options)
    for w in rec:
        warnings.warn(w.message, w.category, stacklevel=2)
    if state_names is not None and len(state_names) != n:
        raise ValueError(f"state_names must name the {n} states (rows of A), got {len(state_names)} names")
    if state_names is None and input_names is None:
        return pl
    keep = dict(state_names=tuple(state_names) if state_names is not None else (),
                input_names=tuple(names) if input_names is not None else ())
    return dataclasses.replace(pl, alternatives=[dataclasses.replace(a, **keep) for a in pl.alternatives], **keep)


def _engine(A, B, poles, *, method="auto", maxiter=1000, rtol=1e-6, pole_tol=1e-8, sweeps=5,
            starts=None, uncontrollable="error") -> Placement:
    """Robust pole placement for ``u = -K x``: ``eig(A - B K) = poles``, ``kappa_2(X)`` small.

    Parameters
    ----------
    A : array_like, shape (n, n)
        State matrix [1/s]; real.
    B : array_like, shape (n, m) or (n,)
        Input matrix [state units / (s input unit)]; real.
    poles : sequence of complex, length n
        Requested closed-loop poles [rad/s]; complex ones in conjugate pairs (any order).
        A pole whose imaginary part is below ``1e-10 |p|`` (or at the rounding level of
        the system's scale) is taken as real.
    method : {"auto", "robust", "knv", "normal", "schur"}
        ``"robust"``: KNV-type sweeps on the Frobenius condition number, then a
        refinement of ``kappa_2(X)``; ``"knv"``: the sweeps only; ``"normal"``:
        rank(B) = n, a normal closed loop (``kappa_2 = 1``) of least ``||K||_F``;
        ``"schur"``: Schur-type assignment (any multiplicity; defective closed loop).
        ``"auto"`` picks ``"normal"`` for rank(B) = n, ``"schur"`` for a pole repeated
        more than rank(B) times (with a RuntimeWarning: no diagonalisable closed loop
        exists, the result is defective), ``"robust"`` otherwise (rank(B) = 1: the unique
        gain).  ``"robust"``, ``"knv"`` and ``"normal"`` raise a ValueError on a pole
        repeated more than rank(B) times, as scipy and python-control do.
    maxiter : int
        Most sweeps, and most refinement iterations per continuation stage (``"normal"``
        with n >= 3: most descent iterations per start); an integer >= 1.
    rtol : float
        Stop when the relative change of ``kappa_2(X)`` (and, in the sweeps, of the
        Frobenius measure; for ``"normal"``, of ``||K||_F^2``) between iterations is below
        this; in (0, 1).
    sweeps : int
        Most KNV method-0 sweeps before the refinement (``method="robust"``), an integer
        >= 0; ``"knv"`` (Frobenius sweeps only) sweeps up to ``maxiter`` times.
    starts : int, optional
        Starting points of ``"robust"`` (the greedy one, then seeded ones), each swept
        and refined; the best ``kappa_2`` wins; more starts escape poor local minima at
        a cost.  Default (None): the greedy start plus a cheap probe of the first seeded
        start (two sweeps, refined only where it already beats the greedy start's result).
        For ``"normal"`` (n >= 3): the closed-form start(s) of the ``||K||_F`` descent
        (default), plus seeded random ones up to ``starts``.
    pole_tol : float
        A warning is issued when the achieved poles are further than this (relative);
        > 0 (``inf``: never).
    uncontrollable : {"error", "keep"}
        What to do with uncontrollable modes (which no state feedback can move).
        ``"error"`` (default): a ValueError naming them.  ``"keep"``: partial
        placement; the poles are placed on the controllable part (an orthogonal
        staircase basis) with ``K`` zero on its complement, and the modes stay where
        they are.  ``poles`` then lists either all ``n`` closed-loop poles, the kept
        modes among them (each within ``KEEP_TOL`` relative; else a ValueError naming
        the mode), or only the ``k`` poles of the controllable part.  Kept modes in
        the closed right half-plane give a RuntimeWarning.

    Returns
    -------
    Placement

    Raises
    ------
    ValueError
        Bad shapes or values (complex A or B included), bad options, poles not in
        conjugate pairs, a wrong number of poles, an uncontrollable mode (named), a
        method that cannot serve the request, or a gain or closed loop out of the
        floating-point range.

    Warns
    -----
    RuntimeWarning
        Non-convergence (with the ``kappa_2`` reached), poles placed less accurately
        than ``pole_tol``, the Schur-type fallback of ``"auto"`` (defective closed loop),
        or kept uncontrollable modes in the closed right half-plane.

    Notes
    -----
    The problem is first scaled (``A`` and the poles by a power of two near the larger of
    ``max |A_ij|`` and ``max |p|``, ``B`` by one near ``max |B_ij|``, exactly), so that
    the rank, controllability and realness tests are relative to the scale of the system;
    the gain is scaled back.  Admissible subspaces and the gain formula follow [KNV1985,
    eqs. 2.3-2.5]; the sweeps are KNV method 1 on the Frobenius condition number; the
    Schur-type method follows [Varga1981].  Uncontrollable modes are found by the
    orthogonal staircase form, not by the rank of the controllability matrix.

    Examples
    --------
    >>> pl = place([[0, 1], [0, 0]], [[0], [1]], [-1, -2])
    >>> pl.K.round(6).tolist(), pl.method
    ([[2.0, 3.0]], 'unique')
    """
    opts = check_options("place", METHODS, method, maxiter, rtol, sweeps, starts, uncontrollable, pole_tol)
    A, B = check_system(A, B)
    q = parse_poles(poles)
    if not np.any(B):
        raise ValueError("B is zero: no input reaches any state, so no pole can be moved")
    fa, fb = (float(f) for f in system_scales(A, B, q))
    try:
        with np.errstate(all="ignore"):     # non-finite intermediates are rejected steps; results are checked
            pl, msgs = _place_scaled(A / fa, B / fb, q / fa, opts, fa)
    except np.linalg.LinAlgError as exc:
        raise ValueError(f"place: a linear-algebra step failed ({exc}); the system is numerically degenerate "
                         f"for this request (try method='schur')") from None
    pl = unscale(pl, A, B, fa, fb)
    for _, msg in msgs:
        warnings.warn(msg, RuntimeWarning, stacklevel=2)
    return pl


def _place_scaled(A, B, q, opts, unit):
    """:func:`place` on the scaled problem; ``unit`` converts poles back for messages.
    Returns the Placement (scaled units) and the warnings to issue, ``[(kind, text)]``."""
    n, m = B.shape
    method, pole_tol = opts["method"], opts["pole_tol"]
    if opts["uncontrollable"] == "keep":
        modes, T, kc = staircase(A, B)
        if modes.size:
            return _place_keep(A, B, q, modes, T, kc, opts, unit)
    p = check_poles(q, n, unit=unit)
    perm, nrs, mults = _structure_batch(p[None])
    perm, nr, mult = perm[0], int(nrs[0]), int(mults[0])
    lam = p[perm]
    r = int(_rank(B))
    modes, _, kc = staircase(A, B)
    if modes.size:
        txt = ", ".join(f"{fmt_pole(z, unit)}" for z in modes)
        raise ValueError(f"uncontrollable mode(s) at {txt}: no state feedback can move them "
                         f"(controllable subspace has dimension {kc} of {n})")
    meth = method
    if meth == "auto":
        meth = "schur" if mult > r else ("normal" if r == n else "robust")
    if meth != "schur" and mult > r:
        raise ValueError(f"pole {fmt_pole(most_repeated(p), unit)} is repeated {mult} times, more than rank(B) = {r}: "
                         f"no diagonalisable closed loop exists; use method='schur' (or 'auto')")
    if meth == "normal" and r < n:
        raise ValueError(f"method='normal' needs rank(B) = n = {n}, got rank {r}")
    msgs = []
    if meth == "normal" or (meth in ("robust", "knv") and r == n):
        pls = _place_normal(A, B, p, perm, lam, nr, q, opts)
        pl = Placement(**{**pls[0].__dict__, "alternatives": pls[1:]})
        return pl, msgs + checks(pl, pole_tol)
    if meth == "schur":
        pl = _place_schur(A, B, p, perm, lam, nr, mult, r, q, unit)
        if mult > r:
            how = "method='auto' fell back to" if method == "auto" else "method='schur' gave"
            msgs.append(("other", f"place: pole {fmt_pole(most_repeated(p), unit)} is requested {mult} times, "
                                  f"more than rank(B) = {r}: no diagonalisable closed loop exists, so {how} a Schur-type "
                                  f"assignment with a defective closed loop (Jordan block; those poles are "
                                  f"accurate to about eps^(1/{mult}) only)"))
        return pl, msgs + checks(pl, max(pole_tol, 10 * EPS ** (1.0 / mult)) if mult > r else pole_tol)
    try:
        g = _robust_group(A[None], B[None], lam[None], nr, r, meth, opts["maxiter"], opts["rtol"], opts["sweeps"],
                          opts["starts"])
        ok = bool(np.all(np.isfinite(g["K"])) and np.all(np.isfinite(g["X"])))
    except np.linalg.LinAlgError:
        ok = False
    if not ok:        # a degenerate eigenvector matrix (no admissible independent set was found)
        pl = _place_schur(A, B, p, perm, lam, nr, mult, r, q, unit)
        msgs.append(("other", f"place: the {meth} iteration met a singular eigenvector matrix; the gain comes from "
                              f"the Schur-type method instead (poles placed, kappa_2(X) = {pl.cond_X:.3g} not "
                              f"optimised)"))
        return pl, msgs + checks(pl, pole_tol)
    K, X, w, err, kap = g["K"][0], g["X"][0], g["w"][0], float(g["err"][0]), float(g["kap"][0])
    name, note = meth, ""
    if r == 1:
        name, note = "unique", "rank(B) = 1: the gain is unique"
        try:
            Ks = schur_place(A, B, lam, nr)
            ws, es = _finish_plain(A, B, Ks, lam)
            if es < err or not np.isfinite(err):
                K, w, err = Ks, ws, es
                note += " (computed by the Schur-type method, the more accurate here)"
        except ValueError:
            pass
    pl = make(A, B, K, X, p, perm, w, q, kap, float(g["k0"][0]), int(g["its"][0]),
               bool(g["conv"][0]), name, note)
    return pl, msgs + checks(pl, pole_tol)


def _place_keep(A, B, q, modes, T, kc, opts, unit):
    """Partial placement: the poles on the controllable subspace, the uncontrollable
    ``modes`` kept (``uncontrollable="keep"`` of :func:`place`); scaled problem."""
    from scipy.optimize import linear_sum_assignment
    n = A.shape[0]
    if q.size not in (n, kc):
        raise ValueError(f"need {n} poles (the kept uncontrollable modes among them) or the {kc} poles of "
                         f"the controllable part, got {q.size}")
    txt = ", ".join(f"{fmt_pole(z, unit)}" for z in modes)
    if q.size == n:
        p = check_poles(q, n, unit=unit)
        d = np.abs(modes[:, None] - p[None, :])
        rows, cols = linear_sum_assignment(d)
        scale = np.maximum(np.abs(modes[rows]), 1.0)
        miss = rows[d[rows, cols] > KEEP_TOL * scale]
        if miss.size:
            raise ValueError(f"uncontrollable mode {fmt_pole(modes[miss[0]], unit)} is not among the requested poles: "
                             f"with uncontrollable='keep' request the modes ({txt}) among the {n} poles, "
                             f"or only the {kc} poles of the controllable part")
        kept_idx = np.empty(modes.size, dtype=int)
        kept_idx[rows] = cols
        ctrl_idx = np.setdiff1d(np.arange(n), kept_idx)
        pc, qc = p[ctrl_idx], q[ctrl_idx]
        qall = q
    else:
        pc = check_poles(q, kc, where="controllable part", unit=unit)
        qc = q
        p = np.concatenate([pc, modes])
        qall = np.concatenate([q, modes])
        ctrl_idx, kept_idx = np.arange(kc), kc + np.arange(modes.size)
    msgs = []
    bad = modes[modes.real >= 0]
    if bad.size:
        msgs.append(("other", f"place: uncontrollable mode(s) at {', '.join(f'{fmt_pole(z, unit)}' for z in bad)} kept "
                              f"in the closed right half-plane: the closed loop is not stable"))
    # orthonormal basis [Qc, Qu] of the controllable subspace (spanned by T[:, :kc]) and its complement
    Q, _ = np.linalg.qr(T[:, :kc], mode="complete")
    Qc, Qu = Q[:, :kc], Q[:, kc:]
    sub, sub_msgs = _place_scaled(Qc.T @ A @ Qc, Qc.T @ B, qc, {**opts, "uncontrollable": "error"}, unit)
    msgs += [mm for mm in sub_msgs if mm[0] == "other"]     # accuracy and convergence: checked below, for all
    K = sub.K @ Qc.T
    Acl = A - B @ K
    # kept mode mu, eigenvector v of Au = Qu^T A Qu: x = Qc y + Qu v with
    # (Acl_c - mu I) y = -A12 v, since the closed loop is [[Acl_c, A12], [0, Au]] in [Qc, Qu]
    Au, A12 = Qu.T @ A @ Qu, Qc.T @ A @ Qu
    mu, V = np.linalg.eig(Au)
    idx = rf.match_index(mu[None], modes[None])[0]
    mu_m, V = mu[idx], V[:, idx]
    Aclc = Qc.T @ Acl @ Qc
    Xk = np.empty((n, modes.size), dtype=complex)
    for j, z in enumerate(mu_m):
        y = np.linalg.lstsq(Aclc - z * np.eye(kc), -A12 @ V[:, j], rcond=None)[0]
        Xk[:, j] = Qc @ y + Qu @ V[:, j]
    X = np.empty((n, n), dtype=complex)
    w = np.empty(n, dtype=complex)
    X[:, ctrl_idx], w[ctrl_idx] = Qc @ sub.X, sub.poles
    X[:, kept_idx], w[kept_idx] = Xk, mu_m
    X /= np.linalg.norm(X, axis=0)
    kap = float(np.linalg.cond(X))
    err = float(rel_error(w[None], qall[None])[0])
    note = (f"partial placement: uncontrollable mode(s) {txt} kept (controllable part of dimension {kc}, "
            f"placed by {sub.method}); kappa_2 counts the kept modes' eigenvectors, which K cannot shape")
    if sub.note:
        note += f"; {sub.note}"
    pl = Placement(K=K, poles=w, requested=p, X=X, cond_X=kap, norm_K=float(np.linalg.norm(K)),
                   pole_error=err, iterations=sub.iterations, converged=sub.converged, method=sub.method,
                   note=note, start_cond_X=sub.start_cond_X, eig_cond=eig_figures(X),
                   departure_rel=departure(Acl, w))
    return pl, msgs + checks(pl, opts["pole_tol"])


def _place_normal(A, B, p, perm, lam, nr, q, opts):
    n = A.shape[0]
    Bp = _pinv_full(B)
    if n == 1:
        Ms, its, conv = lam.real.reshape(1, 1, 1), 0, True
        note = "rank(B) = n = 1: the gain is unique"
    elif n == 2:
        Ms, its, conv = normal_2x2(A[None], Bp[None], lam[None], nr)[0], 0, True
        note = {0: "two equally robust normal closed loops [[a, b], [-b, a]] and [[a, -b], [b, a]], "
                   "ranked by ||K||_F",
                2: "rank(B) = n: any orthonormal X is admissible; the normal closed loop of least "
                   "||K||_F is returned (for distinct real poles they form a one-parameter family)"}[nr]
    else:
        Ms, its, conv = normal_general(A, Bp, lam, nr, maxiter=opts["maxiter"], rtol=opts["rtol"],
                                       starts=opts["starts"])
        note = ("rank(B) = n: normal closed loops Q D Q^T (kappa_2 = 1) form a continuous family; the one of "
                "least ||K||_F found by a quasi-Newton descent on O(n)"
                + (f" ({len(Ms)} distinct minima from the starts, ranked)" if len(Ms) > 1 else ""))
    out = []
    for M in Ms:
        K = Bp @ (A - M)
        X = eigvecs_normal(M, lam, nr)
        w, _ = _finish_plain(A, B, K, lam)
        kap = float(np.linalg.cond(X))
        out.append(make(A, B, K, X, p, perm, w, q, kap, 1.0, its, conv, "normal", note))
    return sorted(out, key=lambda pl: pl.norm_K)


def _place_schur(A, B, p, perm, lam, nr, mult, r, q, unit=1.0):
    K = schur_place(A, B, lam, nr, unit=unit)
    w_all, V = np.linalg.eig(A - B @ K)
    idx = rf.match_index(w_all[None], lam[None])[0]
    w, X = w_all[idx], V[:, idx]
    X = X / np.linalg.norm(X, axis=0)
    kap = float(np.linalg.cond(X)) if np.all(np.isfinite(X)) else float("inf")
    note = "Schur-type assignment [Varga1981]"
    if mult > r:
        note += (f"; a pole is repeated {mult} times > rank(B) = {r}, so the closed loop is defective "
                 f"(Jordan block): X holds computed eigenvectors, nearly dependent, and the computed "
                 f"poles of a Jordan block of size k are accurate to about eps^(1/k) only")
    return make(A, B, K, X, p, perm, w, q, kap, kap, 0, True, "schur", note)

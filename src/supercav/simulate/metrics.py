"""Step-response metrics, written once for one response or N at once.

The definitions are those of MATLAB ``stepinfo`` and python-control ``step_info``: rise time from
10 % to 90 % of the steady state (first crossings), settling time to stay within 2 % of it (the last
time outside the band; linear interpolation between samples), the minimum and maximum after the
rise, overshoot and undershoot in percent of ``|steady state|``, the peak absolute value and its
time.  The steady state is given (the exact DC gain ``-A_cl^-1 B``), not taken from the last sample.

A metric that does not exist is undefined: ``None`` for one response, NaN in a batch, with the
reason in ``note``.  Besides the cases of the peers (a zero steady state; never reaching 10/90 %;
not settled within the samples), the percentages are undefined where the steady state is small
beside the transient: ``|y_final| < MEANINGFUL_FINAL_FRACTION * max|y|`` (a response that swings far
and settles near zero, e.g. a pitch rate that returns nearly to zero after a deflection step); there
a percentage of ``y_final`` measures nothing, and the peak and its time are the metrics to read.

Overshoot ``100 (max(y / y_final) - 1)`` and undershoot ``-100 min(y / y_final)`` (MATLAB ``stepinfo``)
are reported only up to :data:`PERCENT_LIMIT` = 100 % (an excursion of at most ``|y_final|``); a larger
value is undefined (None / NaN; the peak, its time and its ratio to ``|y_final|`` in ``note``).  A
second-order response without zeros overshoots by ``exp(-pi zeta / sqrt(1 - zeta^2)) < 100 %`` for
every damping ``zeta > 0``; a larger percentage comes from a zero that makes ``|y_final|`` small beside
the transient and grows without bound as ``y_final -> 0``: the 967.7 % of the paper's ``q / delta_f``
(DC gain -0.0038, peak 0.041) measures the small DC gain, not damping.  The rise and settling times
keep the looser :data:`MEANINGFUL_FINAL_FRACTION` bound (a response that rises through its final
value on the way to a larger peak still has a rise time and a settling band about ``y_final``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from supercav._validate import brief
from supercav.simulate._closedform import Closed, head_values, modal_grid, refine_extremum, refine_root, value
from supercav.simulate.linear import EIG_COND_LIMIT, step_values

__all__ = ["StepInfo", "step_info", "MEANINGFUL_FINAL_FRACTION", "PERCENT_LIMIT", "exact_step_info"]

#: Below this ratio of ``|y_final|`` to the largest ``|y|`` the rise, settling and percentage metrics
#: (all relative to ``y_final``) are reported as undefined (module docstring).
MEANINGFUL_FINAL_FRACTION = 0.05
#: Largest overshoot or undershoot reported [% of ``|y_final|``]; above it the percentage is undefined
#: and the peak is the metric to read (the bound of every second-order response without zeros; module
#: docstring).
PERCENT_LIMIT = 100.0


def _limit_percentages(over, under, peak, peak_time, yf, note):
    """Rows: overshoot and undershoot above :data:`PERCENT_LIMIT` made undefined, with the peak in ``note``."""
    big_o, big_u = over > PERCENT_LIMIT, under > PERCENT_LIMIT  # NaN compares False
    for k in np.flatnonzero(big_o | big_u):
        which = " and ".join(w for w, b in (("overshoot", big_o[k]), ("undershoot", big_u[k])) if b)
        text = (f"{which} undefined (beyond {PERCENT_LIMIT:g} % of the steady state {yf[k]:.4g}): read the peak "
                f"|y| {peak[k]:.4g} at {peak_time[k]:.4g} s, {peak[k] / abs(yf[k]):.3g} x |steady state|")
        note[k] = f"{text}; {note[k]}" if note[k] else text
    return np.where(big_o, np.nan, over), np.where(big_u, np.nan, under)


@dataclass(frozen=True)
class StepInfo:
    """Metrics of one step response (numbers or None) or of N (arrays, NaN where undefined).

    Attributes
    ----------
    steady_state : float or ndarray
        ``y_final`` [output unit].
    rise_time, settling_time, peak_time : float, None or ndarray
        [s].
    settling_min, settling_max : float, None or ndarray
        Smallest and largest ``y`` from the 90 % rise on [output unit].
    overshoot, undershoot : float, None or ndarray
        [%] of ``|y_final|``; undefined above :data:`PERCENT_LIMIT` (module docstring).
    peak : float or ndarray
        Largest ``|y|`` [output unit].
    note : str or ndarray of str
        Why a metric is undefined (``""`` when all are defined).
    """

    steady_state: object
    rise_time: object
    settling_time: object
    settling_min: object
    settling_max: object
    overshoot: object
    undershoot: object
    peak: object
    peak_time: object
    note: object = ""


def _interp_cross(t, y, k, level):
    """Rows: time where y crosses ``level`` between samples k-1 and k (linear), t[0] at k = 0."""
    rows = np.arange(t.shape[0])
    km = np.maximum(k - 1, 0)
    t0, t1 = t[rows, km], t[rows, k]
    y0, y1 = y[rows, km], y[rows, k]
    same = y1 == y0
    val = t0 + (level - y0) * (t1 - t0) / np.where(same, 1.0, y1 - y0)
    val = np.where(same, t1, val)
    return np.where(k == 0, t[rows, 0], val)


def _check(t, y, yfinal):
    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    if t.ndim == 0 or y.ndim == 0:
        raise ValueError("step_info needs a time vector t and a response y (arrays of samples)")
    if y.ndim > 2 or t.ndim > 2:
        raise ValueError(f"step_info: y must be one response (T,) or N responses (N, T), got shape {y.shape}")
    if t.shape[-1] != y.shape[-1]:
        raise ValueError(f"step_info: t and y must have the same number of samples, got {t.shape[-1]} and "
                         f"{y.shape[-1]}")
    if t.shape[-1] < 2:
        raise ValueError("step_info needs at least two samples")
    if not (np.all(np.isfinite(t)) and np.all(np.diff(t, axis=-1) > 0)):
        raise ValueError("step_info: t must be finite and strictly increasing")
    if not np.all(np.isfinite(y)):
        raise ValueError("step_info: y contains NaN or inf (the response diverged or overflowed)")
    single = y.ndim == 1
    y2 = y[None] if single else y
    t2 = np.broadcast_to(t, y2.shape) if t.ndim == 1 else t
    if t2.shape != y2.shape:
        raise ValueError(f"step_info: t of shape {t.shape} does not fit y of shape {y.shape}")
    yf = np.broadcast_to(np.asarray(yfinal if yfinal is not None else y2[:, -1], dtype=float), (y2.shape[0],))
    return single, t2, y2, yf


def step_info(t, y, yfinal=None, *, settling_band: float = 0.02, rise_range=(0.1, 0.9)) -> StepInfo:
    """Step metrics of one response ``y (T,)`` or of N responses ``y (N, T)`` (module docstring).

    Parameters
    ----------
    t : array_like, shape (T,) or (N, T)
        Times [s], strictly increasing.
    y : array_like, shape (T,) or (N, T)
        Response(s) of one output to a unit step.
    yfinal : float or array_like (N,), optional
        Steady state (the exact DC gain); default: the last sample.  A non-finite value makes the
        metrics undefined (an unstable or marginal response has no steady state).
    settling_band : float
        Settling band, fraction of ``|yfinal|``, in (0, 1).
    rise_range : pair of float
        Fractions of ``yfinal`` between which the rise time is measured, ``0 <= lo < hi <= 1``.

    Returns
    -------
    StepInfo

    Examples
    --------
    >>> t = np.linspace(0, 10, 10001)
    >>> m = step_info(t, 1 - np.exp(-t), 1.0)
    >>> round(m.rise_time, 3), m.overshoot, round(m.settling_time, 2)
    (2.197, 0.0, 3.91)
    """
    if not (0.0 < float(settling_band) < 1.0):
        raise ValueError(f"settling_band must be in (0, 1), got {brief(settling_band)}")
    lo, hi = (float(v) for v in rise_range)
    if not (0.0 <= lo < hi <= 1.0):
        raise ValueError(f"rise_range must satisfy 0 <= lo < hi <= 1, got {brief(rise_range)}")
    single, t, y, yf = _check(t, y, yfinal)
    return _info(single, t, y, yf, float(settling_band), lo, hi)


def _info(single, t, y, yf, settling_band, lo, hi, limit=True) -> StepInfo:
    """:func:`step_info` on checked rows ``t, y (N, T)``, ``yf (N,)`` (``limit=False``: the percentages
    without :data:`PERCENT_LIMIT`, for :func:`exact_step_info` to refine first)."""
    N, T = y.shape
    rows = np.arange(N)
    absy = np.abs(y)
    ymax = absy.max(axis=1)
    kp = np.argmax(absy, axis=1)
    peak, peak_time = ymax, t[rows, kp]
    finite = np.isfinite(yf)
    tiny = np.finfo(float).tiny
    zero = finite & ((yf == 0.0) | (np.abs(yf) <= 1e-12 * np.maximum(ymax, tiny)))
    small = finite & ~zero & (np.abs(yf) < MEANINGFUL_FINAL_FRACTION * ymax)
    ok = finite & ~zero & ~small
    d = np.where(ok, yf, 1.0)
    yn = y / d[:, None]
    rise = np.full(N, np.nan)
    mlo, mhi = yn >= lo, yn >= hi
    has = mlo.any(axis=1) & mhi.any(axis=1) & ok
    klo, khi = np.argmax(mlo, axis=1), np.argmax(mhi, axis=1)
    rise[has] = (_interp_cross(t, yn, khi, hi) - _interp_cross(t, yn, klo, lo))[has]
    after = np.arange(T)[None, :] >= khi[:, None]
    smin = np.where(has, np.where(after, y, np.inf).min(axis=1), np.nan)
    smax = np.where(has, np.where(after, y, -np.inf).max(axis=1), np.nan)
    over = np.where(ok, np.maximum(0.0, (yn.max(axis=1) - 1.0) * 100.0) + 0.0, np.nan)
    under = np.where(ok, np.maximum(0.0, -yn.min(axis=1) * 100.0) + 0.0, np.nan)
    outside = np.abs(yn - 1.0) > settling_band
    any_out = outside.any(axis=1)
    last = T - 1 - np.argmax(outside[:, ::-1], axis=1)
    unsettled = any_out & (last == T - 1)
    k = np.minimum(last + 1, T - 1)
    level = np.where(yn[rows, k - 1] > 1.0, 1.0 + settling_band, 1.0 - settling_band)
    settle = np.where(any_out, _interp_cross(t, yn, k, level), t[:, 0])
    settle = np.where(ok & ~unsettled, settle, np.nan)
    note = np.full(N, "", dtype=object)
    note[~finite] = "no steady state (non-finite DC gain: the response does not settle)"
    note[zero] = "zero steady state: rise, settling, overshoot and undershoot are undefined"
    note[small] = (f"steady state below {MEANINGFUL_FINAL_FRACTION:g} of the peak |y|: percentages of it and the "
                   "rise and settling measured on it are undefined; read the peak and its time")
    note[ok & ~has] = "the response does not reach the rise levels within the samples"
    note[ok & has & unsettled] = "not settled within the samples"
    if limit:
        over, under = _limit_percentages(over, under, peak, peak_time, yf, note)
    if single:
        def s(v):
            v = float(v[0])
            return None if np.isnan(v) else v
        return StepInfo(steady_state=float(yf[0]), rise_time=s(rise), settling_time=s(settle),
                        settling_min=s(smin), settling_max=s(smax), overshoot=s(over), undershoot=s(under),
                        peak=float(peak[0]), peak_time=float(peak_time[0]), note=str(note[0]))
    return StepInfo(steady_state=yf.copy(), rise_time=rise, settling_time=settle, settling_min=smin,
                    settling_max=smax, overshoot=over, undershoot=under, peak=peak, peak_time=peak_time,
                    note=note)


# -- exact metrics of linear step responses ------------------------------------------------------------

#: Default time samples of :func:`exact_step_info` on ``[0, t_end]``: they bracket the crossings and the
#: extrema, which are then refined on the closed-form response.
EXACT_SAMPLES = 129
#: Samples per period of the fastest oscillatory mode that the bracketing grid must hold; a response that
#: oscillates faster is evaluated on a finer grid of its own (a power of 2 plus one samples).
SAMPLES_PER_PERIOD = 16
#: Finest bracketing grid [samples].
MAX_SAMPLES = 65537
#: A mode faster than the uniform grid resolves (``|lambda| dt`` above :data:`HEAD_LAMBDA_DT`) acts in the first
#: few of its time constants, between two samples: such a row gets a geometric head of samples
#: ``t_k = HEAD_LAMBDA_DT / max|lambda| * HEAD_RATIO^k`` up to the first uniform step, spaced at about a quarter
#: of ``t`` itself, so that each mode's extrema (near ``t ~ 1 / |lambda|``) are bracketed.  Without it the
#: extrema of a fast real mode were missed (measured: a 7 % lower peak of ``q`` for a depth-holding LQR loop of
#: the dk2003 model with poles from -860 to -4 rad/s; an undershoot of 3.17 % reported as 0 for the poles
#: -1, -100 and a zero at +20).
HEAD_LAMBDA_DT = 0.25
HEAD_RATIO = 1.25
#: The head's count is rounded up to a multiple of this (rows of one count form one group of the batch).
HEAD_BLOCK = 8


def exact_step_info(A, b, c, *, t_end=None, samples: int = EXACT_SAMPLES, settling_band: float = 0.02,
                    rise_range=(0.1, 0.9), t_end_factor: float = 10.0) -> StepInfo:
    """Step metrics of ``y = c x`` for ``dx/dt = A x + b`` from rest, exact to rounding: one model or N.

    The closed-form response of the eigen-decomposition is sampled on ``samples`` points of
    ``[0, t_end]`` (more where a mode oscillates faster than :data:`SAMPLES_PER_PERIOD` samples per
    period); :func:`step_info` on those samples brackets the rise and settling crossings and the
    extrema, which are then refined by Newton's method on the closed form.  The steady state is
    ``-c A^-1 b``.  A nearly defective ``A`` (eigenvector condition number above
    :data:`supercav.simulate.linear.EIG_COND_LIMIT`) is sampled by the matrix exponential and its
    metrics interpolated (noted).

    Parameters
    ----------
    A : ndarray, shape (n, n) or (N, n, n)
        Asymptotically stable matrices.
    b : ndarray, shape (n,) or (N, n)
    c : ndarray, shape (n,) or (N, n)
        Output row.
    t_end : float or ndarray (N,), optional
        Window [s]; default ``t_end_factor / min|Re(lambda)|``.
    samples : int
        Bracketing samples, >= 16.

    Returns
    -------
    StepInfo
    """
    A = np.asarray(A, dtype=float)
    single = A.ndim == 2
    A3 = A[None] if single else A
    N, n = A3.shape[0], A3.shape[-1]
    b2 = np.broadcast_to(np.asarray(b, dtype=float), (N, n))
    c2 = np.broadcast_to(np.asarray(c, dtype=float), (N, n))
    if int(samples) != samples or samples < 16:
        raise ValueError(f"samples must be an integer >= 16, got {brief(samples)}")
    lam, V = np.linalg.eig(A3)
    if np.any(lam.real >= 0):
        raise ValueError("exact_step_info needs asymptotically stable matrices (every eigenvalue in the open left "
                         "half plane)")
    with np.errstate(all="ignore"):
        cond = np.linalg.cond(V)
    ok = np.isfinite(cond) & (cond < EIG_COND_LIMIT)
    Vs = np.where(ok[:, None, None], V, np.eye(n))
    w = np.linalg.solve(Vs, b2[:, :, None].astype(complex))[:, :, 0]
    cv = np.einsum("Nj,Njk->Nk", c2.astype(complex), Vs)
    r = cv * w
    dc = np.sum(-r / lam, axis=-1).real
    dc_exact = -np.einsum("Nj,Nj->N", c2, np.linalg.solve(A3, b2[:, :, None])[:, :, 0])
    dc = np.where(ok, dc, dc_exact)
    te = (t_end_factor / np.min(np.abs(lam.real), axis=1)) if t_end is None else \
        np.broadcast_to(np.asarray(t_end, dtype=float), (N,))
    if not np.all(np.isfinite(te) & (te > 0)):
        bad = te[~(np.isfinite(te) & (te > 0))][0]
        raise ValueError(f"t_end must be finite and > 0 [s] (the window of the step), got {brief(float(bad))}")
    # samples per row: enough for the fastest oscillation (a deterministic function of the row alone)
    periods = np.max(np.abs(lam.imag), axis=1) * te / (2 * np.pi)
    need = np.maximum(samples, SAMPLES_PER_PERIOD * periods + 1)
    size = np.where(need <= samples, samples, np.minimum(2 ** np.ceil(np.log2(np.maximum(need - 1, 1))) + 1,
                                                        MAX_SAMPLES)).astype(int)
    # the geometric head of rows whose fastest mode the uniform grid does not resolve (HEAD_LAMBDA_DT)
    fastest = np.max(np.abs(lam), axis=1)
    h0 = HEAD_LAMBDA_DT / fastest
    with np.errstate(divide="ignore"):   # rounded up to a multiple of HEAD_BLOCK: few groups, each row's own count
        heads = np.where(ok & (fastest * te / (size - 1) > HEAD_LAMBDA_DT),
                         HEAD_BLOCK * np.ceil(np.log(te / (size - 1) / h0) / np.log(HEAD_RATIO) / HEAD_BLOCK),
                         0).astype(int)
    out = {k: np.full(N, np.nan) for k in ("rise", "settle", "smin", "smax", "over", "under", "peak", "tpeak")}
    notes = np.full(N, "", dtype=object)
    for T, H in sorted(set(zip(size.tolist(), heads.tolist()))):
        rows = np.flatnonzero((size == T) & (heads == H))
        t = te[rows, None] * np.linspace(0.0, 1.0, int(T))[None, :]
        y = modal_grid(lam[rows], r[rows], t)
        if H:   # the head, below the first uniform step, by the closed form; merged in time order: H points per
            # row from h0 to its first step t[:, 1] by the ratio (dt / h0)^(1/H) <= HEAD_RATIO (a function of the row)
            th = h0[rows, None] * (t[:, 1:2] / h0[rows, None]) ** (np.arange(H)[None, :] / H)
            yh = head_values(lam[rows], r[rows], th)
            t = np.concatenate([t[:, :1], th, t[:, 1:]], axis=1)
            y = np.concatenate([y[:, :1], yh, y[:, 1:]], axis=1)
        bad = np.flatnonzero(~ok[rows])
        for k in bad:  # nearly defective: sampled by the matrix exponential, not refined
            y[k] = step_values(A3[rows[k]], b2[rows[k]], t[k], W=c2[rows[k]][None])[0]
        info = _info(False, t, y, dc[rows], float(settling_band), *(float(v) for v in rise_range), limit=False)
        ref = _refine(Closed(lam[rows], r[rows]), t, y, dc[rows], info, ok[rows], settling_band, rise_range)
        note = info.note.copy()
        ref["over"], ref["under"] = _limit_percentages(ref["over"], ref["under"], ref["peak"], ref["tpeak"],
                                                       dc[rows], note)  # on the refined extrema
        for k, v in ref.items():
            out[k][rows] = v
        notes[rows] = note
        for k in bad:
            notes[rows[k]] = (f"{notes[rows[k]]}; " if notes[rows[k]] else "") + (
                f"nearly defective closed loop: metrics interpolated on {int(T)} samples")
    if single:
        def s(v):
            v = float(v[0])
            return None if np.isnan(v) else v
        return StepInfo(steady_state=float(dc[0]), rise_time=s(out["rise"]), settling_time=s(out["settle"]),
                        settling_min=s(out["smin"]), settling_max=s(out["smax"]), overshoot=s(out["over"]),
                        undershoot=s(out["under"]), peak=float(out["peak"][0]), peak_time=float(out["tpeak"][0]),
                        note=str(notes[0]))
    return StepInfo(steady_state=dc, rise_time=out["rise"], settling_time=out["settle"], settling_min=out["smin"],
                    settling_max=out["smax"], overshoot=out["over"], undershoot=out["under"], peak=out["peak"],
                    peak_time=out["tpeak"], note=notes)


def _refine(cf, t, y, dc, info, ok, band, rise_range):
    """Refine the sampled metrics of ``info`` on the closed form (rows with ``ok``)."""
    N, T = y.shape
    rows = np.arange(N)
    res = {"rise": info.rise_time.copy(), "settle": info.settling_time.copy(), "smin": info.settling_min.copy(),
           "smax": info.settling_max.copy(), "over": info.overshoot.copy(), "under": info.undershoot.copy(),
           "peak": info.peak.copy(), "tpeak": info.peak_time.copy()}
    d = np.where(dc != 0, dc, 1.0)
    yn = y / d[:, None]

    def crossing_time(level_frac, k):
        """Exact crossing of ``level_frac * dc`` between samples k-1 and k (k >= 1)."""
        k = np.clip(k, 1, T - 1)
        t0, t1 = t[rows, k - 1], t[rows, k]
        y0, y1 = yn[rows, k - 1], yn[rows, k]
        same = y1 == y0
        guess = np.where(same, t1, t0 + (level_frac - y0) * (t1 - t0) / np.where(same, 1.0, y1 - y0))
        return refine_root(cf, level_frac * dc, t0, t1, guess)

    lo, hi = rise_range
    has = np.isfinite(res["rise"]) & ok
    if has.any():
        klo, khi = np.argmax(yn >= lo, axis=1), np.argmax(yn >= hi, axis=1)
        tlo = np.where(klo == 0, t[:, 0], crossing_time(lo, klo))
        thi = np.where(khi == 0, t[:, 0], crossing_time(hi, khi))
        res["rise"] = np.where(has, thi - tlo, res["rise"])
    st = np.isfinite(res["settle"]) & ok
    if st.any():
        outside = np.abs(yn - 1.0) > band
        last = T - 1 - np.argmax(outside[:, ::-1], axis=1)
        k = np.minimum(last + 1, T - 1)
        edge = np.where(yn[rows, k - 1] > 1.0, 1.0 + band, 1.0 - band)
        ts = crossing_time(edge, k)
        res["settle"] = np.where(st & outside.any(axis=1), ts, res["settle"])
    # extrema: refine the sample extremum by Newton on y' = 0 within the neighbouring samples
    def extremum(kk):
        kk = np.clip(kk, 0, T - 1)
        t0 = t[rows, np.maximum(kk - 1, 0)]
        t1 = t[rows, np.minimum(kk + 1, T - 1)]
        return refine_extremum(cf, t0, t1, t[rows, kk])

    after = (np.arange(T)[None, :] >= np.argmax(yn >= rise_range[1], axis=1)[:, None])
    has_after = np.isfinite(res["smin"]) & ok
    if has_after.any():
        ka = np.argmin(np.where(after, y, np.inf), axis=1)
        kb = np.argmax(np.where(after, y, -np.inf), axis=1)
        ya = value(cf, np.where((ka > 0) & (ka < T - 1), extremum(ka), t[rows, ka]), 0)
        yb = value(cf, np.where((kb > 0) & (kb < T - 1), extremum(kb), t[rows, kb]), 0)
        edge = rise_range[1] * dc  # y at the exact end of the rise: part of the response "once it has risen"
        res["smin"] = np.where(has_after, np.minimum(np.minimum(res["smin"], ya), edge), res["smin"])
        res["smax"] = np.where(has_after, np.maximum(np.maximum(res["smax"], yb), edge), res["smax"])
    kp = np.argmax(np.abs(y), axis=1)
    tp = np.where(ok & (kp > 0) & (kp < T - 1), extremum(kp), t[rows, kp])
    yp = np.abs(value(cf, tp, 0))
    better = yp >= res["peak"]
    res["tpeak"] = np.where(better, tp, res["tpeak"])
    res["peak"] = np.where(better, yp, res["peak"])
    defined = np.isfinite(res["over"]) & ok
    if defined.any():
        kx, kn = np.argmax(yn, axis=1), np.argmin(yn, axis=1)
        tx = np.where((kx > 0) & (kx < T - 1), extremum(kx), t[rows, kx])
        tn = np.where((kn > 0) & (kn < T - 1), extremum(kn), t[rows, kn])
        ymaxn = np.maximum(value(cf, tx, 0) / d, yn.max(axis=1))
        yminn = np.minimum(value(cf, tn, 0) / d, yn.min(axis=1))
        res["over"] = np.where(defined, np.maximum(0.0, (ymaxn - 1.0) * 100.0) + 0.0, res["over"])
        res["under"] = np.where(defined, np.maximum(0.0, -yminn * 100.0) + 0.0, res["under"])
    return res

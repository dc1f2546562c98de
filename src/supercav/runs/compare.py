"""The outcome of a run against the same run at half the step (``--check-step``, the hardware study).

A step check is an outcome test, not an accuracy test: both runs completed, or both diverged (or left
their model) within two steps of each other, and every peak value within :data:`PEAK_TOLERANCE` of the
other run's.  Peaks are refined between records (the vertex of the parabola through the largest sample
and its neighbours) and the value at the end of the common interval is interpolated (scipy PCHIP), so
that runs recorded at different instants are compared on the same interval and not on their sampling.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np
from scipy.interpolate import PchipInterpolator

from supercav.runs.check import divergence
from supercav.simulate.response import TimeResponse

__all__ = ["PEAK_TOLERANCE", "StepCheck", "compare_runs"]

#: Relative change [-] of a peak value at half the step beyond which the step check calls the outcome
#: changed.  An outcome test, not an accuracy test: at the default step (``|lambda| dt = 0.25``) RK4 moves
#: the peaks by about 1e-5 relative (supercav.simulate.closedloop._grid); a step that decides the outcome
#: moves them by tens of percent.
PEAK_TOLERANCE = 0.01


@dataclass(frozen=True)
class StepCheck:
    """The run repeated at half the step: does the outcome change?

    Attributes
    ----------
    dt_half : float
    same_outcome : bool
        Both completed, or both stopped within two steps of each other; and every peak value within
        :data:`PEAK_TOLERANCE` of the other run's.
    max_difference : dict
        Largest difference of each state over the common recorded times [state units].
    peaks : dict
        Name -> ``(peak at dt, peak at dt/2)``: the deviation of each state from trim [state units], each
        deflection [deg] and the planing force [N], over the time both runs cover (before a stop).
    t_stop : tuple
        Divergence times [s] at dt and dt/2 (None: completed), where a state passed its bound
        (:func:`supercav.runs.check.divergence`).
    message : str
    """

    dt_half: float
    same_outcome: bool
    max_difference: dict
    message: str
    peaks: dict = None
    t_stop: tuple = (None, None)



def _local_step(nodes, t) -> float:
    """The grid step [s] that contains ``t``."""
    k = int(np.clip(np.searchsorted(nodes, t), 1, len(nodes) - 1))
    return float(nodes[k] - nodes[k - 1])


def _refined_max(t, y) -> float:
    """Largest value of ``y`` sampled at ``t``: at an interior sample, the vertex of the parabola through it
    and its neighbours (the peak between samples, not the sample nearest to it)."""
    k = int(np.argmax(y))
    if 0 < k < len(y) - 1 and t[k - 1] < t[k] < t[k + 1]:
        a, b, c = np.polyfit(t[k - 1:k + 2] - t[k], y[k - 1:k + 2], 2)
        if a < 0 and t[k - 1] - t[k] <= -b / (2 * a) <= t[k + 1] - t[k]:
            return float(max(y[k], c - b * b / (4 * a)))
    return float(y[k])


def _peak_values(r: TimeResponse, x_trim, t_max: float) -> dict:
    """Peaks of ``|y|`` over ``t <= t_max``: refined between samples (:func:`_refined_max`), the value at
    ``t_max`` included (shape-preserving cubic between records, scipy PCHIP), so that runs recorded at
    different instants are compared on the same interval and not on their sampling."""
    keep = r.t <= t_max
    tt, first = np.unique(r.t, return_index=True)

    def peak(y):
        at = PchipInterpolator(tt, y[first])(t_max) if tt.size > 1 else y[0]
        tk, yk = r.t[keep], y[keep]
        return float(max(_refined_max(tk, yk), _refined_max(tk, -yk), abs(float(at))))

    out = {s: peak(r.x[:, k] - x_trim[k]) for k, s in enumerate(r.state_names)}
    out.update({f"{n} [deg]": math.degrees(peak(r.u[:, j])) for j, n in enumerate(r.input_names)})
    if "planing_force_N" in r.outputs:
        out["planing force [N]"] = peak(r.outputs["planing_force_N"])
    return out


def compare_runs(a: TimeResponse, b: TimeResponse, nodes, x_trim, bounds, dt: float | None = None,
                 left=(None, None)) -> StepCheck:
    """The outcome of run ``a`` (grid ``nodes``) against ``b`` at half its step (:class:`StepCheck`).

    Same outcome: both completed, or both diverged with divergence times
    (:func:`supercav.runs.check.divergence`) within two steps of ``a`` where it stopped; and every peak
    value (over the time both runs cover, less two steps when one stopped) within :data:`PEAK_TOLERANCE` of
    the other's.  ``left``: the times [s] each run left the range of its model
    (:attr:`supercav.runs.check.RunCheck.left_model_t`, None where it did not); what a run does after
    that is no property of the vehicle, so when both left, the outcome is "left its model" with the two
    times within two steps of each other, and the peaks are compared before the earlier one.
    """
    la, lb = left
    if la is not None or lb is not None:
        return _compare_inside(a, b, nodes, x_trim, bounds, dt, la, lb)
    dt_half = (float(nodes[1] - nodes[0]) if dt is None else float(dt)) / 2  # the first step of a, or the given one
    t = np.intersect1d(np.round(a.t, 12), np.round(b.t, 12))
    ia = np.searchsorted(np.round(a.t, 12), t)
    ib = np.searchsorted(np.round(b.t, 12), t)
    diff = {s: float(np.max(np.abs(a.x[ia, k] - b.x[ib, k]))) if t.size else float("nan")
            for k, s in enumerate(a.state_names)}
    stops = tuple(None if d is None else d[0] for d in (divergence(a, bounds), divergence(b, bounds)))
    t_max = min(a.t[-1], b.t[-1])
    h = _local_step(nodes, t_max)
    if a.stopped or b.stopped:
        # a record of the coarse run two steps before the first stop: the last steps are the divergence
        # itself (the state grows by a large factor per step), timed by the divergence times above
        t_max = float(a.t[max(0, np.searchsorted(a.t, t_max - 2 * h, side="right") - 1)])
    pa, pb = _peak_values(a, x_trim, t_max), _peak_values(b, x_trim, t_max)
    peaks = {k: (pa[k], pb[k]) for k in pa}

    # below a millionth of its divergence bound (of a radian for a deflection, of a newton for planing) a
    # peak is nil: its relative change means nothing
    bnd = np.broadcast_to(np.asarray(bounds, dtype=float), (len(a.state_names),))
    floor = {s: 1e-6 * float(bnd[k]) for k, s in enumerate(a.state_names)}

    def rel(key):
        p, q = peaks[key]
        scale = max(abs(p), abs(q), floor.get(key, math.degrees(1e-6) if key.endswith("[deg]") else 1e-6))
        return abs(p - q) / scale

    worst = max(peaks, key=rel)
    peak_ok = rel(worst) <= PEAK_TOLERANCE
    peak_msg = (f"largest peak change {100 * rel(worst):.2g} % ({worst}: {peaks[worst][0]:.6g} at dt, "
                f"{peaks[worst][1]:.6g} at dt/2)")
    if bool(a.stopped) != bool(b.stopped):
        same = False
        msg = (f"the outcome depends on the step: at dt it {'diverged' if a.stopped else 'completed'}, at dt/2 it "
               f"{'diverged' if b.stopped else 'completed'}: {b.message if b.stopped else a.message}")
    elif a.stopped:
        same = abs(stops[0] - stops[1]) <= 2 * h and peak_ok
        msg = (f"both runs diverged, at t = {stops[0]:.6g} s and at dt/2 at t = {stops[1]:.6g} s (apart by "
               f"{abs(stops[0] - stops[1]):.2g} s, {'within' if abs(stops[0] - stops[1]) <= 2 * h else 'more than'} "
               f"two steps of {h:.3g} s); " + peak_msg)
    else:
        same = peak_ok
        msg = ("both runs completed; " + peak_msg + "; largest state differences "
               + ", ".join(f"{k} {v:.2g}" for k, v in diff.items()))
    return StepCheck(dt_half, same, diff, msg, peaks, stops)


def _cut(r: TimeResponse, t_max: float) -> TimeResponse:
    """The records of ``r`` up to ``t_max`` (the part inside the model)."""
    k = max(2, int(np.searchsorted(r.t, t_max, side="right")))
    return TimeResponse(t=r.t[:k], x=r.x[:k], u=None if r.u is None else r.u[:k], state_names=r.state_names,
                        input_names=r.input_names,
                        outputs={n: v[:k] for n, v in r.outputs.items()}, message="completed", stopped=False)


def _compare_inside(a, b, nodes, x_trim, bounds, dt, la, lb) -> StepCheck:
    """:func:`compare_runs` of runs of which at least one left its model (at ``la``, ``lb``)."""
    if la is None or lb is None:
        chk = compare_runs(_cut(a, la if la is not None else lb), _cut(b, la if la is not None else lb), nodes,
                           x_trim, bounds, dt)
        which = "dt" if la is not None else "dt/2"
        t_left = la if la is not None else lb
        return dataclasses.replace(chk, same_outcome=False, message=(
            f"the outcome depends on the step: at {which} the run left its model at t = {t_left:.6g} s, at the other "
            f"step it stayed inside; before that, {chk.message}"))
    t_in = min(la, lb)
    h = _local_step(nodes, t_in)
    close = abs(la - lb) <= max(2 * h, 1e-3 * t_in)
    head = (f"both runs left their model, at t = {la:.6g} s and at dt/2 at t = {lb:.6g} s (apart by "
            f"{abs(la - lb):.2g} s, {'within' if close else 'more than'} two steps of {h:.3g} s)")
    tail = " (the runs after that time are no property of the vehicle)"
    if t_in < 4 * h:   # left within its first steps: nothing inside the model to compare
        chk = compare_runs(_cut(a, 4 * h), _cut(b, 4 * h), nodes, x_trim, bounds, dt)
        return dataclasses.replace(chk, same_outcome=close, t_stop=(la, lb),
                                   message=head + "; within its first steps, nothing to compare inside it" + tail)
    chk = compare_runs(_cut(a, t_in), _cut(b, t_in), nodes, x_trim, bounds, dt)
    return dataclasses.replace(chk, same_outcome=close and chk.same_outcome, t_stop=(la, lb),
                               message=f"{head}; inside the model, {chk.message}{tail}")


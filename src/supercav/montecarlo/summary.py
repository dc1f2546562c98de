"""Summary of a run (the content of summary.json): probabilities with Wilson intervals, percentiles,
worst samples, invalid samples by reason, parameter influence.  Written by :mod:`supercav.io.tables`."""

from __future__ import annotations

import math
import re
from collections import Counter

import numpy as np

from supercav.montecarlo.problem import STEP_COLUMNS

__all__ = ["wilson_interval", "summarize", "reason_kind", "ReasonGroups", "influence", "influence_all",
           "spearman_ci", "OUTCOMES", "METRICS", "PERCENTILES"]

#: Metrics summarised by percentiles (over the stable samples for the step metrics).
METRICS = ("abscissa", "damping", "wn_least_damped", "trim_delta_c", "trim_delta_f", "dc_gain", "rise_time_s",
           "overshoot_pct", "undershoot_pct", "settling_time_s", "peak", "peak_time_s")
PERCENTILES = (1, 5, 25, 50, 75, 95, 99)
#: Two-sided 95 % normal quantile of the Wilson interval.
Z95 = 1.959963984540054
#: Number of worst samples listed.
WORST = 5


def wilson_interval(k: int, n: int, z: float = Z95) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion ``k / n`` (95 % by default).

    Examples
    --------
    >>> lo, hi = wilson_interval(50, 100)
    >>> round(lo, 4), round(hi, 4)
    (0.4038, 0.5962)
    """
    if n <= 0:
        return (0.0, 1.0)
    p = k / n
    den = 1.0 + z * z / n
    centre = (p + z * z / (2 * n)) / den
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / den
    lo = 0.0 if k == 0 else max(0.0, centre - half)  # exact ends: rounding must not leave 1 - 1e-16
    hi = 1.0 if k == n else min(1.0, centre + half)
    return (lo, hi)


#: A number in a reason text (the numbers differ from sample to sample; the words name the kind).
_NUMBER = re.compile(r"[-+]?(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?")


def reason_kind(reason: str) -> str:
    """A reason with its numbers replaced by ``#``: the key invalid samples are grouped by (never printed)."""
    return _NUMBER.sub("#", reason)


class ReasonGroups:
    """Invalid samples grouped by the kind of their reason, with the range of every number of the kind.

    A reason such as "the cavity radius at the fins (0.0493 m at sigma = 0.0352) is smaller than ..."
    differs from sample to sample only in its numbers; the samples are counted by the words
    (:func:`reason_kind`) and each kind is written back as text with, in place of each number, the
    number itself when it is the same in every sample of the kind, else its range ``min-max`` over them
    (``min to max`` where negative), e.g. "(0.0471-0.0506 m at sigma = 0.0349-0.04)".

    Examples
    --------
    >>> g = ReasonGroups()
    >>> g.update(["radius 0.05 m at sigma = 0.035", "radius 0.047 m at sigma = 0.039", "too short (2 m)"])
    >>> g.counts()
    {'radius 0.047-0.05 m at sigma = 0.035-0.039': 2, 'too short (2 m)': 1}
    """

    def __init__(self):
        self._n = Counter()
        self._example = {}
        self._lo, self._hi = {}, {}

    def update(self, reasons) -> None:
        """Count the reasons of some invalid samples."""
        for r in reasons:
            r = str(r)
            kind = reason_kind(r)
            vals = [float(m.group(0)) for m in _NUMBER.finditer(r)]
            if kind not in self._n:
                self._example[kind] = r
                self._lo[kind], self._hi[kind] = list(vals), list(vals)
            else:
                self._lo[kind] = [min(a, b) for a, b in zip(self._lo[kind], vals)]
                self._hi[kind] = [max(a, b) for a, b in zip(self._hi[kind], vals)]
            self._n[kind] += 1

    def text(self, kind: str) -> str:
        """The kind as text, each number its value or its range over the samples of the kind."""
        ex, lo, hi = self._example[kind], self._lo[kind], self._hi[kind]
        tokens = iter(range(len(lo)))

        def fill(m):
            k = next(tokens)
            if lo[k] == hi[k]:
                return m.group(0)  # the same in every sample: as written
            sep = "-" if lo[k] >= 0 else " to "
            return f"{lo[k]:.4g}{sep}{hi[k]:.4g}"

        return _NUMBER.sub(fill, ex)

    def counts(self) -> dict:
        """``{text: count}``, the most frequent kind first."""
        return {self.text(k): c for k, c in self._n.most_common()}

    def groups(self) -> list:
        """Per kind, most frequent first: ``reason`` (the text), ``count`` and ``example`` (one sample's reason)."""
        return [{"reason": self.text(k), "count": c, "example": self._example[k]} for k, c in self._n.most_common()]


#: Standard error of ``atanh(rho_s)`` for Spearman's rank correlation is ``FIELLER_SE / sqrt(n - 3)``
#: (Fieller, Hartley and Pearson, Biometrika 44, 1957: 1.06 for the rank coefficient, 1 for Pearson's).
FIELLER_SE = 1.06
#: Outcomes the influence is measured on: column, samples it is measured over, description.
OUTCOMES = {
    "abscissa": ("valid", "largest Re(pole) of the closed loop, valid samples"),
    "valid": ("all", "validity (1 valid, 0 invalid), all samples"),
    "nl_diverged": ("valid", "nonlinear run diverged (1) or not (0), valid samples"),
    "nl_max_dev_q": ("valid", "nonlinear peak |q - q_trim|, valid samples"),
}


def spearman_ci(x, y, z: float = Z95) -> dict:
    """Spearman's rank correlation of ``x`` and ``y`` with a 95 % interval by the Fisher z transform.

    Returns ``{"rho", "ci95", "n"}``; ``rho`` and ``ci95`` are None where it is undefined (fewer than 4
    pairs, or ``x`` or ``y`` constant).  Ties take mid-ranks (:func:`scipy.stats.spearmanr`); the interval
    is ``tanh(atanh(rho) +- z FIELLER_SE / sqrt(n - 3))``.

    Examples
    --------
    >>> r = spearman_ci(np.arange(20.0), np.arange(20.0) ** 3 + 500 * np.sin(np.arange(20.0)))
    >>> round(r["rho"], 3), [round(v, 3) for v in r["ci95"]], r["n"]
    (0.926, [0.81, 0.972], 20)
    """
    from scipy.stats import spearmanr

    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    ok = np.isfinite(x) & np.isfinite(y)
    x, y = x[ok], y[ok]
    n = int(x.size)
    if n < 4 or np.ptp(x) == 0 or np.ptp(y) == 0:
        return {"rho": None, "ci95": None, "n": n}
    rho = float(spearmanr(x, y).statistic)
    if abs(rho) >= 1.0:
        return {"rho": rho, "ci95": [rho, rho], "n": n}
    half = z * FIELLER_SE / math.sqrt(n - 3)
    zr = math.atanh(rho)
    return {"rho": rho, "ci95": [math.tanh(zr - half), math.tanh(zr + half)], "n": n}


def influence(columns: dict, paths, target: str = "abscissa") -> list:
    """Every parameter of ``paths`` with its Spearman rank correlation (and Fisher-z 95 % interval) with
    the outcome ``target`` (:data:`OUTCOMES`: over the valid samples, or all for ``"valid"``), ranked by
    ``|rho|`` (undefined last).  Each entry: ``parameter``, ``spearman``, ``ci95``, ``n``, ``outcome``."""
    over, _ = OUTCOMES.get(target, ("valid", target))
    valid = np.asarray(columns["valid"], dtype=bool)
    sel = np.ones_like(valid) if over == "all" else valid
    y = np.asarray(columns[target], dtype=float)[sel]
    out = []
    for p in paths:
        r = spearman_ci(np.asarray(columns[p], dtype=float)[sel], y)
        out.append({"parameter": p, "spearman": r["rho"], "ci95": r["ci95"], "n": r["n"], "outcome": target})
    return sorted(out, key=lambda d: -abs(d["spearman"]) if d["spearman"] is not None else 1.0)


def influence_all(columns: dict, paths, nonlinear: bool = False) -> dict:
    """:func:`influence` on every outcome of :data:`OUTCOMES` present (the nonlinear ones with ``nonlinear``)."""
    keys = [k for k in OUTCOMES if (not k.startswith("nl_") or nonlinear)]
    return {k: {"metric": "Spearman rank correlation, 95 % interval by Fisher z (se 1.06 / sqrt(n - 3))",
                "over": OUTCOMES[k][1], "ranking": influence(columns, paths, k)} for k in keys}


def _pct(x) -> dict | None:
    x = np.asarray(x, dtype=float)
    x = x[np.isfinite(x)]
    if x.size == 0:
        return None
    q = np.percentile(x, PERCENTILES)
    d = {f"p{p}": float(v) for p, v in zip(PERCENTILES, q)}
    d.update(count=int(x.size), min=float(x.min()), max=float(x.max()), mean=float(x.mean()))
    return d


def summarize(columns: dict, problem, n: int, seed: int) -> dict:
    """JSON-ready summary: stability probability with Wilson intervals, percentiles, worst samples, invalid counts."""
    valid = np.asarray(columns["valid"], dtype=bool)
    stable = np.asarray(columns["stable"], dtype=bool) & valid
    nv, ns = int(valid.sum()), int(stable.sum())
    reasons = ReasonGroups()
    for ch in (columns.chunks() if hasattr(columns, "chunks") else [columns]):  # a table on disk: chunk by chunk
        ok = np.asarray(ch["valid"], dtype=bool)
        reasons.update(np.asarray(ch["reason"])[~ok])
    paths = problem.uncertainty.paths
    absc = np.asarray(columns["abscissa"], dtype=float)
    order = np.argsort(-np.where(valid, absc, -np.inf), kind="stable")[:min(WORST, nv)]
    index, damping = np.asarray(columns["index"])[order], np.asarray(columns["damping"], dtype=float)[order]
    params = {p: np.asarray(columns[p], dtype=float)[order] for p in paths}
    worst = []
    for k, i in enumerate(order):
        worst.append({"index": int(index[k]), "stable": bool(stable[i]), "abscissa_rad_s": float(absc[i]),
                      "damping": float(damping[k]), "parameters": {p: float(params[p][k]) for p in paths}})
    metrics = {}
    for m in METRICS:
        sel = stable if m in STEP_COLUMNS else valid
        metrics[m] = _pct(np.asarray(columns[m], dtype=float)[sel])
    ctrl = problem.controller
    pv = ns / nv if nv else None
    extra = {}
    if getattr(problem, "nonlinear", None) is not None:
        spec = problem.nonlinear
        div = np.asarray(columns["nl_diverged"], dtype=bool) & valid
        extra["nonlinear"] = {
            "t_end_s": spec.t_end, "dt_s": spec.dt, "grid": spec.grid, "disturbance": dict(spec.disturbance),
            "deflection_limit_rad": list(spec.deflection_limit), "runs": nv, "diverged": int(div.sum()),
            "probability_diverged": (int(div.sum()) / nv) if nv else None,
            "ci95_diverged": list(wilson_interval(int(div.sum()), nv)) if nv else None,
            "with_contact": int((np.asarray(columns["nl_contact_fraction"], dtype=float)[valid] > 0).sum()),
            "metrics": {m: _pct(np.asarray(columns[m], dtype=float)[valid])
                        for m in ("nl_max_dev_w", "nl_max_dev_q", "nl_final_dev_w", "nl_contact_fraction", "nl_saturated_fraction")}}
    return {
        "n_samples": int(n), "seed": int(seed),
        "controller": {"name": ctrl.name, "note": ctrl.note, "feedback_states": list(ctrl.feedback_states),
                       "K": np.asarray(ctrl.K).tolist(), "state_names": list(ctrl.state_names),
                       "nominal_poles": [[float(z.real), float(z.imag)] for z in (problem.nominal_poles
                                                                                  if problem.nominal_poles is not None
                                                                                  else [])]},
        "analysis_states": list(problem.analysis_states),
        "step": {"input": problem.settings.step_input, "output": problem.settings.step_output},
        "uncertainty": {d.path: d.describe() for d in problem.uncertainty.distributions},
        "nominal": problem.nominal(),
        "valid": nv,
        "invalid": {"count": int(n - nv), "by_reason": reasons.counts(), "groups": reasons.groups()},
        "stability": {
            "stable": ns,
            "probability_given_valid": pv,
            "ci95_given_valid": list(wilson_interval(ns, nv)) if nv else None,
            "probability_all": ns / n,  # invalid samples counted as not stable
            "ci95_all": list(wilson_interval(ns, n)),
            "interval": "Wilson score, 95 %",
        },
        "metrics": metrics,
        "worst": worst,
        "influence": influence(columns, paths),
        "influence_by_outcome": influence_all(columns, paths, getattr(problem, "nonlinear", None) is not None),
        **extra,
    }

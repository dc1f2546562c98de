"""Monte Carlo figures: closed-loop pole cloud, histograms, stability and validity against the most
influential parameters, the influence of every parameter on every outcome, and for ``--nonlinear`` runs
their own figures (peak deviations, saturation and planing fractions, divergence probability).

Probabilities are plotted with their Wilson 95 % intervals (:func:`supercav.montecarlo.summary.wilson_interval`);
P(stable) is over the valid samples, with the invalid fraction as a curve of its own (an invalid sample
is outside the model, not unstable).  The influence is Spearman's rank correlation with its Fisher-z
95 % interval (:func:`supercav.montecarlo.summary.spearman_ci`), on every uncertain parameter.
The only module of :mod:`supercav.montecarlo`'s outputs that imports matplotlib (Agg backend);
files are written atomically by :func:`supercav.io.plotting.save_figure`.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from matplotlib.ticker import MaxNLocator

from supercav.io.plotting import plt, save_figure
from supercav.montecarlo.summary import OUTCOMES, influence, wilson_interval

__all__ = ["plot_pole_cloud", "plot_histograms", "plot_stability_vs_parameters", "plot_influence",
           "plot_nonlinear", "plot_divergence_vs_parameters", "write_figures", "ranked_parameters"]

_HIST = (("abscissa", "largest Re(pole) [rad/s]"), ("damping", "damping of the least-damped pole [-]"),
         ("rise_time_s", "rise time [s]"), ("overshoot_pct", "overshoot [%]"),
         ("settling_time_s", "settling time (2 %) [s]"), ("trim_delta_c", "trim delta_c [rad]"))


def _linear_note(problem) -> str:
    return "\n(linear analysis; the nonlinear runs: mc_nonlinear*.png)" if problem.nonlinear is not None else ""


def _poles(columns, n):
    re = np.column_stack([columns[f"pole{k}_re"] for k in range(n)])
    im = np.column_stack([columns[f"pole{k}_im"] for k in range(n)])
    return re, im


def _symlog_axis(ax, re):
    """Symmetric-log real axis with decade ticks only where there are poles (no clutter at 0)."""
    x = np.abs(re[np.isfinite(re)])
    x = x[x > 0]
    if x.size == 0:
        return
    lt = 10.0 ** np.floor(np.log10(x.min()))
    top = int(np.ceil(np.log10(x.max())))
    dec = [10.0 ** k for k in range(int(np.log10(lt)) + 1, top + 1)]
    ticks = [-d for d in reversed(dec)] + [0.0] + (dec if np.any(re > 0) else [])
    ax.set_xscale("symlog", linthresh=lt, linscale=0.5)
    ax.set_xticks(ticks)
    if not np.any(re > 0):  # no unstable pole: no empty right half-plane, only the axis and a margin
        ax.set_xlim(right=lt)


def _few_ticks(ax) -> None:
    """At most five ticks on the x axis: the values of a parameter (0.0225, 0.025, ...) do not overlap."""
    ax.xaxis.set_major_locator(MaxNLocator(nbins=4, min_n_ticks=3))


def plot_pole_cloud(columns, problem, path) -> Path:
    """Closed-loop poles of every valid sample (stable grey-blue, unstable red) and the nominal ones."""
    n = len(problem.analysis_states)
    re, im = _poles(columns, n)
    valid = np.asarray(columns["valid"], dtype=bool)
    stable = np.asarray(columns["stable"], dtype=bool)
    fig, ax = plt.subplots(figsize=(5.5, 4.0), constrained_layout=True)
    for sel, colour, label in ((valid & stable, "C0", "stable samples"), (valid & ~stable, "C3", "unstable samples")):
        if sel.any():
            ax.scatter(re[sel].ravel(), im[sel].ravel(), s=3, alpha=0.35, color=colour, lw=0, label=label)
    p0 = problem.nominal_poles
    if p0 is not None:
        ax.scatter(np.real(p0), np.imag(p0), marker="x", s=40, color="k", label="nominal")
    ax.axvline(0.0, color="k", lw=0.6)
    _symlog_axis(ax, re[valid])
    ax.set_xlabel("Re(pole) [rad/s]")
    ax.set_ylabel("Im(pole) [rad/s]")
    ax.set_title(f"Closed-loop poles ({problem.controller.name}), {int(valid.sum())} valid samples"
                 + _linear_note(problem), fontsize=10)
    ax.legend(fontsize=8, loc="best")
    return save_figure(fig, path)


def plot_histograms(columns, path, problem=None) -> Path:
    """Histograms of the main metrics over the valid (stability) and stable (step metrics) samples; the
    overshoot counts the samples where it is defined (:data:`supercav.simulate.metrics.PERCENT_LIMIT`)."""
    fig, axes = plt.subplots(2, 3, figsize=(9.0, 5.0), constrained_layout=True)
    valid = np.asarray(columns["valid"], dtype=bool)
    stable = np.asarray(columns["stable"], dtype=bool) & valid
    for ax, (key, label) in zip(axes.ravel(), _HIST):
        sel = valid if key in ("abscissa", "damping", "trim_delta_c") else stable
        x = np.asarray(columns[key], dtype=float)[sel]
        x = x[np.isfinite(x)]
        if x.size:
            ax.hist(x, bins=min(60, max(5, int(np.sqrt(x.size)))), color="C0", alpha=0.8)
        _few_ticks(ax)
        ax.set_xlabel(label + (f" ({x.size} defined)" if key == "overshoot_pct" else ""), fontsize=8)
        ax.set_ylabel("samples")
    title = f"Linear analysis of the {int(valid.sum())} valid samples"
    if problem is not None:
        st = problem.settings
        title += (f"; step metrics of {st.step_output} for a unit {st.step_input} step (stable samples)"
                  + ("\n(the nonlinear runs: mc_nonlinear*.png)" if problem.nonlinear is not None else ""))
    fig.suptitle(title, fontsize=10)
    return save_figure(fig, path)


def ranked_parameters(columns, problem, outcomes=("abscissa", "valid")) -> list:
    """Every uncertain parameter with its largest ``|rho_s|`` over ``outcomes``, most influential first:
    ``[(parameter, outcome, rho), ...]`` (rho None where undefined on every outcome)."""
    best = {p: (p, None, None) for p in problem.uncertainty.paths}
    for o in outcomes:
        for item in influence(columns, problem.uncertainty.paths, o):
            r = item["spearman"]
            if r is not None and (best[item["parameter"]][2] is None or abs(r) > abs(best[item["parameter"]][2])):
                best[item["parameter"]] = (item["parameter"], o, r)
    return sorted(best.values(), key=lambda b: -abs(b[2]) if b[2] is not None else 1.0)


def _top_each(columns, problem, outcomes, top) -> list:
    """``top`` parameters taken in turn as the most influential on each outcome not yet shown (a threshold
    effect such as sigma on validity has a small rank correlation beside the smooth ones, but must appear)."""
    lists = [[(d["parameter"], o, d["spearman"]) for d in influence(columns, problem.uncertainty.paths, o)
              if d["spearman"] is not None] for o in outcomes]
    chosen, seen = [], set()
    while len(chosen) < top and any(lists):
        for lst in lists:
            while lst and lst[0][0] in seen:
                lst.pop(0)
            if lst and len(chosen) < top:
                chosen.append(lst[0])
                seen.add(lst[0][0])
    rest = [it for it in ranked_parameters(columns, problem, outcomes) if it[0] not in seen]
    return chosen + rest[:top - len(chosen)]


def _bins(x, bins):
    edges = np.unique(np.quantile(x, np.linspace(0, 1, bins + 1)))
    if edges.size < 2:
        edges = np.array([x.min() - 0.5, x.max() + 0.5])
    return edges, np.clip(np.searchsorted(edges, x, side="right") - 1, 0, edges.size - 2)


def _binned_probability(ax, x, event, among, edges, k, colour, label):
    """P(event | among) per bin with its Wilson 95 % band; returns nothing."""
    mid, p, lo, hi = [], [], [], []
    for b in range(edges.size - 1):
        sel = (k == b) & among
        if not sel.any():
            continue
        s, m = int((event & sel).sum()), int(sel.sum())
        a, c = wilson_interval(s, m)
        mid.append(0.5 * (edges[b] + edges[b + 1]))
        p.append(s / m)
        lo.append(a)
        hi.append(c)
    ax.fill_between(mid, lo, hi, color=colour, alpha=0.22, lw=0, label=f"{label}: Wilson 95 % interval")
    ax.plot(mid, p, "o-", color=colour, ms=3, lw=1.2, label=label)


def _name(item) -> str:
    p, o, r = item
    return f"{p}\n(rho_s {r:+.2f} with {o})" if r is not None else f"{p}\n(rho_s undefined)"


def plot_stability_vs_parameters(columns, problem, path, *, top: int = 3, bins: int = 12) -> Path:
    """P(stable | valid) and the invalid fraction (each with its Wilson 95 % band) in equal-count bins of
    the most influential parameters (taken in turn by ``|rho_s|`` with the abscissa and with validity)."""
    ranked = _top_each(columns, problem, ("abscissa", "valid"), top)
    fig, axes = plt.subplots(1, max(1, len(ranked)), figsize=(3.4 * max(1, len(ranked)), 3.3),
                             constrained_layout=True, squeeze=False)
    valid = np.asarray(columns["valid"], dtype=bool)
    stable = np.asarray(columns["stable"], dtype=bool) & valid
    for ax, item in zip(axes[0], ranked):
        x = np.asarray(columns[item[0]], dtype=float)
        edges, k = _bins(x, bins)
        _binned_probability(ax, x, stable, valid, edges, k, "C0", "P(stable | valid)")
        _binned_probability(ax, x, ~valid, np.ones_like(valid), edges, k, "C3", "fraction invalid")
        ax.set_ylim(-0.02, 1.02)
        _few_ticks(ax)
        ax.set_xlabel(_name(item), fontsize=8)
        ax.set_ylabel("probability")
    axes[0, 0].legend(fontsize=6, loc="center left", frameon=False)
    n, nv = valid.size, int(valid.sum())
    fig.suptitle(f"Stability of the valid samples ({nv}) and validity ({n} samples) per bin of the most influential "
                 f"parameters{_linear_note(problem)}", fontsize=9)
    return save_figure(fig, path)


def _constant_outcome(columns, outcome) -> str:
    """Why an outcome has no rank correlation, in words: its one value over the samples it is judged on (too
    few of them, or all alike)."""
    among = np.ones(len(columns["valid"]), dtype=bool) if OUTCOMES[outcome][0] == "all" else \
        np.asarray(columns["valid"], dtype=bool)
    v = np.asarray(columns[outcome], dtype=float)[among]
    v = v[np.isfinite(v)]
    if v.size < 4:
        return f"{v.size} sample(s) with a value\n(4 are needed)"
    if outcome == "valid":
        return f"{'every' if v[0] else 'no'} sample is valid\n({int(v.sum())} of {v.size})"
    if outcome == "nl_diverged":
        return f"{'every' if v[0] else 'no'} run diverged\n({v.size} valid runs)"
    return f"the same value {v[0]:.4g}\nin all {v.size} samples"


def plot_influence(columns, problem, path) -> Path:
    """Spearman's rank correlation of every uncertain parameter with every outcome (:data:`OUTCOMES`: the
    abscissa, validity, and for nonlinear runs divergence and the peak pitch-rate deviation), with the
    Fisher-z 95 % interval as an error bar."""
    outcomes = [o for o in OUTCOMES if not o.startswith("nl_") or problem.nonlinear is not None]
    order = [it[0] for it in ranked_parameters(columns, problem, outcomes)][::-1]
    fig, axes = plt.subplots(1, len(outcomes), figsize=(2.9 * len(outcomes) + 1.6, 0.38 * len(order) + 1.6),
                             sharey=True, constrained_layout=True, squeeze=False)
    y = np.arange(len(order))
    for ax, o in zip(axes[0], outcomes):
        by = {d["parameter"]: d for d in influence(columns, problem.uncertainty.paths, o)}
        if all(by[p]["spearman"] is None for p in order):
            ax.text(0.0, 0.5 * (len(order) - 1), "undefined:\n" + _constant_outcome(columns, o),
                    fontsize=7, ha="center", va="center", color="0.35",
                    bbox={"facecolor": "white", "edgecolor": "none", "pad": 2.0})
        for i, p in enumerate(order):
            d = by[p]
            if d["spearman"] is None:
                continue
            lo, hi = d["ci95"]
            ax.barh(i, d["spearman"], color="C0" if d["spearman"] >= 0 else "C3", alpha=0.75, height=0.6)
            ax.errorbar(d["spearman"], i, xerr=[[d["spearman"] - lo], [hi - d["spearman"]]], fmt="none", ecolor="k",
                        elinewidth=0.8, capsize=2)
        ax.axvline(0.0, color="k", lw=0.6)
        ax.set_xlim(-1.05, 1.05)
        ax.set_title(OUTCOMES[o][1], fontsize=7)
        ax.set_xlabel("rho_s", fontsize=8)
    axes[0, 0].set_yticks(y, order, fontsize=7)
    fig.suptitle("Influence: Spearman rank correlation rho_s; error bars: 95 % interval (Fisher z, "
                 "se 1.06 / sqrt(n - 3))", fontsize=9)
    return save_figure(fig, path)


_NL_HIST = (("nl_max_dev_w", "peak |w - w_trim| [m/s]"), ("nl_max_dev_q", "peak |q - q_trim| [rad/s]"),
            ("nl_final_dev_w", "final w - w_trim [m/s]"), ("nl_saturated_fraction", "fraction of time saturated [-]"),
            ("nl_contact_fraction", "fraction of time planing [-]"))


def _nl_title(problem, columns) -> str:
    spec = problem.nonlinear
    valid = np.asarray(columns["valid"], dtype=bool)
    div = np.asarray(columns["nl_diverged"], dtype=bool) & valid
    units = {"w": "m/s", "q": "rad/s", "u": "m/s", "theta": "rad", "z": "m"}
    dist = ", ".join(f"{k} {v:g} {units.get(k, '')}".rstrip() for k, v in dict(spec.disturbance).items()) or "no offset"
    if all(v is None for v in spec.deflection_limit):
        lim = "ideal actuators (no deflection limit)"
    else:
        lim = "deflection limits " + ", ".join("none" if v is None else f"{np.degrees(v):.3g}"
                                                for v in spec.deflection_limit) + " deg (nominal)"
    return (f"Nonlinear runs: {int(valid.sum())} valid samples, {spec.t_end:g} s from trim + ({dist}), {lim}; "
            f"{int(div.sum())} diverged")


def plot_nonlinear(columns, problem, path) -> Path:
    """Histograms of the nonlinear runs of the valid samples: peak and final deviations, the fractions
    of time saturated and planing, and the outcome (completed or diverged)."""
    valid = np.asarray(columns["valid"], dtype=bool)
    div = np.asarray(columns["nl_diverged"], dtype=bool) & valid
    fig, axes = plt.subplots(2, 3, figsize=(9.0, 5.2), constrained_layout=True)
    for ax, (key, label) in zip(axes.ravel(), _NL_HIST):
        x = np.asarray(columns[key], dtype=float)[valid & ~div]
        x = x[np.isfinite(x)]
        if x.size:
            ax.hist(x, bins=min(60, max(5, int(np.sqrt(x.size)))), color="C2", alpha=0.8)
        ax.set_xlabel(label, fontsize=8)
        ax.set_ylabel("completed runs")
    ax = axes.ravel()[-1]
    counts = [int((valid & ~div).sum()), int(div.sum()), int((~valid).sum())]
    ax.bar(["completed", "diverged", "invalid"], counts, color=["C2", "C3", "0.6"])
    for i, c in enumerate(counts):
        ax.text(i, c, str(c), ha="center", va="bottom", fontsize=7)
    ax.set_ylabel("samples")
    fig.suptitle(_nl_title(problem, columns), fontsize=9)
    return save_figure(fig, path)


def plot_divergence_vs_parameters(columns, problem, path, *, top: int = 3, bins: int = 10) -> Path:
    """Per equal-count bin of the parameters most influential on the nonlinear runs: P(diverged | valid)
    with its Wilson 95 % band (top) and the median fractions of time saturated and planing (bottom)."""
    ranked = _top_each(columns, problem, ("nl_diverged", "nl_max_dev_q", "nl_saturated_fraction"), top)
    valid = np.asarray(columns["valid"], dtype=bool)
    div = np.asarray(columns["nl_diverged"], dtype=bool) & valid
    sat = np.asarray(columns["nl_saturated_fraction"], dtype=float)
    con = np.asarray(columns["nl_contact_fraction"], dtype=float)
    fig, axes = plt.subplots(2, max(1, len(ranked)), figsize=(3.4 * max(1, len(ranked)), 5.2), sharex="col",
                             constrained_layout=True, squeeze=False)
    for c, item in enumerate(ranked):
        x = np.asarray(columns[item[0]], dtype=float)
        edges, k = _bins(x[valid], bins) if valid.any() else _bins(x, bins)
        k = np.clip(np.searchsorted(edges, x, side="right") - 1, 0, edges.size - 2)
        ax = axes[0, c]
        _binned_probability(ax, x, div, valid, edges, k, "C3", "P(diverged | valid)")
        ax.set_ylim(-0.02, 1.02)
        ax.set_ylabel("probability")
        ax = axes[1, c]
        for frac, colour, label in ((sat, "C1", "saturated"), (con, "C4", "planing")):
            mid, med = [], []
            for b in range(edges.size - 1):
                sel = (k == b) & valid & np.isfinite(frac)
                if sel.any():
                    mid.append(0.5 * (edges[b] + edges[b + 1]))
                    med.append(float(np.median(frac[sel])))
            ax.plot(mid, med, "o-", color=colour, ms=3, lw=1.2, label=f"median fraction of time {label}")
        ax.set_ylabel("fraction of the run [-]")
        _few_ticks(ax)
        ax.set_xlabel(_name(item), fontsize=8)
    axes[0, 0].legend(fontsize=6, loc="best", frameon=False)
    axes[1, 0].legend(fontsize=6, loc="best", frameon=False)
    fig.suptitle(_nl_title(problem, columns), fontsize=9)
    return save_figure(fig, path)


def write_figures(columns, problem, out) -> dict:
    """The figures into ``out`` (the nonlinear ones for a ``--nonlinear`` run); returns ``{name: path}``."""
    out = Path(out)
    figs = {"poles": plot_pole_cloud(columns, problem, out / "mc_poles.png"),
            "histograms": plot_histograms(columns, out / "mc_histograms.png", problem),
            "stability": plot_stability_vs_parameters(columns, problem, out / "mc_stability.png"),
            "influence": plot_influence(columns, problem, out / "mc_influence.png")}
    if problem.nonlinear is not None:
        figs["nonlinear"] = plot_nonlinear(columns, problem, out / "mc_nonlinear.png")
        figs["divergence"] = plot_divergence_vs_parameters(columns, problem, out / "mc_nonlinear_parameters.png")
    return figs

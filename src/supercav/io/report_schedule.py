"""Outputs of ``supercav schedule``: the schedule file, results.json, report.md, the gains over the grid
and the ramp check as time histories (every file written atomically).

Every number in the report comes from :class:`supercav.jobs.schedule.ScheduleJob`.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from matplotlib.lines import Line2D

from supercav.io.config import dumps_schedule
from supercav._atomic import output_folder
from supercav.io.files import atomic_write_text
from supercav.io.plotting import plt, save_figure
from supercav.io.tables import jsonable_summary

__all__ = ["schedule_results", "schedule_markdown", "plot_schedule_gains", "plot_ramp", "write_schedule",
           "ramp_deviation"]

_UNITS = {"w": "m/s", "q": "rad/s", "u": "m/s", "theta": "rad", "z": "m"}


def _ramp_block(rc) -> dict | None:
    return None if rc is None else dict(rc.data)


def schedule_results(job, source: str = "") -> dict:
    """JSON-ready results of ``supercav schedule``."""
    res, d = job.result, job.design
    fixed = None
    if job.ramp_fixed is not None:
        fixed = dict(job.ramp_fixed.data)
        fixed.pop("pieces", None)
    return jsonable_summary({  # NaN (a pole error of an LQR design: not applicable) -> null
        "configuration": str(source), "controller": res.controller, "design": d.note,
        "feedback_states": list(res.schedule.feedback_states),
        "speeds_m_s": list(res.schedule.speeds), "sigmas": list(res.schedule.sigmas),
        "target_poles": [[float(z.real), float(z.imag)] for z in res.target_poles],
        "grid_pole_error": res.grid_pole_error.tolist(), "grid_cond_X": res.grid_cond.tolist(),
        "off_grid": res.checks,
        "ramp": None if job.ramp is None else {"scheduled": _ramp_block(job.ramp), "fixed_gain_at_start": fixed},
        "warnings": list(job.warnings),
    })


def _c(z) -> str:
    z = complex(z)
    return f"{z.real:.5g}" if z.imag == 0 else f"{z.real:.5g} {'+' if z.imag > 0 else '-'} {abs(z.imag):.5g}i"


def _offsets(d: dict) -> str:
    return ", ".join(f"{k} {v:g} {_UNITS.get(k, '')}".rstrip() for k, v in d.items()) or "no offset"


def _ramp_lines(r: dict, label: str) -> list:
    fz = r["frozen"]
    defl = ", ".join(f"{k} {np.degrees(v):.4g} deg" for k, v in r["peak_deflection_rad"].items())
    return [f"**{label}**: {r['verdict']}.", "",
            f"- peak deflections {defl} ({'within' if r['deflections_in_model'] else 'beyond'} the +-45 deg of "
            "the force model)",
            f"- frozen-time closed loops: {fz['message']}",
            f"- peak deviation from the instantaneous trim: |w| {r['peak_dev_w_m_s']:.4g} m/s, |q| "
            f"{r['peak_dev_q_rad_s']:.4g} rad/s, |theta| {r['peak_dev_theta_rad']:.4g} rad; at the end: w "
            f"{r['final_dev_w_m_s']:.3g} m/s, q {r['final_dev_q_rad_s']:.3g} rad/s",
            f"- {r['segments']} constant-speed pieces, RK4 step {r['dt_s']:.4g} s, {r['contact_switchings']} "
            "contact switchings", ""]


def schedule_markdown(job, source: str = "", figures: dict | None = None) -> str:
    """The schedule report (markdown)."""
    res, s = job.result, job.result.schedule
    c = res.checks
    L = ["# Gain schedule", "", f"Configuration: `{source}`." if source else "", "",
         f"Design: {job.design.note}.", "",
         f"Grid: {len(s.speeds)} speeds ({s.speeds[0]:g} to {s.speeds[-1]:g} m/s) x {len(s.sigmas)} cavitation "
         f"numbers ({s.sigmas[0]:g} to {s.sigmas[-1]:g}); feedback states {', '.join(s.feedback_states)}; "
         f"{'requested' if res.controller == 'place' else 'nominal closed-loop'} poles "
         f"{', '.join(_c(z) for z in res.target_poles)} rad/s.", ""]
    if job.warnings:
        L += ["## Warnings", ""] + [f"- {w}" for w in job.warnings] + [""]
    if res.controller == "place":
        L += ["## Placements at the grid points", "", "| speed [m/s] | sigma | relative pole error | kappa_2(X) |",
              "|---|---|---|---|"]
        for i, v in enumerate(s.speeds):
            for j, g in enumerate(s.sigmas):
                L.append(f"| {v:g} | {g:g} | {res.grid_pole_error[i, j]:.3g} | {res.grid_cond[i, j]:.4g} |")
        L += [""]
    if c["points"]:
        perr = [e for e in c["pole_error_vs_target"] if e == e]
        L += ["## Off-grid check", "",
              f"Interpolated gains at {c['points']} cell midpoints, on the model linearized there: "
              f"{'all stable' if c['all_stable'] else 'NOT all stable'}; largest Re(pole) {max(c['abscissa']):.4g} rad/s"
              + (f"; largest relative pole error against the requested poles {max(perr):.3g}" if perr else "") + ".", ""]
    if job.ramp is not None:
        r = job.ramp.data
        L += ["## Speed ramp on the nonlinear model", "",
              f"{r['speed_a_m_s']:g} to {r['speed_b_m_s']:g} m/s over {r['duration_s']:g} s at sigma {r['sigma']:g}, "
              f"from the trim plus {_offsets(r['disturbance'])}.", ""]
        L += _ramp_lines(r, "scheduled gain")
        L += _ramp_lines(job.ramp_fixed.data, f"gain held at {r['speed_a_m_s']:g} m/s")
        fz = r["frozen"]
        L += [f"A frozen-time pole counts as unstable when it doubles within the horizon of {fz['horizon_s']:.4g} s "
              f"(the ramp's duration, at least {fz['fast_time_constants']:g} time constants of the fastest mode): "
              f"Re(p) > ln 2 / horizon = {fz['tolerance_rad_s']:.3g} rad/s "
              "(supercav.control.analysis.frozen_time_stability).", ""]
    for name, path in (figures or {}).items():
        L += [f"![{name}]({Path(path).name})", ""]
    return "\n".join(L)


def _grid_axis(s):
    return (np.asarray(s.speeds), "speed [m/s]", "sigma", np.asarray(s.sigmas)) if len(s.speeds) > 1 else \
        (np.asarray(s.sigmas), "sigma [-]", "speed", np.asarray(s.speeds))


def plot_schedule_gains(job, path) -> Path:
    """Every gain entry over the grid (one line per value of the other grid variable), with the gains of
    the ramp's pieces where there is a ramp."""
    s = job.result.schedule
    G = np.asarray(s.gains)  # (S, G, m, n_fb)
    x, xlabel, other, ovals = _grid_axis(s)
    m, nf = G.shape[2], G.shape[3]
    fig, axes = plt.subplots(m, nf, figsize=(2.4 * nf + 0.6, 2.0 * m + 0.9), squeeze=False, sharex=True,
                             constrained_layout=True)
    colours = plt.cm.viridis(np.linspace(0.0, 0.85, len(ovals)))
    inputs = ("delta_c", "delta_f")
    for a in range(m):
        for b in range(nf):
            ax = axes[a, b]
            for k, ov in enumerate(ovals):
                y = G[:, k, a, b] if len(s.speeds) > 1 else G[k, :, a, b]
                ax.plot(x, y, "o-", ms=3, lw=1.1, color=colours[k], label=f"{other} {ov:g}")
            if job.ramp is not None and len(s.speeds) > 1:
                pcs = job.ramp.data["pieces"]
                ax.plot([p["speed_m_s"] for p in pcs], [p["gain"][a][b] for p in pcs], "--", color="C3", lw=0.9,
                        alpha=0.7, label=f"along the ramp (sigma {job.ramp.data['sigma']:g})")
            unit = _UNITS.get(s.feedback_states[b], "")
            ax.set_title(f"K[{inputs[a] if a < 2 else a}, {s.feedback_states[b]}]", fontsize=8)
            ax.set_ylabel(f"[rad per {unit}]" if unit else "[rad per unit]", fontsize=7)
            ax.tick_params(labelsize=7)
    for ax in axes[-1]:
        ax.set_xlabel(xlabel, fontsize=8)
    # one legend for the figure, below the panels: every panel draws the same lines, and a legend inside a
    # panel covers its data
    h, lab = axes[0, 0].get_legend_handles_labels()
    fig.legend(h, lab, loc="outside lower center", ncol=min(len(lab), 4), fontsize=7, frameon=False)
    fig.suptitle(f"Gain schedule ({job.result.controller}) on {len(s.speeds)} x {len(s.sigmas)} points", fontsize=10)
    return save_figure(fig, path)


def ramp_deviation(rc) -> tuple:
    """``(t, |x - x_trim(t)|, speed(t))`` of a ramp check: the deviation from the trim of the piece each
    instant belongs to, and that piece's speed."""
    r = rc.response
    pcs = rc.data["pieces"]
    k = np.asarray(r.info["piece"])  # the piece each node belongs to (a piece's last node: before the next speed)
    xt = np.array([p["x_trim"] for p in pcs])[k]
    return r.t, np.abs(r.x - xt), np.array([p["speed_m_s"] for p in pcs])[k]


def plot_ramp(job, path) -> Path:
    """The ramp check as time histories: the scheduling speed, the deviation of every state from the
    instantaneous trim (log scale) and the deflections, scheduled gain solid, gain held at the start dashed."""
    rc, fx = job.ramp, job.ramp_fixed
    names = list(rc.response.state_names)
    panels = ["speed"] + names + ["deflections"]
    nrow = (len(panels) + 1) // 2
    fig, axes = plt.subplots(nrow, 2, figsize=(7.6, 1.8 * nrow + 0.7), sharex=True, squeeze=False,
                             constrained_layout=True)
    runs = [(rc, "-", "scheduled gain"), (fx, "--", f"gain held at {rc.data['speed_a_m_s']:g} m/s")]
    tiny = np.finfo(float).tiny
    lows = {}
    for ax, panel in zip(axes.flat, panels):
        for run, ls, label in runs:
            if run is None:
                continue
            t, dev, speed = ramp_deviation(run)
            if panel == "speed":
                if ls == "-":  # the same speed for both runs: drawn once
                    ax.plot(t, speed, "-", color="k", lw=1.0)
                ax.set_ylabel("scheduling speed [m/s]", fontsize=8)
            elif panel == "deflections":
                for j, inp in enumerate(run.response.input_names):
                    ax.plot(t, np.degrees(run.response.u[:, j]), ls, color=f"C{j}", lw=1.0,
                            label=f"{inp}, {label}")
                ax.set_ylabel("deflection [deg]", fontsize=8)
            else:
                i = names.index(panel)
                y = dev[:, i]
                ax.semilogy(t, np.maximum(y, tiny), ls, color="C0", lw=1.0, label=label)
                lows.setdefault(panel, []).append(y)
                ax.set_ylabel(f"|{panel} - trim| [{_UNITS.get(panel, '')}]", fontsize=8)
        ax.tick_params(labelsize=7)
    for ax, panel in zip(axes.flat, panels):  # log axes: from 1e-12 of the panel's largest value (an exact 0 at
        if panel in lows:                     # the start would stretch them to 1e-300)
            top = max(float(np.max(y)) for y in lows[panel])
            pos = [y[1:][y[1:] > 0] for y in lows[panel]]
            low = min((float(np.min(p)) for p in pos if p.size), default=top)
            if top > 0:
                ax.set_ylim(bottom=max(top * 1e-12, 0.3 * low), top=top * 3)
    # one legend below the panels: the line styles (the two gains) and the colours of the deflections
    keys = [Line2D([], [], color="0.3", ls=ls, lw=1.0, label=label) for run, ls, label in runs if run is not None]
    keys += [Line2D([], [], color=f"C{j}", lw=1.0, label=inp) for j, inp in enumerate(rc.response.input_names)]
    fig.legend(handles=keys, loc="outside lower center", ncol=len(keys), fontsize=7, frameon=False)
    for ax in axes.flat[len(panels):]:
        ax.set_visible(False)
    for ax in axes[-1]:
        ax.set_xlabel("t [s]")
    d = rc.data
    verdict = d["verdict"].split(":")[0] + ("" if d["deflections_in_model"] else ", outside the force model")
    fig.suptitle(f"Ramp {d['speed_a_m_s']:g} to {d['speed_b_m_s']:g} m/s over {d['duration_s']:g} s, sigma "
                 f"{d['sigma']:g}: scheduled gain {verdict}", fontsize=10)
    return save_figure(fig, path)


def write_schedule(job, out_dir, source: str = "") -> dict:
    """Write schedule.toml, schedule_gains.png, schedule_ramp.png (with a ramp), results.json and
    report.md into ``out_dir``; returns ``{name: path}``."""
    s = job.result.schedule
    with output_folder(out_dir) as out:   # all files or none
        paths = {"schedule": atomic_write_text(out / "schedule.toml", dumps_schedule(
            s, f"{job.result.controller} designs on {len(s.speeds)} x {len(s.sigmas)} points"
               + (f" of {Path(source).name}" if source else "")))}
        figs = {"gains": plot_schedule_gains(job, out / "schedule_gains.png")}
        if job.ramp is not None:
            figs["ramp"] = plot_ramp(job, out / "schedule_ramp.png")
        paths.update(figs)
        paths["results"] = atomic_write_text(out / "results.json", json.dumps(
            schedule_results(job, source), indent=2, allow_nan=False) + "\n")
        paths["report"] = atomic_write_text(out / "report.md", schedule_markdown(job, source, figs))
    return paths

"""Figures for papers: the open-loop divergence (Fig. 1) and closed-loop steps (Fig. 2).

matplotlib is imported here only (Agg backend, no display needed).  Files are
written atomically: to a temporary name in the target folder, then renamed.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from supercav.hydro.cavity import cavity_radius  # noqa: E402
from supercav.io.files import atomic_path  # noqa: E402
from supercav.control.analysis import ClosedLoopSteps, OpenLoop, time_unit  # noqa: E402
from supercav.runs.check import MAX_DEFLECTION, PLANING_MAX_IMMERSION, check_run, divergence  # noqa: E402

__all__ = ["plot_open_loop", "plot_closed_loop", "plot_time_histories", "plot_side_view", "save_figure"]

_UNITS = {"w": "m/s", "q": "rad/s", "u": "m/s", "theta": "rad", "z": "m"}
_LABELS = {"w": r"$|w|$", "q": r"$|q|$", "delta_c": r"$\delta_c$", "delta_f": r"$\delta_f$"}
_US = {"us": r"$\mu$s"}

plt.rcParams.update({"font.size": 9, "axes.grid": True, "grid.alpha": 0.3, "savefig.dpi": 200,
                     "figure.dpi": 100, "axes.spines.top": False, "axes.spines.right": False})


#: Largest value a log-scale curve draws (its ticks and margins are computed in floating point: near 1e308
#: they overflow).
DRAWABLE_MAX = 1e280


def save_figure(fig, path) -> Path:
    """Save ``fig`` to ``path`` atomically and close it."""
    try:
        with atomic_path(path) as tmp:
            fig.savefig(tmp, bbox_inches="tight", format=Path(path).suffix.lstrip(".") or "png")
    finally:
        plt.close(fig)
    return Path(path)


def plot_open_loop(ol: OpenLoop, path, *, title: str | None = None) -> Path:
    """|w| and |q| after a step of both inputs, log scale, with the 1e30 crossings (Fig. 1)."""
    r = ol.response
    fig, axes = plt.subplots(1, len(r.state_names), figsize=(7.0, 2.8), constrained_layout=True)
    step_deg = np.degrees(r.u[0])
    level = ol.crossing_level
    for ax, name in zip(np.atleast_1d(axes), r.state_names):
        y = np.abs(r.state(name))
        # a log axis draws up to about 1e300; beyond (and past an overflow) the curve stops, and says so
        drawable = np.isfinite(y) & (y <= DRAWABLE_MAX)
        ax.semilogy(r.t[1:][drawable[1:]], y[1:][drawable[1:]], color="C0", lw=1.4)
        if not drawable.all():
            t_off = r.t[np.argmax(~drawable)]
            ax.text(0.97, 0.05, f"beyond {DRAWABLE_MAX:.0e} from the sample at t = {t_off:.4g} s (not drawn)",
                    transform=ax.transAxes, fontsize=7, color="0.3", ha="right")
            y = np.where(drawable, y, 0.0)
        pos = y[1:][y[1:] > 0]
        if pos.size:   # limits set here, not by the autoscale margins (which overflow near the float range)
            ax.set_ylim(max(pos.min(), pos.max() * 1e-300) / 3.0, pos.max() * 3.0)
        tc = ol.t_reach.get(name)
        if tc is not None:  # the threshold only where the response reaches it (else it squashes the curve)
            ax.axhline(level, color="C3", lw=0.8, ls="--")
            ax.axvline(tc, color="C3", lw=0.8, ls=":")
            ax.annotate(f"{level:.0e} at {tc:.4f} s", xy=(tc, level),
                        xytext=(-8, 8), textcoords="offset points", ha="right", fontsize=8, color="C3")
        else:
            ax.text(0.03, 0.95, f"does not reach {level:.0e} by {r.t[-1]:g} s\n(largest {y.max():.3g})",
                    transform=ax.transAxes, fontsize=8, color="C3", va="top")
        ax.set_xlabel("t [s]")
        ax.set_ylabel(f"{_LABELS.get(name, name)} [{_UNITS.get(name, '')}]")
        ax.set_xlim(0.0, r.t[-1])
    steps = ", ".join(f"{_LABELS.get(n, n)} = {d:g}$^\\circ$" for n, d in zip(r.input_names, step_deg))
    fig.suptitle(title or f"Open-loop response to {steps}", fontsize=10)
    return save_figure(fig, path)


def plot_closed_loop(cl: ClosedLoopSteps, path, *, title: str | None = None) -> Path:
    """w and q for a unit step of each input of u = -K x + v (Fig. 2), time in the unit that shows it."""
    inputs = list(cl.responses)
    first = cl.responses[inputs[0]]
    states = first.state_names
    unit, scale = time_unit(cl.t_end)
    fig, axes = plt.subplots(len(states), len(inputs), figsize=(7.0, 4.6), sharex=True, squeeze=False,
                             constrained_layout=True)
    for j, inp in enumerate(inputs):
        r = cl.responses[inp]
        for i, s in enumerate(states):
            ax = axes[i, j]
            ax.plot(r.t * scale, r.x[:, i], color="C0", lw=1.4, label="response")
            ax.axhline(cl.dc_gain[i, j], color="0.4", lw=0.8, ls="--", label="DC gain")
            m = cl.metrics[(s, inp)]
            if m.settling_time is not None:
                ax.axvline(m.settling_time * scale, color="C2", lw=0.8, ls=":", label="2 % settling time")
            if i == 0:
                ax.set_title(f"unit step of {_LABELS.get(inp, inp)} [rad]", fontsize=9)
            if i == len(states) - 1:
                ax.set_xlabel(f"t [{_US.get(unit, unit)}]")
            lab = _LABELS.get(s, s).replace("|", "")
            ax.set_ylabel(f"{lab} [{_UNITS.get(s, '')}]")
    handles = {}
    for ax in axes.flat:  # one legend for the figure: every panel draws the same three kinds of line
        for h, lab in zip(*ax.get_legend_handles_labels()):
            handles.setdefault(lab, h)
    fig.legend(list(handles.values()), list(handles), loc="outside lower center", ncol=len(handles), fontsize=8,
               frameon=False)
    fig.suptitle(title or "Closed-loop step responses, u = -K x + v", fontsize=10)
    return save_figure(fig, path)


_STATE_AXIS = {"z": ("depth z [m]", 1.0), "theta": (r"$\theta$ [deg]", 180 / np.pi), "w": ("w [m/s]", 1.0),
               "q": ("q [deg/s]", 180 / np.pi), "u": ("u [m/s]", 1.0)}


def plot_time_histories(result, path, *, title: str | None = None, planing: bool = True, bounds=None) -> Path:
    """States, deflections (commanded dashed, actual solid) and planing force of a closed-loop run.

    ``planing=False`` (a model without a planing force) leaves out the planing panel, which would be zero;
    ``bounds`` (the model's divergence bounds) dates a divergence where a state passed its bound, as the side
    view and the report do (without them: the stop time, one step later)."""
    names = list(result.state_names)
    has_planing = planing and "planing_force_N" in result.outputs
    panels = names + ["deflections"] + (["planing"] if has_planing else [])
    ncol = 2
    nrow = (len(panels) + 1) // 2
    fig, axes = plt.subplots(nrow, ncol, figsize=(7.2, 1.9 * nrow + 0.6), sharex=True, squeeze=False,
                             constrained_layout=True)
    t = result.t
    beyond = False
    for ax, panel in zip(axes.flat, panels):
        if panel == "deflections":
            for j, inp in enumerate(result.input_names):
                ax.plot(t, np.degrees(result.u[:, j]), color=f"C{j}", lw=1.2, label=f"{_LABELS.get(inp, inp)}")
                ax.plot(t, np.degrees(result.u_command[:, j]), color=f"C{j}", lw=0.8, ls="--")
            lim = np.degrees(MAX_DEFLECTION)
            if np.max(np.abs(np.degrees(result.u))) > lim:  # the range of the force model, where it is left
                for sign in (1, -1):
                    ax.axhline(sign * lim, color="C3", lw=0.8, ls=":",
                               label=f"force model range +-{lim:g} deg" if sign > 0 else None)
                beyond = True
            ax.set_ylabel("deflection [deg]")
            ax.legend(fontsize=7, loc="best", frameon=False)
        elif panel == "planing":
            ax.plot(t, result.outputs["planing_force_N"], color="C3", lw=1.0)
            ax.set_ylabel("planing force [N]")
        else:
            label, scale = _STATE_AXIS.get(panel, (panel, 1.0))
            ax.plot(t, result.state(panel) * scale, color="C0", lw=1.2)
            ax.set_ylabel(label)
    for ax in axes.flat[len(panels):]:
        ax.set_visible(False)
    for c in range(ncol):  # the time axis under the lowest panel of each column (above an empty slot too)
        low = max(r for r in range(nrow) if r * ncol + c < len(panels))
        axes[low, c].set_xlabel("t [s]")
        axes[low, c].tick_params(axis="x", labelbottom=True)
    if title is None:
        title = "Closed-loop simulation"
        if result.stopped:
            div = divergence(result, bounds) if bounds is not None else None
            title += (f" (diverged at t = {div[0]:.4g} s" + (f": |{div[1]}| passed its bound)" if div[1] else ")")
                      if div is not None else f" (diverged: stopped at t = {float(result.t_stop):.4g} s)")
        if beyond:
            title += f"\ndeflections beyond the +-{np.degrees(MAX_DEFLECTION):g} deg of the force model"
    fig.suptitle(title, fontsize=10)
    return save_figure(fig, path)


def _body_outline(vehicle):
    """Hull outline in body axes: distance aft of the cavitator s [m] and radius r [m].

    The hull of the mass model (:meth:`supercav.vehicle.MassProperties.from_geometry`, [DK2003]): a
    pointed cone over the forward third, apex at the nose, and a cylinder aft.  The cavitator disk is
    drawn on its own (:func:`_cavitator_outline`).
    """
    L, R = vehicle.body.length, vehicle.body.radius
    s0 = vehicle.cavitator.station
    s = np.array([0.0, L / 3, L]) - s0
    r = np.array([0.0, R, R])
    return s, r


def _cavitator_outline(vehicle):
    """The cavitator disk, seen edge on: a thin plate of radius R_n at its station (s, r) [m]."""
    rn, t = vehicle.cavitator.radius, 0.004 * vehicle.body.length
    return np.array([-t, 0.0, 0.0, -t]), np.array([-rn, -rn, rn, rn])


def plot_side_view(model, result, times, path, *, title: str | None = None) -> Path:
    """The vehicle inside its cavity at chosen instants (profile, body, fins, contact point).

    Drawn in the cavity frame: the cavity is symmetric about the cavitator's
    path (the quasi-steady cavity of the planing model), the body axis is
    turned from it by the cavitator's flow angle ``atan(w_c / V)``; ``z``
    down as everywhere in the package, vertical scale exaggerated so that the
    clearance shows.  Panels in time order; the vertical range holds the
    whole hull and its fins; the title says when the run diverged and when
    the hull crossed the cavity wall.
    """
    v = model.vehicle
    sigma = model.op.sigma
    lt = v.transom_distance
    xs = np.linspace(0.0, 1.15 * lt, 400)
    rc = cavity_radius(xs, v.cavitator.radius, sigma, v.cavity, v.cavitator.drag_coefficient)
    times = sorted(set(float(t) for t in times))
    fig, axes = plt.subplots(len(times), 1, figsize=(7.2, 1.7 * len(times) + 0.5), sharex=True, squeeze=False,
                             constrained_layout=True)
    s_b, r_b = _body_outline(v)
    span = v.fins.span if v.fins.span is not None else 0.6 * v.body.radius
    chord = v.fins.chord or 0.03
    reach = rc.max() * 1.25
    for ax, tk in zip(axes[:, 0], times):
        k = int(np.argmin(np.abs(result.t - tk)))
        x = result.x[k]
        ub, w, q, theta, z = model.unpack(x)
        alpha = np.arctan2(model.cavitator_heave(x), ub)
        ca, sa = np.cos(alpha), np.sin(alpha)

        def to_z(s_, r_):  # body axes (aft, radial up) -> drawing (aft, z down)
            return s_ * ca + r_ * sa, s_ * sa - r_ * ca

        ax.plot(xs, rc, color="C0", lw=1.0)
        ax.plot(xs, -rc, color="C0", lw=1.0)
        X, Z = to_z(np.concatenate([s_b, s_b[::-1]]), np.concatenate([r_b, -r_b[::-1]]))
        ax.fill(X, Z, color="0.55", ec="0.2", lw=0.8, zorder=3)
        cx, cz = to_z(*_cavitator_outline(v))
        ax.fill(cx, cz, color="0.2", zorder=4)  # the disk at the nose, normal to the body axis
        extent = float(np.max(np.abs(Z)))
        sf = v.fins.distance
        for sign in (1.0, -1.0):  # fins at their station, radially beyond the body
            r0, r1 = sign * v.body.radius, sign * (v.body.radius + span)
            fx, fz = to_z(np.array([sf - chord, sf, sf, sf - chord]), np.array([r0, r0, r1, r1]))
            ax.fill(fx, fz, color="0.3", zorder=4)
            extent = max(extent, float(np.max(np.abs(fz))))
        out = model.outputs(x, result.u[k])
        d = float(np.ravel(out["transom_offset_m"])[0])
        h = float(np.ravel(model.immersion(d))[0])
        if h > 0:
            side = 1.0 if d > 0 else -1.0  # offset down: the lower wall (z > 0)
            px, pz = to_z(lt, -side * v.body.radius)
            text = (f"planing {abs(float(np.ravel(out['planing_force_N'])[0])):.0f} N" if model.planing
                    else "through the cavity wall (no planing model)")
            ax.plot([px], [pz], "o" if model.planing else "X", color="C3", ms=6, zorder=5)
            ax.annotate(text, (px, pz), xytext=(-6, 10 * side), textcoords="offset points", fontsize=7,
                        color="C3", ha="right")
        reach = max(reach, 1.08 * extent)
        ax.text(0.01, 0.92, f"t = {result.t[k]:.4g} s, w = {w:.3g} m/s", transform=ax.transAxes, fontsize=7,
                va="top")
        ax.set_ylabel("z [m]")
        ax.grid(False)
    for ax in axes[:, 0]:
        ax.fill_between(xs, rc, reach, color="#cfe3f3", lw=0, zorder=0)
        ax.fill_between(xs, -rc, -reach, color="#cfe3f3", lw=0, zorder=0)
        ax.set_ylim(reach, -reach)  # z down
    axes[-1, 0].set_xlabel("distance aft of the cavitator [m]   (travel to the left)")
    if title is None:
        title = "Vehicle in its cavity (vertical scale exaggerated)"
        notes = []
        div = divergence(result, model.bounds())
        if div is not None:
            notes.append(f"diverged at t = {div[0]:.4g} s" + (f" (|{div[1]}| passed its bound)" if div[1] else ""))
        rc = check_run(model, result)   # the times of the run's own check, not a second reckoning of them
        if rc.wall_crossing_t is not None:
            notes.append(f"hull through the cavity wall from t = {rc.wall_crossing_t:.4g} s")
        if rc.planing_beyond_t is not None:
            notes.append(f"planing beyond its formula (h' > {PLANING_MAX_IMMERSION:g}) from t = "
                         f"{rc.planing_beyond_t:.4g} s")
        if notes:
            title += "\n" + "; ".join(notes)
    fig.suptitle(title, fontsize=10)
    return save_figure(fig, path)

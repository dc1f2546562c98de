"""results.json, report.md and figures for ``reproduce`` and ``analyze``.

JSON conventions: matrices as nested lists (row-major), complex numbers as
``[re, im]``, stations in metres from the CG (positive forward), angles in
radians unless the key ends in ``_deg``, undefined metrics as ``null`` (never
NaN).  Files are written atomically.
"""

from __future__ import annotations

import json
import math

import numpy as np

from supercav.control.analysis import time_unit
from supercav._atomic import output_folder
from supercav.io.files import atomic_write_text
from supercav.io.plotting import plot_closed_loop, plot_open_loop
from supercav.io.report_hardware import hardware_markdown
from supercav.io.report_identify import (agreement_markdown, consistency_markdown, identification_markdown,
                                         identification_results, surface_laws_markdown, surface_laws_results)
from supercav.jobs.analyze import Analysis
from supercav.jobs.printed import PAPER_FIG1_WINDOW_S, PAPER_K, PAPER_K_DECIMALS
from supercav.jobs.reproduce import Reproduction
from supercav.vehicle import DK_DENSITY_RATIO, MassProperties

__all__ = ["jsonable", "atomic_write_text", "reproduce_results", "analysis_results", "write_reproduce",
           "write_analysis"]


def jsonable(obj):
    """Convert numpy arrays, complex numbers and tuples to JSON-ready lists; reject NaN."""
    if isinstance(obj, dict):
        return {str(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return jsonable(obj.tolist())
    if isinstance(obj, (complex, np.complexfloating)):
        return [jsonable(float(obj.real)), jsonable(float(obj.imag))]
    if isinstance(obj, (np.floating, float)):
        v = float(obj)
        if not math.isfinite(v):
            raise ValueError(f"refusing to write a non-finite number ({v}) to results")
        return v
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, (np.bool_,)):
        return bool(obj)
    return obj


def _step_block(steps) -> dict:
    states = steps.responses[next(iter(steps.responses))].state_names
    inputs = list(steps.responses)

    def grid(attr):
        return [[getattr(steps.metrics[(s, i)], attr) for i in inputs] for s in states]

    return {
        "rows": list(states), "columns": inputs, "unit": "per rad of the input step",
        "dc_gain": steps.dc_gain, "rise_time_s": grid("rise_time"), "overshoot_pct": grid("overshoot"),
        "settling_time_s": grid("settling_time"), "closed_loop_poles": steps.poles,
        "t_end_s": steps.t_end,
    }


def _open_loop_block(ol) -> dict:
    c = ol.controllability
    return {
        "eigenvalues": ol.eigenvalues, "controllable": c.controllable, "controllability_rank": c.rank,
        "controllability_cond": c.cond, "pbh_margin": c.pbh_margin,
        "step_rad": ol.response.u[0], "t_reach_1e30_s": dict(ol.t_reach),
    }


def analysis_results(an: Analysis) -> dict:
    """JSON-ready results of ``supercav analyze``."""
    tp, v = an.trim, an.config.vehicle
    return jsonable({
        "operating_point": {"speed_m_s": an.config.op.speed, "sigma": an.config.op.sigma},
        "stations_from_cg_m": {"cavitator": tp.model.x_c, "fins": tp.model.x_f},
        "fin_immersed_area_m2": tp.model.fin_reference_area,
        "cavity_radius_at_fins_m": tp.model.cavity_radius_fins,
        "trim": {"delta_c_rad": tp.u[0], "delta_f_rad": tp.u[1], "delta_c_deg": math.degrees(tp.u[0]),
                 "delta_f_deg": math.degrees(tp.u[1]), "thrust_N": tp.thrust, "residual": tp.residual,
                 "forces": tp.forces, "mass_kg": v.mass.mass},
        "model": {"states": list(an.model.state_names), "inputs": list(an.model.input_names),
                  "A": an.model.A, "B": an.model.B, "A_numeric": an.model_numeric.A,
                  "B_numeric": an.model_numeric.B},
        "full_model": {"states": list(an.full.state_names), "A": an.full.A, "B": an.full.B,
                       "A_numeric": an.full_numeric.A, "B_numeric": an.full_numeric.B,
                       "eigenvalues": np.linalg.eigvals(an.full.A)},
        "open_loop": _open_loop_block(an.open_loop),
        "design": _design_block(an),
        "step": None if an.steps is None else _step_block(an.steps),
        "step_note": an.steps_note or None,
    })


def _design_block(an: Analysis) -> dict:
    """The controller of ``analyze``: what it is, where it comes from, its closed loop; the placement's figures."""
    c, cl = an.controller, an.closed_loop
    out = {"controller": c.name, "source": an.source, "note": c.note, "feedback_states": list(c.feedback_states),
           "K": c.feedback_gain, "closed_loop_poles": np.linalg.eigvals(cl.A - cl.B @ c.feedback_gain)}
    pl = an.placement
    if pl is not None:
        out.update({"poles": pl.requested, "achieved": pl.poles, "K_alternatives": [a.K for a in pl.alternatives],
                    "cond_X": pl.cond_X, "norm_K": pl.norm_K, "pole_error": pl.pole_error, "method": pl.method,
                    "placement_note": pl.note})
    return out


def reproduce_results(rep: Reproduction) -> dict:
    """JSON-ready results of ``supercav reproduce`` (keys listed in the README)."""
    ident, pre = rep.identification, rep.preset
    pl = rep.paper_placement
    cands = [pl] + list(pl.alternatives)
    out = analysis_results(pre)
    out.update(jsonable({
        "paper": {"A": ident.printed_A.values, "B": ident.printed_B.values, "K": PAPER_K},
        "model": {"states": list(pre.model.state_names), "inputs": list(pre.model.input_names),
                  "A": pre.model.A, "B": pre.model.B, "A_numeric": pre.model_numeric.A,
                  "B_numeric": pre.model_numeric.B},
        **identification_results(ident, pre.model.A, pre.model.B),
        "surface_laws": surface_laws_results(rep.laws, pre.config.op, pre.config.vehicle.water),
        "open_loop": _open_loop_block(rep.paper_open_loop),
        "open_loop_model": _open_loop_block(pre.open_loop),
        "design": {"on": "printed A, B (33)-(34)", "poles": rep.recovered_poles, "K": cands[rep.k37_index or 0].K,
                   "K_alternatives": [c.K for c in cands], "cond_X": pl.cond_X,
                   "norm_K": [c.norm_K for c in cands], "matches_37": rep.k37_index,
                   "max_abs_error_vs_37": rep.k37_max_error, "pole_std_rad_s": rep.pole_std,
                   "note": pl.note},
        "design_model": {"on": "identified model", "poles": pre.placement.requested, "K": pre.placement.K,
                         "cond_X": pre.placement.cond_X},
        "step": _step_block(rep.paper_steps),
        "step_model": _step_block(pre.steps),
        "hardware": _hardware_block(rep),
    }))
    return out


def _hardware_block(rep) -> dict:
    h = rep.hardware
    names = h.cases[0].result.state_names
    return {
        "settings": h.settings, "K_full": h.K, "states": list(names), "closed_loop_poles_model": h.poles,
        "delay_margin_s": {m.input_name: m.delay_margin_s for m in h.margins},
        "phase_margin_deg": {m.input_name: m.phase_margin_deg for m in h.margins},
        "zoh_control_rate_hz": h.zoh_rate_hz, "zoh_one_sample_delay_control_rate_hz": h.zoh_delay_rate_hz,
        "delay_margin_rate_hz": h.delay_margin_rate_hz,
        "printed_plant_control_rate_hz": None if h.printed_plant_rates_hz is None else {
            "zoh": h.printed_plant_rates_hz[0], "zoh_one_sample_delay": h.printed_plant_rates_hz[1]},
        "bandwidth_rule_rate_hz": h.bandwidth_rate_hz,
        "saturating_disturbance_w_m_s": h.saturation_disturbance_w,
        "cases": h.outcomes(),
    }


# ---------------------------------------------------------------------------
# Markdown
# ---------------------------------------------------------------------------

def _c(z, digits=6) -> str:
    z = complex(z)
    if abs(z.imag) < 1e-12 * max(1.0, abs(z.real)):
        return f"{z.real:.{digits}g}"
    return f"{z.real:.{digits}g} {'+' if z.imag >= 0 else '-'} {abs(z.imag):.{digits}g}i"


def _g(x, digits=6) -> str:
    return "n/a" if x is None else f"{x:.{digits}g}"


def _matrix(M, digits=6) -> str:
    return "[" + "; ".join(", ".join(f"{v:.{digits}g}" for v in row) for row in np.asarray(M)) + "]"


def _step_table(steps, lines: list[str]) -> None:
    unit, scale = time_unit(steps.t_end)
    lines.append(f"| output / input | DC gain | rise 10-90 % [{unit}] | overshoot [%] | settling 2 % [{unit}] |")
    lines.append("|---|---|---|---|---|")
    notes = []
    for (s, i), m in steps.metrics.items():
        rt = None if m.rise_time is None else m.rise_time * scale
        st = None if m.settling_time is None else m.settling_time * scale
        over = _g(m.overshoot, 4)
        if m.overshoot is None or not np.isfinite(m.overshoot):
            # undefined (a steady state near zero relative to the peak): the peak is the metric to read
            notes.append(f"{s} / {i}: {m.note}" if m.note else f"{s} / {i}: overshoot undefined")
            over = f"undefined (peak {m.peak:.4g} at {m.peak_time * scale:.4g} {unit}) [{len(notes)}]"
        lines.append(f"| {s} / {i} | {m.steady_state:.5g} | {_g(rt, 4)} | {over} | {_g(st, 4)} |")
    if notes:
        lines.append("")
        lines += [f"[{k}] {n}." for k, n in enumerate(notes, 1)]


def _crossing_sentence(ol) -> str:
    """When |w| and |q| of the open-loop step reach the crossing level, against the paper's Fig. 1 window."""
    level, t_end = ol.crossing_level, float(ol.response.t[-1])
    lv = f"1e{math.log10(level):.0f}" if math.log10(level).is_integer() else f"{level:g}"
    step = ", ".join(f"{n} = {math.degrees(u):g} deg" for n, u in zip(ol.response.input_names, ol.response.u[0]))
    parts = []
    for name in ol.response.state_names:
        tc = ol.t_reach.get(name)
        parts.append(f"|{name}| reaches {lv} at t = {tc:.6g} s" if tc is not None else
                     f"|{name}| does not reach {lv} within {t_end:g} s (largest "
                     f"{float(np.max(np.abs(ol.response.state(name)))):.3g})")
    reached = [ol.t_reach.get(n) for n in ol.response.state_names]
    if all(t is not None and t <= PAPER_FIG1_WINDOW_S for t in reached):
        end = ", ".join(f"|{n}| = {abs(float(ol.response.state(n)[-1])):.2g}" for n in ol.response.state_names)
        # the paper: "w and q responded between 0s to 1.2s ... The largest value could be reach 10^30"
        where = (f"both inside the 0-{PAPER_FIG1_WINDOW_S:g} s window of the paper's Fig. 1, whose curves reach "
                 f"about 1e30 at most; the exact response goes on growing, to {end} at t = {t_end:g} s, so the "
                 "figure matches in when the divergence passes 1e30, not in the values it reaches by the window's end")
    elif any(t is not None and t <= PAPER_FIG1_WINDOW_S for t in reached):
        where = f"only partly inside the 0-{PAPER_FIG1_WINDOW_S:g} s window of the paper's Fig. 1"
    else:
        where = f"not inside the 0-{PAPER_FIG1_WINDOW_S:g} s window of the paper's Fig. 1, unlike the paper's figure"
    return (f"Response of (33)-(34) to {step} from rest, exact (matrix exponential): " + "; ".join(parts)
            + f": {where}.")


def _sensitivity_sentence(steps) -> str:
    """Which input moves w and q more (the DC gains of Fig. 2), against the paper's remark."""
    inputs = list(steps.responses)
    states = steps.responses[inputs[0]].state_names
    g = np.abs(np.asarray(steps.dc_gain, dtype=float))
    parts = [f"{s}: {g[i, 0]:.4g} per rad of {inputs[0]} against {g[i, 1]:.4g} of {inputs[1]}"
             for i, s in enumerate(states)]
    stronger = bool(np.all(g[:, 0] > g[:, 1]))
    verdict = (f"{' and '.join(states)} respond more strongly to {inputs[0]} than to {inputs[1]}, as the paper notes"
               if stronger else f"not every state responds more strongly to {inputs[0]}, unlike the paper's remark "
               f"that {' and '.join(states)} are more sensitive to {inputs[0]}")
    return "Magnitudes of the DC gains: " + "; ".join(parts) + f": {verdict}."


def reproduce_markdown(rep: Reproduction) -> str:
    """The reproduction report (markdown)."""
    ident, pre = rep.identification, rep.preset
    best, tp = ident.best, pre.trim
    v = pre.config.vehicle
    dk = MassProperties.from_geometry(v.body, DK_DENSITY_RATIO, v.water)
    L = []
    L += ["# Cao (2011) reproduced: supercavitating vehicle pitch control by robust pole allocation", "",
          "Z. Cao, *Control of Supercavitating Vehicles Based on Robust Pole Allocation Methodology*, "
          "Modern Applied Science 5(2), 2011. Printed values are eqs. (33), (34), (37); every computed value "
          "comes from the physical model of eqs. (1)-(13) linearized as in (18)-(32).", ""]
    L += identification_markdown(ident, tp, pre.config.op, v)
    L += agreement_markdown(ident, pre.model.A, pre.model.B, tp)
    an, nu = pre.model, pre.model_numeric
    rel = np.max(np.abs(an.A - nu.A)) / np.max(np.abs(an.A))
    relb = np.max(np.abs(an.B - nu.B)) / np.max(np.abs(an.B))
    L += [f"At the trim, analytic (eqs. 18-32) and numerical (central differences) linearizations agree to "
          f"{rel:.1e} (A) and {relb:.1e} (B), relative to the largest entry.", ""]
    # trim
    L += ["## 3. Trim (eq. 14)", "",
          f"Level flight at {pre.config.op.speed:g} m/s: delta_c = {math.degrees(tp.u[0]):.5f} deg, "
          f"delta_f = {math.degrees(tp.u[1]):.5f} deg; cavitator force {tp.forces['cavitator_fz_N']:.5g} N, "
          f"fin force {tp.forces['fins_fz_N']:.5g} N (z down), weight {tp.forces['weight_N']:.5g} N; thrust "
          f"balancing the drag {tp.thrust:.5g} N. Residuals (m du/dt, m dw/dt, I_y dq/dt): "
          f"{', '.join(f'{r:.1e}' for r in tp.residual)} N, N, N m.", ""]
    ch = ident.checks
    L += consistency_markdown(ident)
    # open loop
    ol = rep.paper_open_loop
    L += ["## 5. Open loop (Fig. 1)", "",
          f"Eigenvalues of the printed A: {', '.join(_c(z) for z in ol.eigenvalues)} rad/s; of the model A: "
          f"{', '.join(_c(z) for z in pre.open_loop.eigenvalues)} rad/s. Unstable, and completely controllable "
          f"(rank {ol.controllability.rank}, scaled controllability-matrix condition number "
          f"{ol.controllability.cond:.3g}, PBH margin {ol.controllability.pbh_margin:.3g}).", "",
          _crossing_sentence(ol), "", "![Fig. 1](fig1_open_loop.png)", ""]
    # design
    pl = rep.paper_placement
    cands = [pl] + list(pl.alternatives)
    L += ["## 6. Robust pole allocation (37)", "",
          f"Poles recovered from (33), (34), (37): {', '.join(_c(z, 8) for z in rep.recovered_poles)} rad/s "
          f"(natural frequency {abs(rep.recovered_poles[0]):.6g} rad/s, damping "
          f"{-rep.recovered_poles[0].real / abs(rep.recovered_poles[0]):.4f}). With rank(B) = n = 2 the most "
          "robust closed loops are normal (kappa_2(X) = 1); for a complex pair there are exactly two, ranked "
          "by ||K||_F:", "",
          "| candidate | K | kappa_2(X) | ||K||_F | equals (37) to 4 decimals |", "|---|---|---|---|---|"]
    for i, c in enumerate(cands):
        L.append(f"| {i + 1} | {_matrix(c.K, 6)} | {c.cond_X:.6g} | {c.norm_K:.6g} | "
                 f"{'**yes**' if i == rep.k37_index else 'no'} |")
    L += ["", f"Printed (37): {_matrix(PAPER_K, 6)}. "
          + (f"Candidate {rep.k37_index + 1} reproduces it to its {PAPER_K_DECIMALS} printed decimals "
             f"(max |difference| {rep.k37_max_error:.1e})." if rep.k37_index is not None
             else "No candidate reproduces it to the printed decimals."), ""]
    mp = pre.placement
    L += [f"The same poles on the identified model give K = {_matrix(mp.K, 6)} (kappa_2(X) = {mp.cond_X:.3g}).", ""]
    # steps
    L += ["## 7. Closed-loop steps (Fig. 2)", "",
          "u = -K x + v with K as (37) on the printed A, B; unit step of each v (per rad):", ""]
    _step_table(rep.paper_steps, L)
    L += ["", _sensitivity_sentence(rep.paper_steps), "", "![Fig. 2](fig2_closed_loop.png)", ""]
    # hardware
    L += hardware_markdown(_hardware_block(rep), pre.config.op.speed)
    L += surface_laws_markdown(rep.laws, pre.config.op, v.water)
    # not reproduced
    o = ident.outlier
    last = (f"- The printed {o['entry']} to its last digit: {o['half_units']:.3g} half-units ({o['relative']:.1e} "
            f"relative) from the model, which reproduces the other entries' printed digits (section 2); the printed A "
            f"is internally inconsistent at {ch['A_identity']['relative_residual']:.1e} relative (section 4), and "
            f"the identity asks for {o['entry']} = {o['identity_value']:.6g}."
            if o is not None and "identity_value" in o else
            f"- The last printed digits of {', '.join(e['name'] for e in ident.entries if e['digits'] < e['printed_digits'])}: "
            f"the printed A is internally inconsistent at {ch['A_identity']['relative_residual']:.1e} relative "
            "(section 4), beyond its rounding.")
    lever = -best.params["mass_kg"] * best.vehicle.x_cavitator / best.params["pitch_inertia_kg_m2"]
    L += ["## 10. What could not be reproduced, and why", "",
          f"- The sign of {', '.join(ident.sign_mismatch)}: the printed A places the cavitator ahead of the centre of "
          f"gravity (the station fitted to the printed entries is x_c = {best.vehicle.x_cavitator:.4g} m ahead), and a cavitator there gives B11 and B21 opposite signs "
          f"(the model's B21 / B11 = {best.B[1, 0] / best.B[0, 0]:.4g}, -m x_c / I_y = {lever:.4g}); the printed B "
          "has them with the same sign, which only a cavitator behind the centre of gravity "
          "would give. The printed A and B disagree: the model keeps the geometry of A and reports the sign of B11.",
          last,
          "- The mass and inertia of the Dzielski-Kurdila formulas: with a density ratio of 2 they give "
          f"{dk.mass:.4g} kg and {dk.pitch_inertia:.4g} kg m^2, against the {best.params['mass_kg']:.4g} kg and "
          f"{best.params['pitch_inertia_kg_m2']:.4g} kg m^2 the printed matrices require.",
          "- The fin chord and span separately: only their immersed area enters the model.",
          "- The pole values themselves are not printed; they are recovered from (37) with a standard "
          f"deviation of {rep.pole_std[0]:.2g} rad/s (real part) and {rep.pole_std[1]:.2g} rad/s (imaginary part), "
          "the resolution that its 4 decimals allow.", ""]
    return "\n".join(L)


def analysis_markdown(an: Analysis) -> str:
    """Report of ``supercav analyze``."""
    tp, pl = an.trim, an.placement
    L = ["# supercav analysis", "",
         f"Operating point: u0 = {an.config.op.speed:g} m/s, sigma = {an.config.op.sigma:g}; stations from the CG: "
         f"cavitator {tp.model.x_c:.5g} m, fins {tp.model.x_f:.5g} m; immersed fin area {tp.model.fin_reference_area:.5g} m^2.",
         "", "## Trim", "",
         f"delta_c = {math.degrees(tp.u[0]):.5g} deg, delta_f = {math.degrees(tp.u[1]):.5g} deg, thrust "
         f"{tp.thrust:.5g} N; residuals {', '.join(f'{r:.1e}' for r in tp.residual)}.", "",
         "## Linear model (w, q; delta_c, delta_f)", "",
         f"A = {_matrix(an.model.A)}", "", f"B = {_matrix(an.model.B)}", "",
         f"Open-loop eigenvalues: {', '.join(_c(z) for z in an.open_loop.eigenvalues)} rad/s; controllable: "
         f"{an.open_loop.controllability.controllable}.", "",
         "## Design", ""]
    c = an.controller
    Ks = c.feedback_gain
    cl_poles = np.linalg.eigvals(an.closed_loop.A - an.closed_loop.B @ Ks)
    L += [f"The configured controller ({c.name}): {an.source}. K on ({', '.join(c.feedback_states)}) = {_matrix(Ks)}; "
          f"closed-loop poles {', '.join(_c(z) for z in cl_poles)} rad/s.", ""]
    if pl is not None:
        L += [f"Placement: poles {', '.join(_c(z) for z in pl.requested)} rad/s requested; "
              f"kappa_2(X) = {pl.cond_X:.4g}; ||K||_F = {pl.norm_K:.4g}; method: {pl.method}. {pl.note}", ""]
    L += ["## Closed-loop steps", ""]
    if an.steps is None:
        L += [f"No steps: {an.steps_note}."]
    else:
        _step_table(an.steps, L)
    L += ["", "![open loop](fig1_open_loop.png)", ""]
    if an.steps is not None:
        L += ["![closed loop](fig2_closed_loop.png)", ""]
    return "\n".join(L)


def _write_common(out_dir, results: dict, markdown: str, open_loop, steps) -> dict:
    with output_folder(out_dir) as out:   # all four files or none
        paths = {
            "results": atomic_write_text(out / "results.json", json.dumps(results, indent=2, allow_nan=False) + "\n"),
            "report": atomic_write_text(out / "report.md", markdown),
            "fig1": plot_open_loop(open_loop, out / "fig1_open_loop.png"),
        }
        if steps is not None:   # an unstable closed loop has no steps (the report says why)
            paths["fig2"] = plot_closed_loop(steps, out / "fig2_closed_loop.png")
    return paths


def write_reproduce(rep: Reproduction, out_dir) -> dict:
    """Write report.md, results.json, fig1_open_loop.png, fig2_closed_loop.png; return the paths."""
    return _write_common(out_dir, reproduce_results(rep), reproduce_markdown(rep), rep.paper_open_loop,
                         rep.paper_steps)


def write_analysis(an: Analysis, out_dir) -> dict:
    """Write the ``analyze`` outputs (same file names as ``reproduce``)."""
    return _write_common(out_dir, analysis_results(an), analysis_markdown(an), an.open_loop, an.steps)

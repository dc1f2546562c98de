"""The identification in the reproduce report and results.json: readings, expansion point, outlier, laws.

Sections 1, 2, 4 and 9 of ``report.md`` and the ``identified``, ``agreement`` and ``surface_laws``
blocks of ``results.json``.  Every number comes from :class:`supercav.jobs.identify.Identification`
and :class:`supercav.jobs.reproduce.SurfaceLaws`.
"""

from __future__ import annotations

import math

import numpy as np

from supercav.hydro.cavity import P_VAPOUR_20C, vapour_cavitation_number, vapour_cavity_depth
from supercav.jobs.identify import POINT_DESCRIPTIONS
from supercav.jobs.printed import ENTRY_NAMES
from supercav.vehicle import DK_BODY, DK_DENSITY_RATIO, MassProperties

__all__ = ["own_trim_difference", "identification_results", "identification_markdown", "consistency_markdown",
           "surface_laws_markdown", "surface_laws_results"]


def _cz(z) -> str:
    z = complex(z)
    if abs(z.imag) < 1e-12 * max(1.0, abs(z.real)):
        return f"{z.real:.4g}"
    return f"{z.real:.3g} {'+' if z.imag >= 0 else '-'} {abs(z.imag):.4g}i"


def _mat(M, digits=4) -> str:
    return "[" + "; ".join(", ".join(f"{v:.{digits}g}" for v in row) for row in np.asarray(M)) + "]"


def own_trim_difference(ident, own_A, own_B) -> dict:
    """The identified vehicle linearized at its own trim against the fit's matrices (the expansion kept)."""
    best = np.concatenate([ident.best.A.ravel(), ident.best.B.ravel()])
    own = np.concatenate([np.asarray(own_A).ravel(), np.asarray(own_B).ravel()])
    rel = (own - best) / np.abs(best)
    k = int(np.argmax(np.abs(rel)))
    return {"model_own_trim": own, "relative_difference": rel, "largest_entry": ENTRY_NAMES[k],
            "largest_relative_difference": float(rel[k])}


def _readings(ident) -> list:
    return [{"cavitator": f.cavitator.name, "fins": f.fins.name, "at": f.at, "left_out": f.left_out,
             "self_consistent": f.self_consistent, "evaluated": f.ok, "sign_mismatch": list(f.sign_mismatch),
             "full_digits": f.n_full if f.ok else None, "rms": f.rms if f.ok else None, "note": f.message}
            for f in ident.fits]


def identification_results(ident, own_A, own_B) -> dict:
    """The ``identified`` and ``agreement`` blocks of results.json (not yet jsonable)."""
    best = ident.best
    diff = own_trim_difference(ident, own_A, own_B)
    entries = [dict(e, model_own_trim=float(diff["model_own_trim"][k])) for k, e in enumerate(ident.entries)]
    identified = {
        "mass_kg": best.params["mass_kg"], "pitch_inertia_kg_m2": best.params["pitch_inertia_kg_m2"],
        "x_cavitator_m": best.vehicle.x_cavitator, "x_fin_m": best.vehicle.x_fin,
        "fin_immersed_area_m2": best.params["fin_immersed_area_m2"], "cg_station_m": best.params["cg_station_m"],
        "cavitator_reading": best.cavitator.name, "fin_reading": best.fins.name,
        "linearization_point": best.at, "linearization_point_means": POINT_DESCRIPTIONS[best.at],
        "left_out": best.left_out, "rms_relative_error": best.rms, "max_relative_error": best.max_error,
        "free_fin_distance_m": ident.free_distance.params["fin_distance_m"],
        "mean_density_ratio": ident.mean_density_ratio,
        "mean_density_ratio_benchmark_radius": ident.mean_density_ratio_for(DK_BODY.radius),
    }
    agreement = {
        "A_digits": ident.A_digits, "B_digits": ident.B_digits, "sign_mismatch": ident.sign_mismatch,
        "linearization_point": best.at, "full_digits": ident.n_full, "n_entries": len(ident.entries),
        "entries": entries, "outlier": ident.outlier, "own_trim": {
            "largest_entry": diff["largest_entry"],
            "largest_relative_difference": diff["largest_relative_difference"],
            "statement": "the identified vehicle linearized at its own level-flight trim (the preset's model), "
                         "against the matrices of the expansion kept"},
        "checks": ident.checks, "search": ident.search, "readings": _readings(ident),
    }
    return {"identified": identified, "agreement": agreement}


def identification_markdown(ident, tp, op, v) -> list:
    """Section 1 of the reproduce report (``v``: the vehicle whose known geometry the fit used)."""
    best = ident.best
    dk = MassProperties.from_geometry(v.body, DK_DENSITY_RATIO, v.water)
    L = ["## 1. Identified parameters", "",
         "The paper does not print the mass, pitch inertia, CG station or immersed fin area. They are fitted "
         f"by least squares to the printed A and B (known, from the preset: Rn = {v.cavitator.radius:g} m, "
         f"R = {v.body.radius:g} m, L = {v.body.length:g} m, sigma = {op.sigma:g}, u0 = "
         f"{op.speed:g} m/s, fins {v.fins.distance:g} m aft of the cavitator, rho = "
         f"{v.water.density:g} kg/m^3, g = {v.water.gravity:g} m/s^2, C = {v.cavitator.drag_coefficient:g}"
         "(1 + sigma)), searching the reading of eqs. (1)-(3), (7)-(9), the point of the expansion (18)-(32) and "
         "an outlier among the eight printed entries (section 4).", "",
         "| parameter | identified | Dzielski-Kurdila formulas (density ratio 2) |", "|---|---|---|",
         f"| mass m [kg] | {best.params['mass_kg']:.6g} | {dk.mass:.6g} |",
         f"| pitch inertia I_y [kg m^2] | {best.params['pitch_inertia_kg_m2']:.6g} | {dk.pitch_inertia:.6g} |",
         f"| CG aft of the nose [m] | {best.params['cg_station_m']:.6g} | {dk.cg_station:.6g} (17L/28) |",
         f"| cavitator station x_c from CG [m] | {best.vehicle.x_cavitator:.6g} | |",
         f"| fin station x_f from CG [m] | {best.vehicle.x_fin:.6g} | |",
         f"| immersed fin area S [m^2] | {best.params['fin_immersed_area_m2']:.6g} | |", "",
         f"Only the immersed fin area is identifiable; the preset gives its {v.fins.count} fins a chord of "
         f"{v.fins.chord:g} m and the span ({v.fins.span:.5g} m) that yields that area through a cavity of "
         f"radius {tp.model.cavity_radius_fins:.5g} m at the fins (eq. 4). "
         f"The CG comes out at the Dzielski-Kurdila station 17L/28 to "
         f"{abs(best.params['cg_station_m'] / dk.cg_station - 1):.1e} relative, but the mass and inertia "
         "do not follow the Dzielski-Kurdila formulas (no single density ratio gives both). The identified mass "
         f"gives the hull (cone over the forward third, cylinder aft) a mean density of "
         f"{ident.mean_density_ratio:.2f} of water's with the paper's body radius {v.body.radius:g} m "
         f"({ident.mean_density_ratio_for(DK_BODY.radius):.2f} with the benchmark's {DK_BODY.radius:g} m): "
         f"{_lighter(ident)}, where the benchmark's is {DK_DENSITY_RATIO:g}.", "",
         f"Check on the known distance: refitting with the fin-cavitator distance free as well gives "
         f"{ident.free_distance.params['fin_distance_m']:.6g} m (given: {v.fins.distance:g} m).", "",
         "Kept (best self-consistent fit, section 4):", "",
         f"- cavitator, eqs. (1)-(3): **{best.cavitator.name}**, positive delta_c "
         f"{'raises' if best.cavitator.deflection_sign > 0 else 'lowers'} the incidence;",
         f"- fins, eqs. (7)-(9): **{best.fins.name}**, with a positive delta_f giving an upward force;",
         f"- expansion point: **{best.at}**, {POINT_DESCRIPTIONS[best.at]};",
         f"- entries fitted: {'all eight' if best.left_out is None else f'all but {best.left_out} (' + ('left out as asked' if ident.outlier['asked'] else 'the outlier') + ')'}.",
         ""]
    return L


def agreement_markdown(ident, own_A, own_B, tp) -> list:
    """Section 2: the per-entry table, the outlier, the model's own trim."""
    best = ident.best
    diff = own_trim_difference(ident, own_A, own_B)
    L = ["## 2. Printed versus computed A and B (2-state model (32), states w, q; inputs delta_c, delta_f)", "",
         "Digits: leading significant digits of the printed value that the model's magnitude reproduces to within "
         "half a unit of that digit; half-units: the difference in half-units of the last printed digit (at most 1: "
         f"every printed digit reproduced). Model: the fit kept, expanded at **{best.at}**; own trim: the same "
         f"vehicle linearized at its own level-flight trim (delta_c = {math.degrees(tp.u[0]):.4f} deg, "
         f"delta_f = {math.degrees(tp.u[1]):.4f} deg), the preset's model.", "",
         f"| entry | printed | model ({best.at}) | agreeing digits | half-units | sign | own trim |",
         "|---|---|---|---|---|---|---|"]
    for k, e in enumerate(ident.entries):
        fitted = "" if e["fitted"] else " (left out)"
        L.append(f"| {e['name']}{fitted} | {e['printed']:g} | {e['model']:.7g} | {e['digits']} of "
                 f"{e['printed_digits']} | {e['half_units']:.3g} | {'ok' if e['sign_ok'] else '**opposite**'} | "
                 f"{diff['model_own_trim'][k]:.7g} |")
    n_ok = sum(e["digits"] == e["printed_digits"] and e["sign_ok"] for e in ident.entries)
    L += ["", f"**{ident.n_full} of {len(ident.entries)} entries reproduce all their printed digits** in magnitude"
          + (f" ({n_ok} with their printed sign too; {', '.join(ident.sign_mismatch)} has the opposite sign, "
             "section 4)" if ident.sign_mismatch else "") + "."]
    o = ident.outlier
    if o is not None:
        L[-1] += (f" The outlier is **{o['entry']}**: printed {ident.entries[ENTRY_NAMES.index(o['entry'])]['printed']:g}, "
                  f"model {o['model']:.7g}, {o['half_units']:.3g} half-units of its last printed digit "
                  f"({o['relative']:.2e} relative); fitted without it, the other "
                  f"{len(ident.entries) - 1} entries reach {o['others_full']} of {len(ident.entries) - 1} to all "
                  "their printed digits.")
        if "identity_value" in o:
            L[-1] += (f" The identity of section 4 asks for {o['entry']} = {o['identity_value']:.7g} from the other "
                      f"printed entries ({o['identity_half_units']:.3g} half-units from the printed value), where "
                      f"the model gives {o['model']:.7g}.")
    else:
        L[-1] += " No entry stands out: the fit of all eight is kept."
    L += ["", f"The paper's matrices correspond to the reading above expanded at **{best.at}** "
          f"({POINT_DESCRIPTIONS[best.at]}). The nonlinear model's own trim does not give the same matrices: "
          f"they differ from the {best.at} expansion by up to {abs(diff['largest_relative_difference']):.2e} "
          f"relative ({diff['largest_entry']}): the terms of order delta_0^2 that the trim deflections add to "
          "the derivatives, largest in the fin column, where the deflection is largest.", ""]
    return L


def consistency_markdown(ident) -> list:
    """Section 4: what the printed matrices allow, and the search."""
    ch, best = ident.checks, ident.best
    imp = ch["A_identity"]["implied"]
    one = ", ".join(f"{k} to {v['value']:.7g} ({v['half_units']:.3g} half-units)" for k, v in imp.items())
    L = ["## 4. What the printed matrices allow", "",
         "These checks hold for every reading of eqs. (1)-(3), (7)-(9) in which each surface force depends on "
         "the state through the local heave velocity w - q x_i of eq. (27) and each moment is that of its own "
         "force about the CG (eqs. 10-11).", "",
         f"- **Sign of B11 or B21.** {ch['cavitator_force_moment_sign']['statement']}. Printed: B11 = "
         f"{ch['cavitator_force_moment_sign']['B11']:g}, B21 = {ch['cavitator_force_moment_sign']['B21']:g}, "
         "the same sign. No self-consistent model reproduces both; with a positive deflection giving an upward "
         f"force on both surfaces (as the printed fin column says), the model differs in the sign of "
         f"{', '.join(ident.sign_mismatch) or 'no entry'}.",
         f"- **Internal inconsistency of A.** {ch['A_identity']['formula']}: printed residual "
         f"{ch['A_identity']['relative_residual']:.2e} relative, against {ch['A_identity']['rounding_bound']:.2e} "
         "that rounding of the printed digits can explain, so at least one of A11, A12, A22 is off. Changed alone, "
         f"the identity would need {one}: it rules out A11 and leaves A12 or A22; the fits below decide.",
         f"- Kinematic identity {ch['kinematic_identity']['formula']}: residual "
         f"{ch['kinematic_identity']['relative_residual']:.1e} relative (rounding bound "
         f"{ch['kinematic_identity']['rounding_bound']:.1e}): consistent.", "",
         "Fits are ranked by (sign mismatches, entries reproduced to all printed digits, RMS relative error of the "
         f"fitted entries). Search: expansion point {ident.search.get('at')}, leave-out "
         f"{ident.search.get('leave_out')}. Leave-one-out, {best.cavitator.name} / {best.fins.name}:", "",
         "| point | left out | entries to all digits | RMS of the fitted | " + " | ".join(ENTRY_NAMES) + " |",
         "|---|---|---|---|" + "---|" * len(ENTRY_NAMES)]
    for pt in ("zero", "trim"):
        for f in ident.fits:
            if f.cavitator.name == best.cavitator.name and f.fins.name == best.fins.name and f.at == pt and f.ok:
                L.append(f"| {pt} | {f.left_out or 'none'} | {f.n_full} | {f.rms:.2e} | "
                         + " | ".join(f"{h:.3g}" for h in f.half_units) + " |")
    L += ["", "(entry columns: half-units of the last printed digit)", "",
          "Readings tried (all eight entries fitted), ranked the same way:", "",
          "| cavitator reading | fin reading | point | self-consistent | evaluated | sign mismatches | "
          "entries to all digits | RMS |", "|---|---|---|---|---|---|---|---|"]
    for f in ident.fits:
        if f.left_out is None:
            L.append(f"| {f.cavitator.name} | {f.fins.name} | {f.at} | {'yes' if f.self_consistent else 'no'} | "
                     f"{'yes' if f.ok else 'no (' + f.message + ')'} | {', '.join(f.sign_mismatch) or '-'} | "
                     f"{f.n_full if f.ok else 'n/a'} | {f'{f.rms:.2e}' if f.ok else 'n/a'} |")
    L.append("")
    return L


def surface_laws_results(laws, op, water) -> dict:
    """The ``surface_laws`` block of results.json."""
    sv = vapour_cavitation_number(op.speed, water.density, water.gravity)
    depth = vapour_cavity_depth(op.sigma, op.speed, water.density, water.gravity)
    return {"disk_cavitator": {"A": laws.disk_A, "B": laws.disk_B, "eigenvalues": laws.disk_eigenvalues,
                               "A_zero": laws.disk_A_zero, "trim_deg": laws.disk_trim_deg},
            "paper_reading_eigenvalues": laws.paper_eigenvalues, "fin_coefficient": laws.fin_coefficient,
            "fin_drag_N": laws.fin_drag_N, "thrust_N": laws.thrust_N, "fin_drag_share": laws.fin_drag_share,
            "vapour_sigma_at_surface": sv, "ventilated": bool(op.sigma < sv),
            # the one depth where sigma is a vapour cavity's (deeper: ventilated; shallower: out of reach)
            "vapour_cavity_depth_m": depth if depth >= 0.0 else None}


def surface_laws_markdown(laws, op, water) -> list:
    """Section 9: what the force laws imply."""
    r = surface_laws_results(laws, op, water)
    L = ["## 9. The force laws, stated plainly", "",
         "- **The paper's cavitator reading is not the force on a disk.** A flat disk carries pressure only, so its "
         "force is normal to its face: no body-axis heave force at zero deflection whatever the incidence. The "
         "reading that reproduces (33)-(34) (eq. 3 in the body frame) turns the force through 2 alpha + delta "
         "(dF_z/dalpha = -2 qSC at zero deflection), so the cavitator lifts with incidence. With the physical "
         "disk law on the cavitator (`[readings.cavitator] name = \"disk\"`, the law of the fins) the same "
         f"vehicle has, at its trim, A = {_mat(laws.disk_A)} and open-loop eigenvalues "
         f"{', '.join(_cz(z) for z in laws.disk_eigenvalues)} rad/s, instead of "
         f"{', '.join(_cz(z) for z in laws.paper_eigenvalues)} rad/s (at zero deflection A = "
         f"{_mat(laws.disk_A_zero)} exactly). **The paper's instability comes from its force law.**",
         "- **The fins use the disk law.** The fin reading of eq. (9) is the force normal to a plate that turns "
         f"with delta_f: no lift from incidence, and at zero deflection a drag of C = {laws.fin_coefficient:.2f} "
         f"times the dynamic pressure on the immersed area: {laws.fin_drag_N:.4g} N at trim, "
         f"{100 * laws.fin_drag_share:.0f} % of the trim thrust {laws.thrust_N:.4g} N.",
         f"- **Cavity.** sigma = {op.sigma:g} at {op.speed:g} m/s is "
         + (f"below (p_atm - p_v)/(rho u0^2/2) = {r['vapour_sigma_at_surface']:.4f} even at the surface: a "
            "ventilated cavity (gas fed into it) at every depth; the model takes its pressure as given."
            if r["ventilated"] else
            f"that of a vapour cavity at a depth of {r['vapour_cavity_depth_m']:.3g} m only (water at 20 deg C, "
            f"p_v = {P_VAPOUR_20C:g} Pa, rho = {water.density:g} kg/m^3; at the surface a vapour cavity has "
            f"sigma = {r['vapour_sigma_at_surface']:.4f}): the vapour cavitation number grows with depth, so "
            "deeper the cavity must be ventilated (gas fed in) and shallower no cavity has this sigma."), ""]
    return L


def _lighter(ident) -> str:
    """Whether the identified hull is lighter or heavier than water with either radius, in words."""
    both = (ident.mean_density_ratio, ident.mean_density_ratio_for(DK_BODY.radius))
    if max(both) < 1.0:
        return "lighter than water either way"
    if min(both) > 1.0:
        return "heavier than water either way"
    return "lighter than water with one radius and heavier with the other"

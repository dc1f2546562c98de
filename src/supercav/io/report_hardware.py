"""Section 8 of the reproduce report: the paper's design on real hardware (docs/hardware.md).

Every sentence is computed from :func:`supercav.jobs.hardware.hardware_study` (through the ``hardware``
block of results.json): a run that diverged is described by when and which bound it passed, never by its
peak (that is the bound); each run states its integration step, why it was chosen and whether halving it
changes the outcome; peak deflections and the runs that left their model are listed.
"""

from __future__ import annotations

import math

from supercav.runs.check import STATE_UNITS

__all__ = ["hardware_markdown", "case_outcome"]


def _c(z, digits=5) -> str:
    z = complex(z)
    if abs(z.imag) < 1e-12 * max(1.0, abs(z.real)):
        return f"{z.real:.{digits}g}"
    return f"{z.real:.{digits}g} {'+' if z.imag >= 0 else '-'} {abs(z.imag):.{digits}g}i"


def case_outcome(o: dict) -> str:
    """The outcome of one case in words, from what was measured."""
    d = o["divergence"]
    if d is not None:
        bound = "" if d["state"] is None else (f" (|{d['state']}| passed the bound {d['bound']:.4g} "
                                               f"{STATE_UNITS.get(d['state'], '')})")
        return f"diverged at t = {1e3 * d['t_s']:.4g} ms{bound}"
    if o["left_model_t_s"] is not None:
        return f"left its model at t = {1e3 * o['left_model_t_s']:.4g} ms (see below)"
    return o["verdict"]


def hardware_markdown(hb: dict, speed: float) -> list[str]:
    """Lines of section 8 from the ``hardware`` block of results.json; ``speed`` [m/s] the operating point."""
    st = hb["settings"]
    cases = hb["cases"]
    L = ["## 8. The paper's design on real hardware", "",
         f"(37) applied to (w, q) of the nonlinear model (the identified preset), closed-loop poles "
         f"{', '.join(_c(z) for z in hb['closed_loop_poles_model'])} rad/s. Sampled through a zero-order hold "
         f"(the loop discretised exactly), it stays stable above **{hb['zoh_control_rate_hz'] / 1e3:.3g} kHz**, and "
         f"above **{hb['zoh_one_sample_delay_control_rate_hz'] / 1e3:.3g} kHz** when the control computed from one "
         "sample is applied at the next (one sample of computation delay)"
         + (f"; on the printed plant (33)-(34), whose B11 has the other sign, {pp['zoh'] / 1e3:.3g} and "
            f"{pp['zoh_one_sample_delay'] / 1e3:.3g} kHz" if (pp := hb.get('printed_plant_control_rate_hz')) else "")
         + f". (The smallest delay margin, {1e6 * min(hb['delay_margin_s'].values()):.3g} us, is a time scale, "
         f"not a sampling requirement: its inverse, {hb['delay_margin_rate_hz'] / 1e3:.3g} kHz, is neither.) "
         f"The usual 20 x bandwidth rule asks for {hb['bandwidth_rule_rate_hz'] / 1e3:.3g} kHz. Its gains saturate a +-{st['deflection_limit_deg']:g} deg "
         f"surface for a heave disturbance of {hb['saturating_disturbance_w_m_s']:.3g} m/s "
         f"({math.degrees(hb['saturating_disturbance_w_m_s'] / speed):.2g} deg of angle of attack).", "",
         f"Runs from a {st['disturbance_w']:g} m/s heave disturbance with actuators of +-{st['deflection_limit_deg']:g} "
         f"deg, {st['rate_limit_deg']:g} deg/s, lag {1e3 * st['time_constant_s']:g} ms, and a controller sampled at "
         f"{st['control_rate_hz']:g} Hz (defaults justified in docs/hardware.md). Each run is repeated at half its "
         "step; a diverged run is timed where it passed its bound (its peak is that bound, not a measurement).", "",
         "| case | outcome | peak dw [m/s] | final dw [m/s] | peak deflection delta_c, delta_f [deg] | saturated "
         "| first step [us] | at half the step |", "|---|---|---|---|---|---|---|---|"]
    for label, o in cases.items():
        pk = o["peak_deflection_deg"] or {}
        dw = "-" if o["peak_dw_m_s"] is None else f"{o['peak_dw_m_s']:.3g}"
        fw = "-" if o["final_dw_m_s"] is None else f"{o['final_dw_m_s']:.3g}"
        chk = o["step_check"]
        same = "-" if chk is None else ("same outcome" if chk["same_outcome"] else "**outcome changes**")
        L.append(f"| {label} | {case_outcome(o)} | {dw} | {fw} | {', '.join(f'{v:.4g}' for v in pk.values())} | "
                 f"{'yes' if o['saturated'] else 'no'} | {1e6 * o['dt_s']:.3g} | {same} |")
    L += ["", "Steps (the one step rule of every closed-loop run, supercav.runs.choose_step, as `simulate`): "
          + "; ".join(f"{label}: {o['grid']}" for label, o in cases.items()) + ".", ""]
    for label, o in cases.items():
        notes = list(o["warnings"])
        if o["step_check"] is not None and not o["step_check"]["same_outcome"]:
            notes.append("at half the step the outcome changes (" + o["step_check"]["message"] + ")")
        if notes:
            L += [f"- **{label}**: " + "; ".join(notes) + "."]
    L += [""]
    L += ["**Finding:** " + _finding(hb), ""]
    return L


def _finding(hb: dict) -> str:
    st, cases = hb["settings"], hb["cases"]
    settled = [lab for lab, o in cases.items() if o["verdict"] == "settled"]
    ideal = next(iter(cases))  # the ideal continuous loop comes first
    f_pole = max(abs(complex(*z) if isinstance(z, list) else complex(z)) for z in hb["closed_loop_poles_model"])
    f_pole /= 2 * math.pi
    tau = st["time_constant_s"]
    words = ((f"only the {' and '.join(settled)} case{'s' if len(settled) > 1 else ''} "
              f"settle{'' if len(settled) > 1 else 's'}. ") if settled and len(settled) < len(cases)
             else "every case settles. " if settled else "no case settles. ")
    words += f"The poles of (37) sit at {f_pole:.0f} Hz"
    if tau > 0:
        f_act = 1.0 / (2 * math.pi * tau)
        words += f", {f_pole / f_act:.0f} times the {f_act:.0f} Hz bandwidth of the actuator"
    ratio = hb["zoh_control_rate_hz"] / st["control_rate_hz"]
    words += (f", and need a controller {ratio:.0f} times faster than {st['control_rate_hz']:g} Hz (zero-order hold, "
              "no computation delay)" if ratio > 1 else
              f"; the {st['control_rate_hz']:g} Hz zero-order hold keeps the linear loop stable")
    words += f"; its gains saturate a +-{st['deflection_limit_deg']:g} deg surface on a gust of " \
             f"{hb['saturating_disturbance_w_m_s']:.2g} m/s."
    if settled == [ideal]:
        words += (" The design stabilises the model with ideal, continuous control only, not with the actuator or "
                  "the sampled controller of these settings.")
    return words

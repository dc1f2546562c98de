"""results.json, report.md and figures of ``supercav simulate`` (written atomically)."""

from __future__ import annotations

import json
import math

import numpy as np

from supercav._atomic import output_folder
from supercav.hydro.cavity import BenchmarkCavity, vapour_cavitation_number
from supercav.io.files import atomic_write_text
from supercav.io.plotting import plot_side_view, plot_time_histories
from supercav.io.report import _c, _g, _matrix, jsonable
from supercav.runs.check import STATE_UNITS, divergence, run_outcome

__all__ = ["simulation_results", "simulation_markdown", "write_simulation", "snapshot_times"]


# ---------------------------------------------------------------------------
# simulate
# ---------------------------------------------------------------------------

def snapshot_times(job) -> list:
    """Instants for the side view: the given ones, or the start, the largest planing force
    and the largest opposite heave half a cycle later (or three evenly spaced instants)."""
    r = job.result
    if job.settings.snapshots:
        return [t for t in job.settings.snapshots if r.t[0] <= t <= r.t[-1]] or [float(r.t[0])]
    F = r.outputs.get("planing_force_N")
    tail = r.t >= 0.5 * r.t[-1]
    if F is not None and np.any(F[tail] != 0):
        k1 = int(np.argmax(np.abs(F) * tail))
        w = r.state("w")
        opposite = tail & (np.sign(w) == -np.sign(w[k1]))
        k2 = int(np.argmax(np.abs(w) * opposite)) if np.any(opposite) else len(r.t) - 1
        return [float(r.t[0]), float(r.t[k1]), float(r.t[k2])]
    return [float(t) for t in np.linspace(r.t[0], r.t[-1], 3)]


def _slaps_block(c, transit: float) -> dict | None:
    s = c.slaps
    if s is None:
        return None
    return {"contacts": s.n_contacts, "episodes": s.n_episodes, "slaps_per_episode": s.slaps_per_episode,
            "slaps_range": list(s.slaps_range), "slap_frequency_hz": s.slap_frequency,
            "slap_interval_s": s.slap_interval, "contact_duration_s": {
                "min": s.contact_duration[0], "mean": s.contact_duration[1], "max": s.contact_duration[2]},
            "episode_duration_s": s.episode_duration, "walls": list(s.walls), "transit_time_s": transit,
            "slap_interval_over_transit": None if s.slap_interval is None else s.slap_interval / transit}


def _limit_cycle_block(lc, transit: float) -> dict:
    c = lc.cycle
    if c is None:
        return {"found": False, "reason": lc.reason}
    return {"found": True, "reason": lc.reason, "period_s": c.period, "frequency_hz": c.frequency,
            "n_cycles": c.n_cycles, "window_s": [c.t_start, c.t_end], "peak_to_peak": c.peak_to_peak,
            "mean": c.mean, "deflection_peak_to_peak_rad": c.deflection_peak_to_peak,
            "planing_fraction": c.planing_fraction, "peak_planing_force_N": c.peak_planing_force,
            "period_spread": c.period_spread, "envelope_period_s": c.period, "slaps": _slaps_block(c, transit)}


def _transit(tp) -> float:
    """Time the flow takes from the cavitator to the transom, ``L_t / V`` [s]."""
    return float(tp.model.vehicle.transom_distance / tp.model.op.speed)


def simulation_results(job) -> dict:
    """JSON-ready results of ``supercav simulate``."""
    tp, lm, d, r = job.trim, job.linear, job.controller, job.result
    sat = {s.input_name: {"position_time_s": s.position_time, "rate_time_s": s.rate_time} for s in r.saturation}
    margins = [{"input": m.input_name, "gain_margin_upper": m.gain_margin_upper if math.isfinite(
        m.gain_margin_upper) else None, "gain_margin_lower": m.gain_margin_lower,
        "phase_margin_deg": m.phase_margin_deg if math.isfinite(m.phase_margin_deg) else None,
        "crossover_rad_s": m.crossover_rad_s,
        "delay_margin_s": m.delay_margin_s if math.isfinite(m.delay_margin_s) else None} for m in d.margins]
    peak = {n: float(np.max(np.abs(r.state(n) - tp.x[i]))) for i, n in enumerate(r.state_names)}
    return jsonable({
        "operating_point": {"speed_m_s": tp.model.op.speed, "sigma": tp.model.op.sigma},
        "components": tp.model.vehicle.components.__dict__,
        "trim": {"x": tp.x, "states": list(tp.model.state_names), "u_rad": tp.u, "u_deg": np.degrees(tp.u),
                 "thrust_N": tp.thrust, "residual": tp.residual, "forces": tp.forces, "contact": tp.contact},
        "linear_model": {"states": list(lm.state_names), "inputs": list(lm.input_names), "A": lm.A, "B": lm.B,
                         "eigenvalues": np.linalg.eigvals(lm.A)},
        "controller": {"type": d.name, "K": d.K, "feedback_states": list(d.feedback_states),
                       "closed_loop_poles": d.poles, "margins": margins,
                       "margins_note": "" if margins else "nominal linear closed loop unstable: margins undefined",
                       "note": d.note},
        "simulation": {"t_end_s": job.settings.t_end, "dt_s": job.step.dt, "dt_reason": job.step.reason,
                       "growing_steps": job.step.growing, "fastest_pole_rad_s": job.step.fastest,
                       "lambda_dt": job.step.lam_dt,
                       "control_period_s": job.settings.control_period,
                       "initial_offset": job.settings.initial_offsets,
                       "completed": not r.stopped, "message": r.message, "n_steps": r.info["n_steps"],
                       "outcome": run_outcome(r.stopped, None if job.check is None else job.check.left_model_t),
                       "left_model_t_s": None if job.check is None else job.check.left_model_t,
                       "divergence": _divergence_block(r, tp.model.bounds()),
                       "contact_events": len(r.events.get("switching", ())), "saturation": sat,
                       "peak_deviation_from_trim": peak, "final_state": r.x[-1],
                       "peak_planing_force_N": float(np.max(np.abs(r.outputs["planing_force_N"])))
                       if "planing_force_N" in r.outputs else None},
        "limit_cycle": _limit_cycle_block(job.limit_cycle, _transit(tp)),
        "cavity": {"vapour_sigma_at_surface": vapour_cavitation_number(tp.model.op.speed, tp.model.vehicle.water.density),
                   "ventilated": bool(tp.model.op.sigma < vapour_cavitation_number(
                       tp.model.op.speed, tp.model.vehicle.water.density))},
        "actuators": _actuator_block(job.actuators, tp.model.input_names),
        "run_check": job.check.as_dict() if job.check is not None else None,
        "step_check": _step_check_block(job.step_check),
        "variant": _variant_block(job.variant),
        "warnings": list(job.warnings),
    })


#: What the two readings of the benchmark cavitator are (docs/benchmark.md).
_VARIANT_MEANS = {"linear": "V1, with the body-axis heave term -qSC w/V", "linear-v2": "V2, without the w/V term"}


def _variant_block(v) -> dict | None:
    if v is None:
        return None
    return {"component": v.component, "reading": v.reading, "reading_means": _VARIANT_MEANS[v.reading],
            "other": v.other, "other_means": _VARIANT_MEANS[v.other], "open_loop_eigenvalues": v.open_loop,
            "closed_loop_poles_same_gain": v.closed_loop, "closed_loop_stable": v.stable, "message": v.message,
            "statement": "linear analysis of the same vehicle and gain under the other reading; no run"}


def _variant_sentences(v) -> list:
    """The other reading of the benchmark cavitator (a :class:`VariantCheck`): its linear open and closed loop."""
    if v is None:
        return []
    head = (f"This run's cavitator is `{v.reading}` ({_VARIANT_MEANS[v.reading]}); the "
            f"results above rest on it. Under `{v.other}` ({_VARIANT_MEANS[v.other]}; docs/benchmark.md) ")
    if v.open_loop is None:
        return ["## Reconstruction choice", "", head + f"the vehicle has {v.message}.", ""]
    unstable_open = int(np.sum(v.open_loop.real > 1e-9 * max(1.0, float(np.max(np.abs(v.open_loop))))))
    return ["## Reconstruction choice", "",
            head + "the same vehicle has open-loop eigenvalues "
            f"{', '.join(_c(z, 4) for z in np.sort_complex(v.open_loop))} rad/s ("
            + ("none" if unstable_open == 0 else str(unstable_open)) + " in the right half-plane), and the same "
            f"gain gives the linear closed-loop poles {', '.join(_c(z, 4) for z in np.sort_complex(v.closed_loop))} "
            f"rad/s ({'stable' if v.stable else 'unstable'}). A nonlinear run of it: "
            f"`[components] cavitator = \"{v.other}\"`.", ""]


def _divergence_block(r, bounds) -> dict | None:
    d = divergence(r, bounds)
    if d is None:
        return None
    return {"t_s": d[0], "state": d[1] or None, "bound": d[2] if math.isfinite(d[2]) else None}


def _actuator_block(actuators, names) -> dict:
    if actuators is None:
        return {"ideal": True, "note": "no [actuators]: no deflection or rate limit, no lag"}
    out = {"ideal": False}
    for n, a in zip(names, actuators):
        out[n] = {"deflection_limit_deg": None if a.deflection_limit is None else math.degrees(a.deflection_limit),
                  "rate_limit_deg_s": None if a.rate_limit is None else math.degrees(a.rate_limit),
                  "time_constant_s": a.time_constant}
    return out


def _step_check_block(c) -> dict | None:
    if c is None:
        return None
    return {"dt_half_s": c.dt_half, "same_outcome": c.same_outcome, "message": c.message,
            "t_divergence_s": list(c.t_stop), "peaks": {k: list(v) for k, v in (c.peaks or {}).items()},
            "max_state_difference": c.max_difference}


def _outcome(sim) -> str:
    d = sim["divergence"]
    if d is None and sim["outcome"] == "left its model":
        return (f"left its model at t = {sim['left_model_t_s']:.5g} s (it ran to its end, but nothing after that "
                "time is physical: the warnings below say why)")
    if d is None:
        return "completed"
    if d["state"] is None:
        return f"diverged at t = {d['t_s']:.5g} s ({sim['message']})"
    return (f"diverged at t = {d['t_s']:.5g} s (|{d['state']}| passed the bound {d['bound']:.4g} "
            f"{STATE_UNITS.get(d['state'], '')}; the run was "
            f"stopped at the next step)")


def _actuator_sentence(block) -> str:
    if block["ideal"]:
        return "Actuators: ideal (no [actuators] section: no deflection or rate limit, no lag)."
    parts = []
    for n, a in block.items():
        if n == "ideal":
            continue
        lim = "no deflection limit" if a["deflection_limit_deg"] is None else f"+-{a['deflection_limit_deg']:.4g} deg"
        rate = "no rate limit" if a["rate_limit_deg_s"] is None else f"{a['rate_limit_deg_s']:.4g} deg/s"
        lag = f"lag {a['time_constant_s']:.4g} s" if a["time_constant_s"] else "no lag"
        parts.append(f"{n} {lim}, {rate}, {lag}")
    return "Actuators: " + "; ".join(parts) + "."


def simulation_markdown(job, results: dict) -> str:
    """Report of ``supercav simulate``."""
    tp, d = job.trim, job.controller
    sim, lc = results["simulation"], results["limit_cycle"]
    L = ["# supercav closed-loop simulation", "",
         f"Operating point u0 = {tp.model.op.speed:g} m/s, sigma = {tp.model.op.sigma:g}; components: "
         + ", ".join(f"{k} = {v}" for k, v in tp.model.vehicle.components.__dict__.items()) + ".", "",
         "## Trim and linear model", "",
         f"Deflections delta_c = {math.degrees(tp.u[0]):.4g} deg, delta_f = {math.degrees(tp.u[1]):.4g} deg; forces "
         + ", ".join(f"{k} {v:.4g}" for k, v in tp.forces.items()) + ".", "",
         f"Open-loop eigenvalues: {', '.join(_c(z) for z in np.linalg.eigvals(job.linear.A))} rad/s.", "",
         "## Controller", "",
         f"{d.name}: {d.note}. Feedback on {', '.join(d.feedback_states)}; K = {_matrix(d.K, 5)}.", "",
         f"Closed-loop poles (linear): {', '.join(_c(z, 5) for z in d.poles)} rad/s.", ""]
    if results["controller"]["margins"]:
        L += ["| loop | gain margin | phase margin [deg] | crossover [rad/s] | delay margin [ms] |",
              "|---|---|---|---|---|"]
        for m in results["controller"]["margins"]:
            # an unbounded margin (the loop stays stable for any gain, or never crosses |L| = 1) is said in words
            up = "unbounded" if m["gain_margin_upper"] is None else f"{m['gain_margin_upper']:.3g}"
            lo = "0 (none)" if m["gain_margin_lower"] == 0 else f"{m['gain_margin_lower']:.3g}"
            pm = "none (unbounded)" if m["phase_margin_deg"] is None else f"{m['phase_margin_deg']:.4g}"
            wc = "no crossover" if m["crossover_rad_s"] is None else f"{m['crossover_rad_s']:.4g}"
            dm = "none (unbounded)" if m["delay_margin_s"] is None else f"{1e3 * m['delay_margin_s']:.3g}"
            L.append(f"| {m['input']} | {lo} to {up} | {pm} | {wc} | {dm} |")
        L += ["", "Gain margin: the range of gain factors on that loop (the others closed) that keeps the closed "
              "loop stable, searched over 1e-6 to 1e6.", ""]
    else:
        L += [results["controller"]["margins_note"] + ".", ""]
    L += ["## Nonlinear run", "",
          f"{sim['t_end_s']:g} s with step {sim['dt_s']:.4g} s ({sim['dt_reason']}"
          + (", growing to " + f"{sim['lambda_dt']:.3g}" + " |lambda| dt after the initial transient" if sim["growing_steps"]
             else f"; |lambda| dt = {sim['lambda_dt']:.3g} on the fastest pole") + ")"
          + (f", controller sampled every {sim['control_period_s']:g} s" if sim["control_period_s"] else "")
          + f"; {_outcome(sim)}; {sim['contact_events']} contact switchings.", "",
          _actuator_sentence(results["actuators"]), ""]
    if not results["actuators"]["ideal"]:
        for name, s in sim["saturation"].items():
            L.append(f"- {name}: at its deflection limit {s['position_time_s']:.3g} s, at its rate limit "
                     f"{s['rate_time_s']:.3g} s.")
        L.append("")
    rc = results["run_check"]
    if rc is not None:
        L += ["Peak deflections: " + ", ".join(
            f"{n} {v:.4g} deg (commanded {rc['peak_command_deg'][n]:.4g} deg)" for n, v in rc["peak_deflection_deg"].items())
            + f"; the bound is +-{rc['deflection_range_deg']:g} deg ({rc['deflection_range_reason']}).", ""]
        if rc["peak_transom_immersion"] is not None:
            h = rc["peak_transom_immersion"]
            L += [f"Peak transom immersion h' = {h:.3g} body radii ("
                  + ("the hull stayed inside the cavity" if h <= 0 else "through the cavity wall")
                  + (f"; peak planing force {rc['peak_planing_force_N']:.4g} N, formula taken as valid up to h' = "
                     f"{rc['planing_validity_immersion']:g}" if rc["planing_model"] else "; no planing model")
                  + ").", ""]
    if job.step_check is not None:
        L += [f"Step check (rerun at dt/2 = {job.step_check.dt_half:.4g} s): "
              + ("same outcome" if job.step_check.same_outcome else "**the outcome changes**")
              + f": {job.step_check.message}.", ""]
    if results["warnings"]:
        L += ["### Warnings", ""] + [f"- {w}." for w in results["warnings"]] + [""]
    L += ["## Tail slap", ""]
    if lc["found"]:
        pairs = [z for z in np.asarray(d.poles, dtype=complex) if z.imag > 0]
        osc = ("" if not pairs else " (the linear closed loop's oscillatory pole" + ("s " if len(pairs) > 1 else " ")
               + ", ".join(f"{_c(z, 4)} rad/s, period {2 * math.pi / z.imag:.3g} s" for z in pairs) + ")")
        L += [f"Periodic orbit: envelope period {lc['period_s']:.4g} s ({lc['frequency_hz']:.3g} Hz) over "
              f"{lc['n_cycles']} cycles, the slow porpoising of the vehicle under its controller{osc}; peak-to-peak w = "
              f"{lc['peak_to_peak']['w']:.3g} m/s, q = {math.degrees(lc['peak_to_peak']['q']):.3g} deg/s; planing "
              f"{100 * (lc['planing_fraction'] or 0):.3g} % of the time, peak planing force "
              f"{_g(lc['peak_planing_force_N'], 4)} N.", ""]
        L += _slaps_sentences(lc["slaps"], tp.model.vehicle.components.cavity_memory)
        if isinstance(tp.model.vehicle.cavity, BenchmarkCavity):
            L += ["Provenance: this orbit is this package's finding, with the controller of this configuration, on "
                  "the Dzielski-Kurdila benchmark as reconstructed here (docs/benchmark.md); no published value is "
                  "reproduced.", ""]
    else:
        L += [f"No periodic orbit: {lc['reason']}.", ""]
    cav = results["cavity"]
    if cav["ventilated"]:
        L += [f"Cavity: sigma = {tp.model.op.sigma:g} at {tp.model.op.speed:g} m/s is below (p_atm - p_v)/(rho V^2/2) = "
              f"{cav['vapour_sigma_at_surface']:.4f} even at the surface: a ventilated cavity (gas fed into it), "
              "whose pressure the model takes as given.", ""]
    L += _variant_sentences(job.variant)
    L += ["![time histories](time_histories.png)", "", "![side view](side_view.png)", ""]
    return "\n".join(L)


def _slaps_sentences(s, memory: bool) -> list:
    """Slaps per wall episode, their frequency and contact durations, against the transit time L/V."""
    if s is None:
        return ["No whole wall episode inside the orbit's window.", ""]
    d = s["contact_duration_s"]
    rng = (f"{s['slaps_range'][0]}" if s["slaps_range"][0] == s["slaps_range"][1]
           else f"{s['slaps_range'][0]}-{s['slaps_range'][1]}")
    L = [f"Within each wall episode ({s['episodes']} whole episodes, on alternate walls"
         if len(set(s["walls"])) > 1 else f"Within each wall episode ({s['episodes']} whole episodes, one wall"]
    L[0] += (f") the tail slaps {rng} times"
             + ("" if s["slaps_range"][0] == s["slaps_range"][1] else f" (mean {s['slaps_per_episode']:.3g})")
             + (f" at {s['slap_frequency_hz']:.3g} Hz (one slap every {1e3 * s['slap_interval_s']:.3g} ms)"
                if s["slap_frequency_hz"] else "")
             + f"; contacts last {1e3 * d['min']:.3g}-{1e3 * d['max']:.3g} ms (mean {1e3 * d['mean']:.3g} ms), an "
             f"episode {1e3 * s['episode_duration_s']:.3g} ms: this is what the literature calls tail slap.")
    if s["slap_interval_s"]:
        ratio = s["slap_interval_over_transit"]
        L[0] += (f" The slap interval is {ratio:.2g} times the transit time L/V = {1e3 * s['transit_time_s']:.3g} ms"
                 + (": the cavity section at the transom is the one the cavitator formed L/V earlier "
                    "(cavity_memory = true)." if memory else
                    ", where the memory-less cavity (the section at the transom follows the cavitator at once) "
                    "is at the edge of its validity; [components] cavity_memory = true models the delay."))
    return L + [""]


def write_simulation(job, out_dir) -> dict:
    """Write results.json, report.md, time_histories.png and side_view.png."""
    res = simulation_results(job)
    with output_folder(out_dir) as out:   # all four files or none
        return {
            "results": atomic_write_text(out / "results.json", json.dumps(res, indent=2, allow_nan=False) + "\n"),
            "report": atomic_write_text(out / "report.md", simulation_markdown(job, res)),
            "time_histories": plot_time_histories(job.result, out / "time_histories.png",
                                                  planing=job.trim.model.vehicle.components.planing != "none",
                                                  bounds=job.trim.model.bounds()),
            "side_view": plot_side_view(job.trim.model, job.result, snapshot_times(job), out / "side_view.png"),
        }

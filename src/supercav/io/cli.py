"""Command line: ``supercav reproduce | analyze | identify``.

Errors in the input become one line on stderr and exit code 2.
"""

from __future__ import annotations

import argparse
import math
import sys
import time

import numpy as np

__all__ = ["main"]


def _say(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


def _cmd_reproduce(args) -> int:
    from supercav.jobs.reproduce import reproduce
    from supercav.io.report import write_reproduce

    t0 = time.perf_counter()
    _say("supercav reproduce: identifying parameters, trimming, linearizing, designing ...")
    hw = {k: getattr(args, k) for k in ("deflection_limit_deg", "rate_limit_deg", "time_constant_s",
                                          "control_rate_hz", "disturbance_w") if getattr(args, k) is not None}
    rep = reproduce(hw)
    _say(f"  computed in {time.perf_counter() - t0:.1f} s; writing {args.out}/ ...")
    paths = write_reproduce(rep, args.out)
    ident = rep.identification
    ol = rep.paper_open_loop
    p = rep.recovered_poles[0]
    k37 = (f"reproduced to 4 decimals (candidate {rep.k37_index + 1} of {1 + len(rep.paper_placement.alternatives)})"
           if rep.k37_index is not None else "NOT reproduced")
    print(f"identified: m = {ident.best.params['mass_kg']:.5g} kg, I_y = "
          f"{ident.best.params['pitch_inertia_kg_m2']:.5g} kg m^2, x_c = {rep.preset.trim.model.x_c:.5g} m, "
          f"x_f = {rep.preset.trim.model.x_f:.5g} m, S_fin = {ident.best.params['fin_immersed_area_m2']:.5g} m^2")
    print(f"A digits {ident.A_digits}, B digits {ident.B_digits}; sign mismatch: "
          f"{', '.join(ident.sign_mismatch) or 'none'}")
    print(f"open loop: eig {', '.join(f'{z.real:.6g}' for z in ol.eigenvalues)} rad/s; |w|, |q| reach 1e30 at "
          f"{ol.t_reach['w']:.5f} s, {ol.t_reach['q']:.5f} s")
    print(f"poles {p.real:.3f} +- {abs(p.imag):.3f}i rad/s; K (37) {k37}")
    h = rep.hardware
    verdicts = ", ".join(f"{label}: {o['verdict']}" for label, o in h.outcomes().items())
    print(f"(37) on real hardware: needs >= {h.required_rate_hz / 1e3:.3g} kHz control; {verdicts}")
    print(f"wrote {', '.join(str(v) for v in paths.values())} in {time.perf_counter() - t0:.1f} s")
    return 0


def _cmd_analyze(args) -> int:
    from supercav.io.config import load_config
    from supercav.jobs.analyze import analyze
    from supercav.io.report import write_analysis

    cfg = load_config(args.config)
    an = analyze(cfg)
    paths = write_analysis(an, args.out)
    pl = an.placement
    print(f"trim: delta_c = {math.degrees(an.trim.u[0]):.4f} deg, delta_f = {math.degrees(an.trim.u[1]):.4f} deg")
    print(f"open-loop eigenvalues: {', '.join(f'{complex(z):.6g}' for z in an.open_loop.eigenvalues)} rad/s")
    print(f"K = {np.array2string(pl.K, precision=5)}; kappa_2(X) = {pl.cond_X:.4g}")
    print(f"wrote {', '.join(str(v) for v in paths.values())}")
    return 0


def _parse_matrix(text: str, name: str):
    from supercav.jobs.identify import PrintedMatrix

    rows = [r.split(",") for r in text.split(";")]
    if len(rows) != 2 or any(len(r) != 2 for r in rows):
        raise ValueError(f"--{name} must be 2x2 as 'a11,a12;a21,a22', got {text!r}")
    return PrintedMatrix([[s.strip() for s in r] for r in rows])


def _cmd_identify(args) -> int:
    import json

    from supercav.jobs.identify import PAPER_A, PAPER_B, POINT_DESCRIPTIONS, identify
    from supercav.io.files import atomic_write_text
    from supercav.io.report import jsonable
    from supercav.vehicle import preset

    if args.config:
        from supercav.io.config import load_config

        cfg = load_config(args.config)
        vehicle, op = cfg.vehicle, cfg.op
    else:
        vehicle, op = preset("paper")
    A = _parse_matrix(args.A, "A") if args.A else PAPER_A
    B = _parse_matrix(args.B, "B") if args.B else PAPER_B
    ident = identify(vehicle, op, A, B, at=args.at, leave_out=args.leave_out)
    best = ident.best
    print(f"best self-consistent reading: cavitator '{best.cavitator.name}', fins '{best.fins.name}'")
    print(f"expansion point: {best.at} ({POINT_DESCRIPTIONS[best.at]}); "
          f"left out: {best.left_out or 'none'} (search: --at {args.at} --leave-out {args.leave_out})")
    for k, v in best.params.items():
        print(f"  {k:22s} {v:.10g}")
    print(f"  {'x_cavitator_m':22s} {best.vehicle.x_cavitator:.10g}")
    print(f"  {'x_fin_m':22s} {best.vehicle.x_fin:.10g}")
    print(f"  {'mean_density_ratio':22s} {ident.mean_density_ratio:.4g} (of water: the hull is lighter than water)"
          if ident.mean_density_ratio < 1 else f"  {'mean_density_ratio':22s} {ident.mean_density_ratio:.4g}")
    print("entry    printed        model          digits  half-units  sign")
    for e in ident.entries:
        print(f"{e['name']:6s} {e['printed']:>12.6g} {e['model']:>14.8g}   {e['digits']}/{e['printed_digits']}"
              f"     {e['half_units']:>8.3g}    {'ok' if e['sign_ok'] else 'OPPOSITE'}"
              f"{'' if e['fitted'] else '  (left out)'}")
    print(f"{ident.n_full} of {len(ident.entries)} entries reproduce all their printed digits (magnitudes)")
    o = ident.outlier
    if o is not None:
        print(f"outlier {o['entry']}: {o['half_units']:.3g} half-units of its last printed digit ({o['relative']:.2e} "
              "relative)" + (f"; the identity of A asks for {o['identity_value']:.7g}" if "identity_value" in o else ""))
    ch = ident.checks["A_identity"]
    print(f"A identity residual {ch['relative_residual']:.2e} (rounding bound {ch['rounding_bound']:.2e}); "
          f"fit RMS {best.rms:.2e}; sign mismatch: {', '.join(ident.sign_mismatch) or 'none'}")
    if args.json:
        data = {"params": best.params, "entries": ident.entries, "checks": ident.checks, "outlier": o,
                "linearization_point": best.at, "left_out": best.left_out, "full_digits": ident.n_full,
                "mean_density_ratio": ident.mean_density_ratio,
                "cavitator_reading": best.cavitator.name, "fin_reading": best.fins.name}
        atomic_write_text(args.json, json.dumps(jsonable(data), indent=2, allow_nan=False) + "\n")
    return 0


def _cmd_simulate(args) -> int:
    import dataclasses

    from supercav.io.config import load_config, load_schedule
    from supercav.io.report_simulate import write_simulation
    from supercav.jobs.simulate import run_simulation

    cfg = load_config(args.config)
    design, settings = cfg.design, cfg.simulation
    if args.schedule:
        design = dataclasses.replace(design, controller="schedule", schedule=str(args.schedule))
    if args.controller:
        if args.controller == "gain" and design.gain is None:
            raise ValueError("--controller gain needs [design] gain in the configuration")
        if args.controller == "schedule" and design.schedule is None:
            raise ValueError('--controller schedule needs a gain schedule file: --schedule FILE or [simulation] '
                             'schedule = "FILE" in the configuration')
        design = dataclasses.replace(design, controller=args.controller)
    if args.t_end is not None:
        settings = dataclasses.replace(settings, t_end=args.t_end)
    schedule = load_schedule(design.schedule) if design.controller == "schedule" else None
    t0 = time.perf_counter()
    _say(f"supercav simulate: trim, design ({design.controller}), {settings.t_end:g} s nonlinear run ...")
    import warnings

    from supercav.jobs.simulate import SimulationWarning

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SimulationWarning)  # printed below as one line each
        job = run_simulation(cfg.vehicle, cfg.op, design, settings, cfg.actuators, schedule=schedule,
                             check_step=getattr(args, "check_step", False))
    paths = write_simulation(job, args.out)
    lc = job.limit_cycle
    print(f"controller {job.controller.name}: closed-loop poles "
          f"{', '.join(f'{complex(z):.4g}' for z in job.controller.poles)}")
    print(f"run: {job.result.message}; step {job.step.dt:.3g} s ({job.step.reason}); "
          f"{len(job.result.events.get('switching', ()))} contact switchings")
    if job.check is not None:
        print("peak deflection: " + ", ".join(f"{k} {v:.4g} deg" for k, v in job.check.peak_deflection_deg.items())
              + ("; actuators ideal" if job.actuators is None else ""))
    if job.step_check is not None:
        print(f"step check at dt/2: {'same outcome' if job.step_check.same_outcome else 'OUTCOME CHANGES'}: "
              f"{job.step_check.message}")
    for w in job.warnings:
        _say(f"supercav: warning: {w}")
    if lc.cycle is not None:
        c = lc.cycle
        print(f"tail slap: period {c.period:.4g} s, w peak-to-peak {c.peak_to_peak['w']:.3g} m/s, planing "
              f"{100 * (c.planing_fraction or 0):.3g} % of the time, peak force {c.peak_planing_force or 0:.4g} N")
    else:
        print(f"no limit cycle: {lc.reason}")
    print(f"wrote {', '.join(str(v) for v in paths.values())} in {time.perf_counter() - t0:.1f} s")
    return 0


def build_parser() -> argparse.ArgumentParser:
    from supercav.control.design import CONTROLLERS

    p = argparse.ArgumentParser(prog="supercav", description="Dynamics and control of supercavitating vehicles.")
    sub = p.add_subparsers(dest="command", required=True)
    r = sub.add_parser("reproduce", help="reproduce Cao (2011) end to end on the built-in preset")
    r.add_argument("--out", default="supercav-out", help="output folder (default: supercav-out)")
    for flag, dest, unit in (("--deflection-limit-deg", "deflection_limit_deg", "deg"),
                             ("--rate-limit-deg", "rate_limit_deg", "deg/s"),
                             ("--actuator-lag", "time_constant_s", "s"),
                             ("--control-rate", "control_rate_hz", "Hz"),
                             ("--disturbance-w", "disturbance_w", "m/s")):
        r.add_argument(flag, dest=dest, type=float, help=f"hardware check of (37) [{unit}] (see docs/hardware.md)")
    r.set_defaults(func=_cmd_reproduce)
    a = sub.add_parser("analyze", help="trim, linearize, design and step a vehicle described in TOML")
    a.add_argument("config", help="TOML configuration (see examples/paper.toml)")
    a.add_argument("--out", default="supercav-out", help="output folder (default: supercav-out)")
    a.set_defaults(func=_cmd_analyze)
    s = sub.add_parser("simulate", help="nonlinear closed-loop run with actuators and tail-slap analysis")
    s.add_argument("config", help="TOML configuration (see examples/dk2003.toml)")
    s.add_argument("--controller", choices=CONTROLLERS,
                   help="override [simulation] controller")
    s.add_argument("--t-end", type=float, dest="t_end", help="simulated time [s]")
    s.add_argument("--schedule", default=None, metavar="FILE",
                   help="a gain schedule file of supercav schedule (sets --controller schedule)")
    s.add_argument("--check-step", action="store_true", dest="check_step",
                   help="rerun at half the integration step and compare the outcome")
    s.add_argument("--out", default="supercav-out", help="output folder (default: supercav-out)")
    s.set_defaults(func=_cmd_simulate)
    from supercav.io.cli_montecarlo import add_montecarlo_parser, add_schedule_parser

    add_montecarlo_parser(sub)
    add_schedule_parser(sub)
    i = sub.add_parser("identify", help="fit unprinted mass properties and fin area to printed A, B")
    i.add_argument("config", nargs="?", help="TOML with the known vehicle (default: the paper preset)")
    i.add_argument("--A", help="printed A as 'a11,a12;a21,a22' (default: the paper's (33))")
    i.add_argument("--B", help="printed B as 'b11,b12;b21,b22' (default: the paper's (34))")
    i.add_argument("--at", choices=("both", "trim", "zero"), default="both",
                   help="expansion point(s) to search: the level-flight trim, zero deflection and incidence, or both")
    i.add_argument("--leave-out", dest="leave_out", default="auto",
                   choices=("auto", "none", "A11", "A12", "A21", "A22", "B11", "B12", "B21", "B22"),
                   help="leave-one-out search (auto), every entry fitted (none), or this entry out of every fit")
    i.add_argument("--json", help="also write the identification to this JSON file")
    i.set_defaults(func=_cmd_identify)
    return p


def main(argv=None) -> int:
    """Entry point; returns the exit code (0 success, 2 bad input)."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except (ValueError, TypeError, OSError, np.linalg.LinAlgError) as exc:
        msg = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        print(f"supercav: error: {msg}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("supercav: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())

"""Command line: ``supercav reproduce | analyze | simulate | identify | montecarlo | schedule``.

Exit codes: 0 success; 2 bad input (a check of the input failed, a file cannot be read or written, a
usage error), on one line of stderr that names the parameter, its unit and range; 1 an internal error (an
exception that no check of the input raised: a bug), on one line that says so and names the exception,
with its traceback under ``--debug``; 130 a Ctrl-C, 143 a SIGTERM, on one line (:mod:`supercav.io.cli_exit`).  Warnings are one line each.

Every command writes into its own folder (``--out``; default ``supercav-out/<command>[-<config stem>]``,
:mod:`supercav.io.outputs`) and refuses a folder that holds another run's results unless ``--force``.
Long commands show their progress on stderr (:mod:`supercav._progress`).
"""

from __future__ import annotations

import argparse
import math
import sys
import time

import numpy as np

from supercav._progress import Progress
from supercav._validate import brief
from supercav.limits import MAX_T_END_S, T_END_REASON
from supercav.io.cli_exit import (EXIT_BAD_INPUT, EXIT_INTERNAL, EXIT_INTERRUPTED, EXIT_OK, EXIT_TERMINATED,
                                  MAX_ERROR_LINE, run_command, say as _say, sigterm_as_interrupt)
from supercav.io.files import check_config_readable
from supercav.io.outputs import DEFAULT_ROOT, OutputFolder, check_output_file, out_folder

__all__ = ["main", "build_parser", "normalize_argv", "EXIT_OK", "EXIT_INTERNAL", "EXIT_BAD_INPUT",
           "EXIT_INTERRUPTED", "EXIT_TERMINATED", "MAX_ERROR_LINE"]

#: Largest magnitude of an entry of a printed matrix (``identify --A/--B``) [1/s, m/s^2 per rad, ...].
MAX_PRINTED_ENTRY = 1e12


def _version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("supercav")
    except PackageNotFoundError:  # run from a source tree without an installation
        return "unknown (not installed)"


def check_flag(flag: str, value, lo: float, hi: float, unit: str, why: str, *, closed: bool = False):
    """``value`` if ``lo < value <= hi`` (``lo <= value`` when ``closed``); a one-line ValueError naming the flag."""
    if value is None:
        return None
    ok = isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value) and \
        (value >= lo if closed else value > lo) and value <= hi
    if not ok:
        raise ValueError(f"{flag} must be {'>=' if closed else '>'} {lo:g} and <= {hi:g} [{unit}] ({why}), "
                         f"got {brief(value)}")
    return value


def _progress(label: str, total=None, unit: str = "steps") -> Progress:
    return Progress(total, label=label, unit=unit)


# -- the commands ---------------------------------------------------------------------------------------------

_HARDWARE_FLAGS = (  # flag, dest, unit, low, high, closed, reason
    ("--deflection-limit-deg", "deflection_limit_deg", "deg", 0.0, 90.0, False,
     "a surface turned beyond 90 deg faces backwards"),
    ("--rate-limit-deg", "rate_limit_deg", "deg/s", 0.0, 6e6, False, "beyond any servo"),
    ("--actuator-lag", "time_constant_s", "s", 0.0, 10.0, True, "a first-order actuator lag; 0: ideal"),
    ("--control-rate", "control_rate_hz", "Hz", 0.0, 1e7, False, "a sampled controller up to 10 MHz"),
    ("--disturbance-w", "disturbance_w", "m/s", -100.0, 100.0, True, "a heave gust, well below the speed"),
)


def _cmd_reproduce(args) -> int:
    from supercav.io.report import write_reproduce
    from supercav.jobs.reproduce import run_reproduction

    hw = {}
    for flag, dest, unit, lo, hi, closed, why in _HARDWARE_FLAGS:
        v = getattr(args, dest)
        if v is not None:
            hw[dest] = check_flag(flag, v, lo, hi, unit, why, closed=closed)
    out = out_folder(args.out, "reproduce")
    t0 = time.perf_counter()
    with OutputFolder(out, "reproduce", None, hw, force=args.force) as folder, _progress("reproduce") as bar:
        bar.set_stage("identifying, trimming, linearizing, designing, hardware check")
        rep = run_reproduction(hw)
        bar.set_stage("writing the report and figures")
        paths = write_reproduce(rep, out)
        folder.finish(paths.values())
    ident = rep.identification
    ol = rep.paper_open_loop
    p = rep.recovered_poles[0]
    k37 = (f"reproduced to 4 decimals (candidate {rep.k37_index + 1} of {1 + len(rep.paper_placement.alternatives)})"
           if rep.k37_index is not None else "NOT reproduced")
    print(f"identified: m = {ident.best.params['mass_kg']:.5g} kg, I_y = "
          f"{ident.best.params['pitch_inertia_kg_m2']:.5g} kg m^2, x_c = {rep.preset.trim.model.x_c:.5g} m, "
          f"x_f = {rep.preset.trim.model.x_f:.5g} m, S_fin = {ident.best.params['fin_immersed_area_m2']:.5g} m^2")
    o = ident.outlier
    print(f"expanded at {ident.at}: {ident.n_full} of {len(ident.entries)} entries to all their printed digits "
          f"(A digits {ident.A_digits}, B digits {ident.B_digits}); "
          + (f"outlier {o['entry']} ({o['half_units']:.3g} half-units of its last digit); " if o else "no outlier; ")
          + f"sign mismatch: {', '.join(ident.sign_mismatch) or 'none'}")
    print(f"open loop: eig {', '.join(f'{z.real:.6g}' for z in ol.eigenvalues)} rad/s; |w|, |q| reach 1e30 at "
          f"{ol.t_reach['w']:.5f} s, {ol.t_reach['q']:.5f} s")
    print(f"poles {p.real:.3f} +- {abs(p.imag):.3f}i rad/s; K (37) {k37}")
    h = rep.hardware
    verdicts = ", ".join(f"{label}: {o['verdict']}" for label, o in h.outcomes().items())
    print(f"(37) on real hardware: needs > {h.zoh_rate_hz / 1e3:.3g} kHz control through a zero-order hold, "
          f"> {h.zoh_delay_rate_hz / 1e3:.3g} kHz with one sample of computation delay; {verdicts}")
    print(f"wrote {', '.join(str(v) for v in paths.values())} in {time.perf_counter() - t0:.1f} s")
    return 0


def _cmd_analyze(args) -> int:
    check_config_readable(args.config)
    out = out_folder(args.out, "analyze", args.config)
    OutputFolder(out, "analyze", args.config, force=args.force).check()

    from supercav.io.config import load_config
    from supercav.io.loading import configured_design
    from supercav.io.report import write_analysis
    from supercav.jobs.analyze import run_analysis

    with OutputFolder(out, "analyze", args.config, force=args.force) as folder:
        cfg = load_config(args.config)
        schedule = configured_design(cfg)[1]
        with _progress("analyze") as bar:
            bar.set_stage(f"trim, linearize, design ({cfg.design.controller}), steps")
            an = run_analysis(cfg, schedule=schedule)
            bar.set_stage("writing the report and figures")
            paths = write_analysis(an, out)
        folder.finish(paths.values())
    c = an.controller
    print(f"controller: {c.name}, {an.source}")
    print(f"trim: delta_c = {math.degrees(an.trim.u[0]):.4f} deg, delta_f = {math.degrees(an.trim.u[1]):.4f} deg")
    print(f"open-loop eigenvalues: {', '.join(f'{complex(z):.6g}' for z in an.open_loop.eigenvalues)} rad/s")
    print(f"K on ({', '.join(c.feedback_states)}) = {np.array2string(c.feedback_gain, precision=5)}"
          + (f"; kappa_2(X) = {an.placement.cond_X:.4g}" if an.placement is not None else ""))
    if an.steps is None:
        _say(f"note: {an.steps_note}")
    print(f"wrote {', '.join(str(v) for v in paths.values())}")
    return 0


def _parse_matrix(text: str, name: str):
    rows = [r.split(",") for r in text.split(";")]
    if len(rows) != 2 or any(len(r) != 2 for r in rows):
        raise ValueError(f"--{name} must be 2x2 as 'a11,a12;a21,a22', got {brief(text)}")
    from supercav.jobs.identify import PrintedMatrix

    m = PrintedMatrix([[s.strip() for s in r] for r in rows])
    if np.any(np.abs(m.values) > MAX_PRINTED_ENTRY):
        raise ValueError(f"--{name} entries must lie in [-{MAX_PRINTED_ENTRY:g}, {MAX_PRINTED_ENTRY:g}] (the entries "
                         f"of a vehicle's A [1/s, m/s] and B [m/s^2/rad, 1/s^2/rad]), got {brief(text)}")
    return m


def _cmd_identify(args) -> int:
    import json

    A = _parse_matrix(args.A, "A") if args.A else None
    B = _parse_matrix(args.B, "B") if args.B else None
    if args.json is not None:
        check_output_file(args.json, force=args.force, flag="--json", kind_key="cavitator_reading")
    if args.config:
        check_config_readable(args.config)

    from supercav.io.files import atomic_write_text
    from supercav.io.report import jsonable
    from supercav.jobs.identify import PAPER_A, PAPER_B, POINT_DESCRIPTIONS, run_identification
    from supercav.vehicle import preset

    A = PAPER_A if A is None else A
    B = PAPER_B if B is None else B
    if args.config:
        from supercav.io.config import load_config

        cfg = load_config(args.config)
        vehicle, op = cfg.vehicle, cfg.op
    else:
        vehicle, op = preset("paper")
    with _progress("identify") as bar:
        bar.set_stage("fitting every reading, expansion point and left-out entry")
        ident = run_identification(vehicle, op, A, B, at=args.at, leave_out=args.leave_out)
    best = ident.best
    if not ident.reproduces:
        worst, hu = ident.misses[0]
        print(f"warning: no reading reproduces the printed matrices: the closest fit misses {len(ident.misses)} of "
              f"its {int(best.fitted.sum())} fitted entries by more than one unit of the last printed digit "
              f"(largest: {worst}, {hu:.3g} half-units)", file=sys.stderr)
    print(f"{'best' if ident.reproduces else 'closest'} self-consistent reading: cavitator "
          f"'{best.cavitator.name}', fins '{best.fins.name}'")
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
        print(f"{'left out as asked' if o['asked'] else 'outlier'} {o['entry']}: {o['half_units']:.3g} half-units of its last printed digit ({o['relative']:.2e} "
              "relative)" + (f"; the identity of A asks for {o['identity_value']:.7g}" if "identity_value" in o else ""))
    ch = ident.checks["A_identity"]
    print(f"A identity residual {ch['relative_residual']:.2e} (rounding bound {ch['rounding_bound']:.2e}); "
          f"fit RMS {best.rms:.2e}; sign mismatch: {', '.join(ident.sign_mismatch) or 'none'}")
    if args.json is not None:
        data = {"params": best.params, "entries": ident.entries, "checks": ident.checks, "outlier": o,
                "reproduces": ident.reproduces, "misses": [{"entry": k, "half_units": h} for k, h in ident.misses],
                "linearization_point": best.at, "left_out": best.left_out, "full_digits": ident.n_full,
                "mean_density_ratio": ident.mean_density_ratio,
                "cavitator_reading": best.cavitator.name, "fin_reading": best.fins.name}
        atomic_write_text(args.json, json.dumps(jsonable(data), indent=2, allow_nan=False) + "\n")
        print(f"wrote {args.json}")
    return 0


def _cmd_simulate(args) -> int:
    import dataclasses
    import warnings

    check_flag("--t-end", args.t_end, 0.0, MAX_T_END_S, "s", T_END_REASON)
    check_config_readable(args.config)
    out = out_folder(args.out, "simulate", args.config)
    options = {"controller": args.controller, "t_end": args.t_end, "schedule": args.schedule,
               "check_step": args.check_step}
    OutputFolder(out, "simulate", args.config, options, force=args.force).check()

    from supercav.io.config import load_config
    from supercav.io.loading import configured_design
    from supercav.io.report_simulate import write_simulation
    from supercav.runs.check import divergence, run_outcome
    from supercav.jobs.simulate import SimulationWarning, run_simulation
    with OutputFolder(out, "simulate", args.config, options, force=args.force) as folder:
        cfg = load_config(args.config)
        design, schedule = configured_design(cfg, args.controller, args.schedule)
        settings = cfg.simulation
        if args.t_end is not None:
            settings = dataclasses.replace(settings, t_end=args.t_end)
        t0 = time.perf_counter()
        with _progress("simulate") as bar:
            bar.set_stage(f"trim, design ({design.controller}), {settings.t_end:g} s nonlinear run"
                          + (" and its check at dt/2" if args.check_step else ""))
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", SimulationWarning)  # printed below as one line each
                job = run_simulation(cfg.vehicle, cfg.op, design, settings, cfg.actuators, schedule=schedule,
                                     check_step=args.check_step)
            bar.set_stage("writing the report and figures")
            paths = write_simulation(job, out)
        folder.finish(paths.values())
    lc = job.limit_cycle
    print(f"controller {job.controller.name}: closed-loop poles "
          f"{', '.join(f'{complex(z):.4g}' for z in job.controller.poles)}")
    left = None if job.check is None else job.check.left_model_t
    what = run_outcome(job.result.stopped, left)
    run_text = (f"left its model at t = {left:.4g} s (not physical after that: see the warning)"
                if what == "left its model" else job.result.message)
    if what == "diverged":  # dated where a state passed its bound, as in the report and the figures
        div = divergence(job.result, job.trim.model.bounds())
        run_text = (f"diverged at t = {div[0]:.5g} s" + (f" (|{div[1]}| passed its bound {div[2]:.4g})" if div[1]
                                                         else f" ({job.result.message})")
                    + f"; stopped at t = {float(job.result.t_stop):.5g} s")
    print(f"run: {run_text}; step {job.step.dt:.3g} s ({job.step.reason}); "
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
        print(f"limit cycle: envelope period {c.period:.4g} s, w peak-to-peak {c.peak_to_peak['w']:.3g} m/s, planing "
              f"{100 * (c.planing_fraction or 0):.3g} % of the time, peak force {c.peak_planing_force or 0:.4g} N")
        sl = c.slaps
        if sl is not None:
            rng = (f"{sl.slaps_range[0]}" if sl.slaps_range[0] == sl.slaps_range[1]
                   else f"{sl.slaps_range[0]}-{sl.slaps_range[1]}")
            print(f"tail slap: {rng} slaps per wall episode ({sl.n_episodes} episodes)"
                  + (f" at {sl.slap_frequency:.3g} Hz" if sl.slap_frequency else "")
                  + f", contacts {1e3 * sl.contact_duration[0]:.3g}-{1e3 * sl.contact_duration[2]:.3g} ms")
    else:
        print(f"no limit cycle: {lc.reason}")
    if job.variant is not None and job.variant.closed_loop is not None:
        print(f"under cavitator = {job.variant.other}: the same gain's linear closed loop is "
              f"{'stable' if job.variant.stable else 'unstable'} (report: Reconstruction choice)")
    print(f"wrote {', '.join(str(v) for v in paths.values())} in {time.perf_counter() - t0:.1f} s")
    return 0


# -- the parser -----------------------------------------------------------------------------------------------

class _Parser(argparse.ArgumentParser):
    """A parser whose usage errors are one line (exit code 2)."""

    def error(self, message):
        self.exit(EXIT_BAD_INPUT, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def _out_help(command: str, config: bool) -> str:
    where = f"{DEFAULT_ROOT}/{command}" + ("-<config stem>" if config else "")
    return (f"output folder (default: {where}); a folder holding another run's results is refused "
            "unless --force")


def _add_common(p, command: str, config: bool = True) -> None:
    p.add_argument("--out", default=None, metavar="DIR", help=_out_help(command, config))
    p.add_argument("--force", action="store_true", help="replace the results of another run in --out")


_FORMATTER = argparse.RawDescriptionHelpFormatter


def build_parser() -> argparse.ArgumentParser:
    from supercav.control.names import CONTROLLERS
    from supercav.io.cli_montecarlo import add_montecarlo_parser
    from supercav.io.cli_schedule import add_schedule_parser

    p = _Parser(prog="supercav", allow_abbrev=False, formatter_class=_FORMATTER,
                description="Dynamics and control of supercavitating vehicles.",
                epilog=f"Each command writes into its own folder under {DEFAULT_ROOT}/ unless --out is given.\n"
                       "Exit codes: 0 success, 2 bad input (one line on stderr), 1 internal error (--debug shows "
                       "its traceback), 130 interrupted.")
    p.add_argument("--version", action="version", version=f"supercav {_version()}")
    p.add_argument("--debug", action="store_true", help="show the traceback of an error (any position)")
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")
    kw = {"allow_abbrev": False, "formatter_class": _FORMATTER}
    r = sub.add_parser("reproduce", help="reproduce Cao (2011) end to end on the built-in preset", **kw,
                       description="Reproduce Cao (2011) end to end on the built-in paper preset: identify the "
                                   "unprinted parameters, trim, linearize, recover the poles of (37), Figs. 1-2, "
                                   "and run (37) on the nonlinear model with real actuators.",
                       epilog=f"writes into --out (default {DEFAULT_ROOT}/reproduce): report.md, results.json, "
                              "fig1_open_loop.png, fig2_closed_loop.png")
    _add_common(r, "reproduce", config=False)
    for flag, dest, unit, lo, hi, closed, _ in _HARDWARE_FLAGS:
        r.add_argument(flag, dest=dest, type=float, metavar="X",
                       help=f"hardware check of (37) [{unit}], {'>=' if closed else '>'} {lo:g} and <= {hi:g} "
                            "(see docs/hardware.md)")
    r.set_defaults(func=_cmd_reproduce)
    a = sub.add_parser("analyze", help="trim, linearize, design and step a vehicle described in TOML", **kw,
                       description="Trim a vehicle described in TOML, linearize it (analytic and numeric), place "
                                   "the poles of [design] robustly on (w, q) and compute the open- and "
                                   "closed-loop steps.",
                       epilog=f"writes into --out (default {DEFAULT_ROOT}/analyze-<config stem>): report.md, "
                              "results.json, fig1_open_loop.png, fig2_closed_loop.png")
    a.add_argument("config", metavar="CONFIG.toml", help="TOML configuration (see examples/paper.toml)")
    _add_common(a, "analyze")
    a.set_defaults(func=_cmd_analyze)
    s = sub.add_parser("simulate", help="nonlinear closed-loop run with actuators and tail-slap analysis", **kw,
                       description="Run the nonlinear closed loop of a vehicle described in TOML (actuators, "
                                   "sampling, noise, planing) from its [simulation] initial offsets, and analyse "
                                   "the tail slap (limit cycle).",
                       epilog=f"writes into --out (default {DEFAULT_ROOT}/simulate-<config stem>): report.md, "
                              "results.json, time_histories.png, side_view.png")
    s.add_argument("config", metavar="CONFIG.toml", help="TOML configuration (see examples/dk2003.toml)")
    s.add_argument("--controller", choices=CONTROLLERS, help="override [simulation] controller")
    s.add_argument("--t-end", type=float, dest="t_end", metavar="S",
                   help=f"simulated time [s], > 0 and <= {MAX_T_END_S:g}")
    s.add_argument("--schedule", default=None, metavar="FILE",
                   help="a gain schedule file of supercav schedule (sets --controller schedule)")
    s.add_argument("--check-step", action="store_true", dest="check_step",
                   help="rerun at half the integration step and compare the outcome")
    _add_common(s, "simulate")
    s.set_defaults(func=_cmd_simulate)
    add_montecarlo_parser(sub, **kw)
    add_schedule_parser(sub, **kw)
    i = sub.add_parser("identify", help="fit unprinted mass properties and fin area to printed A, B", **kw,
                       description="Fit the mass, pitch inertia, CG station and immersed fin area of a vehicle "
                                   "of the paper's force models to printed 2x2 matrices A, B on (w, q), under "
                                   "every reading of the paper's equations, expanded at the level-flight trim or "
                                   "at zero deflection and incidence, with every entry fitted or one left out; "
                                   "prints the per-entry agreement of the best reading and its outlier.",
                       epilog="prints the fit; writes only the --json FILE when given (an existing file that is "
                              "not an identify output is refused unless --force).\n"
                              "example: supercav identify --A '-20.0072,145.866;248.057,-271.07' "
                              "--B '1240.45,-638.177;15379.5,-775.382' --at both --leave-out auto")
    i.add_argument("config", nargs="?", metavar="CONFIG.toml",
                   help="TOML with the known vehicle (default: the paper preset)")
    i.add_argument("--A", metavar="'a11,a12;a21,a22'", help="printed A (default: the paper's (33))")
    i.add_argument("--B", metavar="'b11,b12;b21,b22'", help="printed B (default: the paper's (34))")
    i.add_argument("--at", choices=("both", "trim", "zero"), default="both",
                   help="expansion point(s) to search: the level-flight trim, zero deflection and incidence, or both")
    i.add_argument("--leave-out", dest="leave_out", default="auto",
                   choices=("auto", "none", "A11", "A12", "A21", "A22", "B11", "B12", "B21", "B22"),
                   help="leave-one-out search (auto), every entry fitted (none), or this entry out of every fit")
    i.add_argument("--json", metavar="FILE", help="also write the identification to this JSON file")
    i.add_argument("--force", action="store_true", help="replace an existing --json file of another kind")
    i.set_defaults(func=_cmd_identify)
    return p


def _walk(parser):
    yield parser
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for sp in action.choices.values():
                yield from _walk(sp)


def normalize_argv(argv, parser) -> list:
    """``argv`` with every value of a flag taken as a value, even when it starts with ``-``.

    argparse reads ``--A '-20.0072,145.866;...'`` as two flags; here a flag that takes a value and is
    followed by a word that starts with ``-`` and is no flag becomes ``--A=-20.0072,...`` (the matrices of
    ``identify``, the ranges of ``schedule``, negative numbers of any flag).  ``--debug`` is moved to the
    front (it is accepted anywhere).
    """
    flags, valued = set(), set()
    for sp in _walk(parser):
        for action in sp._actions:
            flags.update(action.option_strings)
            if action.option_strings and action.nargs != 0:
                valued.update(action.option_strings)
    argv = list(argv)
    head = argv.index("--") if "--" in argv else len(argv)
    debug = [a for a in argv[:head] if a == "--debug"]
    rest = [a for a in argv[:head] if a != "--debug"] + argv[head:]
    out, i = [], 0
    while i < len(rest):
        a = rest[i]
        if a == "--":
            out += rest[i:]
            break
        nxt = rest[i + 1] if i + 1 < len(rest) else None
        if a in valued and nxt is not None and nxt.startswith("-") and nxt not in flags and nxt != "--" \
                and nxt.split("=")[0] not in flags:
            out.append(f"{a}={nxt}")
            i += 2
            continue
        out.append(a)
        i += 1
    return debug + out


def main(argv=None) -> int:
    """Entry point; returns the exit code (0 success, 2 bad input, 1 internal error, 130 interrupted, 143
    terminated by SIGTERM)."""
    parser = build_parser()
    argv = normalize_argv(sys.argv[1:] if argv is None else argv, parser)
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # --help, --version, a usage error (already printed on one line)
        return int(exc.code or 0) if not isinstance(exc.code, str) else EXIT_BAD_INPUT
    with sigterm_as_interrupt():
        return run_command(args.func, args, args.debug)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())

"""``supercav montecarlo``: the subcommand, for :mod:`supercav.io.cli` to add with
:func:`add_montecarlo_parser`.

``supercav montecarlo CONFIG.toml --n N --seed S [--controller FILE|place|lqr]
[--nonlinear] [--workers W] [--scheduler ADDRESS] [--out DIR] [--resume] [--force]``

Bad input raises ``ValueError`` (the main CLI prints it on one line, exit code 2);
a Ctrl-C returns 130 after keeping the finished chunks.  The output folder is locked while the run
writes (a second writer is refused), and a folder holding a Monte Carlo run is refused without
``--resume`` (complete it) or ``--force`` (replace it).
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

from supercav._atomic import output_set
from supercav._progress import Progress
from supercav._validate import brief
from supercav.limits import MAX_CHUNK_SIZE, MAX_SAMPLES, MAX_SPEED_M_S, MAX_T_END_S, MAX_WORKERS, SPEED_REASON
from supercav.io.files import check_config_readable
from supercav.io.outputs import DEFAULT_ROOT, OutputFolder, out_folder

import numpy as np

__all__ = ["add_montecarlo_parser", "cmd_montecarlo", "add_schedule_parser", "cmd_schedule", "load_problem",
           "parse_range", "parse_ramp"]


def _say(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


#: Most points of a grid of ``schedule`` (a design at each).
MAX_GRID_POINTS = 1000
#: Upper bounds of the grids of ``schedule``: (bound, unit, reason).
_GRID_BOUNDS = {"speed": (MAX_SPEED_M_S, "m/s", SPEED_REASON),
                "sigma": (1.0, "-", "a supercavity needs a small cavitation number")}


def parse_range(text: str, name: str) -> np.ndarray:
    """``"A:B:N"`` -> ``linspace(A, B, N)`` (``"A"`` alone: one point)."""
    parts = str(text).split(":")
    try:
        if len(parts) == 1:
            vals = np.array([float(parts[0])])
        elif len(parts) == 3:
            num = int(parts[2])
            if num < 1:
                raise ValueError
            if num == 1 and float(parts[0]) != float(parts[1]):  # linspace(A, B, 1) is [A]: B would be dropped
                raise ValueError(f"--{name} A:B:1 is the one point A, and B = {brief(parts[1])} would be dropped: "
                                 f"give A alone or N >= 2 points, got {brief(text)}")
            if num > MAX_GRID_POINTS:  # before the grid is built: N = 1e14 is refused, not allocated
                raise ValueError(f"--{name} must have at most {MAX_GRID_POINTS} points (a design at each), got "
                                 f"N = {brief(num)} in {brief(text)}")
            vals = np.linspace(float(parts[0]), float(parts[1]), num)
        else:
            raise ValueError
    except ValueError as exc:
        if str(exc).startswith("--"):
            raise
        raise ValueError(f"--{name} must be A:B:N (N >= 1 points from A to B) or one value, "
                         f"got {brief(text)}") from None
    hi, unit, why = _GRID_BOUNDS[name]
    if not np.all(np.isfinite(vals)) or np.any(vals <= 0) or np.any(vals > hi):
        raise ValueError(f"--{name} values must be > 0 and <= {hi:g} [{unit}] ({why}), got {brief(text)}")
    if np.any(np.diff(vals) <= 0):
        raise ValueError(f"--{name} must increase (A < B), got {brief(text)}")
    return vals


def parse_ramp(text: str) -> tuple[float, float, float]:
    """``"A:B:T"`` -> ``(A, B, T)``: speed from A to B [m/s] over T [s] (all > 0, A != B)."""
    parts = str(text).split(":")
    try:
        if len(parts) != 3:
            raise ValueError
        a, b, t = (float(v) for v in parts)
    except ValueError:
        raise ValueError(f"--ramp must be A:B:T (speed from A to B m/s over T s), got {brief(text)}") from None
    if not all(np.isfinite([a, b, t])) or min(a, b, t) <= 0 or a == b or max(a, b) > MAX_SPEED_M_S or \
            t > MAX_T_END_S:
        raise ValueError(f"--ramp needs speeds 0 < A, B <= {MAX_SPEED_M_S:g} [m/s] (below the speed of sound in "
                         f"water), A != B, and a duration 0 < T <= {MAX_T_END_S:g} [s], got {brief(text)}")
    return a, b, t


def load_problem(path, controller: str | None = None, nonlinear: bool = False):
    """``(config, problem)`` of a configuration file with an ``[uncertainty]`` section.

    ``controller``: ``"place"``, ``"lqr"``, the path of a gain or gain schedule file, or None (the
    configuration's design).
    """
    from supercav.io.config import load_config, load_controller_data, load_schedule
    from supercav.jobs.montecarlo import nominal_controller, problem_from_config

    cfg = load_config(path)
    schedule = load_schedule(cfg.design.schedule) if cfg.design.controller == "schedule" else None
    if controller is not None and controller not in ("place", "lqr") and not Path(controller).exists() \
            and Path(controller).suffix.lower() not in (".toml", ".json"):
        raise ValueError(f"--controller must be 'place', 'lqr' or a controller file (.toml or .json), got "
                         f"{brief(controller)}: no such design and no such file")
    if controller is not None and controller not in ("place", "lqr"):
        ctrl = nominal_controller(cfg, file_data=load_controller_data(controller), source=str(controller))
    else:
        ctrl = nominal_controller(cfg, controller, schedule=schedule)
    return cfg, problem_from_config(cfg, ctrl, nonlinear=nonlinear)


_CONTROLLER_FILE = ("'place', 'lqr', or a controller file (TOML, or JSON by its .json suffix): a gain file holding "
                    "feedback_states = [state names] and gain = [[...], [...]] (rows delta_c, delta_f; one column per "
                    "feedback state) [rad per state unit], u = u_trim - gain (x_fb - x_fb,trim); or a gain schedule "
                    "file written by supercav schedule (default: the configuration's controller)")


def _whole(text: str) -> int:
    """An argparse type: a whole number written as an integer or in e-notation (``1000``, ``1e3``)."""
    try:
        return int(text)
    except ValueError:
        pass
    try:
        v = float(text)
    except ValueError:
        v = math.nan
    if not math.isfinite(v) or v != int(v):
        raise argparse.ArgumentTypeError(f"must be a whole number (1000 or 1e3), got {brief(text)}")
    return int(v)


def add_montecarlo_parser(subparsers, **kw):
    """Add the ``montecarlo`` subcommand to an ``argparse`` subparsers object; returns its parser."""
    p = subparsers.add_parser("montecarlo", help="Monte Carlo robustness of a fixed controller under uncertainty",
                              description="Sample the [uncertainty] of CONFIG.toml, trim, linearize and judge the "
                                          "nominal controller on every sample (and, with --nonlinear, run each "
                                          "closed loop on the nonlinear model).",
                              epilog=f"writes into --out (default {DEFAULT_ROOT}/montecarlo-<config stem>): "
                                     "samples.parquet (or samples.csv without pyarrow), summary.json, "
                                     "mc_poles.png, mc_histograms.png, mc_stability.png, and chunks/ (the chunk "
                                     "files and manifest.json of --resume). The folder is locked while the run "
                                     "writes.", **kw)
    p.add_argument("config", metavar="CONFIG.toml", help="vehicle configuration with an [uncertainty] section")
    p.add_argument("--n", type=_whole, required=True, help="number of samples, 1 to 1e12 (1000 or 1e3)")
    p.add_argument("--seed", type=int, required=True, help="seed, >= 0 (each sample's stream: seed and index)")
    p.add_argument("--controller", default=None, metavar="FILE|place|lqr", help=_CONTROLLER_FILE)
    p.add_argument("--nonlinear", action="store_true", help="also a nonlinear closed-loop run per sample")
    p.add_argument("--workers", type=int, default=1, help="> 1: a Dask LocalCluster of W processes (at most 1024)")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS", help="address of a running Dask scheduler")
    p.add_argument("--out", default=None, metavar="DIR",
                   help=f"output folder (default: {DEFAULT_ROOT}/montecarlo-<config stem>)")
    p.add_argument("--resume", action="store_true",
                   help="complete the missing chunks of an interrupted run (one started with --force completes and "
                        "then replaces the run it was started beside)")
    p.add_argument("--force", action="store_true",
                   help="replace the run (or other results) found in --out; not with --resume")
    p.add_argument("--chunk-size", type=_whole, default=None, dest="chunk_size",
                   help="samples per chunk, 1 to 1e7 (default: [montecarlo] chunk_size or 1000)")
    p.add_argument("--no-figures", action="store_true", dest="no_figures", help="skip the figures")
    p.set_defaults(func=cmd_montecarlo)
    return p


def _previous_run(out: Path):
    """A description of the Monte Carlo run found in ``out`` (its manifest or chunk files), or None."""
    import json

    chunks = out / "chunks"
    if not chunks.is_dir():
        return None
    try:
        m = json.loads((chunks / "manifest.json").read_text(encoding="utf-8"))
        return f"seed {m['seed']}, {m['n']} samples"
    except (OSError, ValueError, KeyError, TypeError):
        return "its chunk files" if any(chunks.glob("chunk-*.npz")) else None


def cmd_montecarlo(args) -> int:
    """Run the subcommand; returns the exit code."""
    # --n above MAX_SAMPLES: refused by the runner, with the estimate of the run (it needs the problem's columns)
    for flag, v, hi in (("--n", args.n, MAX_SAMPLES), ("--workers", args.workers, MAX_WORKERS),
                        ("--chunk-size", args.chunk_size, MAX_CHUNK_SIZE)):
        if v is not None and not 1 <= v <= (math.inf if flag == "--n" else hi):
            raise ValueError(f"{flag} must be an integer in [1, {hi:.0e}], got {brief(v)}" if hi > 1e6 else
                             f"{flag} must be an integer in [1, {hi}], got {brief(v)}")
    if args.seed is None or args.seed < 0:
        raise ValueError(f"--seed must be an integer >= 0, got {brief(args.seed)}")
    check_config_readable(args.config)  # before the model is imported (a second of start-up)
    force = getattr(args, "force", False)
    if force and args.resume:
        raise ValueError("--resume and --force contradict each other: --resume completes the run in --out, "
                         "--force replaces it; give one")
    out = out_folder(getattr(args, "out", None), "montecarlo", args.config)
    options = {"n": args.n, "seed": args.seed, "controller": args.controller, "nonlinear": args.nonlinear}
    # A run started with --force beside another run's results writes its chunks to a staging folder and replaces
    # the other run only when it has finished: resuming it completes what --force began (the runner checks that
    # the staged chunks are this run's), so the other run's results do not block --resume.
    from supercav.montecarlo.chunks import STAGING

    staged = args.resume and (out / STAGING).is_dir() and not (out / STAGING).is_symlink()
    # the chunks of an interrupted run are judged below (--resume completes them), not as another run's files
    folder = OutputFolder(out, "montecarlo", args.config, options, force=force or staged,
                          allow=("chunks", "manifest.json"))
    folder.check()
    prev = None if force or args.resume else _previous_run(out)
    if prev is not None:
        raise ValueError(f"--out {str(out)!r} holds a Monte Carlo run ({prev}); use --resume to complete it, "
                         "--force to replace it, or another --out")
    from supercav.io.tables import write_outputs
    from supercav.montecarlo.runner import run_montecarlo

    with folder:
        return _montecarlo(args, out, folder, write_outputs, run_montecarlo)


def _montecarlo(args, out, folder, write_outputs, run_montecarlo) -> int:
    from supercav.montecarlo.runner import RunInterrupted, promote
    from supercav.uncertainty import is_actuator_path

    t0 = time.perf_counter()
    cfg, problem = load_problem(args.config, controller=args.controller, nonlinear=args.nonlinear)
    if cfg.vehicle.components.cavity_memory:
        _say("note: the Monte Carlo uses the instantaneous cavity (cavity_memory is dropped: the linear analysis has "
             "no delay and the batched nonlinear runs model none)")
    ctrl = problem.controller
    _say(f"supercav montecarlo: {args.n} samples, seed {args.seed}, controller {ctrl.name} ({ctrl.note}), "
         f"uncertain: {', '.join(problem.uncertainty.paths)}")

    act = [p for p in problem.uncertainty.paths if is_actuator_path(p)]
    if act and problem.nonlinear is None:
        _say(f"note: {', '.join(act)} act on the --nonlinear runs only (the linear analysis does not depend on "
             "the actuators); their drawn values are in the table")
    try:
        with Progress(args.n, label="montecarlo", unit="samples") as bar:
            # commit=False: a previous run's chunks in --out are replaced only once this run's outputs are written
            res = run_montecarlo(problem, args.n, args.seed, out=out, resume=args.resume, workers=args.workers,
                                 scheduler=args.scheduler, chunk_size=args.chunk_size, keep_columns=False,
                                 progress=bar, commit=False)
    except RunInterrupted as exc:
        staged = exc.folder != out / "chunks"
        _say(f"supercav: interrupted: {exc.kept} finished chunk(s) kept in {exc.folder}"
             + (f" (the previous run in {out} is untouched)" if staged else "")
             + "; rerun the same command with --resume to complete")
        return 130
    except KeyboardInterrupt:  # before or after the chunks (starting or closing a cluster)
        _say(f"supercav: interrupted: the finished chunks are kept in {out}; rerun the same command with --resume "
             "to complete")
        return 130
    # the output phase of a large run takes a while after the bar's 100 %: say what it does
    _say(f"supercav montecarlo: writing the sample table and summary.json"
         + ("" if args.no_figures else " and the figures"))
    with output_set():  # the table, summary.json and the figures: all or none
        paths = write_outputs(res, problem, out)
        figs = {}
        if not args.no_figures:
            from supercav.io.plotting_montecarlo import write_figures

            figs = write_figures(res.columns, problem, out)
    promote(res.folder)  # this run succeeded: its chunks replace the previous run's (if it wrote beside them)
    s = paths["summary_data"]
    folder.finish([paths["table"], paths["summary"], *figs.values(), out / "chunks"])
    st = s["stability"]
    ci = st["ci95_given_valid"]
    print(f"valid {s['valid']} of {s['n_samples']}; P(stable | valid) = "
          + (f"{st['probability_given_valid']:.4f} (95 % CI {ci[0]:.4f}-{ci[1]:.4f})" if ci else "n/a")
          + f"; P(stable) over all samples = {st['probability_all']:.4f}")
    if problem.nonlinear is not None:
        nl = s["nonlinear"]
        print(f"nonlinear {problem.nonlinear.t_end:g} s runs, RK4 on {problem.nonlinear.grid}: "
              f"{nl['diverged']} of {nl['runs']} diverged; planing contact in {nl['with_contact']} runs")
    for reason, count in list(s["invalid"]["by_reason"].items())[:5]:
        print(f"  invalid x{count}: {reason}")
    print(f"computed {res.computed} chunk(s), reused {res.reused}, in {res.elapsed_s:.2f} s; wrote "
          f"{', '.join(str(p) for p in [paths['table'], paths['summary'], *figs.values()])} "
          f"({time.perf_counter() - t0:.1f} s in all)")
    return 0


def add_schedule_parser(subparsers, **kw):
    """Add the ``schedule`` subcommand to an ``argparse`` subparsers object; returns its parser."""
    p = subparsers.add_parser("schedule", help="gain schedule over speed and cavitation number",
                              description="Design at every point of a speed x sigma grid, interpolate the gains "
                                          "and check them off the grid (and, with --ramp, on the nonlinear model "
                                          "along a speed ramp).",
                              epilog=f"writes into --out (default {DEFAULT_ROOT}/schedule-<config stem>): "
                                     "schedule.toml (the gain schedule, for simulate --schedule and montecarlo "
                                     "--controller), schedule_gains.png, schedule_ramp.png (with --ramp), results.json and report.md", **kw)
    p.add_argument("config", metavar="CONFIG.toml", help="vehicle configuration ([uncertainty] is ignored)")
    p.add_argument("--speed", required=True, metavar="A:B:N", help=f"speed grid [m/s], 0 < A < B <= {MAX_SPEED_M_S:g}, N <= {MAX_GRID_POINTS}")
    p.add_argument("--sigma", required=True, metavar="A:B:N", help="cavitation-number grid [-], 0 < A < B <= 1")
    p.add_argument("--controller", default=None, choices=("place", "lqr"),
                   help="design at each point (default: the configuration's [design]: its poles placed, or "
                        "its LQR)")
    p.add_argument("--ramp", default=None, metavar="A:B:T",
                   help="also check the schedule on the nonlinear model while the speed goes from A to B m/s "
                        "over T s (at the configuration's sigma, from its [simulation] initial offsets)")
    p.add_argument("--ramp-segments", type=int, default=None, dest="ramp_segments", metavar="N",
                   help="constant-speed pieces of the ramp, 1 to 100000 (default: speed steps of at most 0.25 %%)")
    p.add_argument("--out", default=None, metavar="DIR",
                   help=f"output folder (default: {DEFAULT_ROOT}/schedule-<config stem>); a folder holding another "
                        "run's results is refused unless --force")
    p.add_argument("--force", action="store_true", help="replace the results of another run in --out")
    p.set_defaults(func=cmd_schedule)
    return p


def cmd_schedule(args) -> int:
    """Run ``supercav schedule``; returns the exit code."""
    speeds = parse_range(args.speed, "speed")
    sigmas = parse_range(args.sigma, "sigma")
    ramp = parse_ramp(args.ramp) if getattr(args, "ramp", None) else None
    nseg = getattr(args, "ramp_segments", None)
    if nseg is not None and not 1 <= nseg <= 100_000:
        raise ValueError(f"--ramp-segments must be >= 1 and <= 100000 (constant-speed pieces, each trimmed and "
                         f"designed), got {brief(nseg)}")
    check_config_readable(args.config)  # before the model is imported (a second of start-up)
    from supercav.io.config import load_config
    from supercav.io.report_schedule import write_schedule
    from supercav.jobs.schedule import run_schedule

    out = out_folder(getattr(args, "out", None), "schedule", args.config)
    options = {"speed": args.speed, "sigma": args.sigma, "controller": args.controller, "ramp": ramp,
               "ramp_segments": nseg}
    with OutputFolder(out, "schedule", args.config, options, force=getattr(args, "force", False)) as folder:
        cfg = load_config(args.config)
        with Progress(1, label="schedule", unit="stages") as bar:
            bar.set_stage(f"designs on {len(speeds)} x {len(sigmas)} points"
                          + (", the ramp with the scheduled and the fixed gain" if ramp is not None else ""))
            job = run_schedule(cfg, speeds, sigmas, args.controller, ramp=ramp, segments=nseg)
            bar.update(1)
        for w in job.warnings:
            _say(f"warning: {w}")
        paths = write_schedule(job, out, source=str(args.config))
        folder.finish(paths.values())
    res = job.result
    c = res.checks
    print(f"design: {job.design.note}")
    if c["points"]:
        print(f"{len(speeds)} x {len(sigmas)} designs ({res.controller}); off-grid check at {c['points']} cell "
              f"midpoints: {'all stable' if c['all_stable'] else 'NOT all stable'}, largest Re(pole) "
              f"{max(c['abscissa']):.4g} rad/s")
    if ramp is not None:
        for label, r in (("scheduled gain", job.ramp.data), ("fixed gain", job.ramp_fixed.data)):
            print(f"ramp {ramp[0]:g} -> {ramp[1]:g} m/s over {ramp[2]:g} s ({r['segments']} pieces), {label}: "
                  f"{r['verdict']}; peak |dw| {r['peak_dev_w_m_s']:.4g} m/s, peak |dq| {r['peak_dev_q_rad_s']:.4g} "
                  f"rad/s, final dw {r['final_dev_w_m_s']:.3g} m/s")
            print(f"  frozen-time poles: {r['frozen']['message']}")
    print(f"wrote {', '.join(str(v) for v in paths.values())}")
    return 0

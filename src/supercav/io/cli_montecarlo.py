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
from supercav.limits import MAX_CHUNK_SIZE, MAX_SAMPLES, MAX_WORKERS
from supercav.io.files import check_config_readable
from supercav.io.outputs import DEFAULT_ROOT, OutputFolder, out_folder


__all__ = ["add_montecarlo_parser", "cmd_montecarlo"]


def _say(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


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
    from supercav.io.loading import load_problem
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
    _say("supercav montecarlo: writing the sample table and summary.json"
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

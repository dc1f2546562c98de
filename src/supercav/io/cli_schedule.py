"""``supercav schedule``: the subcommand, for :mod:`supercav.io.cli` to add with :func:`add_schedule_parser`.

``supercav schedule CONFIG.toml --speed A:B:N --sigma A:B:N [--controller place|lqr] [--ramp A:B:T]
[--ramp-segments N] [--out DIR] [--force]``: the grid and ramp arguments are read and checked here
(:func:`parse_range`, :func:`parse_ramp`) before the model is imported; the job is
:func:`supercav.jobs.schedule.run_schedule`.
"""

from __future__ import annotations

import sys

import numpy as np

from supercav._progress import Progress
from supercav._validate import brief
from supercav.limits import MAX_SPEED_M_S, MAX_T_END_S, SPEED_REASON
from supercav.io.files import check_config_readable
from supercav.io.outputs import DEFAULT_ROOT, OutputFolder, out_folder

__all__ = ["add_schedule_parser", "cmd_schedule", "parse_range", "parse_ramp", "MAX_GRID_POINTS"]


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

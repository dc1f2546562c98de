"""Start-up cost of the command line: ``supercav --version`` and refused bad inputs, against the interpreter.

Usage::

    python benchmarks/startup_bench.py                     # the installed package
    python benchmarks/startup_bench.py --src OTHER/src     # another tree (PYTHONPATH), e.g. a checkout of an
                                                           # earlier commit, for a before/after table

Each command runs ``--repeat`` times (default 7) in a fresh process; the table gives the median wall time and the
median CPU time (user + system of the child) and their ratio to the bare interpreter (``python -c pass``) and to
``python -c "import numpy"`` measured in the same run.  Targets: ``--version`` under 0.3 s, a refused bad input
under 0.6 s (wall, on an idle machine).
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "dk2003.toml"


def _bad_config(folder: Path) -> Path:
    """The benchmark example with a cavitation number of zero: refused by the configuration reader."""
    p = folder / "bad_sigma.toml"
    p.write_text(EXAMPLE.read_text().replace("sigma = ", "sigma = 0 # ", 1))
    return p


def commands(folder: Path) -> list[tuple[str, list[str], str]]:
    cli = [sys.executable, "-m", "supercav"]
    return [
        ("python -c pass", [sys.executable, "-c", "pass"], "baseline"),
        ("python -c 'import numpy'", [sys.executable, "-c", "import numpy"], "baseline"),
        ("supercav --version", cli + ["--version"], "0.3 s"),
        ("simulate: missing file", cli + ["simulate", str(folder / "missing.toml")], "0.6 s"),
        ("simulate --t-end -1", cli + ["simulate", str(EXAMPLE), "--t-end", "-1"], "0.6 s"),
        ("montecarlo --n 0", cli + ["montecarlo", str(EXAMPLE), "--n", "0", "--seed", "1"], "0.6 s"),
        ("identify --A 1,2", cli + ["identify", "--A", "1,2"], "0.6 s"),
        ("schedule --speed 140:110:3", cli + ["schedule", str(EXAMPLE), "--speed", "140:110:3", "--sigma", "0.03"],
         "0.6 s"),
        ("simulate: sigma = 0 in the file", cli + ["simulate", str(_bad_config(folder))], "0.6 s"),
    ]


def measure(argv: list[str], env: dict, repeat: int) -> tuple[float, float, int]:
    walls, cpus, rc = [], [], 0
    for _ in range(repeat):
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        t0 = time.perf_counter()
        rc = subprocess.run(argv, env=env, capture_output=True).returncode
        walls.append(time.perf_counter() - t0)
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        cpus.append(after.ru_utime - before.ru_utime + after.ru_stime - before.ru_stime)
    return statistics.median(walls), statistics.median(cpus), rc


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--src", default=None, help="a src folder to put first on PYTHONPATH (default: the installed one)")
    ap.add_argument("--repeat", type=int, default=7)
    a = ap.parse_args(argv)
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1")
    if a.src:
        env["PYTHONPATH"] = str(Path(a.src).resolve())
    with tempfile.TemporaryDirectory() as tmp:
        rows = [(label, *measure(cmd, env, a.repeat), target) for label, cmd, target in commands(Path(tmp))]
    base_wall, base_cpu = rows[0][1], rows[0][2]
    np_wall = rows[1][1]
    print(f"Python {sys.version.split()[0]}; {os.cpu_count()} CPUs; median of {a.repeat} runs"
          + (f"; PYTHONPATH={a.src}" if a.src else ""))
    print()
    print("| command | exit | wall [s] | CPU [s] | wall / python | wall / import numpy | target |")
    print("|---|---:|---:|---:|---:|---:|---|")
    for label, wall, cpu, rc, target in rows:
        print(f"| {label} | {rc} | {wall:.3f} | {cpu:.3f} | {wall / base_wall:.1f}x | {wall / np_wall:.2f}x | "
              f"{target} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())

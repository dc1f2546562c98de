"""Helpers shared by the test modules (no test here): the command line run in process with a hang guard and the
check of its outputs, small test plants, a minimal configuration.

The test modules import from here, never from each other.
"""

from __future__ import annotations

import contextlib
import io
import json
import math
import re
import signal
from pathlib import Path

import numpy as np

from supercav.io.cli import main
from supercav.io.config import load_config, loads_config
from supercav.io.config_uncertainty import parse_uncertainty
from supercav.io.tables import read_table
from supercav.jobs.montecarlo import nominal_controller, problem_from_config
from supercav.montecarlo.evaluate import make_problem
from supercav.montecarlo.problem import MonteCarloSettings
from supercav.montecarlo.runner import Progress

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"

# -- the command line in process ---------------------------------------------------------------------------

#: Longest run of one command [s of CPU time] before it counts as a hang (a run "without end").
HANG_S = 120


class Hang(BaseException):
    """A run past :data:`HANG_S` of CPU time (a BaseException: the command line does not catch it)."""


def run(argv, seconds: int = HANG_S) -> tuple[int, str, str]:
    """The command line in process: (exit code, stdout, stderr); a run past ``seconds`` of this process's CPU
    time raises :class:`Hang`.

    A hang guard, not a timing test: CPU time (``ITIMER_PROF``) does not grow when a busy machine shares its
    cores, so a correct run is never stopped for waiting.  The most expensive command the tests run this way
    (``reproduce``, the nonlinear paper Monte Carlo) costs under 10 s of CPU: 120 s is more than ten times that.
    """
    def alarm(signum, frame):
        raise Hang(f"a run took more than {seconds} s of CPU: {argv}")

    out, err = io.StringIO(), io.StringIO()
    old = signal.signal(signal.SIGPROF, alarm)
    signal.setitimer(signal.ITIMER_PROF, seconds)
    try:
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            rc = main(argv)
    finally:
        signal.setitimer(signal.ITIMER_PROF, 0)
        signal.signal(signal.SIGPROF, old)
    return rc, out.getvalue(), err.getvalue()


#: Step-metric columns of the Monte Carlo table: NaN on a valid sample whose closed loop is unstable, and where a
#: metric is undefined (a percentage of a near-zero steady state, a rise time it never reaches).
STEP_METRICS = ("dc_gain", "rise_time_s", "overshoot_pct", "undershoot_pct", "settling_time_s", "peak", "peak_time_s")
_NONFINITE = re.compile(r"(?<![\w.])[-+]?(nan|inf|infinity)(?![\w])", re.IGNORECASE)
#: An interval with an infinite end (a gain margin (0.2, inf): the loop stays stable for any gain increase)
#: is a result, not a placeholder.
_INTERVAL = re.compile(r"[(\[][^()\[\]]*,\s*inf[)\]]")


def _placeholders(text: str, where: str) -> list:
    bad = []
    for line in text.splitlines():
        body = line.lstrip("#").strip() if line.lstrip().startswith("#") else line  # headings, comments
        if "#" in body or _NONFINITE.search(_INTERVAL.sub("", body)):
            bad.append(f"{where}: {line.strip()[:120]}")
    return bad


def _json_strings(obj, where):
    if isinstance(obj, dict):
        for k, v in obj.items():
            yield str(k)
            yield from _json_strings(v, where)
    elif isinstance(obj, list):
        for v in obj:
            yield from _json_strings(v, where)
    elif isinstance(obj, str):
        yield obj


def check_outputs(folder: Path, stdout: str) -> list:
    """What is wrong with the outputs of a successful run (empty: nothing)."""
    bad = _placeholders(stdout, "stdout")
    if not folder.is_dir():
        return bad
    for f in sorted(folder.iterdir()):
        if f.suffix == ".json":
            text = f.read_text(encoding="utf-8")
            try:
                data = json.loads(text, parse_constant=lambda c: (_ for _ in ()).throw(ValueError(c)))
            except ValueError as exc:
                bad.append(f"{f.name}: not strict JSON ({exc})")
                continue
            bad += [f"{f.name}: {s[:120]}" for s in _json_strings(data, f.name) if "#" in s or _NONFINITE.search(s)]
        elif f.suffix in (".md", ".toml"):
            bad += _placeholders(f.read_text(encoding="utf-8"), f.name)
        elif f.name.startswith("samples."):
            cols = read_table(f)
            valid = np.asarray(cols["valid"], dtype=bool)
            stable = valid & np.asarray(cols["stable"], dtype=bool)
            for k, c in cols.items():
                if c.dtype.kind != "f":
                    continue
                if k in STEP_METRICS:   # undefined metrics are NaN (the table's documented convention), never inf
                    if np.any(np.isinf(c[stable])) or (k == "dc_gain" and not np.all(np.isfinite(c[stable]))):
                        bad.append(f"{f.name}: column {k} is infinite on a stable sample")
                elif not np.all(np.isfinite(c[valid])):
                    bad.append(f"{f.name}: column {k} is not finite on a valid sample")
    return bad


# -- test plants ---------------------------------------------------------------------------------------------

class Oscillator:
    """Damped oscillator y'' + 2 zeta om y' + om^2 y = om^2 u."""

    state_names, input_names = ("w", "q"), ("u",)

    def __init__(self, zeta=0.05, om=2.0):
        self.zeta, self.om = zeta, om

    def rhs(self, t, x, u):
        return np.array([x[1], -2 * self.zeta * self.om * x[1] - self.om ** 2 * (x[0] - u[0])])

    def exact(self, t, y0):
        """Free response from (y0, 0)."""
        wd = self.om * math.sqrt(1 - self.zeta ** 2)
        s = self.zeta * self.om
        e = np.exp(-s * t)
        y = y0 * e * (np.cos(wd * t) + s / wd * np.sin(wd * t))
        v = -y0 * e * (self.om ** 2 / wd) * np.sin(wd * t)
        return np.stack([y, v], axis=-1)


class Delay:
    """x' = -x(t - tau) (+ u)."""

    state_names, input_names = ("x",), ("u",)

    def __init__(self, delay=1.0):
        self.delay = delay

    def rhs_delayed(self, t, x, u, x_delayed):
        return -x_delayed + u



class Ramp:
    """x' = 1 from x = 0 (RK4 exact: x = t), with the switching function ``g(x)``: event location by hand."""

    state_names, input_names = ("x",), ("u",)

    def __init__(self, g):
        self.g = g

    def rhs(self, t, x, u):
        return np.array([1.0])

    def switching(self, x):
        return self.g(x[0])

# -- a configuration --------------------------------------------------------------------------------------

#: A valid configuration with the five required sections (the mass from the density ratio).
MINIMAL_VEHICLE = """
[operating_point]
speed = 124.0
sigma = 0.02
[cavitator]
radius = 0.0191
[body]
radius = 0.05808
length = 1.8
[fins]
chord = 0.02
span = 0.074
distance = 1.2
[mass]
density_ratio = 2.0
"""


# -- Monte Carlo problems ------------------------------------------------------------------------------------

PAPER_UNC = {
    "operating_point.speed": {"distribution": "normal", "rel_std": 0.05},
    "operating_point.sigma": {"distribution": "uniform", "low": 0.017, "high": 0.023},
    "cavitator.drag_coefficient": {"distribution": "truncnormal", "rel_std": 0.1, "low": 0.6, "high": 1.0},
    "mass.mass": {"distribution": "lognormal", "log_std": 0.1},
    "mass.pitch_inertia": {"distribution": "normal", "rel_std": 0.5},  # wide: some samples are negative
    "fins.span": {"distribution": "normal", "rel_std": 0.05},
}
DK_UNC = {
    "operating_point.speed": {"distribution": "normal", "rel_std": 0.1},
    "operating_point.sigma": {"distribution": "truncnormal", "mean": 0.03, "std": 0.01, "low": 0.005, "high": 0.06},
    "fins.effectiveness": {"distribution": "normal", "rel_std": 0.3},
    "mass.cg_station": {"distribution": "uniform", "rel_half_width": 0.05},
}


def mc_problem(name, unc, controller="lqr", **settings):
    """The Monte Carlo problem of example ``name`` under the uncertainty ``unc`` (a dict of [uncertainty] tables)."""
    cfg = load_config(EXAMPLES / f"{name}.toml")
    spec = parse_uncertainty(unc, cfg.vehicle, cfg.op)
    return make_problem(cfg.vehicle, cfg.op, spec, MonteCarloSettings(**settings), nominal_controller(cfg, controller))


def quiet(n):
    """A progress object that prints nothing."""
    return Progress(n, enabled=False)


def load_problem_text(text, nonlinear=False, controller=None):
    """``(config, problem)`` of a configuration text."""
    cfg = loads_config(text)
    return cfg, problem_from_config(cfg, nominal_controller(cfg, controller), nonlinear=nonlinear)

"""The allowed range of every number of a configuration file, with its unit and the reason for the bound.

Part of the one configuration reader (:mod:`supercav.io.config`): a number outside its range is an
error that names the key, the unit, the range and the reason, before any model is built.  The bounds
are physical (what a supercavitating vehicle in water can be, what the models hold for), not only
"finite": an input of 1e300 is refused here rather than overflowing in the middle of a computation.
The dataclasses behind the sections check their own invariants again (``> 0``, ``Rn < R``, ...).
The ranges of ``[simulation]``, ``[open_loop]`` and ``[closed_loop]`` are those of
:mod:`supercav.jobs.spec` (checked there, for the command-line flags too).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from supercav._validate import brief
from supercav.limits import MAX_SPEED_M_S, SPEED_REASON

__all__ = ["Range", "RANGES", "check_range", "MAX_LENGTH_M"]

#: Largest length of a vehicle part [m]: beyond any underwater vehicle (the largest submarines are 175 m long).
MAX_LENGTH_M = 200.0
_LEN = "beyond any underwater vehicle, the largest of which are 175 m long"


@dataclass(frozen=True)
class Range:
    """``lo < v <= hi`` (``lo <= v`` when ``closed``), in ``unit``, for the reason ``why``."""

    lo: float
    hi: float
    unit: str
    why: str
    closed: bool = False

    def text(self) -> str:
        if self.closed and self.lo == -self.hi:
            return f"in [{self.lo:g}, {self.hi:g}] [{self.unit}]"
        return f"{'>=' if self.closed else '>'} {self.lo:g} and <= {self.hi:g} [{self.unit}]"

    def holds(self, v: float) -> bool:
        return (v >= self.lo if self.closed else v > self.lo) and v <= self.hi


def _r(lo, hi, unit, why, closed=False):
    return Range(lo, hi, unit, why, closed)


_COEF = _r(0.0, 100.0, "-", "an empirical coefficient of order one")

#: ``RANGES[section][key]``; a section of ``actuators`` covers ``[actuators]`` and ``[actuators.<input>]``.
RANGES = {
    "operating_point": {
        "speed": _r(0.0, MAX_SPEED_M_S, "m/s", f"{SPEED_REASON}, about 1480 m/s"),
        "sigma": _r(0.0, 1.0, "-", "a supercavity needs a small cavitation number; the cavity formulas hold for "
                                   "sigma << 1"),
    },
    "cavitator": {
        "radius": _r(0.0, MAX_LENGTH_M, "m", _LEN),
        "station": _r(0.0, MAX_LENGTH_M, "m aft of the nose", _LEN, closed=True),
        "drag_coefficient": _r(0.0, 2.0, "-", "a disk cavitator has 0.82; no bluff body exceeds about 2"),
    },
    "body": {"radius": _r(0.0, MAX_LENGTH_M, "m", _LEN), "length": _r(0.0, MAX_LENGTH_M, "m", _LEN)},
    "fins": {
        "chord": _r(0.0, MAX_LENGTH_M, "m", _LEN), "span": _r(0.0, MAX_LENGTH_M, "m", _LEN),
        "distance": _r(0.0, MAX_LENGTH_M, "m aft of the cavitator", _LEN),
        "effectiveness": _r(0.0, 100.0, "-", "fin force per unit cavitator force; the benchmark's is 0.5"),
    },
    "mass": {
        "mass": _r(0.0, 1e8, "kg", "heavier than any vessel afloat"),
        "pitch_inertia": _r(0.0, 1e12, "kg m^2", "that of a 1e8 kg body 200 m long"),
        "cg_station": _r(0.0, MAX_LENGTH_M, "m aft of the nose", _LEN, closed=True),
        "density_ratio": _r(0.0, 25.0, "-", "vehicle over water density; tungsten, the densest structural metal, "
                                            "is 19.3"),
    },
    "water": {
        "density": _r(100.0, 2000.0, "kg/m^3", "a liquid: fresh water 1000, sea water 1025, dense brines 1300",
                      closed=True),
        "gravity": _r(0.0, 100.0, "m/s^2", "Earth's is 9.81"),
    },
    "cavity": {k: _COEF for k in ("rc_a", "rc_b", "l_a", "l_b", "x1_over_rn", "half_length_a", "half_length_b",
                                  "neck_c", "exponent")},
    "design": {
        "re": _r(-1e7, 1e7, "rad/s", "beyond 1e7 rad/s (1.6 MHz) no actuator or sampled controller follows",
                 closed=True),
        "im": _r(-1e7, 1e7, "rad/s", "beyond 1e7 rad/s (1.6 MHz) no actuator or sampled controller follows",
                 closed=True),
        "natural_frequency": _r(0.0, 1e7, "rad/s", "beyond 1e7 rad/s (1.6 MHz) no actuator or sampled controller "
                                                   "follows"),
        "damping": _r(0.0, 100.0, "-", "a damping ratio; 0.7 is the usual choice"),
        "gain": _r(-1e6, 1e6, "rad per state unit", "beyond 1e6, a micron of error commands a radian", closed=True),
        "lqr_q": _r(0.0, 1e12, "1/state unit^2", "an LQR weight, > 0; beyond 1e12 the Riccati solution loses "
                                                 "its digits"),
        "lqr_r": _r(0.0, 1e12, "1/rad^2", "an LQR weight, > 0; beyond 1e12 the Riccati solution loses its digits"),
    },
    "open_loop": {"step_deg": _r(0.0, 45.0, "deg", "the force models hold up to 45 deg; trim refuses more")},
    "actuators": {
        "deflection_limit": _r(0.0, math.pi / 2, "rad", "a surface turned beyond 90 deg faces backwards"),
        "deflection_limit_deg": _r(0.0, 90.0, "deg", "a surface turned beyond 90 deg faces backwards"),
        "rate_limit": _r(0.0, 1e5, "rad/s", "beyond any servo (fast fin servos reach about 50 rad/s)"),
        "rate_limit_deg": _r(0.0, 6e6, "deg/s", "beyond any servo (fast fin servos reach about 3000 deg/s)"),
        "time_constant": _r(0.0, 10.0, "s", "an actuator lag; 0: ideal", closed=True),
    },
}


def check_range(where: str, section: str, key: str, value: float, label: str | None = None) -> float:
    """``value`` if it lies in ``RANGES[section][key]`` (or that key has no range); a one-line ValueError else,
    naming the value ``label`` (default ``where.key``)."""
    r = RANGES.get(section, {}).get(key)
    if r is not None and not r.holds(value):
        raise ValueError(f"{label or f'{where}.{key}'} must be {r.text()} ({r.why}), got {brief(value)}")
    return value

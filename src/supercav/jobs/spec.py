"""Typed specifications of the jobs: what a configuration file describes, section by section.

:class:`Config` is the whole configuration: the vehicle and its operating point, the controller design
(:class:`supercav.control.design.DesignSpec`), the linear analysis windows (:class:`AnalysisSpec`), the
closed-loop simulation (:class:`SimulationSettings`), the actuators, and for ``supercav montecarlo`` the
uncertainty (:class:`supercav.uncertainty.UncertaintySpec`) and the run settings
(:class:`supercav.montecarlo.problem.MonteCarloSettings`).  :mod:`supercav.io.config` reads and writes
it (TOML, a true round trip); the jobs take it in and return typed results.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from supercav._validate import brief
from supercav.limits import MAX_T_END_S, T_END_REASON
from supercav.control.design import DesignSpec
from supercav.montecarlo.problem import MonteCarloSettings
from supercav.simulate.closedloop import Actuator
from supercav.simulate.closedloop.spec import INITIAL_BOUNDS, check_initial
from supercav.uncertainty import UncertaintySpec
from supercav.vehicle import OperatingPoint, Vehicle

__all__ = ["AnalysisSpec", "SimulationSettings", "Config", "DEFAULT_INITIAL", "MAX_STEPS",
           "MIN_DT_S", "MAX_STEP_RAD", "INITIAL_BOUNDS"]

#: Default initial offset of a closed-loop run from its trim [state units]: a 0.5 m/s heave gust.
DEFAULT_INITIAL = (("w", 0.5),)
#: Most integration steps of one run (t_end / dt): about an hour of computing at the usual step.
MAX_STEPS = 10**8
#: Shortest integration step [s]: below it the rounding of t + dt spoils the time grid.
MIN_DT_S = 1e-9
#: Largest open-loop input step [rad] (45 deg): the force models hold up to it, trim refuses more.
MAX_STEP_RAD = math.radians(45.0)
def _positive(owner, name, v, unit, *, allow_none=False, high=math.inf, why="", low=0.0):
    """``v`` as a float if ``low < v <= high``; a ValueError naming ``owner.name``, the unit, range and reason."""
    if v is None and allow_none:
        return None
    rng = f"> {low:g}" + (f" and <= {high:g}" if math.isfinite(high) else "")
    if isinstance(v, bool) or not isinstance(v, (int, float, np.floating, np.integer)):
        raise ValueError(f"{owner}.{name} must be a number {rng} [{unit}], got {brief(v)}")
    try:
        f = float(v)
    except OverflowError:
        f = math.inf
    if not math.isfinite(f):
        raise ValueError(f"{owner}.{name} must be a finite number {rng} [{unit}], got {brief(v)}")
    if not low < f <= high:
        raise ValueError(f"{owner}.{name} must be {rng} [{unit}]{f' ({why})' if why else ''}, got {brief(v)}")
    return f


@dataclass(frozen=True)
class AnalysisSpec:
    """Linear analysis windows of ``analyze`` and ``reproduce`` (``[open_loop]``, ``[closed_loop]``).

    Attributes
    ----------
    step : float
        Open-loop input step on both surfaces [rad] (the paper's Fig. 1: 1 deg).
    open_loop_t_end : float
        [s] (Fig. 1: 1.2 s).
    closed_loop_t_end : float or None
        [s]; None: ``10 / min|Re(pole)|``.
    """

    step: float = math.radians(1.0)
    open_loop_t_end: float = 1.2
    closed_loop_t_end: float | None = None

    def __post_init__(self):
        object.__setattr__(self, "step", _positive("[open_loop]", "step", self.step, "rad", high=MAX_STEP_RAD,
                                                   why="45 deg: the force models hold up to it"))
        long = "an hour; the linear responses are exact at any time, but the figures need a finite window"
        object.__setattr__(self, "open_loop_t_end", _positive("[open_loop]", "t_end", self.open_loop_t_end, "s",
                                                              high=MAX_T_END_S, why=long))
        object.__setattr__(self, "closed_loop_t_end", _positive("[closed_loop]", "t_end", self.closed_loop_t_end,
                                                                "s", allow_none=True, high=MAX_T_END_S, why=long))


@dataclass(frozen=True)
class SimulationSettings:
    """Settings of a closed-loop run (``[simulation]`` except the controller choice, which is design).

    Attributes
    ----------
    t_end : float
        Simulated time [s], > 0.
    dt : float or None
        Integration step [s]; None: chosen from the closed loop (:mod:`supercav.jobs.simulate`).
    control_period : float or None
        Sample-and-hold period [s]; None: continuous control.
    noise_std : float, tuple or None
        Measurement noise per state [state units].
    seed : int
        Seed of the noise, >= 0.
    initial : tuple of (str, float)
        Offsets from the trim state, by state name [state units, rad], sorted by name.
    snapshots : tuple of float
        Instants [s] of the side-view drawing (empty: chosen automatically).
    """

    t_end: float = 10.0
    dt: float | None = None
    control_period: float | None = None
    noise_std: object = None
    seed: int = 0
    initial: tuple = DEFAULT_INITIAL
    snapshots: tuple = ()

    def __post_init__(self):
        o = "[simulation]"
        t_end = _positive(o, "t_end", self.t_end, "s", high=MAX_T_END_S, why=T_END_REASON)
        object.__setattr__(self, "t_end", t_end)
        dt = _positive(o, "dt", self.dt, "s", allow_none=True, high=min(1.0, t_end), low=0.0,
                       why=f"at most 1 s and at most t_end = {t_end:g} s")
        if dt is not None and (dt < MIN_DT_S or t_end / dt > MAX_STEPS):
            raise ValueError(f"{o}.dt must be >= {max(MIN_DT_S, t_end / MAX_STEPS):.3g} s here (at least "
                             f"{MIN_DT_S:g} s, and at most {MAX_STEPS:.0e} steps over t_end = {t_end:g} s), "
                             f"got {brief(dt)}")
        object.__setattr__(self, "dt", dt)
        cp = _positive(o, "control_period", self.control_period, "s", allow_none=True, high=10.0,
                       why="a sampled controller slower than 0.1 Hz does not hold a supercavitating vehicle")
        if cp is not None and cp < 1e-7:
            raise ValueError(f"{o}.control_period must be >= 1e-07 s (a 10 MHz controller), got {brief(cp)}")
        object.__setattr__(self, "control_period", cp)
        if isinstance(self.seed, bool) or not isinstance(self.seed, (int, np.integer)) or not 0 <= self.seed < 2**63:
            raise ValueError(f"{o}.seed must be an integer in [0, 2^63), got {brief(self.seed)}")
        object.__setattr__(self, "initial", check_initial(o, self.initial))
        if self.noise_std is not None:
            ns = self.noise_std
            vals = list(ns) if isinstance(ns, (list, tuple)) else [ns]
            for v in vals:
                if isinstance(v, bool) or not isinstance(v, (int, float)) or not 0 <= v <= 100:
                    raise ValueError(f"{o}.noise_std must be >= 0 and <= 100 [state units] (sensor noise, not "
                                     f"a disturbance), got {brief(ns)}")
            object.__setattr__(self, "noise_std", tuple(float(v) for v in ns) if isinstance(ns, (list, tuple))
                               else float(ns))
        snaps = tuple(float(s) for s in self.snapshots)
        if not all(0 <= s <= MAX_T_END_S for s in snaps):
            raise ValueError(f"{o}.snapshots must be times in [0, {MAX_T_END_S:g}] [s] (the longest run), "
                             f"got {brief(self.snapshots)}")
        object.__setattr__(self, "snapshots", snaps)

    @property
    def initial_offsets(self) -> dict:
        """The initial offsets as a dict ``{state: offset}``."""
        return dict(self.initial)


@dataclass(frozen=True)
class Config:
    """A whole configuration (see the module docstring)."""

    vehicle: Vehicle
    op: OperatingPoint
    design: DesignSpec = field(default_factory=DesignSpec)
    analysis: AnalysisSpec = field(default_factory=AnalysisSpec)
    simulation: SimulationSettings = field(default_factory=SimulationSettings)
    actuators: tuple | None = None
    uncertainty: UncertaintySpec | None = None
    montecarlo: MonteCarloSettings | None = None

    def __post_init__(self):
        if self.actuators is not None:
            acts = tuple(self.actuators)
            if len(acts) != 2 or not all(isinstance(a, Actuator) for a in acts):
                raise ValueError("Config.actuators must be one Actuator per input (delta_c, delta_f)")
            object.__setattr__(self, "actuators", acts)

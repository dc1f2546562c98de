"""The one configuration reader: TOML <-> :class:`supercav.jobs.spec.Config`, every section, strict keys.

SI units throughout; angles in radians, or in degrees in keys ending ``_deg`` (converted here, at
the edge).  Unknown sections or keys are errors that name them.  ``loads_config(dumps_config(c)) == c``
holds for every configuration (a test runs it over every file in ``examples/``).  Layout (every
section but ``[operating_point]``, ``[cavitator]``, ``[body]``, ``[fins]`` and ``[mass]`` is optional)::

    [operating_point]  speed [m/s], sigma [-]
    [cavitator]        radius [m], station [m aft of nose], drag_coefficient [-]
    [body]             radius [m], length [m]
    [fins]             chord [m], span [m], distance [m aft of cavitator], count, effectiveness [-]
    [mass]             mass [kg], pitch_inertia [kg m^2], cg_station [m aft of nose]
                       -- or density_ratio [-] (cone + cylinder of uniform density)
    [water]            density [kg/m^3], gravity [m/s^2]
    [cavity]           model = "paper" (rc_a, rc_b, l_a, l_b, x1_over_rn: eq. 5 coefficients)
                       or "benchmark" (half_length_a, half_length_b, neck_c, exponent)
    [components]       cavitator = "paper"|"linear"|"linear-v2", fins = "paper"|"benchmark",
                       planing = "none"|"benchmark", speed = "dynamic"|"constant",
                       kinematics = "exact"|"small-angle", reference = "cg"|"cavitator",
                       cavity_memory = true|false
    [readings.cavitator], [readings.fins]
                       name = "paper"|"disk" (cavitator; fins: "paper"), then any of lift_sign, deflection_sign,
                       drag_sign, incidence_factor, resolution_factor
    [design]           poles = [[re, im], ...] [rad/s] -- or natural_frequency [rad/s], damping [-];
                       gain = [[...], [...]] over feedback_states = [...], lqr_q = [...], lqr_r = [...]
    [open_loop]        step [rad] | step_deg [deg], t_end [s]
    [closed_loop]      t_end [s]
    [simulation]       t_end [s], dt [s], control_period [s], noise_std [state units], seed,
                       controller = "lqr"|"place"|"gain"|"none"|"schedule", initial_w [m/s], initial_q [rad/s],
                       initial_theta [rad] | initial_theta_deg [deg], initial_z [m], initial_u [m/s],
                       snapshots [s], schedule = "path/to/schedule.toml" (a file of ``supercav schedule``,
                       relative to the configuration file; sets controller "schedule")
    [actuators]        deflection_limit [rad] | deflection_limit_deg [deg], rate_limit [rad/s] |
                       rate_limit_deg [deg/s], time_constant [s]; per input in [actuators.delta_c],
                       [actuators.delta_f]
    [montecarlo], [uncertainty."path"], [uncertainty.correlation]
                       see :mod:`supercav.io.config_uncertainty`

Gain files and gain schedule files (``--controller FILE``, ``[simulation] schedule``) are read here too:
:func:`load_schedule`, :func:`load_controller_data`, :func:`dumps_schedule`.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from pathlib import Path

import numpy as np

from supercav._validate import brief
from supercav.control.design import CONTROLLERS, DesignSpec
from supercav.control.schedule import GainSchedule, schedule_from_data
from supercav.hydro.cavity import BenchmarkCavity, CavityModel
from supercav.hydro.surface import NAMED_READINGS, SurfaceReading
from supercav.io.config_uncertainty import dumps_montecarlo, dumps_uncertainty, parse_montecarlo, parse_uncertainty
from supercav.io.config_uncertainty import toml_value as _fmt
from supercav.io.config_ranges import check_range
from supercav.io.files import read_data, read_text
from supercav.jobs.spec import AnalysisSpec, Config, SimulationSettings
from supercav.simulate.closedloop import Actuator
from supercav.vehicle import (CAVITATOR_READING, FIN_READING, Body, Cavitator, Components, Fins, MassProperties,
                              OperatingPoint, Vehicle, Water)

__all__ = ["Config", "DesignSpec", "load_config", "loads_config", "dumps_config", "load_schedule",
           "load_controller_data", "dumps_schedule"]

_ACTUATOR_KEYS = ("deflection_limit", "deflection_limit_deg", "rate_limit", "rate_limit_deg", "time_constant")
_INITIAL = (("initial_w", "w"), ("initial_q", "q"), ("initial_z", "z"), ("initial_u", "u"),
            ("initial_theta", "theta"))

_SECTIONS = {
    "operating_point": ("speed", "sigma"),
    "cavitator": ("radius", "station", "drag_coefficient"),
    "body": ("radius", "length"),
    "fins": ("chord", "span", "distance", "count", "effectiveness"),
    "mass": ("mass", "pitch_inertia", "cg_station", "density_ratio"),
    "water": ("density", "gravity"),
    "cavity": ("model", "rc_a", "rc_b", "l_a", "l_b", "x1_over_rn", "half_length_a", "half_length_b", "neck_c",
               "exponent"),
    "components": ("cavitator", "fins", "planing", "speed", "kinematics", "reference", "cavity_memory"),
    "readings": ("cavitator", "fins"),
    "design": ("poles", "natural_frequency", "damping", "gain", "feedback_states", "lqr_q", "lqr_r"),
    "simulation": ("t_end", "dt", "control_period", "noise_std", "seed", "controller", "initial_w", "initial_q",
                   "initial_theta", "initial_theta_deg", "initial_z", "initial_u", "snapshots", "schedule"),
    "actuators": _ACTUATOR_KEYS + ("delta_c", "delta_f"),
    "open_loop": ("step", "step_deg", "t_end"),
    "closed_loop": ("t_end",),
    "montecarlo": None,
    "uncertainty": None,
}
_REQUIRED = ("operating_point", "cavitator", "body", "fins", "mass")
_READING_KEYS = ("lift_sign", "deflection_sign", "drag_sign", "incidence_factor", "resolution_factor")
_CAVITY_KEYS = {
    "paper": ("rc_a", "rc_b", "l_a", "l_b", "x1_over_rn"),
    "benchmark": ("half_length_a", "half_length_b", "neck_c", "exponent"),
}

def _check_keys(where: str, table, allowed) -> dict:
    if not isinstance(table, dict):
        raise ValueError(f"{where} must be a table, got {type(table).__name__}")
    unknown = [k for k in table if k not in allowed]
    if unknown:
        raise ValueError(f"unknown key(s) {', '.join(map(brief, unknown))} in {where} "
                         f"(allowed: {', '.join(allowed)})")
    return table


def _section(where: str) -> str:
    return where.lstrip("[").split("]")[0].split(".")[0]


def _plain(where: str, key: str, value) -> float:
    """A number as a float, for the keys whose range the specs check (:mod:`supercav.jobs.spec`)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ValueError(f"{where}.{key} must be a number, got {brief(value)}")
    try:
        return float(value)
    except OverflowError:  # an integer beyond the range of a float
        return math.inf


def _number(where: str, key: str, value, *, ranged: bool = True, label: str | None = None):
    """A finite number (in the range of ``where``'s section and ``key``: :mod:`supercav.io.config_ranges`); a
    refusal names it ``label`` (default ``where.key``)."""
    name = label or f"{where}.{key}"
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ValueError(f"{name} must be a number, got {brief(value)}")
    try:
        v = float(value)
    except OverflowError:  # an integer beyond the range of a float
        raise ValueError(f"{name} must be finite, got an integer of {len(str(value))} digits") from None
    if not math.isfinite(v):
        raise ValueError(f"{name} must be finite, got {brief(value)}")
    if ranged:
        check_range(where, _section(where), key, v, label=label)
    return value


def _build(where: str, cls, table: dict, *, ints=()):
    kwargs = {}
    for k, v in table.items():
        if k in ints:
            if isinstance(v, bool) or not isinstance(v, int) or not 1 <= v <= 64:
                raise ValueError(f"{where}.{k} must be an integer in [1, 64], got {brief(v)}")
            kwargs[k] = v
        else:
            kwargs[k] = float(_number(where, k, v, ranged=False))
    try:
        obj = cls(**kwargs)  # the dataclass's own checks first (> 0, ...), then the physical ranges
    except TypeError as exc:  # a required key is missing
        missing = [f.name for f in dataclasses.fields(cls)
                   if f.init and f.name not in kwargs and f.default is dataclasses.MISSING
                   and f.default_factory is dataclasses.MISSING]
        raise ValueError(f"{where} is missing key(s): {', '.join(missing) or exc}") from None
    for k, v in kwargs.items():
        check_range(where, _section(where), k, v)
    return obj


def _reading(where: str, table: dict, default: SurfaceReading, named: dict) -> SurfaceReading:
    _check_keys(where, table, _READING_KEYS + ("name",))
    table = dict(table)
    if "name" in table:  # a named reading (supercav.hydro.surface.NAMED_READINGS); integer keys override it
        key = table.pop("name")
        if key not in named:
            raise ValueError(f"{where}.name must be one of {', '.join(map(repr, named))}, got {brief(key)}")
        default = named[key]
    kwargs = {}
    for k, v in table.items():
        if isinstance(v, bool) or not isinstance(v, int):
            raise ValueError(f"{where}.{k} must be an integer, got {brief(v)}")
        kwargs[k] = v
    same = all(getattr(default, k) == v for k, v in kwargs.items())
    return dataclasses.replace(default, **kwargs, name=default.name if same else "custom")


def _reading_name(reading: SurfaceReading, named: dict) -> list:
    """``name = "..."`` for a named reading other than the first (the default), for the writer."""
    keys = [k for k, r in named.items() if r == reading]
    return [f'name = "{keys[0]}"'] if keys and keys[0] != next(iter(named)) else []


def _parse(text: str, source: str) -> dict:
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"{source}: malformed TOML: {str(exc).splitlines()[0]}") from None
    except RecursionError:
        raise ValueError(f"{source}: malformed TOML: values nested too deeply") from None


def loads_config(text: str, *, source: str = "config", base_dir=None) -> Config:
    """Parse a TOML configuration string (see the module docstring).

    ``base_dir``: folder against which a relative ``[simulation] schedule`` path is resolved
    (:func:`load_config` passes the configuration file's folder; default: left as written).
    """
    data = _parse(text, source)
    _check_keys("the configuration", data, tuple(_SECTIONS))
    for sec in _REQUIRED:
        if sec not in data:
            raise ValueError(f"{source}: missing section [{sec}]")
    for sec, table in data.items():
        if _SECTIONS[sec] is not None:
            _check_keys(f"[{sec}]", table, _SECTIONS[sec])
    op = _build("[operating_point]", OperatingPoint, data["operating_point"])
    cav = _build("[cavitator]", Cavitator, data["cavitator"])
    body = _build("[body]", Body, data["body"])
    fins = _build("[fins]", Fins, data["fins"], ints=("count",))
    water = _build("[water]", Water, data.get("water", {}))
    cavity = _cavity(data.get("cavity", {}))
    components = _components(data.get("components", {}))
    mtab = dict(data["mass"])
    if "density_ratio" in mtab:
        if len(mtab) > 1:
            raise ValueError("[mass]: give either density_ratio or mass, pitch_inertia and cg_station, not both")
        mass = MassProperties.from_geometry(body, float(_number("[mass]", "density_ratio", mtab["density_ratio"])),
                                            water)
    else:
        mass = _build("[mass]", MassProperties, mtab)
    rtab = data.get("readings", {})
    cav_r = _reading("[readings.cavitator]", rtab.get("cavitator", {}), CAVITATOR_READING, NAMED_READINGS["cavitator"])
    fin_r = _reading("[readings.fins]", rtab.get("fins", {}), FIN_READING, NAMED_READINGS["fins"])
    vehicle = Vehicle(cavitator=cav, body=body, fins=fins, mass=mass, water=water, cavity=cavity,
                      cavitator_reading=cav_r, fin_reading=fin_r, components=components)
    actuators = _actuators(data.get("actuators"))
    uncertainty = None
    if "uncertainty" in data:
        uncertainty = parse_uncertainty(data["uncertainty"], vehicle, op, actuators or ())
    montecarlo = parse_montecarlo(data["montecarlo"]) if "montecarlo" in data else None
    return Config(vehicle=vehicle, op=op, design=_design(data, base_dir), analysis=_analysis(data),
                  simulation=_simulation(data), actuators=actuators, uncertainty=uncertainty, montecarlo=montecarlo)


def _cavity(table: dict):
    table = dict(table)
    model = table.pop("model", "paper")
    if not isinstance(model, str) or model not in _CAVITY_KEYS:
        raise ValueError(f"[cavity] model must be 'paper' or 'benchmark', got {brief(model)}")
    _check_keys(f"[cavity] (model = {brief(model)})", table, _CAVITY_KEYS[model])
    return _build("[cavity]", CavityModel if model == "paper" else BenchmarkCavity, table)


def _components(table: dict) -> Components:
    kwargs = {}
    for k, v in table.items():
        if k == "cavity_memory":
            if not isinstance(v, bool):
                raise ValueError(f"[components].cavity_memory must be true or false, got {brief(v)}")
        elif not isinstance(v, str):
            raise ValueError(f"[components].{k} must be a string, got {brief(v)}")
        kwargs[k] = v
    return Components(**kwargs)


def _floats(where: str, value, n=None, key: str = "entry") -> tuple:
    """A list of finite numbers, each in the range of ``key``; an entry is named ``where[i]`` in a refusal."""
    if not isinstance(value, list) or (n is not None and len(value) != n):
        raise ValueError(f"{where} must be a list of {f'{n} ' if n else ''}numbers, got {brief(value)}")
    return tuple(float(_number(where, key, v, label=f"{where}[{i}]")) for i, v in enumerate(value))


def _design(data: dict, base_dir) -> DesignSpec:
    d = data.get("design", {})
    sim = data.get("simulation", {})
    kw = {}
    if "poles" in d:
        if "natural_frequency" in d or "damping" in d:
            raise ValueError("[design]: give either poles or natural_frequency/damping, not both")
        raw = d["poles"]
        if not isinstance(raw, list) or not all(isinstance(p, list) and len(p) == 2 for p in raw):
            raise ValueError("[design] poles must be a list of [re, im] pairs [rad/s]")
        kw["poles"] = tuple(complex(float(_number("[design] poles", "re", p[0])),
                                    float(_number("[design] poles", "im", p[1]))) for p in raw)
    for key in ("natural_frequency", "damping"):
        if key in d:
            kw[key] = float(_number("[design]", key, d[key]))
    if "gain" in d:
        g = d["gain"]
        if not isinstance(g, list) or not g or not all(isinstance(r, list) for r in g):
            raise ValueError("[design] gain must be a list of rows (one per input) [rad per state unit]")
        kw["gain"] = tuple(_floats(f"[design] gain[{i}]", r, key="gain") for i, r in enumerate(g))
        if len({len(r) for r in kw["gain"]}) != 1:
            raise ValueError("[design] gain rows must have the same length (one entry per feedback state)")
        kw["controller"] = "gain"
    if "feedback_states" in d:
        fs = d["feedback_states"]
        if not isinstance(fs, list) or not fs or not all(isinstance(x, str) for x in fs):
            raise ValueError("[design] feedback_states must be a non-empty list of state names")
        kw["feedback_states"] = tuple(fs)
    for key in ("lqr_q", "lqr_r"):
        if key in d:
            kw[key] = _floats(f"[design] {key}", d[key], key=key)
    if "schedule" in sim:
        sched = sim["schedule"]
        if not isinstance(sched, str) or not sched:
            raise ValueError("[simulation] schedule must be the path of a gain schedule file (supercav schedule), "
                             f"got {brief(sched)}")
        path = Path(sched)
        if base_dir is not None and not path.is_absolute():
            path = Path(base_dir) / path
        kw["schedule"] = str(path)
        kw["controller"] = "schedule"
    if "controller" in sim:
        c = sim["controller"]
        if not isinstance(c, str) or c not in CONTROLLERS:
            raise ValueError(f"[simulation].controller must be one of {', '.join(CONTROLLERS)}, got {brief(c)}")
        kw["controller"] = c
    elif "controller" not in kw and ("poles" in kw or "natural_frequency" in kw):
        kw["controller"] = "place"   # requested poles are a placement design: the default of every command
    return DesignSpec(**kw)


def _analysis(data: dict) -> AnalysisSpec:
    kw = {}
    ol = data.get("open_loop", {})
    if "step" in ol and "step_deg" in ol:
        raise ValueError("[open_loop]: give step [rad] or step_deg [deg], not both")
    if "step" in ol:
        kw["step"] = _plain("[open_loop]", "step", ol["step"])
    if "step_deg" in ol:
        kw["step"] = math.radians(float(_number("[open_loop]", "step_deg", ol["step_deg"])))
    if "t_end" in ol:
        kw["open_loop_t_end"] = _plain("[open_loop]", "t_end", ol["t_end"])
    cl = data.get("closed_loop", {})
    if "t_end" in cl:
        kw["closed_loop_t_end"] = _plain("[closed_loop]", "t_end", cl["t_end"])
    return AnalysisSpec(**kw)


def _actuator(where: str, table: dict) -> Actuator:
    _check_keys(where, table, _ACTUATOR_KEYS)
    kw = {}
    for key, rad, deg in (("deflection_limit", "rad", "deg"), ("rate_limit", "rad/s", "deg/s")):
        if key in table and f"{key}_deg" in table:
            raise ValueError(f"{where}: give {key} [{rad}] or {key}_deg [{deg}], not both")
        if key in table:
            kw[key] = float(_number(where, key, table[key], ranged=False))
        if f"{key}_deg" in table:  # degrees (deg, deg/s) at the edge, radians inside
            kw[key] = math.radians(float(_number(where, f"{key}_deg", table[f"{key}_deg"], ranged=False)))
    if "time_constant" in table:
        kw["time_constant"] = float(_number(where, "time_constant", table["time_constant"], ranged=False))
    act = Actuator(**kw)  # the actuator's own checks first (> 0, ...), then the physical ranges
    for key, v in table.items():
        check_range(where, "actuators", key, float(v))
    return act


def _actuators(acts) -> tuple | None:
    if not acts:
        return None
    common = {k: v for k, v in acts.items() if k in _ACTUATOR_KEYS}
    per = []
    for name in ("delta_c", "delta_f"):
        sub = acts.get(name, {})
        if not isinstance(sub, dict):
            raise ValueError(f"[actuators.{name}] must be a table")
        # a value of the surface's own table replaces the common one, in either unit (rate_limit_deg of
        # [actuators.delta_f] replaces rate_limit of [actuators])
        mine = {k.removesuffix("_deg") for k in sub}
        base = {k: v for k, v in common.items() if k.removesuffix("_deg") not in mine}
        per.append(_actuator(f"[actuators.{name}]" if sub else "[actuators]", {**base, **sub}))
    return tuple(per)


def _simulation(data: dict) -> SimulationSettings:
    sim = data.get("simulation", {})
    kw = {}
    for key in ("t_end", "dt", "control_period"):
        if key in sim:
            kw[key] = _plain("[simulation]", key, sim[key])  # ranges: SimulationSettings
    if "seed" in sim:
        s = sim["seed"]
        if isinstance(s, bool) or not isinstance(s, int) or not 0 <= s < 2**63:
            raise ValueError(f"[simulation].seed must be an integer in [0, 2^63), got {brief(s)}")
        kw["seed"] = s
    if "noise_std" in sim:
        ns = sim["noise_std"]
        kw["noise_std"] = _floats("[simulation] noise_std", ns) if isinstance(ns, list) else float(
            _number("[simulation]", "noise_std", ns))
    initial = {}
    if "initial_theta" in sim and "initial_theta_deg" in sim:
        raise ValueError("[simulation]: give initial_theta [rad] or initial_theta_deg [deg], not both")
    for key, state in _INITIAL:
        if key in sim:
            initial[state] = float(_number("[simulation]", key, sim[key]))
    if "initial_theta_deg" in sim:
        initial["theta"] = math.radians(float(_number("[simulation]", "initial_theta_deg", sim["initial_theta_deg"])))
    if initial:
        kw["initial"] = tuple(initial.items())
    if "snapshots" in sim:
        kw["snapshots"] = _floats("[simulation] snapshots", sim["snapshots"])
    return SimulationSettings(**kw)


def load_config(path) -> Config:
    """Read a TOML configuration file."""
    p = Path(path)
    return loads_config(read_text(p, "configuration"), source=str(p), base_dir=p.parent)


def load_schedule(path) -> GainSchedule:
    """A gain schedule file of ``supercav schedule`` (TOML, or JSON by its suffix)."""
    p = Path(path)
    return schedule_from_data(read_data(p, "the gain schedule"), source=str(p))


def load_controller_data(path) -> dict:
    """The content of a gain file or a gain schedule file (TOML, or JSON by its suffix), for
    :func:`supercav.control.design.controller_from_data`."""
    return read_data(Path(path), "the controller file")


# -- writing ------------------------------------------------------------------------------------------



def _table(lines, name, obj, keys, extra=()):
    lines.append(f"[{name}]")
    lines.extend(extra)
    for k in keys:
        val = getattr(obj, k)
        if val is not None:
            lines.append(f"{k} = {_fmt(val)}")
    lines.append("")


def dumps_config(cfg: Config) -> str:
    """TOML text of a configuration, every section; ``loads_config(dumps_config(c)) == c`` (round trip)."""
    v, op = cfg.vehicle, cfg.op
    L = ["# supercav configuration: SI units, angles in radians (keys ending _deg: degrees)", ""]
    _table(L, "operating_point", op, ("speed", "sigma"))
    _table(L, "cavitator", v.cavitator, ("radius", "station", "drag_coefficient"))
    _table(L, "body", v.body, ("radius", "length"))
    _table(L, "fins", v.fins, ("chord", "span", "distance", "count", "effectiveness"))
    _table(L, "mass", v.mass, ("mass", "pitch_inertia", "cg_station"))
    _table(L, "water", v.water, ("density", "gravity"))
    cmodel = "benchmark" if isinstance(v.cavity, BenchmarkCavity) else "paper"
    _table(L, "cavity", v.cavity, _CAVITY_KEYS[cmodel], extra=[f'model = "{cmodel}"'])
    _table(L, "components", v.components, ("cavitator", "fins", "planing", "speed", "kinematics", "reference",
                                           "cavity_memory"))
    _table(L, "readings.cavitator", v.cavitator_reading, _READING_KEYS,
           extra=_reading_name(v.cavitator_reading, NAMED_READINGS["cavitator"]))
    _table(L, "readings.fins", v.fin_reading, _READING_KEYS, extra=_reading_name(v.fin_reading, NAMED_READINGS["fins"]))
    d = cfg.design
    dl = []
    if d.poles is not None:
        dl.append("poles = [" + ", ".join(f"[{_fmt(p.real)}, {_fmt(p.imag)}]" for p in d.poles) + "]")
    else:
        if d.natural_frequency is not None:
            dl.append(f"natural_frequency = {_fmt(d.natural_frequency)}")
        dl.append(f"damping = {_fmt(d.damping)}")
    for key in ("gain", "feedback_states", "lqr_q", "lqr_r"):
        val = getattr(d, key)
        if val is not None:
            dl.append(f"{key} = {_fmt(val)}")
    L += ["[design]"] + dl + [""]
    a = cfg.analysis
    L += ["[open_loop]", f"step = {_fmt(a.step)}", f"t_end = {_fmt(a.open_loop_t_end)}", ""]
    if a.closed_loop_t_end is not None:
        L += ["[closed_loop]", f"t_end = {_fmt(a.closed_loop_t_end)}", ""]
    s = cfg.simulation
    L += ["[simulation]", f"controller = {_fmt(d.controller)}"]
    if d.schedule is not None:
        L.append(f"schedule = {_fmt(d.schedule)}")
    for key in ("t_end", "dt", "control_period", "noise_std"):
        if getattr(s, key) is not None:
            L.append(f"{key} = {_fmt(getattr(s, key))}")
    L.append(f"seed = {s.seed}")
    keys = {state: key for key, state in _INITIAL}
    for state, val in s.initial:
        if state not in keys:
            raise ValueError(f"dumps_config: no TOML key for an initial offset of state {state!r}")
        L.append(f"{keys[state]} = {_fmt(val)}")
    if s.snapshots:
        L.append(f"snapshots = {_fmt(list(s.snapshots))}")
    L.append("")
    if cfg.actuators is not None:
        for name, act in zip(("delta_c", "delta_f"), cfg.actuators):
            L.append(f"[actuators.{name}]")
            for key in ("deflection_limit", "rate_limit", "time_constant"):
                if getattr(act, key) is not None:
                    L.append(f"{key} = {_fmt(getattr(act, key))}")
            L.append("")
    if cfg.montecarlo is not None:
        L += dumps_montecarlo(cfg.montecarlo)
    if cfg.uncertainty is not None:
        L += dumps_uncertainty(cfg.uncertainty)
    return "\n".join(L)


def dumps_schedule(s: GainSchedule, note: str = "") -> str:
    """TOML text of a gain schedule (read back by :func:`load_schedule` and ``--controller FILE``)."""
    def arr(a):
        if np.ndim(a) == 0:
            return repr(float(a))
        return "[" + ", ".join(arr(x) for x in a) + "]"

    lines = ["# supercav gain schedule: u = u_trim - K(speed, sigma) (x_fb - x_fb,trim), bilinear in",
             "# (speed [m/s], sigma [-]), held at the edge values outside the grid.",
             f"# {note}" if note else "#",
             'kind = "gain_schedule"',
             "feedback_states = [" + ", ".join(f'"{x}"' for x in s.feedback_states) + "]",
             f"speeds = {arr(s.speeds)}", f"sigmas = {arr(s.sigmas)}",
             "# gains[i][j] = K at (speeds[i], sigmas[j]): rows delta_c, delta_f; columns the feedback states",
             f"gains = {arr(s.gains)}", ""]
    return "\n".join(lines)

"""The ``[uncertainty]`` and ``[montecarlo]`` sections of a configuration: tables to typed specs and back.

Part of the one configuration reader (:mod:`supercav.io.config`).  ``[uncertainty."path"]`` tables
describe one parameter each (paths and units: :mod:`supercav.uncertainty`)::

    [uncertainty."operating_point.speed"]
    distribution = "normal"     # mean (default: the nominal value), std or rel_std
    rel_std = 0.05

Distributions and their keys (units: those of the parameter):

=================== ================================================================================
``normal``          ``mean`` (default nominal), ``std`` or ``rel_std`` (>= 0)
``truncnormal``     as ``normal`` plus ``low`` and/or ``high`` (``low < high``)
``uniform``         ``low`` and ``high`` (``low <= high``), or ``half_width`` / ``rel_half_width``
                    about the nominal value (or scipy's ``loc``, ``scale``)
``lognormal``       ``median`` (default nominal, > 0), ``log_std`` (>= 0: the standard deviation of the
                    natural log)
``grid``            ``values = [...]`` or ``start``, ``stop``, ``num`` (linspace); enumerated cyclically
any scipy.stats     a continuous family by its scipy name (``norm``, ``lognorm``, ``gamma``, ``beta``,
family              ``weibull_min`` ...) with its shape parameters, ``loc`` (default 0) and ``scale``
                    (default 1), optionally truncated by ``low`` / ``high``
=================== ================================================================================

``[uncertainty.correlation]`` (``parameters = [...]``, ``matrix = [[...], ...]``) correlates random
parameters through a Gaussian copula.  ``[montecarlo]`` holds the fields of
:class:`supercav.montecarlo.problem.MonteCarloSettings` (``sampler = "random" | "sobol" | "lhs"``, ...).
A spread of zero makes a constant.  Written back (:func:`dumps_uncertainty`) every distribution takes its
scipy form (``distribution = "norm"``, ``loc``, ``scale`` ...), which reads back to the same spec.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from supercav._validate import brief
from supercav.limits import MAX_T_END_S
from supercav.montecarlo.problem import MonteCarloSettings
from supercav.uncertainty import (ACTUATOR_INPUTS, Distribution, UncertaintySpec, actuator_target,
                                  continuous_families, family_parameters, is_actuator_path, nominal_value)

__all__ = ["parse_uncertainty", "parse_montecarlo", "dumps_uncertainty", "dumps_montecarlo", "CONVENIENCE"]

_KEYS = {
    "normal": ("distribution", "mean", "std", "rel_std"),
    "truncnormal": ("distribution", "mean", "std", "rel_std", "low", "high"),
    "uniform": ("distribution", "low", "high", "half_width", "rel_half_width", "loc", "scale"),
    "lognormal": ("distribution", "median", "log_std"),
    "grid": ("distribution", "values", "start", "stop", "num"),
}
CONVENIENCE = tuple(_KEYS)

def _num(where: str, key: str, value) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ValueError(f"{where}.{key} must be a number, got {brief(value)}")
    try:
        v = float(value)
    except OverflowError:  # an integer beyond the range of a float
        v = math.inf
    if not math.isfinite(v):
        raise ValueError(f"{where}.{key} must be finite, got {brief(v)}")
    return v


def _const(path, value, low=-math.inf, high=math.inf):
    return Distribution(path, "constant", (("value", float(value)),), low, high)


def _normal(path, where, t, nominal, kind):
    mean = t.get("mean", nominal)
    if ("std" in t) == ("rel_std" in t):
        raise ValueError(f"{where}: give exactly one of std [parameter unit] or rel_std [-]")
    if "rel_std" in t and t["rel_std"] < 0:
        raise ValueError(f"{where}: rel_std must be >= 0, got {brief(t['rel_std'])}")
    std = t["std"] if "std" in t else t["rel_std"] * abs(mean)
    if std < 0:
        raise ValueError(f"{where}: std must be >= 0, got {brief(std)}")
    low, high = t.get("low", -math.inf), t.get("high", math.inf)
    if kind == "truncnormal" and "low" not in t and "high" not in t:
        raise ValueError(f"{where}: truncnormal needs low and/or high")
    if kind == "truncnormal" and not low < high:
        raise ValueError(f"{where}: truncnormal needs low < high, got low = {low!r}, high = {high!r}")
    if std == 0:
        if not low <= mean <= high:
            raise ValueError(f"{where}: with std = 0 the mean {mean!r} must lie in [low, high]")
        return _const(path, mean, low, high)
    return Distribution(path, "norm", (("loc", mean), ("scale", std)), low, high)


def _uniform(path, where, t, nominal):
    if "loc" in t or "scale" in t:
        if any(k in t for k in ("low", "high", "half_width", "rel_half_width")):
            raise ValueError(f"{where}: give loc and scale (scipy form) or low and high, not both")
        return _scipy(path, where, "uniform", t)
    if "low" in t or "high" in t:
        if "low" not in t or "high" not in t or "half_width" in t or "rel_half_width" in t:
            raise ValueError(f"{where}: give low and high, or half_width / rel_half_width")
        lo, hi = t["low"], t["high"]
    else:
        if ("half_width" in t) == ("rel_half_width" in t):
            raise ValueError(f"{where}: give low and high, or one of half_width / rel_half_width")
        hw = t["half_width"] if "half_width" in t else t["rel_half_width"] * abs(nominal)
        if hw < 0:
            raise ValueError(f"{where}: the half width must be >= 0, got {brief(hw)}")
        lo, hi = nominal - hw, nominal + hw
    if not lo <= hi:
        raise ValueError(f"{where}: uniform needs low <= high, got low = {lo!r}, high = {hi!r}")
    if lo == hi:
        return _const(path, lo)
    return Distribution(path, "uniform", (("loc", lo), ("scale", hi - lo)))


def _lognormal(path, where, t, nominal):
    median = t.get("median", nominal)
    if not median > 0:
        raise ValueError(f"{where}: lognormal needs a median > 0, got {brief(median)}")
    if "log_std" not in t:
        raise ValueError(f"{where}: lognormal needs log_std [-]")
    s = t["log_std"]
    if not s >= 0:
        raise ValueError(f"{where}: log_std must be >= 0, got {brief(s)}")
    if s == 0:
        return _const(path, median)
    if s > 20.0:
        raise ValueError(f"{where}: log_std = {s!r} spreads the draws over more than e^20 = 5e8 times the median "
                         "either way; allowed: 0 <= log_std <= 20")
    return Distribution(path, "lognorm", (("s", s), ("loc", 0.0), ("scale", median)))


def _grid(path, where, t):
    if "values" in t:
        if any(k in t for k in ("start", "stop", "num")):
            raise ValueError(f"{where}: give values, or start, stop and num, not both")
        vals = t["values"]
        if not isinstance(vals, list) or not vals:
            raise ValueError(f"{where}.values must be a non-empty list of numbers")
        return Distribution(path, "grid", values=tuple(_num(where, "values", v) for v in vals))
    if not all(k in t for k in ("start", "stop", "num")):
        raise ValueError(f"{where}: grid needs values = [...] or start, stop and num")
    num = t["num"]
    if isinstance(num, bool) or not isinstance(num, int) or not 1 <= num <= 1_000_000:
        raise ValueError(f"{where}.num must be an integer in [1, 1000000], got {brief(num)}")
    return Distribution(path, "grid", values=tuple(np.linspace(_num(where, "start", t["start"]),
                                                               _num(where, "stop", t["stop"]), num).tolist()))


def _scipy(path, where, family, t):
    names = family_parameters(family)
    allowed = ("distribution",) + names + ("low", "high")
    unknown = [k for k in t if k not in allowed]
    if unknown:
        raise ValueError(f"unknown key(s) {', '.join(map(repr, unknown))} in {where} "
                         f"(allowed for {family}: {', '.join(allowed[1:])})")
    missing = [k for k in names[:-2] if k not in t]
    if missing:
        raise ValueError(f"{where}: {family} needs its shape parameter(s) {', '.join(missing)}")
    params = tuple((k, float(t.get(k, 0.0 if k == "loc" else 1.0))) for k in names)
    if dict(params)["scale"] <= 0:
        raise ValueError(f"{where}: scale must be > 0, got {brief(dict(params)['scale'])}")
    return Distribution(path, family, params, t.get("low", -math.inf), t.get("high", math.inf))


def _distribution(path: str, table, nominal: float) -> Distribution:
    where = f'[uncertainty."{path}"]'
    if not isinstance(table, dict):
        raise ValueError(f"{where} must be a table with a distribution key")
    kind = table.get("distribution")
    if not isinstance(kind, str) or (kind not in _KEYS and kind not in continuous_families()):
        raise ValueError(f"{where}: distribution must be one of {', '.join(_KEYS)} or a continuous family of "
                         f"scipy.stats (norm, lognorm, gamma, beta, ...), got {brief(kind)}")
    if kind in _KEYS:
        unknown = [k for k in table if k not in _KEYS[kind]]
        if unknown:
            raise ValueError(f"unknown key(s) {', '.join(map(repr, unknown))} in {where} "
                             f"(allowed for {kind}: {', '.join(_KEYS[kind][1:])})")
    t = {k: (_num(where, k, v) if k not in ("distribution", "values", "num") else v) for k, v in table.items()}
    if kind in ("normal", "truncnormal"):
        return _normal(path, where, t, nominal, kind)
    if kind == "uniform":
        return _uniform(path, where, t, nominal)
    if kind == "lognormal":
        return _lognormal(path, where, t, nominal)
    if kind == "grid":
        return _grid(path, where, t)
    return _scipy(path, where, kind, t)


def parse_uncertainty(table, vehicle, op, actuators=()) -> UncertaintySpec:
    """An :class:`UncertaintySpec` from the ``[uncertainty]`` table (as parsed from TOML).

    Parameters
    ----------
    table : dict
        ``{path: {distribution = ..., ...}}``, plus ``correlation``.
    vehicle, op : Vehicle, OperatingPoint
        The nominal model (default means and medians; checks the paths).
    actuators : tuple of Actuator, optional
        The nominal ``[actuators]``, for the ``actuators.*`` paths.

    Examples
    --------
    >>> from supercav.vehicle import preset
    >>> v, op = preset("paper")
    >>> spec = parse_uncertainty({"mass.mass": {"distribution": "normal", "rel_std": 0.05}}, v, op)
    >>> spec.paths, spec.distributions[0].family
    (('mass.mass',), 'norm')
    """
    if not isinstance(table, dict):
        raise ValueError("[uncertainty] must be a table of parameter tables")
    dists = []
    corr = table.get("correlation")
    correlated, matrix = (), ()
    if corr is not None:
        if not isinstance(corr, dict) or set(corr) != {"parameters", "matrix"}:
            raise ValueError("[uncertainty.correlation] needs exactly parameters = [...] and matrix = [[...], ...]")
        ps, mx = corr["parameters"], corr["matrix"]
        if not isinstance(ps, list) or not all(isinstance(x, str) for x in ps) or len(ps) < 2:
            raise ValueError("[uncertainty.correlation].parameters must list at least two parameter names")
        if not isinstance(mx, list) or not all(isinstance(r, list) for r in mx):
            raise ValueError("[uncertainty.correlation].matrix must be a list of rows")
        correlated = tuple(ps)
        matrix = tuple(tuple(_num("[uncertainty.correlation]", "matrix", v) for v in r) for r in mx)
    for path, sub in table.items():
        if path == "correlation":
            continue
        if "." not in path:
            hint = ' (quote the dotted name: [uncertainty."section.field"])' if isinstance(sub, dict) else ""
            raise ValueError(f"unknown parameter {brief(path)} in [uncertainty]{hint}")
        if path == "fins.area":
            raise ValueError("unknown parameter 'fins.area': the planform area chord * span of one fin is "
                             "'fins.planform_area' (the fin force uses the immersed area, which follows the cavity)")
        dists.append(_distribution(path, sub, nominal_value(vehicle, op, path, actuators)))
    paths = [d.path for d in dists]
    if "fins.planform_area" in paths and ("fins.chord" in paths or "fins.span" in paths):
        raise ValueError("[uncertainty]: fins.planform_area (chord and span scaled together) cannot vary together "
                         "with fins.chord or fins.span")
    seen: dict = {}
    for path in paths:
        if is_actuator_path(path):
            field, inputs = actuator_target(path)
            for j in inputs:
                if (field, j) in seen:
                    raise ValueError(f"[uncertainty]: {path} and {seen[(field, j)]} both set the {field} of "
                                     f"{ACTUATOR_INPUTS[j]}")
                seen[(field, j)] = path
    return UncertaintySpec(tuple(dists), correlated, matrix)


def parse_montecarlo(table) -> MonteCarloSettings:
    """:class:`MonteCarloSettings` from the ``[montecarlo]`` table."""
    if not isinstance(table, dict):
        raise ValueError("[montecarlo] must be a table")
    allowed = [f.name for f in dataclasses.fields(MonteCarloSettings)]
    unknown = [k for k in table if k not in allowed]
    if unknown:
        raise ValueError(f"unknown key(s) {', '.join(map(brief, unknown))} in [montecarlo] "
                         f"(allowed: {', '.join(allowed)})")
    kw = dict(table)
    if "chunk_size" in kw and isinstance(kw["chunk_size"], int) and not isinstance(kw["chunk_size"], bool) \
            and kw["chunk_size"] > 10_000_000:
        raise ValueError(f"[montecarlo].chunk_size = {kw['chunk_size']} is beyond 10,000,000 samples per chunk: "
                         "a chunk is held in memory (about 1 kB per sample); allowed: 1 to 10,000,000")
    for key, (lo, hi, unit, why) in _MC_RANGES.items():
        v = kw.get(key)
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not v < math.inf:
            continue  # absent, not a number or not finite: MonteCarloSettings says so
        if v > hi or (v < lo and key == "nonlinear_t_end" and v > 0):  # the lower bounds: MonteCarloSettings
            raise ValueError(f"[montecarlo].{key} must be in [{lo:g}, {hi:g}] [{unit}] ({why}), got {brief(v)}")
    t_end, dt = kw.get("nonlinear_t_end", 1.0), kw.get("nonlinear_dt")
    if isinstance(dt, (int, float)) and isinstance(t_end, (int, float)) and not isinstance(dt, bool) and dt > 0 \
            and (dt > t_end or t_end / dt > 1e8):
        raise ValueError(f"[montecarlo].nonlinear_dt must be <= nonlinear_t_end = {t_end:g} s and give at most 1e8 "
                         f"steps (>= {t_end / 1e8:.3g} s), got {brief(dt)}")
    return MonteCarloSettings(**kw)


#: Ranges of the numbers of ``[montecarlo]``: (low, high, unit, reason); the settings check the rest.
_MC_RANGES = {
    "nonlinear_t_end": (1e-6, MAX_T_END_S, "s", "an hour of vehicle time per sample at most; the runs judge a transient"),
    "nonlinear_dt": (1e-9, 1.0, "s", "a Runge-Kutta step between 1 ns and 1 s"),
    "nonlinear_dt_growth": (1.0, 2.0, "-", "each step at most twice the last keeps RK4 accurate"),
    "nonlinear_dt_max_factor": (1.0, 1e6, "-", "the largest step over the first"),
    "nonlinear_hold_steps": (0, 10**8, "steps", "at most 1e8 steps of nonlinear_dt"),
    "step_samples": (16, 10**6, "samples", "the step response of every sample is held in memory"),
}


def toml_value(v) -> str:
    """A TOML literal of a string, bool, int, float (``inf`` included) or list (the writer of every section)."""
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    f = float(v)
    if math.isinf(f):
        return "inf" if f > 0 else "-inf"
    return repr(f)


def dumps_uncertainty(spec: UncertaintySpec) -> list:
    """TOML lines of an :class:`UncertaintySpec` (each distribution in its scipy form)."""
    lines = []
    for d in spec.distributions:
        lines.append(f'[uncertainty."{d.path}"]')
        if d.family == "constant":
            v = d.params[0][1]
            lines += ['distribution = "normal"', f"mean = {toml_value(v)}", "std = 0.0"]
            if d.low > -math.inf or d.high < math.inf:
                lines[-3] = 'distribution = "truncnormal"'
                lines += [f"low = {toml_value(d.low)}"] if d.low > -math.inf else []
                lines += [f"high = {toml_value(d.high)}"] if d.high < math.inf else []
        else:
            for k, v in d.describe().items():
                lines.append(f"{k} = {toml_value(v)}")
        lines.append("")
    if spec.correlated:
        lines += ["[uncertainty.correlation]", f"parameters = {toml_value(list(spec.correlated))}",
                  f"matrix = [{', '.join(toml_value(list(r)) for r in spec.correlation)}]", ""]
    return lines


def dumps_montecarlo(settings: MonteCarloSettings) -> list:
    """TOML lines of :class:`MonteCarloSettings` (every field)."""
    lines = ["[montecarlo]"]
    for f in dataclasses.fields(MonteCarloSettings):
        v = getattr(settings, f.name)
        if v is None:
            continue
        lines.append(f"{f.name} = {toml_value(list(v) if isinstance(v, tuple) else v)}")
    return lines + [""]

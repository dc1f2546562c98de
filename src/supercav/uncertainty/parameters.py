"""Parameter paths of the uncertain parameters and applying a draw to the vehicle (:mod:`supercav.uncertainty`)."""

from __future__ import annotations

import dataclasses

import numpy as np

from supercav._validate import brief, require
from supercav.vehicle import Body, Cavitator, Fins, MassProperties, OperatingPoint, Water

__all__ = ["parameter_paths", "nominal_value", "apply_values", "apply_actuators", "actuator_overrides",
           "check_actuator_values", "is_actuator_path", "actuator_target", "ACTUATOR_INPUTS", "ACTUATOR_FIELDS"]

#: Inputs of ``[actuators]`` (the order of :data:`supercav.eom.INPUT_NAMES`) and their uncertain fields, with units.
ACTUATOR_INPUTS = ("delta_c", "delta_f")
ACTUATOR_FIELDS = {"deflection_limit": "rad", "rate_limit": "rad/s", "time_constant": "s"}

_SECTION_CLASSES = {"operating_point": OperatingPoint, "cavitator": Cavitator, "body": Body, "fins": Fins,
                    "mass": MassProperties, "water": Water}
_VEHICLE_FIELD = {"cavitator": "cavitator", "body": "body", "fins": "fins", "mass": "mass", "water": "water",
                  "cavity": "cavity"}


def _float_fields(cls) -> tuple:
    out = []
    for f in dataclasses.fields(cls):
        if f.init and ("float" in str(f.type)) and f.name != "count":
            out.append(f.name)
    return tuple(out)


def _section_fields(section: str, vehicle) -> tuple:
    if section == "cavity":
        return tuple(f.name for f in dataclasses.fields(vehicle.cavity))
    names = _float_fields(_SECTION_CLASSES[section])
    return names + (("planform_area",) if section == "fins" else ())


def parameter_paths(vehicle, op, actuators=()) -> tuple:
    """All dotted paths that may vary for this vehicle (nominal value set and numeric)."""
    out = []
    for sec in list(_SECTION_CLASSES) + ["cavity"]:
        for name in _section_fields(sec, vehicle):
            try:
                nominal_value(vehicle, op, f"{sec}.{name}", actuators)
            except ValueError:
                continue
            out.append(f"{sec}.{name}")
    for path in [f"actuators.{i}.{f}" for i in ACTUATOR_INPUTS for f in ACTUATOR_FIELDS] + \
            [f"actuators.{f}" for f in ACTUATOR_FIELDS]:
        try:
            nominal_value(vehicle, op, path, actuators)
        except ValueError:
            continue
        out.append(path)
    return tuple(out)


def is_actuator_path(path: str) -> bool:
    """True for the ``actuators.*`` paths (they act on the ``--nonlinear`` runs only)."""
    return path.partition(".")[0] == "actuators"


def actuator_target(path: str) -> tuple:
    """``(field, inputs)`` of an ``actuators.*`` path: the field name and the input indices it sets."""
    parts = path.split(".")[1:]
    if len(parts) == 1 and parts[0] in ACTUATOR_FIELDS:
        return parts[0], tuple(range(len(ACTUATOR_INPUTS)))
    if len(parts) == 2 and parts[0] in ACTUATOR_INPUTS and parts[1] in ACTUATOR_FIELDS:
        return parts[1], (ACTUATOR_INPUTS.index(parts[0]),)
    hint = ""
    if parts and parts[-1].endswith("_deg") and parts[-1][:-4] in ACTUATOR_FIELDS:
        hint = " (no _deg variant: give the distribution in radians)"
    raise ValueError(f"unknown parameter {path!r}{hint}; actuator parameters are actuators.<field> (both inputs, "
                     f"one draw) and actuators.<input>.<field>, input in {', '.join(ACTUATOR_INPUTS)}, "
                     f"field in {', '.join(ACTUATOR_FIELDS)}")


def _actuator_nominal(actuators, path: str) -> float:
    field, inputs = actuator_target(path)
    if not actuators:
        raise ValueError(f"parameter {path!r} needs an [actuators] section with its nominal value "
                         "(the configuration has none: ideal actuators)")
    vals = []
    for j in inputs:
        v = getattr(actuators[j], field)
        if v is None or (field == "time_constant" and v == 0.0):
            what = "0 = no lag" if field == "time_constant" else "unlimited"
            raise ValueError(f"parameter {path!r} is not used by this configuration: the nominal {field} of "
                             f"{ACTUATOR_INPUTS[j]} is unset ({what}); set it in [actuators] to vary it")
        vals.append(float(v))
    if len(set(vals)) > 1:
        per = " and ".join(f"actuators.{ACTUATOR_INPUTS[j]}.{field}" for j in inputs)
        raise ValueError(f"parameter {path!r} draws one {field} for both inputs, but their nominal values differ "
                         f"({', '.join(f'{v:g}' for v in vals)}); vary {per} instead")
    return vals[0]


def nominal_value(vehicle, op, path: str, actuators=()) -> float:
    """Nominal value [parameter unit] of a dotted parameter path (module docstring).

    ``actuators``: the nominal ``[actuators]`` (one :class:`~supercav.simulate.closedloop.Actuator` per
    input, or empty), needed by the ``actuators.*`` paths only.
    """
    sec, _, name = path.partition(".")
    if sec == "actuators":
        return _actuator_nominal(actuators, path)
    if sec not in _SECTION_CLASSES and sec != "cavity" or name not in _section_fields(sec, vehicle):
        allowed = [f"{s}.{n}" for s in _SECTION_CLASSES for n in _section_fields(s, vehicle)]
        allowed += [f"cavity.{n}" for n in _section_fields("cavity", vehicle)] + ["actuators.[<input>.]<field>"]
        raise ValueError(f"unknown parameter {path!r}; uncertain parameters are {', '.join(allowed)}")
    if sec == "operating_point":
        return float(getattr(op, name))
    if path == "fins.planform_area":
        if vehicle.components.fins != "paper" or vehicle.fins.chord is None or vehicle.fins.span is None:
            raise ValueError("parameter 'fins.planform_area' (chord * span of one fin) needs the 'paper' fin model "
                             f"with a chord and a span; this vehicle has the {vehicle.components.fins!r} fin model "
                             "without them (the benchmark fin force scales with fins.effectiveness: vary that)")
        return float(vehicle.fins.chord * vehicle.fins.span)
    val = getattr(getattr(vehicle, _VEHICLE_FIELD[sec]), name)
    if val is None:
        raise ValueError(f"parameter {path!r} is not used by this vehicle (its nominal value is unset)")
    return float(val)


def apply_values(vehicle, op, values: dict):
    """The perturbed ``(vehicle, op)``: :func:`dataclasses.replace` of the named fields.

    ``values`` maps paths to numbers (one vehicle) or arrays over samples (N vehicles at once: the
    dataclasses then hold arrays, checked element by element; inside
    :func:`supercav._validate.collecting` every bad sample is recorded with its reason).
    ``fins.planform_area`` scales the chord and the span of the nominal ``vehicle`` by one factor
    ``sqrt(S / (chord * span))`` (fixed aspect ratio).  The ``actuators.*`` paths are not part of the
    vehicle and are ignored here (:func:`apply_actuators`).
    """
    groups: dict = {}
    for path, v in values.items():
        sec, _, name = path.partition(".")
        if sec == "actuators":
            continue
        groups.setdefault(sec, {})[name] = v if isinstance(v, np.ndarray) and v.ndim else float(v)
    fins = groups.get("fins", {})
    if "planform_area" in fins:
        area = fins.pop("planform_area")
        if "chord" in fins or "span" in fins:
            raise ValueError("fins.planform_area cannot vary together with fins.chord or fins.span")
        c0, s0 = vehicle.fins.chord, vehicle.fins.span
        if c0 is None or s0 is None:
            raise ValueError("fins.planform_area needs the fin chord and span of the 'paper' fin model")
        a = np.asarray(area, dtype=float)
        require(~(np.isfinite(a) & (a > 0)), lambda i: (
            f"fins.planform_area must be > 0 [m^2], got {brief(float(a if i is None else a.reshape(-1)[i]))}"))
        k = np.sqrt(np.where(a > 0, a, np.nan) / (c0 * s0))
        k = float(k) if k.ndim == 0 else k
        fins["chord"], fins["span"] = c0 * k, s0 * k
    if "operating_point" in groups:
        op = dataclasses.replace(op, **groups.pop("operating_point"))
    if groups:
        parts = {_VEHICLE_FIELD[sec]: dataclasses.replace(getattr(vehicle, _VEHICLE_FIELD[sec]), **kw)
                 for sec, kw in groups.items()}
        vehicle = dataclasses.replace(vehicle, **parts)
    return vehicle, op


def check_actuator_values(actuators, values: dict) -> None:
    """Check the ``actuators.*`` values (numbers or arrays): a deflection or rate limit <= 0 or a time
    constant < 0 is non-physical; ``ValueError`` naming the path, or recorded per sample inside
    :func:`supercav._validate.collecting`.  An ``actuators.*`` path without ``[actuators]`` is an error."""
    for path, v in values.items():
        if not is_actuator_path(path):
            continue
        field, _ = actuator_target(path)
        arr = np.asarray(v, dtype=float)
        unit = ACTUATOR_FIELDS[field]
        if not actuators:
            raise ValueError(f"{path}: the configuration has no [actuators]")
        if field == "time_constant":
            require(~(np.isfinite(arr) & (arr >= 0)), lambda i, p=path, a=arr, u=unit: (
                f"{p} must be >= 0 [{u}], got {brief(float(a if i is None else a.reshape(-1)[i]))}"))
        else:
            require(~(np.isfinite(arr) & (arr > 0)), lambda i, p=path, a=arr, u=unit: (
                f"{p} must be > 0 [{u}], got {brief(float(a if i is None else a.reshape(-1)[i]))}"))


def apply_actuators(actuators, values: dict) -> tuple:
    """The perturbed actuators of one sample: the nominal ``actuators`` with its ``actuators.*`` values.

    Parameters
    ----------
    actuators : tuple of Actuator
        Nominal ``[actuators]``, one per input (empty: none; then no ``actuators.*`` path may vary).
    values : dict
        ``{path: number}``; the paths other than ``actuators.*`` are ignored.

    Raises
    ------
    ValueError
        A drawn deflection or rate limit <= 0, a time constant < 0 (:func:`check_actuator_values`).
    """
    check_actuator_values(actuators, values)
    acts = list(actuators)
    for path, v in values.items():
        if is_actuator_path(path):
            field, inputs = actuator_target(path)
            for j in inputs:
                acts[j] = dataclasses.replace(acts[j], **{field: float(v)})
    return tuple(acts)


def actuator_overrides(values: dict) -> dict:
    """Per-sample actuator arrays ``{field: [array or None per input]}`` of the ``actuators.*`` values.

    Examples
    --------
    >>> ov = actuator_overrides({"actuators.deflection_limit": np.array([0.3, 0.4])})
    >>> [a.tolist() for a in ov["deflection_limit"]]
    [[0.3, 0.4], [0.3, 0.4]]
    """
    out: dict = {}
    for path, v in values.items():
        if not is_actuator_path(path):
            continue
        field, inputs = actuator_target(path)
        row = out.setdefault(field, [None] * len(ACTUATOR_INPUTS))
        for j in inputs:
            row[j] = np.asarray(v, dtype=float)
    return out

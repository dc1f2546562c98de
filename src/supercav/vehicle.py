"""Vehicle description: geometry, mass properties, cavitator, fins, water; presets.

All parameters are frozen dataclasses validated on construction (SI units,
radians).  Stations along the body are measured aft of the nose, in metres;
the body-frame coordinates used by the equations of motion (x forward from
the centre of gravity) are derived from them by :class:`Vehicle`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields, replace

import numpy as np

from supercav._validate import brief, as_value, finite, is_batch, nonnegative, positive, require
from supercav.hydro.cavity import BenchmarkCavity, CavityModel, cavity_radius
from supercav.hydro.fins import immersed_area, span_for_area
from supercav.hydro.surface import CAVITATOR_READING, DISK_CAVITATOR_READING, FIN_READING, SurfaceReading

__all__ = [
    "Water",
    "OperatingPoint",
    "Cavitator",
    "Body",
    "Fins",
    "Components",
    "MassProperties",
    "Vehicle",
    "CAVITATOR_READING",
    "FIN_READING",
    "DISK_CAVITATOR_READING",
    "PRESETS",
    "DK_DENSITY_RATIO",
    "preset",
]


@dataclass(frozen=True)
class Water:
    """Surrounding water.

    Parameters
    ----------
    density : float
        ``rho`` [kg/m^3], > 0.
    gravity : float
        ``g`` [m/s^2], > 0.
    """

    density: float = 1000.0
    gravity: float = 9.81

    def __post_init__(self):
        positive("Water", "density", self.density, "kg/m^3")
        positive("Water", "gravity", self.gravity, "m/s^2")


@dataclass(frozen=True)
class OperatingPoint:
    """Steady level flight condition.

    Parameters
    ----------
    speed : float
        Forward speed ``u_0`` [m/s], > 0.
    sigma : float
        Cavitation number [-], > 0.
    """

    speed: float
    sigma: float

    def __post_init__(self):
        positive("OperatingPoint", "speed", self.speed, "m/s")
        positive("OperatingPoint", "sigma", self.sigma, "-")


@dataclass(frozen=True)
class Cavitator:
    """Disk cavitator, [Cao2011, sec. 2.2.1].

    Parameters
    ----------
    radius : float
        ``R_n`` [m], > 0.
    station : float
        Station of the disk centre aft of the nose [m], >= 0 (0: at the nose).
    drag_coefficient : float
        ``C_x0`` of ``C = C_x0 (1 + sigma)`` in eqs. (1), (7), (8) [-]
        (0.82 for a disk, [Vlasenko2003]).
    """

    radius: float
    station: float = 0.0
    drag_coefficient: float = 0.82

    def __post_init__(self):
        positive("Cavitator", "radius", self.radius, "m")
        nonnegative("Cavitator", "station", self.station, "m")
        positive("Cavitator", "drag_coefficient", self.drag_coefficient, "-")

    @property
    def area(self):
        """Disk area ``S_c = pi R_n^2`` [m^2] of eq. (2)."""
        return math.pi * self.radius**2


@dataclass(frozen=True)
class Body:
    """Axisymmetric hull: cone over the forward third, cylinder aft [DK2003].

    Parameters
    ----------
    radius : float
        Cylinder radius ``R`` [m], > 0.
    length : float
        Overall length ``L`` [m], > 0.
    """

    radius: float
    length: float

    def __post_init__(self):
        positive("Body", "radius", self.radius, "m")
        positive("Body", "length", self.length, "m")

    @property
    def volume(self):
        """Hull volume ``(7/9) pi R^2 L`` [m^3]: a cone over the forward third and a cylinder aft [DK2003] (the
        volume of :meth:`MassProperties.from_geometry`)."""
        return 7.0 / 9.0 * math.pi * self.radius**2 * self.length


@dataclass(frozen=True)
class Fins:
    """Pair of horizontal fins piercing the cavity, [Cao2011, sec. 2.2.2].

    Parameters
    ----------
    chord : float or None
        Fin chord [m], > 0 (needed by the ``"paper"`` fin model).
    span : float or None
        Radial span from the body surface to the tip [m], > 0 (``"paper"`` fin model).
    distance : float
        Distance of the fins aft of the cavitator [m], > 0 (the paper: 1.2 m).
    count : int
        Number of fins whose force acts in the pitch plane, >= 1.
    effectiveness : float or None
        Fin effectiveness ``n`` relative to the cavitator, > 0 (needed by the
        ``"benchmark"`` fin model [DK2003]: the benchmark uses 0.5).
    """

    chord: float | None = None
    span: float | None = None
    distance: float | None = None
    count: int = 2
    effectiveness: float | None = None

    def __post_init__(self):
        if self.distance is None:
            raise ValueError("Fins.distance is required [m aft of the cavitator]")
        for name in ("chord", "span"):
            if getattr(self, name) is not None:
                positive("Fins", name, getattr(self, name), "m")
        positive("Fins", "distance", self.distance, "m")
        if self.effectiveness is not None:
            positive("Fins", "effectiveness", self.effectiveness, "-")
        if isinstance(self.count, bool) or not isinstance(self.count, int) or self.count < 1:
            raise ValueError(f"Fins.count must be an integer >= 1, got {brief(self.count)}")

    @property
    def planform_area(self):
        """Planform area ``chord * span`` of one fin [m^2] (``"paper"`` fins), or None without chord and span."""
        if self.chord is None or self.span is None:
            return None
        return self.chord * self.span


_CHOICES = {
    "cavitator": ("paper", "linear", "linear-v2"),
    "fins": ("paper", "benchmark"),
    "planing": ("none", "benchmark"),
    "speed": ("dynamic", "constant"),
    "kinematics": ("exact", "small-angle"),
    "reference": ("cg", "cavitator"),
}


@dataclass(frozen=True)
class Components:
    """Which model of each part a vehicle uses; the presets are two compositions of these.

    Parameters
    ----------
    cavitator : {"paper", "linear", "linear-v2"}
        ``"paper"``: eqs. (1)-(3) of [Cao2011] with ``Vehicle.cavitator_reading``;
        ``"linear"``: the benchmark's ``C_x0 (1+sigma) q S (w/V + delta_c)`` [DK2003] as reconstructed
        here (V1); ``"linear-v2"``: without the incidence term ``w/V`` (a disk normal to the body axis).
    fins : {"paper", "benchmark"}
        ``"paper"``: eqs. (7)-(9), immersed area from the cavity at the fins;
        ``"benchmark"``: ``n`` times the linear cavitator force at the fins.
    planing : {"none", "benchmark"}
        Tail planing on the cavity wall (:mod:`supercav.hydro.planing`).
    speed : {"dynamic", "constant"}
        ``"dynamic"``: states ``(u, w, q, theta, z)`` with a trim thrust;
        ``"constant"``: states ``(z, theta, w, q)`` at ``u = u_0``.
    kinematics : {"exact", "small-angle"}
        Gravity and depth rate with ``sin/cos theta`` or with ``theta`` small
        (the benchmark: ``dz/dt = w - V theta``, gravity ``g`` along body z).
    reference : {"cg", "cavitator"}
        Point whose heave velocity is the state ``w`` (and whose depth is ``z``).
    cavity_memory : bool
        Planing from the delayed cavity: the section at the transom was formed
        by the cavitator ``L_t / V`` earlier (a delay model, simulated with its history).
    """

    cavitator: str = "paper"
    fins: str = "paper"
    planing: str = "none"
    speed: str = "dynamic"
    kinematics: str = "exact"
    reference: str = "cg"
    cavity_memory: bool = False

    def __post_init__(self):
        for name, allowed in _CHOICES.items():
            if getattr(self, name) not in allowed:
                raise ValueError(f"Components.{name} must be one of {', '.join(allowed)}; "
                                 f"got {brief(getattr(self, name))}")
        if not isinstance(self.cavity_memory, bool):
            raise ValueError(f"Components.cavity_memory must be true or false, got {brief(self.cavity_memory)}")
        if self.cavity_memory and self.planing == "none":
            raise ValueError("Components.cavity_memory needs a planing model (it only changes the planing force)")


@dataclass(frozen=True)
class MassProperties:
    """Rigid-body mass properties.

    Parameters
    ----------
    mass : float
        ``m`` [kg], > 0.
    pitch_inertia : float
        ``I_y`` about the centre of gravity [kg m^2], > 0.
    cg_station : float
        Centre of gravity aft of the nose [m].
    """

    mass: float
    pitch_inertia: float
    cg_station: float

    def __post_init__(self):
        positive("MassProperties", "mass", self.mass, "kg")
        positive("MassProperties", "pitch_inertia", self.pitch_inertia, "kg m^2")
        finite("MassProperties", "cg_station", self.cg_station, "m")

    @classmethod
    def from_geometry(cls, body: Body, density_ratio: float, water: Water = Water()) -> "MassProperties":
        """Uniform cone (forward third) + cylinder (aft two thirds), [DK2003].

        Parameters
        ----------
        body : Body
            Hull radius and length.
        density_ratio : float
            Body density over water density [-], > 0 (the benchmark uses 2).
        water : Water
            Supplies the water density.

        Returns
        -------
        MassProperties

        Notes
        -----
        With ``rho_b = density_ratio * rho`` and the cone apex at the nose,
        ``m = (7/9) pi R^2 L rho_b``, ``x_cg = 17 L / 28`` aft of the nose and
        ``I_nose = pi R^2 L rho_b (11 R^2/60 + 133 L^2/405)`` (the entries of the
        benchmark's mass matrix), ``I_y = I_nose - m x_cg^2``.

        Examples
        --------
        >>> mp = MassProperties.from_geometry(Body(0.05, 1.8), 2.0)
        >>> round(mp.cg_station, 6)
        1.092857
        """
        positive("MassProperties", "density_ratio", density_ratio, "-")
        r, length = body.radius, body.length
        scale = math.pi * r**2 * length * density_ratio * water.density
        mass = 7.0 / 9.0 * scale
        x_cg = 17.0 * length / 28.0
        i_nose = scale * (11.0 * r**2 / 60.0 + 133.0 * length**2 / 405.0)
        return cls(mass=mass, pitch_inertia=i_nose - mass * x_cg**2, cg_station=x_cg)


@dataclass(frozen=True)
class Vehicle:
    """A supercavitating vehicle in the pitch plane.

    Parameters
    ----------
    cavitator, body, fins, mass : see their classes.
    water : Water
    cavity : CavityModel or BenchmarkCavity
        Cavity formulas: [Cao2011] eqs. (4)-(5) or the benchmark's.
    cavitator_reading, fin_reading : SurfaceReading
        Readings of eqs. (1)-(3) and (7)-(9) for the ``"paper"`` force models
        (the linear benchmark forces have one reading: a positive deflection
        gives an upward force); the defaults are the ones identified from the
        paper (:data:`CAVITATOR_READING`, :data:`FIN_READING`).
    components : Components
        Which model of each part to use (default: the paper's).
    """

    cavitator: Cavitator
    body: Body
    fins: Fins
    mass: MassProperties
    water: Water = field(default_factory=Water)
    cavity: CavityModel = field(default_factory=CavityModel)
    cavitator_reading: SurfaceReading = CAVITATOR_READING
    fin_reading: SurfaceReading = FIN_READING
    components: Components = field(default_factory=Components)

    def __post_init__(self):
        for name, cls in (("cavitator", Cavitator), ("body", Body), ("fins", Fins),
                          ("mass", MassProperties), ("water", Water), ("cavity", (CavityModel, BenchmarkCavity)),
                          ("cavitator_reading", SurfaceReading), ("fin_reading", SurfaceReading),
                          ("components", Components)):
            if not isinstance(getattr(self, name), cls):
                names = " or ".join(c.__name__ for c in (cls if isinstance(cls, tuple) else (cls,)))
                raise TypeError(f"Vehicle.{name} must be a {names}")
        if self.components.fins == "paper" and (self.fins.chord is None or self.fins.span is None):
            raise ValueError("the 'paper' fin model needs Fins.chord and Fins.span [m]")
        if self.components.fins == "benchmark" and self.fins.effectiveness is None:
            raise ValueError("the 'benchmark' fin model needs Fins.effectiveness (n, e.g. 0.5)")
        rn, R, L = self.cavitator.radius, self.body.radius, self.body.length
        s_c, s_f, s_cg = self.cavitator.station, self.fin_station, self.mass.cg_station
        require(np.asarray(rn) >= R, lambda i: (
            f"cavitator radius Rn = {_at(rn, i)} m must be smaller than the body radius R = {_at(R, i)} m"))
        require(np.asarray(s_c) >= L, lambda i: (
            f"Cavitator.station = {_at(s_c, i)} m lies beyond the body length {_at(L, i)} m"))
        require(np.asarray(s_f) > L, lambda i: (
            f"fins at {_at(s_f, i)} m aft of the nose (Fins.distance = {_at(self.fins.distance, i)} m)"
            f" lie beyond the body length {_at(L, i)} m"))
        require(~((np.asarray(s_c) < s_cg) & (np.asarray(s_cg) < L)), lambda i: (
            f"MassProperties.cg_station = {_at(s_cg, i)} m must lie between the cavitator"
            f" ({_at(s_c, i)} m) and the tail ({_at(L, i)} m)"))

    @property
    def n_samples(self) -> int | None:
        """Number of vehicles N when some parameter is an array over samples, else None."""
        for part in (self.cavitator, self.body, self.fins, self.mass, self.water, self.cavity):
            for f in fields(part):
                v = getattr(part, f.name)
                if is_batch(v):
                    return int(v.shape[0])
        return None

    @property
    def fin_station(self) -> float:
        """Fin station aft of the nose [m]."""
        return self.cavitator.station + self.fins.distance

    @property
    def x_cavitator(self) -> float:
        """Body-frame x of the cavitator from the CG [m], positive forward."""
        return self.mass.cg_station - self.cavitator.station

    @property
    def x_fin(self) -> float:
        """Body-frame x of the fins from the CG [m], positive forward (negative: aft)."""
        return self.mass.cg_station - self.fin_station

    def without_cavity_memory(self) -> "Vehicle":
        """The same vehicle with the instantaneous cavity (for trim, linearization and designs)."""
        if not self.components.cavity_memory:
            return self
        return replace(self, components=replace(self.components, cavity_memory=False))

    @property
    def transom_distance(self) -> float:
        """Distance from the cavitator to the transom ``L_t`` [m]."""
        return self.body.length - self.cavitator.station

    @property
    def x_transom(self) -> float:
        """Body-frame x of the transom from the CG [m] (negative)."""
        return self.mass.cg_station - self.body.length

    def cavity_radius_at(self, distance, sigma):
        """Cavity radius [m] at ``distance`` [m] aft of the cavitator (numbers or arrays over samples)."""
        return as_value(cavity_radius(distance, self.cavitator.radius, sigma, self.cavity,
                                      self.cavitator.drag_coefficient))

    def cavity_radius_at_fins(self, sigma):
        """Cavity radius at the fin station [m], eq. (4)."""
        return self.cavity_radius_at(self.fins.distance, sigma)

    def fin_immersed_area(self, sigma):
        """Immersed (wetted) area of the ``"paper"`` fins, eq. (6) [m^2]: the part of the fins outside
        the cavity at the fin station (:func:`supercav.hydro.fins.immersed_area`)."""
        return as_value(immersed_area(self.fins.count, self.fins.chord, self.body.radius, self.fins.span,
                                      self.cavity_radius_at_fins(sigma)))

    def fin_reference_area(self, sigma):
        """Reference area ``S`` of the fin force [m^2]: the immersed area of eq. (6) (``"paper"``
        fins, :meth:`fin_immersed_area`) or ``n S_c``, the effectiveness times the cavitator's disk
        area (``"benchmark"`` fins [DK2003]).  Not the planform area of a fin (:attr:`Fins.planform_area`)."""
        if self.components.fins == "benchmark":
            return self.fins.effectiveness * self.cavitator.area
        return self.fin_immersed_area(sigma)


# ---------------------------------------------------------------------------
# Presets
# ---------------------------------------------------------------------------

#: Body/water density ratio of the Dzielski-Kurdila benchmark [DK2003].
DK_DENSITY_RATIO = 2.0
#: Paper operating point [Cao2011, sec. 4]: u0 = 124 m/s, sigma = 0.02.
PAPER_OPERATING_POINT = OperatingPoint(speed=124.0, sigma=0.02)
#: Identified by :func:`supercav.jobs.identify.identify` from the printed A, B (33)-(34) with the fins 1.2 m
#: aft of the cavitator: the best reading (cavitator eq. 3, fins eq. 9, body frame), expanded about zero
#: deflection and incidence, with A22 left out (the outlier); regenerate with ``supercav identify``.
PAPER_IDENTIFIED = {
    "mass_kg": 5.941079329636265,
    "pitch_inertia_kg_m2": 0.5236988282905768,
    "cg_station_m": 1.0928996699357707,
    "fin_immersed_area_m2": 5.896293657814001e-04,
}
#: Assumed fin chord of the preset [m]: only the immersed area is identifiable.
PAPER_FIN_CHORD = 0.02


def _at(value, i):
    """Sample ``i`` of a value that may be an array over samples, for messages."""
    return value if i is None or np.ndim(value) == 0 else np.asarray(value).reshape(-1)[i]


def _paper() -> tuple[Vehicle, OperatingPoint]:
    ident = PAPER_IDENTIFIED
    op = PAPER_OPERATING_POINT
    cavitator = Cavitator(radius=0.0191, station=0.0, drag_coefficient=0.82)
    body = Body(radius=0.05808, length=1.80)
    distance, count = 1.2, 2
    rcav = float(cavity_radius(distance, cavitator.radius, op.sigma))
    span = span_for_area(ident["fin_immersed_area_m2"], count, PAPER_FIN_CHORD, body.radius, rcav)
    vehicle = Vehicle(
        cavitator=cavitator,
        body=body,
        fins=Fins(chord=PAPER_FIN_CHORD, span=span, distance=distance, count=count),
        mass=MassProperties(mass=ident["mass_kg"], pitch_inertia=ident["pitch_inertia_kg_m2"],
                            cg_station=ident["cg_station_m"]),
        water=Water(density=1000.0, gravity=9.81),
    )
    return vehicle, op


#: Benchmark operating point [DK2003] as adopted here: V = 75 m/s, sigma = 0.03.
DK_OPERATING_POINT = OperatingPoint(speed=75.0, sigma=0.03)
#: The benchmark composition: linear cavitator and fins, its cavity, planing, constant speed,
#: small-angle kinematics, states (z, theta, w, q) with w the heave velocity at the cavitator.
DK_COMPONENTS = Components(cavitator="linear", fins="benchmark", planing="benchmark", speed="constant",
                           kinematics="small-angle", reference="cavitator")


#: The benchmark hull [DK2003]: radius 0.0508 m (2 in), length 1.8 m.
DK_BODY = Body(radius=0.0508, length=1.8)


def _dk2003() -> tuple[Vehicle, OperatingPoint]:
    body = DK_BODY
    water = Water(density=1000.0, gravity=9.81)
    vehicle = Vehicle(
        cavitator=Cavitator(radius=0.0191, station=0.0, drag_coefficient=0.82),
        body=body,
        fins=Fins(distance=body.length, effectiveness=0.5),
        mass=MassProperties.from_geometry(body, DK_DENSITY_RATIO, water),
        water=water,
        cavity=BenchmarkCavity(),
        components=DK_COMPONENTS,
    )
    return vehicle, DK_OPERATING_POINT


PRESETS = {"paper": _paper, "dk2003": _dk2003}


def preset(name: str) -> tuple[Vehicle, OperatingPoint]:
    """Return ``(vehicle, operating_point)`` of a built-in preset.

    Parameters
    ----------
    name : str
        ``"paper"``: [Cao2011] with the parameters the paper does not print
        identified from its matrices (33)-(34); ``"dk2003"``: the Dzielski-Kurdila
        benchmark with planing [DK2003].

    Examples
    --------
    >>> v, op = preset("paper")
    >>> op.speed
    124.0
    """
    try:
        return PRESETS[name]()
    except KeyError:
        raise ValueError(f"unknown preset {brief(name)}; available: {', '.join(sorted(PRESETS))}") from None

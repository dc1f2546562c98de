"""Vehicle dataclasses, mass properties and presets."""

import dataclasses
import math

import numpy as np
import pytest

from supercav.hydro.fins import immersed_area, immersed_span, span_for_area
from supercav.vehicle import (PAPER_IDENTIFIED, Body, Cavitator, Components, Fins, MassProperties, OperatingPoint,
                              Vehicle, Water, preset)

TRAPZ = getattr(np, "trapezoid", None) or np.trapz


def test_dk_mass_properties_against_slice_integration():
    # integrate the cone (apex at the nose, forward third) + cylinder in 200k slices, independently
    body, ratio = Body(radius=0.0508, length=1.8), 2.0
    mp = MassProperties.from_geometry(body, ratio)
    s = np.linspace(0, body.length, 200_001)
    r = np.where(s < body.length / 3, body.radius * s / (body.length / 3), body.radius)
    rho = ratio * 1000.0
    dm = rho * math.pi * r**2  # mass per metre
    mass = TRAPZ(dm, s)
    cg = TRAPZ(dm * s, s) / mass
    # slice inertia about its own diameter (r^2/4 per unit mass) + parallel axis to the CG
    iy = TRAPZ(dm * (r**2 / 4 + (s - cg) ** 2), s)
    assert mp.mass == pytest.approx(mass, rel=1e-8)  # trapezoid error ~ (ds)^2
    assert mp.cg_station == pytest.approx(cg, rel=1e-8)
    assert mp.pitch_inertia == pytest.approx(iy, rel=1e-7)
    assert mp.cg_station == pytest.approx(17 * 1.8 / 28, rel=1e-12)  # closed form 17L/28


def test_fin_immersion_by_hand():
    assert immersed_span(0.05, 0.08, 0.11) == pytest.approx(0.02, rel=1e-12)
    assert immersed_span(0.05, 0.05, 0.11) == 0.0  # tip inside the cavity
    assert immersed_area(2, 0.02, 0.05, 0.08, 0.11) == pytest.approx(8e-4, rel=1e-12)
    s = span_for_area(3e-4, 2, 0.015, 0.05, 0.11)
    assert immersed_area(2, 0.015, 0.05, s, 0.11) == pytest.approx(3e-4, rel=1e-12)


def test_paper_preset_geometry(paper):
    v, op = paper
    assert (op.speed, op.sigma) == (124.0, 0.02)  # [Cao2011, sec. 4]
    assert (v.cavitator.radius, v.body.radius, v.body.length, v.fins.distance) == (0.0191, 0.05808, 1.8, 1.2)
    assert v.fin_reference_area(op.sigma) == pytest.approx(PAPER_IDENTIFIED["fin_immersed_area_m2"], rel=1e-12)
    assert v.x_cavitator - v.x_fin == pytest.approx(1.2, rel=1e-12)
    with pytest.raises(ValueError, match="unknown preset"):
        preset("nope")


GOOD = dict(cavitator=Cavitator(radius=0.02), body=Body(radius=0.05, length=1.8),
            fins=Fins(chord=0.02, span=0.08, distance=1.2), mass=MassProperties(6.0, 0.5, 1.0))


@pytest.mark.parametrize("make, match", [
    (lambda: Body(radius=0.0, length=1.8), "Body.radius must be > 0"),
    (lambda: Body(radius=0.05, length=-1.0), "Body.length must be > 0"),
    (lambda: Cavitator(radius=-0.01), "Cavitator.radius"),
    (lambda: Fins(chord=0.02, span=0.0, distance=1.2), "Fins.span"),
    (lambda: Fins(chord=0.02, span=0.1, distance=1.2, count=0), "Fins.count"),
    (lambda: MassProperties(mass=0.0, pitch_inertia=1.0, cg_station=1.0), "MassProperties.mass"),
    (lambda: OperatingPoint(speed=100.0, sigma=0.0), "sigma must be > 0"),
    (lambda: OperatingPoint(speed=100.0, sigma=-0.1), "sigma must be > 0"),
    (lambda: OperatingPoint(speed=float("nan"), sigma=0.02), "speed must be finite"),
    (lambda: OperatingPoint(speed=float("inf"), sigma=0.02), "speed must be finite"),
    (lambda: Water(density=float("nan")), "Water.density"),
    (lambda: MassProperties.from_geometry(Body(0.05, 1.8), -2.0), "density_ratio"),
    (lambda: Vehicle(**{**GOOD, "cavitator": Cavitator(radius=0.05)}), "smaller than the body radius"),
    (lambda: Vehicle(**{**GOOD, "fins": Fins(chord=0.02, span=0.08, distance=2.0)}), "beyond the body length"),
    (lambda: Vehicle(**{**GOOD, "mass": MassProperties(6.0, 0.5, 2.5)}), "cg_station"),
    (lambda: Body(radius="thin", length=1.0), "must be a real number"),
])
def test_bad_geometry_is_a_named_error(make, match):
    with pytest.raises(ValueError, match=match):
        make()


def test_frozen_and_replace():
    v = Vehicle(**GOOD)
    with pytest.raises(dataclasses.FrozenInstanceError):
        v.body = Body(0.06, 1.8)
    v2 = dataclasses.replace(v, mass=MassProperties(7.0, 0.6, 1.1))
    assert v2.mass.mass == 7.0 and v.mass.mass == 6.0


@pytest.mark.parametrize("make, message", [
    (lambda: Body(radius=0.05, length=0.0), "Body.length must be > 0 [m], got 0.0"),
    (lambda: Body(radius=-1.0, length=1.0), "Body.radius must be > 0 [m], got -1.0"),
    (lambda: Components(cavity_memory="yes"), "Components.cavity_memory must be true or false, got 'yes'"),
    (lambda: MassProperties(mass=0.0, pitch_inertia=1.0, cg_station=1.0), "MassProperties.mass must be > 0 [kg], got 0.0"),
])
def test_a_bad_value_is_refused_in_one_whole_line(make, message):
    # the whole line, unit and offending value included: the command line prints it as it is
    with pytest.raises(ValueError) as err:
        make()
    assert str(err.value) == message


def test_hull_volume_is_the_integral_of_its_profile():
    """Body.volume against the integral of pi r(x)^2 over the cone (forward third) and cylinder profile [DK2003],
    and the mass of MassProperties.from_geometry is that volume times the density."""
    import math

    from scipy.integrate import quad

    from supercav.vehicle import Body, MassProperties, Water

    b = Body(radius=0.0508, length=1.8)
    R, L = b.radius, b.length
    v, _ = quad(lambda x: math.pi * (R * min(1.0, x / (L / 3))) ** 2, 0.0, L, points=[L / 3])
    assert b.volume == pytest.approx(v, rel=1e-12)
    mp = MassProperties.from_geometry(b, 1.7, Water())
    assert mp.mass == pytest.approx(1.7 * Water().density * v, rel=1e-12)

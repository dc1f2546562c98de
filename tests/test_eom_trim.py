"""Equations of motion (12)-(13) and the trim (14)."""

import dataclasses
import subprocess
import sys

import numpy as np
import pytest

from supercav.eom import PitchModel
from supercav.trimming import TrimError, trim
from supercav.vehicle import MassProperties, OperatingPoint


def test_forces_and_moments_by_hand(paper):
    v, op = paper
    m = PitchModel(v, op)
    x = np.array([124.0, 1.5, 0.3, 0.02, 5.0])
    u = np.array([0.01, -0.02])
    ev = m.evaluate(x, u)
    # each moment is the moment of its own force about the CG: M_y = -x F_z (eqs. 10-11)
    assert ev.moment == pytest.approx(-m.x_c * ev.cavitator.fz - m.x_f * ev.fins.fz, rel=1e-14)
    g, mass, iy = v.water.gravity, v.mass.mass, v.mass.pitch_inertia
    xd = ev.xdot
    assert xd[1] == pytest.approx(ev.fz / mass + x[2] * x[0] + g * np.cos(x[3]), rel=1e-14)  # eq. (12)
    assert xd[2] == pytest.approx(ev.moment / iy, rel=1e-14)  # eq. (13), p = 0
    assert xd[3] == x[2]
    assert xd[4] == pytest.approx(-x[0] * np.sin(x[3]) + x[1] * np.cos(x[3]), rel=1e-14)
    # eq. (27): the cavitator sees w - q x_c
    assert ev.cavitator.alpha == pytest.approx(np.arctan2(1.5 - 0.3 * m.x_c, 124.0), rel=1e-14)


def test_trim_balances_weight_and_moment(paper_trim):
    tp = paper_trim
    v = tp.model.vehicle
    weight = v.mass.mass * v.water.gravity
    # eq. (14): F_0 = -m g, and zero moment; residual of the Newton solve (tol 1e-10 of the weight)
    assert tp.forces["cavitator_fz_N"] + tp.forces["fins_fz_N"] == pytest.approx(-weight, rel=1e-9)
    assert abs(tp.residual[2]) <= 1e-9 * weight * v.body.length
    assert abs(tp.residual[0]) <= 1e-9 * weight  # thrust balances drag
    # moment balance by hand: x_c F_c + x_f F_f = 0
    assert tp.model.x_c * tp.forces["cavitator_fz_N"] == pytest.approx(-tp.model.x_f * tp.forces["fins_fz_N"],
                                                                        rel=1e-8)
    assert np.all(np.abs(tp.u) < np.radians(1.0))  # small trim deflections: regression, not validation


def test_no_trim_when_fins_inside_cavity(paper):
    v, op = paper
    # tip radius R + span below the cavity radius at the fins: zero immersion, no fin force
    rc = v.cavity_radius_at_fins(op.sigma)
    inside = dataclasses.replace(v, fins=dataclasses.replace(v.fins, span=0.5 * (rc - v.body.radius)))
    m = PitchModel(inside, op)
    assert m.fin_reference_area == 0.0
    with pytest.raises(TrimError, match="not controllable by the fins"):
        trim(m)


def test_no_trim_when_too_heavy(paper):
    v, op = paper
    heavy = dataclasses.replace(v, mass=MassProperties(5e4, 5e3, v.mass.cg_station))
    with pytest.raises(TrimError, match="45 deg|did not converge|no trim"):
        trim(PitchModel(heavy, op))


def test_cavity_shorter_than_the_body_is_an_error(paper):
    v, op = paper
    with pytest.raises(ValueError, match="shorter than the body"):
        PitchModel(v, OperatingPoint(speed=124.0, sigma=0.5))


def test_bad_state_shapes(paper):
    m = PitchModel(*paper)
    with pytest.raises(ValueError, match="shape"):
        m.evaluate(np.zeros(3), np.zeros(2))
    with pytest.raises(ValueError, match="NaN or inf"):
        m.evaluate([124.0, np.nan, 0, 0, 0], [0, 0])


def test_physics_and_numerics_import_without_matplotlib():
    code = (
        "import sys; sys.modules['matplotlib'] = None\n"
        "import supercav, supercav.vehicle, supercav.hydro.cavity, supercav.hydro.surface, supercav.eom,"
        " supercav.trimming, supercav.linearization, supercav.control, supercav.simulate.linear, supercav.control.analysis,"
        " supercav.jobs.identify, supercav.io.config, supercav.jobs.reproduce\n"
        "from supercav.jobs.reproduce import run_reproduction\n"
        "print('ok')\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "ok"

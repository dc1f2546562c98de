"""The Dzielski-Kurdila benchmark composition [DK2003] as adopted in issue text, and planing."""

import dataclasses
import math
import warnings

import numpy as np
import pytest

from supercav.io.config import load_config
from supercav.eom import PitchModel
from supercav.hydro.cavity import BenchmarkCavity, cavity_radius
from supercav.hydro.planing import planing_force
from supercav.linearization import linearize
from supercav.trimming import trim
from supercav.vehicle import OperatingPoint, preset

G, MR, N, RN, R, L, V, SIG, CX0 = 9.81, 2.0, 0.5, 0.0191, 0.0508, 1.8, 75.0, 0.03, 0.82


def _literal_benchmark(x, u):
    """The benchmark equations exactly as written (states z, theta, w, q; inputs delta_c, delta_f)."""
    z, th, w, q = x
    dc, df = u
    C = 0.5 * CX0 * (1 + SIG) * (RN / R) ** 2
    M = np.array([[7 / 9, 17 * L / 36], [17 * L / 36, 11 * R**2 / 60 + 133 * L**2 / 405]])
    rk = RN * math.sqrt(CX0 * (1 + SIG) / SIG)
    lk2 = RN * (1.92 / SIG - 3)
    rc = rk * math.sqrt(1 - (1 - 4.5 * SIG / (1 + SIG)) * abs(1 - L / lk2) ** (40 / 17))
    rp = (rc - R) / R
    h = (L / R) * abs(w) / V - rp
    fp = 0.0 if h <= 0 else -V**2 * (1 - (rp / (h + rp)) ** 2) * (1 + h) / (1 + 2 * h) * (w / V)
    rhs = ((C * V / (MR * L)) * np.array([[-(1 + N), -N * L], [-N * L, -N * L**2]]) @ [w, q]
           + np.array([[0, 7 * V / 9], [0, 17 * L * V / 36]]) @ [w, q]
           + (C * V**2 / (MR * L)) * np.array([[-N, -1], [-N * L, 0]]) @ [df, dc]
           + np.array([7 * G / 9, 17 * L * G / 36]) + (1 / MR) * np.array([1 / L, 1]) * fp)
    wd, qd = np.linalg.solve(M, rhs)
    return np.array([w - V * th, q, wd, qd])


@pytest.fixture(scope="module")
def dk():
    return PitchModel(*preset("dk2003"))


def test_composition_equals_the_benchmark_equations(dk, rng):
    for _ in range(200):
        x = np.array([rng.normal(), 0.05 * rng.normal(), 2.5 * rng.normal(), 3 * rng.normal()])
        u = 0.05 * rng.normal(size=2)
        # rigid body about the cavitator == the benchmark's mass matrix: equal to rounding
        assert np.allclose(dk.rhs(0, x, u), _literal_benchmark(x, u), rtol=1e-12, atol=1e-10)
    assert any(dk.switching(np.array([0, 0, w, 0])) > 0 for w in (2.0, -2.0))  # samples reach contact


def test_gravity_accelerates_the_nose_straight_down_without_pitching(dk):
    xdot = dk.rhs(0, np.zeros(4), np.zeros(2))  # no hydrodynamic force at zero incidence and deflection
    assert xdot[2] == pytest.approx(G, rel=1e-14)  # M^-1 [7g/9, 17Lg/36] = [g, 0]
    assert xdot[3] == pytest.approx(0.0, abs=1e-13)


def test_v_terms_give_plus_v_q(dk):
    # difference of two states with the same hydrodynamic forces: only the kinematic V q term differs
    q = 0.7
    x1 = np.array([0.0, 0.0, 0.0, q])
    A, _ = dk.jacobian(x1, np.zeros(2))
    hydro_q = dk.jacobian(np.zeros(4), np.zeros(2))[0][2, 3]
    C = 0.5 * CX0 * (1 + SIG) * (RN / R) ** 2
    M = np.array([[7 / 9, 17 * L / 36], [17 * L / 36, 11 * R**2 / 60 + 133 * L**2 / 405]])
    hydro_only = np.linalg.solve(M, (C * V / (MR * L)) * np.array([-N * L, -N * L**2]))[0]
    assert hydro_q - hydro_only == pytest.approx(V, rel=1e-12)  # d(dw/dt)/dq = V + hydrodynamics
    assert A[2, 3] == pytest.approx(hydro_q, rel=1e-12)


def test_trim_balances_in_newtons(dk):
    tp = trim(dk)
    f = tp.forces
    assert f["cavitator_fz_N"] + f["fins_fz_N"] + f["planing_fz_N"] == pytest.approx(-f["weight_N"], rel=1e-10)
    moment = -dk.x_c * f["cavitator_fz_N"] - dk.x_f * f["fins_fz_N"]
    assert abs(moment) <= 1e-9 * f["weight_N"] * L  # Newton tolerance
    assert not tp.contact and f["planing_fz_N"] == 0.0


def test_planing_force_is_odd_and_zero_inside_the_clearance():
    rc = 0.0902
    for d in np.linspace(0.0, 0.2, 41):
        fp, fm = planing_force(d, V, R, rc, L, 1000.0), planing_force(-d, V, R, rc, L, 1000.0)
        assert fp.fz == -fm.fz  # odd in the offset, exactly
    clearance = rc - R
    assert planing_force(0.999 * clearance, V, R, rc, L, 1000.0).fz == 0.0
    # continuous at the contact boundary: [1 - (R'/(h'+R'))^2] -> 0 as h' -> 0
    # just past contact the force grows linearly from zero (slope ~5e4 N/m, offset 4e-11 m)
    assert abs(planing_force(clearance * (1 + 1e-9), V, R, rc, L, 1000.0).fz) < 1e-5
    assert planing_force(2 * clearance, V, R, rc, L, 1000.0).fz < 0  # pushes the tail back up


def test_benchmark_cavity_by_hand():
    rk = RN * math.sqrt(CX0 * 1.03 / 0.03)
    lk2 = RN * (1.92 / 0.03 - 3)
    expected = rk * math.sqrt(1 - (1 - 4.5 * 0.03 / 1.03) * abs(1 - 1.8 / lk2) ** (40 / 17))
    assert cavity_radius(1.8, RN, 0.03, BenchmarkCavity(), CX0) == pytest.approx(expected, rel=1e-12)


def test_analytic_jacobian_in_and_out_of_contact(dk):
    for x in (np.zeros(4), np.array([0.1, 0.02, 2.5, 1.0]), np.array([0.0, 0.0, -3.0, -2.0])):
        u = np.array([0.01, -0.02])
        A, B = dk.jacobian(x, u)
        An = np.empty((4, 4))
        for i in range(4):
            e = np.zeros(4)
            e[i] = 1e-6
            An[:, i] = (dk.rhs(0, x + e, u) - dk.rhs(0, x - e, u)) / 2e-6
        # central differences, smooth on each side of the contact boundary: ~1e-9 relative
        assert np.max(np.abs(A - An)) <= 1e-7 * np.max(np.abs(A))


def test_planing_equilibrium_tail_on_the_wall(dk):
    tp = trim(dk, free=("delta_c", "w"), inputs=(None, 0.0), w_guess=2.0)
    assert tp.contact and tp.forces["planing_fz_N"] < 0  # the wall carries part of the weight
    assert abs(tp.residual[0]) <= 1e-9 * tp.forces["weight_N"]
    lm = linearize(tp)
    assert lm.A.shape == (4, 4)


def test_warning_when_trim_sits_on_the_contact_boundary(dk):
    rp = (dk.cavity_radius_transom - R) / R
    w_b = rp * R * V / L  # the contact boundary in w
    tp = trim(dk, free=("delta_c", "delta_f"), w=w_b * (1 + 1e-9))
    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always")
        linearize(tp)
    assert any("contact" in str(r.message) for r in rec)


def test_cavity_shorter_than_body_is_an_error():
    v, _ = preset("dk2003")
    with pytest.raises(ValueError, match="shorter than the body"):
        PitchModel(v, OperatingPoint(speed=75.0, sigma=0.3))


def test_example_equals_the_preset():
    from pathlib import Path

    cfg = load_config(Path(__file__).resolve().parents[1] / "examples" / "dk2003.toml")
    assert (cfg.vehicle, cfg.op) == preset("dk2003")


def test_cavity_memory_needs_planing():
    v, _ = preset("paper")
    with pytest.raises(ValueError, match="cavity_memory needs a planing model"):
        dataclasses.replace(v.components, cavity_memory=True)

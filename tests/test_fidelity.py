"""Validity limits stated, not extrapolated silently (issue 12, item 10)."""

import math
from pathlib import Path

import pytest

from supercav.hydro.cavity import (BenchmarkCavity, cavity_length, cavity_radius, vapour_cavitation_number,
                                   vapour_cavity_depth)
from supercav.io.cli import main
from supercav.io.plotting import _body_outline
from supercav.runs.check import deflection_bound_reason
from supercav.vehicle import Components, preset

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def test_side_view_draws_the_pointed_cone_of_the_mass_model():
    v, _ = preset("dk2003")
    s, r = _body_outline(v)
    # MassProperties.from_geometry: a cone with its apex at the nose over the forward third, then a cylinder
    assert r[0] == 0.0 and s[0] == 0.0
    assert s[1] == pytest.approx(v.body.length / 3) and r[1] == v.body.radius


def test_deflection_bound_says_why_it_applies():
    paper = deflection_bound_reason(Components())
    assert "peaks at 45 deg" in paper and "no such peak" not in paper
    dk = deflection_bound_reason(preset("dk2003")[0].components)
    assert "no such peak" in dk and "small-angle" in dk and "peaks at 45" not in dk


def test_cavitation_numbers_say_which_cavity():
    # (p_atm - p_v)/(rho V^2/2) with 101325 Pa and 2339 Pa (water at 20 deg C)
    assert vapour_cavitation_number(75.0) == pytest.approx((101325.0 - 2339.0) / (0.5 * 1000.0 * 75.0**2), rel=1e-12)
    assert 0.03 < vapour_cavitation_number(75.0)  # the benchmark's sigma: ventilated even at the surface
    assert 0.02 > vapour_cavitation_number(124.0)  # the paper's: a vapour cavity at some depth
    depth = (0.02 - vapour_cavitation_number(124.0)) * 0.5 * 124.0**2 / 9.81
    assert vapour_cavitation_number(124.0, depth=depth) == pytest.approx(0.02, rel=1e-12)
    # the inverse, by hand: (0.02 x 1000 x 124^2 / 2 - 101325 + 2339) / (1000 x 9.81) = 5.5835 m
    assert vapour_cavity_depth(0.02, 124.0) == pytest.approx((153760.0 - 101325.0 + 2339.0) / 9810.0, rel=1e-12)
    assert vapour_cavity_depth(0.02, 124.0) == pytest.approx(depth, rel=1e-12)
    # deeper the vapour cavity's own sigma is higher: sigma = 0.02 needs gas fed in (a cavity's pressure is at
    # least p_v, so its sigma at most the vapour one); shallower it is lower and 0.02 is out of reach
    assert vapour_cavitation_number(124.0, depth=depth + 1.0) > 0.02 > vapour_cavitation_number(124.0, depth=depth - 1.0)
    assert vapour_cavity_depth(0.03, 75.0) < 0  # ventilated at every depth


def test_the_reproduce_report_states_the_cavity_the_right_way_round():
    from supercav.io.report_identify import surface_laws_markdown, surface_laws_results
    from supercav.vehicle import OperatingPoint, Water

    class _Laws:  # the entries the cavity line does not read
        disk_A = disk_B = disk_A_zero = [[0.0]]
        disk_eigenvalues = paper_eigenvalues = [0j]
        disk_trim_deg = fin_coefficient = fin_drag_N = thrust_N = fin_drag_share = 0.0

    op, water = OperatingPoint(speed=124.0, sigma=0.02), Water()
    r = surface_laws_results(_Laws, op, water)
    assert r["vapour_cavity_depth_m"] == pytest.approx(5.5835, abs=5e-5) and not r["ventilated"]  # by hand, above
    line = [x for x in surface_laws_markdown(_Laws, op, water) if "**Cavity.**" in x][0]
    assert "at a depth of 5.58 m only" in line and "deeper the cavity must be ventilated" in line
    assert "shallower no cavity has this sigma" in line
    r = surface_laws_results(_Laws, OperatingPoint(speed=75.0, sigma=0.03), water)
    assert r["ventilated"] and r["vapour_cavity_depth_m"] is None  # no depth, not a made-up 0 m


def test_cavity_radius_jumps_to_zero_at_closure():
    # eq. (4)-(5): the ellipse is back at R_1 at L_cav - x_1 and still open at L_cav, where the cavity is cut
    rn, sigma = 0.0191, 0.02
    lcav = cavity_length(rn, sigma)
    r1 = rn * 7.0 ** (1.0 / 3.0)  # R(x_1), x_1 = 2 R_n
    assert cavity_radius(lcav - 2 * rn, rn, sigma) == pytest.approx(r1, rel=1e-12)
    before = cavity_radius(lcav * (1 - 1e-12), rn, sigma)
    assert before > r1 * 0.7 and cavity_radius(lcav, rn, sigma) == 0.0
    # the benchmark cavity: R_k sqrt(c sigma / (1 + sigma)) just before 2 L_k2, then 0
    bc, s = BenchmarkCavity(), 0.03
    l2 = cavity_length(rn, s, bc)
    rk = rn * math.sqrt(0.82 * (1 + s) / s)
    assert cavity_radius(l2 * (1 - 1e-12), rn, s, bc) == pytest.approx(rk * math.sqrt(4.5 * s / (1 + s)), rel=1e-6)
    assert cavity_radius(l2 * (1 + 1e-9), rn, s, bc) == 0.0


def test_montecarlo_says_it_drops_cavity_memory(tmp_path, capsys):
    text = (EXAMPLES / "dk2003_montecarlo.toml").read_text()
    assert "cavity_memory = false" in text
    cfg = tmp_path / "mc.toml"
    cfg.write_text(text.replace("cavity_memory = false", "cavity_memory = true"))
    assert main(["montecarlo", str(cfg), "--n", "4", "--seed", "0", "--out", str(tmp_path / "o")]) == 0
    err = capsys.readouterr().err
    lines = [ln for ln in err.splitlines() if "cavity_memory" in ln]
    assert len(lines) == 1 and "dropped" in lines[0]


def test_identify_cli_prints_the_search(capsys):
    assert main(["identify", "--at", "zero", "--leave-out", "auto"]) == 0
    out = capsys.readouterr().out
    assert "expansion point: zero" in out and "(left out)" in out and "outlier A22" in out
    assert "7 of 8 entries reproduce all their printed digits" in out
    assert "mean_density_ratio     0.4" in out


def test_identify_cli_rejects_a_bad_entry(capsys):
    assert main(["identify", "--leave-out", "X1"]) == 2  # a usage error: one line, exit 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--leave-out" in err[0]

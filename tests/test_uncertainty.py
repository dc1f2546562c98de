"""Uncertainty: distributions on scipy.stats, the samplers of scipy.stats.qmc, parameter paths, applying a draw."""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.stats as st

from supercav._validate import collecting
from supercav.io.config_uncertainty import parse_montecarlo, parse_uncertainty
from supercav.uncertainty import (SAMPLE_BLOCK, SAMPLERS, Distribution, apply_values, nominal_value, parameter_paths,
                                  sample_uniforms, sample_values)


def _same(a, b):
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    return a.shape == b.shape and np.array_equal(a.view(np.int64), b.view(np.int64))


@pytest.mark.parametrize("table, match", [
    ({"mass.weight": {"distribution": "normal", "std": 1.0}}, "unknown parameter 'mass.weight'"),
    ({"nonsense": {"distribution": "normal", "std": 1.0}}, "unknown parameter 'nonsense'"),
    ({"mass.mass": {"distribution": "normal", "std": -1.0}}, "std must be >= 0"),
    ({"mass.mass": {"distribution": "normal", "rel_std": -0.1}}, "rel_std must be >= 0"),
    ({"mass.mass": {"distribution": "lognormal", "log_std": -0.1}}, "log_std must be >= 0"),
    ({"mass.mass": {"distribution": "lognormal", "log_std": 1e300}}, "log_std = 1e.300 spreads"),
    ({"mass.mass": {"distribution": "uniform", "low": 2.0, "high": 1.0}}, "low <= high"),
    ({"mass.mass": {"distribution": "truncnormal", "std": 1.0, "low": 3.0, "high": 2.0}}, "low < high"),
    ({"mass.mass": {"distribution": "truncnormal", "mean": 0.0, "std": 1.0, "low": 40.0}}, "no probability"),
    ({"mass.mass": {"distribution": "cauchyish", "std": 1.0}}, "distribution must be one of"),
    ({"mass.mass": {"distribution": "normal", "sd": 1.0}}, "unknown key"),
    ({"mass.mass": {"distribution": "grid", "values": []}}, "non-empty list"),
    ({"mass.mass": {"distribution": "gamma", "loc": 1.0}}, "needs its shape parameter"),
    ({"mass.mass": {"distribution": "gamma", "a": 2.0, "scale": -1.0}}, "scale must be > 0"),
    ({"mass.mass": {"distribution": "gamma", "a": 2.0, "shape": 1.0}}, "unknown key"),
    ({"fins.effectiveness": {"distribution": "normal", "std": 0.1}}, "not used by this vehicle"),
    ({"fins.area": {"distribution": "normal", "std": 0.1}}, "is 'fins.planform_area'"),
    ({"mass.mass": {"distribution": "lognormal", "median": -1.0, "log_std": 0.1}}, "median > 0"),
    ({"mass.mass": {"distribution": "normal", "std": float("nan")}}, "must be finite"),
])
def test_uncertainty_validation(paper, table, match):
    v, op = paper
    with pytest.raises(ValueError, match=match):
        parse_uncertainty(table, v, op)


def test_convenience_forms_resolve_to_scipy_families(paper):
    v, op = paper
    spec = parse_uncertainty({
        "operating_point.speed": {"distribution": "normal", "rel_std": 0.05},
        "mass.mass": {"distribution": "lognormal", "log_std": 0.1},
        "operating_point.sigma": {"distribution": "uniform", "low": 0.017, "high": 0.023},
        "cavitator.drag_coefficient": {"distribution": "truncnormal", "rel_std": 0.1, "low": 0.6, "high": 1.0},
        "mass.pitch_inertia": {"distribution": "gamma", "a": 50.0, "scale": 0.01}}, v, op)
    d = {x.path: x for x in spec.distributions}
    assert d["operating_point.speed"].family == "norm" and dict(d["operating_point.speed"].params) == \
        {"loc": 124.0, "scale": 0.05 * 124.0}
    assert d["mass.mass"].family == "lognorm" and dict(d["mass.mass"].params)["scale"] == v.mass.mass
    u = np.array([0.01, 0.5, 0.99])
    # each draw is the family's inverse CDF (scipy's own, or the normal's for norm): to rounding
    assert np.allclose(d["mass.mass"].ppf(u), st.lognorm(0.1, scale=v.mass.mass).ppf(u), rtol=1e-14)
    assert np.allclose(d["mass.pitch_inertia"].ppf(u), st.gamma(50.0, scale=0.01).ppf(u), rtol=1e-14)
    assert np.allclose(d["operating_point.sigma"].ppf(u), 0.017 + 0.006 * u, rtol=1e-14)
    # the truncated normal: the inverse CDF of scipy's truncnorm at the same uniforms (a normal clipped into
    # [low, high] would also stay in range, but differs by up to 0.2 std at these uniforms): to rounding
    cd = v.cavitator.drag_coefficient
    tn = st.truncnorm((0.6 - cd) / (0.1 * cd), (1.0 - cd) / (0.1 * cd), loc=cd, scale=0.1 * cd)
    ut = np.linspace(1e-9, 1 - 1e-9, 101)
    assert np.allclose(d["cavitator.drag_coefficient"].ppf(ut), tn.ppf(ut), rtol=1e-14, atol=0)


def test_zero_spread_is_a_constant(paper):
    v, op = paper
    spec = parse_uncertainty({"mass.mass": {"distribution": "normal", "std": 0.0}}, v, op)
    assert spec.distributions[0].family == "constant"
    assert np.all(sample_values(spec, 1, 0, 5)["mass.mass"] == v.mass.mass)


def test_grid_enumerates_cyclically(paper):
    v, op = paper
    spec = parse_uncertainty({"operating_point.sigma": {"distribution": "grid", "values": [0.018, 0.02]},
                              "operating_point.speed": {"distribution": "grid", "start": 110, "stop": 130,
                                                        "num": 3}}, v, op)
    vals = sample_values(spec, 0, 0, 7)
    assert vals["operating_point.sigma"].tolist() == [0.018] * 3 + [0.02] * 3 + [0.018]
    assert vals["operating_point.speed"].tolist() == [110, 120, 130, 110, 120, 130, 110]


@pytest.mark.parametrize("sampler", SAMPLERS)
def test_every_sampler_depends_on_seed_and_index_only(sampler):
    n = 3 * SAMPLE_BLOCK + 17
    full = sample_uniforms(11, 0, n, 3, sampler, n)
    for cuts in ((0, 7, 8, n), (0, SAMPLE_BLOCK - 1, SAMPLE_BLOCK + 1, 2500, n), (0, n)):
        parts = np.vstack([sample_uniforms(11, a, b, 3, sampler, n) for a, b in zip(cuts[:-1], cuts[1:])])
        assert _same(full, parts)
    assert not np.array_equal(full, sample_uniforms(12, 0, n, 3, sampler, n))
    assert np.all((full > 0) & (full < 1))
    # and the same on a second call (no hidden state)
    assert _same(full, sample_uniforms(11, 0, n, 3, sampler, n))


def test_qmc_samplers_cover_the_unit_cube_better():
    n = 1024
    disc = {s: st.qmc.discrepancy(sample_uniforms(5, 0, n, 2, s, n)) for s in SAMPLERS}
    # scrambled Sobol' and Latin hypercube designs are more uniform than pseudo-random points
    assert disc["sobol"] < disc["random"] and disc["lhs"] < disc["random"]
    # a Latin hypercube has exactly one point in each of the n strata of every dimension
    u = sample_uniforms(5, 0, n, 2, "lhs", n)
    assert all(np.array_equal(np.sort(np.floor(u[:, j] * n)), np.arange(n)) for j in range(2))


def test_lhs_needs_the_run_size():
    with pytest.raises(ValueError, match="needs the run size"):
        sample_uniforms(1, 0, 10, 2, "lhs")


def test_distribution_moments(paper):
    v, op = paper
    spec = parse_uncertainty({"mass.mass": {"distribution": "normal", "mean": 5.0, "std": 0.5},
                              "mass.pitch_inertia": {"distribution": "truncnormal", "mean": 0.5, "std": 0.2,
                                                     "low": 0.4, "high": 0.7}}, v, op)
    vals = sample_values(spec, 3, 0, 4000)
    m = vals["mass.mass"]
    # 4000 draws: the standard error of the mean is 0.5/sqrt(4000) = 0.008; 5 standard errors
    assert abs(m.mean() - 5.0) < 0.04 and abs(m.std() - 0.5) < 0.03
    i = vals["mass.pitch_inertia"]
    tn = st.truncnorm(-0.5, 1.0, loc=0.5, scale=0.2)
    # the truncated normal's mean (0.541; the normal's is 0.5, a clipped normal's 0.523): 5 standard errors
    assert abs(i.mean() - tn.mean()) < 5 * tn.std() / math.sqrt(i.size)
    # its whole distribution: Kolmogorov-Smirnov at the 1e-3 level (fixed seed); a clipped normal has atoms
    # of 0.31 and 0.16 at the bounds, which the same test rejects on the same draws, and no draw sits on one
    assert st.kstest(i, tn.cdf).pvalue > 1e-3
    clipped = st.kstest(i, lambda x: np.where(x >= 0.7, 1.0, np.where(x < 0.4, 0.0, st.norm.cdf(x, 0.5, 0.2))))
    assert clipped.pvalue < 1e-20
    assert not np.any((i == 0.4) | (i == 0.7))


def test_correlated_draws(paper):
    v, op = paper
    table = {"mass.mass": {"distribution": "lognormal", "log_std": 0.05},
             "mass.pitch_inertia": {"distribution": "normal", "rel_std": 0.1},
             "correlation": {"parameters": ["mass.mass", "mass.pitch_inertia"], "matrix": [[1.0, 0.8], [0.8, 1.0]]}}
    spec = parse_uncertainty(table, v, op)
    for sampler in SAMPLERS:
        vals = sample_values(spec, 1, 0, 4000, sampler, 4000)
        r = np.corrcoef(np.log(vals["mass.mass"]), vals["mass.pitch_inertia"])[0, 1]
        # normal scores correlated at 0.8; 4000 draws: standard error of r about (1 - 0.64)/sqrt(4000) = 0.006
        assert abs(r - 0.8) < 0.03, sampler
        part = sample_values(spec, 1, 1000, 1010, sampler, 4000)
        assert _same(part["mass.mass"], vals["mass.mass"][1000:1010])  # still per index
    bad = dict(table, correlation={"parameters": ["mass.mass", "mass.pitch_inertia"], "matrix": [[1, 1.2], [1.2, 1]]})
    with pytest.raises(ValueError, match="positive definite"):
        parse_uncertainty(bad, v, op)
    bad = dict(table, correlation={"parameters": ["mass.mass", "fins.span"], "matrix": [[1, 0.1], [0.1, 1]]})
    with pytest.raises(ValueError, match="not random parameters"):
        parse_uncertainty(bad, v, op)


def test_paths_come_from_the_dataclass_fields(paper):
    v, op = paper
    paths = parameter_paths(v, op)
    for p in ("operating_point.speed", "cavitator.drag_coefficient", "body.length", "fins.chord",
              "fins.planform_area", "mass.cg_station", "water.gravity", "cavity.rc_a"):
        assert p in paths
    assert "fins.count" not in paths and "fins.effectiveness" not in paths  # an integer; unset for paper fins


def test_planform_area_scales_chord_and_span_at_fixed_aspect_ratio(paper):
    v, op = paper
    a0 = nominal_value(v, op, "fins.planform_area")
    assert a0 == v.fins.chord * v.fins.span
    va, _ = apply_values(v, op, {"fins.planform_area": 1.3 * a0})
    k = math.sqrt(1.3)
    assert va.fins.chord == pytest.approx(k * v.fins.chord, rel=1e-14)  # rounding of one sqrt and a product
    assert va.fins.span / va.fins.chord == pytest.approx(v.fins.span / v.fins.chord, rel=1e-14)
    with pytest.raises(ValueError, match="cannot vary together"):
        parse_uncertainty({"fins.planform_area": {"distribution": "normal", "rel_std": 0.1},
                           "fins.span": {"distribution": "normal", "rel_std": 0.1}}, v, op)


def test_apply_values_to_arrays_records_every_bad_sample(paper):
    v, op = paper
    draws = {"mass.pitch_inertia": np.array([0.5, -0.1, 0.6, -2.0]), "operating_point.speed": np.full(4, 124.0)}
    with collecting() as col:
        va, opa = apply_values(v, op, draws)
    reasons = col.reasons(4)
    assert [r == "" for r in reasons] == [True, False, True, False]
    # the same words as the error of one vehicle
    with pytest.raises(ValueError) as err:
        apply_values(v, op, {"mass.pitch_inertia": -0.1})
    assert reasons[1] == str(err.value)
    assert np.array_equal(va.mass.pitch_inertia, draws["mass.pitch_inertia"])


def test_montecarlo_settings_validation():
    with pytest.raises(ValueError, match="unknown key"):
        parse_montecarlo({"chunks": 3})
    with pytest.raises(ValueError, match="chunk_size must be an integer >= 1"):
        parse_montecarlo({"chunk_size": 0})
    with pytest.raises(ValueError, match="chunk_size = .* beyond"):
        parse_montecarlo({"chunk_size": 2**63 - 1})
    with pytest.raises(ValueError, match="sampler must be one of random, sobol, lhs"):
        parse_montecarlo({"sampler": "halton"})
    assert parse_montecarlo({"sampler": "sobol"}).sampler == "sobol"


def test_distribution_rejects_bad_parameters():
    with pytest.raises(ValueError, match="takes a, loc, scale"):
        Distribution("x", "gamma", (("loc", 0.0), ("scale", 1.0)))
    with pytest.raises(ValueError, match="outside the domain|holds no probability"):
        Distribution("x", "beta", (("a", -1.0), ("b", 1.0), ("loc", 0.0), ("scale", 1.0)))

"""Independent checks (issue 22): every value against one computed another way.

* distributions of :mod:`supercav.uncertainty` against :mod:`scipy.stats` (moments within their
  standard errors, a Kolmogorov-Smirnov test of the draws; a truncated normal must not be a
  clipped one);
* the LQR gain against closed forms (double integrator), a Riccati solution by another method
  (Laub's Hamiltonian Schur vectors) and python-control, with Bryson's-rule weights recomputed
  here from the documented "large" deviations;
* the placement engine on nearly real, nearly coincident and repeated poles, for each of its
  case families, the closed-loop eigenvalues within a bound from their condition numbers.

Every tolerance says where it comes from; the seeds are fixed (pass/fail is reproducible).
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
import scipy.linalg as sla
import scipy.stats as st
from scipy.optimize import linear_sum_assignment

from supercav.control import lqr
from supercav.control.design import DesignSpec, design_controller
from supercav.control.placement import place, place_batch
from supercav.eom import PitchModel
from supercav.io.config_uncertainty import parse_uncertainty
from supercav.linearization import linearize
from supercav.trimming import trim
from supercav.uncertainty import Distribution, UncertaintySpec, sample_values
from supercav.vehicle import preset

EPS = np.finfo(float).eps


# ============================================================================ distributions
N_DRAWS = 4000
SEED = 20110107
#: Kolmogorov-Smirnov level: the draws of the right distribution pass at p > KS_LEVEL (fixed seed:
#: reproducible; a level of 1e-3 fails a correct sampler in 1 of 1000 seeds)
KS_LEVEL = 1e-3
#: moments within this many standard errors (a false alarm of a normal statistic beyond 5 sigma:
#: 6e-7 per comparison)
N_SIGMA = 5.0

_G = st.make_distribution(st.gamma)
_LN = st.make_distribution(st.lognorm)
_W = st.make_distribution(st.weibull_min)

#: (id, [uncertainty] table of one parameter, the same distribution built by scipy.stats alone,
#:  truncation bounds or None).  Bounds where truncation matters: +-1 std, one side only, far tails.
FAMILIES = [
    ("normal", {"distribution": "normal", "mean": 5.0, "std": 0.5}, st.norm(5.0, 0.5), None),
    ("truncnormal-1sigma", {"distribution": "truncnormal", "mean": 5.0, "std": 0.5, "low": 4.5, "high": 5.5},
     st.truncnorm(-1.0, 1.0, loc=5.0, scale=0.5), (4.5, 5.5)),
    ("truncnormal-asymmetric", {"distribution": "truncnormal", "mean": 5.0, "std": 0.5, "low": 4.0, "high": 5.25},
     st.truncnorm(-2.0, 0.5, loc=5.0, scale=0.5), (4.0, 5.25)),
    ("truncnormal-low-only", {"distribution": "truncnormal", "mean": 5.0, "std": 0.5, "low": 5.25},
     st.truncnorm(0.5, np.inf, loc=5.0, scale=0.5), (5.25, math.inf)),
    ("truncnormal-high-only", {"distribution": "truncnormal", "mean": 5.0, "std": 0.5, "high": 4.5},
     st.truncnorm(-np.inf, -1.0, loc=5.0, scale=0.5), (-math.inf, 4.5)),
    ("truncnormal-tail", {"distribution": "truncnormal", "mean": 5.0, "std": 0.5, "low": 7.0, "high": 8.0},
     st.truncnorm(4.0, 6.0, loc=5.0, scale=0.5), (7.0, 8.0)),     # 4 to 6 std out: ndtr's tail accuracy
    ("truncnormal-far-lower-tail", {"distribution": "truncnormal", "mean": 5.0, "std": 0.5, "high": 1.0},
     st.truncnorm(-np.inf, -8.0, loc=5.0, scale=0.5), (-math.inf, 1.0)),    # 8 std below: ndtri exact there
    ("norm-scipy-form-truncated", {"distribution": "norm", "loc": 5.0, "scale": 0.5, "low": 4.5, "high": 5.5},
     st.truncnorm(-1.0, 1.0, loc=5.0, scale=0.5), (4.5, 5.5)),
    ("uniform", {"distribution": "uniform", "low": 4.0, "high": 6.5}, st.uniform(4.0, 2.5), None),
    ("uniform-half-width", {"distribution": "uniform", "half_width": 0.5}, None, None),   # about the nominal
    ("lognormal", {"distribution": "lognormal", "median": 5.0, "log_std": 0.3}, st.lognorm(0.3, scale=5.0), None),
    ("lognorm-loc", {"distribution": "lognorm", "s": 0.3, "loc": 1.0, "scale": 5.0},
     st.lognorm(0.3, loc=1.0, scale=5.0), None),
    ("gamma", {"distribution": "gamma", "a": 3.0, "loc": 1.0, "scale": 0.5}, st.gamma(3.0, loc=1.0, scale=0.5), None),
    ("beta", {"distribution": "beta", "a": 2.0, "b": 5.0, "loc": 4.0, "scale": 2.0},
     st.beta(2.0, 5.0, loc=4.0, scale=2.0), None),
    ("weibull_min", {"distribution": "weibull_min", "c": 1.5, "loc": 0.0, "scale": 2.0},
     st.weibull_min(1.5, scale=2.0), None),
    ("gamma-truncated", {"distribution": "gamma", "a": 3.0, "loc": 1.0, "scale": 0.5, "low": 1.8, "high": 2.5},
     st.truncate(0.5 * _G(a=3.0) + 1.0, 1.8, 2.5), (1.8, 2.5)),
    ("lognorm-truncated", {"distribution": "lognorm", "s": 0.3, "scale": 5.0, "low": 4.0, "high": 6.0},
     st.truncate(5.0 * _LN(s=0.3), 4.0, 6.0), (4.0, 6.0)),
    ("weibull-truncated-low", {"distribution": "weibull_min", "c": 1.5, "scale": 2.0, "low": 1.0},
     st.truncate(2.0 * _W(c=1.5), 1.0, np.inf), (1.0, math.inf)),
]


@pytest.fixture(scope="module")
def paper_model():
    return preset("paper")


def _reference(ref, table, vehicle, op):
    if ref is None:   # uniform half_width about the nominal mass
        m0 = vehicle.mass.mass
        return st.uniform(m0 - table["half_width"], 2 * table["half_width"])
    return ref


def _moments(ref):
    """Mean, variance and fourth central moment of a scipy distribution (either API)."""
    if hasattr(ref, "variance"):   # the random-variable infrastructure (make_distribution, truncate)
        return float(ref.mean()), float(ref.variance()), float(ref.moment(4, kind="central"))
    m, v, k = ref.stats(moments="mvk")
    return float(m), float(v), float((k + 3.0) * v * v)


def _draws(table, vehicle, op, n=N_DRAWS, seed=SEED, sampler="random"):
    spec = parse_uncertainty({"mass.mass": table}, vehicle, op)
    return spec.distributions[0], sample_values(spec, seed, 0, n, sampler, n)["mass.mass"]


@pytest.mark.parametrize("name, table, ref, bounds", FAMILIES, ids=[f[0] for f in FAMILIES])
def test_draws_follow_the_scipy_distribution(paper_model, name, table, ref, bounds):
    v, op = paper_model
    ref = _reference(ref, table, v, op)
    _, x = _draws(table, v, op)
    mean, var, mu4 = _moments(ref)
    # standard errors of the sample mean sqrt(var / N) and variance sqrt((mu4 - var^2) / N)
    assert abs(x.mean() - mean) <= N_SIGMA * math.sqrt(var / x.size)
    assert abs(x.var(ddof=1) - var) <= N_SIGMA * math.sqrt((mu4 - var * var) / x.size)
    # the whole distribution: KS against the scipy cdf (a fixed seed: reproducible)
    assert st.kstest(x, ref.cdf).pvalue > KS_LEVEL
    if bounds is not None:
        lo, hi = bounds
        assert np.all((x >= lo) & (x <= hi))
        # a continuous law: no probability atom at a bound (a clipped law puts F(low) there)
        assert not np.any((x == lo) | (x == hi))


def _clipped_normal_cdf(m, s, lo, hi):
    """The cdf of a normal clipped into [lo, hi]: atoms Phi(lo) at lo and 1 - Phi(hi) at hi."""
    def cdf(x):
        x = np.asarray(x, dtype=float)
        return np.where(x < lo, 0.0, np.where(x >= hi, 1.0, st.norm.cdf(x, m, s)))
    return cdf


@pytest.mark.parametrize("lo, hi", [(4.5, 5.5), (4.0, 5.25), (5.25, math.inf), (-math.inf, 4.5)])
def test_truncated_normal_is_not_a_clipped_normal(paper_model, lo, hi):
    # the same KS test that the truncated draws pass must reject a clipped normal on those draws: in every
    # case here the clipped law has an atom of at least Phi(-1) = 0.16 at a bound, so its KS distance from
    # the truncated draws is about 0.16, while 4000 draws resolve 1.36 / sqrt(4000) = 0.02 at the 5 % level
    v, op = paper_model
    table = {"distribution": "truncnormal", "mean": 5.0, "std": 0.5}
    if lo > -math.inf:
        table["low"] = lo
    if hi < math.inf:
        table["high"] = hi
    _, x = _draws(table, v, op)
    tn = st.truncnorm((lo - 5.0) / 0.5, (hi - 5.0) / 0.5, loc=5.0, scale=0.5)
    assert st.kstest(x, tn.cdf).pvalue > KS_LEVEL
    clipped = st.kstest(x, _clipped_normal_cdf(5.0, 0.5, lo, hi))
    assert clipped.statistic > 0.1 and clipped.pvalue < 1e-20
    # and a truncated normal is no normal: no draw lies beyond the bounds, where the normal has 16 % or more
    assert st.kstest(x, st.norm(5.0, 0.5).cdf).pvalue < 1e-20


@pytest.mark.parametrize("name, table, ref, bounds", FAMILIES, ids=[f[0] for f in FAMILIES])
def test_inverse_cdf_equals_scipy_at_the_same_uniforms(paper_model, name, table, ref, bounds):
    # the draws are F^-1 of the (truncated) law at the sampler's uniforms: the exact values, point by point,
    # against scipy's law (truncnorm, or truncate() of the new random-variable API, for the truncated ones);
    # far finer than the moments and the KS test, which see a deviation of the cdf of 0.03 at best
    v, op = paper_model
    ref = _reference(ref, table, v, op)
    d = parse_uncertainty({"mass.mass": table}, v, op).distributions[0]
    u = np.concatenate([np.linspace(1e-6, 1 - 1e-6, 201), [2.0 ** -54, 0.5]])
    x = d.ppf(u)
    r = ref.ppf(u) if not hasattr(ref, "variance") else ref.icdf(u)
    # F^-1 is evaluated at F(lo) + u (F(hi) - F(lo)), a number in [0, 1] rounded to a few eps absolute:
    # x moves by that over the (untruncated) density f(x); 16 eps / f leaves 5x over the largest seen,
    # and at u = 0.25 a clipped normal is 0.1 std away, 1e12 times more
    f = d.frozen.pdf(r)
    assert np.all(np.abs(x - r) <= 16 * EPS / f + 4 * EPS * np.abs(r))
    # in probability space, the sampler's extreme uniforms included: scipy's cdf at the draw gives u back,
    # to the rounding of F in [0, 1] seen through the truncation, 16 eps / (F(hi) - F(lo)), plus that of
    # scipy's cdf of a truncate() object (2.5e-13 seen for the lognormal): 1e-12
    ue = np.concatenate([u, [2.0 ** -54, 1e-12, 1 - 1e-12, 1 - 2.0 ** -53]])
    mass = d.frozen.cdf(d.high) - d.frozen.cdf(d.low)
    assert np.all(np.abs(ref.cdf(d.ppf(ue)) - ue) <= 1e-12 + 16 * EPS / mass)


@pytest.mark.parametrize("zl", [0.5, 8.0, 20.0])
def test_far_upper_tail_truncation_keeps_its_precision(zl):
    # the upper tail is drawn through the survival function: ndtr(8 std) rounds to 1 (was: inf draws)
    spec = UncertaintySpec((Distribution("mass.mass", "norm", (("loc", 0.0), ("scale", 1.0)), zl, math.inf),))
    x = sample_values(spec, SEED, 0, N_DRAWS)["mass.mass"]
    assert np.all(np.isfinite(x)) and np.unique(x).size == x.size  # no rounding to a few values
    # the mirror image (high = mean - 8 std) is exact: FAMILIES "truncnormal-far-lower-tail"
    assert st.kstest(x, st.truncnorm(zl, np.inf).cdf).pvalue > KS_LEVEL
    d = spec.distributions[0]
    # the extreme uniforms of the samplers: finite, inside the interval, and scipy's quantile (relative rounding)
    ue = np.array([2.0 ** -54, 1e-12, 0.5, 1 - 1e-12, 1 - 2.0 ** -53])
    ref = st.truncnorm(zl, np.inf).ppf(ue)
    assert np.all(np.isfinite(d.ppf(ue))) and np.all(d.ppf(ue) >= zl)
    assert d.ppf(ue) == pytest.approx(ref, rel=1e-13)  # scipy's truncnorm, its own tail formulas: rounding


def test_far_upper_tail_of_a_scipy_family_through_its_survival_function():
    # a gamma(2) truncated to [40, inf): cdf(40) = 1 - 1.7e-16 rounds to 1 (the inverse cdf route gives inf or 40)
    spec = UncertaintySpec((Distribution("mass.mass", "gamma", (("a", 2.0), ("loc", 0.0), ("scale", 1.0)), 40.0, math.inf),))
    d = spec.distributions[0]
    x = sample_values(spec, SEED, 0, N_DRAWS)["mass.mass"]
    assert np.all(np.isfinite(x)) and np.all(x >= 40.0) and np.unique(x).size == x.size
    g = st.gamma(2.0)
    ref_cdf = lambda y: (g.sf(40.0) - g.sf(y)) / g.sf(40.0)  # noqa: E731  the truncated cdf through sf
    assert st.kstest(x, ref_cdf).pvalue > KS_LEVEL


def test_sobol_and_lhs_draws_follow_the_truncated_normal(paper_model):
    # the quasi-random samplers feed the same inverse cdf; their uniforms are more even than random
    # ones, so the same KS level holds with room to spare
    v, op = paper_model
    table = {"distribution": "truncnormal", "mean": 5.0, "std": 0.5, "low": 4.5, "high": 5.5}
    tn = st.truncnorm(-1.0, 1.0, loc=5.0, scale=0.5)
    for sampler in ("sobol", "lhs"):
        _, x = _draws(table, v, op, n=2048, sampler=sampler)
        assert st.kstest(x, tn.cdf).pvalue > KS_LEVEL, sampler


# ============================================================================ LQR
A_DI = np.array([[0.0, 1.0], [0.0, 0.0]])      # x1' = x2, x2' = u
B_DI = np.array([[0.0], [1.0]])


def _care_laub(A, B, Q, R):
    """The stabilising Riccati solution by Laub's method: the stable invariant subspace of the
    Hamiltonian ``[[A, -B R^-1 B'], [-Q, -A']]`` from an ordered real Schur form, ``P = U21 U11^-1``
    (another algorithm than scipy's ``solve_continuous_are``, which works on an extended pencil)."""
    n = A.shape[0]
    G = B @ np.linalg.solve(R, B.T)
    H = np.block([[A, -G], [-Q, -A.T]])
    _, U, k = sla.schur(H, output="real", sort="lhp")
    assert k == n
    P = np.linalg.solve(U[:n, :n].T, U[n:, :n].T).T
    return 0.5 * (P + P.T)


def _riccati_residual(A, B, Q, R, P):
    """``||A'P + PA - PBR^-1B'P + Q||_F`` relative to the sizes of its terms."""
    PB = P @ B
    term = PB @ np.linalg.solve(R, PB.T)
    res = A.T @ P + P @ A - term + Q
    return np.linalg.norm(res) / (2 * np.linalg.norm(A.T @ P) + np.linalg.norm(term) + np.linalg.norm(Q))


@pytest.mark.parametrize("q1, q2, r", [(1.0, 1.0, 1.0), (4.0, 0.5, 0.25), (100.0, 3.0, 7.0), (1e-2, 1e2, 1e-3)])
def test_lqr_double_integrator_closed_form(q1, q2, r):
    res = lqr(A_DI, B_DI, np.diag([q1, q2]), [[r]])
    k1 = math.sqrt(q1 / r)
    k2 = math.sqrt(q2 / r + 2.0 * k1)
    # P from the Riccati equation entry by entry: P12 = sqrt(q1 r), P22 = r k2, P11 = P12 P22 / r
    p12, p22 = math.sqrt(q1 * r), r * k2
    P = np.array([[p12 * p22 / r, p12], [p12, p22]])
    # a 2-state Riccati equation: 10 eps seen for O(1) weights, 1600 eps where the weights span 1e5
    # (P22 / P12 = 1e3, a badly scaled solution); 1e-11 = 45000 eps leaves a factor 30
    assert np.allclose(res.K, [[k1, k2]], rtol=1e-11, atol=0)
    assert np.allclose(res.P, P, rtol=1e-11, atol=0)
    # K = R^-1 B' P with scipy's own Riccati solution: the same numbers up to the rounding of one division
    Ps = sla.solve_continuous_are(A_DI, B_DI, np.diag([q1, q2]), np.array([[r]]))
    assert np.allclose(res.K, (B_DI.T @ Ps) / r, rtol=4 * EPS, atol=0)
    # closed loop s^2 + k2 s + k1: stable, poles at its roots (rounding of a 2 x 2 eig)
    assert np.all(res.poles.real < 0)
    assert np.allclose(np.sort_complex(res.poles), np.sort_complex(np.roots([1.0, k2, k1])), rtol=1e-10)


def _random_weights(rng, n, m):
    """Random SPD ``Q`` (n x n) and ``R`` (m x m), both with off-diagonal entries and unequal scales."""
    M = rng.standard_normal((n, n))
    Q = M @ M.T + 0.1 * np.eye(n)
    N = rng.standard_normal((m, m))
    R = N @ N.T + 0.5 * np.diag(np.arange(1.0, m + 1))
    return Q, R


@pytest.mark.parametrize("seed, n, m", [(1, 3, 1), (2, 4, 2), (3, 5, 3), (4, 4, 3)])
def test_lqr_random_against_an_independent_riccati_solver(seed, n, m):
    rng = np.random.default_rng(seed)
    A, B = rng.standard_normal((n, n)), rng.standard_normal((n, m))
    Q, R = _random_weights(rng, n, m)
    res = lqr(A, B, Q, R)
    P = _care_laub(A, B, Q, R)
    K = np.linalg.solve(R, B.T @ P)
    # two backward-stable solvers on a Riccati equation of moderate condition (random O(1) data): they
    # agree to its condition number times eps, 2e-14 relative seen here; 1e-11 leaves a factor 500
    assert np.max(np.abs(res.P - P)) <= 1e-11 * np.linalg.norm(P)
    assert np.linalg.norm(res.K - K) <= 1e-11 * np.linalg.norm(K)
    # the Riccati residual of the package's solution at the rounding level of its terms (n^2 eps)
    assert _riccati_residual(A, B, Q, R, res.P) <= 100 * n * n * EPS
    # stabilising: A - B K Hurwitz; P symmetric positive definite (Q > 0)
    assert np.all(np.linalg.eigvals(A - B @ res.K).real < 0)
    assert np.min(np.linalg.eigvalsh(0.5 * (res.P + res.P.T))) > 0
    assert np.allclose(np.sort_complex(res.poles), np.sort_complex(np.linalg.eigvals(A - B @ K)), rtol=1e-8)


#: Bryson's rule of the package as documented (supercav.control.core, DesignSpec.lqr_q): the deviations
#: considered "large", written out here again (not imported), and a 10 deg deflection.
BRYSON_DOC = {"z": 0.1, "theta": math.radians(2.0), "w": 0.5, "q": math.radians(10.0), "u": 1.0}
BRYSON_DEFLECTION = math.radians(10.0)


@pytest.fixture(scope="module", params=["paper", "dk2003"])
def model_lm(request):
    return request.param, linearize(trim(PitchModel(*preset(request.param))))


def test_bryson_lqr_of_the_models_against_scipy(model_lm):
    name, lm = model_lm
    c = design_controller(lm, DesignSpec(controller="lqr"))
    fb = c.feedback_states
    assert fb == {"paper": ("w", "q"), "dk2003": ("z", "theta", "w", "q")}[name]
    idx = [lm.state_names.index(s) for s in fb]
    A, B = lm.A[np.ix_(idx, idx)], lm.B[idx, :]
    m = B.shape[1]
    Q = np.diag([1.0 / BRYSON_DOC[s] ** 2 for s in fb])
    R = np.eye(m) / BRYSON_DEFLECTION ** 2
    # the weights used are the rule's, to the rounding of one square and one division
    assert np.allclose(c.design.Q, Q, rtol=4 * EPS, atol=0) and np.allclose(c.design.R, R, rtol=4 * EPS, atol=0)
    P = sla.solve_continuous_are(A, B, Q, R)
    K = np.linalg.inv(R) @ B.T @ P
    # same solver on the same matrices, K formed by another product order (an inverse, not a solve):
    # rounding of an m x n product only, 100 eps relative to ||K|| (3 eps seen)
    Kc = c.K[:, idx]
    assert np.linalg.norm(Kc - K) <= 100 * EPS * np.linalg.norm(K)
    assert np.all(np.delete(c.K, idx, axis=1) == 0.0)           # the states not fed back: exactly zero
    # Laub's method as well: the two solvers agree to the Riccati equation's conditioning times eps (the
    # dk2003 closed loop spans -859 to -7.6 rad/s: 1.5e-12 seen, against 1e-14 for a random case); 1e-10
    Pl = _care_laub(A, B, Q, R)
    assert np.linalg.norm(Kc - np.linalg.solve(R, B.T @ Pl)) <= 1e-10 * np.linalg.norm(K)
    # the Riccati residual at the rounding of its terms, as for the random cases (3e-16 seen)
    assert _riccati_residual(A, B, Q, R, c.design.P) <= 100 * len(fb) ** 2 * EPS
    # stable closed loop on the feedback states, and the design's poles are those of A - B K
    assert np.all(np.linalg.eigvals(A - B @ Kc).real < 0)
    # (eigenvalues of a closed loop spanning 2 decades, rounding times their condition: 1e-10 relative)
    assert np.allclose(np.sort_complex(c.design.poles), np.sort_complex(np.linalg.eigvals(A - B @ K)), rtol=1e-10)


def test_bryson_lqr_of_the_models_against_python_control(model_lm):
    control = pytest.importorskip("control")
    _, lm = model_lm
    c = design_controller(lm, DesignSpec(controller="lqr"))
    idx = [lm.state_names.index(s) for s in c.feedback_states]
    A, B = lm.A[np.ix_(idx, idx)], lm.B[idx, :]
    Q = np.diag([1.0 / BRYSON_DOC[s] ** 2 for s in c.feedback_states])
    R = np.eye(B.shape[1]) / BRYSON_DEFLECTION ** 2
    K, S, E = control.lqr(A, B, Q, R)
    # python-control's own argument handling and gain formula; its solver is SLICOT's SB02MD where slycot
    # is installed, else scipy's: the Riccati conditioning of the models allows 1e-10, as for Laub's method
    assert np.linalg.norm(c.K[:, idx] - np.asarray(K)) <= 1e-10 * np.linalg.norm(K)
    assert np.allclose(np.sort_complex(c.design.poles), np.sort_complex(np.asarray(E)), rtol=1e-10)


@pytest.mark.parametrize("seed, n, m", [(2, 4, 2), (5, 3, 1)])
def test_lqr_random_against_python_control(seed, n, m):
    control = pytest.importorskip("control")
    rng = np.random.default_rng(seed)
    A, B = rng.standard_normal((n, n)), rng.standard_normal((n, m))
    Q, R = _random_weights(rng, n, m)    # non-diagonal R: R^-1 B'P is not B'P R^-1 nor B'P / diag(R)
    K, S, E = control.lqr(A, B, Q, R)
    res = lqr(A, B, Q, R)
    # random O(1) data, moderate Riccati conditioning (as the Laub comparison above: 2e-13 seen there)
    assert np.linalg.norm(res.K - np.asarray(K)) <= 1e-11 * np.linalg.norm(K)
    assert np.max(np.abs(res.P - np.asarray(S))) <= 1e-11 * np.linalg.norm(S)


# ============================================================================ placement
def _eig_cond(M):
    """Eigenvalues of M and their condition numbers ``||y|| ||x|| / |y^H x|`` (Wilkinson), from scipy's
    left and right eigenvectors (not the engine's X)."""
    w, vl, vr = sla.eig(M, left=True, right=True)
    s = np.linalg.norm(vl, axis=0) * np.linalg.norm(vr, axis=0) / np.abs(np.sum(vl.conj() * vr, axis=0))
    return w, s


#: Safety factor of the first-order bound |w_i - p_i| <= C eps s_i (||A|| + ||B|| ||K||): the engine is
#: backward stable (its K places the poles of a problem within a few eps of (A, B)) and eig is backward
#: stable; over these cases the error is at most 0.9 of the bound at C = 1, so C = 10 leaves a factor 10.
#: For the multi-input cases the bound is at most 5e-11 |p|: it resolves the 1e-9 |p| imaginary part that
#: a realness tolerance 1e6 too wide would drop (moving -1 +- 1e-9j to -1, -1).
BOUND_C = 10.0


def _assert_placed(A, B, K, P):
    """The requested poles P are the eigenvalues of A - B K (matched one to one), within the bound;
    returns the bound per pole."""
    P = np.asarray(P, dtype=complex)
    w, s = _eig_cond(A - B @ K)
    d = np.abs(P[:, None] - w[None, :])
    rows, cols = linear_sum_assignment(d)
    scale = np.linalg.norm(A, 2) + np.linalg.norm(B, 2) * np.linalg.norm(K, 2)
    bound = BOUND_C * EPS * s[cols] * scale
    err = d[rows, cols]
    assert np.all(err <= bound), f"poles {P} placed at {w[cols]}: error {err} > bound {bound}"
    return bound


def _place_quiet(A, B, P, **kw):
    """place() where any warning is a failure; pole_tol=inf (the accuracy figure's own warning is
    legitimate on a nearly defective request and is checked by the bound instead)."""
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        return place(A, B, P, pole_tol=np.inf, **kw)


NEAR_REAL_6 = [-1 + 1e-6j, -1 - 1e-6j]
NEAR_REAL_9 = [-1 + 1e-9j, -1 - 1e-9j]
NEAR_EQUAL = [-1.0, -1.0 - 1e-7]
REPEATED = [-1.0, -1.0]
REQUESTS = {"near-real-1e-6": NEAR_REAL_6, "near-real-1e-9": NEAR_REAL_9, "near-equal-1e-7": NEAR_EQUAL,
            "repeated": REPEATED}


def _random_system(seed, n, m):
    rng = np.random.default_rng(seed)
    return rng.standard_normal((n, n)), rng.standard_normal((n, m))


def _request(kind, n):
    return np.array(REQUESTS[kind] + list(-np.arange(2.0, n)), dtype=complex)


def _check_requested_kept(pl, P):
    # a pair 1e-9 |p| off the real axis is complex for the engine (its realness tolerance is 1e-10 |p|),
    # and the requested list comes back as given (exact conjugates here)
    assert np.array_equal(np.sort_complex(pl.requested), np.sort_complex(P))


# case families of the engine: rank(B) = n ("normal", n = 1, 2 and >= 3), 1 < rank(B) < n ("robust" and
# "knv"), rank(B) = 1 ("unique"), and the Schur-type method; each with every request its input count admits
MULTI = [(11, 2, 2, "auto", "normal"), (12, 3, 3, "auto", "normal"), (13, 4, 2, "auto", "robust"),
         (14, 5, 2, "auto", "robust"), (15, 6, 3, "auto", "robust"), (16, 4, 3, "auto", "robust"),
         (13, 4, 2, "knv", "knv"), (14, 5, 2, "knv", "knv"), (13, 4, 2, "robust", "robust"),
         (11, 2, 2, "robust", "normal"), (17, 4, 2, "schur", "schur")]


# (a repeated pole and the Schur-type method: a Jordan block may result, see the next test)
MULTI_CASES = [(k, *c) for c in MULTI for k in sorted(REQUESTS) if not (k == "repeated" and c[3] == "schur")]


@pytest.mark.parametrize("kind, seed, n, m, method, expect", MULTI_CASES,
                         ids=[f"{c[2]}x{c[3]}-{c[4]}-{c[0]}" for c in MULTI_CASES])
def test_multi_input_placement_of_delicate_requests(kind, seed, n, m, method, expect):
    A, B = _random_system(seed, n, m)
    P = _request(kind, n)
    pl = _place_quiet(A, B, P, method=method)
    assert pl.method == expect
    _check_requested_kept(pl, P)
    bound = _assert_placed(A, B, pl.K, P)
    if method != "schur":
        # two inputs or more: a well-conditioned closed loop exists and is found (kappa_2 small), so the
        # bound resolves the imaginary part 1e-9 |p| that a realness tolerance 1e6 too wide drops, 10x over
        assert np.all(bound < 1e-10 * np.abs(P))


def test_schur_method_on_a_repeated_pole():
    # the Schur-type method with a pole repeated within rank(B) = 2: a defective closed loop may result;
    # the characteristic polynomial is well conditioned even there (coefficients: rounding times
    # ||A_cl||^k, 1e-10 relative)
    A, B = _random_system(17, 4, 2)
    P = _request("repeated", 4)
    pl = _place_quiet(A, B, P, method="schur")
    assert pl.method == "schur"
    assert np.allclose(np.poly(A - B @ pl.K), np.poly(P).real, rtol=1e-10, atol=1e-10)


def _ackermann(A, b, poles):
    """Ackermann's formula ``K = e_n' C^-1 phi(A)``: the unique single-input gain, the textbook way."""
    n = A.shape[0]
    C = np.column_stack([np.linalg.matrix_power(A, k) @ b for k in range(n)])
    c = np.real(np.poly(poles))
    phi = sum(ck * np.linalg.matrix_power(A, n - k) for k, ck in enumerate(c))
    return np.linalg.solve(C.T, np.eye(n)[:, -1])[None, :] @ phi


SINGLE = [(21, 2), (22, 3), (23, 4)]


@pytest.mark.parametrize("kind", ["near-real-1e-6", "near-real-1e-9", "near-equal-1e-7"])
@pytest.mark.parametrize("seed, n", SINGLE)
def test_single_input_placement_of_delicate_requests(kind, seed, n):
    A, B = _random_system(seed, n, 1)
    P = _request(kind, n)
    # one input: the gain is unique and the request is distinct, so no Schur fallback, no warning
    pl = _place_quiet(A, B, P)
    assert pl.method == "unique"
    _check_requested_kept(pl, P)
    # the closed loop is nearly defective (s_i ~ 1 / separation): the first-order bound still holds
    _assert_placed(A, B, pl.K, P)
    # Ackermann's gain: well conditioned here (controllability matrix of a random pair of at most 4
    # states), the gains agree to cond(C) eps ||phi(A)||: 4e-12 relative seen, 1e-10 leaves a factor 25
    K = _ackermann(A, B, P)
    assert np.linalg.norm(pl.K - K) <= 1e-10 * np.linalg.norm(K)


def test_single_input_repeated_pole_is_a_flagged_schur_assignment():
    # a pole repeated twice with one input: no diagonalisable closed loop; the flagged Schur fallback,
    # whose gain is still the unique one (Ackermann), and a double root of the characteristic polynomial
    A, B = _random_system(22, 3, 1)
    P = np.array([-1.0, -1.0, -2.0])
    # pole_tol = 1: the Jordan block's poles are accurate to about sqrt(eps) times the system's scale only
    # (7.5e-7 here), which the accuracy warning would flag as well; the fallback's own warning must come
    with pytest.warns(RuntimeWarning, match=r"requested 2 times, more than rank\(B\) = 1"):
        pl = place(A, B, P, pole_tol=1.0)
    assert pl.method == "schur"
    K = _ackermann(A, B, P)
    assert np.linalg.norm(pl.K - K) <= 1e-10 * np.linalg.norm(K)      # as in the test above
    assert np.allclose(np.poly(A - B @ pl.K), np.poly(P), rtol=1e-10, atol=1e-10)  # rounding x ||A_cl||^3


@pytest.fixture(scope="module")
def models():
    out = {}
    for name in ("paper", "dk2003"):
        lm = linearize(trim(PitchModel(*preset(name))))
        fb = ("w", "q") if name == "paper" else ("z", "theta", "w", "q")
        sub = lm.reduced(fb)
        out[name] = (sub.A, sub.B)
    A, B = out["dk2003"]
    out["dk2003-fin-only"] = (A, B[:, 1:])          # one input: the fins
    return out


# (a repeated pole with one input, beyond rank(B): the flagged Schur fallback, tested above)
MODEL_CASES = [(name, expect, k) for name, expect in (("paper", "normal"), ("dk2003", "robust"),
                                                       ("dk2003-fin-only", "unique"))
               for k in sorted(REQUESTS) if not (k == "repeated" and expect == "unique")]


@pytest.mark.parametrize("name, expect, kind", MODEL_CASES, ids=[f"{c[0]}-{c[2]}" for c in MODEL_CASES])
def test_model_placement_of_delicate_requests(models, name, expect, kind):
    A, B = models[name]
    n, m = B.shape
    # the poles at the models' time scale (open-loop eigenvalues 15 to 370 1/s): -5 (1 +- 1e-6 j), -10 ...,
    # the same relative closeness as -1 +- 1e-6 j
    P = 5.0 * _request(kind, n)
    pl = _place_quiet(A, B, P)
    assert pl.method == expect
    _check_requested_kept(pl, P)
    bound = _assert_placed(A, B, pl.K, P)
    if m > 1:
        # the bound resolves the imaginary part 1e-9 |p| that a realness tolerance 1e6 too wide drops
        # (dk2003: ||B|| ||K|| overstates the rounding of B K, the bound is 4.7e-11 |p|, still 20x finer)
        assert np.all(bound < 1e-10 * np.abs(P))


@pytest.mark.parametrize("n, m", [(4, 2), (3, 2), (2, 2)])
def test_batch_placement_of_delicate_requests(n, m):
    # place_batch (vectorised over the members, its own snapping of near-real poles): every request kind
    # on several seeded systems in one batch, each member checked like a single placement
    kinds = sorted(REQUESTS)
    systems = [_random_system(100 + 10 * n + k, n, m) for k in range(2 * len(kinds))]
    A = np.array([s[0] for s in systems])
    B = np.array([s[1] for s in systems])
    P = np.array([_request(kinds[k % len(kinds)], n) for k in range(len(systems))])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        res = place_batch(A, B, P)
    for k in range(len(systems)):
        bound = _assert_placed(A[k], B[k], res.K[k], P[k])
        # as for place: the bound resolves a dropped 1e-9 |p| imaginary part 10x over
        assert np.all(bound < 1e-10 * np.abs(P[k])), (k, res.method[k])

"""Tests of the robust pole placement engine (supercav.control.placement)."""

import warnings

import numpy as np
import pytest

from supercav.control.placement import place, place_batch, robustness

# Byers-Nash collection, closed loop A - B K (sources in the module docstring of each case).
BN = {
    # KNV 1985, example 1 (chemical reactor)
    "BN1": (np.array([[1.38, -0.2077, 6.715, -5.676], [-0.5814, -4.29, 0, 0.675],
                      [1.067, 4.273, -6.654, 5.893], [0.048, 4.273, 1.343, -2.104]]),
            np.array([[0, 0], [5.679, 0], [1.136, -3.146], [1.136, 0]]),
            [-0.2, -0.5, -5.0566, -8.6659]),
    # KNV 1985, example 2 (distillation column)
    "BN2": (np.array([[-0.1094, 0.0628, 0, 0, 0], [1.306, -2.132, 0.9807, 0, 0],
                      [0, 1.595, -3.149, 1.547, 0], [0, 0.0355, 2.632, -4.257, 1.855],
                      [0, 0.00227, 0, 0.1636, -0.1625]]),
            np.array([[0, 0], [0.0638, 0], [0.0838, -0.1396], [0.1004, -0.206], [0.0063, -0.0128]]),
            [-0.2, -0.5, -1, -1 + 1j, -1 - 1j]),
    # nuclear rocket engine (Byers-Nash)
    "BN3": (np.array([[-65, 65, -19.5, 19.5], [0.1, -0.1, 0, 0], [1, 0, -0.5, -1], [0, 0, 0.4, 0]]),
            np.array([[65, 0], [0, 0], [0, 0], [0, 0.4]]), [-1, -2, -3, -4]),
    # Atkinson (Byers-Nash)
    "BN4": (np.array([[0, 1, 0], [0, 0, 1], [-6, -11, -6]]), np.array([[1, 1], [0, 1], [1, 1]]),
            [-1, -2, -3]),
}


@pytest.mark.parametrize("name", sorted(BN))
def test_literature_poles_placed(name):
    A, B, P = BN[name]
    pl = place(A, B, P)
    # well-conditioned cases (kappa_2 < 1e4): the accuracy target 1e-13
    assert pl.pole_error <= 1e-13
    assert pl.cond_X <= pl.start_cond_X * (1 + 1e-12)  # rounding of the same kappa_2 evaluation


def _kappa(X):
    X = np.asarray(X) / np.linalg.norm(X, axis=0)
    return np.linalg.cond(X)


def _scipy_best(A, B, P):
    import scipy.signal as ss
    best = np.inf
    for method in ("YT", "KNV0"):
        for kw in ({}, {"maxiter": 1000, "rtol": 1e-10}):
            try:
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")
                    best = min(best, _kappa(ss.place_poles(A, B, P, method=method, **kw).X))
            except ValueError:   # KNV0 refuses complex poles
                pass
    return best


# scipy's own place_poles test systems (scipy/signal/tests/test_ltisys.py) and its docstring
# example, which reshapes B row-major and so differs from BN1.
SCIPY_CASES = {
    "scipy-doc": (np.array([1.380, -0.2077, 6.715, -5.676, -0.5814, -4.290, 0, 0.6750, 1.067, 4.273,
                            -6.654, 5.893, 0.0480, 4.273, 1.343, -2.104]).reshape(4, 4),
                  np.array([0, 5.679, 1.136, 1.136, 0, 0, -3.146, 0]).reshape(4, 2),
                  [-0.2, -0.5, -5.0566, -8.6659]),
    "scipy-complex": (np.array([1.380, -0.2077, 6.715, -5.676, -0.5814, -4.290, 0, 0.6750, 1.067, 4.273,
                                -6.654, 5.893, 0.0480, 4.273, 1.343, -2.104]).reshape(4, 4),
                      np.array([0, 5.679, 1.136, 1.136, 0, 0, -3.146, 0]).reshape(4, 2),
                      [-0.2 + 1j, -0.2 - 1j, -5.0566, -8.6659]),
}


@pytest.mark.parametrize("name", sorted(BN) + sorted(SCIPY_CASES))
def test_kappa_not_worse_than_scipy(name):
    A, B, P = {**BN, **SCIPY_CASES}[name]
    pl = place(A, B, P)
    # issue target: kappa_2 within 1.01 x the best of scipy YT and KNV0 (default and tight settings)
    assert pl.cond_X <= 1.01 * _scipy_best(A, B, P)
    # the reported X is the eigenvector matrix: A_cl X = X diag(poles) to rounding (kappa_2 eps scale)
    Acl = A - B @ pl.K
    res = np.linalg.norm(Acl @ pl.X - pl.X * pl.requested) / np.linalg.norm(Acl)
    assert res <= 1e-12 * pl.cond_X
    assert np.allclose(np.linalg.norm(pl.X, axis=0), 1.0, atol=1e-14)  # unit columns to rounding


def test_conjugates_not_adjacent_and_user_order_kept():
    A, B, P = BN["BN2"]
    P2 = [-1 + 1j, -0.2, -0.5, -1, -1 - 1j]          # pair split across the list
    pl = place(A, B, P2)
    assert np.allclose(pl.requested, P2, rtol=0, atol=0)
    # matched one to one in the user's order; accuracy target 1e-13 (kappa_2 < 1e4)
    assert np.max(np.abs(pl.poles - np.array(P2)) / np.abs(P2)) <= 1e-13


def test_full_rank_two_complex_pair_two_normal_loops():
    A = np.array([[1.0, 2.0], [3.0, 4.0]])
    B = np.array([[1.0, 0.5], [0.2, 1.0]])
    a, b = -1.0, 2.0
    pl = place(A, B, [a + b * 1j, a - b * 1j])
    assert pl.method == "normal" and len(pl.alternatives) == 1
    loops = [A - B @ q.K for q in (pl, *pl.alternatives)]
    expect = [np.array([[a, b], [-b, a]]), np.array([[a, -b], [b, a]])]
    # both normal closed loops appear (rounding of B^-1 (A - M): 1e-12 relative)
    for M in expect:
        assert min(np.abs(L - M).max() for L in loops) <= 1e-12
    assert pl.norm_K <= pl.alternatives[0].norm_K
    assert abs(pl.cond_X - 1) <= 1e-12 and abs(pl.alternatives[0].cond_X - 1) <= 1e-12  # orthonormal X


def test_full_rank_two_real_poles_least_gain():
    A = np.array([[1.0, 2.0], [3.0, 4.0]])
    B = np.array([[1.0, 0.5], [0.2, 1.0]])
    pl = place(A, B, [-1.0, -3.0])
    assert abs(pl.cond_X - 1) <= 1e-12                       # orthonormal eigenvectors
    Bi = np.linalg.inv(B)
    grid = np.linspace(0, np.pi, 20001)
    norms = [np.linalg.norm(Bi @ (A - np.array([[np.cos(t), -np.sin(t)], [np.sin(t), np.cos(t)]])
                                   @ np.diag([-1.0, -3.0]) @ np.array([[np.cos(t), np.sin(t)],
                                                                       [-np.sin(t), np.cos(t)]])))
             for t in grid]
    # grid step 1.6e-4 rad: the grid minimum lies above the true one by O(step^2)
    assert pl.norm_K <= min(norms) + 1e-6


def test_full_rank_three_states_normal():
    rng = np.random.default_rng(3)
    A, B = rng.standard_normal((3, 3)), rng.standard_normal((3, 3))
    pl = place(A, B, [-1, -2 + 1j, -2 - 1j])
    assert pl.method == "normal"
    assert abs(pl.cond_X - 1) <= 1e-12                       # orthonormal X
    assert pl.pole_error <= 1e-13                            # normal closed loop: perfectly conditioned
    assert all(a.norm_K >= pl.norm_K for a in pl.alternatives)


def test_single_input_unique_gain():
    pl = place([[0, 1], [0, 0]], [[0], [1]], [-1, -2])
    # Ackermann by hand: s^2 + 3 s + 2 -> K = [2, 3]; rounding only
    assert np.allclose(pl.K, [[2.0, 3.0]], rtol=0, atol=1e-13)
    assert pl.method == "unique"


def test_single_input_badly_scaled_but_controllable():
    # A = diag(-1..-12), b = ones: controllable (distinct eigenvalues, b has no zero
    # entry), but the controllability matrix is numerically rank deficient
    n = 12
    A, b = np.diag(-np.arange(1.0, n + 1)), np.ones((n, 1))
    C = np.hstack([np.linalg.matrix_power(A, k) @ b for k in range(n)])
    assert np.linalg.matrix_rank(C) < n
    P = -np.arange(1.0, n + 1) - 0.5
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")   # kappa_2 is large here: an accuracy warning is legitimate
        pl = place(A, b, P)
    # single input, kappa_2(X) ~ 1e8: the poles are that sensitive; 1e-6 is well above eps * kappa
    assert pl.pole_error <= 1e-6


def test_rank_deficient_B_same_closed_loop_as_reduced():
    A, B, P = BN["BN1"]
    Bd = np.column_stack([B, B[:, 0] + 2 * B[:, 1]])
    pl, pl2 = place(A, Bd, P), place(A, B, P)
    assert pl.K.shape == (3, 4)
    assert pl.pole_error <= 1e-13                           # issue target, well-conditioned case
    # same admissible subspaces: same optimum of kappa_2 up to the refinement tolerance
    assert abs(pl.cond_X - pl2.cond_X) <= 1e-3 * pl2.cond_X


def test_repeated_pole_beyond_rank_schur_fallback():
    rng = np.random.default_rng(4)
    A, B = rng.standard_normal((4, 4)), rng.standard_normal((4, 2))
    P = [-1.0, -1.0, -1.0, -2.0]
    with pytest.warns(RuntimeWarning, match="defective"):
        pl = place(A, B, P)
    assert pl.method == "schur" and "defective" in pl.note
    # the characteristic polynomial is well conditioned even where the Jordan block's
    # eigenvalues are not: coefficients to 1e-10 relative (rounding times ||A_cl||^k)
    coef = np.poly(A - B @ pl.K)
    assert np.allclose(coef, np.poly(P), rtol=1e-10, atol=1e-10)
    with pytest.raises(ValueError, match="repeated 3 times"):
        place(A, B, P, method="robust")


def test_schur_method_distinct_poles():
    A, B, P = BN["BN1"]
    pl = place(A, B, P, method="schur")
    assert pl.pole_error <= 1e-12       # Schur-type assignment is backward stable
    assert pl.method == "schur"


def test_schur_method_single_input_backward_stable():
    # regression: with one input, a 2x2 block (an open-loop complex pair, or two real
    # eigenvalues receiving a pair) was assigned by least squares, leaving poles off by O(1)
    rng = np.random.default_rng(5)
    for _ in range(40):
        n = int(rng.integers(2, 9))
        A, B = rng.standard_normal((n, n)), rng.standard_normal((n, 1))
        npair = int(rng.integers(0, n // 2 + 1))
        pr = -rng.uniform(0.5, 5.0, npair) + 1j * rng.uniform(0.2, 3.0, npair)
        P = np.concatenate([-rng.uniform(0.5, 5.0, n - 2 * npair), pr, pr.conj()])
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")    # high kappa_2: forward error warnings expected
            pl = place(A, B, P, method="schur")
        assert pl.backward_error(A, B) <= 100 * np.finfo(float).eps   # backward stable, small factor


def test_uncontrollable_mode_named():
    with pytest.raises(ValueError, match=r"uncontrollable mode\(s\) at 3"):
        place(np.diag([1.0, 2.0, 3.0]), [[1.0], [1.0], [0.0]], [-1, -2, -3])


def _bench_random(n, seed):
    """The seeded random case of benchmarks/place_bench.py (m = max(2, n/5), n/4 pairs)."""
    rng = np.random.default_rng(seed)
    A, B = rng.standard_normal((n, n)), rng.standard_normal((n, max(2, n // 5)))
    re = -rng.uniform(0.5, 5.0, n - 2 * (n // 4))
    pr = -rng.uniform(0.5, 5.0, n // 4) + 1j * rng.uniform(0.2, 3.0, n // 4)
    return A, B, np.concatenate([re, pr, pr.conj()])


def test_backward_error_at_roundoff_where_forward_error_is_not():
    # n = 10 random system of the benchmark (seed 1): the forward pole error sits at the
    # rounding of eig itself (eps c_i ||A_cl|| / |p_i|), the backward error at roundoff
    A, B, P = _bench_random(10, 1)
    pl = place(A, B, P)
    assert pl.backward_error(A, B) <= 10 * np.finfo(float).eps   # a few roundings of A - B K
    r = robustness(A - B @ pl.K)
    Acl = A - B @ pl.K
    floor = np.finfo(float).eps * r.eig_cond * np.linalg.norm(Acl, 2) / np.abs(pl.poles)
    assert np.all(np.abs(pl.poles - pl.requested) / np.abs(pl.requested) <= floor)


def test_default_maxiter_converges_at_n20():
    # the L-BFGS refinement of a 20-state system needs about 450 iterations in all; the
    # default budget must not raise a spurious non-convergence warning
    A, B, P = _bench_random(20, 0)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        pl = place(A, B, P)
    assert pl.converged


def _hidden_uncontrollable(seed, modes_block):
    """A random 6-state / 2-input system with the uncontrollable block ``modes_block``
    (2 x 2), hidden by a random similarity."""
    rng = np.random.default_rng(seed)
    At = np.zeros((6, 6))
    At[:4, :4] = rng.standard_normal((4, 4))
    At[:4, 4:] = rng.standard_normal((4, 2))
    At[4:, 4:] = modes_block
    Bt = np.zeros((6, 2))
    Bt[:4] = rng.standard_normal((4, 2))
    T = rng.standard_normal((6, 6))
    return T @ At @ np.linalg.inv(T), T @ Bt


def test_partial_placement_keeps_uncontrollable_modes():
    A, B = _hidden_uncontrollable(0, np.array([[-1.0, 2.0], [-2.0, -1.0]]))   # modes -1 +- 2j
    P = [-4 + 1j, -1 - 2j, -2, -3, -1 + 2j, -4 - 1j]     # the kept pair among the request
    with pytest.raises(ValueError, match=r"uncontrollable mode\(s\) at -1\+2j, -1-2j"):
        place(A, B, P)
    pl = place(A, B, P, uncontrollable="keep")
    w = np.linalg.eigvals(A - B @ pl.K)
    assert np.allclose(np.sort_complex(w), np.sort_complex(P), rtol=0, atol=1e-9)
    assert pl.pole_error <= 1e-12
    assert "partial placement" in pl.note
    # X holds the eigenvectors of A - B K in the user's order, unit columns
    assert np.linalg.norm((A - B @ pl.K) @ pl.X - pl.X * pl.poles) <= 1e-11 * np.linalg.norm(A)
    assert np.allclose(np.linalg.norm(pl.X, axis=0), 1.0)
    assert pl.cond_X == pytest.approx(np.linalg.cond(pl.X), rel=1e-12)
    # only the 4 controllable poles: the modes are appended to the request
    pl4 = place(A, B, [-2, -3, -4 + 1j, -4 - 1j], uncontrollable="keep")
    assert pl4.requested.size == 6 and pl4.pole_error <= 1e-12
    assert np.allclose(np.sort_complex(pl4.requested[4:]), [-1 - 2j, -1 + 2j])


def test_partial_placement_bad_requests():
    A, B = _hidden_uncontrollable(1, np.array([[-1.0, 0.0], [0.0, 0.5]]))     # modes -1, 0.5
    with pytest.raises(ValueError, match="uncontrollable mode .* is not among the requested poles"):
        place(A, B, [-1, -2, -3, -4, -5, -6], uncontrollable="keep")
    with pytest.raises(ValueError, match="need 6 poles .* or the 4 poles"):
        place(A, B, [-1, -2, -3], uncontrollable="keep")
    with pytest.raises(ValueError, match="uncontrollable must be one of"):
        place(A, B, [-1, -2, -3, -4], uncontrollable="ignore")
    with pytest.warns(RuntimeWarning, match="0.5 kept in the closed right half-plane"):
        pl = place(A, B, [-2, -3, -4, -5], uncontrollable="keep")
    assert pl.pole_error <= 1e-12


def test_batch_uncontrollable_mode_on_a_requested_pole():
    # the mode -2 is requested, so the vectorised placement meets the request; the PBH
    # screen must still send the member to place, as a loop would raise
    rng = np.random.default_rng(3)
    At = np.zeros((4, 4))
    At[:3, :3] = rng.standard_normal((3, 3))
    At[:3, 3] = 1.0
    At[3, 3] = -2.0
    Bt = np.zeros((4, 2))
    Bt[:3] = rng.standard_normal((3, 2))
    T = rng.standard_normal((4, 4))
    A = np.array([rng.standard_normal((4, 4)), T @ At @ np.linalg.inv(T)])
    B = np.array([rng.standard_normal((4, 2)), T @ Bt])
    P = np.array([[-1.0, -2.0, -3.0, -4.0]] * 2)
    with pytest.raises(ValueError, match=r"system 1: uncontrollable mode\(s\) at -2"):
        place_batch(A, B, P)
    res = place_batch(A, B, P, uncontrollable="keep")
    assert np.all(res.pole_error <= 1e-12)
    assert np.allclose(res.K[1], place(A[1], B[1], P[1], uncontrollable="keep").K, rtol=0, atol=1e-12)


@pytest.mark.parametrize("A, B, P, msg", [
    (np.zeros((2, 3)), np.zeros((2, 1)), [-1, -2], "square"),
    (np.eye(2), np.ones((3, 1)), [-1, -2], "rows"),
    (np.array([[np.nan, 0], [0, 1]]), np.ones((2, 1)), [-1, -2], "NaN"),
    (np.eye(2), np.array([[np.inf], [1.0]]), [-1, -2], "NaN or inf"),
    (np.eye(2), np.ones((2, 1)), [-1 + 1j, -2], "conjugate"),
    (np.eye(2), np.ones((2, 1)), [-1, -2, -3], "need 2 poles"),
    (np.eye(2), np.ones((2, 1)), [-1, np.nan], "NaN"),
    (np.eye(2), np.zeros((2, 1)), [-1, -2], "B is zero"),
])
def test_bad_input(A, B, P, msg):
    with pytest.raises(ValueError, match=msg):
        place(A, B, P)


def test_bad_method():
    with pytest.raises(ValueError, match="method must be"):
        place(np.eye(2), np.eye(2), [-1, -2], method="magic")


def test_non_convergence_warns_with_figure():
    A, B, P = BN["BN2"]
    with pytest.warns(RuntimeWarning, match=r"did not converge.*kappa_2\(X\) reached"):
        pl = place(A, B, P, maxiter=1)
    assert not pl.converged


def test_robustness_figures():
    r = robustness(np.diag([-1.0, -2.0]))
    # normal matrix: stability radius = distance of the spectrum to the axis; rounding only
    assert abs(r.stability_radius - 1.0) <= 1e-9 and r.departure_rel == 0.0
    assert np.allclose(r.eig_cond, 1.0, atol=1e-14)
    J = np.array([[-1.0, 10.0], [0.0, -1.0]])
    rj = robustness(J)
    # sigma_min(i w I - J) over w by brute force on a fine grid (grid error << 1e-4)
    w = np.linspace(-20, 20, 40001)
    sm = min(np.linalg.svd(1j * x * np.eye(2) - J, compute_uv=False)[-1] for x in w[::10])
    assert rj.stability_radius <= sm + 1e-9 and rj.stability_radius >= sm - 1e-4
    assert rj.departure == pytest.approx(10.0, rel=1e-12)   # Henrici: ||N||_F of the Schur form
    pl = place(*BN["BN1"])
    # two routes to the same figures (eig order differs): agree to the refinement's rounding
    assert np.allclose(np.sort(pl.robustness(*BN["BN1"][:2]).eig_cond), np.sort(pl.eig_cond), rtol=1e-6)
    assert robustness(np.diag([1.0, -1.0])).stability_radius == 0.0   # unstable: radius 0


# ----------------------------------------------------------------------------- properties
from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402


def _system(seed, n, m, n_pairs):
    rng = np.random.default_rng(seed)
    A, B = rng.standard_normal((n, n)), rng.standard_normal((n, m))
    re = -rng.uniform(0.5, 5.0, n - 2 * n_pairs)
    pr = [complex(-rng.uniform(0.5, 5.0), rng.uniform(0.2, 3.0)) for _ in range(n_pairs)]
    P = np.concatenate([re, pr, np.conj(pr)]).astype(complex)
    return A, B, rng.permutation(P)


PROP = settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])


@PROP
@given(seed=st.integers(0, 2 ** 32 - 1), n=st.integers(3, 7), m=st.integers(2, 3), pairs=st.integers(0, 3))
def test_property_poles_placed_and_never_worse_than_start(seed, n, m, pairs):
    pairs = min(pairs, n // 2)
    A, B, P = _system(seed, n, m, pairs)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")          # accuracy warnings are checked below instead
        pl = place(A, B, P)
    assert pl.cond_X <= pl.start_cond_X * (1 + 1e-9)    # the start is among the candidates
    # pole accuracy ~ eps * kappa_2 * (||A|| + ||B|| ||K||) / |p|: forming A - B K rounds at the size of its
    # terms, which exceed ||A - B K|| when K is large (ill-conditioned B); a factor 1e3 of slack
    scale = (np.linalg.norm(A, 2) + np.linalg.norm(B, 2) * np.linalg.norm(pl.K, 2)) / np.min(np.abs(P))
    assert pl.pole_error <= max(1e-12, 1e3 * np.finfo(float).eps * pl.cond_X ** 2 * scale)


@PROP
@given(seed=st.integers(0, 2 ** 32 - 1), pairs=st.integers(0, 2))
def test_property_probe_never_worse_than_one_start(seed, pairs):
    A, B, P = _system(seed, 4, 2, pairs)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        pl, pl1 = place(A, B, P), place(A, B, P, starts=1)
    # the default keeps the probe's result only where it is better: same kappa_2 or lower
    # (the two share start 0 bit for bit; 1e-12 covers the final kappa_2 evaluation)
    assert pl.cond_X <= pl1.cond_X * (1 + 1e-12)


@PROP
@given(seed=st.integers(0, 2 ** 32 - 1), shape=st.sampled_from([(2, 2), (4, 2), (3, 2)]),
       pairs=st.integers(0, 2), N=st.integers(1, 6))
def test_property_batch_equals_loop(seed, shape, pairs, N):
    n, m = shape
    pairs = min(pairs, n // 2)
    systems = [_system(seed + k, n, m, pairs) for k in range(N)]
    A = np.array([s[0] for s in systems])
    B = np.array([s[1] for s in systems])
    P = np.array([s[2] for s in systems])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res = place_batch(A, B, P)
        loop = [place(A[k], B[k], P[k]) for k in range(N)]
    for k, pl in enumerate(loop):
        # same arithmetic in a batch of N: equal up to the rounding of batched BLAS kernels,
        # amplified by the iteration (1e-8 relative on K, 1e-9 on kappa_2)
        assert np.allclose(res.K[k], pl.K, rtol=1e-8, atol=1e-8 * np.abs(pl.K).max())
        assert res.cond_X[k] == pytest.approx(pl.cond_X, rel=1e-9)
        assert res.pole_error[k] <= max(10 * pl.pole_error, 1e-12)
        assert np.allclose(res.poles[k], pl.poles, rtol=1e-8)


def test_batch_bad_input():
    A = np.zeros((3, 2, 2))
    with pytest.raises(ValueError, match="B must have shape"):
        place_batch(A, np.zeros((3, 3, 1)), np.zeros((3, 2)))
    with pytest.raises(ValueError, match="poles must have shape"):
        place_batch(A, np.ones((3, 2, 1)), np.zeros((3, 3)))
    B = np.ones((3, 2, 1))
    A2 = A.copy()
    A2[1, 0, 0] = np.nan
    with pytest.raises(ValueError, match="A of system 1 contains NaN"):
        place_batch(A2, B, -np.ones((3, 2)))
    P = np.array([[-1, -2], [-1 + 1j, -2], [-1, -3]])
    with pytest.raises(ValueError, match="conjugate pairs.*system 1"):
        place_batch(np.array([[[0, 1], [0, 0.0]]] * 3), np.array([[[0], [1.0]]] * 3), P)
    Au = np.array([np.diag([1.0, 2.0])] * 2)
    Bu = np.array([[[1.0], [0.0]]] * 2)
    with pytest.raises(ValueError, match="system 0: uncontrollable mode"):
        place_batch(Au, Bu, -np.ones((2, 2)) * np.array([1, 2]))


# ----------------------------------------------------------------------------- regressions (peer suites)
# scipy's linearised car (scipy/signal/tests/test_ltisys.py, TestPlacePoles.test_complex): B = [0; I]
# and the actuated state 3 feeds nothing, so a real vector lies in every admissible subspace
CAR_A = np.array([[0, 7, 0, 0], [0, 0, 0, 7 / 3], [0, 0, 0, 0], [0, 0, 0, 0.0]])
CAR_B = np.array([[0, 0], [0, 0], [1, 0], [0, 1.0]])


def _matched_error(A, B, K, P):
    """Max relative distance of eig(A - B K) to the requested poles, matched one to one."""
    from scipy.optimize import linear_sum_assignment
    w = np.linalg.eigvals(A - B @ K)
    P = np.asarray(P, dtype=complex)
    _, cols = linear_sum_assignment(np.abs(w[None, :] - P[:, None]))
    return float(np.max(np.abs(w[cols] - P) / np.abs(P)))


@pytest.mark.parametrize("method", ["auto", "knv"])
def test_complex_pairs_with_a_real_vector_in_the_subspaces(method):
    # regression: numpy.linalg.LinAlgError "Singular matrix" (the greedy start made x = conj(x))
    P = [-2 + 1j, -2 - 1j, -2 + 3j, -2 - 3j]
    pl = place(CAR_A, CAR_B, P, method=method)
    assert _matched_error(CAR_A, CAR_B, pl.K, P) <= 1e-13      # kappa_2 ~ 9: rounding only
    # kappa_2 of the unit eigenvectors numpy finds for A - B K (distinct poles: unique up to phase)
    assert pl.cond_X == pytest.approx(_kappa(np.linalg.eig(CAR_A - CAR_B @ pl.K)[1]), rel=1e-12)  # kappa ~ 9


def _zero_column_system(seed, n, m, zeros):
    """Random A with ``zeros`` actuated states feeding nothing (A[:, k] = 0), B = [0; I_m], and
    all-complex poles (n even)."""
    rng = np.random.default_rng(seed)
    A = rng.standard_normal((n, n))
    for k in rng.choice(np.arange(n - m, n), size=zeros, replace=False):
        A[:, k] = 0.0
    B = np.zeros((n, m))
    B[n - m:] = np.eye(m)
    pr = -rng.uniform(0.5, 5.0, n // 2) + 1j * rng.uniform(0.2, 3.0, n // 2)
    return A, B, rng.permutation(np.concatenate([pr, pr.conj()]))


def _controllable(A, B):
    from supercav.control.placement._common import staircase
    return staircase(A, B)[0].size == 0


@PROP
@given(seed=st.integers(0, 2 ** 32 - 1), n=st.sampled_from([4, 6]), m=st.integers(2, 3), data=st.data())
def test_property_zero_column_all_complex(seed, n, m, data):
    # regression: every such system raised LinAlgError in place, and one member aborted place_batch
    zeros = data.draw(st.integers(1, m - 1))
    systems = [_zero_column_system(seed + k, n, m, zeros) for k in range(3)]
    systems = [s for s in systems if _controllable(s[0], s[1])]
    if not systems:
        return
    for A, B, P in systems:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)   # accuracy is asserted below instead
            pl = place(A, B, P)
        # accuracy ~ eps kappa_2 (||A|| + ||B|| ||K||) / |p|, with 1e3 of slack (as in the property above)
        scale = (np.linalg.norm(A, 2) + np.linalg.norm(pl.K, 2)) / np.min(np.abs(P))
        tol = max(1e-12, 1e3 * np.finfo(float).eps * pl.cond_X * scale)
        assert _matched_error(A, B, pl.K, P) <= tol
        # kappa_2(X) is that of the eigenvectors of A - B K (numpy's, unit columns); they move by the same
        # eps kappa_2 scale (at most 5x it over 3000 such systems): the same tol
        assert pl.cond_X == pytest.approx(_kappa(np.linalg.eig(A - B @ pl.K)[1]), rel=tol)
    A = np.array([s[0] for s in systems])
    B = np.array([s[1] for s in systems])
    P = np.array([s[2] for s in systems])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        res = place_batch(A, B, P)
    for k in range(len(systems)):
        scale = (np.linalg.norm(A[k], 2) + np.linalg.norm(res.K[k], 2)) / np.min(np.abs(P[k]))
        tol = max(1e-12, 1e3 * np.finfo(float).eps * res.cond_X[k] * scale)
        assert _matched_error(A[k], B[k], res.K[k], P[k]) <= tol
        assert res.cond_X[k] == pytest.approx(_kappa(np.linalg.eig(A[k] - B[k] @ res.K[k])[1]), rel=tol)  # as above


# scipy's test_tricky_B: the KNV example with a full-rank 4 x 4 B
TRICKY_A = np.array([1.380, -0.2077, 6.715, -5.676, -0.5814, -4.290, 0, 0.6750, 1.067, 4.273,
                     -6.654, 5.893, 0.0480, 4.273, 1.343, -2.104]).reshape(4, 4)
TRICKY_B = np.array([0, 5.679, 1.136, 1.136, 0, 0, -3.146, 0, 1, 2, 3, 4, 5, 6, 7, 8.0]).reshape(4, 4)


def test_full_rank_B_quiet_and_a_true_minimum():
    # regression: five identical "did not converge" warnings (one per unconverged start of the
    # ||K||_F descent) and "5 distinct local minima" that were copies of one
    P = [-0.2, -0.5, -5.0566, -8.6659]
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        pl = place(TRICKY_A, TRICKY_B, P)
    assert pl.converged and pl.alternatives == [] and abs(pl.cond_X - 1) <= 1e-12   # orthonormal X
    # a minimum of ||K||_F over the normal loops Q D Q^T: no small rotation of the eigenvectors
    # lowers it by more than the descent's stopping tolerance allows (rtol 1e-6 on ||K||_F^2)
    Bi = np.linalg.inv(TRICKY_B)
    M = TRICKY_A - TRICKY_B @ pl.K
    rng = np.random.default_rng(0)
    for _ in range(20):
        S = rng.standard_normal((4, 4))
        S = 1e-3 * (S - S.T)
        R = np.linalg.solve(np.eye(4) - S, np.eye(4) + S)          # orthogonal, near I
        assert np.linalg.norm(Bi @ (TRICKY_A - R @ M @ R.T)) ** 2 >= pl.norm_K ** 2 * (1 - 1e-6)


def test_full_rank_B_options_reach_the_descent():
    # regression: the rank(B) = n solver had its own limits and never received maxiter / rtol
    P = [-0.2, -0.5, -5.0566, -8.6659]
    with pytest.warns(RuntimeWarning, match="did not converge") as rec:
        pl = place(TRICKY_A, TRICKY_B, P, maxiter=1)
    assert not pl.converged and pl.iterations == 1
    assert len([w for w in rec if "did not converge" in str(w.message)]) == 1
    loose, tight = place(TRICKY_A, TRICKY_B, P, rtol=1e-2), place(TRICKY_A, TRICKY_B, P, rtol=1e-12)
    assert loose.iterations < tight.iterations and tight.norm_K <= loose.norm_K


@pytest.mark.parametrize("kw, msg", [
    ({"rtol": 42}, r"rtol must be a number in \(0, 1\)"),
    ({"rtol": -1}, r"rtol must be a number in \(0, 1\)"),
    ({"rtol": float("nan")}, r"rtol must be a number in \(0, 1\)"),
    ({"rtol": "1e-6"}, r"rtol must be a number"),
    ({"maxiter": 0}, "maxiter must be an integer >= 1"),
    ({"maxiter": 2.5}, "maxiter must be an integer >= 1"),
    ({"maxiter": True}, "maxiter must be an integer >= 1"),
    ({"sweeps": -1}, "sweeps must be an integer >= 0"),
    ({"starts": 0}, "starts must be None or an integer >= 1"),
    ({"pole_tol": 0.0}, "pole_tol must be a number > 0"),
    ({"pole_tol": float("nan")}, "pole_tol must be a number > 0"),
    ({"method": None}, "method must be one of"),
    ({"uncontrollable": "ignore"}, "uncontrollable must be one of"),
])
def test_options_validated(kw, msg):
    # regression: rtol = 42, -1 and nan were accepted silently (rtol = 42 stopped early at a worse
    # kappa_2 and reported converged)
    A, B, P = BN["BN1"]
    with pytest.raises(ValueError, match=msg) as exc:
        place(A, B, P, **kw)
    assert "\n" not in str(exc.value)
    if "pole_tol" not in kw:
        with pytest.raises(ValueError, match=msg):
            place_batch(A[None], B[None], np.array(P)[None], **kw)


def test_repeated_pole_fallback_warns():
    # regression: the Schur-type fallback for a pole repeated more than rank(B) times was flagged
    # only in Placement.method / note
    rng = np.random.default_rng(4)
    A, B = rng.standard_normal((4, 4)), rng.standard_normal((4, 2))
    with pytest.warns(RuntimeWarning, match=r"pole -1 is requested 3 times, more than rank\(B\) = 2.*defective"):
        pl = place(A, B, [-1.0, -1.0, -1.0, -2.0])
    assert pl.method == "schur"


def test_keep_zero_modes_no_spurious_accuracy_warning():
    # regression: scipy's uncontrollable test system (ones((4, 4)), ones((4, 2))) with
    # uncontrollable="keep" warned "relative accuracy 3.5e-01" (a kept zero mode computed as
    # 1e-32 was divided by); the accuracy is now measured against the system's scale there
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        warnings.filterwarnings("ignore", "place: uncontrollable mode", RuntimeWarning)   # modes 0 are marginal
        for P in ([-1.0], [-1.0, 0.0, 0.0, 0.0]):
            pl = place(np.ones((4, 4)), np.ones((4, 2)), P, uncontrollable="keep")
            assert pl.pole_error <= 1e-14                 # a rank-one closed loop: rounding only


def test_tiny_complex_pair_is_complex():
    # regression: -1e-11 +- 1e-11j was taken as a double real pole (an absolute 1e-10 realness
    # threshold) and pole_error reported ~0 while the achieved poles were off by 0.88 relative
    P = [-1e-11 + 1e-11j, -1e-11 - 1e-11j]
    pl = place(np.zeros((2, 2)), np.eye(2), P)
    err = _matched_error(np.zeros((2, 2)), np.eye(2), pl.K, P)
    assert err <= 1e-14                                   # a normal 2 x 2 closed loop: exact up to rounding
    assert pl.pole_error == pytest.approx(err, abs=1e-15)  # the figure is the achieved error
    assert abs(pl.cond_X - 1) <= 1e-12


def test_pole_error_against_the_poles_as_given():
    # a pair with |Im| = 1e-13 |p| is placed as a double real pole (within the realness tolerance
    # 1e-10 |p|); pole_error must show the distance to the request, not to the rounded request
    P = [-1 + 1e-13j, -1 - 1e-13j, -2, -3]
    A, B = BN["BN1"][:2]
    pl = place(A, B, P)
    assert np.all(pl.requested.imag == 0)
    assert 0.5e-13 <= pl.pole_error <= 1e-12             # at least the rounding away of Im, at most eig's noise


@pytest.mark.parametrize("sa, sb", [(1e14, 1.0), (1e-16, 1.0), (1.0, 1e77), (1.0, 1e-77), (1e150, 1.0),
                                    (1e-150, 1e100), (1e200, 1e-100)])
def test_scaled_systems(sa, sb):
    # regression: A and the poles scaled by 1e14 (or 1e-16) were reported "uncontrollable",
    # B near 1e77 "B is zero", poles near 1e150 raised LinAlgError
    A, B, P = BN["BN1"]
    pl0 = place(A, B, P)
    pl = place(A * sa, B * sb, np.array(P) * sa)
    # the scaled problem is the same up to rounding: the same accuracy, and kappa_2 to 1e-4 (a
    # local method: the rounding of the scaled data may end it in a neighbouring local minimum,
    # 3.1652723 instead of 3.1652795 here)
    assert pl.pole_error <= max(1e-13, 10 * pl0.pole_error)
    assert pl.cond_X == pytest.approx(pl0.cond_X, rel=1e-4)
    assert _matched_error(A * sa, B * sb, pl.K, np.array(P) * sa) <= max(1e-13, 10 * pl0.pole_error)
    res = place_batch(np.array([A, A * sa]), np.array([B, B * sb]), np.array([P, np.array(P) * sa]))
    assert np.all(res.pole_error <= max(1e-13, 10 * pl0.pole_error))


def test_full_rank_2x2_B_near_1e77():
    # regression: the closed-form 2 x 2 singular values squared ||B||_F^2, which overflowed
    # near 1e77, and B was reported "B is zero"
    A, B = np.array([[1.0, 2.0], [3.0, 4.0]]), np.array([[1.0, 0.5], [0.2, 1.0]])
    for s in (1e77, 1e150, 1e-160):
        pl = place(A, B * s, [-1.0, -3.0])
        assert pl.method == "normal" and pl.pole_error <= 1e-14       # a normal 2 x 2 loop: rounding only
        res = place_batch(A[None], B[None] * s, np.array([[-1.0, -3.0]]))
        assert res.pole_error[0] <= 1e-14


def test_out_of_range_refused():
    # a gain of order 1e600 (A and the poles at 1e300, B at 1e-300) cannot be represented
    A, B, P = BN["BN1"]
    with pytest.raises(ValueError, match="out of floating-point range"):
        place(A * 1e300, B * 1e-300, np.array(P) * 1e300)
    with pytest.raises(ValueError, match="out of floating-point range"):
        place(A * 1e-300, B * 1e300, np.array(P) * 1e-300)     # a gain of order 1e-600 underflows
    with pytest.raises(ValueError, match="system 1: .*out of floating-point range"):
        place_batch(np.array([A, A * 1e-300]), np.array([B, B * 1e300]), np.array([P, np.array(P) * 1e-300]))


@PROP
@given(seed=st.integers(0, 2 ** 32 - 1), n=st.integers(2, 5), m=st.integers(1, 3), ea=st.floats(-12, 12),
       eb=st.floats(-12, 12))
def test_property_scale_invariance(seed, n, m, ea, eb):
    # place(s_A A, s_B B, s_A P) over 1e-12..1e12 places the poles as well as the unscaled problem
    # (or refuses with a reason: none is expected in this range, so only an out-of-range refusal passes)
    m = min(m, n)
    A, B, P = _system(seed, n, m, min(1, n // 2))
    if not _controllable(A, B):
        return
    sa, sb = 10.0 ** ea, 10.0 ** eb
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)        # accuracy is compared below instead
        pl0 = place(A, B, P)
        try:
            pl = place(A * sa, B * sb, P * sa)
        except ValueError as exc:
            assert "floating-point range" in str(exc)
            return
    # equal up to the rounding of the scaled data, amplified by the pole sensitivity: a factor 10 on the
    # unscaled accuracy, or, where the unscaled run was luckier than its bound, the Bauer-Fike bound of a
    # rounding of the closed loop, eps kappa_2(X) (||A|| + ||B|| ||K||) / min |p| (relative to the smallest
    # pole); floor 1e-12. (Found by the search: n = 5, m = 1, s_A = 10^0.125: 2.7e-12 against 1.4e-13, where
    # the bound is 5.2e-11.)
    As, Bs, Ps = A * sa, B * sb, np.asarray(P) * sa
    bound = np.finfo(float).eps * pl.cond_X * (np.linalg.norm(As, 2) + np.linalg.norm(Bs, 2)
                                                    * np.linalg.norm(pl.K, 2)) / np.min(np.abs(Ps))
    tol = max(1e-12, 10 * pl0.pole_error, bound)
    assert pl.pole_error <= tol
    assert _matched_error(As, Bs, pl.K, Ps) <= tol


def test_controllability_scale_relative():
    # regression: the PBH test and rank of supercav.control.core.controllability were absolute
    from supercav.control.core import controllability
    A, B, _ = BN["BN1"]
    c0 = controllability(A, B)
    for sa, sb in ((1e14, 1.0), (1e-16, 1.0), (1.0, 1e77), (1e150, 1e-150)):
        c = controllability(A * sa, B * sb)
        assert c.controllable and c.rank == 4
        # scale-invariant figures: the same up to rounding of the scaled data (1e-8 relative)
        assert c.pbh_margin == pytest.approx(c0.pbh_margin, rel=1e-8)
        assert c.cond == pytest.approx(c0.cond, rel=1e-8)
    cu = controllability(np.diag([1.0, 2.0, 3.0]) * 1e20, np.array([[1.0], [1.0], [0.0]]))
    assert not cu.controllable and cu.uncontrollable_modes == [pytest.approx(3e20)]


def test_core_place_zero_column_relative():
    from supercav.control.placement import place as core_place
    A, B, P = BN["BN1"]
    core_place(A, B * 1e77, P)                              # regression: "B is zero" before
    Bz = B.copy()
    Bz[:, 1] = 1e-20 * np.abs(B).max()                      # at the rounding level of B
    with pytest.raises(ValueError, match="delta_f has no effect on the model .* rounding level"):
        core_place(A, Bz, P, input_names=["delta_c", "delta_f"])


@pytest.mark.parametrize("which", ["A", "B"])
def test_complex_system_refused(which):
    # regression: the imaginary part was dropped with only numpy's ComplexWarning
    from supercav.control.core import controllability
    from supercav.control.placement import place as core_place
    A, B, P = BN["BN1"]
    A, B = A.astype(complex), B.astype(complex)
    if which == "A":
        A[0, 1] += 1j
    else:
        B[1, 0] += 1j
    for fn in (lambda: place(A, B, P), lambda: place_batch(A[None], B[None], np.array(P)[None]),
               lambda: controllability(A, B), lambda: core_place(A, B, P)):
        with pytest.raises(ValueError, match=f"{which} must be real"):
            fn()
    with pytest.raises(ValueError, match="A_cl must be real"):
        robustness(np.diag([-1.0, -2.0]) + 1j * np.eye(2))
    # a complex dtype with zero imaginary parts is a real system
    assert place(A.real.astype(complex), B.real.astype(complex), P).pole_error <= 1e-13


@PROP
@given(seed=st.integers(0, 2 ** 32 - 1), n=st.integers(2, 5), m=st.integers(1, 4),
       kind=st.sampled_from(["zeros", "B0I", "repeated", "rankdef", "tiny", "integer"]))
def test_property_no_linalg_error(seed, n, m, kind):
    # finite, correctly shaped input: a result with finite K, or a ValueError; never LinAlgError
    rng = np.random.default_rng(seed)
    m = min(m, n)
    A, B = rng.standard_normal((n, n)), rng.standard_normal((n, m))
    P = -rng.uniform(0.5, 5.0, n).astype(complex)
    if kind == "zeros":
        A[:, rng.integers(0, n)] = 0.0
        A[rng.integers(0, n), :] = 0.0
    elif kind == "B0I":            # an actuated state feeding nothing, all poles complex
        B = np.zeros((n, m))
        B[n - m:] = np.eye(m)
        A[:, n - 1] = 0.0
        for k in range(0, n - 1, 2):
            P[k:k + 2] = [P[k] + 2j, P[k] - 2j]
    elif kind == "repeated":
        P[:] = P[0]
    elif kind == "rankdef":
        B = np.outer(B[:, 0], rng.standard_normal(m))
    elif kind == "tiny":
        A *= 1e-200
        B *= 1e200
    else:
        A, B = np.round(3 * A), np.round(B)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        for fn in (lambda: place(A, B, P).K, lambda: place_batch(A[None], B[None], P[None]).K[0]):
            try:
                K = fn()
            except ValueError as exc:       # numpy's LinAlgError is a ValueError: it must not be one
                assert not isinstance(exc, np.linalg.LinAlgError), exc
                continue
            assert np.all(np.isfinite(K))

"""Details of ``supercav.control`` that the broader suites leave unchecked: which point a tie of the
frozen-time verdict names, the over-damped default pole pair, fields and notes of the placement results
(partial placement, rank(B) = n), the error for non-numeric poles in ``place_batch``, the robust
placement's start, the off-grid check's speeds of a gain schedule and the per-run policy of
``ScheduledStateFeedback.take``.  Every value is checked against a hand computation, a closed form or an
independent (scipy) search."""

from __future__ import annotations

import math
import warnings
from pathlib import Path

import numpy as np
import pytest
from scipy.linalg import null_space
from scipy.optimize import minimize

from supercav.control.analysis import frozen_time_stability
from supercav.control.design import DesignSpec
from supercav.control.placement import place, place_batch
from supercav.control.schedule import GainSchedule, ScheduledStateFeedback, build_schedule

ROOT = Path(__file__).resolve().parents[1]


# -- frozen-time stability: a tie over the path --------------------------------------------------------

def test_frozen_time_tie_names_the_first_point():
    # both points have the largest Re(pole) = -1 exactly (diagonal matrices: exact eigenvalues), in
    # state "b" at point 0 and in state "a" at point 1: the verdict names the first point that reaches it
    A = np.array([np.diag([-10.0, -1.0]), np.diag([-1.0, -10.0])])
    v = frozen_time_stability(A, 1.0, ("a", "b"), labels=("first", "second"))
    assert v.deciding["point"] == 0
    assert v.deciding["label"] == "first"
    assert v.deciding["state"] == "b"
    assert v.deciding["pole"] == [-1.0, 0.0]
    assert "at first" in v.message


# -- the default pole pair of analyze --------------------------------------------------------------------

@pytest.mark.parametrize("z", [1.5, 2.0, 4.0])
def test_overdamped_default_pair_is_the_roots_of_the_second_order_polynomial(z):
    wn = 10.0
    got = np.sort(DesignSpec(damping=z, natural_frequency=wn).resolve_poles([1.0]).real)
    want = np.sort(np.roots([1.0, 2.0 * z * wn, wn * wn]).real)  # s^2 + 2 z wn s + wn^2 = 0
    np.testing.assert_allclose(got, want, rtol=1e-12)  # two closed forms of the same roots: rounding only
    assert np.prod(got) == pytest.approx(wn * wn, rel=1e-12)  # Vieta: product wn^2 (rounding only)


# -- placement results -----------------------------------------------------------------------------------

def test_partial_placement_reports_the_iterations_of_its_closed_form():
    # x1 is uncontrollable (row and column of A outside the input's reach); the controllable part
    # (x2, x3) has a full-rank B: its normal closed loop is a closed form, so no sweep and no refinement
    # iteration is done ("iterations: KNV sweeps plus refinement iterations")
    A = np.array([[-5.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -2.0, -3.0]])
    B = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]])
    pl = place(A, B, [-5.0, -1.0, -2.0], uncontrollable="keep")
    assert pl.iterations == 0 and isinstance(pl.iterations, int)
    assert np.allclose(np.sort(np.linalg.eigvals(A - B @ pl.K).real), [-5.0, -2.0, -1.0], rtol=1e-12, atol=0)  # rounding


def test_full_rank_B_note_names_the_normal_family():
    # rank(B) = n = 3 (n >= 3: the quasi-Newton descent of the normal family)
    A = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [-1.0, -2.0, -3.0]])
    pl = place(A, np.eye(3), [-1.0, -2.0, -3.0])
    assert pl.method == "normal"
    assert "rank(B) = n: normal closed loops Q D Q^T (kappa_2 = 1)" in pl.note
    assert pl.cond_X == pytest.approx(1.0, abs=1e-12)  # orthonormal eigenvectors: rounding only


def test_place_batch_refuses_non_numeric_poles_with_the_reason():
    A = np.array([[[0.0, 1.0], [0.0, 0.0]]])
    B = np.array([[[0.0], [1.0]]])
    with pytest.raises(ValueError, match="poles must be a numeric array"):
        place_batch(A, B, [["a", "b"]])


def test_defective_fallback_judges_accuracy_at_the_jordan_block_level():
    # -2 twice with rank(B) = 1: no diagonalisable closed loop, the Schur-type fallback gives a Jordan block of
    # size 2, whose computed poles are accurate to about eps^(1/2) only (its warning says so); the accuracy
    # warning uses max(pole_tol, 10 eps^(1/2)) there, so a user's pole_tol of 1e-12 gives no second warning
    A = [[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 2.0, 3.0]]
    B = [[0.0], [0.0], [1.0]]
    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always")
        pl = place(A, B, [-2.0, -2.0, -3.0], pole_tol=1e-12)
    assert pl.method == "schur"
    eps = np.finfo(float).eps
    assert 1e-12 < pl.pole_error <= 10 * math.sqrt(eps)  # the Jordan block's sqrt(eps) level, above pole_tol
    msgs = [str(w.message) for w in rec if issubclass(w.category, RuntimeWarning)]
    assert len(msgs) == 1 and "requested 2 times" in msgs[0]
    assert not any("placed only to relative accuracy" in m for m in msgs)


def _system(seed):
    """A random 4-state, 2-input system with two real poles and one pair (as in test_placement)."""
    rng = np.random.default_rng(seed)
    A, B = rng.standard_normal((4, 4)), rng.standard_normal((4, 2))
    re = -rng.uniform(0.5, 5.0, 2)
    pr = [complex(-rng.uniform(0.5, 5.0), rng.uniform(0.2, 3.0))]
    P = np.concatenate([re, pr, np.conj(pr)]).astype(complex)
    return A, B, rng.permutation(P)


def _least_kappa(A, B, P, grid=16):
    """Least kappa_2 of unit eigenvectors ``x_j in null(U1^T (A - p_j I))`` [KNV1985, eq. 2.5] found by an
    independent search (scipy null spaces, a grid over the angles of the coordinates, Nelder-Mead from the
    best grid points); n = 4, m = 2, two real poles and one pair."""
    n = A.shape[0]
    U1 = np.linalg.svd(B)[0][:, B.shape[1]:]

    def S(p):
        return null_space(U1.T @ (A - p * np.eye(n)))

    r1, r2 = sorted(p.real for p in P if p.imag == 0)
    S1, S2, Sp = S(r1), S(r2), S([p for p in P if p.imag > 0][0])

    def logk(t):
        t = np.asarray(t)
        x1 = np.stack([np.cos(t[..., 0]), np.sin(t[..., 0])], -1) @ S1.T
        x2 = np.stack([np.cos(t[..., 1]), np.sin(t[..., 1])], -1) @ S2.T
        xp = np.stack([np.cos(t[..., 2]), np.exp(1j * t[..., 3]) * np.sin(t[..., 2])], -1) @ Sp.T
        s = np.linalg.svd(np.stack([x1, x2, xp, xp.conj()], -1), compute_uv=False)
        return np.log(s[..., 0] / s[..., -1])

    g = np.linspace(0.0, np.pi, grid, endpoint=False)
    T = np.stack(np.meshgrid(g, g, g / 2, 2 * g, indexing="ij"), -1).reshape(-1, 4)
    f = logk(T)
    best = min(minimize(logk, T[i], method="Nelder-Mead", options=dict(xatol=1e-9, fatol=1e-12, maxiter=4000)).fun
               for i in np.argsort(f)[:4])
    return float(np.exp(best))


@pytest.mark.parametrize("seed", [10, 11])
def test_robust_placement_from_the_greedy_start_reaches_the_least_kappa(seed):
    # on these systems the greedy start (start 0) lies in the basin of the least kappa_2; the refinement
    # minimises the smooth bound f_p (p = 64), kappa_2 <= f_p <= n^(1/p) kappa_2, so its minimiser is within
    # n^(1/p) = 4^(1/64) (2.2 %) of the least kappa_2; 1e-6 more for its stopping rule (rtol)
    A, B, P = _system(seed)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        pl = place(A, B, P)
    best = _least_kappa(A, B, P)
    assert best <= pl.cond_X * (1 + 1e-9)  # the search covers every admissible X, the placement's too
    assert pl.cond_X <= best * 4.0 ** (1 / 64) * (1 + 1e-6)


@pytest.mark.parametrize("N, n, k", [(1, 5, 1), (2, 4, 2), (3, 6, 3)])
def test_pair_replace_is_the_inverse_of_the_new_eigenvector_matrix(N, n, k):
    # the rank-two update of the KNV kernel (the fallback of a pair step whose one-column steps would pass
    # through a singular matrix): columns k, k+1 become v, conj(v); checked against numpy's inverse and
    # determinants of the new matrix, member by member
    from supercav.control.placement._kernel import pair_replace

    rng = np.random.default_rng(3)
    X = rng.standard_normal((N, n, n)) + 1j * rng.standard_normal((N, n, n))
    v = rng.standard_normal((N, n)) + 1j * rng.standard_normal((N, n))
    W2, X2, det = pair_replace(np.linalg.inv(X), X, k, v)
    want = X.copy()
    want[:, :, k], want[:, :, k + 1] = v, v.conj()
    np.testing.assert_array_equal(X2, want)
    assert np.all(np.linalg.cond(X) < 1e3) and np.all(np.linalg.cond(want) < 1e3)
    # random well-conditioned members (kappa < 1e3): the update agrees with a fresh inverse to
    # about eps kappa^2, 1e-9 relative leaves room for that
    np.testing.assert_allclose(W2, np.linalg.inv(want), rtol=1e-9, atol=1e-9 * np.abs(np.linalg.inv(want)).max())
    np.testing.assert_allclose(det, np.linalg.det(want) / np.linalg.det(X), rtol=1e-9)


# -- gain schedules --------------------------------------------------------------------------------------

def test_schedule_check_lists_the_cell_midpoints():
    from supercav.io.config import load_config
    from supercav.jobs.montecarlo import nominal_controller

    cfg = load_config(ROOT / "examples" / "paper.toml")
    res = build_schedule(cfg.vehicle, cfg.op, nominal_controller(cfg, None), [120.0, 128.0], [0.02], "lqr")
    c = res.checks
    # one cell along speed, one sigma: the midpoint (120 + 128) / 2 = 124 m/s at sigma 0.02
    assert c["points"] == 1
    assert c["speeds"] == [124.0]
    assert c["sigmas"] == [0.02]


def test_take_keeps_the_per_run_references():
    names = ("z", "theta", "w", "q")
    K = np.array([[1.0, 2.0], [3.0, 4.0]])                     # over (w, q), the same at every grid point
    sched = GainSchedule((100.0,), (0.02,), ("w", "q"), K[None, None])
    x_trim = np.array([[0.0, 0.0, 1.0, 2.0], [0.0, 0.0, 3.0, 4.0], [0.0, 0.0, 5.0, 6.0]])
    u_trim = np.array([[0.1, 0.2], [0.3, 0.4], [0.5, 0.6]])
    pol = ScheduledStateFeedback(sched, x_trim, u_trim, names, np.array([100.0, 110.0, 120.0]), 0.02)
    sub = pol.take(np.array([2, 0]))
    assert sub.n_runs == 2
    x = np.array([[0.0, 0.0, 6.0, 8.0], [0.0, 0.0, 2.0, 1.0]])
    # u = u_trim - K (x - x_trim) by hand: run 2: dx = (1, 2) -> (0.5 - 5, 0.6 - 11); run 0: dx = (1, -1)
    want = np.array([[0.5 - 5.0, 0.6 - 11.0], [0.1 + 1.0, 0.2 + 1.0]])
    np.testing.assert_allclose(sub(0.0, x), want, rtol=0, atol=1e-15)  # sums of a few exact terms: rounding
    np.testing.assert_allclose(np.asarray(sub.speed), [120.0, 100.0], rtol=0, atol=0)  # copied, exact


# -- placement: the rank of a 2 x 2 input matrix ----------------------------------------------------------

def test_rank_of_a_singular_two_by_two_input_matrix_is_one():
    # B = [[1, 2], [2, 4]]: the second column is twice the first, so rank(B) = 1 by hand (det = 1*4 - 2*2 = 0
    # exactly in floating point, singular values sqrt(25) = 5 and 0); (A, B) is controllable ([1, 2] and
    # A [1, 2] = [2, 0] are independent).  The refusal of method='normal' names that rank, and the default
    # method says the gain is unique (rank 1 with 2 states: m = 1 effective input).
    A = np.array([[0.0, 1.0], [0.0, 0.0]])
    B = np.array([[1.0, 2.0], [2.0, 4.0]])
    with pytest.raises(ValueError) as err:
        place(A, B, [-1.0, -2.0], method="normal")
    assert str(err.value) == "method='normal' needs rank(B) = n = 2, got rank 1"
    pl = place(A, B, [-1.0, -2.0])
    assert pl.note.startswith("rank(B) = 1: the gain is unique")
    closed = np.sort(np.linalg.eigvals(A - B @ pl.K).real)
    np.testing.assert_allclose(closed, [-2.0, -1.0], rtol=0, atol=1e-12)   # 2 x 2 eigenvalues: rounding only


def test_sampled_period_limit_of_a_loop_damped_below_the_scan_start():
    """x'' + 2 zeta x' + x = u with u = -k x through a zero-order hold (zeta = 1e-6, k = 100): the hold delays the
    command by T/2 on average, u ~ -k x + k (T/2) x', a negative damping that cancels 2 zeta at T* = 4 zeta / k =
    4e-8 s (first order in T; the next terms are (omega T)^2 ~ 1e-13 smaller), below the scan's start 1e-6/|pole|
    = 9.95e-8 s.  The limit is found there (the scan's start, a period at which the loop is already unstable, was
    returned), and checked by an independent discretisation (the matrix exponential of the augmented matrix)."""
    import scipy.linalg

    from supercav.control.analysis import sampled_period_limit

    zeta, k = 1e-6, 100.0
    A = np.array([[0.0, 1.0], [-1.0, -2.0 * zeta]])
    B = np.array([[0.0], [1.0]])
    K = np.array([[k, 0.0]])

    def radius(T):
        M = np.zeros((3, 3))
        M[:2, :2], M[:2, 2:] = A, B
        E = scipy.linalg.expm(M * T)
        return float(np.max(np.abs(np.linalg.eigvals(E[:2, :2] - E[:2, 2:] @ K))))

    T = sampled_period_limit(A, B, K)
    assert T < 1e-6 / np.sqrt(1.0 + k)
    assert T == pytest.approx(4.0 * zeta / k, rel=0.01)   # the radius is within 1e-15 of 1 there: 1 % of T
    assert radius(0.9 * T) < 1.0 < radius(1.1 * T)
    with pytest.raises(ValueError, match=r"^no sample period keeps the loop stable down to T = "):
        sampled_period_limit(np.array([[0.0, 1.0], [-1.0, -1e-300]]), B, np.array([[10.0, 0.0]]))

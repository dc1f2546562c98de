"""Code paths of ``supercav.control`` that the broader suites reach without checking their result: the
PBH margin's normalisation, the rounding standard deviations of ``normal_form_poles``, the
non-convergence warning of ``place_batch``, the closed-loop overflow check under a raising numpy error
state, the L-BFGS refinement (n > SMALL_N = 6), and the random starts and rounding-level stop of the
rank(B) = n descent.  Each value is checked against a closed form, an independent computation (numpy
eigenvalues, scipy's ``place_poles``) or a documented message."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
import scipy.signal as ss
from scipy.optimize import linear_sum_assignment

from supercav.control.core import controllability, normal_form_poles
from supercav.control.placement import place, place_batch

# KNV 1985 example 1 (chemical reactor) with a full-rank B: rank(B) = n = 4, the ||K||_F descent on O(n)
TRICKY_A = np.array([1.380, -0.2077, 6.715, -5.676, -0.5814, -4.290, 0, 0.6750, 1.067, 4.273,
                     -6.654, 5.893, 0.0480, 4.273, 1.343, -2.104]).reshape(4, 4)
TRICKY_B = np.array([0, 5.679, 1.136, 1.136, 0, 0, -3.146, 0, 1, 2, 3, 4, 5, 6, 7, 8.0]).reshape(4, 4)
TRICKY_P = [-0.2, -0.5, -5.0566, -8.6659]


def _kappa(X):
    X = np.asarray(X) / np.linalg.norm(X, axis=0)
    return np.linalg.cond(X)


def _pole_error(A, B, K, P):
    """max |eig(A - B K) - p| / max(|p|, 1), eigenvalues (numpy) matched to the requests by least total distance."""
    w = np.linalg.eigvals(np.asarray(A) - np.asarray(B) @ K)
    p = np.asarray(P, dtype=complex)
    rows, cols = linear_sum_assignment(np.abs(p[:, None] - w[None, :]))
    return float(np.max(np.abs(w[cols] - p[rows]) / np.maximum(np.abs(p[rows]), 1.0)))


# -- controllability: the PBH margin is relative to ||[A, B]||_2 ----------------------------------------

@pytest.mark.parametrize("fa, fb", [(1.0, 1.0), (1e6, 1e-3)])
def test_pbh_margin_of_the_double_integrator(fa, fb):
    # A = [[0, 1], [0, 0]], B = [0, 1]': the only eigenvalue is 0 and [A - 0 I, B] = [[0, 1, 0], [0, 0, 1]]
    # has singular values 1, 1, and ||[A, B]||_2 = 1, so the documented margin is exactly 1; scaling A
    # and B by constants leaves it unchanged (both are divided by their largest entry); rounding only
    c = controllability(fa * np.array([[0.0, 1.0], [0.0, 0.0]]), fb * np.array([[0.0], [1.0]]))
    assert c.controllable and c.rank == 2
    assert c.pbh_margin == pytest.approx(1.0, rel=1e-12)


def test_pbh_margin_against_its_definition():
    # a pair whose ||[A, B]||_2 is not 1 or 2: the margin is min over eig(A) of
    # sigma_min([A - mu I, B]) / ||[A, B]||_2 for A, B divided by their largest entries (Controllability
    # docstring), recomputed here from numpy SVDs; rounding only (1e-12)
    A = np.array([[1.0, 2.0, 0.0], [0.0, -1.0, 3.0], [0.5, 0.0, -2.0]])
    B = np.array([[0.0], [0.0], [4.0]])
    As, Bs = A / 3.0, B / 4.0
    ref = min(np.linalg.svd(np.hstack([As - mu * np.eye(3), Bs]), compute_uv=False)[-1]
              for mu in np.linalg.eigvals(As)) / np.linalg.norm(np.hstack([As, Bs]), 2)
    assert np.linalg.norm(np.hstack([As, Bs]), 2) == pytest.approx(1.4, abs=0.1)   # not 1, not 2
    assert controllability(A, B).pbh_margin == pytest.approx(ref, rel=1e-12)


# -- normal_form_poles: standard deviations from the rounding of the printed gain -----------------------

@pytest.mark.parametrize("decimals", [0, 1, 3])
def test_normal_form_poles_rounding_std_closed_form(decimals):
    # B = 2 I: K(a, b) = B^-1 (A - a I - b J), so dK/da = -I/2, dK/db = -J/2 and M'M = diag(1/2, 1/2);
    # each printed entry has a rounding error uniform on half a unit of the last decimal, variance
    # (10^-d)^2 / 12, so std(a) = std(b) = sqrt(2 (10^-d)^2 / 12) = 10^-d / sqrt(6); rounding only
    A = np.array([[0.3, 1.0], [-2.0, -0.5]])
    B = 2.0 * np.eye(2)
    K = np.round(np.linalg.solve(B, A - np.array([[-1.0, 2.0], [-2.0, -1.0]])), decimals)
    _, _, (sa, sb) = normal_form_poles(A, B, K, decimals=decimals)
    want = 10.0 ** -decimals / np.sqrt(6.0)
    assert sa == pytest.approx(want, rel=1e-12)
    assert sb == pytest.approx(want, rel=1e-12)


# -- place_batch: the warning for members that did not converge ----------------------------------------

def test_batch_non_convergence_warning_names_the_first_member():
    # member 0 has rank(B) = 1 (unique gain, always converged), member 1 is generic and cannot converge
    # in one iteration: one warning counts 1 of 2 and names member 1 with its kappa_2; the flags and
    # figures are those of a loop of place (same algorithm, same starts)
    rng = np.random.default_rng(0)
    A, B = rng.standard_normal((2, 3, 3)), rng.standard_normal((2, 3, 2))
    B[0, :, 1] = 2.0 * B[0, :, 0]
    P = np.array([[-1.0, -2.0, -3.0]] * 2)
    with pytest.warns(RuntimeWarning, match="did not converge") as rec:
        res = place_batch(A, B, P, maxiter=1)
    msgs = [str(w.message) for w in rec if str(w.message).startswith("place_batch:")]
    assert msgs == [f"place_batch: 1 of 2 systems did not converge (first: system 1, "
                    f"kappa_2(X) = {res.cond_X[1]:.6g})"]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        loop = [place(A[k], B[k], P[k], maxiter=1) for k in range(2)]
    assert res.converged.tolist() == [pl.converged for pl in loop] == [True, False]
    assert res.cond_X == pytest.approx([pl.cond_X for pl in loop], rel=1e-9)


# -- the closed-loop overflow check: its documented ValueError whatever numpy's error state --------------

def test_closed_loop_overflow_refused_quietly_under_raising_errstate():
    # A = 1e308, B = 2, pole -1e308: K = (A - p) / B = 1e308 is finite, but B K = 2e308 overflows.  place
    # documents a ValueError for a closed loop out of range; the overflow inside the check must not leak,
    # neither as a RuntimeWarning nor (numpy set to raise on overflow) as a FloatingPointError
    A, B, P = [[1e308]], [[2.0]], [-1e308]
    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always")
        with pytest.raises(ValueError, match="closed loop A - B K overflows"):
            place(A, B, P)
    assert [str(w.message) for w in rec] == []
    with np.errstate(over="raise"):
        with pytest.raises(ValueError, match="closed loop A - B K overflows"):
            place(A, B, P)
        with pytest.raises(ValueError, match="system 0: place: the closed loop A - B K overflows"):
            place_batch([A], [B], [P])


# -- L-BFGS refinement (n = 7 > SMALL_N) ------------------------------------------------------------------

def test_lbfgs_refinement_beats_scipy_at_n7():
    # n = 7, m = 2 with two complex pairs: the kappa_2 refinement is the L-BFGS one.  scipy's YT
    # (default and tightened) reaches kappa_2 = 43.8 here; place reaches 33.0 and must not be worse
    # than scipy (a 25% margin, far above rounding); poles checked with numpy eigenvalues
    rng = np.random.default_rng(0)
    A, B = rng.standard_normal((7, 7)), rng.standard_normal((7, 2))
    P = [-1, -2, -3, -1 + 1j, -1 - 1j, -2 + 3j, -2 - 3j]
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        pl = place(A, B, P)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ref = min(_kappa(ss.place_poles(A, B, P, method="YT", **kw).X)
                  for kw in ({}, {"maxiter": 1000, "rtol": 1e-10}))
    assert pl.converged and pl.method == "robust"
    assert _pole_error(A, B, pl.K, P) <= 1e-10
    assert pl.cond_X == pytest.approx(_kappa(pl.X), rel=1e-9)
    assert pl.cond_X <= ref


# -- rank(B) = n >= 3: random starts of the ||K||_F descent and its stop at the rounding level --------------

def test_full_rank_B_random_starts_give_only_valid_normal_loops():
    # starts=4 adds seeded random orthogonal starts: every returned gain (the best and each alternative)
    # places the requested poles (numpy eigenvalues, 1e-10: well-conditioned normal loops) with an
    # orthonormal X (kappa_2 = 1 to rounding), ranked by ||K||_F
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        pl = place(TRICKY_A, TRICKY_B, TRICKY_P, starts=4)
    every = [pl] + list(pl.alternatives)
    for g in every:
        assert _pole_error(TRICKY_A, TRICKY_B, g.K, TRICKY_P) <= 1e-10
        assert g.cond_X == pytest.approx(1.0, abs=1e-10)
        assert np.linalg.norm(g.K) == pytest.approx(g.norm_K, rel=1e-12)
    assert [g.norm_K for g in every] == sorted(g.norm_K for g in every)


@pytest.mark.parametrize("starts", [None, 4])
def test_full_rank_B_descent_stopped_by_rounding_is_converged(starts):
    # rtol = 1e-15 is below what the descent can resolve: it ends when no step lowers ||K||_F^2 at the
    # rounding level, a drop of 0 < rtol, which the documented rule counts as converged: no warning,
    # converged=True, poles placed (numpy eigenvalues) with kappa_2 = 1 to rounding
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        pl = place(TRICKY_A, TRICKY_B, TRICKY_P, rtol=1e-15, starts=starts)
    assert pl.converged
    assert _pole_error(TRICKY_A, TRICKY_B, pl.K, TRICKY_P) <= 1e-10
    assert pl.cond_X == pytest.approx(1.0, abs=1e-10)

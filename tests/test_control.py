"""Controllability and robust pole placement; the paper's gain (37)."""

import math

import numpy as np
import pytest

from supercav.control import controllability, normal_form_poles, place
from reference import cao2011
from supercav.jobs.reproduce import decimals_match

A, B = np.array(cao2011.values(cao2011.A33)), np.array(cao2011.values(cao2011.B34))  # [Cao2011, eqs. 33-34]
PAPER_K = np.array(cao2011.values(cao2011.K37))  # [Cao2011, eq. 37]


def test_eq37_reproduced_to_its_printed_decimals():
    poles, (a, b), std = normal_form_poles(A, B, PAPER_K, decimals=4)
    pl = place(A, B, poles)
    cands = [pl] + pl.alternatives
    assert len(cands) == 2  # exactly two normal closed loops for a complex pair
    match = [i for i, c in enumerate(cands) if decimals_match(c.K, PAPER_K, 4)]
    assert match == [1]  # Cao2011 eq. (37), 4 decimals: the second by ||K||_F
    for c in cands:
        assert c.cond_X == pytest.approx(1.0, abs=1e-12)  # normal closed loop: orthonormal X
        assert c.pole_error < 1e-12
    assert cands[0].norm_K <= cands[1].norm_K
    # recovered poles: the eigenvalues of A - B K(37) within the rounding resolution of (37)
    eig = np.linalg.eigvals(A - B @ PAPER_K)
    assert np.max(np.abs(np.sort_complex(eig) - np.sort_complex(poles))) < 10 * max(std) + 0.1


def test_real_distinct_poles_full_rank_minimal_norm_member():
    pl = place(A, B, [-500.0, -900.0])
    assert pl.cond_X == pytest.approx(1.0, abs=1e-9)  # orthonormal eigenvectors
    assert "one-parameter family" in pl.note
    # any other member of the family (another angle) has a larger ||K||_F
    for phi in np.linspace(0, np.pi, 37):
        c, s = np.cos(2 * phi), np.sin(2 * phi)
        M = -700 * np.eye(2) + 200 * np.array([[c, s], [s, -c]])
        assert np.linalg.norm(np.linalg.solve(B, A - M)) >= pl.norm_K - 1e-9  # minimiser to 1e-12 rad


def test_rank_one_and_scipy_path():
    pl = place([[0, 1], [0, 0]], [[0], [1]], [-1, -2])
    assert np.allclose(pl.K, [[2, 3]], atol=1e-12)  # s^2 + 3 s + 2 by hand
    rng = np.random.default_rng(1)
    Ar, Br = rng.normal(size=(4, 4)), rng.normal(size=(4, 2))
    pl = place(Ar, Br, [-1, -2, -3 + 1j, -3 - 1j])
    assert pl.pole_error < 1e-10  # engine's pole accuracy on a random well-conditioned case
    assert np.allclose(np.sort_complex(np.linalg.eigvals(Ar - Br @ pl.K)), np.sort_complex(pl.requested))


@pytest.mark.parametrize("poles, match", [
    ([-1 + 1j, -2], "conjugate"),
    ([-1, -2, -3], "need 2 poles"),
    ([np.nan, -1], "NaN"),
])
def test_bad_pole_requests(poles, match):
    with pytest.raises(ValueError, match=match):
        place(A, B, poles)


def test_pole_repeated_more_than_rank_b_is_a_flagged_schur_fallback():
    # a Schur-type assignment instead of an error, flagged in the note and by a RuntimeWarning
    with pytest.warns(RuntimeWarning, match="fell back to a Schur-type assignment"):
        pl = place([[0, 1], [0, 0]], [[0], [1]], [-1, -1])
    assert pl.method == "schur" and "repeated 2 times" in pl.note
    assert np.allclose(pl.K, [[1, 2]], atol=1e-12)  # (s + 1)^2 = s^2 + 2 s + 1, by hand


def test_uncontrollable_pair_named():
    Au = np.diag([1.0, 2.0])
    Bu = np.array([[1.0], [0.0]])
    c = controllability(Au, Bu)
    assert not c.controllable and c.rank == 1
    assert c.uncontrollable_modes == [2.0]
    with pytest.raises(ValueError, match="uncontrollable mode"):
        place(Au, Bu, [-1, -2])


def test_zero_input_column_says_not_controllable_by_that_input():
    Bz = B.copy()
    Bz[:, 1] = 0
    with pytest.raises(ValueError, match="not controllable by delta_f"):
        place(A, Bz, [-1, -2], input_names=["delta_c", "delta_f"])


def test_controllability_of_the_paper():
    c = controllability(A, B)
    assert c.controllable and c.rank == 2 and np.isfinite(c.cond) and c.pbh_margin > 0.01


def test_shape_errors():
    with pytest.raises(ValueError, match="square"):
        place(np.zeros((2, 3)), B, [-1, -2])
    with pytest.raises(ValueError, match="rows"):
        place(A, np.zeros((3, 2)), [-1, -2])


def test_placement_keeps_the_state_and_input_names():
    # the names travel with the gain (and its alternatives); wrong counts are refused by name
    pl = place([[0, 1], [0, 0]], [[0], [1]], [-1, -2], state_names=("z", "w"), input_names=("delta_f",))
    assert pl.state_names == ("z", "w") and pl.input_names == ("delta_f",)
    assert all(a.state_names == ("z", "w") for a in pl.alternatives)
    assert place([[0, 1], [0, 0]], [[0], [1]], [-1, -2]).state_names == ()
    with pytest.raises(ValueError, match="state_names must name the 2 states"):
        place([[0, 1], [0, 0]], [[0], [1]], [-1, -2], state_names=("z",))


def test_sampled_period_limit_of_textbook_loops():
    from supercav.control.analysis import sampled_period_limit

    # x' = b u, u = -k x through a zero-order hold: x[k+1] = (1 - k b T) x[k], stable for T < 2 / (k b); with
    # one sample of computation delay z^2 - z + k b T = 0, stable (Jury) for T < 1 / (k b)
    kb = 6.0
    assert sampled_period_limit([[0.0]], [[2.0]], [[3.0]]) == pytest.approx(2 / kb, rel=1e-8)  # bisection: 1e-9
    assert sampled_period_limit([[0.0]], [[2.0]], [[3.0]], 1) == pytest.approx(1 / kb, rel=1e-8)
    # x' = a x + b u (a > 0, unstable), u = -k x: phi(T) = e^{aT} (1 - r) + r with r = k b / a = 2.5 falls from
    # 1 and leaves the unit circle at phi = -1, e^{aT} = (r + 1) / (r - 1)
    a, b, k = 2.0, 1.0, 5.0
    T = math.log((k * b / a + 1) / (k * b / a - 1)) / a
    assert sampled_period_limit([[a]], [[b]], [[k]]) == pytest.approx(T, rel=1e-8)


def test_sampled_loop_against_scipy_cont2discrete():
    from scipy.signal import cont2discrete

    from supercav.control.analysis import sampled_closed_loop, sampled_period_limit
    from supercav.jobs.printed import PAPER_A, PAPER_B, PAPER_K

    A, B = PAPER_A.values, PAPER_B.values
    T = 1e-4
    Phi, Gam, *_ = cont2discrete((A, B, np.eye(2), np.zeros((2, 2))), T, method="zoh")
    assert sampled_closed_loop(A, B, PAPER_K, T) == pytest.approx(Phi - Gam @ PAPER_K, rel=1e-10, abs=1e-12)
    # at the limit an eigenvalue is on the unit circle: just inside below it, outside above (scipy's matrices)
    for delay in (0, 1):
        T = sampled_period_limit(A, B, PAPER_K, delay)
        for f, inside in ((1 - 1e-6, True), (1 + 1e-6, False)):
            Phi, Gam, *_ = cont2discrete((A, B, np.eye(2), np.zeros((2, 2))), f * T, method="zoh")
            M = Phi - Gam @ PAPER_K if delay == 0 else np.block([[Phi, Gam], [-PAPER_K, np.zeros((2, 2))]])
            assert (np.max(np.abs(np.linalg.eigvals(M))) < 1) == inside, (delay, f)
    # the printed plant: about 6.9 kHz through a hold, 19 kHz with one sample of computation delay (pinned: this
    # package's values, which the scipy bracket above checks)
    assert 1 / sampled_period_limit(A, B, PAPER_K) == pytest.approx(6889.07, rel=1e-5)
    assert 1 / sampled_period_limit(A, B, PAPER_K, 1) == pytest.approx(19014.8, rel=1e-5)

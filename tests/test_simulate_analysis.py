"""Exact responses, the 1e30 crossings of Fig. 1 and step metrics."""

import math

import numpy as np
import pytest

from supercav.linearization import LinearModel

from supercav.control.analysis import closed_loop_steps, open_loop, time_unit
from supercav.simulate.metrics import MEANINGFUL_FINAL_FRACTION, exact_step_info, step_info
from reference import cao2011
from supercav.simulate.linear import first_crossing, step_response

A, B = np.array(cao2011.values(cao2011.A33)), np.array(cao2011.values(cao2011.B34))  # [Cao2011, eqs. 33-34]
PAPER_K = np.array(cao2011.values(cao2011.K37))  # [Cao2011, eq. 37]
U = np.radians([1.0, 1.0])


def _modal(t):
    # independent closed form: x(t) = V diag((e^{lt} - 1)/l) V^-1 B u
    lam, V = np.linalg.eig(A)
    c = np.linalg.solve(V, B @ U)
    return (V * ((np.exp(lam * t) - 1) / lam)) @ c


def test_step_response_is_exact_beyond_1e30():
    t = np.array([0.0, 0.3, 0.9, 1.2])
    r = step_response(A, B, U, t)
    for k, tk in enumerate(t):
        ref = _modal(tk)
        # both exact up to rounding; values reach ~1e43 at 1.2 s
        assert np.allclose(r.x[k], ref.real, rtol=1e-11, atol=1e-300)
    assert np.max(np.abs(r.x[-1])) > 1e40


def test_first_crossing_times_of_fig1():
    # t at which |w|, |q| first reach 1e30 for delta_c = delta_f = 1 deg on (33)-(34)
    tw = first_crossing(A, B, U, 0, 1e30, 1.2)
    tq = first_crossing(A, B, U, 1, 1e30, 1.2)
    # cross-check against the modal closed form: |x(t)| = 1e30 at the returned time
    assert abs(_modal(tw)[0]) == pytest.approx(1e30, rel=1e-10)  # brentq xtol 1e-15 s, growth 82/s
    assert abs(_modal(tq)[1]) == pytest.approx(1e30, rel=1e-10)
    # regression, not validation (Cao2011 Fig. 1 only shows 1e30 reached within 0-1.2 s)
    assert tw == pytest.approx(0.837612, abs=1e-6)
    assert tq == pytest.approx(0.841911, abs=1e-6)
    assert first_crossing(A, B, U, 0, 1e30, 0.5) is None


def test_first_order_metrics_by_hand():
    t = np.linspace(0, 10, 100001)
    m = step_info(t, 1 - np.exp(-t), 1.0)
    assert m.rise_time == pytest.approx(math.log(9), abs=1e-4)  # t90 - t10 = ln 10 - ln(10/9) = ln 9; grid 1e-4 s
    assert m.settling_time == pytest.approx(math.log(50), abs=1e-4)  # e^-t = 0.02
    assert m.overshoot == 0.0


def test_second_order_overshoot_by_hand():
    z, wn = 0.4, 3.0
    wd = wn * math.sqrt(1 - z * z)
    t = np.linspace(0, 20, 200001)
    y = 1 - np.exp(-z * wn * t) * (np.cos(wd * t) + z / math.sqrt(1 - z * z) * np.sin(wd * t))
    m = step_info(t, y, 1.0)
    assert m.overshoot == pytest.approx(100 * math.exp(-z * math.pi / math.sqrt(1 - z * z)), rel=1e-6)


def test_zero_dc_gain_has_no_metrics():
    t = np.linspace(0, 5, 501)
    m = step_info(t, t * np.exp(-t), 0.0)
    assert m.rise_time is None and m.settling_time is None and "undefined" in m.note


def test_closed_loop_steps_of_fig2():
    cl = closed_loop_steps(LinearModel(A, B, ("w", "q"), ("delta_c", "delta_f")), PAPER_K)
    assert np.all(cl.poles.real < 0)
    assert np.allclose(cl.dc_gain, -np.linalg.solve(A - B @ PAPER_K, B), rtol=1e-12)
    # dense closed form of each step: y(t) = [V diag((e^{lt} - 1)/l) V^-1 b_i]_s on 400001 points of [0, t_end]
    Acl = A - B @ PAPER_K
    lam, V = np.linalg.eig(Acl)
    t = np.linspace(0.0, cl.t_end, 400001)
    grow = (np.exp(np.outer(t, lam)) - 1) / lam
    for (s, i), m in cl.metrics.items():
        si, ii = ("w", "q").index(s), ("delta_c", "delta_f").index(i)
        y = (grow * (V[si] * np.linalg.solve(V, B[:, ii]))).sum(axis=1).real
        yf = -np.linalg.solve(Acl, B)[si, ii]
        assert m.steady_state == pytest.approx(yf, rel=1e-12), (s, i)  # -c A^-1 b both ways: rounding
        yn = y / yf
        if abs(m.steady_state) >= MEANINGFUL_FINAL_FRACTION * m.peak:
            def cross(k, level):  # linear between the samples k-1, k around the crossing
                return t[k - 1] + (level - yn[k - 1]) * (t[k] - t[k - 1]) / (yn[k] - yn[k - 1])
            rise = cross(int(np.argmax(yn >= 0.9)), 0.9) - cross(int(np.argmax(yn >= 0.1)), 0.1)
            last = len(t) - 1 - int(np.argmax((np.abs(yn - 1) > 0.02)[::-1]))  # last sample outside +-2 %
            settle = cross(last + 1, 1.02 if yn[last] > 1 else 0.98)
            # samples 4e-9 s apart, linear interpolation: error ~ dt^2 |y''/y'| ~ 1e-13 s on times ~1e-4 s
            assert m.rise_time == pytest.approx(rise, rel=1e-7), (s, i)
            assert m.settling_time == pytest.approx(settle, rel=1e-7), (s, i)
            assert m.overshoot == pytest.approx(100 * (yn.max() - 1), rel=1e-7), (s, i)  # sampled max: ~1e-10
        else:  # a steady state small beside the transient: percentages of it are undefined, and said so
            assert m.overshoot is None and "steady state below" in m.note
    # Cao2011 sec. 4: w, q more sensitive to delta_c than to delta_f
    assert np.all(np.abs(cl.dc_gain[:, 0]) > np.abs(cl.dc_gain[:, 1]))
    assert time_unit(cl.t_end) == ("ms", 1e3)


def test_open_loop_summary():
    ol = open_loop(LinearModel(A, B, ("w", "q"), ("delta_c", "delta_f")), step=U)
    assert ol.controllability.controllable
    # eigenvalues of the 2x2 by hand: tr/2 +- sqrt((tr/2)^2 - det), one of them unstable (+82.4 rad/s)
    tr, det = np.trace(A), np.linalg.det(A)
    by_hand = tr / 2 + np.array([-1.0, 1.0]) * math.sqrt((tr / 2) ** 2 - det)
    assert np.allclose(np.sort(ol.eigenvalues.real), by_hand, rtol=1e-12, atol=0) and by_hand[1] > 0  # rounding
    assert np.all(ol.eigenvalues.imag == 0)
    # the 1e30 crossing times on the modal closed form, as test_first_crossing_times_of_fig1
    assert set(ol.t_reach) == {"w", "q"}
    for k, name in enumerate(("w", "q")):
        assert abs(_modal(ol.t_reach[name])[k]) == pytest.approx(1e30, rel=1e-10), name  # brentq xtol 1e-15 s


def test_unstable_closed_loop_refused():
    with pytest.raises(ValueError, match="not asymptotically stable"):
        closed_loop_steps(LinearModel(A, B, ("w", "q"), ("delta_c", "delta_f")), np.zeros((2, 2)))


def test_exact_metrics_of_a_second_order_system_by_hand():
    # y'' + 2 z wn y' + wn^2 y = wn^2: overshoot exp(-z pi / sqrt(1 - z^2)), peak at pi / wd
    z, wn = 0.3, 2.0
    wd = wn * math.sqrt(1 - z * z)
    A2 = np.array([[0.0, 1.0], [-wn**2, -2 * z * wn]])
    m = exact_step_info(A2, np.array([0.0, wn**2]), np.array([1.0, 0.0]))
    assert m.overshoot == pytest.approx(100 * math.exp(-z * math.pi / math.sqrt(1 - z * z)), rel=1e-12)  # rounding
    assert m.peak_time == pytest.approx(math.pi / wd, rel=1e-12)  # Newton on y' = 0, converged to rounding
    assert m.steady_state == pytest.approx(1.0, rel=1e-14)
    # the refined metrics do not depend on the bracketing grid (17 or 4097 samples)
    coarse = exact_step_info(A2, np.array([0.0, wn**2]), np.array([1.0, 0.0]), samples=17)
    fine = exact_step_info(A2, np.array([0.0, wn**2]), np.array([1.0, 0.0]), samples=4097)
    for key in ("rise_time", "settling_time", "overshoot", "peak_time", "settling_min"):
        assert getattr(coarse, key) == pytest.approx(getattr(fine, key), rel=1e-12)  # both exact to rounding


def test_exact_metrics_one_or_many_are_the_same_bits():
    rng = np.random.default_rng(3)
    As = np.array([[[0.0, 1.0], [-w**2, -2 * 0.4 * w]] for w in rng.uniform(0.5, 5, 7)])
    b, c = np.array([0.0, 1.0]), np.array([1.0, 0.0])
    batch = exact_step_info(As, b, c)
    for k in range(7):
        one = exact_step_info(As[k], b, c)
        assert one.settling_time == batch.settling_time[k] and one.overshoot == batch.overshoot[k]


def test_small_steady_state_makes_percentages_undefined():
    t = np.linspace(0, 10, 2001)
    y = np.exp(-t) * np.sin(3 * t) + 0.001 * (1 - np.exp(-t))  # swings to 0.8, settles at 0.001
    m = step_info(t, y, 0.001)
    assert m.overshoot is None and m.rise_time is None and "steady state below" in m.note
    assert m.peak == pytest.approx(np.max(np.abs(y)))


def test_analysis_functions_take_the_named_linear_model():
    """open_loop and closed_loop_steps read A, B and the names from one LinearModel; bare matrices or a batch are
    refused with the way to name them."""
    from supercav.control.analysis import closed_loop_steps, open_loop

    A, B = np.array([[-1.0, 0.0], [0.0, -2.0]]), np.eye(2)
    lm = LinearModel(A, B, ("w", "q"), ("delta_c", "delta_f"))
    ol = open_loop(lm, step=[0.1, 0.0], t_end=1.0)
    assert ol.response.state_names == ("w", "q") and ol.response.input_names == ("delta_c", "delta_f")
    # exact: w(t) = 0.1 (1 - exp(-t)) for the step 0.1 on delta_c
    assert ol.response.state("w")[-1] == pytest.approx(0.1 * (1 - np.exp(-1.0)), rel=1e-12)
    steps = closed_loop_steps(lm, np.zeros((2, 2)))
    assert set(steps.metrics) == {(s, i) for s in ("w", "q") for i in ("delta_c", "delta_f")}
    with pytest.raises(ValueError) as err:
        open_loop(A, step=[0.1, 0.0])
    assert str(err.value) == ("open_loop needs a LinearModel (A, B and the names of their states and inputs), got "
                              "ndarray; for bare matrices: LinearModel(A, B, state_names, input_names)")
    with pytest.raises(ValueError, match=r"^closed_loop_steps needs one linear model, not a batch of 3$"):
        closed_loop_steps(LinearModel(np.stack([A] * 3), np.stack([B] * 3), ("w", "q"), ("delta_c", "delta_f")),
                          np.zeros((2, 2)))

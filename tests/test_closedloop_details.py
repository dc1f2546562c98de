"""Details of the closed-loop integrator and its neighbours that no other fast test pins down, each against
a closed form, a hand computation, the documented rule or the exact message a user reads:

- a batched model with a delay whose run stops: the outputs keep coming from ``outputs_delayed`` (the
  history, exactly, before ``t = delay``; ``x(t - 1) = t`` after it);
- a rate-limited actuator commanded 1e-12 rad away: reached within the first step (1e-12 s at 1 rad/s),
  not a step at the rate limit;
- a run of a batch that cannot start holds its initial state; a run stopped by a non-finite model output
  (the message, the time);
- the messages of :func:`find_limit_cycle` for an unknown signal of a model without outputs and of
  :class:`Actuator` for a bad ``time_constant`` (one number, one per run);
- :func:`linear_state_feedback` on one state evaluates on Python floats: an overflowing product gives the
  IEEE result without a numpy warning;
- :func:`step_info` with one time vector per response (t of shape (N, T)): closed-form ramp metrics.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from supercav.simulate.closedloop import (Actuator, SimulationSpec, constant_policy, find_limit_cycle,
                                          linear_state_feedback, simulate_closed_loop, zero_policy)
from supercav.simulate.metrics import step_info


class GrowthDelay:
    """x' = x(t - 1) + u, batched, with the delayed state as its only output (no ``outputs`` method)."""

    state_names, input_names = ("x",), ("u",)
    batched = True
    delay = 1.0

    def take(self, idx):
        return self   # nothing per run

    def rhs_delayed(self, t, x, u, x_delayed):
        return x_delayed + u

    def outputs_delayed(self, x, u, x_delayed):
        return {"x_delayed": x_delayed[:, 0]}


class Drift:
    """x' = -1 + u (scalar-only): x = x0 - t under a zero command, exact in RK4 on the binary nodes used."""

    state_names, input_names = ("x",), ("u",)

    def rhs(self, t, x, u):
        return np.array([-1.0 + u[0]])

    def outputs(self, x, u):
        # sqrt(x - 0.4): finite while x >= 0.4 (t <= 0.6 from x0 = 1), NaN after (no warning: errstate)
        return {"root": float(np.sqrt(x[0] - 0.4))}


class Integrator:
    """x' = u (scalar-only)."""

    state_names, input_names = ("x",), ("u",)

    def rhs(self, t, x, u):
        return np.array([u[0]])


# -- delays, actuators and stops ----------------------------------------------------------------------

def test_delayed_outputs_of_a_batch_with_a_stopped_run():
    # x0 = history = 1: x' = x(t - 1) = 1 on [0, 1], x = 1 + t; run 1 has the bound 1.5 and stops near
    # t = 0.5, run 0 (bound 100) goes on to t = 2, where x(t - 1) = 1 + (t - 1) = t
    spec = SimulationSpec(t_end=2.0, dt=0.125, history=np.array([[1.0], [1.0]]),
                          divergence_limit=np.array([[100.0], [1.5]]))
    r = simulate_closed_loop(GrowthDelay(), [[1.0], [1.0]], zero_policy(1), spec)
    assert r.stopped.tolist() == [False, True]
    early, late = r.t < 1.0, r.t >= 1.0
    assert np.all(r.outputs["x_delayed"][:, early] == 1.0)   # the constant history, exactly, in both runs
    np.testing.assert_allclose(r.outputs["x_delayed"][0, late], r.t[late], rtol=0, atol=1e-12)


def test_rate_limited_actuator_reaching_a_tiny_command_is_not_rate_saturated():
    # command 1e-12 rad from 0 at 1 rad/s: reached after 1e-12 s, within the first step of 0.01 s; the time
    # at the rate limit is 1e-12 s, not a step (the move equals the 1e-12 rounding tolerance)
    spec = SimulationSpec(t_end=0.05, dt=0.01, actuators=(Actuator(rate_limit=1.0),))
    r = simulate_closed_loop(Integrator(), [0.0], constant_policy([1e-12]), spec)
    assert r.u[1, 0] == 1e-12   # on the command after one step
    sat = r.saturation[0]
    assert sat.rate_time <= 1e-12
    assert sat.rate_intervals == ()


def test_run_that_cannot_start_holds_its_initial_state():
    # run 1 starts at x = 2 beyond its bound 1.5: stopped at t = 0 with the reason, and it holds x0 = 2 while
    # run 0 drifts as x = 1 - t (RK4 exact for a constant rate on the nodes k / 8)
    spec = SimulationSpec(t_end=0.5, dt=0.125, divergence_limit=np.array([[10.0], [1.5]]))
    r = simulate_closed_loop(Drift(), [[1.0], [2.0]], zero_policy(1), spec)
    assert r.stopped.tolist() == [False, True]
    assert r.t_stop.tolist() == [0.5, 0.0]
    assert r.message[1] == "run 1: x0[0] = 2 (x) already exceeds the divergence limit 1.5"
    assert np.all(r.x[1, :, 0] == 2.0)
    np.testing.assert_allclose(r.x[0, :, 0], 1.0 - r.t, rtol=0, atol=1e-15)


def test_non_finite_output_stops_the_run_with_its_name_and_time():
    # x = 1 - t: sqrt(x - 0.4) is finite at the nodes 0, 0.25, 0.5 and NaN at 0.75 (x = 0.25)
    spec = SimulationSpec(t_end=1.0, dt=0.25)
    r = simulate_closed_loop(Drift(), [1.0], zero_policy(1), spec)
    assert r.stopped and r.t_stop == 0.75
    assert r.message == "model output 'root' is non-finite at t = 0.75 s: the run diverged"
    # held: the last finite output, the one at t = 0.5 (x = 0.5 exactly; 0.5 - 0.4 rounds below 0.1)
    assert r.outputs["root"][-1] == r.outputs["root"][-2] == np.sqrt(0.5 - 0.4)


# -- messages ------------------------------------------------------------------------------------------

def test_unknown_limit_cycle_signal_of_a_model_without_outputs():
    r = simulate_closed_loop(Integrator(), [0.0], zero_policy(1), SimulationSpec(t_end=0.1, dt=0.05))
    with pytest.raises(ValueError) as err:
        find_limit_cycle(r, "w")
    assert str(err.value) == "unknown signal 'w': states are x; outputs are none"


def test_actuator_time_constant_messages():
    with pytest.raises(ValueError) as err:
        Actuator(time_constant=np.array([0.5, -1.5]))   # its repr is one line with single spaces
    assert str(err.value) == ("Actuator.time_constant per run must be a non-empty array of finite values > 0 "
                              "[s] (one lag > 0 per run), got array([ 0.5, -1.5])")
    with pytest.raises(ValueError) as err:
        Actuator(time_constant=-0.5)
    assert str(err.value) == "Actuator.time_constant must be >= 0 [s], got -0.5"


# -- the policy and the step metrics -------------------------------------------------------------------

def test_one_state_feedback_overflows_silently_on_python_floats():
    # 1e300 * 1e10 overflows: the IEEE result is inf, so u = 0 - inf = -inf; one state is evaluated term by
    # term on Python floats (no numpy floating-point error report), with the bits of the array form
    p = linear_state_feedback([[1e300, 0.0]], [0.0, 0.0], [0.0])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        u = p(0.0, np.array([1e10, 0.0]))
        u2 = p(0.0, np.array([[1e10, 0.0]]))
    assert u.tolist() == [-np.inf] and u2.tolist() == [[-np.inf]]
    with np.errstate(over="ignore"):
        assert p(0.0, np.array([[1e10, 0.0], [1e10, 0.0]])).tolist() == [[-np.inf], [-np.inf]]


def test_step_info_with_one_time_vector_per_response():
    # ramps to 1: y = t (on [0, 2]) and y = t / 2 (on [0, 4]), each on its own 201 samples; by hand the
    # 10-90 % rise takes 0.8 and 1.6 s, the 2 % band is entered at y = 0.98 (t = 0.98 and 1.96 s), the peak 1
    # is first reached at t = 1 and 2 s
    t = np.stack([np.linspace(0.0, 2.0, 201), np.linspace(0.0, 4.0, 201)])
    y = np.stack([np.minimum(t[0], 1.0), np.minimum(t[1] / 2.0, 1.0)])
    s = step_info(t, y)
    np.testing.assert_allclose(s.rise_time, [0.8, 1.6], rtol=1e-12)
    np.testing.assert_allclose(s.settling_time, [0.98, 1.96], rtol=1e-12)
    np.testing.assert_allclose(s.peak_time, [1.0, 2.0], rtol=1e-12)
    assert s.overshoot.tolist() == [0.0, 0.0]


def test_planing_fraction_of_a_window_opening_just_before_an_event():
    """The window opens between two records, 0.25 s before the contact ends at a located event (recorded at the
    event itself with the state after it): that first interval holds no record and takes the state of the next
    interval toggled, not that of the record nearest its middle (the event's own record, out of contact)."""
    from supercav.simulate.closedloop.limitcycle import _planing_fraction

    t = np.array([0.0, 0.3, 1.0, 2.0, 2.5, 3.0, 4.0])
    contact = np.array([True, False, False, False, True, True, True])
    # in contact on [0.05, 0.3) and [2.5, 4]: (0.25 + 1.5) / 3.95 of the window
    assert _planing_fraction(t, contact, [0.3, 2.5], 0.05, 4.0) == pytest.approx(1.75 / 3.95, rel=1e-15)
    # two events inside one record interval: the short contact between them counts (each event toggles)
    t2 = np.array([0.0, 1.0, 2.0, 3.0])
    c2 = np.array([False, False, False, False])
    assert _planing_fraction(t2, c2, [1.2, 1.5], 0.0, 3.0) == pytest.approx(0.3 / 3.0, rel=1e-12)

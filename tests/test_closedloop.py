"""Nonlinear closed-loop simulation, actuators, sampling, noise, delays, events, limit cycles.

Every model here is small and self-contained, with a closed-form or an
independent (scipy ``solve_ivp``) reference.
"""

import math
import subprocess
import sys

import numpy as np
import pytest

from helpers import Delay, Oscillator
import scipy.linalg as sla
from scipy.integrate import solve_ivp
from scipy.signal import place_poles

from supercav.simulate.closedloop import (Actuator, TimeResponse, SimulationSpec, constant_policy,
                                 detect_limit_cycle, find_limit_cycle, linear_state_feedback,
                                 simulate_closed_loop, zero_policy)


# ---------------------------------------------------------------- test models

class Linear:
    """x' = A x + B u."""

    def __init__(self, A, B, names=None):
        self.A, self.B = np.asarray(A, float), np.asarray(B, float)
        n, m = self.B.shape
        self.state_names = tuple(names or (f"x{i}" for i in range(n)))
        self.input_names = tuple(f"u{j}" for j in range(m))

    def rhs(self, t, x, u):
        return self.A @ x + self.B @ u


#: an unstable 2-state plant (eigenvalues 2 and -1), one input
UNSTABLE = Linear([[1.0, 1.0], [2.0, 0.0]], [[0.0], [1.0]])


class Bounce:
    """Free flight in a clearance |y| < c, elastic wall k outside (tail slap without damping).

    Closed form from (0, v0): period 4c/v0 + 2 pi/sqrt(k), contact 2 pi/sqrt(k) per period,
    peak wall force v0 sqrt(k), peak |y| = c + v0/sqrt(k).
    """

    state_names, input_names = ("y", "v"), ("u",)

    def __init__(self, c=0.5, k=100.0):
        self.c, self.k = c, k

    def force(self, x):
        y = x[0]
        return -self.k * (abs(y) - self.c) * np.sign(y) if abs(y) > self.c else 0.0

    def rhs(self, t, x, u):
        return np.array([x[1], self.force(x)])

    def switching(self, x):
        return abs(x[0]) - self.c

    def outputs(self, x, u):
        return {"wall_force": self.force(x)}

    def exact(self, t, v0):
        om = math.sqrt(self.k)
        t1, tc = self.c / v0, math.pi / om
        tau = t % (4 * t1 + 2 * tc)
        if tau < t1:
            return np.array([v0 * tau, v0])
        tau -= t1
        if tau < tc:
            return np.array([self.c + v0 / om * math.sin(om * tau), v0 * math.cos(om * tau)])
        tau -= tc
        if tau < 2 * t1:
            return np.array([self.c - v0 * tau, -v0])
        tau -= 2 * t1
        if tau < tc:
            return np.array([-self.c - v0 / om * math.sin(om * tau), -v0 * math.cos(om * tau)])
        return np.array([-self.c + v0 * (tau - tc), v0])


class Planing:
    """Unstable oscillator in a clearance c, planing-like dissipative contact outside.

    Inside: w'' = 2 zeta om w' - om^2 w + u (the unstable vehicle).  Contact (|w| > c):
    Hunt-Crossley force -k d sign(w) - b d w', d = |w| - c, continuous at the boundary with a
    kink there, like the benchmark planing force that vanishes at zero immersion.  The
    growth inside and the dissipation in contact make a limit cycle.
    """

    state_names, input_names = ("w", "q"), ("u",)

    def __init__(self, zeta=0.1, om=2 * np.pi, c=0.5, k=400.0, b=100.0):
        self.zeta, self.om, self.c, self.k, self.b = zeta, om, c, k, b

    def force(self, x, contact):
        d = abs(x[0]) - self.c
        return -self.k * d * np.sign(x[0]) - self.b * d * x[1] if contact else 0.0

    def accel(self, x, contact, u=0.0):
        return np.array([x[1], 2 * self.zeta * self.om * x[1] - self.om ** 2 * x[0]
                         + self.force(x, contact) + u])

    def rhs(self, t, x, u):
        return self.accel(x, abs(x[0]) > self.c, u[0])

    def switching(self, x):
        return abs(x[0]) - self.c

    def outputs(self, x, u):
        return {"planing_force": self.force(x, abs(x[0]) > self.c)}


def planing_reference(model, t_end, x0, dense=False, u=0.0):
    """solve_ivp (DOP853, tolerance 1e-13) restarted at every contact event with the mode set.

    Returns the final state and the event times; with ``dense=True`` also the pieces
    ``[(solution with dense output, contact), ...]`` between the events.  ``u``: a constant input."""
    t, x, events, pieces = 0.0, np.array(x0, float), [], []
    contact = abs(x[0]) > model.c
    while True:
        def ev(t, x):
            return abs(x[0]) - model.c
        ev.terminal, ev.direction = True, (-1 if contact else 1)
        sol = solve_ivp(lambda t, x, c=contact: model.accel(x, c, u), (t, t_end), x, method="DOP853",
                        rtol=1e-13, atol=1e-13, events=ev, dense_output=dense)
        pieces.append((sol, contact))
        t, x = sol.t[-1], sol.y[:, -1]
        if sol.status != 1:
            return (x, np.array(events), pieces) if dense else (x, np.array(events))
        events.append(t)
        contact = not contact


def delay_exact(t):
    """x' = -x(t - 1), x = 1 for t <= 0 (method of steps), on [0, 3]."""
    if t <= 1:
        return 1 - t
    if t <= 2:
        return 1 - t + (t - 1) ** 2 / 2
    return 1 - t + (t - 1) ** 2 / 2 - (t - 2) ** 3 / 6


class Integrator:
    """x' = u: the state integrates the actual deflection."""

    state_names, input_names = ("x",), ("d",)

    def rhs(self, t, x, u):
        return u.copy()


# ---------------------------------------------------------------- linear closed loops

def test_continuous_state_feedback_matches_expm():
    A, B = UNSTABLE.A, UNSTABLE.B
    K = place_poles(A, B, [-2.0, -3.0]).gain_matrix
    x0 = np.array([0.3, -0.2])
    r = simulate_closed_loop(UNSTABLE, x0, linear_state_feedback(K, [0, 0], [0.0]),
                             SimulationSpec(t_end=2.0, dt=1e-3))
    assert not r.stopped and r.message == "completed"
    for k in (500, 1000, 2000):
        ref = sla.expm((A - B @ K) * r.t[k]) @ x0
        # RK4 global error ~ (3 dt)^4 / 5! ~ 1e-13 per unit time; 1e-10 leaves room for rounding
        assert np.allclose(r.x[k], ref, rtol=0, atol=1e-10)
    # commands are the policy's values at the recorded states
    assert np.allclose(r.u_command[:, 0], -(r.x @ K.T)[:, 0], rtol=0, atol=1e-14)  # same arithmetic
    assert np.array_equal(r.u, r.u_command)  # ideal actuators


def test_sample_and_hold_matches_exact_discretization():
    A, B = UNSTABLE.A, UNSTABLE.B
    K = place_poles(A, B, [-2.0, -3.0]).gain_matrix
    T, x0 = 0.05, np.array([0.3, -0.2])
    # dt does not divide T: steps are shortened to land on every sample instant
    spec = SimulationSpec(t_end=1.0, dt=0.003, control_period=T)
    r = simulate_closed_loop(UNSTABLE, x0, linear_state_feedback(K, [0, 0], [0.0]), spec)
    M = sla.expm(np.block([[A, B], [np.zeros((1, 3))]]) * T)
    Phi, Gam = M[:2, :2], M[:2, 2:]
    x = x0.copy()
    for _ in range(20):
        x = Phi @ x - Gam @ (K @ x)
    # RK4 on a smooth interval between samples: error ~1e-12; rounding of 20 holds
    assert np.allclose(r.x[-1], x, rtol=0, atol=1e-10)
    # the command is held between samples
    held = r.u_command[(r.t > 0.1 + 1e-9) & (r.t < 0.15 - 1e-9), 0]
    assert np.ptp(held) == 0.0


def test_damped_oscillator_closed_form_and_fourth_order():
    osc = Oscillator()
    errs = []
    for dt in (0.04, 0.02, 0.01):
        r = simulate_closed_loop(osc, [1.0, 0.0], zero_policy(1), SimulationSpec(t_end=10.0, dt=dt))
        errs.append(np.max(np.abs(r.x - osc.exact(r.t, 1.0))))
    # (om dt)^4 / 120 * om t ~ 1e-7 at dt = 0.01
    assert errs[-1] < 1e-6
    # classical RK4: halving the step divides the error by 2^4 = 16 (asymptotic range)
    assert 13 < errs[0] / errs[1] < 19 and 13 < errs[1] / errs[2] < 19


def test_record_every_decimates_and_keeps_final_point():
    r = simulate_closed_loop(Oscillator(), [1.0, 0.0], zero_policy(1),
                             SimulationSpec(t_end=1.005, dt=0.01, record_every=10))
    assert np.allclose(np.diff(r.t[:-1]), 0.1, rtol=0, atol=1e-12)  # k dt grid, rounding
    assert r.t[-1] == 1.005 and r.t.size == 12


# ---------------------------------------------------------------- actuators

def _deflection_run(act, cmd, t_end=0.5, dt=1e-3):
    spec = SimulationSpec(t_end=t_end, dt=dt, actuators=(act,))
    return simulate_closed_loop(Integrator(), [0.0], constant_policy([cmd]), spec)


def test_first_order_lag():
    r = _deflection_run(Actuator(time_constant=0.05), 0.1)
    # RK4 on a linear lag, (dt/tau)^5 / 120 per step
    assert np.allclose(r.u[:, 0], 0.1 * (1 - np.exp(-r.t / 0.05)), rtol=0, atol=1e-9)
    assert r.saturation[0].position_time == 0.0 and r.saturation[0].rate_time == 0.0


def test_rate_limited_lag_ramps_then_relaxes():
    c, rate, tau = 0.2, 1.0, 0.05
    r = _deflection_run(Actuator(rate_limit=rate, time_constant=tau), c)
    t1 = (c - rate * tau) / rate   # ramp until the lag asks for less than the rate limit
    exact = np.where(r.t < t1, rate * r.t, c - rate * tau * np.exp(-(r.t - t1) / tau))
    # the release of the rate limit is a kink that is not located: one RK4 step of order 1
    assert np.allclose(r.u[:, 0], exact, rtol=0, atol=1e-6)
    s = r.saturation[0]
    assert s.rate_time == pytest.approx(t1, abs=1.001e-3)  # resolved to one step
    assert len(s.rate_intervals) == 1 and s.rate_intervals[0][0] == 0.0


def test_position_limit_is_physics_not_clipped_input():
    lim = 0.2
    r = _deflection_run(Actuator(deflection_limit=lim, time_constant=0.05), 0.5)
    assert np.all(r.u_command[:, 0] == 0.5)   # the command is recorded as given
    assert np.max(np.abs(r.u)) <= lim   # the deflection never leaves the limits
    # tracks the saturated command through the lag; RK4 on a linear lag
    assert np.allclose(r.u[:, 0], lim * (1 - np.exp(-r.t / 0.05)), rtol=0, atol=1e-9)
    s = r.saturation[0]
    assert s.position_time == pytest.approx(0.5, rel=1e-12)  # saturated the whole run; sum of steps
    assert r.events["position_saturation"]["d"] == ((0.0, 0.5),)


def test_pure_rate_limit_without_lag_is_an_exact_ramp():
    r = _deflection_run(Actuator(deflection_limit=0.3, rate_limit=2.0), 0.25, dt=1e-3)
    # integrated exactly within each step: rounding only
    assert np.allclose(r.u[:, 0], np.minimum(2.0 * r.t, 0.25), rtol=0, atol=1e-12)
    # x integrates the ramp: x = t^2 (t < 0.125), then 0.015625 + 0.25 (t - 0.125); RK4 exact
    x_ref = np.where(r.t < 0.125, r.t ** 2, 0.125 ** 2 + 0.25 * (r.t - 0.125))
    assert np.allclose(r.x[:, 0], x_ref, rtol=0, atol=1e-12)


def test_saturation_loses_an_unstable_plant_that_the_ideal_loop_holds():
    A, B = UNSTABLE.A, UNSTABLE.B
    K = place_poles(A, B, [-4.0, -5.0]).gain_matrix
    policy = linear_state_feedback(K, [0, 0], [0.0])
    acts = (Actuator(deflection_limit=0.5, rate_limit=5.0, time_constant=0.01),)

    def run(x0, actuators):
        spec = SimulationSpec(t_end=3.0, dt=1e-3, control_period=0.01, actuators=actuators)
        return simulate_closed_loop(UNSTABLE, [x0, 0.0], policy, spec)

    small, large, ideal = run(0.05, acts), run(0.2, acts), run(0.2, None)
    s = small.saturation[0]
    assert s.position_time > 0.0 and s.rate_time > 0.0   # saturates, reported
    assert np.max(np.abs(small.u)) <= 0.5 < np.max(np.abs(small.u_command))
    assert np.max(np.abs(small.x[-1])) < 1e-3   # and recovers (decays like exp(-4 t) after)
    # from 0.2 the actuator stays pinned at its limit and the plant escapes (regression of a
    # physical fact: the region of attraction of a saturated unstable loop is bounded)
    assert large.saturation[0].position_time == pytest.approx(3.0, abs=1e-9)  # sum of steps
    assert np.max(np.abs(large.x[-1])) > 1.0
    assert np.max(np.abs(ideal.x[-1])) < 1e-3 and ideal.saturation[0].position_time == 0.0


# ---------------------------------------------------------------- noise

def test_noise_is_seeded_and_has_the_requested_std():
    seen = []

    def policy(t, xm):
        seen.append(xm.copy())
        return np.zeros(1)

    spec = SimulationSpec(t_end=2.0, dt=1e-3, control_period=1e-3, noise_std=0.1, seed=7)
    r1 = simulate_closed_loop(Integrator(), [1.0], policy, spec)
    z = np.array(seen)[:, 0] - 1.0
    # 2001 samples: the standard error of a sample std is 0.1/sqrt(2 N) = 0.0016; 4 sigma
    assert np.std(z) == pytest.approx(0.1, abs=0.0064)
    r2 = simulate_closed_loop(Integrator(), [1.0], constant_policy([0.0]), spec)
    assert np.array_equal(r1.x, r2.x)  # the plant state is not affected by noise on x' = 0 policy
    K = np.array([[1.0]])
    a = simulate_closed_loop(Integrator(), [1.0], linear_state_feedback(K, [0.0], [0.0]), spec)
    b = simulate_closed_loop(Integrator(), [1.0], linear_state_feedback(K, [0.0], [0.0]), spec)
    c = simulate_closed_loop(Integrator(), [1.0], linear_state_feedback(K, [0.0], [0.0]),
                             SimulationSpec(t_end=2.0, dt=1e-3, control_period=1e-3, noise_std=0.1, seed=8))
    assert np.array_equal(a.x, b.x) and not np.array_equal(a.x, c.x)


# ---------------------------------------------------------------- switching events

def test_bounce_matches_closed_form_with_fourth_order_convergence():
    m, v0 = Bounce(), 1.0
    errs = []
    for dt in (4e-3, 2e-3, 1e-3):
        r = simulate_closed_loop(m, [0.0, v0], zero_policy(1), SimulationSpec(t_end=3.0, dt=dt))
        errs.append(np.max(np.abs(r.x[-1] - m.exact(3.0, v0))))
    # wall contacts start at 0.5 + 2.314 k and end 0.314 s later (closed form); events located
    tc = math.pi / 10
    assert np.allclose(r.events["switching"][:4], [0.5, 0.5 + tc, 1.5 + tc, 1.5 + 2 * tc],
                       rtol=0, atol=1e-9)  # RK4 state error ~1e-11 at dt = 1e-3, slope 1 m/s
    assert r.events["switching_sign"][:2] == (1, -1)
    assert errs[-1] < 1e-9   # (10 dt)^4 / 120 per contact, four contacts
    # events located and restarted: fourth order is kept across the kinks
    assert errs[0] / errs[1] > 12 and errs[1] / errs[2] > 12


def test_planing_contact_converges_to_solve_ivp_under_step_refinement():
    m, x0, t_end = Planing(), [0.1, 0.0], 5.0
    x_ref, ev_ref = planing_reference(m, t_end, x0)
    errs, ev_errs = [], []
    for dt in (4e-3, 2e-3, 1e-3):
        r = simulate_closed_loop(m, x0, zero_policy(1), SimulationSpec(t_end=t_end, dt=dt))
        assert len(r.events["switching"]) == len(ev_ref) == 13
        errs.append(np.max(np.abs(r.x[-1] - x_ref)))
        ev_errs.append(np.max(np.abs(np.array(r.events["switching"]) - ev_ref)))
    # DOP853 at 1e-13 is ~1e-11 accurate: far below the RK4 errors compared here (1e-7 .. 1e-4)
    for e in (errs, ev_errs):
        # order 4 away from events: ratio 16 per halving; 12 allows for pre-asymptotic terms
        assert e[0] / e[1] > 12 and e[1] / e[2] > 12
    assert errs[-1] < 1e-6 and ev_errs[-1] < 1e-8   # absolute accuracy at dt = 1e-3
    # outputs are recorded at every point and vanish outside contact
    f = r.outputs["planing_force"]
    assert f.shape == r.t.shape
    assert np.all(f[np.abs(r.state("w")) <= m.c] == 0.0) and np.any(f != 0.0)


# ---------------------------------------------------------------- delay

def test_delay_constant_history_method_of_steps():
    spec = SimulationSpec(t_end=3.0, dt=0.01, history=np.array([1.0]))
    r = simulate_closed_loop(Delay(1.0), [1.0], zero_policy(1), spec)
    exact = np.array([delay_exact(t) for t in r.t])
    # piecewise cubic solution, steps aligned with the breakpoints 1, 2: RK4 and the Hermite
    # interpolant are exact for cubics, so only rounding remains
    assert np.allclose(r.x[:, 0], exact, rtol=0, atol=1e-12)


def test_delay_callable_history_converges():
    # x' = -x(t - 1), x = cos t for t <= 0: x = 1 - sin(t - 1) - sin(1) on [0, 1]
    def run(dt):
        spec = SimulationSpec(t_end=2.0, dt=dt, history=lambda t: np.array([np.cos(t)]))
        return simulate_closed_loop(Delay(1.0), [1.0], zero_policy(1), spec)

    r = run(0.01)
    first = r.t <= 1.0
    # RK4 of a smooth quadrature on [0, 1]: (dt)^4 / 2880 per unit time
    assert np.allclose(r.x[first, 0], 1 - np.sin(r.t[first] - 1) - np.sin(1.0), rtol=0, atol=1e-11)
    # on [1, 2] the history is interpolated (cubic Hermite): x(2) converges with order 4
    x = [run(dt).x[-1, 0] for dt in (0.04, 0.02, 0.01)]
    fine = run(0.005).x[-1, 0]
    e = np.abs(np.array(x) - fine)
    assert e[0] / e[1] > 10 and e[1] / e[2] > 10   # ~16 with Richardson reference (15/16 of it)


# ---------------------------------------------------------------- divergence

def test_diverging_run_stops_cleanly():
    plant = Linear([[5.0]], [[1.0]], names=["w"])
    r = simulate_closed_loop(plant, [1.0], zero_policy(1), SimulationSpec(t_end=10.0, dt=1e-3,
                                                                          divergence_limit=1e3))
    assert r.stopped
    assert "'w'" in r.message and "divergence limit" in r.message and "t = 1.38" in r.message
    assert r.t[-1] == pytest.approx(math.log(1e3) / 5, abs=1e-3)   # stopped within one step
    assert abs(r.x[-1, 0]) > 1e3
    for arr in (r.t, r.x, r.u_command, r.u):
        assert np.all(np.isfinite(arr))


class Blowup:
    """x' = x^2 from x = 1: finite-time blow-up at t = 1, overflow to inf."""

    state_names, input_names = ("x",), ("u",)

    def rhs(self, t, x, u):
        return x * x


def test_overflow_stops_cleanly_without_nan():
    spec = SimulationSpec(t_end=2.0, dt=1e-3, divergence_limit=1e308)
    r = simulate_closed_loop(Blowup(), [1.0], zero_policy(1), spec)
    assert r.stopped and "non-finite" in r.message and "'x'" in r.message and "t = " in r.message
    assert 0.9 < r.t[-1] < 1.1   # RK4 lags the blow-up at t = 1 by a few steps
    for arr in (r.t, r.x, r.u_command, r.u):
        assert np.all(np.isfinite(arr))


# ---------------------------------------------------------------- limit cycles

def test_limit_cycle_of_bounce_matches_closed_form():
    m, v0 = Bounce(), 1.0
    r = simulate_closed_loop(m, [0.0, v0], zero_policy(1), SimulationSpec(t_end=20.0, dt=1e-3))
    cyc = detect_limit_cycle(r, "y", planing_output="wall_force")
    om = math.sqrt(m.k)
    period = 4 * m.c / v0 + 2 * math.pi / om
    # crossings of the mean fall in free flight, where y is linear: interpolation exact
    assert cyc.period == pytest.approx(period, rel=1e-9)
    # the peaks are sampled at dt: (om dt)^2 / 8 relative miss of a sine's top
    assert cyc.peak_to_peak["y"] == pytest.approx(2 * (m.c + v0 / om), rel=2e-5)
    assert cyc.peak_to_peak["v"] == pytest.approx(2 * v0, rel=1e-9)   # constant speed in free flight
    assert cyc.peak_planing_force == pytest.approx(v0 * om, rel=2e-5)   # same sampling as the peak
    # contact intervals from the located events: exact to the event accuracy
    assert cyc.planing_fraction == pytest.approx((2 * math.pi / om) / period, rel=1e-8)
    # trapezoid mean over the samples of the window, whose ends lie within dt of the crossings
    assert cyc.n_cycles >= 3 and cyc.mean["y"] == pytest.approx(0.0, abs=1e-5)


def _check_planing_metrics(m, r, cyc, ev, pieces):
    """The planing fraction and the peak planing force of a limit cycle of ``Planing`` against the
    reference run (``planing_reference(..., dense=True)``: its events ``ev`` and dense ``pieces``)."""
    # the contact events of the run are the reference's: RK4 at 1 ms with located events against DOP853 at
    # 1e-13 (2e-8 s seen; 1e-7 s)
    t0, t1 = cyc.t_start, cyc.t_end
    sw = np.asarray(r.events["switching"])
    assert sw.size == ev.size and np.max(np.abs(sw - ev)) < 1e-7
    # planing fraction: the time in contact over the window [t0, t1] from the reference's events (the run
    # starts out of contact, so the contacts are [ev0, ev1], [ev2, ev3] ...); each contact edge in the window
    # is off by at most 1e-7 s (above), so the fraction by at most edges * 1e-7 / (t1 - t0) (6e-7; 7e-10 seen)
    on = sum(max(0.0, min(b, t1) - max(a, t0)) for a, b in zip(ev[0::2], ev[1::2]))
    edges = np.count_nonzero((ev > t0) & (ev < t1))
    assert edges > 40 and 0.3 < on / (t1 - t0) < 0.5                  # many contacts; a nontrivial fraction
    assert cyc.planing_fraction == pytest.approx(on / (t1 - t0), rel=0, abs=edges * 1e-7 / (t1 - t0))
    # peak planing force: the model's force at the recorded states of the window, exactly (the same
    # function at the same states), and the reference trajectory's largest |force| over the window on a
    # fine grid of each contact: the 1 ms samples miss a smooth maximum by at most (w dt)^2 / 8 relative,
    # w = sqrt(k + om^2) = 21 rad/s in contact: 6e-5; 1e-4 (6e-8 and 3.5e-5 seen)
    win = (r.t >= t0) & (r.t <= t1)
    assert cyc.peak_planing_force == max(abs(m.force(x, abs(x[0]) > m.c)) for x in r.x[win])
    peak = 0.0
    for sol, contact in pieces:
        lo, hi = max(sol.t[0], t0), min(sol.t[-1], t1)
        if contact and lo < hi:
            xs = sol.sol(np.linspace(lo, hi, 2001)).T
            peak = max(peak, max(abs(m.force(x, True)) for x in xs))
    assert peak > 50.0 and cyc.peak_planing_force == pytest.approx(peak, rel=1e-4)
    return peak


def test_limit_cycle_of_planing_model_matches_reference():
    m = Planing()
    r = simulate_closed_loop(m, [0.1, 0.0], zero_policy(1), SimulationSpec(t_end=24.0, dt=1e-3))
    found = find_limit_cycle(r, "w", planing_output="planing_force")
    cyc = found.cycle
    assert cyc is not None, found.reason
    _, ev, pieces = planing_reference(m, 24.0, [0.1, 0.0], dense=True)
    # a period spans four contact events; take the tail of the reference
    period_ref = np.mean(np.diff(ev[ev > 12.0][::4]))
    # crossings interpolated linearly on a 1 ms record through a smooth free-flight arc
    assert cyc.period == pytest.approx(period_ref, rel=1e-6)
    assert cyc.period_spread < 1e-4 and cyc.amplitude_spread < 1e-3
    _check_planing_metrics(m, r, cyc, ev, pieces)
    assert cyc.peak_to_peak["w"] > 2 * m.c and cyc.peak_to_peak["q"] > 0.0


def test_limit_cycle_of_a_biased_planing_model_matches_reference():
    # a constant input pushes the orbit towards one wall: the two walls see different peak forces (the
    # peak is that of |force|, whichever its sign) and a different contact time
    m = Planing()
    r = simulate_closed_loop(m, [0.1, 0.0], constant_policy([2.0]), SimulationSpec(t_end=16.0, dt=1e-3))
    found = find_limit_cycle(r, "w", planing_output="planing_force")
    cyc = found.cycle
    assert cyc is not None, found.reason
    _, ev, pieces = planing_reference(m, 16.0, [0.1, 0.0], dense=True, u=2.0)
    peak = _check_planing_metrics(m, r, cyc, ev, pieces)
    f = r.outputs["planing_force"][(r.t >= cyc.t_start) & (r.t <= cyc.t_end)]
    assert f.max() < 0.9 * peak and -f.min() == pytest.approx(peak, rel=1e-4)    # asymmetric: 81 N and 100 N


def test_no_limit_cycle_for_decaying_diverging_or_settled_runs():
    r = simulate_closed_loop(Oscillator(zeta=0.05), [1.0, 0.0], zero_policy(1),
                             SimulationSpec(t_end=40.0, dt=0.01))
    found = find_limit_cycle(r, "w")
    assert found.cycle is None and "decaying" in found.reason
    plant = Linear([[0.1, 3.0], [-3.0, 0.1]], [[0.0], [1.0]], names=["w", "q"])
    r = simulate_closed_loop(plant, [1.0, 0.0], zero_policy(1),
                             SimulationSpec(t_end=300.0, dt=0.01, divergence_limit=1e6))
    found = find_limit_cycle(r, "w")
    assert r.stopped and found.cycle is None and "stopped" in found.reason
    r = simulate_closed_loop(Oscillator(zeta=0.9), [1.0, 0.0], zero_policy(1),
                             SimulationSpec(t_end=60.0, dt=0.01))
    assert detect_limit_cycle(r, "w") is None
    # over 60 s at zeta = 0.9 the tail is down to 1e-23: settled
    assert "is constant over the tail" in find_limit_cycle(r, "w").reason
    r = simulate_closed_loop(Bounce(), [0.0, 1.0], zero_policy(1), SimulationSpec(t_end=8.0, dt=0.01))
    assert "only 1 whole oscillation cycle" in find_limit_cycle(r, "y").reason


def test_limit_cycle_argument_errors():
    r = simulate_closed_loop(Bounce(), [0.0, 1.0], zero_policy(1), SimulationSpec(t_end=1.0, dt=1e-2))
    with pytest.raises(ValueError, match="unknown signal"):
        find_limit_cycle(r, "theta")
    with pytest.raises(ValueError, match="unknown planing output"):
        find_limit_cycle(r, "y", planing_output="F_planing")
    with pytest.raises(ValueError, match="transient_fraction"):
        find_limit_cycle(r, "y", transient_fraction=1.0)


# ---------------------------------------------------------------- bad input

@pytest.mark.parametrize("kwargs, match", [
    (dict(deflection_limit=0.0), "deflection_limit must be > 0 .rad. or None"),
    (dict(deflection_limit=-0.1), "deflection_limit must be > 0"),
    (dict(rate_limit=0.0), "rate_limit must be > 0 .rad/s."),
    (dict(time_constant=-1.0), "time_constant must be >= 0 .s."),
    (dict(deflection_limit=float("nan")), "deflection_limit"),
])
def test_bad_actuator(kwargs, match):
    with pytest.raises(ValueError, match=match):
        Actuator(**kwargs)


@pytest.mark.parametrize("kwargs, match", [
    (dict(t_end=1.0, dt=1e-3, control_period=2.0), "control_period must be <= t_end"),
    (dict(t_end=1.0, dt=1e-3, control_period=0.0), "control_period must be > 0"),
    (dict(t_end=0.0, dt=1e-3), "t_end must be > 0"),
    (dict(t_end=1.0, dt=2.0), "dt must be <= t_end"),
    (dict(t_end=1.0, dt=1e-3, noise_std=-0.1), "noise_std"),
    (dict(t_end=1.0, dt=1e-3, divergence_limit=0.0), "divergence_limit"),
    (dict(t_end=1.0, dt=1e-3, record_every=0), "record_every"),
    (dict(t_end=1.0, dt=1e-3, seed=-1), "seed"),
    (dict(t_end=1.0, dt=1e-3, actuators=(0.3,)), "actuators"),
    (dict(t_end=1.0, dt=1e-3, history=[np.nan]), "history"),
])
def test_bad_spec(kwargs, match):
    with pytest.raises(ValueError, match=match):
        SimulationSpec(**kwargs)


def test_delay_model_without_history_is_an_error():
    with pytest.raises(ValueError, match="delay of 1 s: SimulationSpec.history must give the state"):
        simulate_closed_loop(Delay(1.0), [1.0], zero_policy(1), SimulationSpec(t_end=2.0, dt=0.01))
    with pytest.raises(ValueError, match="must be <= the model delay"):
        simulate_closed_loop(Delay(0.01), [1.0], zero_policy(1),
                             SimulationSpec(t_end=2.0, dt=0.02, history=[1.0]))
    with pytest.raises(ValueError, match="history must have shape"):
        simulate_closed_loop(Delay(1.0), [1.0], zero_policy(1),
                             SimulationSpec(t_end=2.0, dt=0.01, history=[1.0, 2.0]))
    with pytest.raises(ValueError, match=r"history\(t\) must return a finite array of shape \(1,\)"):
        simulate_closed_loop(Delay(1.0), [1.0], zero_policy(1),
                             SimulationSpec(t_end=2.0, dt=0.01, history=np.cos))
    with pytest.raises(ValueError, match="history is set but the model has no delay"):
        simulate_closed_loop(Integrator(), [1.0], zero_policy(1),
                             SimulationSpec(t_end=2.0, dt=0.01, history=[1.0]))


@pytest.mark.parametrize("x0, match", [
    ([np.nan, 0.0], "x0 contains NaN or inf"),
    ([np.inf, 0.0], "x0 contains NaN or inf"),
    ([0.0, 0.0, 0.0], r"x0 must have one value per state \(2: x0, x1\)"),
    ([[0.0, 0.0, 0.0]], r"x0 must have one value per state \(2: x0, x1\) in each row"),
    ([[[0.0, 0.0]]], r"x0 must have shape \(n,\) for one run or \(N, n\) for N runs"),
])
def test_bad_initial_state(x0, match):
    with pytest.raises(ValueError, match=match):
        simulate_closed_loop(UNSTABLE, x0, zero_policy(1), SimulationSpec(t_end=1.0, dt=0.01))


def test_bad_sizes_and_limits():
    spec = SimulationSpec(t_end=1.0, dt=0.01)
    with pytest.raises(ValueError, match=r"policy must return one command per input \(1: u0\)"):
        simulate_closed_loop(UNSTABLE, [0.0, 0.0], zero_policy(2), spec)
    with pytest.raises(ValueError, match="one Actuator per input"):
        simulate_closed_loop(UNSTABLE, [0.0, 0.0], zero_policy(1),
                             SimulationSpec(t_end=1.0, dt=0.01, actuators=(Actuator(), Actuator())))
    with pytest.raises(ValueError, match="noise_std must be a scalar or have one value per state"):
        simulate_closed_loop(UNSTABLE, [0.0, 0.0], zero_policy(1),
                             SimulationSpec(t_end=1.0, dt=0.01, noise_std=[0.1, 0.1, 0.1]))
    with pytest.raises(ValueError, match="u_trim must have one value per input"):
        simulate_closed_loop(UNSTABLE, [0.0, 0.0], zero_policy(1), spec, u_trim=[0.0, 0.0])
    with pytest.raises(ValueError, match="outside the deflection limit"):
        simulate_closed_loop(UNSTABLE, [0.0, 0.0], zero_policy(1),
                             SimulationSpec(t_end=1.0, dt=0.01,
                                            actuators=(Actuator(deflection_limit=0.1, time_constant=0.02),)),
                             u_trim=[0.2])
    with pytest.raises(ValueError, match="exceeds the time constant"):
        simulate_closed_loop(UNSTABLE, [0.0, 0.0], zero_policy(1),
                             SimulationSpec(t_end=1.0, dt=0.01, actuators=(Actuator(time_constant=0.001),)))
    with pytest.raises(ValueError, match="already exceeds the divergence limit"):
        simulate_closed_loop(UNSTABLE, [10.0, 0.0], zero_policy(1),
                             SimulationSpec(t_end=1.0, dt=0.01, divergence_limit=1.0))
    with pytest.raises(ValueError, match="K must have shape"):
        linear_state_feedback(np.ones((2, 2)), [0.0, 0.0], [0.0])


def test_result_accessors_and_layering():
    r = simulate_closed_loop(Bounce(), [0.0, 1.0], zero_policy(1), SimulationSpec(t_end=0.1, dt=1e-2))
    assert isinstance(r, TimeResponse)
    assert np.array_equal(r.state("v"), r.x[:, 1]) and np.array_equal(r.input("u"), r.u[:, 0])
    with pytest.raises(ValueError, match="unknown state"):
        r.state("z")
    code = "import sys; sys.modules['matplotlib'] = None; import supercav.simulate.closedloop"
    subprocess.run([sys.executable, "-c", code], check=True)


# ---------------------------------------------------------------- contract details

class DelayedContact(Delay):
    """x' = -x(t - 1) with hooks that read the delayed state."""

    def switching_delayed(self, x, x_delayed):
        return x_delayed[0] - 0.5

    def outputs_delayed(self, x, u, x_delayed):
        return {"x_delayed": float(x_delayed[0])}


def test_delayed_hooks_receive_the_delayed_state():
    spec = SimulationSpec(t_end=2.0, dt=0.01, history=[1.0])
    r = simulate_closed_loop(DelayedContact(1.0), [1.0], zero_policy(1), spec)
    late = r.t >= 1.0
    # x(t - 1) = 1 - (t - 1) on [1, 2]: Hermite interpolation of a linear piece is exact
    assert np.allclose(r.outputs["x_delayed"][late], 2.0 - r.t[late], rtol=0, atol=1e-12)
    assert np.allclose(r.outputs["x_delayed"][~late], 1.0, rtol=0, atol=0)   # history, exact
    # x(t - 1) = 0.5 at t = 1.5, located inside the step; the solution is a polynomial: rounding
    assert r.events["switching"] == pytest.approx((1.5,), abs=1e-11)
    assert r.events["switching_sign"] == (-1,)


def test_sampled_policy_is_called_once_per_sample():
    calls = []

    def policy(t, xm):
        calls.append(t)
        return np.zeros(1)

    simulate_closed_loop(Integrator(), [0.0], policy,
                         SimulationSpec(t_end=1.0, dt=0.004, control_period=0.1))
    # a stateful discrete controller sees each instant j T once, in order
    assert np.allclose(calls, np.arange(11) * 0.1, rtol=0, atol=1e-12)


class WrongShape(Integrator):
    def rhs(self, t, x, u):
        return np.zeros(2)


def test_model_returning_the_wrong_shape_is_an_error():
    with pytest.raises(ValueError, match=r"model rhs must return shape \(1,\)"):
        simulate_closed_loop(WrongShape(), [0.0], zero_policy(1), SimulationSpec(t_end=1.0, dt=0.1))


def test_rounding_noise_on_a_settled_run_is_not_a_period():
    # a heave settled by t = 5 s (0.01 exp(-10 t)) with a 1e-13 m/s ripple, the size of the rounding of a trim
    # value: under the old rule (the tail's range against 1e-12 of the tail's own magnitude, 1e-25) the ripple
    # was a "periodic orbit" of 1/37 s; against the run's range (0.01) it is rounding
    from supercav.simulate.response import TimeResponse

    t = np.linspace(0.0, 10.0, 20001)
    w = 0.01 * np.exp(-10.0 * t) + 1e-13 * np.sin(2 * np.pi * 37.0 * t)
    r = TimeResponse(t=t, x=w[:, None], state_names=("w",))
    found = find_limit_cycle(r, "w")
    assert found.cycle is None
    assert found.reason.startswith("'w' is constant over the tail (range 2e-13): the response settled")


def test_too_short_a_run_is_too_few_cycles_not_no_oscillation():
    # an undamped oscillator of period 10 s over 15 s: the tail (7.5-15 s) holds 0.75 of a cycle, one crossing
    # each way; the motion oscillates, the run is too short to judge it
    osc = Oscillator(zeta=0.0, om=2 * np.pi / 10.0)
    r = simulate_closed_loop(osc, [1.0, 0.0], zero_policy(1), SimulationSpec(t_end=15.0, dt=0.01))
    reason = find_limit_cycle(r, "w").reason
    assert reason == ("only 0 whole oscillation cycle(s) of 'w' in the tail (t >= 7.5 s); need 3: too few to "
                      "judge a periodic orbit (a longer run has more)")
    # a drift through its mean (one crossing) is not an oscillation
    t = np.linspace(0.0, 10.0, 2001)
    drift = TimeResponse(t=t, x=np.tanh(t - 7.5)[:, None], state_names=("w",))
    assert "does not oscillate in the tail" in find_limit_cycle(drift, "w").reason

"""The closed-loop integrator on N runs: per-run events, actuators, noise, bounds; bit-for-bit
independence of the batch composition; the batched and the scalar model contracts.

The models are small and self-contained; the references are closed forms, single runs of the
same integrator, or ``scipy.integrate.solve_ivp``.
"""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from supercav.simulate.closedloop import (Actuator, SimulationSpec, TimeResponse, constant_policy, gain_product,
                                          linear_state_feedback, simulate_closed_loop, step_nodes, zero_policy)
from helpers import Delay, Oscillator


# ---------------------------------------------------------------- test models

class BatchBounce:
    """Free flight in a clearance |y| < c_i, elastic wall k outside: one clearance per run (batched)."""

    state_names, input_names = ("y", "v"), ("u",)
    batched = True

    def __init__(self, c, k=100.0):
        self.c, self.k = np.asarray(c, dtype=float), k

    def take(self, idx):
        return BatchBounce(self.c[idx], self.k)

    def force(self, x):
        y = x[:, 0]
        d = np.abs(y) - self.c
        return np.where(d > 0, -self.k * d * np.sign(y), 0.0)

    def rhs(self, t, x, u):
        return np.stack([x[:, 1], self.force(x) + u[:, 0]], axis=1)

    def switching(self, x):
        return np.abs(x[:, 0]) - self.c

    def outputs(self, x, u):
        return {"wall_force": self.force(x)}


class BatchOscillator(Oscillator):
    """The same arithmetic on a sample axis (:class:`Oscillator` is scalar-only: 1-D arrays)."""

    batched = True

    def rhs(self, t, x, u):
        return np.stack([x[:, 1], -2 * self.zeta * self.om * x[:, 1] - self.om ** 2 * (x[:, 0] - u[:, 0])], axis=1)


class Unstable:
    """x' = A x + B u with eigenvalues 2 and -1 (scalar-only); the product written out, no BLAS."""

    state_names, input_names = ("x0", "x1"), ("u0",)

    def rhs(self, t, x, u):
        return np.array([x[0] + x[1], 2.0 * x[0] + u[0]])


def _same(a, b):
    return np.array_equal(np.asarray(a), np.asarray(b))


# ---------------------------------------------------------------- batch composition

N_RUNS = 24


def _batch_case(rows):
    """A batch with everything per run: clearance, deflection limit, gain, bounds (some runs
    diverge), noise streams (global indices), under continuous control with kinks located."""
    rng = np.random.default_rng(3)
    c = rng.uniform(0.3, 0.6, N_RUNS)
    lim = rng.uniform(0.4, 1.2, N_RUNS)
    K = np.zeros((N_RUNS, 1, 2))
    K[:, 0, 0], K[:, 0, 1] = rng.uniform(-2.0, 4.0, N_RUNS), rng.uniform(-0.5, 1.0, N_RUNS)
    x0 = np.column_stack([rng.uniform(-0.2, 0.2, N_RUNS), rng.uniform(0.5, 1.5, N_RUNS)])
    bound = np.column_stack([np.where(np.arange(N_RUNS) % 7 == 3, 0.55, 50.0), np.full(N_RUNS, 50.0)])
    rows = np.asarray(rows)
    spec = SimulationSpec(t_end=3.0, dt=4e-3, noise_std=0.01, seed=11, divergence_limit=bound[rows],
                          actuators=(Actuator(deflection_limit=lim[rows]),))
    policy = linear_state_feedback(K[rows], np.zeros(2), np.zeros(1))
    return simulate_closed_loop(BatchBounce(c[rows]), x0[rows], policy, spec, index=rows)


@pytest.fixture(scope="module")
def whole():
    return _batch_case(np.arange(N_RUNS))


@pytest.mark.parametrize("size", [1, 5])
def test_batch_bits_do_not_depend_on_the_batch(whole, size):
    r = whole
    assert r.stopped.any() and not r.stopped.all()   # some runs diverge (bound 0.55 on y), others not
    assert sum(len(e) for e in r.events["switching"]) > 20   # contacts, located per run
    assert any(s.position_time.max() > 0 for s in r.saturation)   # the limits are reached
    for start in range(0, N_RUNS, size):
        rows = np.arange(start, min(start + size, N_RUNS))
        part = _batch_case(rows)
        T = min(part.t.size, r.t.size)
        common = T if part.t.size == r.t.size else T - 1   # a batch that all stopped ends with its stop
        assert _same(part.t[:common], r.t[:common])
        for name in ("x", "u", "u_command"):
            assert _same(getattr(part, name)[:, :common], getattr(r, name)[rows, :common]), name
        assert _same(part.outputs["wall_force"][:, :common], r.outputs["wall_force"][rows, :common])
        assert _same(part.stopped, r.stopped[rows]) and _same(part.t_stop, r.t_stop[rows])
        assert part.message == tuple(r.message[i] for i in rows)
        for k in ("switching", "switching_sign", "position_saturation"):
            assert part.events[k] == tuple(r.events[k][i] for i in rows), k
        assert _same(part.saturation[0].position_time, r.saturation[0].position_time[rows])
        assert _same(part.info["n_steps"], r.info["n_steps"][rows])
        assert _same(part.info["switching_positive_time"], r.info["switching_positive_time"][rows])


def test_stopped_runs_are_frozen_and_the_others_go_on(whole):
    r = whole
    for i in np.flatnonzero(r.stopped):
        assert "exceeded the divergence limit" in r.message[i] and "'y'" in r.message[i]
        after = r.t >= r.t_stop[i]
        # the run holds the state that exceeded its bound (0.55), from its stop time on
        assert np.all(r.x[i, after] == r.x[i, after][0]) and abs(r.x[i, after][0, 0]) > 0.55
        assert r.t_stop[i] < 3.0 and r.run(i).stopped
    done = ~r.stopped
    assert np.all(r.t_stop[done] == 3.0) and all(r.message[i] == "completed" for i in np.flatnonzero(done))
    assert r.t[-1] == 3.0 and np.all(np.isfinite(r.x))


# ---------------------------------------------------------------- a run of a batch is the single run

def test_run_of_a_batch_equals_its_single_run():
    """Scalar-only model and policy: the adapter calls them run by run; the batched policy's row and
    column products are the same floating-point operations: identical bits."""
    K = np.array([[3.0, 1.5]])
    acts = (Actuator(deflection_limit=0.5, rate_limit=4.0, time_constant=0.02),)
    spec = SimulationSpec(t_end=3.0, dt=1e-3, actuators=acts)
    x0 = np.array([[0.05, 0.0], [0.2, -0.1], [-0.3, 0.4]])
    batch = simulate_closed_loop(Unstable(), x0, linear_state_feedback(K, [0, 0], [0.0]), spec)
    assert isinstance(batch, TimeResponse) and batch.n_runs == 3 and batch.x.shape == (3, batch.t.size, 2)
    for i in range(3):
        one = simulate_closed_loop(Unstable(), x0[i], linear_state_feedback(K, [0, 0], [0.0]), spec)
        assert _same(one.t, batch.t) and _same(one.x, batch.x[i]) and _same(one.u, batch.u[i])
        assert one.saturation[0] == batch.run(i).saturation[0]
        assert one.events == batch.run(i).events
        assert one.info["n_steps"] == batch.info["n_steps"][i]


def test_scalar_and_batched_models_agree_bit_for_bit():
    spec = SimulationSpec(t_end=5.0, dt=1e-2, control_period=0.05, actuators=(Actuator(deflection_limit=0.3),))
    x0 = np.array([[1.0, 0.0], [0.5, 0.5], [-0.2, 1.0], [0.0, 0.0]])
    policy = linear_state_feedback([[0.5, 0.2]], [0.0, 0.0], [0.1])
    a = simulate_closed_loop(Oscillator(), x0, policy, spec)
    b = simulate_closed_loop(BatchOscillator(), x0, policy, spec)
    assert _same(a.x, b.x) and _same(a.u, b.u) and a.info["n_steps"].tolist() == b.info["n_steps"].tolist()


def test_single_run_keeps_its_noise_stream_and_a_batch_uses_one_per_index():
    spec = SimulationSpec(t_end=1.0, dt=1e-2, control_period=1e-2, noise_std=0.1, seed=5)
    K = [[1.0, 0.5]]
    pol = linear_state_feedback(K, [0.0, 0.0], [0.0])
    one = simulate_closed_loop(Oscillator(), [1.0, 0.0], pol, spec)
    # the single run draws from SeedSequence(seed): its first command is -K (x0 + noise)
    eta = 0.1 * np.random.default_rng(np.random.SeedSequence(5)).standard_normal(2)
    assert one.u_command[0, 0] == pytest.approx(-(1.0 + eta[0]) - 0.5 * eta[1], rel=1e-14)
    batch = simulate_closed_loop(Oscillator(), [[1.0, 0.0]] * 3, pol, spec, index=[7, 8, 9])
    for k, i in enumerate((7, 8, 9)):
        eta = 0.1 * np.random.default_rng(np.random.SeedSequence(5, spawn_key=(i,))).standard_normal(2)
        assert batch.u_command[k, 0, 0] == pytest.approx(-(1.0 + eta[0]) - 0.5 * eta[1], rel=1e-14)
    assert not _same(batch.x[0], batch.x[1])   # different streams, different runs
    again = simulate_closed_loop(Oscillator(), [[1.0, 0.0]], pol, spec, index=[8])
    assert _same(again.x[0], batch.x[1])   # the stream depends on the index only


# ---------------------------------------------------------------- per-run events and kinks

def test_per_run_contacts_match_the_closed_form():
    c = np.array([0.3, 0.5, 0.7])
    r = simulate_closed_loop(BatchBounce(c), np.column_stack([np.zeros(3), np.ones(3)]), zero_policy(1),
                             SimulationSpec(t_end=3.0, dt=1e-3))
    tc = math.pi / 10   # half a wall oscillation, sqrt(k) = 10
    for i, ci in enumerate(c):
        # from (0, 1): contact at c, release tc later, back through 0 to -c after 2 c more, ...
        ref = [ci, ci + tc, 3 * ci + tc, 3 * ci + 2 * tc]
        # RK4 state error ~1e-11 at dt = 1e-3 (slope 1 m/s): the located times to 1e-9
        assert np.allclose(r.events["switching"][i][:4], ref, rtol=0, atol=1e-9)
        assert r.events["switching_sign"][i][:2] == (1, -1)
        on = sum(b - a for a, b in zip(r.events["switching"][i][::2], r.events["switching"][i][1::2]))
        assert r.info["switching_positive_time"][i] == pytest.approx(on, abs=1e-12)   # from the events


def _saturating_loop(dt, locate):
    """The unstable plant under u = sat(-K x) (poles -2, -3 when unsaturated) with continuous
    control: the command leaves its limit inside a step."""
    spec = SimulationSpec(t_end=2.0, dt=dt, actuators=(Actuator(deflection_limit=0.6),), locate_kinks=locate)
    return simulate_closed_loop(Unstable(), [0.1, 0.0], linear_state_feedback([[14.0, 6.0]], [0, 0], [0.0]), spec)


def _saturating_reference():
    """DOP853 at 1e-13 in two smooth pieces, restarted where the command leaves the limit."""
    def sat(t, x):
        return [x[0] + x[1], 2.0 * x[0] - 0.6]

    def free(t, x):
        return [x[0] + x[1], 2.0 * x[0] - (14.0 * x[0] + 6.0 * x[1])]

    def leave(t, x):
        return 14.0 * x[0] + 6.0 * x[1] - 0.6
    leave.terminal = True
    a = solve_ivp(sat, (0.0, 2.0), [0.1, 0.0], method="DOP853", rtol=1e-13, atol=1e-15, events=leave)
    b = solve_ivp(free, (a.t[-1], 2.0), a.y[:, -1], method="DOP853", rtol=1e-13, atol=1e-15)
    return a.t[-1], b.y[:, -1]


def test_kinks_at_the_position_limit_are_located_for_fourth_order():
    t_kink, ref = _saturating_reference()
    err = {loc: [np.abs(_saturating_loop(dt, loc).x[-1] - ref).max() for dt in (0.04, 0.02, 0.01)]
           for loc in (True, False)}
    # located: the fourth order of RK4 (16 per halving; 12 leaves room for pre-asymptotic terms)
    assert err[True][0] / err[True][1] > 12 and err[True][1] / err[True][2] > 12
    # across an unlocated kink the local error is O(h^2): measured 2.5e-7 against 1.8e-11 at dt = 0.01
    assert err[False][2] > 1000 * err[True][2] and err[False][1] / err[False][2] < 8
    # the saturated interval ends at the located crossing (RK4 state error ~1e-11 at dt = 0.01)
    r = _saturating_loop(0.01, True)
    (start, end), = r.events["position_saturation"]["u0"]
    assert start == 0.0 and end == pytest.approx(t_kink, abs=1e-8)
    assert r.saturation[0].position_time == pytest.approx(t_kink, abs=1e-8)
    # not located: resolved to the step only
    (_, end), = _saturating_loop(0.01, False).events["position_saturation"]["u0"]
    assert end == pytest.approx(0.44, abs=1e-12)


def test_event_tolerance_is_a_speed_accuracy_trade():
    loose = SimulationSpec(t_end=3.0, dt=1e-3, event_tol=1e-3)
    tight = SimulationSpec(t_end=3.0, dt=1e-3)
    x0 = np.array([[0.0, 1.0]])
    a = simulate_closed_loop(BatchBounce([0.5]), x0, zero_policy(1), loose)
    b = simulate_closed_loop(BatchBounce([0.5]), x0, zero_policy(1), tight)
    # a kink crossed by tol h costs O((tol h)^2) locally: still far below the RK4 error here
    assert np.abs(a.x[0, -1] - b.x[0, -1]).max() < 1e-8
    assert np.allclose(a.events["switching"][0], b.events["switching"][0], rtol=0, atol=1e-3 * 1e-3)
    with pytest.raises(ValueError, match="event_tol"):
        SimulationSpec(t_end=1.0, dt=0.1, event_tol=0.0)


# ---------------------------------------------------------------- grid, delay, sample-and-hold

def test_growing_grid_nodes_and_refusal_with_actuator_states():
    spec = SimulationSpec(t_end=1.0, dt=1e-3, dt_growth=1.05, dt_max_factor=6.0, hold_steps=40)
    t = spec.nodes
    h = np.diff(t)
    assert t[0] == 0.0 and t[-1] == 1.0 and spec.n_grid == h.size < 1000 / 4
    assert np.allclose(h[:40], h[0]) and h.max() <= 6e-3 * (1 + 1e-12)
    assert np.all(h[1:] <= 1.05 * h[:-1] * (1 + 1e-12))
    assert _same(SimulationSpec(t_end=1.0, dt=0.3).nodes, step_nodes(1.0, 0.3))
    r = simulate_closed_loop(Oscillator(), [1.0, 0.0], zero_policy(1), spec)
    assert _same(r.t, t)   # every node recorded
    with pytest.raises(ValueError, match="growing grid"):
        SimulationSpec(t_end=1.0, dt=1e-3, dt_growth=1.05, dt_max_factor=6.0,
                       actuators=(Actuator(time_constant=0.01),))
    with pytest.raises(ValueError, match="dt_growth must be >= 1"):
        SimulationSpec(t_end=1.0, dt=1e-3, dt_growth=0.9)


def test_delay_model_in_a_batch_equals_its_single_runs():
    spec = SimulationSpec(t_end=3.0, dt=0.01, history=np.array([[1.0], [0.5], [-1.0]]))
    r = simulate_closed_loop(Delay(1.0), [[1.0], [0.5], [-1.0]], zero_policy(1), spec)
    for i, h in enumerate((1.0, 0.5, -1.0)):
        one = simulate_closed_loop(Delay(1.0), [h], zero_policy(1),
                                   SimulationSpec(t_end=3.0, dt=0.01, history=np.array([h])))
        assert _same(one.x, r.x[i])
    # linear in the history: the runs scale (method of steps, piecewise cubic: rounding only)
    assert np.allclose(r.x[1], 0.5 * r.x[0], rtol=0, atol=1e-14)


def test_sample_and_hold_per_run():
    spec = SimulationSpec(t_end=1.0, dt=0.004, control_period=0.1)
    calls = []

    class Counting:
        batched = True

        def __call__(self, t, x):
            calls.append((float(np.ravel(t)[0]), x.shape))
            return np.zeros((x.shape[0], 1))

    r = simulate_closed_loop(Oscillator(), [[1.0, 0.0], [0.0, 1.0]], Counting(), spec)
    # a batched policy sees the states of the runs at each sample instant, once
    assert [c[1] for c in calls] == [(2, 2)] * 11
    assert np.allclose([c[0] for c in calls], np.arange(11) * 0.1, rtol=0, atol=1e-12)
    assert r.u_command.shape == (2, r.t.size, 1)


# ---------------------------------------------------------------- policies and the contract

def test_gain_product_rows_do_not_depend_on_the_batch():
    rng = np.random.default_rng(0)
    K, dx = rng.normal(size=(2, 5)), rng.normal(size=(40, 5))
    full = gain_product(K, dx)
    assert np.allclose(full, dx @ K.T, rtol=1e-14, atol=1e-15)
    for i in (0, 17, 39):
        assert _same(gain_product(K, dx[i:i + 1]), full[i:i + 1])
    Kn = rng.normal(size=(40, 2, 5))
    per = gain_product(Kn, dx)
    assert _same(gain_product(Kn[5:9], dx[5:9]), per[5:9])
    p = linear_state_feedback(Kn, np.zeros(5), np.zeros((40, 2)))
    assert p.n_runs == 40 and _same(p.take([3, 4])(0.0, dx[3:5]), p(0.0, dx)[3:5])
    assert _same(p(0.0, dx)[0], -per[0])
    one = linear_state_feedback(K, np.zeros(5), np.zeros(2))
    assert _same(one(0.0, dx[0]), one(0.0, dx)[0])   # (n,) -> (m,) is the row of (N, n) -> (N, m)
    assert _same(constant_policy([[1.0], [2.0]])(0.0, np.zeros((2, 3))), [[1.0], [2.0]])


def test_batch_argument_errors():
    spec = SimulationSpec(t_end=1.0, dt=0.1)
    with pytest.raises(ValueError, match="policy holds data for 3 runs, x0 has 2"):
        simulate_closed_loop(Oscillator(), np.zeros((2, 2)),
                             linear_state_feedback(np.zeros((3, 1, 2)), [0, 0], [0.0]), spec)
    with pytest.raises(ValueError, match=r"u_trim must have one value per input"):
        simulate_closed_loop(Oscillator(), np.zeros((2, 2)), zero_policy(1), spec, u_trim=np.zeros((3, 1)))
    with pytest.raises(ValueError, match="index must be 2 integers"):
        simulate_closed_loop(Oscillator(), np.zeros((2, 2)), zero_policy(1), spec, index=[0])
    with pytest.raises(ValueError, match="per-run deflection_limit of input 0 has 3 values for 2 runs"):
        simulate_closed_loop(Oscillator(), np.zeros((2, 2)), zero_policy(1),
                             SimulationSpec(t_end=1.0, dt=0.1, actuators=(Actuator(deflection_limit=np.ones(3)),)))
    with pytest.raises(ValueError, match=r"divergence_limit per run must have shape \(2, 2\)"):
        simulate_closed_loop(Oscillator(), np.zeros((2, 2)), zero_policy(1),
                             SimulationSpec(t_end=1.0, dt=0.1, divergence_limit=np.ones((3, 2))))
    with pytest.raises(ValueError, match="deflection_limit per run"):
        Actuator(deflection_limit=np.array([0.1, -0.1]))


def test_a_run_that_cannot_start_stops_at_zero_and_the_batch_goes_on():
    acts = (Actuator(deflection_limit=np.array([0.5, 0.1]), time_constant=0.05),)
    spec = SimulationSpec(t_end=1.0, dt=0.01, actuators=acts)
    r = simulate_closed_loop(Oscillator(), np.zeros((2, 2)), zero_policy(1), spec, u_trim=[0.2])
    assert not r.stopped[0] and r.stopped[1] and r.t_stop[1] == 0.0
    assert "outside the deflection limit" in r.message[1] and r.t[-1] == 1.0


class NaNAfter:
    """A batched policy with per-run data (and ``take``): NaN for the flagged runs after t = 0.5 s."""

    batched = True

    def __init__(self, flag):
        self.flag = np.asarray(flag, dtype=bool)

    def take(self, idx):
        return NaNAfter(self.flag[idx])

    def __call__(self, t, x):
        late = np.broadcast_to(np.asarray(t) > 0.5, (x.shape[0],)) & self.flag
        return np.where(late[:, None], np.nan, -0.5 * x[:, :1])


@pytest.mark.parametrize("period, match", [(0.1, "the policy returned a non-finite command at t = 0.6 s"),
                                           (None, "non-finite value in state 'w' during the step from t = 0.5")])
def test_a_run_with_a_non_finite_command_stops_alone(period, match):
    spec = SimulationSpec(t_end=1.0, dt=0.01, control_period=period)
    r = simulate_closed_loop(BatchOscillator(), [[1.0, 0.0], [1.0, 0.0], [0.5, 0.0]],
                             NaNAfter([False, True, False]), spec)
    assert r.stopped.tolist() == [False, True, False] and r.message[1].startswith(match)
    assert np.all(np.isfinite(r.x)) and np.all(np.isfinite(r.u_command)) and r.t[-1] == 1.0
    assert _same(r.x[0, r.t <= r.t_stop[1]], r.x[1, r.t <= r.t_stop[1]])   # identical until it stopped

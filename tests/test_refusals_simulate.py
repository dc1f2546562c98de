"""The refusals of :mod:`supercav.simulate` checked as whole messages, one small bad input each:

- the closed-loop specifications (:mod:`supercav.simulate.closedloop.spec`): the initial offsets, the
  actuator's limits and lag (scalars and per-run arrays), every field of :class:`SimulationSpec`;
- the policies (:mod:`.policies`), the integrator's checks of the model, ``x0``, ``u_trim``, ``index``,
  the delay history and the actuators against the model (:mod:`.integrate`, :mod:`._history`), what a
  model or a policy returns (:mod:`._plant`, :mod:`._record`), and the reasons a run stops (divergence, a
  non-finite state, command, output or switching value: :mod:`._stepping`, :mod:`.integrate`);
- the limit-cycle search (:mod:`.limitcycle`): its argument checks and the reasons it gives no orbit;
- the step metrics (:mod:`supercav.simulate.metrics`), :class:`TimeResponse` and the exact linear
  responses (:mod:`supercav.simulate.linear`).

Why whole messages: the message is the user-facing behaviour (the project's rule: one line naming the
field, the value, the unit and what is allowed), and a partial ``match`` lets a mutated text pass (a
literal wrapped as ``"XX...XX"``, upper-cased, or a helper's argument replaced by None still contains the
fragment).  Each case compares ``str(err)`` with the exact text and checks the exception's exact type.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from supercav.simulate.closedloop import (Actuator, SaturationSummary, SimulationSpec, constant_policy,
                                          detect_limit_cycle, find_limit_cycle, linear_state_feedback,
                                          simulate_closed_loop, zero_policy)
from supercav.simulate.closedloop.spec import check_initial
from supercav.simulate.linear import first_crossing, step_response
from supercav.simulate.metrics import exact_step_info, step_info
from supercav.simulate.response import TimeResponse


# -- tiny models ----------------------------------------------------------------------------------

class _Decay:
    """x' = -x + u."""

    state_names, input_names = ("x",), ("u",)

    def rhs(self, t, x, u):
        return -x + u


class _Two:
    """Two states, two inputs (the names of the pitch plane): x' = -x + u."""

    state_names, input_names = ("w", "q"), ("delta_c", "delta_f")

    def rhs(self, t, x, u):
        return -x + u


class _ThreeDerivatives:
    """Two states, one input, a right-hand side of three values (one too many)."""

    state_names, input_names = ("w", "q"), ("u",)

    def rhs(self, t, x, u):
        return np.zeros(3)


class _ThreeDerivativesBatched(_ThreeDerivatives):
    batched = True

    def rhs(self, t, x, u):
        return np.zeros((x.shape[0], 3))


class _Delayed:
    """x' = -x(t - 0.1) + u."""

    state_names, input_names = ("x",), ("u",)
    delay = 0.1

    def rhs_delayed(self, t, x, u, xd):
        return -xd + u


class _NegativeDelay(_Decay):
    delay = -0.5


class _DelayWithoutRhsDelayed(_Decay):
    delay = 0.1


class _NoRhs:
    state_names, input_names = ("x",), ("u",)


class _NoStateNames:
    input_names = ("u",)

    def rhs(self, t, x, u):
        return -x


class _RenamedOutput(_Decay):
    """An output whose name changes once x decays below 0.5."""

    def outputs(self, x, u):
        return {"force": 0.0} if x[0] > 0.5 else {"planing_force": 0.0}


class _BlowsUp:
    """The second state's derivative turns infinite from t = 0.25 s."""

    state_names, input_names = ("x", "y"), ("u",)

    def rhs(self, t, x, u):
        return np.array([0.0, np.inf if t >= 0.25 else 0.0])


class _Ramp:
    """x' = 10: x passes 2.5 in the step that ends at t = 0.3 s."""

    state_names, input_names = ("x",), ("u",)

    def rhs(self, t, x, u):
        return np.array([10.0])


class _NanOutput(_Decay):
    def outputs(self, x, u):
        return {"planing_force": np.nan if x[0] < 0.5 else 0.0}


class _NanSwitching(_Decay):
    def switching(self, x):
        return np.nan if x[0] < 0.5 else 1.0


def _nan_from_half(t, x):
    return np.array([np.nan]) if t >= 0.5 else np.array([0.0])


SPEC = SimulationSpec(t_end=1.0, dt=0.1)


def _sim(model, x0, policy, spec=SPEC, **kw):
    return lambda: simulate_closed_loop(model, x0, policy, spec, **kw)


def _spec(**kw):
    return lambda: SimulationSpec(t_end=1.0, dt=0.01, **kw)


def _case(id_, call, text, exc=ValueError):
    return pytest.param(call, exc, text, id=id_)


def _refused(call, exc, text):
    with pytest.raises(exc) as err:
        call()
    assert type(err.value) is exc
    assert str(err.value) == text


# -- simulate/closedloop/spec.py ------------------------------------------------------------------

SPEC_CASES = [
    # check_initial: the offsets of simulate and montecarlo --nonlinear
    _case("initial-string", lambda: check_initial("[simulation]", {"w": "0.5"}),
          "[simulation] initial offset of 'w' must be a number in [-1500, 1500] [m/s] (the speed of sound in "
          "water), got '0.5'"),
    _case("initial-theta-beyond-half-turn", lambda: check_initial("[simulation]", {"theta": 4.0}),
          "[simulation] initial offset of 'theta' must be a number in [-3.14159, 3.14159] [rad] (a half "
          "turn), got 4.0"),
    _case("initial-nan-pitch-rate", lambda: check_initial("[simulation]", {"q": math.nan}),
          "[simulation] initial offset of 'q' must be a number in [-10000, 10000] [rad/s] (a pitch rate of "
          "1600 turns per second), got nan"),
    _case("initial-bool-pairs", lambda: check_initial("[simulation]", [("u", True)]),
          "[simulation] initial offset of 'u' must be a number in [-1500, 1500] [m/s] (the speed of sound in "
          "water), got True"),
    _case("initial-depth", lambda: check_initial("[simulation]", {"z": -2e4}),
          "[simulation] initial offset of 'z' must be a number in [-10000, 10000] [m] (deeper than any "
          "ocean), got -20000.0"),
    _case("initial-other-state", lambda: check_initial("[simulation]", {"alpha": 2e6}),
          "[simulation] initial offset of 'alpha' must be a number in [-1e+06, 1e+06] [state units] (far "
          "from any trim), got 2000000.0"),
    _case("initial-long-value-cut", lambda: check_initial("[simulation]", {"w": "x" * 100}),
          "[simulation] initial offset of 'w' must be a number in [-1500, 1500] [m/s] (the speed of sound in "
          "water), got '" + "x" * 59 + "..."),
    _case("initial-long-name-cut", lambda: check_initial("[simulation]", {"s" * 80: math.inf}),
          "[simulation] initial offset of '" + "s" * 60 + "' must be a number in [-1e+06, 1e+06] "
          "[state units] (far from any trim), got inf"),
    # Actuator
    _case("actuator-deflection-zero", lambda: Actuator(deflection_limit=0.0),
          "Actuator.deflection_limit must be > 0 [rad] or None (None = unlimited), got 0.0: a limit of zero "
          "would lock the actuator; a negative limit has no meaning"),
    _case("actuator-rate-negative", lambda: Actuator(rate_limit=-5.0),
          "Actuator.rate_limit must be > 0 [rad/s] or None (None = unlimited), got -5.0: a limit of zero "
          "would lock the actuator; a negative limit has no meaning"),
    _case("actuator-rate-string", lambda: Actuator(rate_limit="fast"),
          "Actuator.rate_limit must be a finite number > 0 [rad/s], an array (N,) of them or None (None = "
          "unlimited), got 'fast'"),
    _case("actuator-rate-bool", lambda: Actuator(rate_limit=True),
          "Actuator.rate_limit must be a finite number > 0 [rad/s], an array (N,) of them or None (None = "
          "unlimited), got True"),
    _case("actuator-deflection-nan", lambda: Actuator(deflection_limit=math.nan),
          "Actuator.deflection_limit must be a finite number > 0 [rad], an array (N,) of them or None "
          "(None = unlimited), got nan"),
    _case("actuator-deflection-per-run-negative", lambda: Actuator(deflection_limit=np.array([0.3, -0.1])),
          "Actuator.deflection_limit per run must be a non-empty array of finite values > 0 [rad] (None = "
          "unlimited), got array([ 0.3, -0.1])"),
    _case("actuator-deflection-per-run-nan", lambda: Actuator(deflection_limit=np.array([np.nan])),
          "Actuator.deflection_limit per run must be a non-empty array of finite values > 0 [rad] (None = "
          "unlimited), got array([nan])"),
    _case("actuator-rate-per-run-empty", lambda: Actuator(rate_limit=np.array([])),
          "Actuator.rate_limit per run must be a non-empty array of finite values > 0 [rad/s] (None = "
          "unlimited), got array([], dtype=float64)"),
    _case("actuator-deflection-2d", lambda: Actuator(deflection_limit=np.ones((2, 2))),
          "Actuator.deflection_limit must be a finite number > 0 [rad], an array (N,) of them or None (None = "
          "unlimited), got array([[1., 1.], [1., 1.]])"),
    _case("actuator-lag-2d", lambda: Actuator(time_constant=np.full((2, 2), 0.01)),
          "Actuator.time_constant must be a number >= 0 [s] or an array (N,) of lags > 0, one per run, got "
          "array([[0.01, 0.01], [0.01, 0.01]])"),
    _case("actuator-lag-negative", lambda: Actuator(time_constant=-0.01),
          "Actuator.time_constant must be >= 0 [s], got -0.01"),
    _case("actuator-lag-string", lambda: Actuator(time_constant="0.01"),
          "Actuator.time_constant must be a real number [s], got '0.01'"),
    _case("actuator-lag-none", lambda: Actuator(time_constant=None),
          "Actuator.time_constant must be a real number [s], got None"),
    _case("actuator-lag-inf", lambda: Actuator(time_constant=math.inf),
          "Actuator.time_constant must be finite [s], got inf"),
    _case("actuator-lag-per-run-zero", lambda: Actuator(time_constant=np.array([0.01, 0.0])),
          "Actuator.time_constant per run must be a non-empty array of finite values > 0 [s] (one lag > 0 "
          "per run), got array([0.01, 0. ])"),  # brief() keeps one space
    # SimulationSpec
    _case("spec-t_end-zero", lambda: SimulationSpec(t_end=0.0, dt=0.01),
          "SimulationSpec.t_end must be > 0 [s], got 0.0"),
    _case("spec-t_end-string", lambda: SimulationSpec(t_end="1 s", dt=0.01),
          "SimulationSpec.t_end must be a real number [s], got '1 s'"),
    _case("spec-dt-negative", lambda: SimulationSpec(t_end=1.0, dt=-0.01),
          "SimulationSpec.dt must be > 0 [s], got -0.01"),
    _case("spec-dt-nan", lambda: SimulationSpec(t_end=1.0, dt=math.nan),
          "SimulationSpec.dt must be finite [s], got nan"),
    _case("spec-dt-beyond-t_end", lambda: SimulationSpec(t_end=1.0, dt=2.0),
          "SimulationSpec.dt must be <= t_end = 1 [s], got 2"),
    _case("spec-period-zero", _spec(control_period=0.0),
          "SimulationSpec.control_period must be > 0 [s], got 0.0"),
    _case("spec-period-beyond-t_end", _spec(control_period=1.5),
          "SimulationSpec.control_period must be <= t_end = 1 [s] (or None for continuous control), got 1.5: "
          "the controller would never update after t = 0"),
    _case("spec-actuator-a-number", _spec(actuators=(Actuator(), 0.35)),
          "SimulationSpec.actuators[1] must be an Actuator, got 0.35"),
    _case("spec-noise-string", _spec(noise_std="0.01"),
          "SimulationSpec.noise_std must be a number or a 1-D sequence [state units], got '0.01'"),
    _case("spec-noise-nested", _spec(noise_std=[[0.01, 0.02]]),
          "SimulationSpec.noise_std must be a number or a 1-D sequence [state units], got [[0.01, 0.02]]"),
    _case("spec-noise-negative", _spec(noise_std=(0.01, -0.02)),
          "SimulationSpec.noise_std must be finite and >= 0 [state units], got (0.01, -0.02)"),
    _case("spec-noise-nan", _spec(noise_std=math.nan),
          "SimulationSpec.noise_std must be finite and >= 0 [state units], got nan"),
    _case("spec-divergence-zero", _spec(divergence_limit=0.0),
          "SimulationSpec.divergence_limit must be finite and > 0 [state units], got 0.0"),
    _case("spec-divergence-none", _spec(divergence_limit=None),
          "SimulationSpec.divergence_limit must be finite and > 0 [state units], got None"),
    _case("spec-divergence-3d", _spec(divergence_limit=[[[1.0]]]),
          "SimulationSpec.divergence_limit must be a number or a 1-D sequence or a 2-D array (N, n) [state "
          "units], got [[[1.0]]]"),
    _case("spec-seed-negative", _spec(seed=-1), "SimulationSpec.seed must be an integer >= 0, got -1"),
    _case("spec-seed-float", _spec(seed=1.5), "SimulationSpec.seed must be an integer >= 0, got 1.5"),
    _case("spec-seed-bool", _spec(seed=True), "SimulationSpec.seed must be an integer >= 0, got True"),
    _case("spec-record-every-zero", _spec(record_every=0),
          "SimulationSpec.record_every must be an integer >= 1, got 0"),
    _case("spec-hold-steps-negative", _spec(hold_steps=-1),
          "SimulationSpec.hold_steps must be an integer >= 0, got -1"),
    _case("spec-history-3d", _spec(history=np.zeros((1, 1, 2))),
          "SimulationSpec.history must be a finite state array (n,) or (N, n) or a callable h(t) -> x, got "
          "array([[[0., 0.]]])"),
    _case("spec-history-nan", _spec(history=[0.0, math.nan]),
          "SimulationSpec.history must be a finite state array (n,) or (N, n) or a callable h(t) -> x, got "
          "[0.0, nan]"),
    _case("spec-growth-below-one", _spec(dt_growth=0.9),
          "SimulationSpec.dt_growth must be >= 1 [-], got 0.9"),
    _case("spec-growth-string", _spec(dt_growth="1.05"),
          "SimulationSpec.dt_growth must be a real number [-], got '1.05'"),
    _case("spec-max-factor-nan", _spec(dt_max_factor=math.nan),
          "SimulationSpec.dt_max_factor must be finite [-], got nan"),
    _case("spec-max-factor-below-one", _spec(dt_max_factor=0.5),
          "SimulationSpec.dt_max_factor must be >= 1 [-], got 0.5"),
    _case("spec-locate-kinks-string", _spec(locate_kinks="yes"),
          "SimulationSpec.locate_kinks must be True or False, got 'yes'"),
    _case("spec-event-tol-half", _spec(event_tol=0.5),
          "SimulationSpec.event_tol must be in (0, 0.5) [fraction of a step], got 0.5"),
    _case("spec-event-tol-zero", _spec(event_tol=0.0),
          "SimulationSpec.event_tol must be in (0, 0.5) [fraction of a step], got 0.0"),
    _case("spec-event-tol-nan", _spec(event_tol=math.nan),
          "SimulationSpec.event_tol must be finite [-], got nan"),
    _case("spec-growing-grid-with-lag",
          _spec(dt_growth=1.05, dt_max_factor=6.0, actuators=(Actuator(time_constant=0.02),)),
          "SimulationSpec: a growing grid (dt_growth, dt_max_factor > 1) needs actuators without lag or rate "
          "limit: the explicit step must stay below every time constant, use equal steps"),
    _case("spec-growing-grid-with-rate-limit",
          _spec(dt_growth=1.05, dt_max_factor=6.0, actuators=(Actuator(rate_limit=5.0),)),
          "SimulationSpec: a growing grid (dt_growth, dt_max_factor > 1) needs actuators without lag or rate "
          "limit: the explicit step must stay below every time constant, use equal steps"),
    _case("saturation-run-of-single", lambda: SaturationSummary("delta_c", 0.0, 0.0, (), ()).run(0),
          "run(i) needs a summary of N runs; this is a single run"),
]


@pytest.mark.parametrize("call, exc, text", SPEC_CASES)
def test_spec_refusals(call, exc, text):
    _refused(call, exc, text)


# -- simulate/closedloop/policies.py --------------------------------------------------------------

POLICY_CASES = [
    _case("gain-complex", lambda: linear_state_feedback([[1j, 0.0]], [0.0, 0.0], [0.0]),
          "K must be real, got complex values"),
    _case("gain-nan", lambda: linear_state_feedback([[np.nan, 0.0]], [0.0, 0.0], [0.0]),
          "K contains NaN or inf"),
    _case("gain-4d", lambda: linear_state_feedback(np.zeros((1, 1, 1, 2)), [0.0, 0.0], [0.0]),
          "K must be a 2-D gain matrix (inputs x states) or one per run (N x inputs x states), got shape "
          "(1, 1, 1, 2)"),
    _case("trim-state-3d", lambda: linear_state_feedback([[1.0, 0.0]], np.zeros((1, 1, 2)), [0.0]),
          "x_trim must have shape (n,) or (N, n) and u_trim (m,) or (N, m), got (1, 1, 2) and (1,)"),
    _case("trim-state-inf", lambda: linear_state_feedback([[1.0, 0.0]], [0.0, np.inf], [0.0]),
          "x_trim contains NaN or inf"),
    _case("trim-input-complex", lambda: linear_state_feedback([[1.0, 0.0]], [0.0, 0.0], [0.1j]),
          "u_trim must be real, got complex values"),
    _case("gain-shape", lambda: linear_state_feedback([[1.0, 0.0, 0.0]], [0.0, 0.0], [0.0]),
          "K must have shape (len(u_trim), len(x_trim)) = (1, 2), got (1, 3)"),
    _case("gain-runs", lambda: linear_state_feedback(np.zeros((3, 1, 2)), np.zeros((2, 2)), [0.0]),
          "K, x_trim and u_trim give different numbers of runs: [2, 3]"),
    _case("constant-3d", lambda: constant_policy(np.zeros((1, 1, 2))),
          "u must have shape (m,) or (N, m), got (1, 1, 2)"),
    _case("constant-nan", lambda: constant_policy([0.0, np.nan]), "u contains NaN or inf"),
    _case("zero-inputs", lambda: zero_policy(0), "n_inputs must be an integer >= 1, got 0"),
    _case("zero-bool", lambda: zero_policy(True), "n_inputs must be an integer >= 1, got True"),
    _case("zero-float", lambda: zero_policy(2.0), "n_inputs must be an integer >= 1, got 2.0"),
]


@pytest.mark.parametrize("call, exc, text", POLICY_CASES)
def test_policy_refusals(call, exc, text):
    _refused(call, exc, text)


# -- simulate/closedloop/integrate.py, _history.py, _plant.py, _record.py -------------------------

LAGGED_DELTA_F = (Actuator(), Actuator(time_constant=0.05))
LIMITED_DELTA_F = (Actuator(), Actuator(deflection_limit=0.35, rate_limit=5.0))

INTEGRATE_CASES = [
    _case("spec-a-dict", _sim(_Decay(), [1.0], zero_policy(1), {"t_end": 1.0, "dt": 0.1}),
          "spec must be a SimulationSpec", TypeError),
    _case("policy-an-array", _sim(_Decay(), [1.0], [0.0]),
          "policy must be a callable policy(t, x_measured) -> u_command", TypeError),
    _case("model-without-state-names", _sim(_NoStateNames(), [1.0], zero_policy(1)),
          "the model must have 'state_names' (tuple of str)", TypeError),
    _case("model-negative-delay", _sim(_NegativeDelay(), [1.0], zero_policy(1)),
          "model.delay must be a finite number >= 0 [s] or None, got -0.5"),
    _case("model-delay-without-rhs_delayed", _sim(_DelayWithoutRhsDelayed(), [1.0], zero_policy(1)),
          "a model with a delay must provide rhs_delayed(t, x, u, x_delayed)", TypeError),
    _case("model-without-rhs", _sim(_NoRhs(), [1.0], zero_policy(1)),
          "the model must provide rhs(t, x, u) -> xdot", TypeError),
    _case("x0-length", _sim(_Two(), [1.0, 0.0, 0.0], zero_policy(2)),
          "x0 must have one value per state (2: w, q), got shape (3,)"),
    _case("x0-columns", _sim(_Two(), [[1.0], [2.0]], zero_policy(2)),
          "x0 must have one value per state (2: w, q) in each row, got shape (2, 1)"),
    _case("x0-3d", _sim(_Two(), np.zeros((1, 2, 2)), zero_policy(2)),
          "x0 must have shape (n,) for one run or (N, n) for N runs, got shape (1, 2, 2)"),
    _case("x0-no-runs", _sim(_Two(), np.zeros((0, 2)), zero_policy(2)),
          "x0 must have shape (n,) for one run or (N, n) for N runs, got shape (0, 2)"),
    _case("x0-nan", _sim(_Two(), [np.nan, 0.0], zero_policy(2)), "x0 contains NaN or inf"),
    _case("u_trim-length", _sim(_Two(), [0.1, 0.0], zero_policy(2), u_trim=[0.0]),
          "u_trim must have one value per input (2: delta_c, delta_f), got shape (1,)"),
    _case("u_trim-runs", _sim(_Two(), np.zeros((3, 2)), zero_policy(2), u_trim=np.zeros((2, 2))),
          "u_trim must have one value per input (2: delta_c, delta_f), or shape (3, 2), got shape (2, 2)"),
    _case("u_trim-nan", _sim(_Two(), [0.1, 0.0], zero_policy(2), u_trim=[np.nan, 0.0]),
          "u_trim contains NaN or inf"),
    _case("index-negative", _sim(_Two(), np.zeros((2, 2)), zero_policy(2), index=[0, -1]),
          "index must be 2 integers >= 0 (one per run), got array([ 0, -1])"),
    _case("index-floats", _sim(_Two(), np.zeros((2, 2)), zero_policy(2), index=[0.0, 1.0]),
          "index must be 2 integers >= 0 (one per run), got array([0., 1.])"),
    _case("policy-runs", _sim(_Two(), np.zeros((2, 2)), constant_policy(np.zeros((3, 2)))),
          "the policy holds data for 3 runs, x0 has 2"),
    _case("divergence-per-run-shape",
          _sim(_Two(), np.zeros((2, 2)), zero_policy(2),
               SimulationSpec(1.0, 0.1, divergence_limit=np.ones((3, 2)))),
          "SimulationSpec.divergence_limit per run must have shape (2, 2), got (3, 2)"),
    _case("divergence-per-state-length",
          _sim(_Two(), [0.0, 0.0], zero_policy(2),
               SimulationSpec(1.0, 0.1, divergence_limit=(1.0, 2.0, 3.0))),
          "SimulationSpec.divergence_limit must be a scalar or have one value per state (2), got 3"),
    _case("noise-per-state-length",
          _sim(_Two(), [0.0, 0.0], zero_policy(2), SimulationSpec(1.0, 0.1, noise_std=(0.1, 0.1, 0.1))),
          "SimulationSpec.noise_std must be a scalar or have one value per state (2), got 3"),
    _case("history-without-delay",
          _sim(_Decay(), [1.0], zero_policy(1), SimulationSpec(1.0, 0.1, history=[0.0])),
          "SimulationSpec.history is set but the model has no delay"),
    _case("delay-without-history", _sim(_Delayed(), [1.0], zero_policy(1)),
          "the model has a delay of 0.1 s: SimulationSpec.history must give the state for t < 0 (a constant "
          "array of one value per state or a callable h(t) -> x)"),
    _case("dt-beyond-delay", _sim(_Delayed(), [1.0], zero_policy(1), SimulationSpec(1.0, 0.2, history=[1.0])),
          "SimulationSpec.dt = 0.2 s must be <= the model delay 0.1 s (the delayed state must lie in the "
          "computed past)"),
    _case("history-per-run-shape",
          _sim(_Delayed(), [[1.0], [2.0]], zero_policy(1),
               SimulationSpec(1.0, 0.05, history=np.ones((3, 1)))),
          "SimulationSpec.history per run must have shape (2, 1), got (3, 1)"),
    _case("history-length",
          _sim(_Delayed(), [1.0], zero_policy(1), SimulationSpec(1.0, 0.05, history=[1.0, 2.0])),
          "SimulationSpec.history must have shape (1,) (one value per state), got (2,)"),
    _case("history-callable-length",
          _sim(_Delayed(), [1.0], zero_policy(1), SimulationSpec(1.0, 0.05, history=lambda t: [1.0, 2.0])),
          "SimulationSpec.history(t) must return a finite array of shape (1,) for t < 0, got array([1., 2.]) "
          "at t = -0.1 s"),
    _case("history-callable-nan",
          _sim(_Delayed(), [1.0], zero_policy(1), SimulationSpec(1.0, 0.05, history=lambda t: [math.nan])),
          "SimulationSpec.history(t) must return a finite array of shape (1,) for t < 0, got array([nan]) "
          "at t = -0.1 s"),
    _case("actuator-count",
          _sim(_Two(), [0.0, 0.0], zero_policy(2), SimulationSpec(1.0, 0.1, actuators=(Actuator(),))),
          "SimulationSpec.actuators must have one Actuator per input (2: delta_c, delta_f), got 1"),
    _case("dt-beyond-lag",
          _sim(_Two(), [0.0, 0.0], zero_policy(2), SimulationSpec(1.0, 0.1, actuators=LAGGED_DELTA_F)),
          "SimulationSpec.dt = 0.1 s exceeds the time constant 0.05 s of the actuator of 'delta_f': the "
          "explicit RK4 step must be <= every actuator time_constant"),
    _case("actuator-per-run-length",
          _sim(_Two(), np.zeros((2, 2)), zero_policy(2), SimulationSpec(1.0, 0.1, actuators=(
              Actuator(deflection_limit=np.array([0.3, 0.3, 0.3])), Actuator()))),
          "SimulationSpec.actuators: the per-run deflection_limit of input 0 has 3 values for 2 runs"),
    _case("x0-beyond-divergence-limit",
          _sim(_Two(), [0.0, 5.0], zero_policy(2), SimulationSpec(1.0, 0.1, divergence_limit=2.0)),
          "x0[1] = 5 (q) already exceeds the divergence limit 2"),
    _case("u_trim-beyond-deflection-limit",
          _sim(_Two(), [0.0, 0.0], zero_policy(2), SimulationSpec(1.0, 0.1, actuators=LIMITED_DELTA_F),
               u_trim=[0.0, 0.5]),
          "u_trim[1] = 0.5 rad (delta_f) lies outside the deflection limit +-0.35 rad of its actuator"),
    # what the model and the policy return (_plant.py), the outputs' names (_record.py)
    _case("rhs-shape-one-run", _sim(_ThreeDerivatives(), [0.0, 0.0], zero_policy(1)),
          "model rhs must return shape (2,) (one derivative per state), got (3,)"),
    _case("rhs-shape-run-by-run", _sim(_ThreeDerivatives(), np.zeros((2, 2)), zero_policy(1)),
          "model rhs must return shape (2,) (one derivative per state), got (3,)"),
    _case("rhs-shape-batched", _sim(_ThreeDerivativesBatched(), np.zeros((2, 2)), zero_policy(1)),
          "model rhs must return shape (2, 2) (runs x states), got (2, 3)"),
    _case("policy-shape-batched", _sim(_Two(), [0.0, 0.0], zero_policy(1)),
          "policy must return one command per input (2: delta_c, delta_f), got shape (1, 1) at t = 0 s"),
    _case("policy-shape-plain", _sim(_Two(), [0.0, 0.0], lambda t, x: [0.0, 0.0, 0.0]),
          "policy must return one command per input (2: delta_c, delta_f), got shape (3,) at t = 0 s"),
    _case("outputs-renamed", _sim(_RenamedOutput(), [1.0], zero_policy(1)),
          "model outputs changed their names from ('force',) to ('planing_force',)"),
]


@pytest.mark.parametrize("call, exc, text", INTEGRATE_CASES)
def test_integrate_refusals(call, exc, text):
    _refused(call, exc, text)


# -- why a run stops (_stepping.py; integrate.py for the runs of a batch that cannot start) -------

def _stop(id_, call, message, t_stop):
    return pytest.param(call, message, t_stop, id=id_)


STOP_CASES = [
    _stop("non-finite-state", _sim(_BlowsUp(), [0.0, 0.0], zero_policy(1)),
          "non-finite value in state 'y' during the step from t = 0.2 s: the run diverged", 0.2),
    _stop("divergence-limit",
          _sim(_Ramp(), [0.0], zero_policy(1), SimulationSpec(1.0, 0.1, divergence_limit=2.5)),
          "state 'x' = 3 exceeded the divergence limit 2.5 at t = 0.3 s: the run diverged and was "
          "stopped", 0.3),
    _stop("non-finite-output", _sim(_NanOutput(), [1.0], zero_policy(1)),
          "model output 'planing_force' is non-finite at t = 0.7 s: the run diverged", 0.7),
    _stop("non-finite-switching", _sim(_NanSwitching(), [1.0], zero_policy(1)),
          "model.switching returned a non-finite value at t = 0.7 s", 0.6),
    _stop("non-finite-command",
          _sim(_Decay(), [1.0], _nan_from_half, SimulationSpec(1.0, 0.1, control_period=0.25)),
          "the policy returned a non-finite command at t = 0.5 s", 0.5),
    _stop("non-finite-command-at-start", _sim(_Decay(), [1.0], lambda t, x: [math.nan]),
          "the policy returned a non-finite command at t = 0 s", 0.0),
]


@pytest.mark.parametrize("call, message, t_stop", STOP_CASES)
def test_the_reason_a_run_stops(call, message, t_stop):
    r = call()
    assert r.stopped is True
    assert r.message == message
    assert r.t_stop == pytest.approx(t_stop, rel=1e-12)


def test_the_runs_of_a_batch_that_cannot_start_say_why():
    lagged = SimulationSpec(1.0, 0.1, actuators=(Actuator(deflection_limit=0.35, time_constant=0.1),))
    r = simulate_closed_loop(_Decay(), [[0.0], [0.0]], zero_policy(1), lagged, u_trim=[[0.0], [0.5]])
    assert r.message == ("completed", "run 1: u_trim[1, 0] = 0.5 rad (u) lies outside the deflection limit "
                                      "+-0.35 rad of its actuator")
    limited = SimulationSpec(1.0, 0.1, divergence_limit=2.0)
    r = simulate_closed_loop(_Decay(), [[0.0], [5.0]], zero_policy(1), limited)
    assert r.message == ("completed", "run 1: x0[0] = 5 (x) already exceeds the divergence limit 2")
    assert r.stopped.tolist() == [False, True]


# -- simulate/closedloop/limitcycle.py ------------------------------------------------------------

T = np.linspace(0.0, 20.0, 2001)


def _response(w, **kw):
    return TimeResponse(t=T, x=np.column_stack([w, np.zeros_like(T)]), state_names=("w", "q"), **kw)


SINE = _response(np.sin(2 * np.pi * T))
FORCE = {"planing_force": np.zeros(T.size)}

LIMIT_CYCLE_CASES = [
    _case("result-a-dict", lambda: find_limit_cycle({"t": T}), "result must be a TimeResponse", TypeError),
    _case("result-of-n-runs",
          lambda: find_limit_cycle(TimeResponse(t=T, x=np.zeros((2, T.size, 2)), state_names=("w", "q"))),
          "find_limit_cycle needs a single run: use result.run(i) for run i of N runs"),
    _case("transient-one", lambda: find_limit_cycle(SINE, transient_fraction=1.0),
          "transient_fraction must be in [0, 1), got 1.0"),
    _case("transient-negative", lambda: find_limit_cycle(SINE, transient_fraction=-0.1),
          "transient_fraction must be in [0, 1), got -0.1"),
    _case("rtol-zero", lambda: find_limit_cycle(SINE, rtol=0.0), "rtol must be > 0, got 0.0"),
    _case("rtol-nan", lambda: find_limit_cycle(SINE, rtol=math.nan), "rtol must be > 0, got nan"),
    _case("detect-rtol-negative", lambda: detect_limit_cycle(SINE, rtol=-1.0), "rtol must be > 0, got -1.0"),
    _case("min-cycles-one", lambda: find_limit_cycle(SINE, min_cycles=1),
          "min_cycles must be an integer >= 2, got 1"),
    _case("min-cycles-fraction", lambda: find_limit_cycle(SINE, min_cycles=2.5),
          "min_cycles must be an integer >= 2, got 2.5"),
    _case("hysteresis-one", lambda: find_limit_cycle(SINE, hysteresis=1.0),
          "hysteresis must be in [0, 1), got 1.0"),
    _case("signal-unknown", lambda: find_limit_cycle(SINE, "theta"),
          "unknown signal 'theta': states are w, q; outputs are none"),
    _case("signal-unknown-with-outputs",
          lambda: find_limit_cycle(_response(np.sin(2 * np.pi * T), outputs=FORCE), "theta"),
          "unknown signal 'theta': states are w, q; outputs are planing_force"),
    _case("planing-output-without-outputs", lambda: find_limit_cycle(SINE, planing_output="planing_force"),
          "unknown planing output 'planing_force'; outputs are none (the model has no outputs method)"),
    _case("planing-output-unknown",
          lambda: find_limit_cycle(_response(np.sin(2 * np.pi * T), outputs={"immersion": np.zeros(T.size)}),
                                   planing_output="planing_force"),
          "unknown planing output 'planing_force'; outputs are immersion"),
]


@pytest.mark.parametrize("call, exc, text", LIMIT_CYCLE_CASES)
def test_limit_cycle_refusals(call, exc, text):
    _refused(call, exc, text)


STOPPED = "state 'w' = 30 exceeded the divergence limit 24.8 at t = 20 s: the run diverged and was stopped"


@pytest.mark.parametrize("response, reason", [
    pytest.param(_response(np.sin(2 * np.pi * T), stopped=True, message=STOPPED),
                 f"the run stopped before t_end ({STOPPED}): no periodic orbit", id="stopped"),
    pytest.param(_response(np.zeros(T.size)),
                 "'w' is constant over the tail (range 0): the response settled, no oscillation",
                 id="constant"),
    pytest.param(_response(T),
                 "'w' does not oscillate in the tail (t >= 10 s): the response settles or drifts without a "
                 "periodic orbit", id="drifting"),
    pytest.param(_response(np.sin(2 * np.pi * T / 4)),
                 "only 2 whole oscillation cycle(s) of 'w' in the tail (t >= 10 s); need 3: too few to judge a "
                 "periodic orbit (a longer run has more)", id="too-few-cycles"),
    pytest.param(_response(np.exp(-0.2 * T) * np.sin(2 * np.pi * T)),
                 "the cycle amplitude of 'w' drifts by 137% across 8 cycles (> rtol = 2%): a decaying "
                 "oscillation, not a periodic orbit", id="decaying"),
    pytest.param(_response(np.exp(0.2 * T) * np.sin(2 * np.pi * T)),
                 "the cycle amplitude of 'w' drifts by 156% across 9 cycles (> rtol = 2%): a growing "
                 "oscillation, not a periodic orbit", id="growing"),
    pytest.param(_response(np.sin(2 * np.pi * 0.05 * T ** 2)),
                 "no consistent period for 'w' (rtol = 2%): grouping 1: periods differ by up to 33.6%; "
                 "grouping 2: periods differ by up to 26.8%; grouping 3: periods differ by up to 22.8%",
                 id="chirp"),
])
def test_why_no_limit_cycle_is_found(response, reason):
    search = find_limit_cycle(response)
    assert search.cycle is None
    assert search.reason == reason


# -- simulate/response.py -------------------------------------------------------------------------

def _tr(**kw):
    return TimeResponse(t=np.arange(3.0), x=np.zeros((3, 1)), state_names=("w",), **kw)


RESPONSE_CASES = [
    _case("t-2d", lambda: TimeResponse(t=np.zeros((2, 2)), x=np.zeros((2, 1)), state_names=("w",)),
          "TimeResponse.t must be 1-D, got shape (2, 2)"),
    _case("x-states", lambda: TimeResponse(t=np.arange(3.0), x=np.zeros((3, 2)), state_names=("w",)),
          "TimeResponse.x must have shape (T, n) or (N, T, n) with T = 3 and n = 1 (w), got (3, 2)"),
    _case("x-1d", lambda: TimeResponse(t=np.arange(3.0), x=np.zeros(3), state_names=("w",)),
          "TimeResponse.x must have shape (T, n) or (N, T, n) with T = 3 and n = 1 (w), got (3,)"),
    _case("state-unknown",
          lambda: TimeResponse(t=np.arange(3.0), x=np.zeros((3, 2)), state_names=("w", "q")).state("theta"),
          "unknown state 'theta'; known: w, q"),
    _case("input-without-inputs", lambda: _tr().input("delta_c"), "this response has no input history"),
    _case("input-unknown", lambda: _tr(input_names=("delta_c",), u=np.zeros((3, 1))).input("delta_f"),
          "unknown input 'delta_f'; known: delta_c"),
    _case("command-of-linear-response", lambda: _tr().command("delta_c"),
          "this response has no command history (not a closed-loop run)"),
    _case("command-unknown", lambda: _tr(input_names=("delta_c",), u_command=np.zeros((3, 1))).command("u"),
          "unknown input 'u'; known: delta_c"),
    _case("output-without-outputs", lambda: _tr().output("planing_force"),
          "unknown output 'planing_force'; outputs are none"),
    _case("output-unknown", lambda: _tr(outputs={"immersion": np.zeros(3)}).output("planing_force"),
          "unknown output 'planing_force'; outputs are immersion"),
    _case("run-of-single", lambda: _tr().run(0), "run(i) needs a response of N runs; this is a single run"),
]


@pytest.mark.parametrize("call, exc, text", RESPONSE_CASES)
def test_response_refusals(call, exc, text):
    _refused(call, exc, text)


# -- simulate/linear.py ---------------------------------------------------------------------------

LINEAR_CASES = [
    _case("shapes-do-not-fit", lambda: step_response([[-1.0, 0.0], [0.0, -2.0]], [[1.0]], [1.0], [0.0, 1.0]),
          "step_response: A (n, n), B (n, m) and u (m,) (or with a leading sample axis) do not fit: (2, 2), "
          "(1, 1), (1,)"),
    _case("B-rank-differs", lambda: step_response(np.zeros((2, 1, 1)), [[1.0]], [1.0], [0.0, 1.0]),
          "step_response: A (n, n), B (n, m) and u (m,) (or with a leading sample axis) do not fit: "
          "(2, 1, 1), (1, 1), (1,)"),
    _case("negative-time", lambda: step_response([[-1.0]], [[1.0]], [1.0], [-1.0, 0.0]),
          "times must be >= 0 [s]"),
    _case("u-2d", lambda: step_response([[-1.0]], [[1.0]], [[1.0]], [0.0, 1.0]),
          "u must be 1-dimensional, got shape (1, 1)"),
    _case("A-complex", lambda: step_response([[-1.0 + 1j]], [[1.0]], [1.0], [0.0, 1.0]),
          "A must be real, got complex values"),
    _case("B-inf", lambda: step_response([[-1.0]], [[np.inf]], [1.0], [0.0, 1.0]), "B contains NaN or inf"),
    _case("x0-nan", lambda: step_response([[-1.0]], [[1.0]], [1.0], [0.0, 1.0], x0=[np.nan]),
          "x0 contains NaN or inf"),
    _case("crossing-t_max-zero", lambda: first_crossing([[-1.0]], [[1.0]], [1.0], 0, 0.5, 0.0),
          "first_crossing: t_max must be a finite time > 0 [s], got 0.0"),
    _case("crossing-t_max-inf", lambda: first_crossing([[-1.0]], [[1.0]], [1.0], 0, 0.5, math.inf),
          "first_crossing: t_max must be a finite time > 0 [s], got inf"),
    _case("crossing-A-3d", lambda: first_crossing(np.zeros((1, 1, 1)), [[1.0]], [1.0], 0, 0.5, 1.0),
          "A must be 2-dimensional, got shape (1, 1, 1)"),
    _case("crossing-u-nan", lambda: first_crossing([[-1.0]], [[1.0]], [np.nan], 0, 0.5, 1.0),
          "u contains NaN or inf"),
]


@pytest.mark.parametrize("call, exc, text", LINEAR_CASES)
def test_linear_refusals(call, exc, text):
    _refused(call, exc, text)


# -- simulate/metrics.py --------------------------------------------------------------------------

UNSTABLE = ("exact_step_info needs asymptotically stable matrices (every eigenvalue in the open left half "
            "plane)")

METRICS_CASES = [
    _case("band-zero", lambda: step_info([0.0, 1.0], [0.0, 1.0], settling_band=0.0),
          "settling_band must be in (0, 1), got 0.0"),
    _case("band-one", lambda: step_info([0.0, 1.0], [0.0, 1.0], settling_band=1.0),
          "settling_band must be in (0, 1), got 1.0"),
    _case("rise-range-reversed", lambda: step_info([0.0, 1.0], [0.0, 1.0], rise_range=(0.9, 0.1)),
          "rise_range must satisfy 0 <= lo < hi <= 1, got (0.9, 0.1)"),
    _case("rise-range-percent", lambda: step_info([0.0, 1.0], [0.0, 1.0], rise_range=(10, 90)),
          "rise_range must satisfy 0 <= lo < hi <= 1, got (10, 90)"),
    _case("scalar-time", lambda: step_info(1.0, [0.0, 1.0]),
          "step_info needs a time vector t and a response y (arrays of samples)"),
    _case("y-3d", lambda: step_info([0.0, 1.0], np.zeros((1, 1, 2))),
          "step_info: y must be one response (T,) or N responses (N, T), got shape (1, 1, 2)"),
    _case("sample-counts", lambda: step_info([0.0, 1.0, 2.0], [0.0, 1.0]),
          "step_info: t and y must have the same number of samples, got 3 and 2"),
    _case("one-sample", lambda: step_info([0.0], [1.0]), "step_info needs at least two samples"),
    _case("time-not-increasing", lambda: step_info([0.0, 2.0, 1.0], [0.0, 1.0, 1.0]),
          "step_info: t must be finite and strictly increasing"),
    _case("time-nan", lambda: step_info([0.0, np.nan, 2.0], [0.0, 1.0, 1.0]),
          "step_info: t must be finite and strictly increasing"),
    _case("y-inf", lambda: step_info([0.0, 1.0, 2.0], [0.0, np.inf, 1.0]),
          "step_info: y contains NaN or inf (the response diverged or overflowed)"),
    _case("t-rows", lambda: step_info(np.tile([0.0, 1.0, 2.0], (2, 1)), np.zeros((3, 3))),
          "step_info: t of shape (2, 3) does not fit y of shape (3, 3)"),
    _case("exact-samples-few", lambda: exact_step_info([[-1.0]], [1.0], [1.0], samples=8),
          "samples must be an integer >= 16, got 8"),
    _case("exact-samples-fraction", lambda: exact_step_info([[-1.0]], [1.0], [1.0], samples=32.5),
          "samples must be an integer >= 16, got 32.5"),
    _case("exact-unstable", lambda: exact_step_info([[0.5]], [1.0], [1.0]),
          UNSTABLE),
    _case("exact-marginal", lambda: exact_step_info([[0.0, 1.0], [-1.0, 0.0]], [0.0, 1.0], [1.0, 0.0]),
          UNSTABLE),
]


@pytest.mark.parametrize("call, exc, text", METRICS_CASES)
def test_metrics_refusals(call, exc, text):
    _refused(call, exc, text)

"""Nonlinear closed-loop simulation with real actuators, and periodic-orbit detection.

One integrator, :func:`simulate_closed_loop`, for one run (``x0`` of shape
``(n,)``) or N runs advanced together (``x0`` of shape ``(N, n)``, everything
per run: events, actuator values, noise streams, divergence); it returns the
package's one time-response type, :class:`supercav.simulate.response.TimeResponse`.

Model-agnostic: any object with this contract (duck-typed; see
:class:`ClosedLoopModel` and :class:`DelayedModel`) can be simulated.

``state_names``, ``input_names`` : tuple of str
    Names of the ``n`` states and ``m`` inputs (deflections [rad]).
``rhs(t, x, u) -> xdot``
    Pure state derivative, 1-D arrays.
``switching(x) -> float`` (optional)
    Continuous function whose sign change marks a contact or mode boundary
    (planing on/off).  Each sign change is located inside the step and the
    step restarted from it; the times are in ``result.events["switching"]``.
    ``rhs`` must be continuous across the boundary (a kink is fine).
``outputs(x, u) -> dict[str, float]`` (optional)
    Auxiliary quantities (e.g. the planing force [N]) recorded with the
    states in ``result.outputs``.
``delay`` (optional, float [s])
    When positive, the model provides ``rhs_delayed(t, x, u, x_delayed)``
    instead of ``rhs``, with ``x_delayed`` the state at ``t - delay``; it may
    provide ``switching_delayed(x, x_delayed)`` and ``outputs_delayed(x, u,
    x_delayed)`` instead of ``switching`` and ``outputs``.  The simulator
    keeps the history (cubic Hermite between steps) and needs
    ``SimulationSpec.history`` for ``t < 0``.
``batched = True`` (optional), ``take(idx)`` (optional)
    The hooks take a sample axis (``x`` (N, n), ``u`` (N, m); ``switching``
    returns (N,), ``outputs`` a dict of (N,)), acting row by row; ``take``
    restricts a model with per-run parameters to some of its runs.  A model
    without ``batched`` is called run by run.

Controllers are callables ``policy(t, x_measured) -> u_command`` [rad]
(:func:`linear_state_feedback`, :func:`constant_policy`, :func:`zero_policy`,
which take one state or the states of N runs).  Actuators (:class:`Actuator`)
add deflection and rate limits and a first-order lag (values may be per run);
:class:`SimulationSpec` sets the step grid, the control period
(sample-and-hold), the seeded measurement noise, the divergence bound and the
event location.

Examples
--------
>>> import numpy as np
>>> class Oscillator:
...     state_names, input_names = ("y", "v"), ("u",)
...     def rhs(self, t, x, u):
...         return np.array([x[1], -x[0] + u[0]])
>>> spec = SimulationSpec(t_end=2 * np.pi, dt=0.01)
>>> r = simulate_closed_loop(Oscillator(), [1.0, 0.0], zero_policy(1), spec)
>>> bool(abs(r.x[-1, 0] - 1.0) < 1e-8)
True
"""

from supercav.simulate.closedloop._grid import (DT_GROWTH, DT_MAX_FACTOR, HOLD_STEPS, RK4_LAMBDA_DT, RK4_STABILITY,
                                               default_step, step_nodes)
from supercav.simulate.closedloop.integrate import simulate_closed_loop
from supercav.simulate.closedloop.limitcycle import (LimitCycle, LimitCycleSearch, TailSlaps, detect_limit_cycle,
                                                    find_limit_cycle, tail_slaps)
from supercav.simulate.closedloop.policies import (ConstantPolicy, LinearStateFeedback, constant_policy, gain_product,
                                                   linear_state_feedback, zero_policy)
from supercav.simulate.closedloop.spec import (Actuator, ClosedLoopModel, DelayedModel, SaturationSummary,
                                               SimulationSpec)
from supercav.simulate.response import TimeResponse

__all__ = [
    "simulate_closed_loop", "SimulationSpec", "Actuator", "TimeResponse", "SaturationSummary",
    "ClosedLoopModel", "DelayedModel", "linear_state_feedback", "LinearStateFeedback",
    "constant_policy", "zero_policy", "ConstantPolicy", "gain_product", "detect_limit_cycle",
    "find_limit_cycle", "LimitCycle", "LimitCycleSearch", "TailSlaps", "tail_slaps", "step_nodes", "default_step",
    "RK4_LAMBDA_DT", "RK4_STABILITY", "DT_GROWTH", "DT_MAX_FACTOR", "HOLD_STEPS",
]

"""Closed-loop runs: set up once for every command, checked against their model and against half the step.

* :mod:`.setup` -- the one step rule (:func:`choose_step`), the initial state, the integrator's spec and
  :func:`run_closed_loop` (one vehicle, its checks); the Monte Carlo's batched runs use the same rule and spec;
* :mod:`.check` -- a run against the range of its model (deflections, the cavity wall, the planing formula),
  the divergence time, the one vocabulary of outcomes;
* :mod:`.compare` -- the outcome of a run against the same run at half the step.
"""

from supercav.runs.check import (MAX_DEFLECTION, PLANING_MAX_IMMERSION, STATE_UNITS, RunCheck, check_run,
                                 deflection_bound_reason, divergence, first_time_above, run_outcome)
from supercav.runs.compare import PEAK_TOLERANCE, StepCheck, compare_runs
from supercav.runs.setup import (CONTACT_IMMERSION, ClosedLoopRun, StepChoice, choose_step, contact_poles,
                                 initial_state, lag_shorter_than_step, run_closed_loop, run_spec)

__all__ = ["MAX_DEFLECTION", "PLANING_MAX_IMMERSION", "STATE_UNITS", "RunCheck", "check_run", "deflection_bound_reason",
           "divergence", "first_time_above", "run_outcome", "PEAK_TOLERANCE", "StepCheck",
           "compare_runs", "CONTACT_IMMERSION", "ClosedLoopRun", "StepChoice", "choose_step", "contact_poles",
           "initial_state", "lag_shorter_than_step", "run_closed_loop", "run_spec"]

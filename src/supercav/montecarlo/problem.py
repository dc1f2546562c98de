"""The Monte Carlo problem: run settings (``[montecarlo]``), the nominal model, its fixed controller.

A :class:`MonteCarloProblem` holds everything needed to evaluate any sample and is sent as is to
Dask workers; :func:`make_problem` checks the settings against the model and sets the default first
step of the ``--nonlinear`` runs.  The evaluator is :mod:`supercav.montecarlo.evaluate`.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
from dataclasses import dataclass

import numpy as np

from supercav._validate import brief
from supercav.control.design import Controller
from supercav.eom import INPUT_NAMES
from supercav.montecarlo.nonlinear import NONLINEAR_COLUMNS
from supercav.simulate.closedloop import DT_GROWTH, DT_MAX_FACTOR, HOLD_STEPS
from supercav.simulate.metrics import EXACT_SAMPLES
from supercav.uncertainty import SAMPLERS, UncertaintySpec, is_actuator_path, nominal_value

__all__ = ["MonteCarloSettings", "MonteCarloProblem", "record_columns", "lag_floor", "LAG_QUANTILE",
           "LAG_FLOOR_FRACTION", "STEP_COLUMNS"]

#: Step-metric columns of the per-sample table.
STEP_COLUMNS = ("dc_gain", "rise_time_s", "overshoot_pct", "undershoot_pct", "settling_time_s", "peak",
                "peak_time_s")


@dataclass(frozen=True)
class MonteCarloSettings:
    """``[montecarlo]`` run settings.

    Attributes
    ----------
    step_input, step_output : str
        Input of the closed-loop unit step (``u = -K x + v``) and the state whose response gives the
        step metrics.
    step_samples : int
        Samples of the exact step response on ``[0, 10 / min|Re(pole)|]`` that bracket the crossings
        and extrema before they are refined on the closed form
        (:func:`supercav.simulate.metrics.exact_step_info`), >= 16.
    chunk_size : int
        Samples per chunk, >= 1 (bounds memory; the unit of resume and of Dask tasks).
    analysis_states : tuple of str or None
        States of the closed loop that is judged; None: the controller's feedback states.
    sampler : {"random", "sobol", "lhs"}
        How the uniforms of the samples are made (:mod:`supercav.uncertainty`).
    nonlinear_t_end : float
        Simulated time of the ``--nonlinear`` runs [s], > 0 (default 1 s).
    nonlinear_dt : float or None
        Their Runge-Kutta step [s], taken in equal steps (shortened to divide the run); None: the one step
        rule of every closed-loop run (:func:`supercav.runs.choose_step`: the fastest nominal closed-loop
        and contact pole, every actuator lag; :func:`supercav.montecarlo.evaluate.make_problem`).
    nonlinear_dt_growth, nonlinear_dt_max_factor : float
        The default grid after the hold: each step this times the last (>= 1; 1 = equal steps), at most
        this times the first step (>= 1).
    nonlinear_hold_steps : int
        Steps of the first step before the growth, >= 0.  The grid settings apply where the one step rule
        lets the grid grow: not with a given ``nonlinear_dt`` or an actuator lag or rate limit (equal steps),
        to at most 2 times the first step with a planing model (the summary and the run line say which grid
        was used).
    """

    step_input: str = "delta_c"
    step_output: str = "w"
    step_samples: int = EXACT_SAMPLES
    chunk_size: int = 1000
    analysis_states: tuple | None = None
    sampler: str = "random"
    nonlinear_t_end: float = 1.0
    nonlinear_dt: float | None = None
    nonlinear_dt_growth: float = DT_GROWTH
    nonlinear_dt_max_factor: float = DT_MAX_FACTOR
    nonlinear_hold_steps: int = HOLD_STEPS

    def __post_init__(self):
        for name in ("nonlinear_t_end", "nonlinear_dt"):
            v = getattr(self, name)
            if v is None and name == "nonlinear_dt":
                continue
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not (math.isfinite(v) and v > 0):
                raise ValueError(f"[montecarlo].{name} must be a finite number > 0 [s], got {brief(v)}")
            object.__setattr__(self, name, float(v))
        for name, meaning in (("nonlinear_dt_growth", "1 = equal steps"),
                              ("nonlinear_dt_max_factor", "largest step / nonlinear_dt")):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not (math.isfinite(v) and v >= 1.0):
                raise ValueError(f"[montecarlo].{name} must be a finite number >= 1 ({meaning}), got {brief(v)}")
            object.__setattr__(self, name, float(v))
        v = self.nonlinear_hold_steps
        if isinstance(v, bool) or not isinstance(v, int) or v < 0:
            raise ValueError(f"[montecarlo].nonlinear_hold_steps must be an integer >= 0 (steps of nonlinear_dt "
                             f"before the growth), got {brief(v)}")
        for name, lo in (("step_samples", 16), ("chunk_size", 1)):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < lo:
                raise ValueError(f"[montecarlo].{name} must be an integer >= {lo}, got {brief(v)}")
        if self.sampler not in SAMPLERS:
            raise ValueError(f"[montecarlo].sampler must be one of {', '.join(SAMPLERS)}, got {brief(self.sampler)}")
        for k in ("step_input", "step_output"):
            if not isinstance(getattr(self, k), str):
                raise ValueError(f"[montecarlo].{k} must be a string, got {brief(getattr(self, k))}")
        if self.analysis_states is not None:
            s = self.analysis_states
            if not isinstance(s, (list, tuple)) or not s or not all(isinstance(x, str) for x in s):
                raise ValueError("[montecarlo].analysis_states must be a non-empty list of state names")
            object.__setattr__(self, "analysis_states", tuple(s))


@dataclass(frozen=True)
class MonteCarloProblem:
    """Everything needed to evaluate any sample; picklable (sent to Dask workers).

    Attributes
    ----------
    vehicle, op : Vehicle, OperatingPoint
        The nominal model (without cavity memory: the linear analysis has none, and the batched
        nonlinear runs use the instantaneous cavity too).
    uncertainty : UncertaintySpec
    settings : MonteCarloSettings
    controller : Controller
        Designed once on the nominal model (or a gain schedule evaluated per sample).
    analysis_states : tuple of str
    nominal_poles : ndarray
        Closed-loop poles on the analysis states of the nominal model [rad/s].
    nonlinear : NonlinearSpec or None
        The closed-loop nonlinear run of each sample (``--nonlinear``), or None.
    actuators : tuple of Actuator
        The nominal ``[actuators]`` (one per input; empty: none), for the ``actuators.*`` parameters.
    """

    vehicle: object
    op: object
    uncertainty: UncertaintySpec
    settings: MonteCarloSettings
    controller: Controller
    analysis_states: tuple
    nominal_poles: np.ndarray = dataclasses.field(default=None, compare=False)
    nonlinear: object = None
    actuators: tuple = ()

    @property
    def state_names(self) -> tuple:
        return self.controller.state_names

    def nominal(self) -> dict:
        """Nominal values of the uncertain parameters."""
        return {p: nominal_value(self.vehicle, self.op, p, self.actuators) for p in self.uncertainty.paths}

    def digest(self) -> str:
        """Hash of what determines the results (for ``--resume`` and the chunk stamps)."""
        sched = self.controller.schedule
        desc = {"vehicle": repr(self.vehicle), "op": repr(self.op), "uncertainty": repr(self.uncertainty),
                "settings": repr(dataclasses.replace(self.settings, chunk_size=1)),
                "K": np.asarray(self.controller.K).tobytes().hex(), "states": self.analysis_states,
                "schedule": None if sched is None else np.asarray(sched.gains).tobytes().hex(),
                "nonlinear": repr(self.nonlinear), "actuators": repr(self.actuators)}
        return hashlib.sha256(json.dumps(desc, sort_keys=True).encode()).hexdigest()[:16]


def record_columns(problem: MonteCarloProblem) -> tuple:
    """Column names of the per-sample table, in order."""
    n = len(problem.analysis_states)
    poles = [f"pole{k}_{c}" for k in range(n) for c in ("re", "im")]
    return (("index",) + problem.uncertainty.paths + ("valid", "reason", "stable", "abscissa", "damping",
                                                      "wn_least_damped") + tuple(poles)
            + ("trim_delta_c", "trim_delta_f") + STEP_COLUMNS
            + (NONLINEAR_COLUMNS if problem.nonlinear is not None else ()))


#: Quantile of an uncertain actuator time constant that the default first step resolves
#: (:func:`lag_floor`), and the floor of that step relative to the nominal time constant.
LAG_QUANTILE = 1e-3
LAG_FLOOR_FRACTION = 0.1


def lag_floor(dist, nominal: float) -> float:
    """Smallest time constant [s] the default step of the nonlinear runs resolves for an uncertain lag.

    The low end of the distribution: its lower bound where it has one, else its
    :data:`LAG_QUANTILE` quantile; at least :data:`LAG_FLOOR_FRACTION` of the nominal value (a wide
    normal would otherwise ask for a vanishing step).  Draws below the step are invalid samples.

    Examples
    --------
    >>> from supercav.uncertainty import Distribution
    >>> lag_floor(Distribution("actuators.time_constant", "uniform", (("loc", 0.003), ("scale", 0.002))), 0.004)
    0.003
    >>> lag_floor(Distribution("actuators.time_constant", "uniform", (("loc", 0.0), ("scale", 0.008))), 0.004)
    0.0004
    """
    low = dist.lower_end
    if not math.isfinite(low):
        low = dist.quantile(LAG_QUANTILE)
    return max(float(low), LAG_FLOOR_FRACTION * nominal)


def check_settings(settings: MonteCarloSettings, controller: Controller) -> tuple:
    """The analysis states, after checking the settings against the controller's model."""
    names = controller.state_names
    states = settings.analysis_states or controller.feedback_states
    bad = [s for s in states if s not in names]
    if bad:
        raise ValueError(f"[montecarlo].analysis_states {bad} are not states of the model {names}")
    if settings.step_output not in states:
        raise ValueError(f"[montecarlo].step_output {brief(settings.step_output)} must be one of the analysis states "
                         f"{states}")
    if settings.step_input not in INPUT_NAMES:
        raise ValueError(f"[montecarlo].step_input must be one of {', '.join(INPUT_NAMES)}, "
                         f"got {brief(settings.step_input)}")
    return tuple(states)


def actuator_lags(uncertainty: UncertaintySpec, vehicle, op, actuators) -> list:
    """Time constants [s] the default nonlinear step must resolve: the nominal lags and, for uncertain
    ``time_constant`` paths, :func:`lag_floor` of their distributions."""
    lags = [a.time_constant for a in actuators or () if np.ndim(a.time_constant) == 0 and a.time_constant > 0]
    for d in uncertainty.distributions:
        if is_actuator_path(d.path) and d.path.endswith(".time_constant"):
            lags.append(lag_floor(d, nominal_value(vehicle, op, d.path, actuators or ())))
    return lags

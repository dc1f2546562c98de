"""The closed-loop nonlinear run of every sample (``--nonlinear``): a thin layer over the integrator.

All samples of a chunk are advanced together by the package's one closed-loop integrator,
:func:`supercav.simulate.closedloop.simulate_closed_loop`, with N runs, set up as every closed-loop run of the
package (:mod:`supercav.runs`): one grid of steps from the one step rule
(:func:`supercav.runs.choose_step`, chosen once on the nominal model so that it is the same for every chunk:
short steps through the initial fast transient, then growing ones where nothing re-excites the fast modes,
equal steps with an actuator state, growing to 2 times only with a planing model), classical Runge-Kutta
(order 4) on the batched right-hand side :meth:`supercav.eom.PitchModel.rhs` of the samples, the nominal
controller's policy under continuous control (:meth:`supercav.control.design.Controller.policy`: a gain
schedule at each sample's measured speed, as in ``simulate``) and the actuators of ``[actuators]``
(position and rate limits, lags; per sample where
``actuators.*`` vary).  Everything is per sample: the planing contact (the immersion ``h'``,
:meth:`supercav.eom.PitchModel.switching`) and each command reaching its position limit are located by the
integrator's iterated Illinois search and the step restarted there, a sample that leaves the
model's range (:meth:`supercav.eom.PitchModel.bounds`, relative to each sample's speed) or stops being
finite is frozen and reported as diverged.  The columns
:data:`NONLINEAR_COLUMNS` are computed from the :class:`~supercav.simulate.response.TimeResponse`.
No cavity memory, sampling or noise (the linear analysis has none either).

Every operation of the integrator acts row by row, so a sample's bits do not depend on the other
samples of its chunk: the tables are identical whatever the chunk size or the number of workers.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from supercav._validate import brief
from supercav.eom import PitchModel
from supercav.runs import StepChoice, initial_state, lag_shorter_than_step, run_spec
from supercav.simulate.closedloop import (DT_GROWTH, DT_MAX_FACTOR, HOLD_STEPS, Actuator, SimulationSpec,
                                          simulate_closed_loop)
from supercav.uncertainty import ACTUATOR_INPUTS, actuator_target, is_actuator_path

__all__ = ["NonlinearSpec", "run_batch", "NONLINEAR_COLUMNS", "EVENT_TOL"]


#: Per-sample outputs of the nonlinear run (table columns).
NONLINEAR_COLUMNS = ("nl_diverged", "nl_t_end_s", "nl_max_dev_w", "nl_max_dev_q", "nl_final_dev_w", "nl_final_dev_q",
                     "nl_contact_fraction", "nl_saturated_fraction")

#: Event tolerance (on the step fraction, :attr:`SimulationSpec.event_tol`) of the runs.  Measured by
#: the benchmark (dk2003, 100 runs of 1 s against DOP853 at rtol 1e-11): the largest relative error
#: of the peak pitch rate is 5.04e-5 with 1e-12 and 1e-3, 5.2e-5 with 1e-2 (the one secant of the
#: former batched integrator: 5.2e-5), 9.7e-5 with 1e-1; 1e-2 takes 1.4 trial steps per located event
#: (1e-3: 2.2, 1e-12: 7.3).  Against 1e-12 it moves the columns by 2.4e-6 (relative, peak pitch rate).
EVENT_TOL = 1e-2


@dataclass(frozen=True)
class NonlinearSpec:
    """The closed-loop nonlinear run of every sample (the Monte Carlo's settings of the integrator).

    Attributes
    ----------
    t_end : float
        Simulated time [s], > 0 (the issue: 1 s).
    dt : float
        First Runge-Kutta step [s], ``0 < dt <= t_end`` (every step, shortened to divide ``t_end``,
        with actuator lags or rate limits, or with ``dt_growth = 1``); see :attr:`nodes`.
    disturbance : tuple of (str, float)
        Initial offsets from the trim state, by state name [state units] (``[simulation]
        initial_*``; default ``w = 0.5 m/s``).
    deflection_limit : tuple of float or None
        Position limits per input [rad] (``[actuators]``); None entries: unlimited.
    limits : tuple of float
        Divergence bounds per state [state units] (those of ``u`` and ``w`` are replaced by
        ``10 u0`` and ``0.2 u0`` of each sample's speed ``u0``).
    rate_limit : tuple of float or None
        Rate limits per input [rad/s]; None entries (or an empty tuple): unlimited.
    time_constant : tuple of float
        First-order lags per input [s], >= 0 (empty: none); ``dt`` must not exceed any
        positive one (explicit RK4, as :func:`supercav.simulate.closedloop.simulate_closed_loop`).
    locate_kinks : bool
        Locate the crossings of the position limits by the commands
        (:attr:`SimulationSpec.locate_kinks`); the planing contact is always located.
    dt_growth, dt_max_factor, hold_steps : float, float, int
        The step grid (:attr:`nodes`, the same for every sample): ``hold_steps`` steps of ``dt``
        (the fast closed-loop transient and the initial saturation after the disturbance), then each
        step ``dt_growth`` times the last, up to ``dt_max_factor * dt``.  With the default ``dt``
        (``|lambda| dt = 0.25`` on the fastest nominal pole) the largest step has ``|lambda| h = 1.5``,
        inside the RK4 stability interval (2.785) with margin for faster samples; the fast mode is
        then resolved only where it is excited (the start), and stays damped elsewhere.  Ignored
        (equal steps of ``dt``) when some actuator has a lag or a rate limit; the problem
        (:func:`supercav.montecarlo.evaluate.make_problem`) sets 1, 1, 0 where the one step rule
        keeps equal steps, and at most 2 for a planing model.
    event_tol : float
        Event location tolerance on the step fraction (:data:`EVENT_TOL`).
    grid : str
        The grid in words (:meth:`supercav.runs.StepChoice.grid_text`), for the summary and the run line.
    """

    t_end: float
    dt: float
    disturbance: tuple
    deflection_limit: tuple
    limits: tuple
    rate_limit: tuple = ()
    time_constant: tuple = ()
    locate_kinks: bool = True
    dt_growth: float = DT_GROWTH
    dt_max_factor: float = DT_MAX_FACTOR
    hold_steps: int = HOLD_STEPS
    event_tol: float = EVENT_TOL
    grid: str = ""

    def __post_init__(self):
        for name in ("t_end", "dt", "dt_growth", "dt_max_factor"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)):
                raise ValueError(f"nonlinear {name} must be a real number, got {brief(v)}")
        if not (math.isfinite(self.t_end) and self.t_end > 0):
            raise ValueError(f"nonlinear t_end must be finite and > 0 [s], got {brief(self.t_end)}")
        if not (math.isfinite(self.dt) and 0 < self.dt <= self.t_end):
            raise ValueError(f"nonlinear dt must be in (0, t_end = {self.t_end:g}] [s], got {brief(self.dt)}")
        if not (math.isfinite(self.dt_growth) and self.dt_growth >= 1.0):
            raise ValueError(f"nonlinear dt_growth must be finite and >= 1, got {brief(self.dt_growth)}")
        if not (math.isfinite(self.dt_max_factor) and self.dt_max_factor >= 1.0):
            raise ValueError(f"nonlinear dt_max_factor must be finite and >= 1, got {brief(self.dt_max_factor)}")
        if int(self.hold_steps) != self.hold_steps or self.hold_steps < 0:
            raise ValueError(f"nonlinear hold_steps must be an integer >= 0, got {brief(self.hold_steps)}")
        if not (math.isfinite(self.event_tol) and 0 < self.event_tol < 0.5):
            raise ValueError(f"nonlinear event_tol must be in (0, 0.5), got {brief(self.event_tol)}")
        m = len(self.deflection_limit)
        for name, vals in (("rate_limit", self.rate_limit), ("time_constant", self.time_constant)):
            if len(vals) not in (0, m):
                raise ValueError(f"nonlinear {name} needs one entry per input ({m}) or none, got {len(vals)}")
        for r in self.rate_limit:
            if r is not None and not (math.isfinite(r) and r > 0):
                raise ValueError(f"nonlinear rate_limit entries must be > 0 [rad/s] or None, got {brief(r)}")
        for tau in self.time_constant:
            if not (math.isfinite(tau) and tau >= 0):
                raise ValueError(f"nonlinear time_constant entries must be >= 0 [s], got {brief(tau)}")
            if lag_shorter_than_step(tau, self.steps_dt):
                raise ValueError(f"nonlinear dt = {self.steps_dt:g} s exceeds the actuator time constant {tau:g} s: "
                                 "the explicit RK4 step must be <= every actuator time_constant")

    def _nominal(self) -> dict:
        m = len(self.deflection_limit)
        return {"deflection_limit": self.deflection_limit, "rate_limit": self.rate_limit or (None,) * m,
                "time_constant": self.time_constant or (0.0,) * m}

    def nominal_actuators(self) -> tuple:
        """The actuators of this run, one :class:`supercav.simulate.closedloop.Actuator` per input."""
        nom = self._nominal()
        return tuple(Actuator(deflection_limit=L, rate_limit=r, time_constant=t)
                     for L, r, t in zip(nom["deflection_limit"], nom["rate_limit"], nom["time_constant"]))

    def check_actuator_values(self, values: dict) -> None:
        """Check the ``actuators.*`` values of one sample against this run; ``ValueError`` with the reason.

        Only a value set in this run may vary (which inputs are limited, rate-limited or lagged is
        the same for every sample), and a drawn lag must be at least the RK4 step :attr:`steps_dt`
        (the explicit step is stable and accurate on the lag only then).  The physical checks
        (limits > 0, lags >= 0) are :func:`supercav.uncertainty.check_actuator_values`.

        Parameters
        ----------
        values : dict
            ``{path: value}`` of one sample; the paths other than ``actuators.*`` are ignored.
        """
        nominal = self._nominal()
        for path, v in values.items():
            if not is_actuator_path(path):
                continue
            field, inputs = actuator_target(path)
            for j in inputs:
                nom = nominal[field][j]
                if nom is None or (field == "time_constant" and nom == 0.0):
                    raise ValueError(f"{path}: the {field} of {ACTUATOR_INPUTS[j]} is unset in the nonlinear run")
                if field == "time_constant" and not float(v) >= self.steps_dt:  # a lag of 0 too: it was set
                    raise ValueError(f"{path} = {float(v):.4g} s is shorter than the RK4 step {self.steps_dt:.4g} s "
                                     "of the nonlinear run")

    @property
    def steps_dt(self) -> float:
        """The first step actually taken [s] (``t_end / steps`` with equal steps)."""
        return float(self.nodes[1])

    @property
    def actuator_state(self) -> bool:
        """True when some actuator has a lag or a rate limit (not only a position limit)."""
        return any(r is not None for r in self.rate_limit) or any(t > 0 for t in self.time_constant)

    @property
    def steps(self) -> int:
        """Number of steps, ``len(nodes) - 1``."""
        return len(self.nodes) - 1

    @property
    def step(self) -> StepChoice:
        """The grid as the one step rule's :class:`supercav.runs.StepChoice` (equal steps with an actuator state
        or without growth: ``t_end / ceil(t_end / dt)``, else the growing grid)."""
        grow = not self.actuator_state and self.dt_growth > 1.0 and self.dt_max_factor > 1.0
        if not grow:
            return StepChoice(self.dt, "", False, 0.0, 0.0)
        return StepChoice(self.dt, "", True, 0.0, 0.0, "", self.dt_growth, self.dt_max_factor, int(self.hold_steps))

    @property
    def nodes(self) -> np.ndarray:
        """The step ends [s], ``0 = t_0 < t_1 < ... = t_end``."""
        return self.step.nodes(self.t_end)

    def simulation_spec(self, actuators: tuple, limits) -> SimulationSpec:
        """The :class:`SimulationSpec` of a batch with the ``actuators`` (values per sample) and the
        divergence bounds ``limits`` (N, n) [state units] (:func:`supercav.runs.run_spec`)."""
        return run_spec(self.step, self.t_end, actuators=actuators, bounds=limits, locate_kinks=bool(self.locate_kinks),
                        event_tol=self.event_tol)


def _actuators(spec: NonlinearSpec, N: int, actuators) -> tuple:
    """One :class:`Actuator` per input: the spec's nominal values, replaced by the per-sample arrays
    (N,) of ``actuators`` (checked: only a value set in the spec may vary)."""
    nominal = spec._nominal()
    m = len(spec.deflection_limit)
    vals = {k: list(v) for k, v in nominal.items()}
    for field, row in (actuators or {}).items():
        if field not in vals:
            raise ValueError(f"run_batch: unknown actuator field {field!r}; fields are {', '.join(vals)}")
        if len(row) != m:
            raise ValueError(f"run_batch: actuators[{field!r}] needs one entry per input ({m}), got {len(row)}")
        for j, arr in enumerate(row):
            if arr is None:
                continue
            arr = np.asarray(arr, dtype=float)
            nom = nominal[field][j]
            if nom is None or (field == "time_constant" and nom == 0.0):
                raise ValueError(f"run_batch: the {field} of input {j} is unset in the nominal run: it cannot "
                                 "vary per sample")
            if arr.shape != (N,):
                raise ValueError(f"run_batch: actuators[{field!r}][{j}] must have shape ({N},), got {arr.shape}")
            if field == "time_constant":
                if not np.all(arr >= spec.steps_dt):
                    raise ValueError(f"run_batch: per-sample time constants of input {j} must be >= the RK4 step "
                                     f"{spec.steps_dt:g} s")
            elif not np.all(np.isfinite(arr) & (arr > 0)):
                raise ValueError(f"run_batch: per-sample {field} of input {j} must be finite and > 0")
            vals[field][j] = arr
    return tuple(Actuator(deflection_limit=L, rate_limit=r, time_constant=t)
                 for L, r, t in zip(vals["deflection_limit"], vals["rate_limit"], vals["time_constant"]))


def run_batch(model: PitchModel, x_trim, u_trim, controller, spec: NonlinearSpec,
              actuators: dict | None = None) -> dict:
    """Integrate all samples of ``model`` from ``x_trim + disturbance``; returns the :data:`NONLINEAR_COLUMNS`.

    Parameters
    ----------
    model : PitchModel
        The samples (arrays (N,)), with the trim thrust set: the integrator calls its batched
        right-hand side and planing switching function.
    x_trim : ndarray (N, n)
    u_trim : ndarray (N, 2)
        Trim deflections [rad], also the initial actuator positions.
    controller : Controller
        The nominal design; its :meth:`~supercav.control.design.Controller.policy` closes every loop (a gain
        schedule at each sample's measured speed, or its operating speed at constant speed, and its sigma).
    spec : NonlinearSpec
    actuators : dict, optional
        Per-sample actuator values in place of the spec's: ``{field: [entry per input]}``, field
        ``"deflection_limit"`` [rad], ``"rate_limit"`` [rad/s] or ``"time_constant"`` [s], each entry
        None (the spec's value) or an array (N,) (:func:`supercav.uncertainty.actuator_overrides`).
        Only a value set in the spec may vary (which inputs are limited, rate-limited or lagged
        is the same for every sample); limits > 0, lags >= :attr:`NonlinearSpec.steps_dt`.

    Returns
    -------
    dict
        ``nl_diverged``, ``nl_t_end_s`` (time reached [s]), the peak deviations of ``w`` [m/s] and
        ``q`` [rad/s] from the trim over the nodes (the states within the model's range), the final
        ones (NaN for a diverged sample), the fraction of the time in planing contact (from the
        located contact events) and with some actuator at a position or rate limit.
    """
    N, n = x_trim.shape
    names = model.state_names
    x0 = initial_state(names, x_trim, spec.disturbance, what="nonlinear disturbance of")
    acts = _actuators(spec, N, actuators)
    bound = np.broadcast_to(model.bounds(), (N, n)).copy()  # per sample: the speed bounds follow its u0
    op = model.op
    policy = controller.policy(x_trim, u_trim, speed=np.broadcast_to(op.speed, (N,)).astype(float),
                               sigma=np.broadcast_to(op.sigma, (N,)).astype(float))
    res = simulate_closed_loop(model, x0, policy, spec.simulation_spec(acts, bound), u_trim=u_trim)
    iw, iq = names.index("w"), names.index("q")
    dev_w = np.abs(res.x[:, :, iw] - x_trim[:, iw, None])
    dev_q = np.abs(res.x[:, :, iq] - x_trim[:, iq, None])
    stop = np.flatnonzero(res.stopped)
    if stop.size:   # a diverged run holds the state beyond its bounds (or its last finite one): left out
        out = ~np.all(np.abs(res.x[stop]) <= bound[stop, None, :], axis=2)
        dev_w[stop] = np.where(out, 0.0, dev_w[stop])
        dev_q[stop] = np.where(out, 0.0, dev_q[stop])
    ok = ~res.stopped
    t_stop = res.t_stop
    contact = res.info["switching_positive_time"]
    with np.errstate(divide="ignore", invalid="ignore"):
        return {"nl_diverged": res.stopped.copy(), "nl_t_end_s": t_stop.copy(),
                "nl_max_dev_w": np.max(dev_w, axis=1), "nl_max_dev_q": np.max(dev_q, axis=1),
                "nl_final_dev_w": np.where(ok, res.x[:, -1, iw] - x_trim[:, iw], np.nan),
                "nl_final_dev_q": np.where(ok, res.x[:, -1, iq] - x_trim[:, iq], np.nan),
                "nl_contact_fraction": (np.zeros(N) if contact is None else contact) / t_stop,
                "nl_saturated_fraction": res.info["saturated_time"] / t_stop}

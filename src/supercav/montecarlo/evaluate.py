"""The one Monte Carlo evaluator: N samples through the model, trim, linearization and closed loop at once.

For the samples of a chunk: apply their parameter values to the nominal vehicle (the parameter
dataclasses then hold arrays over the samples, :func:`supercav.uncertainty.apply_values`), build one
:class:`~supercav.eom.PitchModel` of all of them (which checks the cavity), trim them by one vectorised
Newton iteration (:func:`supercav.trimming.trim`), linearize them analytically
(:func:`supercav.linearization.linearize`), close the loop ``A - B K`` with the gain designed once on the
nominal model (or scheduled per sample) and judge it on the analysis states: poles, stability, damping
of the least-damped pole, and the exact step metrics of ``step_input`` seen on ``step_output``
(:func:`supercav.simulate.metrics.exact_step_info`).  A sample that fails anywhere is kept, marked
invalid with the reason (the same words a single vehicle's error would have).  With ``--nonlinear``
every valid sample also gets a closed-loop run of the nonlinear model (:mod:`.nonlinear`).

This is the same code for one sample (:func:`evaluate_sample`, N = 1) and for a chunk
(:func:`evaluate_chunk`): each sample's values and results depend on the seed and its index only
(every operation acts row by row; a converged Newton iteration is frozen), so a sample gives the
same bits in any chunk.  The linear analysis does not depend on the actuators: uncertain
``actuators.*`` parameters act on the ``--nonlinear`` runs only; their drawn values are in the table,
and a non-physical draw makes the sample invalid in both.
"""

from __future__ import annotations

import contextlib
import dataclasses
import warnings

import numpy as np
from threadpoolctl import ThreadpoolController

from supercav._validate import collecting, require
from supercav.control.design import Controller
from supercav.eom import INPUT_NAMES, PitchModel
from supercav.linearization import linearize
from supercav.montecarlo import nonlinear as nl
from supercav.runs import choose_step, contact_poles
from supercav.montecarlo.problem import (MonteCarloProblem, MonteCarloSettings, actuator_lags, check_settings,
                                         record_columns)
from supercav.control.analysis import STEP_T_END_FACTOR
from supercav.simulate.closedloop.spec import check_initial
from supercav.simulate.metrics import exact_step_info
from supercav.trimming import trim
from supercav.uncertainty import (UncertaintySpec, actuator_overrides, apply_values, check_actuator_values,
                                  is_actuator_path, nominal_value, sample_values)

__all__ = ["evaluate_chunk", "evaluate_values", "evaluate_sample", "make_problem", "closed_loop_poles"]

#: The BLAS thread pools of the process, found once: the batched kernels run with one BLAS thread (their
#: matrices are 2x2 to 5x5; OpenBLAS threads on a loaded machine slow small SVDs and expm 15-30 fold).
_BLAS = ThreadpoolController()


def _one_blas_thread():
    return _BLAS.limit(limits=1, user_api="blas")


def _empty_columns(problem, idx, values):
    N = len(idx)
    cols = {"index": np.asarray(idx, dtype=np.int64)}
    for p in problem.uncertainty.paths:
        cols[p] = np.asarray(values[p], dtype=float)
    cols["valid"] = np.zeros(N, dtype=bool)
    cols["reason"] = np.full(N, "", dtype=object)
    cols["stable"] = np.zeros(N, dtype=bool)
    if problem.nonlinear is not None:
        cols["nl_diverged"] = np.zeros(N, dtype=bool)
    for c in record_columns(problem):
        if c not in cols:
            cols[c] = np.full(N, np.nan)
    return cols


def closed_loop_poles(Acl):
    """Poles and damping of closed loops ``Acl`` (N, n, n).

    Returns
    -------
    poles : ndarray (N, n) complex
        Sorted by real part, then imaginary part [rad/s].
    stable : ndarray of bool (N,)
        All poles in the open left half plane.
    abscissa : ndarray (N,)
        Largest real part [rad/s].
    damping : ndarray (N,)
        Damping ratio ``-Re/|p|`` of the least-damped pole [-].
    wn : ndarray (N,)
        Natural frequency ``|p|`` of that pole [rad/s].
    """
    poles = np.linalg.eigvals(Acl)
    order = np.lexsort((poles.imag, poles.real), axis=-1)
    poles = np.take_along_axis(poles, order, axis=-1)
    absp = np.abs(poles)
    zeta = np.where(absp > 0, -poles.real / np.where(absp > 0, absp, 1.0), 0.0)
    k = np.argmin(zeta, axis=-1)
    rows = np.arange(poles.shape[0])
    return poles, np.all(poles.real < 0, axis=-1), poles.real.max(axis=-1), zeta[rows, k], absp[rows, k]


def _subset(cols, rows, reasons):
    """Record the reasons of the failed samples among ``rows``; return the rows that passed."""
    bad = reasons != ""
    cols["reason"][rows[bad]] = reasons[bad]
    return ~bad


def evaluate_values(problem: MonteCarloProblem, values: dict, index) -> dict:
    """Evaluate the samples with parameter ``values`` ``{path: ndarray (N,)}`` and sample ``index`` (N,).

    Returns the table columns ``{column: ndarray (N,)}`` of :func:`supercav.montecarlo.problem.record_columns`.
    """
    idx = np.atleast_1d(np.asarray(index, dtype=np.int64))
    N = idx.size
    values = {p: np.broadcast_to(np.asarray(values[p], dtype=float), (N,)).copy() for p in problem.uncertainty.paths}
    cols = _empty_columns(problem, idx, values)
    paths = problem.uncertainty.paths
    act_values = {p: values[p] for p in paths if is_actuator_path(p)}
    rows = np.arange(N)
    with _one_blas_thread(), collecting() as col:
        v, op = apply_values(problem.vehicle, problem.op, {p: values[p] for p in paths if not is_actuator_path(p)})
        if not isinstance(op.speed, np.ndarray) or op.speed.ndim == 0:
            op = dataclasses.replace(op, speed=np.full(N, float(op.speed)))  # a batch of N even when only
        check_actuator_values(problem.actuators, act_values)                   # the actuators vary
        if problem.nonlinear is not None:
            _check_lags(problem.nonlinear, act_values)
        pm = PitchModel(v, op)
    keep = _subset(cols, rows, col.reasons(N))
    if not keep.any():
        return cols
    rows = rows[keep]
    pm = pm.take(keep) if not keep.all() else pm
    with _one_blas_thread():
        with collecting() as col:
            tp = trim(pm)
        keep = _subset(cols, rows, col.reasons(rows.size)) & ~np.asarray(tp.failed)
        if not keep.any():
            return cols
        rows = rows[keep]
        if not keep.all():
            tp = dataclasses.replace(tp, model=tp.model.take(keep), x=tp.x[keep], u=tp.u[keep],
                                     thrust=tp.thrust[keep] if np.ndim(tp.thrust) else tp.thrust,
                                     residual=tp.residual[keep], failed=np.zeros(rows.size, dtype=bool))
        with np.errstate(all="ignore"), _quiet():
            lm = linearize(tp)
        finite = np.all(np.isfinite(lm.A.reshape(rows.size, -1)), axis=1) & \
            np.all(np.isfinite(lm.B.reshape(rows.size, -1)), axis=1)
        cols["reason"][rows[~finite]] = "non-finite linear model"
        sel = np.flatnonzero(finite)
        rows = rows[sel]
        if rows.size == 0:
            return cols
        A, B, x_trim, u_trim = lm.A[sel], lm.B[sel], tp.x[sel], tp.u[sel]
        cols["valid"][rows] = True
        cols["trim_delta_c"][rows], cols["trim_delta_f"][rows] = u_trim[:, 0], u_trim[:, 1]
        ctrl = problem.controller
        speed = np.broadcast_to(tp.model.op.speed, (tp.x.shape[0],))[sel]
        sigma = np.broadcast_to(tp.model.op.sigma, (tp.x.shape[0],))[sel]
        K = ctrl.gains(speed, sigma) if ctrl.schedule is not None else ctrl.K
        names = problem.state_names
        ia = [names.index(s) for s in problem.analysis_states]
        Acl = (A - B @ K)[:, ia][:, :, ia]
        poles, stable, absc, zeta, wn = closed_loop_poles(Acl)
        for k in range(poles.shape[1]):
            cols[f"pole{k}_re"][rows], cols[f"pole{k}_im"][rows] = poles[:, k].real, poles[:, k].imag
        cols["stable"][rows], cols["abscissa"][rows] = stable, absc
        cols["damping"][rows], cols["wn_least_damped"][rows] = zeta, wn
        s = np.flatnonzero(stable)
        if s.size:
            _steps(problem.settings, problem.analysis_states, cols, rows[s], Acl[s], B[s][:, ia])
        if problem.nonlinear is not None:
            sub = tp.model.take(sel) if sel.size != tp.x.shape[0] else tp.model
            over = actuator_overrides({p: act_values[p][rows] for p in act_values})
            res = nl.run_batch(sub, x_trim, u_trim, ctrl, problem.nonlinear, actuators=over or None)
            for c, vals in res.items():
                cols[c][rows] = vals
    return cols


@contextlib.contextmanager
def _quiet():
    """Silence the near-contact warning of the linearization inside a batch (the table is the report)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        yield


def _check_lags(spec, act_values: dict) -> None:
    """A drawn actuator lag shorter than the first RK4 step of the nonlinear runs makes the sample invalid."""
    for path, v in act_values.items():
        if path.endswith(".time_constant") or path == "actuators.time_constant":
            arr = np.asarray(v, dtype=float)
            require(np.isfinite(arr) & (arr >= 0) & (arr < spec.steps_dt), lambda i, p=path, a=arr: (
                f"{p} = {float(a if i is None else a.reshape(-1)[i]):.4g} s is shorter than the RK4 step "
                f"{spec.steps_dt:.4g} s of the nonlinear run"))


def _steps(settings: MonteCarloSettings, states, cols, rows, Acl, Ba):
    j = INPUT_NAMES.index(settings.step_input)
    o = states.index(settings.step_output)
    c = np.zeros(Acl.shape[-1])
    c[o] = 1.0
    m = exact_step_info(Acl, Ba[:, :, j], c, samples=settings.step_samples, t_end_factor=STEP_T_END_FACTOR)
    for key, val in (("dc_gain", m.steady_state), ("rise_time_s", m.rise_time), ("overshoot_pct", m.overshoot),
                     ("undershoot_pct", m.undershoot), ("settling_time_s", m.settling_time), ("peak", m.peak),
                     ("peak_time_s", m.peak_time)):
        cols[key][rows] = val


def evaluate_chunk(problem: MonteCarloProblem, seed: int, start: int, stop: int, n: int | None = None) -> dict:
    """Evaluate samples ``start..stop-1`` of a run of ``n`` samples (``n`` is needed by the ``lhs`` sampler)."""
    values = sample_values(problem.uncertainty, seed, start, stop, problem.settings.sampler,
                           n if n is not None else stop)
    return evaluate_values(problem, values, np.arange(start, stop))


def evaluate_sample(problem: MonteCarloProblem, values: dict, index: int = 0) -> dict:
    """One sample through the same evaluator (N = 1): a record ``{column: value}``."""
    cols = evaluate_values(problem, {p: np.array([float(values[p])]) for p in problem.uncertainty.paths}, [index])
    rec = {}
    for c, v in cols.items():
        x = v[0]
        rec[c] = x.item() if hasattr(x, "item") else x
    return rec


def make_problem(vehicle, op, uncertainty: UncertaintySpec, settings: MonteCarloSettings, controller: Controller,
                 *, actuators=(), nonlinear: bool = False, initial: dict | None = None) -> MonteCarloProblem:
    """Check the settings against the model and assemble the problem (nominal poles included).

    Parameters
    ----------
    vehicle, op : Vehicle, OperatingPoint
        The nominal model; cavity memory is dropped (the linear analysis has none, and the batched
        nonlinear runs use the instantaneous cavity; the CLI says so).
    uncertainty : UncertaintySpec
    settings : MonteCarloSettings
    controller : Controller
        Designed on the nominal model.
    actuators : tuple of Actuator
        The nominal ``[actuators]``, one per input (empty: none).
    nonlinear : bool
        Also a closed-loop nonlinear run per sample (:mod:`.nonlinear`) from the ``initial`` offsets
        with the actuators; its default first step (no ``[montecarlo] nonlinear_dt``) resolves the
        fastest nominal closed-loop pole and every lag (for an uncertain ``time_constant`` the low end
        of its distribution, :func:`supercav.montecarlo.problem.lag_floor`).
    initial : dict, optional
        Initial offsets from the trim by state name [state units] (default ``{"w": 0.5}``).
    """
    states = check_settings(settings, controller)
    acts = tuple(actuators or ())
    vehicle = vehicle.without_cavity_memory()
    prob = MonteCarloProblem(vehicle, op, uncertainty, settings, controller, states, actuators=acts)
    rec = evaluate_sample(prob, {p: nominal_value(vehicle, op, p, acts) for p in uncertainty.paths}, 0)
    if not rec["valid"]:
        raise ValueError(f"the nominal model cannot be analysed: {rec['reason']}")
    poles = np.array([complex(rec[f"pole{k}_re"], rec[f"pole{k}_im"]) for k in range(len(states))])
    prob = dataclasses.replace(prob, nominal_poles=poles)
    if not nonlinear:
        return prob
    tp = trim(PitchModel(vehicle, op))
    with _quiet():
        lm = linearize(tp)
    # the one step rule of every closed-loop run (supercav.runs.choose_step): the fastest pole of the loop
    # closed around the full model and of the contact dynamics, every lag (for an uncertain one the low end
    # of its distribution); equal steps with an actuator state or a given nonlinear_dt, at most 2 times the first
    # step with a planing model
    poles = np.concatenate([np.linalg.eigvals(lm.A - lm.B @ controller.K),
                            contact_poles(tp.model, tp.x, tp.u, controller.K)])
    t_end = settings.nonlinear_t_end
    step = choose_step(poles, t_end, dt=min(settings.nonlinear_dt, t_end) if settings.nonlinear_dt else None,
                       actuators=acts, lags=actuator_lags(uncertainty, vehicle, op, acts),
                       planing=bool(tp.model.planing), dt_growth=settings.nonlinear_dt_growth,
                       dt_max_factor=settings.nonlinear_dt_max_factor, hold_steps=settings.nonlinear_hold_steps)
    # the check of simulate's [simulation] initial_* (a NaN or out-of-range offset is refused, not run)
    dist = check_initial("[simulation]", initial if initial is not None else {"w": 0.5})
    for name, _ in dist:
        require(name not in tp.model.state_names, lambda i, nm=name: (
            f"nonlinear disturbance of unknown state {nm!r}; states are {tp.model.state_names}"))
    spec = nl.NonlinearSpec(
        t_end=t_end, dt=min(step.dt, t_end), disturbance=dist,
        deflection_limit=tuple(a.deflection_limit for a in acts) if acts else (None, None),
        limits=tuple(tp.model.bounds().tolist()),
        rate_limit=tuple(a.rate_limit for a in acts) if acts else (),
        time_constant=tuple(float(a.time_constant) for a in acts) if acts else (),
        dt_growth=step.dt_growth, dt_max_factor=step.dt_max_factor, hold_steps=step.hold_steps,
        grid=step.grid_text(t_end))
    return dataclasses.replace(prob, nonlinear=spec)

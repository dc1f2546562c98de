"""``supercav schedule`` as a job: the configuration's design repeated over a speed x sigma grid, and the
schedule flown on the nonlinear model along a speed ramp.

The schedule itself (designs over the grid, bilinear gains, the off-grid check) is
:func:`supercav.control.schedule.build_schedule`; :func:`schedule_design` reads what to design from the
configuration's ``[design]`` (:class:`supercav.control.design.DesignSpec`), :func:`ramp_check` flies
the schedule while the operating speed changes, and :func:`run_schedule` does both.  Typed results,
no files, no printing (:mod:`supercav.io.report_schedule` writes them).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np

from supercav._validate import brief
from supercav.control.analysis import frozen_time_stability
from supercav.control.core import bryson_weights
from supercav.control.design import Controller, DesignSpec, default_feedback_states, design_controller
from supercav.control.schedule import GainSchedule, ScheduleResult, build_schedule
from supercav.eom import PitchModel
from supercav.jobs.spec import Config
from supercav.linearization import linearize
from supercav.runs import choose_step, contact_poles, run_closed_loop
from supercav.simulate.closedloop import RK4_LAMBDA_DT
from supercav.simulate.response import TimeResponse
from supercav.trimming import MAX_TRIM_DEFLECTION, trim

__all__ = ["RampCheck", "ramp_check", "RAMP_MAX_STEPS", "ScheduleDesign", "schedule_design", "ScheduleJob",
           "run_schedule", "grid_warnings"]

#: Most RK4 steps of one ramp run.  A step of the ramp's scalar integrator costs about 0.3 ms
#: on a 2-core machine and keeps its state and inputs in the history (about 100 bytes), so this
#: bounds one run to minutes and its history to about 100 MB; a longer ramp is refused with its
#: estimate before any integration.
RAMP_MAX_STEPS = 1_000_000


@dataclass(frozen=True, eq=False)
class RampCheck:
    """The gain schedule flown along a speed ramp.

    Attributes
    ----------
    data : dict
        JSON-ready figures: ``stable`` (no divergence, deflections within the +-45 deg of the force
        model, :data:`supercav.trimming.MAX_TRIM_DEFLECTION`, and no frozen-time pole that doubles within
        the horizon of :func:`supercav.control.analysis.frozen_time_stability`), ``verdict`` (one line:
        the verdict and what decides it), ``diverged``, ``message`` (of the run), ``peak_deflection_rad``,
        ``deflections_in_model``,
        ``frozen`` (that verdict: ``stable``, ``strictly_stable``, ``tolerance_rad_s``, ``horizon_s``,
        ``deciding`` (the pole that decides it, its speed and sigma, its state), ``message``), the peak
        deviations from the instantaneous trim (``peak_dev_w_m_s``, ``peak_dev_q_rad_s``,
        ``peak_dev_theta_rad``), the final ones, the contact switchings, and per piece ``pieces``: speed,
        gain, frozen-time abscissa of the linearized closed loop, peak deviations, trim state ``x_trim``.
    response : TimeResponse
        The history of the whole ramp.
    """

    data: dict
    response: TimeResponse = field(repr=False)

    def __getitem__(self, key):
        return self.data[key]


def ramp_check(cfg: Config, schedule: GainSchedule, speed_a: float, speed_b: float, duration: float, *,
               segments: int | None = None, dt: float | None = None, scheduled: bool = True,
               disturbance: dict | None = None, sigma: float | None = None) -> RampCheck:
    """The gain schedule on the nonlinear model along a speed ramp.

    The operating speed goes linearly from ``speed_a`` to ``speed_b`` over ``duration``.
    The ramp is modelled as ``segments`` consecutive constant-speed pieces: piece ``k``
    holds the speed ``v_k`` at its midpoint; its model is the configuration's vehicle
    (without cavity memory) at ``v_k`` and the constant ``sigma``, trimmed there, and
    the controller is ``u = u_trim(v_k) - K(v_k, sigma) (x - x_trim(v_k))`` with the
    scheduled gain (``scheduled=False``: the gain held at ``speed_a``; the trim is
    scheduled in both).  The state (and the actuator positions) at the end of a piece
    start the next one; at dynamic speed the ``u`` state is shifted by the speed step,
    i.e. the ramp is imposed as by a speed loop.  Each piece is one
    :func:`supercav.simulate.closedloop.simulate_closed_loop` run with the ``[actuators]`` of
    the configuration (position and rate limits, lags) and located planing contact.

    Parameters
    ----------
    cfg : Config
    schedule : GainSchedule
    speed_a, speed_b : float
        Speeds at the start and the end [m/s].
    duration : float
        Ramp time [s].
    segments : int, optional
        Number of pieces (default: speed steps of at most 0.25 % of the lower speed, at least 20).
    dt : float, optional
        RK4 step [s] (default the ``[simulation] dt``, else the one step rule of every closed-loop run,
        :func:`supercav.runs.choose_step`, on the closed-loop and contact poles of every piece, in equal
        steps: each piece starts with a speed step; shortened to divide each piece).  A ramp of more than
        :data:`RAMP_MAX_STEPS` steps is refused (``ValueError`` with its estimate).
    disturbance : dict, optional
        Offsets from the trim at ``speed_a`` at the start [state units] (default the
        ``[simulation]`` initial offsets).
    sigma : float, optional
        Cavitation number [-] (default: the operating point's).

    Returns
    -------
    RampCheck
    """
    speed_a, speed_b, duration = float(speed_a), float(speed_b), float(duration)
    if not (np.isfinite(duration) and duration > 0) or min(speed_a, speed_b) <= 0:
        raise ValueError("ramp: speeds must be > 0 [m/s] and the duration > 0 [s]")
    sigma = float(cfg.op.sigma if sigma is None else sigma)
    if segments is None:
        segments = max(20, int(np.ceil(abs(speed_b - speed_a) / (0.0025 * min(speed_a, speed_b)))))
    if segments < 1:
        raise ValueError(f"ramp: segments must be >= 1, got {brief(segments)}")
    vehicle = cfg.vehicle.without_cavity_memory()
    speeds = speed_a + (speed_b - speed_a) * (np.arange(segments) + 0.5) / segments
    pieces = []
    for v in speeds:
        op = dataclasses.replace(cfg.op, speed=float(v), sigma=sigma)
        try:
            tp = trim(PitchModel(vehicle, op))
        except ValueError as exc:  # TrimError included
            raise ValueError(f"ramp: the model at speed {v:g} m/s, sigma {sigma:g} cannot be trimmed: {exc}") from None
        lm = linearize(tp)
        names = lm.state_names
        K = schedule.full_gain_at(v if scheduled else speed_a, sigma, names)[0]
        # the piece's controller: the schedule's gain held over the piece (its loop margins are not needed here)
        ctrl = Controller(name="gain", K=K, state_names=names, input_names=lm.input_names,
                          feedback_states=schedule.feedback_states, poles=np.linalg.eigvals(lm.A - lm.B @ K),
                          note=f"the gain schedule at {v:g} m/s, sigma {sigma:g}, held over the piece")
        pieces.append((v, tp, ctrl, ctrl.poles, lm.A - lm.B @ K))
    names = pieces[0][1].model.state_names
    seg_t = duration / segments
    acts = cfg.actuators
    model0 = pieces[0][1].model
    poles = np.concatenate([np.concatenate([p[3], contact_poles(p[1].model, p[1].x, p[1].u, p[2].K)]) for p in pieces])
    step = choose_step(poles, duration, dt=dt if dt is not None else cfg.simulation.dt, actuators=acts,
                       planing=bool(model0.planing), dt_growth=1.0)
    fastest = step.fastest
    h = float(step.nodes(seg_t)[1])
    steps = duration / h
    if steps > RAMP_MAX_STEPS:
        raise ValueError(f"ramp: {duration:g} s at the RK4 step {h:.3g} s (|lambda| dt = {RK4_LAMBDA_DT:g} on the "
                         f"fastest closed-loop pole, {fastest:.4g} rad/s) is {steps:.3g} steps, about "
                         f"{steps * 3e-4 / 3600:.3g} h and {steps * 100 / 1e9:.3g} GB of history per run; at most "
                         f"{RAMP_MAX_STEPS:.0e} steps are allowed: a ramp of at most {RAMP_MAX_STEPS * h:.3g} s")
    x = pieces[0][1].x.copy()
    dist = dict(cfg.simulation.initial_offsets if disturbance is None else disturbance)
    for name, val in dist.items():
        if name not in names:
            raise ValueError(f"ramp: disturbance of unknown state {name!r}; states are {names}")
        x[names.index(name)] += float(val)
    u_act = pieces[0][1].u.copy()
    iw, iq, ith = names.index("w"), names.index("q"), names.index("theta")
    iu = names.index("u") if "u" in names else None
    out, peak, histories, peak_u = [], np.zeros(3), [], np.zeros(len(u_act))
    switchings, stopped, message, t0 = 0, False, "completed", 0.0
    for k, (v, tp, ctrl, poles, _) in enumerate(pieces):
        if k and iu is not None:
            x[iu] += v - pieces[k - 1][0]
        res = run_closed_loop(tp.model, tp.x, tp.u, ctrl, seg_t, x0=x, u0=u_act, actuators=acts, step=step).result
        K = ctrl.K
        histories.append((t0, res))
        dev = np.abs(res.x[:, [iw, iq, ith]] - tp.x[[iw, iq, ith]]).max(axis=0)
        peak = np.maximum(peak, dev)
        peak_u = np.maximum(peak_u, np.abs(res.u).max(axis=0))
        switchings += len(res.events.get("switching", ()))
        out.append({"t_start_s": t0, "speed_m_s": float(v), "abscissa": float(poles.real.max()),
                    "gain": K[:, [names.index(s) for s in schedule.feedback_states]].tolist(),
                    "peak_dev_w_m_s": float(dev[0]), "peak_dev_q_rad_s": float(dev[1]),
                    "peak_dev_theta_rad": float(dev[2]), "x_trim": tp.x.tolist()})
        x, u_act, t0 = res.x[-1].copy(), res.u[-1].copy(), t0 + seg_t
        if res.stopped:
            stopped, message = True, f"piece {k} (speed {v:g} m/s): {res.message}"
            break
    tp_end = pieces[min(len(out), segments) - 1][1]
    verdict = frozen_time_stability(np.array([p[4] for p in pieces]), duration, names,
                                    labels=[f"speed {p[0]:.5g} m/s, sigma {sigma:g}" for p in pieces])
    frozen = verdict.stable
    in_model = bool(np.all(peak_u <= MAX_TRIM_DEFLECTION))
    inputs = pieces[0][1].model.input_names
    defl = ", ".join(f"{n} {np.degrees(v):.4g} deg" for n, v in zip(inputs, peak_u))
    if stopped:
        verdict_text = f"NOT stable: the run diverged ({message})"
    elif not in_model:
        verdict_text = (f"NOT stable: the deflections reach {defl}, beyond the +-{np.degrees(MAX_TRIM_DEFLECTION):g} "
                        "deg where the force model holds (eqs. 1, 7-8): the run is outside the model")
    elif not frozen:
        verdict_text = f"NOT stable: {verdict.message.removeprefix('NOT stable: ')}"
    else:
        verdict_text = ("stable: completed, every frozen-time closed loop stable within tolerance, deflections within "
                        f"+-{np.degrees(MAX_TRIM_DEFLECTION):g} deg")
    data = {"speed_a_m_s": speed_a, "speed_b_m_s": speed_b, "duration_s": duration, "sigma": sigma,
            "scheduled_gain": bool(scheduled), "segments": segments, "dt_s": h,
            "disturbance": {k: float(v) for k, v in dist.items()},
            "within_grid": bool(min(speed_a, speed_b) >= schedule.speeds[0] and max(speed_a, speed_b)
                                <= schedule.speeds[-1] and schedule.sigmas[0] <= sigma <= schedule.sigmas[-1]),
            "stable": bool(frozen and not stopped and in_model), "verdict": verdict_text, "diverged": stopped,
            "frozen_all_stable": bool(frozen), "frozen": verdict.as_dict(), "message": message,
            "peak_deflection_rad": dict(zip(inputs, peak_u.tolist())), "deflections_in_model": in_model, "t_reached_s": t0 if not stopped else float(out[-1]["t_start_s"] + res.t[-1]),
            "peak_dev_w_m_s": float(peak[0]), "peak_dev_q_rad_s": float(peak[1]),
            "peak_dev_theta_rad": float(peak[2]),
            "final_dev_w_m_s": float(x[iw] - tp_end.x[iw]), "final_dev_q_rad_s": float(x[iq] - tp_end.x[iq]),
            "contact_switchings": switchings, "pieces": out}
    return RampCheck(data=data, response=_joined(histories))


def _joined(histories) -> TimeResponse:
    """One history of the pieces, end to end (the first node of a piece is the last of the one before)."""
    ts, xs, us, cs, ks = [], [], [], [], []
    for k, (t0, r) in enumerate(histories):
        sl = slice(0 if k == 0 else 1, None)
        ts.append(t0 + r.t[sl])
        xs.append(r.x[sl])
        us.append(r.u[sl])
        cs.append(r.u_command[sl])
        ks.append(np.full(ts[-1].shape, k))
    last = histories[-1][1]
    return TimeResponse(t=np.concatenate(ts), x=np.concatenate(xs), state_names=last.state_names,
                        input_names=last.input_names, u=np.concatenate(us), u_command=np.concatenate(cs),
                        stopped=bool(last.stopped), message=last.message,
                        info={"pieces": len(histories), "method": "constant-speed pieces, one run each",
                              "piece": np.concatenate(ks)})


# -- the design repeated over the grid ------------------------------------------------------------------

@dataclass(frozen=True, eq=False)
class ScheduleDesign:
    """What :func:`run_schedule` designs at every grid point, read from the configuration.

    Attributes
    ----------
    method : {"place", "lqr"}
    nominal : Controller
        The design at the configuration's operating point (its feedback states are the schedule's).
    poles : ndarray or None
        Poles placed at every grid point [rad/s] (``"place"``).
    Q, R : ndarray or None
        LQR weights (``"lqr"``).
    note : str
        Where the design comes from (printed and in the report).
    warning : str
        Why the configuration's own controller was not used ("" when it was).
    """

    method: str
    nominal: Controller
    poles: np.ndarray | None
    Q: np.ndarray | None
    R: np.ndarray | None
    note: str
    warning: str = ""


def schedule_design(cfg: Config, controller: str | None = None) -> ScheduleDesign:
    """The design of the configuration (``[design]``, a :class:`DesignSpec`) to repeat over a grid.

    Parameters
    ----------
    cfg : Config
    controller : {"place", "lqr"} or None
        None: the configuration's controller, ``"place"`` or ``"lqr"`` (the reader makes it ``"place"``
        when ``[design]`` requests poles, ``poles`` or ``natural_frequency`` and ``damping``, and
        ``[simulation] controller`` is not given); a fixed gain (``"gain"``, ``"none"``, ``"schedule"``) is no method to
        repeat over a grid, and gives ``"lqr"`` (said in ``note``).

    Notes
    -----
    Every grid point gets the ``[design] feedback_states`` (default
    :func:`supercav.control.design.default_feedback_states`).  ``"place"`` places the ``[design]
    poles`` (or the damped pair of ``natural_frequency`` and ``damping``,
    :meth:`DesignSpec.resolve_poles`; with neither, the poles of the LQR design at the operating point),
    ``"lqr"`` uses the ``[design] lqr_q`` and ``lqr_r`` weights (default Bryson's rule).
    """
    spec: DesignSpec = cfg.design
    if controller not in (None, "place", "lqr"):
        raise ValueError(f"schedule --controller must be 'place' or 'lqr', got {brief(controller)}")
    note = ""
    if controller is None:
        if spec.controller in ("place", "lqr"):
            controller = spec.controller
        else:
            controller = "lqr"
            note = (f"the configuration's controller {spec.controller!r} is a fixed gain, not a design to repeat "
                    "over the grid: LQR at every point (--controller place or lqr to choose)")
    lm = linearize(trim(PitchModel(cfg.vehicle.without_cavity_memory(), cfg.op)))
    fb = tuple(spec.feedback_states or default_feedback_states(lm.point.model))
    sub = lm.reduced(fb)
    m = lm.B.shape[1]
    Q, R = bryson_weights(fb, m)
    if spec.lqr_q is not None:
        Q = np.diag(np.asarray(spec.lqr_q, dtype=float))
    if spec.lqr_r is not None:
        R = np.diag(np.asarray(spec.lqr_r, dtype=float))
    weights = "[design] lqr_q/lqr_r weights" if spec.lqr_q is not None or spec.lqr_r is not None else \
        "Bryson's-rule weights"
    lqr_spec = DesignSpec(controller="lqr", feedback_states=fb, lqr_q=spec.lqr_q, lqr_r=spec.lqr_r)
    if controller == "lqr":
        nominal = design_controller(lm, lqr_spec)
        text = f"LQR with {weights} on {', '.join(fb)} at every grid point"
        return ScheduleDesign("lqr", nominal, None, Q, R, text, note)
    if spec.poles is not None:
        poles, source = np.asarray(spec.poles, dtype=complex), "the [design] poles"
    elif spec.natural_frequency is not None:
        poles = spec.resolve_poles(np.linalg.eigvals(sub.A))
        source = f"the [design] pair (natural frequency {spec.natural_frequency:g} rad/s, damping {spec.damping:g})"
    else:
        poles, source = design_controller(lm, lqr_spec).design.poles, f"the poles of the LQR design ({weights})"
    if poles.size != len(fb):
        raise ValueError(f"[design]: {poles.size} poles requested for {len(fb)} feedback states {fb}; give one pole "
                         "per feedback state, or [design] feedback_states")
    nominal = design_controller(lm, DesignSpec(controller="place", poles=tuple(poles), feedback_states=fb))
    text = (f"robust placement of {source} ({', '.join(_pole(z) for z in poles)} rad/s) on {', '.join(fb)} at "
            "every grid point")
    return ScheduleDesign("place", nominal, poles, None, None, text)


def _pole(z) -> str:
    z = complex(z)
    return f"{z.real:.5g}" if z.imag == 0 else f"{z.real:.5g}{z.imag:+.5g}i"


def grid_warnings(schedule: GainSchedule, speeds, sigma: float) -> list:
    """Warnings for operating points off the schedule's grid (the gains are held at the edge values there)."""
    lo, hi = min(speeds), max(speeds)
    out = []
    s0, s1 = schedule.speeds[0], schedule.speeds[-1]
    if lo < s0 or hi > s1:
        out.append(f"the ramp ({lo:g} to {hi:g} m/s) leaves the schedule's speed grid ({s0:g} to {s1:g} m/s): "
                   "outside it the gains are held at the edge values, untested")
    g0, g1 = schedule.sigmas[0], schedule.sigmas[-1]
    if not g0 <= sigma <= g1:
        out.append(f"the ramp's sigma {sigma:g} is outside the schedule's sigma grid ({g0:g} to {g1:g}): the gains "
                   "are held at the edge values")
    return out


@dataclass(frozen=True, eq=False)
class ScheduleJob:
    """Everything ``supercav schedule`` computes.

    Attributes
    ----------
    config : Config
    design : ScheduleDesign
    result : ScheduleResult
        The schedule and its off-grid check.
    ramp, ramp_fixed : RampCheck or None
        The ramp flown with the scheduled gain and with the gain held at its start speed.
    warnings : tuple of str
        The ramp leaving the grid, a fixed-gain configuration.
    """

    config: Config
    design: ScheduleDesign
    result: ScheduleResult
    ramp: RampCheck | None = None
    ramp_fixed: RampCheck | None = None
    warnings: tuple = ()


def run_schedule(cfg: Config, speeds, sigmas, controller: str | None = None, *, ramp=None,
                 segments: int | None = None) -> ScheduleJob:
    """The configuration's design over the ``speeds x sigmas`` grid and, with ``ramp = (A, B, T)``, the
    schedule (and, for comparison, the gain held at ``A``) flown from ``A`` to ``B`` m/s over ``T`` s.

    Parameters
    ----------
    cfg : Config
    speeds, sigmas : array_like
        Grid [m/s], [-], increasing.
    controller : {"place", "lqr"} or None
        See :func:`schedule_design`.
    ramp : tuple of float, optional
        ``(speed_a [m/s], speed_b [m/s], duration [s])``.
    segments : int, optional
        Constant-speed pieces of the ramp (:func:`ramp_check`).

    Returns
    -------
    ScheduleJob
    """
    design = schedule_design(cfg, controller)
    res = build_schedule(cfg.vehicle, cfg.op, design.nominal, speeds, sigmas, design.method, poles=design.poles,
                         Q=design.Q, R=design.R)
    warns = [design.warning] if design.warning else []
    rc = fixed = None
    if ramp is not None:
        a, b, duration = ramp
        warns += grid_warnings(res.schedule, (a, b), cfg.op.sigma)
        rc = ramp_check(cfg, res.schedule, a, b, duration, segments=segments)
        fixed = ramp_check(cfg, res.schedule, a, b, duration, segments=rc["segments"], dt=rc["dt_s"], scheduled=False)
    return ScheduleJob(cfg, design, res, rc, fixed, tuple(warns))

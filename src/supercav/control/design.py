"""The one controller type: a state-feedback gain over named states, designed from a design spec.

``u = u_trim - K (x - x_trim)`` with the closed loop ``A - B K`` (scipy, python-control and MATLAB
convention).  :func:`design_controller` turns a :class:`DesignSpec` (the ``[design]`` section of a
configuration and the ``[simulation] controller`` choice) into a :class:`Controller` on a linear
model: robust pole placement (:mod:`supercav.control.placement`), LQR with Bryson's-rule weights,
a gain given in the configuration or a file, the open loop, or a gain schedule over speed and
cavitation number (:mod:`supercav.control.schedule`).  Every job of the package (``analyze``,
``simulate``, ``schedule``, ``montecarlo``, ``reproduce``) uses this type; the gain knows the names
of its states and inputs.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from supercav._validate import brief
from supercav.control.names import CONTROLLERS
from supercav.control.core import BRYSON_INPUT_SCALE, BRYSON_STATE_SCALE, bryson_weights, loop_margins, lqr
from supercav.control.placement import place
from supercav.control.schedule import GainSchedule, ScheduledStateFeedback, schedule_from_data
from supercav.simulate.closedloop import constant_policy, linear_state_feedback

__all__ = ["CONTROLLERS", "DesignSpec", "Controller", "design_controller", "controller_from_data",
           "default_feedback_states", "bryson_weights", "BRYSON_STATE_SCALE", "BRYSON_INPUT_SCALE"]


def _floats(name, value) -> tuple | None:
    if value is None:
        return None
    arr = np.asarray(value, dtype=float)
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"[design] {name} contains NaN or inf")
    return tuple(arr.tolist()) if arr.ndim == 1 else tuple(tuple(r) for r in arr.tolist())


@dataclass(frozen=True)
class DesignSpec:
    """What controller to design (``[design]`` and ``[simulation] controller`` of a configuration).

    Attributes
    ----------
    controller : {"place", "lqr", "gain", "none", "schedule"}
        The design method (default ``"lqr"``; the configuration reader makes it ``"place"`` when
        ``[design]`` requests poles and ``[simulation] controller`` is not given, ``"gain"`` for a
        ``[design] gain``).
    poles : tuple of complex or None
        Requested closed-loop poles [rad/s] of ``"place"`` (one per feedback state); None: the damped
        pair of ``natural_frequency`` and ``damping`` (:meth:`resolve_poles`) when ``natural_frequency``
        is given, else the poles of the default LQR design (every command alike).
    natural_frequency : float or None
        [rad/s] of the damped pair of ``"place"`` (two feedback states).
    damping : float
        Damping ratio of that pair [-], > 0.
    gain : tuple of tuple of float or None
        Gain over ``feedback_states`` [rad per state unit] of ``"gain"`` (one row per input).
    feedback_states : tuple of str or None
        States fed back (default :func:`default_feedback_states`).
    lqr_q, lqr_r : tuple of float or None
        Diagonals of the LQR weights (default: Bryson's rule, :data:`BRYSON_STATE_SCALE`).
    schedule : str or None
        Path of a gain schedule file of ``supercav schedule`` (``"schedule"``).
    """

    controller: str = "lqr"
    poles: tuple | None = None
    natural_frequency: float | None = None
    damping: float = 0.7
    gain: tuple | None = None
    feedback_states: tuple | None = None
    lqr_q: tuple | None = None
    lqr_r: tuple | None = None
    schedule: str | None = None

    def __post_init__(self):
        if self.controller not in CONTROLLERS:
            raise ValueError(f"controller must be one of {', '.join(CONTROLLERS)}, got {brief(self.controller)}")
        if self.poles is not None:
            p = np.asarray(self.poles, dtype=complex)
            if p.ndim != 1 or not np.all(np.isfinite(p)):
                raise ValueError("[design] poles must be a list of finite [re, im] pairs [rad/s]")
            object.__setattr__(self, "poles", tuple(complex(z) for z in p))
        if self.natural_frequency is not None and not (math.isfinite(self.natural_frequency)
                                                       and self.natural_frequency > 0):
            raise ValueError(f"[design] natural_frequency must be > 0 [rad/s], got {brief(self.natural_frequency)}")
        if not (math.isfinite(self.damping) and self.damping > 0):
            raise ValueError(f"[design] damping must be > 0 [-], got {brief(self.damping)}")
        object.__setattr__(self, "gain", _floats("gain", self.gain))
        for name in ("lqr_q", "lqr_r"):
            object.__setattr__(self, name, _floats(name, getattr(self, name)))
        if self.feedback_states is not None:
            object.__setattr__(self, "feedback_states", tuple(self.feedback_states))
        if self.controller == "gain" and self.gain is None:
            raise ValueError("controller 'gain' needs [design] gain = [[...], [...]] (rad per state unit)")
        if self.controller == "schedule" and self.schedule is None:
            raise ValueError('controller \'schedule\' needs a gain schedule file: [simulation] schedule = '
                             '"path/to/schedule.toml" or --schedule FILE (a file written by supercav schedule)')

    def resolve_poles(self, open_loop_eigenvalues) -> np.ndarray:
        """The requested poles: explicit, or the damped pair of ``natural_frequency`` and ``damping``."""
        if self.poles is not None:
            return np.asarray(self.poles, dtype=complex)
        wn = self.natural_frequency or 2.0 * float(np.max(np.abs(open_loop_eigenvalues)))
        z = self.damping
        if z >= 1.0:
            r = math.sqrt(z * z - 1.0)
            return np.array([-wn * (z - r), -wn * (z + r)], dtype=complex)
        wd = wn * math.sqrt(1.0 - z * z)
        return np.array([-z * wn + 1j * wd, -z * wn - 1j * wd])


@dataclass(frozen=True, eq=False)
class Controller:
    """State feedback ``u = u_trim - K (x - x_trim)`` over named states, with an optional gain schedule.

    Attributes
    ----------
    name : str
        ``"place"``, ``"lqr"``, ``"gain"``, ``"none"``, ``"schedule"`` or ``"file"``.
    K : ndarray, shape (m, n)
        Gain over all states ``state_names`` [rad per state unit] (zero columns for the states not fed
        back); with a schedule, the gain at the design point.
    state_names, input_names : tuple of str
    feedback_states : tuple of str
    poles : ndarray
        Closed-loop poles ``eig(A - B K)`` of the linear model it was designed on [rad/s].
    margins : tuple of LoopMargins
        Gain, phase and delay margins of each input loop on the feedback states (empty when the
        nominal loop is unstable: undefined).
    note : str
        How it was designed.
    schedule : GainSchedule or None
        Gains over speed and cavitation number; :meth:`gains` interpolates them.
    design : Placement, LQRResult or None
        The result of the design method.
    """

    name: str
    K: np.ndarray
    state_names: tuple
    input_names: tuple
    feedback_states: tuple
    poles: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=complex))
    margins: tuple = ()
    note: str = ""
    schedule: GainSchedule | None = None
    design: object = None

    def __post_init__(self):
        K = np.asarray(self.K, dtype=float)
        if K.shape != (len(self.input_names), len(self.state_names)):
            raise ValueError(f"Controller.K must have the shape (inputs, states) = ({len(self.input_names)}, "
                             f"{len(self.state_names)}), got {K.shape}")
        if not np.all(np.isfinite(K)):
            raise ValueError(f"Controller.K must be finite, got {brief(K.tolist())}")
        object.__setattr__(self, "K", K)
        for name in ("state_names", "input_names", "feedback_states"):
            object.__setattr__(self, name, tuple(getattr(self, name)))
        bad = [s for s in self.feedback_states if s not in self.state_names]
        if bad:
            raise ValueError(f"feedback states {bad} are not states of the model {self.state_names}")

    @property
    def feedback_gain(self) -> np.ndarray:
        """``K`` on the feedback states only, shape (m, n_fb)."""
        return self.K[:, [self.state_names.index(s) for s in self.feedback_states]]

    def gains(self, speed, sigma) -> np.ndarray:
        """Gains over all states at ``speed`` [m/s], ``sigma`` [-] (arrays (N,)), shape (N, m, n): the
        scheduled ones (bilinear, held at the grid's edges), or the fixed ``K`` repeated."""
        speed = np.atleast_1d(np.asarray(speed, dtype=float))
        if self.schedule is None:
            return np.broadcast_to(self.K, (speed.shape[0],) + self.K.shape)
        return self.schedule.full_gain_at(speed, sigma, self.state_names)

    def closed_loop(self, A, B) -> np.ndarray:
        """``A - B K`` (``A``, ``B`` of one model or with a leading sample axis)."""
        return np.asarray(A) - np.asarray(B) @ self.K

    def policy(self, x_trim, u_trim, *, speed=None, sigma=None):
        """The controller as a policy ``policy(t, x_measured) -> u_command`` of the closed-loop integrator.

        ``u = u_trim - K (x - x_trim)``; with a schedule the gain is interpolated at the measured speed
        (the ``u`` state, or ``speed`` at constant speed) and ``sigma``
        (:class:`supercav.control.schedule.ScheduledStateFeedback`); ``"none"`` holds ``u_trim``.
        """
        if self.name == "none":
            return constant_policy(u_trim)
        if self.schedule is not None:
            return ScheduledStateFeedback(self.schedule, x_trim, u_trim, self.state_names, speed, sigma)
        return linear_state_feedback(self.K, x_trim, u_trim)


def default_feedback_states(model) -> tuple:
    """All states at constant speed; ``(w, q)`` (the paper's model (32)) at dynamic speed."""
    return tuple(model.state_names) if not model.dynamic_speed else ("w", "q")


def _margins(sub, Ks) -> tuple:
    try:
        return tuple(loop_margins(sub.A, sub.B, Ks, sub.input_names))
    except ValueError:
        return ()  # unstable nominal loop: margins undefined (reported as such)


def _finish(name, lm, fb, Ks, note, schedule=None, design=None) -> Controller:
    n, m = len(lm.state_names), lm.B.shape[-1]
    K = np.zeros((m, n))
    K[:, [lm.state_names.index(s) for s in fb]] = Ks
    sub = lm.reduced(fb)
    return Controller(name=name, K=K, state_names=lm.state_names, input_names=lm.input_names,
                      feedback_states=tuple(fb), poles=np.linalg.eigvals(lm.A - lm.B @ K), margins=_margins(sub, Ks),
                      note=note, schedule=schedule, design=design)


def design_controller(lm, spec: DesignSpec, *, poles=None, schedule: GainSchedule | None = None) -> Controller:
    """Design the controller of ``spec`` on the linear model ``lm`` (one model, with its trim point).

    Parameters
    ----------
    lm : LinearModel
        Full linear model (every state); the design is made on ``spec.feedback_states``.
    spec : DesignSpec
    poles : sequence of complex, optional
        Poles for ``"place"`` in place of ``spec.poles`` (default: ``spec.poles``, else the damped pair of
        ``spec.natural_frequency`` and ``spec.damping``, else the poles of the default LQR design).
    schedule : GainSchedule, optional
        The gain schedule of ``"schedule"`` (the file ``spec.schedule``, read by :mod:`supercav.io.config`).

    Returns
    -------
    Controller

    Examples
    --------
    >>> from supercav.vehicle import preset
    >>> from supercav.eom import PitchModel
    >>> from supercav.trimming import trim
    >>> from supercav.linearization import linearize
    >>> lm = linearize(trim(PitchModel(*preset("dk2003"))))
    >>> c = design_controller(lm, DesignSpec(controller="lqr"))
    >>> c.feedback_states, bool(all(c.poles.real < 0))
    (('z', 'theta', 'w', 'q'), True)
    """
    if lm.A.ndim != 2:
        raise ValueError("design_controller needs one linear model, not a batch")
    sched = None
    if spec.controller == "schedule":
        if not isinstance(schedule, GainSchedule):
            raise ValueError(f"controller 'schedule' needs the gain schedule {spec.schedule!r} read "
                             "(supercav.io.config.load_schedule)")
        sched = schedule
        if spec.feedback_states is not None and tuple(spec.feedback_states) != sched.feedback_states:
            raise ValueError(f"[design] feedback_states {tuple(spec.feedback_states)} differ from those of the "
                             f"gain schedule {sched.feedback_states}")
        fb = sched.feedback_states
    else:
        fb = tuple(spec.feedback_states or default_feedback_states(lm.point.model))
    unknown = [s for s in fb if s not in lm.state_names]
    if unknown:
        raise ValueError(f"feedback states {unknown} are not states of the model {lm.state_names}")
    sub = lm.reduced(fb)
    m = lm.B.shape[1]
    if spec.controller == "none":
        return _finish("none", lm, fb, np.zeros((m, len(fb))), "open loop: deflections held at trim")
    if spec.controller == "gain":
        Ks = np.asarray(spec.gain, dtype=float)
        if Ks.shape != (m, len(fb)):
            raise ValueError(f"[design] gain must be {m}x{len(fb)} over the feedback states {fb}, got {Ks.shape}")
        return _finish("gain", lm, fb, Ks, "gain given in the configuration")
    if sched is not None:
        op = lm.point.model.op
        Ks = sched.gain_at(op.speed, op.sigma)[0]
        note = (f"gain schedule ({len(sched.speeds)} x {len(sched.sigmas)} grid), here at speed {op.speed:g} m/s, "
                f"sigma {op.sigma:g}; re-evaluated at the current speed during the run")
        return _finish("schedule", lm, fb, Ks, note, schedule=sched)
    Q, R = bryson_weights(fb, m)
    for name, w, k in (("lqr_q", spec.lqr_q, len(fb)), ("lqr_r", spec.lqr_r, m)):
        if w is not None and len(w) != k:  # checked before the diagonal matrix is built (k x k, not len x len)
            raise ValueError(f"[design] lqr_q needs {len(fb)} entries (one per feedback state {', '.join(fb)}) and "
                             f"lqr_r {m} (one per input), got {len(w)} in {name}")
    if spec.lqr_q is not None:
        Q = np.diag(np.asarray(spec.lqr_q, dtype=float))
    if spec.lqr_r is not None:
        R = np.diag(np.asarray(spec.lqr_r, dtype=float))
    if spec.controller == "lqr":
        lq = lqr(sub.A, sub.B, Q, R)
        return _finish("lqr", lm, fb, lq.K, "LQR (Bryson's rule weights)" if spec.lqr_q is None else "LQR", design=lq)
    requested = poles if poles is not None else spec.poles
    default = requested is None and spec.natural_frequency is None
    if requested is None:  # the damped pair of [design] natural_frequency, else the poles of the default LQR design
        requested = (lqr(sub.A, sub.B, Q, R).poles if default else spec.resolve_poles(np.linalg.eigvals(sub.A)))
    requested = np.asarray(requested, dtype=complex)
    if requested.size != len(fb):
        raise ValueError(f"[design] poles: {requested.size} given for {len(fb)} feedback states {fb}")
    pl = place(sub.A, sub.B, requested, state_names=sub.state_names, input_names=sub.input_names)
    note = (f"robust pole placement ({pl.method}), kappa_2(X) = {pl.cond_X:.3g}"
            + ("; poles of the default LQR design" if default else ""))
    return _finish("place", lm, fb, pl.K, note, design=pl)


def controller_from_data(data: dict, lm, source: str = "controller file") -> Controller:
    """A :class:`Controller` from the content of a gain file or a gain schedule file.

    A gain file holds ``feedback_states = [...]`` and ``gain = [[...], ...]`` (one row per input
    ``delta_c``, ``delta_f``, one column per feedback state [rad per state unit]); a schedule file
    (written by ``supercav schedule``) holds ``speeds``, ``sigmas``, ``feedback_states`` and ``gains``.
    The files are read by :func:`supercav.io.config.load_controller`.
    """
    p = source
    if "speeds" in data or "gains" in data:
        sched = schedule_from_data(data, source=str(p))
        unknown = [s for s in sched.feedback_states if s not in lm.state_names]
        if unknown:
            raise ValueError(f"controller file {str(p)!r}: feedback states {unknown} are not states of the model "
                             f"{lm.state_names}")
        op = lm.point.model.op
        return _finish("schedule", lm, sched.feedback_states, sched.gain_at(op.speed, op.sigma)[0],
                       f"gain schedule read from {p} ({len(sched.speeds)} x {len(sched.sigmas)} grid)",
                       schedule=sched)
    if "gain" not in data:
        raise ValueError(f"controller file {str(p)!r} needs gain = [[...], ...] and feedback_states = [...]"
                         " (or a gain schedule: speeds, sigmas, gains)")
    g = data["gain"]
    fb = data.get("feedback_states")
    if not isinstance(fb, list) or not all(isinstance(s, str) for s in fb) or not fb:
        raise ValueError(f"controller file {str(p)!r}: feedback_states must be a list of state names")
    try:
        K = np.array(g, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"controller file {str(p)!r}: gain must be a matrix of numbers") from None
    m = lm.B.shape[-1]
    if K.shape != (m, len(fb)):
        raise ValueError(f"controller file {str(p)!r}: gain must be {m}x{len(fb)} numbers "
                         f"(inputs x feedback states), got shape {K.shape}")
    if not np.all(np.isfinite(K)):
        raise ValueError(f"controller file {str(p)!r}: gain must be finite, got {brief(K.tolist())}")
    unknown = [s for s in fb if s not in lm.state_names]
    if unknown:
        raise ValueError(f"controller file {str(p)!r}: feedback states {unknown} are not states of the model "
                         f"{lm.state_names}")
    return _finish("file", lm, tuple(fb), K, f"gain read from {p}")


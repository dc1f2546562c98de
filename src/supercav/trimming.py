"""Trim: the benchmark condition of [Cao2011, eq. 14].

Straight level flight at ``u_0``: ``w = q = theta = 0``, the hydrodynamic
z-force balancing the weight (``-m g cos(theta_0) = F_0``, eq. 14), zero
pitching moment, and the thrust balancing the drag.  Solved for the two
deflections by Newton's method on the analytic Jacobian, for one vehicle or for
N vehicles at once (one vectorised iteration; a scalar is N = 1).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from supercav._validate import brief, as_value, require
from supercav.eom import INPUT_NAMES, PitchModel
from supercav.rigidbody import gravity_partials

INPUT_INDEX = {name: i for i, name in enumerate(INPUT_NAMES)}

__all__ = ["TrimError", "TrimPoint", "trim"]

#: Largest trim deflection [rad] inside the validity of eqs. (1), (7)-(8):
#: c_l = C cos(e) sin(e) peaks at 45 deg, beyond which more deflection gives less lift.  The linear
#: forces of the benchmark [DK2003] have no such peak; the same bound is applied to them as the edge of
#: their small-angle reading, not because their law stalls there
#: (:func:`supercav.runs.check.deflection_bound_reason` says which applies to a composition).
MAX_TRIM_DEFLECTION = math.pi / 4


class TrimError(ValueError):
    """No trim exists (or none was found) for the requested condition."""


@dataclass(frozen=True)
class TrimPoint:
    """Result of :func:`trim`.

    Attributes
    ----------
    model : PitchModel
        The model with the trim thrust set.
    x : ndarray
        Trim state (level flight; ``w = q = theta = 0`` for the paper's trim).
    u : ndarray, shape (2,)
        Trim deflections ``(delta_c, delta_f)`` [rad].
    thrust : float
        Thrust balancing the drag [N].
    residual : ndarray
        ``(F_z + m g cos(theta) [N], M [N m])`` at the solution, preceded by
        ``m du/dt [N]`` with ``speed = "dynamic"``.
    iterations : int
        Newton iterations used.
    forces : dict
        Cavitator, fin and planing z-forces [N] at trim, and the weight.
    contact : bool or ndarray of bool
        True at a planing equilibrium (tail on the cavity wall).
    failed : bool or ndarray of bool
        For N samples: the samples without a trim (recorded inside
        :func:`supercav._validate.collecting`; their arrays are NaN).
    """

    model: PitchModel
    x: np.ndarray
    u: np.ndarray
    thrust: float
    residual: np.ndarray
    iterations: int
    forces: dict
    contact: object = False
    failed: object = False

    @property
    def n_samples(self) -> int | None:
        """N for a batch of samples, else None."""
        return self.model.n_samples


_FREE = ("delta_c", "delta_f", "w")


def _at(value, i):
    return value if i is None or np.ndim(value) == 0 else np.asarray(value).reshape(-1)[i]


def trim(model: PitchModel, *, free=("delta_c", "delta_f"), inputs=None, w=0.0,
         w_guess=None, tol: float = 1e-10, max_iter: int = 50) -> TrimPoint:
    """Solve the level-flight trim of eq. (14), for one vehicle or N at once.

    Parameters
    ----------
    model : PitchModel
        Vehicle at its operating point (numbers, or arrays over N samples: every sample is
        solved by the same Newton iteration, frozen once converged, so its result does not
        depend on the other samples).
    free : pair of {"delta_c", "delta_f", "w"}
        The two unknowns.  Default: both deflections at ``w = 0`` (the paper).
        ``("delta_c", "w")`` with ``inputs = (None, delta_f)`` finds a planing
        equilibrium: the tail resting on the cavity wall carries part of the weight.
    inputs : pair of float or None, optional
        Fixed deflections [rad] for the inputs that are not free (default 0).
    w : float
        Heave velocity of the reference point [m/s] when ``"w"`` is not free.
    w_guess : float, optional
        Starting value of ``w`` when it is free (e.g. beyond the contact boundary).
    tol : float
        Convergence tolerance on the force and moment residuals relative to
        the weight ``m g`` and ``m g L``.
    max_iter : int
        Newton iteration limit.

    Returns
    -------
    TrimPoint
        For N samples the arrays have a leading sample axis.

    Raises
    ------
    TrimError
        When the fins give no force (entirely inside the cavity), when the
        unknowns have no authority over the force and moment, when Newton's
        method does not converge, or when the solution needs a deflection
        beyond +-45 deg (outside the validity of eqs. 1, 7-8).  For N samples
        inside :func:`supercav._validate.collecting` the failing samples are
        recorded (with the same messages) and their results are NaN.

    Notes
    -----
    Residuals are in newtons: ``F_z + m g cos(theta)`` and the moment ``M`` about
    the CG; level flight fixes ``theta = atan(w / u_0)``; with ``speed =
    "dynamic"`` the thrust is set to balance the axial force.  Newton's method
    on the analytic Jacobian of these two residuals
    (:meth:`supercav.eom.PitchModel.force_partials`).

    Examples
    --------
    >>> from supercav.vehicle import preset
    >>> v, op = preset("paper")
    >>> tp = trim(PitchModel(v, op))
    >>> bool(abs(tp.residual[1]) < 1e-6)
    True
    """
    v = model.vehicle
    m, g = v.mass.mass, v.water.gravity
    N = model.n_samples
    shape = () if N is None else (N,)
    weight = m * g * np.ones(shape)
    scale = np.stack([weight, weight * v.body.length], axis=-1)
    free = tuple(free)
    if len(free) != 2 or len(set(free)) != 2 or any(f not in _FREE for f in free):
        raise ValueError(f"trim: free must be two of {', '.join(_FREE)}, got {brief(free)}")
    fixed_u = np.zeros(2) if inputs is None else np.array([0.0 if a is None else float(a) for a in inputs])
    if not np.all(np.isfinite(fixed_u)) or fixed_u.shape != (2,):
        raise ValueError(f"trim: inputs must be two finite deflections [rad], got {brief(inputs)}")
    uses_fins = "delta_f" in free or fixed_u[1] != 0.0
    active = np.ones(shape, dtype=bool)
    if uses_fins:
        no_fins = np.asarray(model.fin_reference_area) <= 0.0
        tip = v.body.radius + (v.fins.span if v.fins.span is not None else 0.0)
        _fail(no_fins, lambda i: (
            f"no trim exists: the fins are entirely inside the cavity (cavity radius at the fins "
            f"{_at(model.cavity_radius_fins, i):.4g} m >= fin tip radius {_at(tip, i):.4g} m),"
            " so they give no force; the vehicle is not controllable by the fins"), active)
    iw = model.state_names.index("w")
    ith = model.state_names.index("theta")

    def unpack(p):
        u = np.broadcast_to(fixed_u, shape + (2,)).copy()
        ww = np.broadcast_to(np.asarray(w, dtype=float), shape).copy()
        for k, name in enumerate(free):
            if name == "w":
                ww = p[..., k]
            else:
                u[..., INPUT_INDEX[name]] = p[..., k]
        return model.trim_state(ww), u

    def residual_and_jacobian(p):
        x, u = unpack(p)
        ev, dFz, dM, _ = model.force_partials(x, u)
        theta = x[..., ith]
        res = np.stack(np.broadcast_arrays(ev.fz + ev.weight_z, ev.moment), axis=-1)   # eq. (14), the model's weight
        cols = []
        for name in free:
            if name == "w":  # d/dw of the state: w_cg (q = 0), and theta = atan(w/u0) in the weight term
                u0 = model.op.speed
                dth = 1.0 / u0 if model.small_angle else u0 / (u0**2 + x[..., iw] ** 2)
                dgz = gravity_partials(g, theta, model.small_angle)[1] * dth
                cols.append((dFz[1] + m * dgz, dM[1]))
            else:
                k = 3 + INPUT_INDEX[name]
                cols.append((dFz[k], dM[k]))
        J = np.empty(shape + (2, 2))
        for k, (a, b) in enumerate(cols):
            J[..., 0, k], J[..., 1, k] = a, b
        return res, J

    p = np.zeros(shape + (2,))
    for k, name in enumerate(free):
        if name == "w" and w_guess is not None:
            p[..., k] = w_guess
    its = np.zeros(shape, dtype=int)
    with np.errstate(all="ignore"):
        res, J = residual_and_jacobian(p)
        for it in range(1, max_iter + 1):
            done = np.all(np.abs(res) <= tol * scale, axis=-1)
            active &= ~done
            if not active.any():
                break
            its = np.where(active, it, its)
            Js = J / scale[..., :, None]
            det = Js[..., 0, 0] * Js[..., 1, 1] - Js[..., 0, 1] * Js[..., 1, 0]
            fro2 = np.sum(Js**2, axis=(-2, -1))
            singular = active & (~np.isfinite(det) | (np.abs(det) * 1e12 < fro2))  # kappa_2 > ~1e12
            _fail(singular, lambda i, p=p: (  # p bound now: a collected reason is read after the loop
                f"no trim exists: {' and '.join(free)} have no authority over the force and moment"
                f" at {dict(zip(free, np.round(_row(p, i), 6).tolist()))} (singular Jacobian)"), active)
            dt = J[..., 0, 0] * J[..., 1, 1] - J[..., 0, 1] * J[..., 1, 0]
            dt = np.where(active, dt, 1.0)
            step0 = (J[..., 1, 1] * res[..., 0] - J[..., 0, 1] * res[..., 1]) / dt
            step1 = (J[..., 0, 0] * res[..., 1] - J[..., 1, 0] * res[..., 0]) / dt
            p_new = p - np.stack([step0, step1], axis=-1)
            p = np.where(active[..., None], p_new, p)
            _, u_now = unpack(p)
            big = active & np.any(np.abs(u_now) > MAX_TRIM_DEFLECTION, axis=-1)
            _fail(big, lambda i, u_now=u_now: (
                f"no trim within +-45 deg of deflection: the iteration reached delta = "
                f"{np.degrees(_row(u_now, i)).round(2).tolist()} deg; the surfaces cannot carry the weight"
                f" {_at(weight, i):.4g} N at {_at(model.op.speed, i):g} m/s"), active)
            if not active.any():
                break
            res_new, J_new = residual_and_jacobian(p)
            res = np.where(active[..., None], res_new, res)
            J = np.where(active[..., None, None], J_new, J)
        else:
            done = np.all(np.abs(res) <= tol * scale, axis=-1)
            _fail(active & ~done, lambda i, res=res: (
                f"trim did not converge in {max_iter} iterations (residual {_row(res, i).tolist()} N, N m)"), active)
    failed = ~np.all(np.abs(res) <= tol * scale, axis=-1) | ~np.all(np.isfinite(p), axis=-1)
    if N is not None:
        p = np.where(failed[:, None], np.nan, p)
    x, u = unpack(p)
    ev = model.evaluate(x, u, partials=False, check=False)
    tmodel = model
    if model.dynamic_speed:
        # the thrust balances the axial force and the weight's axial component (the udot of rigid_body_rates)
        tmodel = model.with_thrust(as_value(-ev.fx + ev.weight_x))
        ev = tmodel.evaluate(x, u, partials=False, check=False)
    residual_out = np.stack(np.broadcast_arrays(ev.fz + ev.weight_z, ev.moment), axis=-1)
    if tmodel.dynamic_speed:
        residual_out = np.concatenate([(ev.xdot[..., 0] * m)[..., None], residual_out], axis=-1)
    return TrimPoint(
        model=tmodel,
        x=x,
        u=u,
        thrust=tmodel.thrust,
        residual=residual_out,
        iterations=as_value(its) if N is not None else int(its),
        forces={"cavitator_fz_N": ev.cavitator.fz, "fins_fz_N": ev.fins.fz, "planing_fz_N": ev.planing.fz,
                "weight_N": as_value(weight)},
        contact=ev.planing.contact if N is not None else bool(ev.planing.contact),
        failed=failed if N is not None else False,
    )


def _row(a, i):
    a = np.asarray(a)
    return a if i is None or a.ndim == 1 else a[i]


def _fail(bad, message, active) -> None:
    """Raise a TrimError for one vehicle; record the failing samples and deactivate them for a batch."""
    if np.ndim(bad) == 0:
        if bool(bad):
            try:
                require(True, message)
            except ValueError as exc:
                raise TrimError(str(exc)) from None
            active[...] = False
        return
    if not bad.any():
        return
    try:
        require(bad, message)
    except ValueError as exc:
        raise TrimError(str(exc)) from None
    active &= ~bad

"""Nonlinear pitch-plane equations of motion, [Cao2011, eqs. 12-13] and [DK2003].

One rigid-body model for every composition of :class:`supercav.vehicle.Components`.
About the centre of gravity, in the body frame (x forward, z down),

.. math::

    m(\\dot u_b + q w_{cg} + g_x) = F_x + T                      \\qquad(\\text{speed} = \\text{dynamic})

    m(\\dot w_{cg} - q u_b - g_z) = F_z                           \\qquad\\text{(12), } p = v = 0

    I_y \\dot q = M = -x_c F_{z,c} - x_f F_{z,f} - x_t F_{z,p}     \\qquad\\text{(13), (10)-(11)}

    \\dot\\theta = q

with ``g_x = g sin(theta), g_z = g cos(theta)`` (exact kinematics) or
``g theta, g`` (small angle).  Every moment is the moment of its own force
about the CG, ``M_y = z F_x - x F_z`` with all forces on the body axis.

The state ``w`` is the heave velocity of the *reference point* at body
``x_ref`` (the CG, or the cavitator as in the benchmark):
``w = w_cg - q x_ref``, so ``dw/dt = dw_cg/dt - x_ref dq/dt``.  ``z`` is the
depth of that point: ``dz/dt = -u sin(theta) + w cos(theta)`` (exact) or
``w - u theta`` (small angle, the benchmark's ``dz/dt = w - V theta``).  Written
about the cavitator with the benchmark's forces this is exactly the benchmark's
``M [dw/dt; dq/dt] = ...`` (the mass matrix of a rigid body about a point ahead
of its CG); the tests check that identity.

One model for one vehicle or N at once: every parameter of the vehicle and the operating point
may be a number or an array over samples (shape ``(N,)``), and the state ``x`` a vector ``(n,)`` or
an array ``(N, n)`` (AeroSandbox's dynamics classes hold scalars or arrays alike).  The right-hand
side, the analytic Jacobian, the planing switching function and the divergence bounds are written
once and serve both; a batch is a :class:`PitchModel` whose fields are arrays (Monte Carlo, gain
schedules), and its checks then record each bad sample with its own reason inside
:func:`supercav._validate.collecting`.

The paper has no propulsion model; with ``speed = "dynamic"`` a constant
thrust ``T`` along the body axis, set by the trim to balance the drag, makes
``u_0`` an equilibrium ("u_0 is obtained by mathematical method", sec. 4.1).
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, field

import numpy as np

from supercav._validate import as_value, finite, finite_array, is_batch, require, stack_last, take_samples
from supercav.jacobian import force_partials, jacobian
from supercav.rigidbody import rigid_body_rates
from supercav.hydro.cavity import cavity_length
from supercav.hydro.planing import PlaningForce, immersion, planing_force
from supercav.hydro.surface import (SurfaceForce, linear_surface_force, linear_surface_terms, surface_force,
                                    surface_terms)
from supercav.vehicle import OperatingPoint, Vehicle

__all__ = ["STATE_NAMES", "CONSTANT_SPEED_STATES", "INPUT_NAMES", "PitchModel", "Evaluation", "BOUND_W_OVER_SPEED",
           "BOUND_Q", "BOUND_THETA", "BOUND_U_OVER_SPEED", "BOUND_Z"]

#: States of the ``speed = "dynamic"`` model (the paper's full pitch plane).
STATE_NAMES = ("u", "w", "q", "theta", "z")
#: States of the ``speed = "constant"`` model (the benchmark's order).
CONSTANT_SPEED_STATES = ("z", "theta", "w", "q")
INPUT_NAMES = ("delta_c", "delta_f")

#: Divergence bounds of :meth:`PitchModel.bounds`: heave ``|w| > 0.2 u_0`` (an angle of attack
#: beyond 11 deg, far outside the small-angle cavity and planing models), ``|q| > 100 rad/s``,
#: ``|theta| > 90 deg``, ``|u| > 10 u_0``, ``|z| > 1 km``.
BOUND_W_OVER_SPEED = 0.2
BOUND_Q = 100.0
BOUND_THETA = np.pi / 2
BOUND_U_OVER_SPEED = 10.0
BOUND_Z = 1e3


@dataclass(frozen=True)
class Evaluation:
    """State derivative and the forces behind it (numbers, or arrays over samples).

    Attributes
    ----------
    xdot : ndarray
        Time derivative of the state, shape ``(n,)`` or ``(N, n)``.
    cavitator, fins : SurfaceForce
        Body-frame forces [N] of the cavitator and the fins with their partials.
    planing : PlaningForce
        Planing force at the transom [N] (zero without contact or model).
    fz, fx : float or ndarray
        Total hydrodynamic body-z and body-x forces [N] (without thrust).
    moment : float or ndarray
        Pitching moment about the CG [N m].
    transom_offset : float or ndarray
        Offset ``d`` of the transom from its cavity section [m] (planing geometry).
    weight_x, weight_z : float or ndarray
        Body-axis components of the weight in the rates, ``m g_x`` and ``m g_z`` [N] (:func:`rigid_body_rates`):
        the trim balances ``F_z + m g_z`` (eq. 14) and the thrust ``-F_x + m g_x``.
    """

    xdot: np.ndarray
    cavitator: SurfaceForce
    fins: SurfaceForce
    planing: PlaningForce
    fz: object
    fx: object
    moment: object
    transom_offset: object
    weight_x: object = 0.0
    weight_z: object = 0.0


def _at(value, i):
    return value if i is None or np.ndim(value) == 0 else np.asarray(value).reshape(-1)[i]


@dataclass(frozen=True)
class PitchModel:
    """Pitch-plane model of one vehicle, or of N vehicles at once, at an operating point.

    Parameters
    ----------
    vehicle : Vehicle
        Geometry, mass, and ``components`` (which force models and state layout).  Any numeric
        parameter may be an array over samples (N vehicles of one composition).
    op : OperatingPoint
        Speed ``u_0`` and cavitation number; the cavity, and so the fin
        immersion and the planing clearance, are those of this ``sigma`` (numbers or arrays).
    thrust : float or ndarray
        Constant axial thrust ``T`` [N] (set by :func:`supercav.trimming.trim`).

    Notes
    -----
    Raises ``ValueError`` when the cavity is shorter than the body, closes ahead
    of the fins, or is narrower than the body at the fins; without a planing
    model also when it does not clear the body at the transom.  For N vehicles
    inside :func:`supercav._validate.collecting` the failing samples are recorded instead.

    Examples
    --------
    >>> import numpy as np
    >>> from dataclasses import replace
    >>> from supercav.vehicle import preset
    >>> v, op = preset("dk2003")
    >>> m = PitchModel(v, replace(op, speed=np.array([70.0, 75.0, 80.0])))
    >>> m.n_samples, m.rhs(0.0, np.zeros((3, 4)), np.zeros((3, 2))).shape
    (3, (3, 4))
    """

    vehicle: Vehicle
    op: OperatingPoint
    thrust: object = 0.0
    x_c: object = field(init=False)
    x_f: object = field(init=False)
    x_t: object = field(init=False)
    x_ref: object = field(init=False)
    cavitator_area: object = field(init=False)
    fin_reference_area: object = field(init=False)
    coefficient: object = field(init=False)
    cavity_radius_fins: object = field(init=False)
    cavity_radius_transom: object = field(init=False)
    n_samples: int | None = field(init=False)
    state_names: tuple = field(init=False)
    input_names: tuple = field(init=False, default=INPUT_NAMES)

    #: The right-hand side, switching function and outputs accept states (N, n) and inputs (N, m)
    #: (the contract of :func:`supercav.simulate.closedloop.simulate_closed_loop` for batches).
    batched = True

    def __post_init__(self):
        if not isinstance(self.vehicle, Vehicle):
            raise TypeError("PitchModel.vehicle must be a Vehicle")
        if not isinstance(self.op, OperatingPoint):
            raise TypeError("PitchModel.op must be an OperatingPoint")
        object.__setattr__(self, "thrust", finite("PitchModel", "thrust", self.thrust, "N"))
        v, sigma = self.vehicle, self.op.sigma
        comp = v.components
        rn, R, cx0 = v.cavitator.radius, v.body.radius, v.cavitator.drag_coefficient
        lcav = cavity_length(rn, sigma, v.cavity, cx0)
        lt = v.transom_distance
        require(np.asarray(lcav) <= lt, lambda i: (
            f"the cavity (length {_at(lcav, i):.4g} m at sigma = {_at(sigma, i):g}) is shorter than the body behind"
            f" the cavitator ({_at(lt, i):.4g} m): lower sigma; this model needs the body inside its cavity"))
        rcav_f = v.cavity_radius_at_fins(sigma)
        require(np.asarray(rcav_f) < R, lambda i: (
            f"the cavity radius at the fins ({_at(rcav_f, i):.4g} m at sigma = {_at(sigma, i):g}) is smaller than"
            f" the body radius ({_at(R, i):.4g} m): the hull is wetted, which this model does not cover"))
        rcav_t = v.cavity_radius_at(lt, sigma)
        if comp.planing == "none":
            require(np.asarray(rcav_t) < R, lambda i: (
                f"the cavity at sigma = {_at(sigma, i):g} does not clear the body at the transom"
                f" ({_at(lt, i):.4g} m aft of the cavitator): the tail would plane on the cavity wall;"
                " choose a planing model"))
        else:
            require(np.asarray(rcav_t) <= R, lambda i: (
                f"the cavity radius at the transom ({_at(rcav_t, i):.4g} m) does not exceed the body radius"
                f" ({_at(R, i):.4g} m): the tail is always wetted, outside the planing model"))
        setattr_ = object.__setattr__
        setattr_(self, "x_c", v.x_cavitator)
        setattr_(self, "x_f", v.x_fin)
        setattr_(self, "x_t", v.x_transom)
        setattr_(self, "x_ref", v.x_cavitator if comp.reference == "cavitator" else 0.0 * v.x_cavitator)
        setattr_(self, "cavitator_area", v.cavitator.area)
        setattr_(self, "fin_reference_area", v.fin_reference_area(sigma))
        setattr_(self, "coefficient", cx0 * (1.0 + sigma))
        setattr_(self, "cavity_radius_fins", rcav_f)
        setattr_(self, "cavity_radius_transom", rcav_t)
        n = None
        for val in (self.thrust, self.op.speed, self.op.sigma, self.coefficient, self.x_c, self.x_f,
                    self.fin_reference_area, rcav_t, v.mass.mass, v.mass.pitch_inertia, v.water.density,
                    v.water.gravity, v.body.radius, v.body.length):
            if is_batch(val):
                n = int(np.shape(val)[0])
                break
        if n is None:
            n = v.n_samples
        setattr_(self, "n_samples", n)
        setattr_(self, "state_names", STATE_NAMES if comp.speed == "dynamic" else CONSTANT_SPEED_STATES)

    # -- layout and batches ------------------------------------------------------------------------

    @property
    def dynamic_speed(self) -> bool:
        return self.vehicle.components.speed == "dynamic"

    @property
    def small_angle(self) -> bool:
        return self.vehicle.components.kinematics == "small-angle"

    @property
    def planing(self) -> bool:
        """True when the composition has a planing model (a contact switching function)."""
        return self.vehicle.components.planing != "none"

    def take(self, idx) -> "PitchModel":
        """The samples ``idx`` of a batch: every array field indexed, the vehicle and operating point included
        (no checks again: a subset of checked samples; :func:`supercav._validate.take_samples`)."""
        new = take_samples(self, idx, check=False)
        if new is not self and self.n_samples is not None:
            object.__setattr__(new, "n_samples", int(np.size(np.arange(self.n_samples)[idx])))
        return new

    def with_thrust(self, thrust) -> "PitchModel":
        """The same model with another thrust [N] (nothing else is recomputed)."""
        new = copy.copy(self)
        object.__setattr__(new, "thrust", finite("PitchModel", "thrust", thrust, "N"))
        return new

    def unpack(self, x):
        """The named states ``(u, w, q, theta, z)`` of a state vector (or array (N, n)); ``u`` is ``u_0`` at
        constant speed. The inverse of :meth:`pack`."""
        if self.dynamic_speed:
            return x[..., 0], x[..., 1], x[..., 2], x[..., 3], x[..., 4]
        return self.op.speed, x[..., 2], x[..., 3], x[..., 1], x[..., 0]

    def _pack(self, u, w, q, theta, z):
        return stack_last((u, w, q, theta, z) if self.dynamic_speed else (z, theta, w, q))

    def pack(self, *, u=None, w=0.0, q=0.0, theta=0.0, z=0.0) -> np.ndarray:
        """State vector (or array (N, n) for a batch) from named values (``u`` defaults to ``u_0``;
        ignored at constant speed)."""
        u = self.op.speed if u is None else u
        out = self._pack(u, w, q, theta, z)
        if self.n_samples is not None and out.ndim == 1:
            out = np.broadcast_to(out, (self.n_samples, out.size)).copy()
        return out

    def trim_state(self, w=0.0) -> np.ndarray:
        """Level-flight state at heave velocity ``w`` of the reference point (eq. 14: ``w = 0``).

        Level flight needs ``dz/dt = 0``: ``theta = atan(w/u_0)`` (or ``w/u_0`` at small angle).
        """
        u0 = self.op.speed
        theta = np.asarray(w) / u0 if self.small_angle else np.arctan2(w, u0)
        return self.pack(w=w, theta=theta)

    # -- forces ------------------------------------------------------------------------------------

    def _surfaces(self, ub, w_cg, q, u, partials: bool):
        """Cavitator and fin forces: :class:`SurfaceForce` with partials, else ``(fx, fz)`` pairs."""
        v = self.vehicle
        comp = v.components
        rho = v.water.density
        w_c = w_cg - q * self.x_c  # eq. (27), y_c = z_c = 0, before the rotation by the deflection
        w_f = w_cg - q * self.x_f
        out = []
        # the linear cavitator of variant V2 drops its incidence term w_c/V (docs/benchmark.md)
        for paper, w_l, delta, area, reading, heave in (
                (comp.cavitator == "paper", w_c, u[..., 0], self.cavitator_area, v.cavitator_reading,
                 comp.cavitator != "linear-v2"),
                (comp.fins == "paper", w_f, u[..., 1], self.fin_reference_area, v.fin_reading, True)):
            if partials:
                out.append(surface_force(ub, w_l, delta, area, self.coefficient, rho, reading) if paper else
                           linear_surface_force(ub, w_l, delta, area, self.coefficient, rho, heave=heave))
            elif paper:
                k, gx, gz, *_ = surface_terms(ub, w_l, delta, area, self.coefficient, rho, reading, False)
                out.append((k * gx, k * gz))
            else:
                out.append(linear_surface_terms(ub, w_l, delta, area, self.coefficient, rho, partials=False,
                                                heave=heave)[:2])
        return out[0], out[1], w_c

    def _offset(self, ub, w_c, x, x_delayed):
        if x_delayed is not None:
            return self._delayed_offset(x, x_delayed)
        return self.vehicle.transom_distance * w_c / ub  # the section at the transom is centred on the cavitator's path

    def _planing(self, d, ub, partials: bool) -> PlaningForce:
        v = self.vehicle
        if not self.planing:
            z = 0.0 * d
            return PlaningForce(z, z, z, -np.inf + z, np.zeros(np.shape(d), dtype=bool) if np.ndim(d) else False)
        return planing_force(d, ub, v.body.radius, self.cavity_radius_transom, v.transom_distance, v.water.density,
                             partials)

    def _depth_of(self, x_point, z_ref, theta):
        s = theta if self.small_angle else np.sin(theta)
        return z_ref - (x_point - self.x_ref) * s

    def _delayed_offset(self, x, x_delayed):
        """Offset of the transom now from the cavitator's depth a delay earlier [m] (cavity memory)."""
        _, _, _, theta, z = self.unpack(x)
        _, _, _, theta_d, z_d = self.unpack(x_delayed)
        return self._depth_of(self.x_t, z, theta) - self._depth_of(self.x_c, z_d, theta_d)

    @property
    def delay(self):
        """Cavity memory delay ``L_t / u_0`` [s], or None without cavity memory."""
        if not self.vehicle.components.cavity_memory:
            return None
        return as_value(self.vehicle.transom_distance / self.op.speed)

    def _shapes(self, x, u):
        """Refuse (ValueError) states and inputs of shapes other than ``(n,)`` or ``(N, n)`` and ``(2,)`` or
        ``(N, 2)``."""
        n = len(self.state_names)
        if x.shape[-1:] != (n,) or u.shape[-1:] != (2,) or x.ndim > 2 or u.ndim > 2:
            raise ValueError(f"expected x of shape ({n},) or (N, {n}) and u of shape (2,) or (N, 2), got {x.shape},"
                             f" {u.shape}")

    def _check(self, x, u, x_delayed=None):
        x = finite_array("state x", x)
        u = finite_array("input u", u)
        self._shapes(x, u)
        if self.n_samples is not None and x.ndim == 2 and x.shape[0] != self.n_samples:
            raise ValueError(f"x has {x.shape[0]} rows for a model of {self.n_samples} samples")
        if x_delayed is not None:
            x_delayed = finite_array("delayed state", x_delayed)
        return x, u, x_delayed

    def evaluate(self, x, u, x_delayed=None, *, partials: bool = True, check: bool = True) -> Evaluation:
        """State derivative and forces at state ``x`` and input ``u`` (see the module docstring).

        ``partials=False`` leaves out the partial derivatives of the planing force (the trim's residual needs the
        force only); ``check=False`` skips the checks of the shapes and values of ``x`` and ``u``, for the
        package's own solvers that pass arrays they built (the Jacobian, the trim iteration)."""
        if check:
            x, u, x_delayed = self._check(x, u, x_delayed)
        v = self.vehicle
        g, m, iy = v.water.gravity, v.mass.mass, v.mass.pitch_inertia
        ub, w, q, theta, z = self.unpack(x)
        w_cg = w + q * self.x_ref
        cav, fin, w_c = self._surfaces(ub, w_cg, q, u, True)
        d = self._offset(ub, w_c, x, x_delayed)
        pl = self._planing(d, ub, partials)
        fx = cav.fx + fin.fx
        fz, moment, udot, wdot, qdot, zdot, gx, gz = rigid_body_rates(self, g, m, iy, ub, w, q, theta, fx, cav.fz,
                                                                      fin.fz, pl.fz)
        xdot = self._pack(udot, wdot, qdot, q, zdot)
        return Evaluation(xdot=xdot, cavitator=cav, fins=fin, planing=pl, fz=as_value(fz), fx=as_value(fx),
                          moment=as_value(moment), transom_offset=as_value(d), weight_x=as_value(m * gx),
                          weight_z=as_value(m * gz))

    def _rates(self, x, u, x_delayed=None):
        v = self.vehicle
        ub, w, q, theta, z = self.unpack(x)
        w_cg = w + q * self.x_ref
        cav, fin, w_c = self._surfaces(ub, w_cg, q, u, False)
        fz_p = self._planing(self._offset(ub, w_c, x, x_delayed), ub, False).fz if self.planing else 0.0
        _, _, udot, wdot, qdot, zdot, _, _ = rigid_body_rates(self, v.water.gravity, v.mass.mass, v.mass.pitch_inertia,
                                                              ub, w, q, theta, cav[0] + fin[0], cav[1], fin[1], fz_p)
        return self._pack(udot, wdot, qdot, q, zdot)

    def _one_row(self, x) -> bool:
        """One vehicle and one state row (1, n): evaluated on numbers, the fast path of a single run (numpy gives
        the same bits for numbers and arrays)."""
        return self.n_samples is None and x.ndim == 2 and x.shape[0] == 1

    def rhs(self, t: float, x, u) -> np.ndarray:
        """``x_dot = f(x, u)`` for ``x`` (n,) or (N, n) and ``u`` (2,) or (N, 2); ``t`` is unused
        (autonomous), kept for the solver contract."""
        x, u = np.asarray(x, dtype=float), np.asarray(u, dtype=float)
        self._shapes(x, u)
        if self._one_row(x):
            return self._rates(x[0], u.reshape(-1, 2)[0])[None, :]
        return self._rates(x, u)

    def rhs_delayed(self, t: float, x, u, x_delayed) -> np.ndarray:
        """Right-hand side with cavity memory: ``x_delayed`` is the state a :attr:`delay` earlier."""
        x, u, xd = np.asarray(x, dtype=float), np.asarray(u, dtype=float), np.asarray(x_delayed, dtype=float)
        self._shapes(x, u)
        self._shapes(xd, u)
        if self._one_row(x):
            return self._rates(x[0], u.reshape(-1, 2)[0], xd.reshape(-1, x.shape[1])[0])[None, :]
        return self._rates(x, u, xd)

    def cavitator_heave(self, x):
        """Heave velocity of the cavitator ``w_c = w_cg - q x_c`` [m/s] (eq. 27) at state(s) ``x``."""
        ub, w, q, theta, z = self.unpack(np.asarray(x, dtype=float))
        return as_value(w + q * self.x_ref - q * self.x_c)

    def transom_offset(self, x):
        """Offset ``d = L_t w_c / u`` [m] of the transom from its cavity section (the quasi-steady cavity, centred
        on the cavitator's path; positive down) at state(s) ``x``; with cavity memory see :meth:`evaluate`."""
        ub = self.unpack(np.asarray(x, dtype=float))[0]
        return as_value(self._offset(ub, self.cavitator_heave(x), x, None))

    def immersion(self, offset):
        """Transom immersion ``h' = |d|/R - (R_c - R)/R`` [-] of an offset ``d`` [m]
        (:func:`supercav.hydro.planing.immersion`; positive: the hull through the cavity wall)."""
        return as_value(immersion(offset, self.vehicle.body.radius, self.cavity_radius_transom)[1])

    def offset_at(self, h):
        """The transom offset ``|d|`` [m] of an immersion ``h'`` [-]: the inverse of :meth:`immersion`."""
        R = self.vehicle.body.radius
        return as_value((h + (self.cavity_radius_transom - R) / R) * R)

    def switching(self, x):
        """Planing contact boundary: ``h'`` (positive in contact), for event location, shape () or (N,).

        Without a planing model there is no boundary: a constant -1.
        """
        x = np.asarray(x, dtype=float)
        if not self.planing:
            return -1.0 if x.ndim == 1 else -np.ones(x.shape[:-1])
        if self._one_row(x):
            return np.array([self.switching(x[0])])
        return self.immersion(self.transom_offset(x))

    def switching_delayed(self, x, x_delayed):
        """:meth:`switching` with cavity memory: immersion from the delayed cavity section."""
        x = np.asarray(x, dtype=float)
        if not self.planing:
            return -1.0 if x.ndim == 1 else -np.ones(x.shape[:-1])
        return self.immersion(self._delayed_offset(x, np.asarray(x_delayed, dtype=float)))

    def outputs(self, x, u) -> dict:
        """Named outputs for simulation records: planing force [N], immersion, contact, transom offset [m],
        total body-z force [N] and pitching moment [N m] (numbers, or arrays (N,))."""
        x, u = np.asarray(x, dtype=float), np.asarray(u, dtype=float)
        if self._one_row(x):
            return {k: np.array([v]) for k, v in self.outputs(x[0], u.reshape(-1, 2)[0]).items()}
        return self._outputs(x, u)

    def outputs_delayed(self, x, u, x_delayed) -> dict:
        """:meth:`outputs` with cavity memory."""
        return self._outputs(np.asarray(x, dtype=float), np.asarray(u, dtype=float),
                             np.asarray(x_delayed, dtype=float))

    def _outputs(self, x, u, x_delayed=None) -> dict:
        """The outputs from the forces without their partials (the arithmetic of :meth:`evaluate`)."""
        v = self.vehicle
        ub, w, q, theta, z = self.unpack(x)
        cav, fin, w_c = self._surfaces(ub, w + q * self.x_ref, q, u, False)
        d = self._offset(ub, w_c, x, x_delayed)
        pl = self._planing(d, ub, False)
        fz, moment, *_ = rigid_body_rates(self, v.water.gravity, v.mass.mass, v.mass.pitch_inertia, ub, w, q, theta,
                                          cav[0] + fin[0], cav[1], fin[1], pl.fz)
        imm = np.where(np.isfinite(pl.immersion), pl.immersion, -1.0)
        return {"planing_force_N": as_value(pl.fz), "immersion": as_value(imm),
                "contact": as_value(np.asarray(pl.contact, dtype=float)),
                "transom_offset_m": as_value(d), "fz_N": as_value(fz), "moment_Nm": as_value(moment)}

    def bounds(self) -> np.ndarray:
        """Divergence bounds per state [state units], shape (n,) or (N, n): a run stops when the vehicle
        departs the range of its model (:data:`BOUND_W_OVER_SPEED` and the other ``BOUND_*`` values)."""
        u0 = self.op.speed
        limits = {"u": BOUND_U_OVER_SPEED * u0, "w": BOUND_W_OVER_SPEED * u0, "q": BOUND_Q, "theta": BOUND_THETA,
                  "z": BOUND_Z}
        return np.stack(np.broadcast_arrays(*(np.asarray(limits[s], dtype=float) for s in self.state_names)),
                        axis=-1)

    # -- analytic Jacobian -------------------------------------------------------------------------

    def force_partials(self, x, u):
        """Forces, moment and their partials over ``(u_b, w_cg, q, delta_c, delta_f)``
        (:func:`supercav.jacobian.force_partials`)."""
        return force_partials(self, x, u)

    def jacobian(self, x, u) -> tuple[np.ndarray, np.ndarray]:
        """Analytic Jacobians ``(df/dx, df/du)`` at ``(x, u)``, [Cao2011, eqs. 18-32]
        (:func:`supercav.jacobian.jacobian`): ``(n, n), (n, 2)`` for one state, ``(N, n, n), (N, n, 2)`` for N."""
        x, u, _ = self._check(x, u)
        return jacobian(self, x, u)

"""Force on a cavitating control surface (cavitator or fin), [Cao2011, eqs. 1-3 and 6-9].

The paper gives the cavitator and the fins the same coefficients,

.. math::

    c_l = C\\cos\\varepsilon\\sin\\varepsilon,\\qquad c_d = C\\cos^2\\varepsilon,
    \\qquad C = C_{x0}(1+\\sigma)

(eq. 1 for the cavitator, eqs. 7-8 for the fins, ``C_x0 = 0.82``), lift and
drag ``L, D = (1/2) rho V^2 S (c_l, c_d)`` (eqs. 2, 6) and resolves them into
body axes with eq. (3) (cavitator) and eq. (9) (fins).  Those equations are
ambiguous in three ways, and :class:`SurfaceReading` makes each choice explicit:

* which angle is the incidence ``epsilon`` in (1), (7)-(8): the local flow angle
  plus the deflection (``incidence_factor = 1``) or the angle ``alpha_c`` of
  (22) built from the deflected-frame velocities (25)-(27), which already holds
  the deflection, plus the deflection again (``incidence_factor = 2``);
* which angle resolves ``L`` and ``D`` into body axes: the local flow angle
  (``resolution_factor = 0``, one body frame) or the printed argument
  ``alpha - delta`` of (3) and (9) (``resolution_factor = 1``, the force
  resolved in the deflected surface's frame);
* the signs of the lift and drag terms in (3) and (9) (``lift_sign``,
  ``drag_sign``) and the sense of a positive deflection (``deflection_sign``).

With ``phi`` the resolution angle the body-frame force is

.. math::

    F_x = s_L L\\sin\\varphi - s_D D\\cos\\varphi,\\qquad
    F_z = -s_L L\\cos\\varphi - s_D D\\sin\\varphi,

    \\varepsilon = \\alpha + k_\\varepsilon s_\\delta\\delta,\\qquad
    \\varphi = \\alpha - k_\\varphi s_\\delta\\delta,

where ``alpha = atan2(w_l, u_l)`` is the flow angle at the surface in the body
frame.  With ``k_eps = 1, k_phi = 0, s_D = +1, s_L = +1`` this is exactly eq.
(3) read in the body frame (drag along the local velocity, lift normal to it,
the printed ``-L cos - D sin``); ``s_L = -1`` gives the printed sign of the lift
term of eq. (9) (``+L cos - D sin``), which is the normal force of a disk whose
face turns with the deflection.  A reading is *self-consistent* (one body
frame, drag opposing the local velocity, the deflection counted once) exactly
when ``k_eps = 1, k_phi = 0, s_D = +1``; :mod:`supercav.jobs.identify` ranks all
readings against the paper's printed matrices.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from supercav._validate import brief, as_value, sign, stack_last

__all__ = ["SurfaceReading", "SurfaceForce", "surface_force", "surface_terms", "linear_surface_force",
           "linear_surface_terms", "CAVITATOR_READING", "FIN_READING", "DISK_CAVITATOR_READING", "NAMED_READINGS"]


@dataclass(frozen=True)
class SurfaceReading:
    """One admissible reading of the paper's force resolution, eqs. (1)-(3) or (6)-(9).

    Parameters
    ----------
    lift_sign : {+1, -1}
        ``s_L``: +1 is the ``-L cos`` of eq. (3), -1 the ``+L cos`` of eq. (9).
    deflection_sign : {+1, -1}
        ``s_delta``: sense of a positive deflection in the incidence.
    drag_sign : {+1, -1}
        ``s_D``: +1 makes drag oppose the local velocity (physical); -1 is the
        literal sign of the drag term of eq. (9) when its argument is read as
        ``delta_f - alpha_f`` with ``alpha_f`` the local flow angle.
    incidence_factor : {1, 2}
        ``k_eps``: how many times the deflection enters the incidence.
    resolution_factor : {0, 1}
        ``k_phi``: 0 resolves into the body frame by the local flow angle; 1
        uses the printed argument ``alpha - delta`` (the deflected frame).
    name : str
        Short label used in reports.
    """

    lift_sign: int = 1
    deflection_sign: int = 1
    drag_sign: int = 1
    incidence_factor: int = 1
    resolution_factor: int = 0
    name: str = ""

    def __post_init__(self):
        sign("SurfaceReading", "lift_sign", self.lift_sign)
        sign("SurfaceReading", "deflection_sign", self.deflection_sign)
        sign("SurfaceReading", "drag_sign", self.drag_sign)
        if self.incidence_factor not in (1, 2):
            raise ValueError(
                f"SurfaceReading.incidence_factor must be 1 or 2, got {brief(self.incidence_factor)}"
            )
        if self.resolution_factor not in (0, 1):
            raise ValueError(
                f"SurfaceReading.resolution_factor must be 0 or 1, got {brief(self.resolution_factor)}"
            )

    @property
    def self_consistent(self) -> bool:
        """True when the force lives in the body frame, drag opposes the velocity
        and the deflection is counted once."""
        return self.incidence_factor == 1 and self.resolution_factor == 0 and self.drag_sign == 1

    def with_deflection_sign(self, s: int) -> "SurfaceReading":
        """Copy with another ``deflection_sign``."""
        from dataclasses import replace

        return replace(self, deflection_sign=s)


#: Reading of eqs. (1)-(3) used for the paper's cavitator: incidence = local flow angle + delta_c, L and D
#: resolved by the local flow angle, lift term ``-L cos`` as printed in (3).  Chosen by
#: :func:`supercav.jobs.identify.identify` (best self-consistent reading against the printed A, B); see
#: docs/conventions.md.  It is *not* the force on a disk: it turns the force through ``2 alpha + delta``
#: (``dF_z/dalpha = -2 qSC`` at zero deflection), so the cavitator lifts with incidence.
CAVITATOR_READING = SurfaceReading(lift_sign=1, deflection_sign=1, name="body-frame, -L cos (eq. 3)")
#: Reading of eqs. (7)-(9) used for the fins: body frame, lift term ``+L cos`` as printed in (9), a positive
#: delta_f giving an upward force (the same sense as a positive delta_c).  This is the force normal to a flat
#: plate that turns with delta_f, ``F = C q S cos(eps)`` along its normal: no force across the body axis from
#: incidence at zero deflection, a drag ``C q S`` on the immersed area at zero deflection.
FIN_READING = SurfaceReading(lift_sign=-1, deflection_sign=-1, name="body-frame, +L cos (eq. 9)")
#: The physical disk cavitator: a flat disk carries pressure only, so its force is normal to its face,
#: ``F = C q S cos(eps)`` along the disk normal, ``F_z = C q S cos(eps) sin(delta_c)`` with ``eps = alpha +
#: delta_c``: no body-axis heave force at zero deflection whatever the incidence.  The same law as
#: :data:`FIN_READING`, on the cavitator, a positive delta_c giving an upward force.
DISK_CAVITATOR_READING = SurfaceReading(lift_sign=-1, deflection_sign=-1, name="body-frame, +L cos (disk normal force)")
#: Readings selectable by name (``[readings.cavitator] name = "disk"``), per surface.
NAMED_READINGS = {
    "cavitator": {"paper": CAVITATOR_READING, "disk": DISK_CAVITATOR_READING},
    "fins": {"paper": FIN_READING},
}


@dataclass(frozen=True)
class SurfaceForce:
    """Body-frame force of one surface and its partial derivatives.

    Attributes
    ----------
    fx, fz : float or ndarray (N,)
        Force components in the body frame [N] (x forward, z down).
    dfx, dfz : ndarray, shape (3,) or (N, 3)
        Partial derivatives with respect to ``(u_l, w_l, delta)``
        [N s/m, N s/m, N/rad], where ``u_l, w_l`` are the body-frame velocity
        components of the surface point.
    lift, drag : float
        ``L`` and ``D`` of eqs. (2)/(6) [N].
    alpha, incidence : float
        Local flow angle and incidence ``epsilon`` [rad].
    """

    fx: float
    fz: float
    dfx: np.ndarray
    dfz: np.ndarray
    lift: float
    drag: float
    alpha: float
    incidence: float


def surface_force(
    u_l: float,
    w_l: float,
    delta: float,
    area: float,
    coefficient: float,
    density: float,
    reading: SurfaceReading,
) -> SurfaceForce:
    """Body-frame force of a cavitator or a fin, [Cao2011, eqs. 1-3, 6-9].

    Parameters
    ----------
    u_l, w_l : float
        Body-frame velocity of the surface point [m/s], eqs. (25)-(27) before
        the rotation by the deflection: ``u_l = u``, ``w_l = w - q x``.
    delta : float
        Deflection [rad].
    area : float
        Reference area ``S`` [m^2]: cavitator disk area (eq. 2) or immersed fin area (eq. 6).
    coefficient : float
        ``C = C_x0 (1 + sigma)`` [-] of eqs. (1), (7), (8).
    density : float
        Water density ``rho`` [kg/m^3].
    reading : SurfaceReading
        Which reading of eqs. (1)-(3)/(7)-(9) to use.

    Returns
    -------
    SurfaceForce

    Notes
    -----
    The derivatives follow the chain rule of [Cao2011, eqs. 21, 28-31]:
    ``dF/dw = dF/dalpha dalpha/dw + dF/dV dV/dw`` with ``dalpha/dw_l = u_l/V^2``
    and ``dV/dw_l = w_l / V``; at ``w_l = 0`` these are the paper's
    ``dalpha/dw = 1/u_0`` and ``dV/dw = 0``.

    Examples
    --------
    >>> r = SurfaceReading()
    >>> f = surface_force(100.0, 0.0, 0.0, 1e-3, 0.82, 1000.0, r)
    >>> round(f.fx, 6), round(f.fz, 12)
    (-4100.0, -0.0)
    """
    k, gx, gz, cl, cd, alpha, eps, dfx, dfz = surface_terms(u_l, w_l, delta, area, coefficient, density, reading)
    return SurfaceForce(
        fx=as_value(k * gx),
        fz=as_value(k * gz),
        dfx=stack_last(dfx),
        dfz=stack_last(dfz),
        lift=as_value(k * cl),
        drag=as_value(k * cd),
        alpha=as_value(alpha),
        incidence=as_value(eps),
    )


def surface_terms(u_l, w_l, delta, area, coefficient, density, reading: SurfaceReading, partials: bool = True):
    """The formulas of :func:`surface_force`, for floats or arrays over samples alike.

    The one implementation, used by :func:`surface_force` and, without the partials, by the
    right-hand side of :class:`supercav.eom.PitchModel`.  Returns ``k, gx, gz, cl, cd, alpha, eps, dfx, dfz``: the
    force is ``(k gx, k gz)`` [N], lift and drag ``k cl``, ``k cd`` [N], ``alpha`` the
    local flow angle and ``eps`` the incidence [rad]; ``dfx``, ``dfz`` the tuples of the
    partials with respect to ``(u_l, w_l, delta)`` [N s/m, N s/m, N/rad] (None with
    ``partials=False``).
    """
    sL, sD, sd = reading.lift_sign, reading.drag_sign, reading.deflection_sign
    ki, kr = reading.incidence_factor, reading.resolution_factor
    v2 = u_l * u_l + w_l * w_l
    alpha = np.arctan2(w_l, u_l)
    eps = alpha + ki * sd * delta
    phi = alpha - kr * sd * delta
    qd = 0.5 * density * v2
    k = qd * area * coefficient
    se, ce = np.sin(eps), np.cos(eps)
    sp, cp = np.sin(phi), np.cos(phi)
    cl, cd = se * ce, ce * ce  # eq. (1) / (7)-(8), per unit C
    gx = sL * cl * sp - sD * cd * cp
    gz = -sL * cl * cp - sD * cd * sp
    if not partials:
        return k, gx, gz, cl, cd, alpha, eps, None, None
    # d/d(epsilon) and d/d(phi) of (gx, gz)
    c2, s2 = np.cos(2 * eps), np.sin(2 * eps)
    gx_e = sL * c2 * sp + sD * s2 * cp
    gz_e = -sL * c2 * cp + sD * s2 * sp
    gx_p, gz_p = -gz, gx
    # partials of alpha and of the dynamic pressure w.r.t. (u_l, w_l)
    da0, da1 = -w_l / v2, u_l / v2
    c = density * area * coefficient
    dk0, dk1 = c * u_l, c * w_l
    dfx = (dk0 * gx + k * (gx_e + gx_p) * da0, dk1 * gx + k * (gx_e + gx_p) * da1,
           k * sd * (ki * gx_e - kr * gx_p))
    dfz = (dk0 * gz + k * (gz_e + gz_p) * da0, dk1 * gz + k * (gz_e + gz_p) * da1,
           k * sd * (ki * gz_e - kr * gz_p))
    return k, gx, gz, cl, cd, alpha, eps, dfx, dfz


def linear_surface_terms(u_l, w_l, delta, area, coefficient, density, deflection_sign: int = 1,
                         partials: bool = True, heave: bool = True):
    """The formulas of :func:`linear_surface_force`, for floats or arrays over samples alike.

    Returns ``fx, fz, dfx, dfz`` [N; partials over ``(u_l, w_l, delta)`` stacked on the last axis,
    None with ``partials=False``].  ``heave=False`` drops the incidence term ``w_l/V``.
    """
    h = 0.5 * density * area * coefficient
    s = deflection_sign
    kw = 1.0 if heave else 0.0
    fz = -h * (kw * u_l * w_l + s * delta * u_l * u_l)
    fx = -h * u_l * u_l
    if not partials:
        return fx, fz, None, None
    dfz = stack_last((-h * (kw * w_l + 2.0 * s * delta * u_l), -h * kw * u_l, -h * s * u_l * u_l))
    dfx = stack_last((-2.0 * h * u_l, 0.0 * u_l, 0.0 * u_l))
    return fx, fz, dfx, dfz


def linear_surface_force(u_l, w_l, delta, area, coefficient, density, deflection_sign: int = 1,
                         heave: bool = True) -> SurfaceForce:
    """Linearised normal force of the benchmark [DK2003]: ``F_z = -(1/2) rho V^2 S C (w_l/V + s delta)``.

    With ``V = u_l``; the drag ``(1/2) rho V^2 S C`` acts along ``-x``.  The
    benchmark's fins use the cavitator's ``S C`` times a fin effectiveness ``n``
    (pass ``area = n * S_c``).  Numbers or arrays over samples alike.

    Parameters
    ----------
    u_l, w_l, delta, area, coefficient, density : float or ndarray
        As in :func:`surface_force`.
    deflection_sign : {+1, -1}
        +1: a positive deflection gives an upward (negative z) force.
    heave : bool
        Keep the incidence term ``-(1/2) rho V^2 S C w_l/V`` (True: the benchmark as reconstructed
        here, variant V1).  A disk normal to the body axis has no such term: the linearisation of
        :data:`DISK_CAVITATOR_READING` at zero deflection is ``F_z = -(1/2) rho V^2 S C s delta``
        (False: variant V2, ``Components.cavitator = "linear-v2"``).

    Examples
    --------
    >>> f = linear_surface_force(75.0, 0.0, 0.01, 1e-3, 0.8446, 1000.0)
    >>> round(f.fz, 6)
    -23.754375
    """
    fx, fz, dfx, dfz = linear_surface_terms(u_l, w_l, delta, area, coefficient, density, deflection_sign,
                                            heave=heave)
    alpha = np.arctan2(w_l, u_l)
    return SurfaceForce(fx=as_value(fx), fz=as_value(fz), dfx=dfx, dfz=dfz, lift=as_value(-fz),
                        drag=as_value(-fx), alpha=as_value(alpha), incidence=as_value(alpha + deflection_sign * delta))

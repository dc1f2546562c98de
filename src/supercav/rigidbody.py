"""The rigid body in the pitch plane: the gravity split, its derivative and the rates of [Cao2011, eqs. 10-13].

The equations (the module text of :mod:`supercav.eom`, which assembles the forces and calls
:func:`rigid_body_rates`), for floats or arrays over samples alike.  The one place each is written: the
right-hand side and :meth:`supercav.eom.PitchModel.evaluate` use :func:`rigid_body_rates`, the trim its
weight components, the analytic Jacobian and the trim :func:`gravity_partials`.
"""

from __future__ import annotations

import numpy as np

__all__ = ["gravity_components", "gravity_partials", "rigid_body_rates"]


def gravity_components(g, theta, small_angle: bool):
    """Body-axis components ``(g_x, g_z)`` of gravity [m/s^2] at pitch ``theta`` [rad]: ``(g sin theta,
    g cos theta)``, or ``(g theta, g)`` with small-angle kinematics (the module docstring).  The one place
    the gravity split is written: the rates and the trim residuals use it alike (its derivative:
    :func:`gravity_partials`)."""
    if small_angle:
        return g * theta, g
    return g * np.sin(theta), g * np.cos(theta)


def gravity_partials(g, theta, small_angle: bool):
    """``(d g_x / d theta, d g_z / d theta)`` [m/s^2 per rad] of :func:`gravity_components`: ``(g cos theta,
    -g sin theta)``, or ``(g, 0)`` with small-angle kinematics (the analytic Jacobian and the trim's)."""
    if small_angle:
        return g, 0.0
    return g * np.cos(theta), -g * np.sin(theta)

def rigid_body_rates(p, g, m, iy, ub, w, q, theta, fx, fz_c, fz_f, fz_p):
    """The equations of the module docstring, for floats or arrays over samples alike.

    Parameters
    ----------
    p : PitchModel
        Supplies the stations ``x_c, x_f, x_t, x_ref`` [m, body x from the CG, positive forward; numbers or
        arrays], ``thrust`` [N], ``small_angle`` and ``dynamic_speed``.
    g, m, iy : float or ndarray
        Gravity [m/s^2], mass [kg], pitch inertia [kg m^2].
    ub, w, q, theta : float or ndarray
        Axial speed [m/s], reference-point heave velocity [m/s], pitch rate [rad/s],
        pitch angle [rad].
    fx : float or ndarray
        Hydrodynamic body-x force [N] (without thrust).
    fz_c, fz_f, fz_p : float or ndarray
        Body-z forces of the cavitator (3), the fins (9) and the planing [N].

    Returns
    -------
    fz, moment, udot, wdot, qdot, zdot, gx, gz
        Total body-z force (12) [N], pitching moment (10)-(11) [N m], the rates
        (``udot`` is that of the dynamic-speed model: the constant-speed one ignores it) and the body-axis
        components of the gravity acceleration [m/s^2] (:func:`gravity_components`) that enter them.
    """
    fz = fz_c + fz_f + fz_p                                   # eq. (12): (3) + (9) + planing
    moment = -p.x_c * fz_c - p.x_f * fz_f - p.x_t * fz_p     # eqs. (10) + (11) + planing
    gx, gz = gravity_components(g, theta, p.small_angle)
    zdot = w - ub * theta if p.small_angle else -ub * np.sin(theta) + w * np.cos(theta)
    qdot = moment / iy
    wdot = fz / m + q * ub + gz - p.x_ref * qdot
    udot = (fx + p.thrust) / m - q * (w + q * p.x_ref) - gx if p.dynamic_speed else 0.0 * ub
    return fz, moment, udot, wdot, qdot, zdot, gx, gz

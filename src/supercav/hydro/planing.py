"""Planing force of the tail on the cavity wall ("tail slap"), [DK2003] as adopted here.

The paper leaves planing for future work [Cao2011, sec. 5]; the benchmark it
cites models it after Paryshev/Logvinovich.  With ``R`` the body radius,
``R_c`` the cavity radius at the transom, ``L_t`` the distance from the
cavitator to the transom and ``d`` the transverse offset of the transom from
the centre of the cavity section it is in (positive down):

.. math::

    R' = (R_c - R)/R,\\qquad h' = |d|/R - R'\\ \\ \\text{(immersion, contact when } h' > 0),

    F_p = -\\rho\\pi R^2 V^2 \\left[1 - \\left(\\frac{R'}{h'+R'}\\right)^2\\right]
          \\frac{1+h'}{1+2h'}\\,\\alpha,\\qquad \\alpha = d / L_t .

Without cavity memory the section at the transom is centred on the body axis
as it points now along the cavitator's path, so ``d = L_t w_c / V`` and
``alpha = w_c / V`` (``w_c`` the heave velocity at the cavitator): this is the
benchmark's ``h' = (L/R)|w|/V - R'``.  The force acts at the transom, along body
z, is odd in ``d`` and zero inside the clearance (``h' <= 0``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["PlaningForce", "planing_force", "immersion", "contact_force"]


@dataclass(frozen=True)
class PlaningForce:
    """Planing force and its partials.

    Attributes
    ----------
    fz : float
        Body-z force at the transom [N].
    dfz_dd : float
        Partial with respect to the offset ``d`` [N/m] at fixed ``V``.
    dfz_dv : float
        Partial with respect to the speed ``V`` [N s/m] at fixed ``d``.
    immersion : float
        ``h'`` [-] (negative: clearance, no contact).
    contact : bool
    """

    fz: float
    dfz_dd: float
    dfz_dv: float
    immersion: float
    contact: bool


def planing_force(d: float, speed: float, body_radius: float, cavity_radius: float, transom_distance: float,
                  density: float) -> PlaningForce:
    """Planing force for a transom offset ``d`` [m] at speed ``V`` [m/s] (see the module docstring).

    Parameters
    ----------
    d : float
        Offset of the transom from the cavity-section centre, positive down [m].
    speed : float
        ``V`` [m/s].
    body_radius, cavity_radius : float
        ``R`` and ``R_c`` at the transom [m]; ``R_c > R``.
    transom_distance : float
        ``L_t`` [m].
    density : float
        ``rho`` [kg/m^3].

    Examples
    --------
    >>> f = planing_force(0.0, 75.0, 0.0508, 0.09, 1.8, 1000.0)
    >>> f.fz, f.contact
    (0.0, False)
    """
    rp, h = immersion(d, body_radius, cavity_radius)
    if h <= 0.0:
        return PlaningForce(0.0, 0.0, 0.0, h, False)
    fz, dfz_dd, dfz_dv = contact_force(h, rp, d, speed, body_radius, transom_distance, density)
    return PlaningForce(float(fz), float(dfz_dd), float(dfz_dv), float(h), True)


def immersion(d, body_radius, cavity_radius):
    """``(R', h')`` of the module docstring for offsets ``d`` [m] (floats or arrays)."""
    rp = (cavity_radius - body_radius) / body_radius
    return rp, abs(d) / body_radius - rp


def contact_force(h, rp, d, speed, body_radius, transom_distance, density, partials: bool = True):
    """``F_p`` and its partials ``dF_p/dd`` [N/m], ``dF_p/dV`` [N s/m] at an immersion ``h' > 0``.

    The one implementation of the formula of the module docstring, for floats or arrays over
    samples alike (:func:`planing_force` and the batched kernels of :mod:`supercav.montecarlo`);
    with ``partials=False`` the partials are None.
    """
    k = density * math.pi * body_radius**2
    g1 = 1.0 - (rp / (h + rp)) ** 2
    g2 = (1.0 + h) / (1.0 + 2.0 * h)
    f = g1 * g2
    alpha = d / transom_distance
    fz = -k * speed**2 * f * alpha
    if not partials:
        return fz, None, None
    df_dh = 2.0 * rp**2 / (h + rp) ** 3 * g2 - g1 / (1.0 + 2.0 * h) ** 2
    dh_dd = np.copysign(1.0, d) / body_radius
    dfz_dd = -k * speed**2 * (f / transom_distance + alpha * df_dh * dh_dd)
    dfz_dv = -2.0 * k * speed * f * alpha
    return fz, dfz_dd, dfz_dv

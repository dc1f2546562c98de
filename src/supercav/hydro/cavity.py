"""Undisturbed cavity shape.

Two models, selected by the type of ``Vehicle.cavity``:

* :class:`CavityModel`: [Cao2011, eqs. 4-5] (expansion near the cavitator, then an
  ellipse), after Logvinovich's independence principle;
* :class:`BenchmarkCavity`: the formulas of the Dzielski-Kurdila benchmark as this
  project adopts them [DK2003] (Logvinovich's profile with a 40/17 exponent).

The cavity is axisymmetric about the body axis (gravity offset of the cavity
centreline and cavity-section oscillation are neglected).  The coordinate ``x``
is the distance aft of the cavitator along the body axis.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from supercav._validate import positive

__all__ = ["CavityModel", "BenchmarkCavity", "cavity_radius", "cavity_max_radius", "cavity_length",
           "vapour_cavitation_number", "vapour_cavity_depth"]

#: Standard atmosphere at sea level [Pa], for :func:`vapour_cavitation_number`.
P_ATM = 101325.0
#: Vapour pressure of water at 20 deg C [Pa], for :func:`vapour_cavitation_number`.
P_VAPOUR_20C = 2339.0


def vapour_cavitation_number(speed, density=1000.0, gravity=9.81, depth=0.0, ambient_pressure=P_ATM,
                             vapour_pressure=P_VAPOUR_20C):
    """Cavitation number of a vapour cavity, ``sigma_v = (p_atm + rho g h - p_v) / (rho V^2 / 2)`` [-].

    A cavity at a lower ``sigma`` has a pressure above the vapour pressure: gas must be fed into it
    (a ventilated cavity).  The cavity formulas of this package take ``sigma`` as given and do not
    model where the cavity's gas comes from; this function only says which kind of cavity a ``sigma``
    means.

    Parameters
    ----------
    speed : float
        Speed [m/s].
    density, gravity : float
        Water density [kg/m^3] and gravity [m/s^2].
    depth : float
        Depth [m].
    ambient_pressure, vapour_pressure : float
        Pressure at the surface and vapour pressure [Pa] (defaults: sea-level atmosphere, water at 20 deg C).

    Examples
    --------
    >>> round(vapour_cavitation_number(75.0), 4)   # the benchmark's speed: sigma = 0.03 is ventilated
    0.0352
    """
    return (ambient_pressure + density * gravity * depth - vapour_pressure) / (0.5 * density * speed**2)


def vapour_cavity_depth(sigma, speed, density=1000.0, gravity=9.81, ambient_pressure=P_ATM,
                        vapour_pressure=P_VAPOUR_20C):
    """The depth [m] at which a vapour cavity has the cavitation number ``sigma``: the inverse of
    :func:`vapour_cavitation_number`, ``h = (sigma rho V^2 / 2 - p_atm + p_v) / (rho g)``.

    The vapour cavitation number grows with depth, and a cavity's pressure is at least the vapour
    pressure, so its ``sigma`` is at most the vapour one: ``sigma`` is a vapour cavity's at ``h`` only;
    deeper it needs a ventilated cavity (gas fed in); shallower no cavity reaches it.  A negative ``h``
    (``sigma`` below the vapour cavitation number at the surface) means a ventilated cavity at every depth.

    Parameters are those of :func:`vapour_cavitation_number`.

    Examples
    --------
    >>> round(vapour_cavity_depth(0.02, 124.0), 2)   # the paper's point, fresh water at 20 deg C
    5.58
    """
    return (sigma * 0.5 * density * speed**2 - ambient_pressure + vapour_pressure) / (density * gravity)


@dataclass(frozen=True)
class CavityModel:
    """Empirical coefficients of the cavity formulas [Cao2011, eqs. 4-5].

    Parameters
    ----------
    rc_a, rc_b : float
        Mid-section radius ``R_c / R_n = sqrt(rc_a + rc_b / sigma)`` [-], eq. (5).
    l_a, l_b : float
        Cavity length ``L_cav / R_n = l_a + l_b / sigma`` [-], eq. (5).
    x1_over_rn : float
        End of the near-cavitator expansion region, ``x_1 = x1_over_rn * R_n`` [-]
        (the paper: ``x_1 ~ 2 R_n``).

    Notes
    -----
    Reading of eq. (5): the paper prints ``R_c = sqrt(3.659 + 0.761/sigma)`` and
    ``L_cav = 4 + 3.595/sigma`` without units; these are multiples of the
    cavitator radius ``R_n`` (the paper's source normalises by ``R_n``; read in
    metres they would give a 6 m wide cavity around a 0.06 m body).
    """

    rc_a: float = 3.659
    rc_b: float = 0.761
    l_a: float = 4.0
    l_b: float = 3.595
    x1_over_rn: float = 2.0

    def __post_init__(self):
        for name in ("rc_a", "rc_b", "l_a", "l_b", "x1_over_rn"):
            positive("CavityModel", name, getattr(self, name), "-")


@dataclass(frozen=True)
class BenchmarkCavity:
    """Cavity of the Dzielski-Kurdila benchmark [DK2003], as adopted here.

    .. math::

        R_k = R_n \\sqrt{C_{x0}(1+\\sigma)/\\sigma},\\qquad
        L_{k2} = R_n (a/\\sigma - b)\\ \\text{(half length)},

        R(x) = R_k \\sqrt{1 - (1 - c\\,\\sigma/(1+\\sigma))\\,|1 - x/L_{k2}|^{p}}

    with ``a = 1.92, b = 3, c = 4.5, p = 40/17``.  At the transom ``x = L`` this is
    the benchmark's ``R_c``.  The formula does not close by itself: at ``x = 2 L_k2`` it still gives
    ``R_k sqrt(c sigma/(1+sigma))`` (0.36 ``R_k`` at ``sigma = 0.03``); the cavity is taken to end there,
    so the radius jumps from that value to 0 at ``x = 2 L_k2`` (only the body, well ahead of it, matters).

    Parameters
    ----------
    half_length_a, half_length_b, neck_c, exponent : float
        The coefficients ``a, b, c, p`` above [-].
    """

    half_length_a: float = 1.92
    half_length_b: float = 3.0
    neck_c: float = 4.5
    exponent: float = 40.0 / 17.0

    def __post_init__(self):
        for name in ("half_length_a", "half_length_b", "neck_c", "exponent"):
            positive("BenchmarkCavity", name, getattr(self, name), "-")


def cavity_max_radius(rn: float, sigma: float, model=CavityModel(), cx0: float = 0.82) -> float:
    """Largest cavity radius [m]: ``R_c`` of [Cao2011, eq. 5] or ``R_k`` of the benchmark."""
    if isinstance(model, BenchmarkCavity):
        return rn * np.sqrt(cx0 * (1.0 + sigma) / sigma)
    return rn * np.sqrt(model.rc_a + model.rc_b / sigma)


def cavity_length(rn: float, sigma: float, model=CavityModel(), cx0: float = 0.82) -> float:
    """Cavity length [m]: ``L_cav`` of [Cao2011, eq. 5] or ``2 L_k2`` of the benchmark.

    A benchmark cavity with ``a/sigma <= b`` has no length; 0 is returned.
    """
    if isinstance(model, BenchmarkCavity):
        return np.maximum(0.0, 2.0 * rn * (model.half_length_a / sigma - model.half_length_b))
    return rn * (model.l_a + model.l_b / sigma)


def cavity_radius(x, rn: float, sigma: float, model=CavityModel(), cx0: float = 0.82):
    """Cavity radius ``R(x)`` [m] at distance ``x`` [m] aft of the cavitator, [Cao2011, eq. 4].

    Parameters
    ----------
    x : float or array_like
        Distance aft of the cavitator [m], ``0 <= x <= L_cav``.
    rn : float or ndarray
        Cavitator radius ``R_n`` [m] (an array over samples broadcasts with ``x``).
    sigma : float or ndarray
        Cavitation number [-].
    model : CavityModel or BenchmarkCavity
        Which formulas, with their coefficients.
    cx0 : float
        Cavitator drag coefficient ``C_x0`` (used by the benchmark cavity only).

    Returns
    -------
    float or ndarray
        ``R(x)`` [m]; zero at and beyond the cavity closure ``x >= L_cav``.

    Notes
    -----
    .. math::

        R(x) = R_n (1 + 3x/R_n)^{1/3},\\quad x \\le x_1

        R(x) = R_c \\sqrt{1 - (1 - R_1^2/R_c^2)(1 - 2(x-x_1)/(L_{cav}-2x_1))^2},\\quad x \\ge x_1

    with ``R_1 = R(x_1)``.  The second branch is back at ``R_1`` at ``x = L_cav - x_1`` (it is
    symmetric about ``L_cav / 2``) and would close only where its square root vanishes, beyond
    ``L_cav``; the cavity is taken to end at ``L_cav`` (eq. 5), so the radius jumps there from
    ``R(L_cav^-)`` (about 1.4 ``R_n`` at ``sigma = 0.02``) to 0.  Only the body, well ahead of the
    closure, uses the formula.

    Examples
    --------
    >>> round(float(cavity_radius(0.0, 0.0191, 0.02)), 6)
    0.0191
    >>> lcav = cavity_length(0.0191, 0.02)
    >>> round(float(cavity_radius(lcav * (1 - 1e-12), 0.0191, 0.02)) / 0.0191, 2), float(cavity_radius(lcav, 0.0191, 0.02))
    (1.4, 0.0)
    """
    xa = np.asarray(x, dtype=float)
    if np.any(xa < 0):
        raise ValueError("cavity_radius: x must be >= 0 [m] (distance aft of the cavitator)")
    if isinstance(model, BenchmarkCavity):
        return _benchmark_radius(xa, rn, sigma, model, cx0)
    x1 = model.x1_over_rn * rn
    rc = cavity_max_radius(rn, sigma, model)
    lcav = cavity_length(rn, sigma, model)
    r1 = rn * (1.0 + 3.0 * x1 / rn) ** (1.0 / 3.0)
    near = rn * (1.0 + 3.0 * xa / rn) ** (1.0 / 3.0)
    xi = 1.0 - 2.0 * (xa - x1) / (lcav - 2.0 * x1)
    arg = 1.0 - (1.0 - r1**2 / rc**2) * xi**2
    far = rc * np.sqrt(np.clip(arg, 0.0, None))  # arg < 0: the cavity has closed, radius 0
    out = np.where(xa <= x1, near, far)
    out = np.where(xa >= lcav, 0.0, out)
    return float(out) if np.ndim(out) == 0 else out


def _benchmark_radius(xa, rn, sigma, model: BenchmarkCavity, cx0):
    rk = cavity_max_radius(rn, sigma, model, cx0)
    lk2 = 0.5 * cavity_length(rn, sigma, model, cx0)
    closed = lk2 <= 0.0  # a cavity of no length (a/sigma <= b): radius 0 everywhere
    lk2s = np.where(closed, 1.0, lk2)
    arg = 1.0 - (1.0 - model.neck_c * sigma / (1.0 + sigma)) * np.abs(1.0 - xa / lk2s) ** model.exponent
    # arg < 0 only beyond the closure x > 2 L_k2: the cavity has closed, radius 0
    out = np.where((xa <= 2.0 * lk2s) & ~closed, rk * np.sqrt(np.clip(arg, 0.0, None)), 0.0)
    return float(out) if np.ndim(out) == 0 else out

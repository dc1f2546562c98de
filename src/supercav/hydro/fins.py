"""Fin immersion through the cavity wall, [Cao2011, sec. 2.2.2].

"From (5), the cavity radius in the location of fins could be calculated,
thus the immersion areas of fins ... could be obtained."  A fin is a
rectangular plate of constant chord standing radially on the body, from the
body surface (radius ``R``) out to its tip (radius ``R + span``).  Only the
part outside the cavity, radius ``> R_cav(x_fin)``, is wetted.
"""

from __future__ import annotations

import numpy as np

from supercav._validate import brief

__all__ = ["immersed_span", "immersed_area", "span_for_area"]


def immersed_span(body_radius: float, span: float, cavity_radius_at_fin: float) -> float:
    """Radial length of one fin outside the cavity [m].

    Parameters
    ----------
    body_radius : float
        Body radius at the fin root ``R`` [m].
    span : float
        Fin span from the body surface to the tip [m].
    cavity_radius_at_fin : float
        Cavity radius at the fin station [m], eq. (4).

    Returns
    -------
    float
        ``max(0, R + span - max(R, R_cav))`` [m]: zero when the fin lies
        entirely inside the cavity.

    Examples
    --------
    >>> immersed_span(0.05, 0.08, 0.11)
    0.020000000000000004
    """
    tip = body_radius + span
    out = np.maximum(0.0, tip - np.maximum(body_radius, cavity_radius_at_fin))
    return float(out) if np.ndim(out) == 0 else out


def immersed_area(count: int, chord: float, body_radius: float, span: float,
                  cavity_radius_at_fin: float) -> float:
    """Total immersed area ``S`` of the fins of eq. (6) [m^2].

    Parameters
    ----------
    count : int
        Number of fins whose force lies in the pitch plane (two horizontal fins).
    chord : float
        Fin chord [m].
    body_radius, span, cavity_radius_at_fin : float
        See :func:`immersed_span`.

    Returns
    -------
    float
        ``count * chord * immersed_span`` [m^2].
    """
    return count * chord * immersed_span(body_radius, span, cavity_radius_at_fin)


def span_for_area(area: float, count: int, chord: float, body_radius: float,
                  cavity_radius_at_fin: float) -> float:
    """Fin span [m] whose immersed area is ``area`` [m^2]: the inverse of :func:`immersed_area`.

    Examples
    --------
    >>> s = span_for_area(4e-4, 2, 0.02, 0.05, 0.11)
    >>> round(immersed_area(2, 0.02, 0.05, s, 0.11), 12)
    0.0004
    """
    if np.any(np.asarray(area) <= 0):
        raise ValueError(f"fin area must be > 0 [m^2], got {brief(area)}")
    out = np.maximum(body_radius, cavity_radius_at_fin) - body_radius + area / (count * chord)
    return float(out) if np.ndim(out) == 0 else out

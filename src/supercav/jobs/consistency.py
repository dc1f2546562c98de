"""What printed 2-state matrices allow, whatever the reading of the force laws.

Two checks hold for every model whose surface forces depend on the state through the local heave
velocity ``w - q x_i`` of [Cao2011, eq. 27] and whose moments are ``-x_i F_i`` (eqs. 10-11):

* a force at the cavitator (ahead of the CG) and its moment have opposite signs: ``B11 B21 < 0``;
* with the stations ``x_c, x_f`` and ``I_y/m`` taken from B (``x_c / (I_y/m) = |B21/B11|``,
  ``-x_f / (I_y/m) = |B22/B12|``, ``x_c - x_f`` the known fin-cavitator distance),
  ``x_c x_f A11 + (x_c + x_f)(A12 - u0) + (I_y/m) A22 = 0`` and ``(I_y/m) A21 = A12 - u0``.

The identity failing shows that at least one of A11, A12, A22 is off; :func:`printed_consistency`
also says which single entry, changed alone, would satisfy it, and by how much.
"""

from __future__ import annotations

import itertools

import numpy as np

from supercav.jobs.printed import PrintedMatrix, half_units

__all__ = ["printed_consistency", "identity_terms"]

#: The entries of A that enter the identity, with their row-major index.
_IDENTITY_ENTRIES = (("A11", 0), ("A12", 1), ("A22", 3))


def identity_terms(a: np.ndarray, b: np.ndarray, u0: float, distance: float):
    """Stations, ``I_y/m`` and the residuals of the two identities of the module docstring.

    Returns ``(x_c, x_f, k, terms, kinematic)``: stations from the CG [m], ``k = I_y/m`` [m^2],
    the three terms of ``x_c x_f A11 + (x_c + x_f)(A12 - u0) + k A22`` [m^2/s] and the residual
    ``k A21 - (A12 - u0)`` [m/s].
    """
    r1, r2 = abs(b[1, 0] / b[0, 0]), abs(b[1, 1] / b[0, 1])
    k = distance / (r1 + r2)
    xc, xf = r1 * k, -r2 * k
    terms = np.array([xc * xf * a[0, 0], (xc + xf) * (a[0, 1] - u0), k * a[1, 1]])
    return xc, xf, k, terms, a[1, 0] * k - (a[0, 1] - u0)


def _implied(a, b, u0, distance, digits) -> dict:
    """Each of A11, A12, A22 as the identity requires it with the other printed entries kept."""
    xc, xf, k, _, _ = identity_terms(a, b, u0, distance)
    a11, a12, a22 = a[0, 0], a[0, 1], a[1, 1]
    values = {
        "A11": -((xc + xf) * (a12 - u0) + k * a22) / (xc * xf),
        "A12": u0 - (xc * xf * a11 + k * a22) / (xc + xf),
        "A22": -(xc * xf * a11 + (xc + xf) * (a12 - u0)) / k,
    }
    out = {}
    for name, idx in _IDENTITY_ENTRIES:
        printed = float(a.ravel()[idx])
        v = float(values[name])
        out[name] = {"value": v, "printed": printed,
                     "half_units": half_units(v, printed, int(digits.ravel()[idx])),
                     "relative": (v - printed) / abs(printed)}
    return out


def printed_consistency(A: PrintedMatrix, B: PrintedMatrix, u0: float, distance: float) -> dict:
    """Reading-independent consistency checks of printed (A, B); see the module docstring.

    Parameters
    ----------
    A, B : PrintedMatrix
        Printed 2-state matrices (w, q; delta_c, delta_f).
    u0 : float
        Speed of the printed model [m/s].
    distance : float
        Fin-cavitator distance [m].

    Returns
    -------
    dict
        ``cavitator_force_moment_sign``, ``fin_force_moment_sign``, ``A_identity`` (with
        ``implied``: each of A11, A12, A22 as the identity requires it alone, in half-units of its
        last printed digit) and ``kinematic_identity``.
    """
    a, b = A.values, B.values
    _, _, _, terms, kin = identity_terms(a, b, u0, distance)
    res, size = terms.sum(), np.abs(terms).sum()
    # linear bound of the same residuals from rounding every printed entry by half a unit of its last digit
    half = []
    for M in (A, B):
        e = np.floor(np.log10(np.abs(M.values)))
        half.append(0.5 * 10.0 ** (e - M.digits + 1))
    bound = np.zeros(2)
    for which, _M in enumerate((a, b)):
        for i, j in itertools.product(range(2), range(2)):
            a2, b2 = a.copy(), b.copy()
            (a2 if which == 0 else b2)[i, j] += half[which][i, j]
            _, _, _, t2, k2 = identity_terms(a2, b2, u0, distance)
            bound += np.abs([t2.sum() - res, k2 - kin])
    implied = _implied(a, b, u0, distance, A.digits)
    return {
        "cavitator_force_moment_sign": {
            "B11": float(b[0, 0]), "B21": float(b[1, 0]),
            "consistent": bool(b[0, 0] * b[1, 0] < 0),
            "statement": "a force at the cavitator, ahead of the CG, and its moment about the CG have "
                         "opposite signs (M = -x_c F_z with x_c > 0), so B11 and B21 must differ in sign",
        },
        "fin_force_moment_sign": {
            "B12": float(b[0, 1]), "B22": float(b[1, 1]),
            "consistent": bool(b[0, 1] * b[1, 1] > 0),
        },
        "A_identity": {
            "formula": "x_c x_f A11 + (x_c + x_f)(A12 - u0) + (I_y/m) A22 = 0, stations and I_y/m from B",
            "relative_residual": float(res / size),
            "rounding_bound": float(bound[0] / size),
            "consistent": bool(abs(res) <= bound[0]),
            "implied": implied,
        },
        "kinematic_identity": {
            "formula": "(I_y/m) A21 = A12 - u0 (dM/dw = dF/dq)",
            "relative_residual": float(kin / abs(a[0, 1] - u0)),
            "rounding_bound": float(bound[1] / abs(a[0, 1] - u0)),
            "consistent": bool(abs(kin) <= bound[1]),
        },
    }

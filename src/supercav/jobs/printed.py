"""The values [Cao2011] prints and this package compares against, in one place.

Everything here is transcribed from the paper, with its equation or section; nothing here is computed.
The paper's *inputs* (geometry, ``u0``, ``sigma``, ``C_x0``) live with the preset that uses them
(:func:`supercav.vehicle.preset`); its *results* (the matrices (33)-(34), the gain (37) and the
window of Fig. 1) live here, with the arithmetic of printed digits that the comparisons use.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["PrintedMatrix", "PAPER_A", "PAPER_B", "PAPER_K", "PAPER_K_DECIMALS", "PAPER_FIG1_WINDOW_S",
           "ENTRY_NAMES", "agreeing_digits", "half_units"]


class PrintedMatrix:
    """A matrix as printed: values and their number of significant digits.

    Parameters
    ----------
    rows : sequence of sequence of str
        Entries as printed, e.g. ``[["-20.0072", "145.866"], ...]``.
    """

    def __init__(self, rows):
        self.text = tuple(tuple(str(s) for s in row) for row in rows)
        try:
            self.values = np.array([[float(s) for s in row] for row in self.text])
        except ValueError as exc:
            raise ValueError(f"printed matrix entries must be numbers: {exc}") from None
        if self.values.ndim != 2 or not np.all(np.isfinite(self.values)):
            raise ValueError("printed matrix must be a finite 2-D array")
        self.digits = np.array([[_sig_digits(s) for s in row] for row in self.text])

    @classmethod
    def from_values(cls, values) -> "PrintedMatrix":
        """From floats, taking each entry's shortest repr as the printed text."""
        arr = np.asarray(values, dtype=float)
        return cls([[repr(float(v)) for v in row] for row in np.atleast_2d(arr)])


def _sig_digits(text: str) -> int:
    mant = text.strip().lstrip("+-").lower().split("e")[0].replace(".", "").lstrip("0")
    return max(len(mant), 1)


#: State matrix (33) of [Cao2011], states (w, q), as printed (A22 is the only entry with 5 digits).
PAPER_A = PrintedMatrix([["-20.0072", "145.866"], ["248.057", "-271.07"]])
#: Input matrix (34) of [Cao2011], inputs (delta_c, delta_f), as printed.
PAPER_B = PrintedMatrix([["1240.45", "-638.177"], ["15379.5", "-775.382"]])
#: State-feedback gain (37) of [Cao2011], ``u = -K x``, as printed.
PAPER_K = np.array([[-1.0181, -0.1977], [-11.5640, -11.4865]])
#: Decimals printed in (37).
PAPER_K_DECIMALS = 4
#: The window of Fig. 1 [s], in which [Cao2011, sec. 4] reports w and q reaching 10^30 for 1 deg steps:
#: "w and q responded between 0s to 1.2s ... The largest value could be reach 10^30".
PAPER_FIG1_WINDOW_S = 1.2

#: Names of the eight entries of (33)-(34), row by row.
ENTRY_NAMES = ("A11", "A12", "A21", "A22", "B11", "B12", "B21", "B22")


def half_units(model: float, printed: float, printed_digits: int) -> float:
    """``|model - printed|`` in half-units of the last printed digit of ``printed``.

    At most 1 means the model reproduces every printed digit (it rounds to the printed value).

    Examples
    --------
    >>> round(half_units(-271.1011, -271.07, 5), 3)
    6.22
    """
    if printed == 0.0:
        return 0.0 if model == 0.0 else math.inf
    e = math.floor(math.log10(abs(printed)))
    return abs(model - printed) / (0.5 * 10.0 ** (e - printed_digits + 1))


def agreeing_digits(model: float, printed: float, printed_digits: int) -> int:
    """Leading significant digits of ``printed`` that ``model`` reproduces.

    The largest ``d <= printed_digits`` with ``|model - printed| <= 0.5 * 10**(e - d + 1)``,
    ``e = floor(log10|printed|)``: the model agrees to within half a unit of the
    d-th significant digit.  0 when not even the first digit agrees.

    Examples
    --------
    >>> agreeing_digits(-20.00781, -20.0072, 6)
    4
    >>> agreeing_digits(1.0, 1.0, 3)
    3
    """
    if printed == 0.0:
        return printed_digits if model == 0.0 else 0
    e = math.floor(math.log10(abs(printed)))
    err = abs(model - printed)
    d = 0
    for k in range(1, printed_digits + 1):
        if err <= 0.5 * 10.0 ** (e - k + 1) * (1 + 1e-12):
            d = k
    return d

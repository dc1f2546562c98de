"""[Cao2011] Z. Cao, Modern Applied Science 5(2), 2011, doi:10.5539/mas.v5n2p204: values as printed.

Strings keep the printed digits; the tolerance of a comparison is half a unit of the last printed digit
unless the test says why not.
"""

#: Eq. (33), states (w, q).  A22 is the only entry printed with 5 significant digits.
A33 = (("-20.0072", "145.866"), ("248.057", "-271.07"))
#: Eq. (34), inputs (delta_c, delta_f).
B34 = (("1240.45", "-638.177"), ("15379.5", "-775.382"))
#: Eq. (37), u = -K x, 4 decimals.
K37 = (("-1.0181", "-0.1977"), ("-11.5640", "-11.4865"))
#: Sec. 4: "w and q responded between 0s to 1.2s ... The largest value could be reach 10^30" (Fig. 1, 1 deg steps).
FIG1_WINDOW_S = 1.2
FIG1_LEVEL = 1e30
#: Sec. 4, the model parameters "(John dzielski, Andrew kurdila, 2003)".
CAVITATOR_RADIUS_M = 0.0191
BODY_RADIUS_M = 0.05808
SIGMA = 0.02
SPEED_M_S = 124.0
BODY_LENGTH_M = 1.80
FIN_DISTANCE_M = 1.2  # "the distance between fins and cavitator is 1.2m"
#: Eqs. (1), (7)-(8): C = 0.82 (1 + sigma).
CX0 = 0.82


def values(rows):
    """The printed strings as floats, row by row."""
    return [[float(s) for s in row] for row in rows]


def half_unit(text: str) -> float:
    """Half a unit of the last printed digit of ``text``."""
    t = text.strip().lstrip("+-")
    decimals = len(t.split(".")[1]) if "." in t else 0
    return 0.5 * 10.0 ** (-decimals)

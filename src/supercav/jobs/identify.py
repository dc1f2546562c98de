"""Identify the physical parameters the paper does not print, from its A and B.

[Cao2011] prints the 2-state matrices (33)-(34) and the geometry (Rn, R, L,
sigma, u0, fin-cavitator distance) but not the mass, pitch inertia, CG
station or immersed fin area.  :func:`run_identification` fits those four by
nonlinear least squares (relative error of each entry) and searches three
things beside them:

* the reading of the ambiguous eqs. (1)-(3) and (7)-(9)
  (:data:`CAVITATOR_READINGS` x :data:`FIN_READINGS`);
* the point of the expansion (18)-(32) (:data:`LINEARIZATION_POINTS`): ``"trim"``,
  the level-flight trim of eq. (14) (deflections that carry the weight), or
  ``"zero"``, zero deflections and zero incidence at ``u0`` (the straight run about
  which an author linearizing by hand would expand; the weight is not balanced
  there, and the model keeps only the partials).  Same model, same physics; at a
  nonzero deflection the surface forces pick up w and q derivatives of order
  ``delta^2`` that the zero expansion does not have;
* an outlier: fits that leave one of the eight entries out, which tell "one bad
  entry" from "every entry slightly off".

Fits are ranked by (sign mismatches, entries reproduced to all their printed
digits, RMS relative error of the fitted entries); the best self-consistent fit
is kept (the preset's).

Magnitudes are fitted first: a reading and its mirror with the opposite
deflection sign give identical magnitudes and opposite signs in the
corresponding column of B, so the deflection senses are chosen afterwards
(fewest sign mismatches; ties broken by the convention that a positive
deflection of either surface gives an upward force).  Printed entries whose
sign the reading cannot reproduce are reported, never absorbed.  The checks
that do not depend on the reading are :mod:`supercav.jobs.consistency`.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares

from supercav.eom import PitchModel
from supercav.hydro.fins import span_for_area
from supercav.hydro.surface import SurfaceReading
from supercav.jobs.consistency import printed_consistency
from supercav.jobs.printed import ENTRY_NAMES, PAPER_A, PAPER_B, PrintedMatrix, agreeing_digits, half_units
from supercav.linearization import PAPER_STATES, linearize, linearize_about
from supercav.trimming import TrimError, trim
from supercav.vehicle import CAVITATOR_READING, DISK_CAVITATOR_READING, FIN_READING, MassProperties, \
    OperatingPoint, Vehicle

__all__ = [
    "PAPER_A",
    "PAPER_B",
    "CAVITATOR_READINGS",
    "FIN_READINGS",
    "LINEARIZATION_POINTS",
    "ENTRY_NAMES",
    "PrintedMatrix",
    "ReadingFit",
    "Identification",
    "run_identification",
    "agreeing_digits",
    "matrices_at",
]

#: Readings of eqs. (1)-(3) for the cavitator (see :mod:`supercav.hydro.surface`).
CAVITATOR_READINGS = (
    dataclasses.replace(CAVITATOR_READING, deflection_sign=1),
    dataclasses.replace(DISK_CAVITATOR_READING, deflection_sign=1),
    SurfaceReading(lift_sign=1, resolution_factor=1, name="printed (3), alpha_c local (deflected frame)"),
    SurfaceReading(lift_sign=1, incidence_factor=2, name="printed (3), alpha_c from (25)-(27)"),
)
#: Readings of eqs. (7)-(9) for the fins.
FIN_READINGS = (
    dataclasses.replace(FIN_READING, deflection_sign=1),
    SurfaceReading(lift_sign=1, name="body-frame, -L cos (as eq. 3)"),
    SurfaceReading(lift_sign=-1, drag_sign=-1, resolution_factor=1,
                   name="printed (9), alpha_f local (deflected frame)"),
    SurfaceReading(lift_sign=-1, drag_sign=-1, incidence_factor=2,
                   name="printed (9), alpha_f in the fin frame"),
)
#: A fitted entry within this many half-units of its last printed digit (one unit of that digit) is reproduced:
#: the printed value is then a rounding of the model's to within one unit; the paper's entries are within 0.6.
REPRODUCED_HALF_UNITS = 2.0
#: Points of the expansion (18)-(32): the level-flight trim, or zero deflections and zero incidence.
LINEARIZATION_POINTS = ("trim", "zero")
#: What the expansion points are, for reports.
POINT_DESCRIPTIONS = {
    "trim": "the level-flight trim of eq. (14): w = q = theta = 0, deflections carrying the weight",
    "zero": "zero deflections, zero incidence (w = q = theta = 0) at u0: the straight run expanded by hand",
}


def matrices_at(vehicle: Vehicle, op: OperatingPoint, at: str = "trim"):
    """The 2-state ``(A, B)`` of (32) at the expansion point ``at`` (``"trim"`` or ``"zero"``).

    Raises :class:`supercav.trimming.TrimError` at ``"trim"`` when the vehicle has no level-flight trim.
    """
    model = PitchModel(vehicle, op)
    if at == "trim":
        lm = linearize(trim(model), states=PAPER_STATES)
    elif at == "zero":
        lm = linearize_about(model, model.pack(), np.zeros(2), states=PAPER_STATES)
    else:
        raise ValueError(f"linearization point must be one of {', '.join(LINEARIZATION_POINTS)}, got {at!r}")
    return lm.A, lm.B


@dataclass(frozen=True)
class ReadingFit:
    """Least-squares fit of the unknown parameters under one reading, at one point, over some entries.

    Attributes
    ----------
    cavitator, fins : SurfaceReading
        The readings, with the deflection senses chosen.
    self_consistent : bool
    ok : bool
        False when the model cannot be evaluated (no trim under this reading at ``"trim"``;
        ``message`` says why).
    params : dict
        ``mass_kg, pitch_inertia_kg_m2, cg_station_m, fin_immersed_area_m2`` (and
        ``fin_distance_m`` when fitted).
    A, B : ndarray
        Model matrices (2-state) at the fitted parameters, with signs.
    rel_error : ndarray, shape (8,)
        ``(|model| - |printed|)/|printed|`` per entry (A11..B22).
    sign_mismatch : tuple of str
        Entries whose printed sign the reading does not reproduce.
    message : str
    vehicle : Vehicle or None
        The base vehicle with the fitted parameters and readings.
    at : {"trim", "zero"}
        Point of the expansion.
    left_out : str or None
        The entry left out of the fit (None: all eight fitted).
    digits, printed_digits : tuple of int
        Per entry: leading digits of the magnitude reproduced, digits printed.
    half_units : tuple of float
        Per entry: ``||model| - |printed||`` in half-units of the last printed digit.
    """

    cavitator: SurfaceReading
    fins: SurfaceReading
    self_consistent: bool
    ok: bool
    params: dict
    A: np.ndarray | None
    B: np.ndarray | None
    rel_error: np.ndarray | None
    sign_mismatch: tuple
    message: str = ""
    vehicle: Vehicle | None = None
    at: str = "trim"
    left_out: str | None = None
    digits: tuple = ()
    printed_digits: tuple = ()
    half_units: tuple = ()

    @property
    def fitted(self) -> np.ndarray:
        """Mask of the entries in the fit."""
        return np.array([n != self.left_out for n in ENTRY_NAMES])

    @property
    def n_full(self) -> int:
        """Entries (of all eight) whose magnitude reproduces every printed digit."""
        return int(sum(d == p for d, p in zip(self.digits, self.printed_digits))) if self.ok else 0

    @property
    def rms(self) -> float:
        """RMS of the relative magnitude errors of the fitted entries (inf when not evaluated)."""
        return float(np.sqrt(np.mean(self.rel_error[self.fitted] ** 2))) if self.ok else math.inf

    @property
    def max_error(self) -> float:
        """Largest relative magnitude error of the fitted entries."""
        return float(np.max(np.abs(self.rel_error[self.fitted]))) if self.ok else math.inf

    @property
    def rank_key(self) -> tuple:
        """(not evaluated, sign mismatches, -entries to all printed digits, RMS): smaller is better."""
        return (not self.ok, len(self.sign_mismatch), -self.n_full, self.rms)


@dataclass(frozen=True)
class Identification:
    """Result of :func:`run_identification`.

    Attributes
    ----------
    best : ReadingFit
        Best self-consistent fit (the preset's): reading, point and left-out entry.
    fits : list of ReadingFit
        Every fit, best first (:attr:`ReadingFit.rank_key`).
    free_distance : ReadingFit
        The best fit repeated with the fin-cavitator distance free as well (a check on the known distance).
    printed_A, printed_B : PrintedMatrix
    entries : list of dict
        Per entry of the best fit: ``name, printed, model, digits, printed_digits, sign_ok, half_units,
        relative_error, fitted``.
    checks : dict
        Reading-independent consistency checks of the printed matrices (:mod:`supercav.jobs.consistency`).
    vehicle : Vehicle
        Base vehicle with the identified parameters.
    op : OperatingPoint
    outlier : dict or None
        The entry the best fit leaves out, with its size and what the identity of A says about it; ``asked``:
        named by ``leave_out`` (not found by the search, so not evidence of an outlier).
    search : dict
        ``at`` and ``leave_out`` as requested.
    """

    best: ReadingFit
    fits: list
    free_distance: ReadingFit
    printed_A: PrintedMatrix
    printed_B: PrintedMatrix
    entries: list
    checks: dict
    vehicle: Vehicle
    op: OperatingPoint
    outlier: dict | None = None
    search: dict = dataclasses.field(default_factory=dict)

    @property
    def A_digits(self) -> list:
        return [[e["digits"] for e in self.entries[0:2]], [e["digits"] for e in self.entries[2:4]]]

    @property
    def B_digits(self) -> list:
        return [[e["digits"] for e in self.entries[4:6]], [e["digits"] for e in self.entries[6:8]]]

    @property
    def sign_mismatch(self) -> list:
        return list(self.best.sign_mismatch)

    @property
    def n_full(self) -> int:
        """Entries of the best fit reproduced to all their printed digits (magnitudes)."""
        return self.best.n_full

    @property
    def at(self) -> str:
        """Expansion point of the best fit."""
        return self.best.at

    @property
    def mean_density_ratio(self) -> float:
        """Identified mass over the water displaced by the hull [-]: cone over the forward third, cylinder aft
        [DK2003], volume ``(7/9) pi R^2 L``, with the hull's printed radius."""
        return self.mean_density_ratio_for(self.vehicle.body.radius)

    def mean_density_ratio_for(self, radius: float) -> float:
        """:attr:`mean_density_ratio` with a hull of ``radius`` [m] (the ratio goes as 1 / radius^2: the paper's
        printed radius and the benchmark's give different densities for the same identified mass)."""
        hull = dataclasses.replace(self.vehicle.body, radius=radius)
        return self.best.params["mass_kg"] / (self.vehicle.water.density * hull.volume)

    @property
    def misses(self) -> list:
        """``(entry, half-units)`` of the fitted entries of the best fit that miss their printed value by more than
        :data:`REPRODUCED_HALF_UNITS` half-units of its last printed digit (magnitudes), largest first."""
        out = [(e["name"], float(e["half_units"])) for e in self.entries
               if e["fitted"] and not e["half_units"] <= REPRODUCED_HALF_UNITS]
        return sorted(out, key=lambda m: -m[1])

    @property
    def reproduces(self) -> bool:
        """Whether the best fit reproduces every fitted entry to within one unit of its last printed digit: if
        not, no reading of the search explains the printed matrices and the best fit is only the closest."""
        return self.best.ok and not self.misses

    def leave_one_out(self, fit: ReadingFit | None = None) -> list:
        """The fits of the same readings and point as ``fit`` (default: the best), none left out first."""
        f = fit or self.best
        same = [g for g in self.fits if g.cavitator.name == f.cavitator.name and g.fins.name == f.fins.name
                and g.at == f.at]
        return sorted(same, key=lambda g: -1 if g.left_out is None else ENTRY_NAMES.index(g.left_out))


def _with_params(base: Vehicle, op: OperatingPoint, p, cav: SurfaceReading, fin: SurfaceReading,
                 distance: float | None = None) -> Vehicle:
    mass, iy, cg, area = (float(t) for t in p[:4])
    fins = base.fins if distance is None else dataclasses.replace(base.fins, distance=float(distance))
    rcav = base.cavity_radius_at(fins.distance, op.sigma)
    span = span_for_area(area, fins.count, fins.chord, base.body.radius, rcav)
    return dataclasses.replace(
        base,
        fins=dataclasses.replace(fins, span=span),
        mass=MassProperties(mass=mass, pitch_inertia=iy, cg_station=cg),
        cavitator_reading=cav,
        fin_reading=fin,
    )


def _initial_guess(A: np.ndarray, B: np.ndarray, base: Vehicle, op: OperatingPoint) -> np.ndarray:
    """Closed-form first guess from the small-angle structure of B (any reading)."""
    qc = 0.5 * base.water.density * op.speed**2 * base.cavitator.drag_coefficient * (1 + op.sigma)
    mass = qc * base.cavitator.area / abs(B[0, 0])
    r1, r2 = abs(B[1, 0] / B[0, 0]), abs(B[1, 1] / B[0, 1])
    iy_m = base.fins.distance / (r1 + r2)
    cg = base.cavitator.station + r1 * iy_m
    cg = min(max(cg, base.cavitator.station + 1e-3), base.body.length - 1e-3)
    area = mass * abs(B[0, 1]) / qc
    return np.array([mass, mass * iy_m, cg, area])


def _fit(A: PrintedMatrix, B: PrintedMatrix, base, op, cav, fin, at="trim", left_out=None, free_distance=False,
         p_start=None) -> ReadingFit:
    a, b = A.values, B.values
    target = np.concatenate([np.abs(a).ravel(), np.abs(b).ravel()])
    mask = np.array([n != left_out for n in ENTRY_NAMES])
    p0 = _initial_guess(a, b, base, op) if p_start is None else np.asarray(p_start[:4], dtype=float)
    if free_distance:
        p0 = np.append(p0, base.fins.distance)
    lo = np.array([1e-9, 1e-12, base.cavitator.station + 1e-6, 1e-12] + ([1e-3] if free_distance else []))
    hi = np.array([np.inf, np.inf, base.body.length - 1e-6, np.inf]
                  + ([base.body.length - base.cavitator.station] if free_distance else []))
    p0 = np.clip(p0, lo * (1 + 1e-9), hi)  # inside the bounds: a first guess, not a result
    penalty = np.full(8, 10.0)
    sc = cav.self_consistent and fin.self_consistent

    def resid(p):
        try:
            veh = _with_params(base, op, p, cav, fin, p[4] if free_distance else None)
            Am, Bm = matrices_at(veh, op, at)
        except (TrimError, ValueError):
            return penalty
        return (np.concatenate([np.abs(Am).ravel(), np.abs(Bm).ravel()]) - target) / target

    failed = dict(self_consistent=sc, ok=False, params={}, A=None, B=None, rel_error=None, sign_mismatch=(),
                  at=at, left_out=left_out)
    if resid(p0) is penalty:
        return ReadingFit(cav, fin, message="no trim exists under this reading at the first guess", **failed)
    sol = least_squares(lambda p: resid(p)[mask], p0, bounds=(lo, hi), x_scale=np.abs(p0), xtol=1e-15,
                        ftol=1e-15, gtol=1e-15, max_nfev=400)
    p = sol.x
    veh = _with_params(base, op, p, cav, fin, p[4] if free_distance else None)
    try:
        Am, Bm = matrices_at(veh, op, at)
    except (TrimError, ValueError) as exc:
        return ReadingFit(cav, fin, message=f"no trim exists under this reading: {exc}", **failed)
    # choose the deflection senses: fewest sign mismatches per column, ties -> upward force for +delta
    readings = []
    for col, rd in ((0, cav), (1, fin)):
        mism_plus = int(np.sum(np.sign(Bm[:, col]) != np.sign(b[:, col])))
        mism_minus = int(np.sum(np.sign(-Bm[:, col]) != np.sign(b[:, col])))
        upward_plus = Bm[0, col] < 0  # d(w_dot)/d(delta) < 0: upward force for +delta
        flip = mism_minus < mism_plus or (mism_minus == mism_plus and not upward_plus)
        if flip:
            Bm[:, col] = -Bm[:, col]
        readings.append(rd.with_deflection_sign(-rd.deflection_sign if flip else rd.deflection_sign))
    cav, fin = readings
    veh = dataclasses.replace(veh, cavitator_reading=cav, fin_reading=fin)
    model = np.concatenate([Am.ravel(), Bm.ravel()])
    printed = np.concatenate([a.ravel(), b.ravel()])
    ndig = np.concatenate([A.digits.ravel(), B.digits.ravel()]).astype(int)
    mism = tuple(n for n, x, y in zip(ENTRY_NAMES, model, printed) if np.sign(x) != np.sign(y))
    params = {"mass_kg": p[0], "pitch_inertia_kg_m2": p[1], "cg_station_m": p[2], "fin_immersed_area_m2": p[3]}
    if free_distance:
        params["fin_distance_m"] = p[4]
    return ReadingFit(cav, fin, sc, True, {k: float(v) for k, v in params.items()}, Am, Bm,
                      (np.abs(model) - np.abs(printed)) / np.abs(printed), mism, vehicle=veh, at=at,
                      left_out=left_out,
                      digits=tuple(agreeing_digits(abs(x), abs(y), int(n)) for x, y, n in zip(model, printed, ndig)),
                      printed_digits=tuple(int(n) for n in ndig),
                      half_units=tuple(half_units(abs(x), abs(y), int(n)) for x, y, n in zip(model, printed, ndig)))


def _start(fit: ReadingFit) -> list:
    return [fit.params[k] for k in ("mass_kg", "pitch_inertia_kg_m2", "cg_station_m", "fin_immersed_area_m2")]


def _outlier(best: ReadingFit, checks: dict, asked: bool) -> dict | None:
    """The left-out entry of ``best``: found by the search (``asked`` False, an outlier) or named by the user."""
    if best.left_out is None:
        return None
    i = ENTRY_NAMES.index(best.left_out)
    model = float(np.concatenate([best.A.ravel(), best.B.ravel()])[i])
    implied = checks["A_identity"]["implied"]
    out = {"entry": best.left_out, "asked": bool(asked), "model": model, "half_units": best.half_units[i],
           "relative": float(best.rel_error[i]), "digits": best.digits[i], "printed_digits": best.printed_digits[i],
           "others_full": int(sum(d == p for k, (d, p) in enumerate(zip(best.digits, best.printed_digits)) if k != i)),
           "identity": {k: dict(v) for k, v in implied.items()}}
    if best.left_out in implied:
        out["identity_value"] = implied[best.left_out]["value"]
        out["identity_half_units"] = implied[best.left_out]["half_units"]
    return out


def run_identification(
    base: Vehicle,
    op: OperatingPoint,
    A: PrintedMatrix = PAPER_A,
    B: PrintedMatrix = PAPER_B,
    *,
    cavitator_readings=CAVITATOR_READINGS,
    fin_readings=FIN_READINGS,
    at: str = "both",
    leave_out: str = "auto",
) -> Identification:
    """Fit mass, pitch inertia, CG station and immersed fin area to printed (A, B).

    Parameters
    ----------
    base : Vehicle
        Known geometry (cavitator radius and station, body, fin distance, fin
        chord and count, water); its mass properties and fin span are replaced.
    op : OperatingPoint
        Speed and cavitation number of the printed model.
    A, B : PrintedMatrix
        The printed 2-state matrices (w, q; delta_c, delta_f); default: the
        paper's (33)-(34).
    cavitator_readings, fin_readings : sequence of SurfaceReading
        Readings to try (all pairs).
    at : {"both", "trim", "zero"}
        Expansion points to search (:data:`LINEARIZATION_POINTS`).
    leave_out : {"auto", "none"} or entry name
        ``"auto"``: beside the fit of all eight entries, the self-consistent readings are fitted
        leaving each entry out in turn; ``"none"``: all eight always; ``"A22"`` etc.: that entry
        out of every fit of a self-consistent reading.

    Returns
    -------
    Identification

    Notes
    -----
    Only the immersed fin area of eq. (6) is identifiable, not the fin chord
    and span separately; the fitted vehicle keeps the base chord and sets the
    span to give that area.  Entries and readings that the search leaves out
    are reported, never dropped: every fit is in ``fits``.

    Examples
    --------
    >>> from supercav.vehicle import preset
    >>> ident = run_identification(*preset("paper"))   # doctest: +SKIP
    """
    if A.values.shape != (2, 2) or B.values.shape != (2, 2):
        raise ValueError(f"identify expects 2x2 A and B, got {A.values.shape} and {B.values.shape}")
    comp = base.components
    if comp.cavitator != "paper" or comp.fins != "paper" or base.fins.chord is None:
        # the fit varies the immersed area of the paper's fins (eq. 6, chord x immersed span) under every
        # reading of eqs. (1)-(3), (7)-(9): a vehicle of other force models has nothing of the kind to fit
        have = ", ".join([f"cavitator = {comp.cavitator!r}", f"fins = {comp.fins!r}"]
                         + (["no [fins] chord"] if base.fins.chord is None else []))
        raise ValueError("identify fits the paper's force models: it needs [components] cavitator = \"paper\" and "
                         "fins = \"paper\" with [fins] chord [m] (the immersed fin area is fitted); this vehicle has "
                         f"{have}")
    if np.any(A.values == 0) or np.any(B.values == 0):
        raise ValueError("identify: the printed A and B must have no zero entries (relative errors)")
    points = LINEARIZATION_POINTS if at == "both" else (at,)
    if any(p not in LINEARIZATION_POINTS for p in points):
        raise ValueError(f"identify: at must be both, {' or '.join(LINEARIZATION_POINTS)}; got {at!r}")
    if leave_out not in ("auto", "none") + ENTRY_NAMES:
        raise ValueError(f"identify: leave_out must be auto, none or one of {', '.join(ENTRY_NAMES)}; "
                         f"got {leave_out!r}")
    fits = [_fit(A, B, base, op, c, f, pt) for c in cavitator_readings for f in fin_readings for pt in points]
    wholes = [g for g in fits if g.ok and g.self_consistent]
    if leave_out != "none" and wholes:
        # leaving an entry out changes no sign (the signs are those of the reading, whatever the parameters), so
        # only the self-consistent readings with the fewest sign mismatches can become the best
        fewest = min(len(g.sign_mismatch) for g in wholes)
        names = ENTRY_NAMES if leave_out == "auto" else (leave_out,)
        loo = [_fit(A, B, base, op, g.cavitator, g.fins, g.at, left_out=name, p_start=_start(g))
               for g in wholes if len(g.sign_mismatch) == fewest for name in names]
        if leave_out != "auto":  # that entry out of every fit of the candidates
            out = {id(g) for g in wholes if len(g.sign_mismatch) == fewest}
            fits = [g for g in fits if id(g) not in out]
        fits += loo
    fits.sort(key=lambda g: g.rank_key)
    consistent = [g for g in fits if g.ok and g.self_consistent]
    if not consistent:
        raise ValueError("identify: no self-consistent reading admits a trim for these matrices")
    best = consistent[0]
    free = _fit(A, B, base, op, best.cavitator, best.fins, best.at, left_out=best.left_out, free_distance=True,
                p_start=_start(best))
    model = np.concatenate([best.A.ravel(), best.B.ravel()])
    printed = np.concatenate([A.values.ravel(), B.values.ravel()])
    entries = []
    for k, (name, mv, pv) in enumerate(zip(ENTRY_NAMES, model, printed)):
        entries.append({
            "name": name, "printed": float(pv), "model": float(mv), "printed_digits": best.printed_digits[k],
            # a wrong sign is reported separately; the digits are those of the magnitude
            "digits": best.digits[k], "sign_ok": bool(np.sign(mv) == np.sign(pv)),
            "half_units": best.half_units[k], "relative_error": float(best.rel_error[k]),
            "fitted": name != best.left_out,
        })
    checks = printed_consistency(A, B, op.speed, base.fins.distance)
    return Identification(best=best, fits=fits, free_distance=free, printed_A=A, printed_B=B,
                          entries=entries, checks=checks, vehicle=best.vehicle, op=op,
                          outlier=_outlier(best, checks, leave_out not in ("auto", "none")),
                          search={"at": at, "leave_out": leave_out})

"""Identification of the unprinted parameters from the printed (33)-(34)."""

import dataclasses
import math

import numpy as np
import pytest

from reference import cao2011
from supercav.eom import PitchModel
from supercav.jobs import printed
from supercav.jobs.identify import PAPER_A, PAPER_B, PrintedMatrix, agreeing_digits, run_identification, matrices_at
from supercav.linearization import PAPER_STATES, linearize
from supercav.trimming import trim
from supercav.vehicle import PAPER_IDENTIFIED, MassProperties


@pytest.fixture(scope="module")
def ident(paper):
    return run_identification(*paper)


def test_preset_is_the_identified_parameter_set(ident):
    for k, v in PAPER_IDENTIFIED.items():
        # least-squares optimum reached to xtol 1e-15; the preset stores it to full precision
        assert ident.best.params[k] == pytest.approx(v, rel=1e-6), k


def test_printed_entries_agree_to_the_claimed_digits(ident):
    # Cao2011 eqs. (33)-(34): each model entry is within half a unit of its claimed d-th digit
    for e in ident.entries:
        p, mv, d = e["printed"], e["model"], e["digits"]
        assert d >= 4, e
        half_unit = 0.5 * 10 ** (math.floor(math.log10(abs(p))) - d + 1)
        assert abs(abs(mv) - abs(p)) <= half_unit * (1 + 1e-9)
    assert ident.sign_mismatch == ["B11"]
    assert ident.best.self_consistent


def test_best_fit_is_the_body_frame_reading_at_zero_deflection_with_a22_out(ident):
    b = ident.best
    assert (b.cavitator.name, b.fins.name) == ("body-frame, -L cos (eq. 3)", "body-frame, +L cos (eq. 9)")
    assert b.at == "zero" and b.left_out == "A22"
    assert ident.n_full == 7
    assert b.max_error < 2e-6  # the seven fitted entries: within their rounding (half a unit ~ 2e-6 relative)


def test_reproduced_entries_within_half_a_unit_of_the_printed_digit(ident):
    # [Cao2011, eqs. 33-34], the tests' own transcription: where the report claims every printed digit,
    # the magnitude is within half a unit of the last printed digit (the rounding of the print)
    texts = [t for rows in (cao2011.A33, cao2011.B34) for row in rows for t in row]
    full = [e for e in ident.entries if e["digits"] == e["printed_digits"]]
    assert [e["name"] for e in full] == ["A11", "A12", "A21", "B11", "B12", "B21", "B22"]
    for e in full:
        text = texts[printed.ENTRY_NAMES.index(e["name"])]
        assert abs(abs(e["model"]) - abs(float(text))) <= cao2011.half_unit(text), e


def test_outlier_a22_is_what_the_identity_of_a_asks_for(ident):
    o = ident.outlier
    assert o["entry"] == "A22" and o["others_full"] == 7
    # regression of the search (the size is the finding): 6.2 half-units of the last printed digit of -271.07
    assert 5.5 < o["half_units"] < 7.0
    assert o["relative"] == pytest.approx(1.15e-4, rel=0.02)
    # the identity with the other printed entries asks for nearly the same A22: within one half-unit
    assert abs(o["identity_value"] - o["model"]) < cao2011.half_unit("-271.07")
    imp = ident.checks["A_identity"]["implied"]
    assert imp["A11"]["half_units"] > 100  # A11 alone cannot explain the identity's residual
    assert imp["A12"]["half_units"] < 10 and imp["A22"]["half_units"] < 10


def test_the_trim_expansion_reaches_fewer_digits(paper):
    at_trim = run_identification(*paper, at="trim", leave_out="none")
    assert at_trim.best.at == "trim" and at_trim.outlier is None
    assert at_trim.n_full == 0  # every entry slightly off: the old result, spread over all eight
    zero = run_identification(*paper, at="zero", leave_out="none")
    assert zero.n_full == 2 and zero.best.rms < at_trim.best.rms


def test_leave_out_a_named_entry(paper):
    res = run_identification(*paper, at="zero", leave_out="A12")
    assert res.best.left_out == "A12" and res.outlier["entry"] == "A12"
    assert not res.entries[1]["fitted"]
    # named by the user, not found by the search: not called an outlier
    assert res.outlier["asked"] is True
    with pytest.raises(ValueError, match="leave_out"):
        run_identification(*paper, leave_out="C11")
    with pytest.raises(ValueError, match="at must be"):
        run_identification(*paper, at="cruise")


def test_own_trim_does_not_give_the_papers_matrices(ident, paper):
    # the identified vehicle at its own level-flight trim: the terms of order delta_0^2 the trim adds
    A, B = matrices_at(*paper, at="trim")
    rel = np.abs(np.concatenate([(A - ident.best.A).ravel(), (B - ident.best.B).ravel()])
                 / np.abs(np.concatenate([ident.best.A.ravel(), ident.best.B.ravel()])))
    assert 1e-4 < rel.max() < 1e-3 and int(np.argmax(rel)) == printed.ENTRY_NAMES.index("B12")


def test_identified_hull_is_lighter_than_water(ident):
    assert ident.mean_density_ratio == pytest.approx(0.40, abs=0.005)  # m / (rho (7/9) pi R^2 L)


def test_library_transcription_of_the_printed_values():
    assert printed.PAPER_A.text == cao2011.A33 and printed.PAPER_B.text == cao2011.B34
    assert np.array_equal(printed.PAPER_K, np.array(cao2011.values(cao2011.K37)))
    assert printed.PAPER_FIG1_WINDOW_S == cao2011.FIG1_WINDOW_S


def test_printed_matrices_are_internally_inconsistent(ident):
    ch = ident.checks
    assert not ch["cavitator_force_moment_sign"]["consistent"]  # B11, B21 same sign
    assert ch["fin_force_moment_sign"]["consistent"]
    a = ch["A_identity"]
    assert 1e-5 < a["relative_residual"] < 1e-4 and abs(a["relative_residual"]) > a["rounding_bound"]
    assert ch["kinematic_identity"]["consistent"]


def test_free_distance_recovers_the_printed_fin_distance(ident):
    # Cao2011 sec. 4: fins 1.2 m aft of the cavitator; without the outlier the free fit lands within 1e-5
    assert ident.free_distance.params["fin_distance_m"] == pytest.approx(cao2011.FIN_DISTANCE_M, rel=1e-5)


def test_cg_is_the_dk_station(ident):
    # the identified CG is 17L/28 aft of the nose (cone + cylinder of uniform density), to the A inconsistency
    assert ident.best.params["cg_station_m"] == pytest.approx(17 * 1.8 / 28, rel=1e-4)


def test_identification_recovers_a_known_vehicle_exactly(paper):
    # synthetic truth: matrices generated by the model itself must be fitted to ~machine precision
    v, op = paper
    truth = dataclasses.replace(v, mass=MassProperties(8.0, 0.7, 1.05))
    lm = linearize(trim(PitchModel(truth, op)), states=PAPER_STATES)
    A, B = PrintedMatrix.from_values(lm.A), PrintedMatrix.from_values(lm.B)
    res = run_identification(v, op, A, B)
    assert res.best.params["mass_kg"] == pytest.approx(8.0, rel=1e-7)  # optimiser tolerance
    assert res.best.params["pitch_inertia_kg_m2"] == pytest.approx(0.7, rel=1e-7)
    assert res.best.params["cg_station_m"] == pytest.approx(1.05, rel=1e-7)
    assert res.best.params["fin_immersed_area_m2"] == pytest.approx(truth.fin_reference_area(op.sigma), rel=1e-7)
    assert res.sign_mismatch == []
    assert res.best.max_error < 1e-9


def test_readings_ranked_and_degenerate_ones_reported(ident):
    fits = ident.fits
    assert fits[0].ok
    assert any(not f.ok and "no trim" in f.message for f in fits)
    keys = [f.rank_key for f in fits]
    assert keys == sorted(keys)
    # every reading at both points, all eight entries fitted, is in the table
    assert sum(f.left_out is None for f in fits) == 32


def test_agreeing_digits():
    assert agreeing_digits(145.8653, 145.866, 6) == 5
    assert agreeing_digits(145.866, 145.866, 6) == 6
    assert agreeing_digits(-20.00781, -20.0072, 6) == 4
    assert agreeing_digits(300.0, 145.866, 6) == 0


def test_bad_printed_input(paper):
    with pytest.raises(ValueError, match="numbers"):
        PrintedMatrix([["1", "x"], ["2", "3"]])
    with pytest.raises(ValueError, match="2x2"):
        run_identification(*paper, PrintedMatrix([["1", "2", "3"]]), PAPER_B)
    with pytest.raises(ValueError, match="zero"):
        run_identification(*paper, PrintedMatrix([["0", "1"], ["1", "1"]]), PAPER_B)
    assert PAPER_A.digits.tolist() == [[6, 6], [6, 5]]


def test_the_search_finds_the_outlier_and_the_fit_reproduces(ident):
    # the preset search (auto) leaves A22 out and every fitted entry is within 0.6 half-units (README table)
    assert ident.outlier["entry"] == "A22" and ident.outlier["asked"] is False
    assert ident.reproduces and ident.misses == []


def test_matrices_that_no_reading_fits_are_not_called_reproduced(paper):
    # every entry rounded to two significant digits and B21 divided by ten: no reading of eqs. (3) and (9) gives
    # B21 / B11 = 1.2 (the paper's ratio is 12.4, fixed by the fin and cavitator stations), so at least B21 misses
    A = PrintedMatrix([["-20", "150"], ["250", "-270"]])
    B = PrintedMatrix([["1200", "-640"], ["1500", "-780"]])
    res = run_identification(*paper, A, B, at="zero", leave_out="none")
    assert not res.reproduces
    names = [m[0] for m in res.misses]
    by_name = {e["name"]: e["half_units"] for e in res.entries}
    assert names[0] == "B21" and all(by_name[k] > 2.0 for k in names)
    assert [h for _, h in res.misses] == sorted((h for _, h in res.misses), reverse=True)
    assert all(by_name[e] <= 2.0 for e in by_name if e not in names)

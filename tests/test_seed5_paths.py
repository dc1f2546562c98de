"""Paths that the seed-5 mutation sample found unchecked (benchmarks/README_mutation.md), each against an
independent expectation: the reader's gain controller, the sampled crossing at the first record, the trim point
kept by a reduced linear model, an empty range of samples."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from supercav.io.config import loads_config
from supercav.runs import first_time_above

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def test_a_design_gain_without_a_controller_is_the_gain_controller():
    """[design] gain alone (no [simulation] controller) is a request for that gain: the reader makes it "gain" (it
    would otherwise be the default LQR, dropping the gain the file gives)."""
    text = (EXAMPLES / "dk2003.toml").read_text().replace('controller = "gain"\n', "")
    assert 'controller = "gain"' not in text
    d = loads_config(text).design
    assert d.controller == "gain" and d.gain == ((-0.1, 1.0, 0.0, 0.2), (0.0, 0.0, 0.0, 0.0))


def test_first_time_above_at_the_first_record_and_between_records():
    t = np.array([0.0, 1.0, 2.0, 3.0])
    assert first_time_above(t, [5.0, 6.0, 7.0, 8.0], 1.0) == 0.0          # above from the first record
    assert first_time_above(t, [0.0, 0.0, 2.0, 4.0], 1.0) == pytest.approx(1.5, rel=1e-15)   # linear between 1 and 2
    assert first_time_above(t, [0.0, 0.5, 0.9, 1.0], 1.0) is None         # reaching the level is not exceeding it


def test_a_reduced_linear_model_keeps_its_trim_point():
    from supercav.eom import PitchModel
    from supercav.linearization import linearize
    from supercav.trimming import trim
    from supercav.vehicle import preset

    lm = linearize(trim(PitchModel(*preset("paper"))))
    sub = lm.reduced(("w", "q"))
    assert sub.point is lm.point and sub.method == lm.method
    assert np.array_equal(sub.A, lm.A[np.ix_([1, 2], [1, 2])]) and np.array_equal(sub.B, lm.B[[1, 2]])


def test_an_empty_range_of_samples_draws_nothing():
    from supercav.uncertainty.sampling import sample_uniforms

    for sampler in ("random", "sobol", "lhs"):
        u = sample_uniforms(3, 5, 5, 2, sampler, n=10)
        assert u.shape == (0, 2)
    with pytest.raises(ValueError):
        sample_uniforms(3, 6, 5, 2)


def test_participation_factors_against_their_definition():
    """|l_ik r_ik| with each mode's column normalised to sum 1 (a mode's shares of the states), recomputed from
    numpy's eigenvectors on a 3-state matrix whose products l_ik r_ik have both signs (so that the rows of |.| do
    not sum to 1 as well); for a triangular A the slow mode lives in the first state only."""
    from supercav.control.analysis import _participation

    A = np.array([[-1.0, 2.0, 0.5], [0.3, -4.0, 1.0], [2.0, -1.0, -9.0]])
    lam, P = _participation(A)
    w, R = np.linalg.eig(A)
    L = np.linalg.inv(R).T          # left eigenvectors as columns, l_k^T r_k = 1
    ref = np.abs(L * R)
    assert not np.allclose(ref.sum(axis=1), ref.sum(axis=1)[0])   # the rows differ: a real test of the axis
    ref /= ref.sum(axis=0)
    order = [int(np.argmin(np.abs(w - z))) for z in lam]
    assert np.allclose(P, ref[:, order], rtol=1e-12, atol=1e-15)
    lam2, P2 = _participation(np.array([[-1.0, 0.0], [3.0, -10.0]]))
    slow = int(np.argmin(np.abs(lam2 + 1.0)))
    assert P2[0, slow] == pytest.approx(1.0, abs=1e-15) and P2[1, slow] == pytest.approx(0.0, abs=1e-15)


def test_step_nodes_default_is_equal_steps_and_step_counts_are_integers():
    from supercav.simulate.closedloop import SimulationSpec, linear_state_feedback, simulate_closed_loop, step_nodes

    assert step_nodes(1.0, 0.3).tolist() == [0.0, 0.3, 0.6, 0.8999999999999999, 1.0]
    from helpers import Oscillator

    plant = Oscillator()
    r = simulate_closed_loop(plant, np.array([[1.0, 0.0], [0.5, 0.0]]), linear_state_feedback(np.zeros((1, 2)),
                             np.zeros(2), np.zeros(1)), SimulationSpec(t_end=0.1, dt=0.01))
    assert r.info["n_steps"].dtype.kind == "i" and r.info["n_steps"].tolist() == [10, 10]

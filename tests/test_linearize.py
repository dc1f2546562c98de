"""Analytic linearization (18)-(32) against central differences of the nonlinear model."""

import dataclasses

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from supercav.eom import PitchModel
from supercav.linearization import PAPER_STATES, linearize
from supercav.trimming import trim
from supercav.vehicle import MassProperties, OperatingPoint


def _rel_rowwise(a, b):
    scale = np.maximum(np.abs(a).max(axis=1, keepdims=True), 1e-300)
    return np.max(np.abs(a - b) / scale)


def test_analytic_equals_numeric_on_the_preset(paper_trim):
    an = linearize(paper_trim)
    nu = linearize(paper_trim, method="numeric")
    # central differences with h = eps^(1/3) * scale: error ~ eps^(2/3) ~ 4e-11 of each row's scale
    assert _rel_rowwise(an.A, nu.A) < 1e-8
    assert _rel_rowwise(an.B, nu.B) < 1e-8


@settings(max_examples=15, deadline=None)
@given(speed=st.floats(60, 200), sigma=st.floats(0.015, 0.05), mass=st.floats(3, 40),
       cg=st.floats(0.9, 1.15))
def test_analytic_equals_numeric_over_vehicles(paper, speed, sigma, mass, cg):
    v, _ = paper
    v = dataclasses.replace(v, mass=MassProperties(mass, 0.09 * mass, cg))
    op = OperatingPoint(speed, sigma)
    try:
        model = PitchModel(v, op)
        tp = trim(model)
    except ValueError:
        return  # no valid model/trim at this sample (fins dry, or cavity too short): nothing to compare
    an, nu = linearize(tp), linearize(tp, method="numeric")
    assert _rel_rowwise(an.A, nu.A) < 1e-7  # same reason as above, looser for extreme trims
    assert _rel_rowwise(an.B, nu.B) < 1e-7


def test_structure_of_eq32(paper_trim):
    lm = linearize(paper_trim, states=PAPER_STATES)
    m = paper_trim.model
    v = m.vehicle
    u0 = m.op.speed
    A, B = lm.A, lm.B
    # A12 = f_q/m + u0 and the kinematic identity dM/dw = df/dq (both forces depend on w - q x_i)
    assert A[1, 0] * v.mass.pitch_inertia == pytest.approx((A[0, 1] - u0) * v.mass.mass, rel=1e-10)
    # B: each moment is its force times -x_i
    assert B[1, 0] * v.mass.pitch_inertia == pytest.approx(-m.x_c * B[0, 0] * v.mass.mass, rel=1e-12)
    assert B[1, 1] * v.mass.pitch_inertia == pytest.approx(-m.x_f * B[0, 1] * v.mass.mass, rel=1e-12)
    assert lm.state_names == ("w", "q") and lm.input_names == ("delta_c", "delta_f")


def test_small_angle_values_by_hand(paper_trim):
    # at small trim deflections the cavitator gives dF/d(delta_c) ~ -qSC and dF/dalpha ~ -2 qSC
    m = paper_trim.model
    v = m.vehicle
    qsc = 0.5 * 1000 * 124.0**2 * v.cavitator.area * m.coefficient
    lm = linearize(paper_trim, states=PAPER_STATES)
    assert lm.B[0, 0] * v.mass.mass == pytest.approx(-qsc, rel=1e-5)  # cos(2 delta_c0) ~ 1 - 2e-6
    qsf = 0.5 * 1000 * 124.0**2 * m.fin_reference_area * m.coefficient
    assert lm.B[0, 1] * v.mass.mass == pytest.approx(-qsf, rel=5e-4)  # cos terms of delta_f0 = 0.8 deg


def test_reduced_and_errors(paper_trim):
    lm = linearize(paper_trim)
    with pytest.raises(ValueError, match="unknown state"):
        lm.reduced(("w", "r"))
    with pytest.raises(ValueError, match="method"):
        linearize(paper_trim, method="spline")


def test_to_control_interop(paper_trim):
    control = pytest.importorskip("control")  # optional extra: supercav[control]
    lm = linearize(paper_trim, states=PAPER_STATES)
    ss = lm.to_control()
    assert isinstance(ss, control.StateSpace)
    assert np.allclose(ss.A, lm.A) and np.allclose(ss.B, lm.B)

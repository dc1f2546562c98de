"""Details of the exact step metrics and the linear responses that no other fast test pins down, each
against an independent reference (a closed form, the documented rule or :func:`step_info` on the
closed-form samples):

- :func:`exact_step_info` on a single-precision ``A``: its values read as doubles, so the metrics are the
  closed form of the second-order system they hold (peak time ``pi / omega_d``, overshoot
  ``exp(-pi zeta / sqrt(1 - zeta^2))``), not those of an eigen-decomposition in single precision;
- a nearly defective closed loop sampled on a ``samples`` that is not a power of two plus one: its
  metrics are those of :func:`step_info` on exactly those samples, and the note names their number;
- an overdamped response rises monotonically from rest, so its undershoot is exactly 0 (MATLAB's
  ``-100 min(y / y_final)`` with ``min y = y(0) = 0``), not the rounding of a stationary point sought
  next to ``t = 0``;
- :func:`first_crossing` refined to rounding at crossing times of 1 ms to 0.1 s (the closed form
  ``-log(1 - L)`` of ``x = 1 - e^{-t}``).
"""

from __future__ import annotations

import math

from pathlib import Path

import numpy as np
import pytest

from supercav.simulate.linear import first_crossing
from supercav.simulate.metrics import exact_step_info, step_info


def test_exact_step_info_reads_a_single_precision_matrix_as_doubles():
    # omega_n = 2 rad/s, 2 zeta omega_n = 1.2: -1.2 is not a float32, so the matrix holds
    # 2 zeta omega_n = 1.2000000476837158 (float32(1.2) read as a double)
    A32 = np.array([[0.0, 1.0], [-4.0, -1.2]], dtype=np.float32)
    m = exact_step_info(A32, [0.0, 4.0], [1.0, 0.0])   # y / u = 4 / (s^2 + 1.2 s + 4): unit DC gain
    zeta = -float(A32[1, 1]) / 4.0
    wd = 2.0 * math.sqrt(1.0 - zeta * zeta)
    # second order without zeros: peak at pi / omega_d, overshoot exp(-pi zeta / sqrt(1 - zeta^2));
    # exact to rounding (Newton on the closed form); an eigen-decomposition in single precision is off
    # by about 1e-9 relative
    assert m.steady_state == pytest.approx(1.0, rel=1e-14)
    assert m.peak_time == pytest.approx(math.pi / wd, rel=1e-12)
    assert m.overshoot == pytest.approx(100.0 * math.exp(-math.pi * zeta / math.sqrt(1.0 - zeta * zeta)),
                                        rel=1e-12)


def test_nearly_defective_metrics_are_those_of_the_requested_samples():
    # a Jordan block (defective): x2 = 1 - e^{-t}, x1 = 1 - e^{-t} - t e^{-t} for b = (0, 1), y = x1;
    # the window is 10 / min|Re lambda| = 10 s
    J = np.array([[-1.0, 1.0], [0.0, -1.0]])
    m = exact_step_info(J, [0.0, 1.0], [1.0, 0.0], samples=100)
    # interpolated on the 100 samples asked for (no oscillation needs more: the grid is left as given)
    assert m.note == "nearly defective closed loop: metrics interpolated on 100 samples"
    t = np.linspace(0.0, 10.0, 100)
    ref = step_info(t, 1.0 - np.exp(-t) - t * np.exp(-t), 1.0)
    # the same samples (the matrix exponential against the closed form: rounding only)
    for name in ("rise_time", "settling_time", "settling_min", "peak"):
        assert getattr(m, name) == pytest.approx(getattr(ref, name), rel=1e-12), name


@pytest.mark.parametrize("p1, p2, b, c", [(2.0, 4.0, [0.0, 3.0], [1.0, 0.0]),
                                          (2.0, 1.5, [0.0, 1.0], [3.0, 0.0]),
                                          (7.0, 10.0, [0.0, 70.0], [1.0, 0.0])])
def test_an_overdamped_step_has_no_undershoot(p1, p2, b, c):
    # poles -p1, -p2, no zero: y = y_f (1 - (p2 e^{-p1 t} - p1 e^{-p2 t}) / (p2 - p1)) rises monotonically
    # from y(0) = 0 (y' = y_f p1 p2 (e^{-p1 t} - e^{-p2 t}) / (p2 - p1) > 0), so min y / y_f = 0
    A = np.array([[0.0, 1.0], [-p1 * p2, -(p1 + p2)]])
    m = exact_step_info(A, b, c)
    assert m.undershoot == 0.0 and m.overshoot == 0.0


@pytest.mark.parametrize("level", [1e-3, 1e-2, 0.1])
def test_first_crossing_is_refined_to_rounding(level):
    # x' = -x + 1 from 0: x = 1 - e^{-t} = level at t = -log(1 - level); Brent on the exact response to
    # 1e-15 s absolute and 1e-14 relative: a few ulps (the default xtol 2e-12 s leaves 7e-12 relative at 1 ms)
    t = first_crossing([[-1.0]], [[1.0]], [1.0], 0, level, 10.0)
    assert t == pytest.approx(-math.log1p(-level), rel=1e-13, abs=0.0)


@pytest.mark.parametrize("t_end", [-3.0, 0.0, np.inf, np.nan])
def test_exact_step_info_refuses_a_window_that_is_not_finite_and_positive(t_end):
    # a negative window gave a rise time of -0.41 s and an infinite one a NaN peak
    with pytest.raises(ValueError) as err:
        exact_step_info(np.array([[-1.0]]), [1.0], [1.0], t_end=t_end)
    assert str(err.value) == f"t_end must be finite and > 0 [s] (the window of the step), got {t_end!r}"


def test_linearize_about_refuses_a_complex_state_instead_of_cutting_it():
    from supercav.eom import PitchModel
    from supercav.linearization import linearize_about
    from supercav.vehicle import preset

    m = PitchModel(*preset("paper"))
    with pytest.raises(ValueError) as err:
        linearize_about(m, m.pack() + 1e-3j, [0.0, 0.0])
    assert str(err.value) == "state x must be real, got complex values"


def test_exact_step_info_brackets_the_extrema_of_fast_real_modes():
    """A fast real mode acts between the first two uniform samples: the extrema it makes are found (they were
    missed, a 3.17 % undershoot reported as 0), checked against scipy's step response sampled at 1 us."""
    import scipy.signal as ss

    from supercav.simulate.metrics import exact_step_info

    # G(s) = 5 (20 - s) / ((s + 1)(s + 100)): a zero at +20, poles -1 and -100 (companion form)
    A = np.array([[0.0, 1.0], [-100.0, -101.0]])
    b = np.array([0.0, 1.0])
    c = np.array([100.0, -5.0])
    m = exact_step_info(A, b, c)
    t = np.linspace(0.0, 0.2, 200001)
    _, y = ss.step((A, b[:, None], c[None, :], 0.0), T=t)
    assert m.steady_state == pytest.approx(1.0, rel=1e-12)
    assert m.undershoot == pytest.approx(-100.0 * y.min(), rel=1e-6)   # 3.1676 %: dense sampling to 1e-6
    # the depth-holding LQR loop of the dk2003 Monte Carlo example (poles from -860 to -4 rad/s): the peak of
    # q after a delta_c step at 4.7 ms, 1/300 of the window (it was found 7 % low, at a later local maximum)
    from supercav.io.config import load_config
    from supercav.jobs.analyze import run_analysis

    an = run_analysis(load_config(Path(__file__).resolve().parents[1] / "examples" / "dk2003_montecarlo.toml"))
    Acl, B = an.steps.A_cl, an.closed_loop.B
    iq = an.closed_loop.state_names.index("q")
    m3 = exact_step_info(Acl, B[:, 0], np.eye(4)[iq])
    t3 = np.linspace(0.0, 0.05, 500001)
    _, y3 = ss.step((Acl, B[:, :1], np.eye(4)[iq][None, :], 0.0), T=t3)
    k = int(np.argmax(np.abs(y3)))
    assert 0.004 < t3[k] < 0.006 and m3.peak == pytest.approx(abs(y3[k]), rel=1e-8)
    assert m3.peak_time == pytest.approx(t3[k], abs=2e-7)

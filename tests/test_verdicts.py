"""Verdicts that mean something (issue 10, item 4): overshoot percentages only where they measure
damping, the ramp check's stability tolerance and the pole that decides it, the schedule honouring the
configuration's design."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from supercav.io.config import load_config, loads_config
from supercav.jobs.analyze import run_analysis
from supercav.simulate import metrics
from supercav.simulate.metrics import exact_step_info, step_info

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"


def _second_order_with_zero(z, wn=2.0, zeta=0.5):
    """States (x, x') of x'' + 2 zeta wn x' + wn^2 x = wn^2 u; output y = x + x'/z: G = wn^2 (1 + s/z) / (...)."""
    A = np.array([[0.0, 1.0], [-wn**2, -2 * zeta * wn]])
    return A, np.array([0.0, wn**2]), np.array([1.0, 1.0 / z])


def _closed_form(z, wn=2.0, zeta=0.5):
    """y(t) and y'(t) of :func:`_second_order_with_zero` from rest, by hand: x = 1 - e^{-zeta wn t}(cos wd t
    + zeta/sqrt(1-zeta^2) sin wd t), x' = wn/sqrt(1-zeta^2) e^{-zeta wn t} sin wd t, x'' from the ODE."""
    s = math.sqrt(1 - zeta**2)
    wd = wn * s

    def x(t):
        return 1 - np.exp(-zeta * wn * t) * (np.cos(wd * t) + zeta / s * np.sin(wd * t))

    def xd(t):
        return wn / s * np.exp(-zeta * wn * t) * np.sin(wd * t)

    return (lambda t: x(t) + xd(t) / z,
            lambda t: xd(t) + (wn**2 * (1 - x(t)) - 2 * zeta * wn * xd(t)) / z)


def _true_extrema(z, zeta=0.5, t_end=20.0):
    """(max y, min y) of the closed form: a dense grid, each extremum refined by brentq on y' = 0."""
    from scipy.optimize import brentq
    y, yd = _closed_form(z, zeta=zeta)
    t = np.linspace(0.0, t_end, 200001)
    v = y(t)
    out = []
    for k in (int(np.argmax(v)), int(np.argmin(v))):
        out.append(float(y(brentq(yd, t[k - 1], t[k + 1], xtol=1e-15))))
    return out


# -- overshoot ------------------------------------------------------------------------------------

def test_overshoot_of_a_plain_second_order_is_kept():
    A, b, c = _second_order_with_zero(1e12)  # the zero far away: the textbook response
    m = exact_step_info(A, b, c)
    assert m.overshoot == pytest.approx(100 * math.exp(-0.5 * math.pi / math.sqrt(0.75)), rel=1e-9)  # rounding
    assert m.note == ""


def test_overshoot_beyond_the_limit_is_undefined_with_the_peak():
    # a zero at 0.05 wn: y overshoots its final value 1 many times over (the transient ~ wn/z)
    A, b, c = _second_order_with_zero(0.1)
    m = exact_step_info(A, b, c)
    t = np.linspace(0, 20, 200001)
    from scipy.signal import lti, step
    _, y = step(lti(A, b[:, None], c[None, :], np.zeros((1, 1))), T=t)
    assert (np.max(y) - 1) * 100 > metrics.PERCENT_LIMIT  # MATLAB's stepinfo would print this percentage
    ymax, ymin = _true_extrema(0.1)
    assert m.overshoot is None and 100 * (ymax - 1) > metrics.PERCENT_LIMIT  # undefined because truly beyond
    # the undershoot (69 %) is kept: the true -100 min y of the closed form (brentq to 1e-15 s: rounding only)
    assert m.undershoot == pytest.approx(-100 * ymin, rel=1e-9)
    assert m.peak == pytest.approx(np.max(np.abs(y)), rel=1e-6)  # the peak is reported (sampled truth: 1e-6)
    assert "overshoot undefined" in m.note and f"{m.peak:.4g}" in m.note
    # the sampled metrics follow the same rule
    s = step_info(t, y, 1.0)
    assert s.overshoot is None and "overshoot undefined" in s.note


def test_undershoot_and_overshoot_judged_apart():
    # a right-half-plane zero: the response first goes the wrong way by more than its final value
    A, b, c = _second_order_with_zero(-0.4, zeta=0.7)
    m = exact_step_info(A, b, c)
    ymax, ymin = _true_extrema(-0.4, zeta=0.7)
    assert m.undershoot is None and "undershoot undefined" in m.note and -100 * ymin > metrics.PERCENT_LIMIT
    # the overshoot (13.7 %, after the wrong-way dip) is the true 100 (max y - 1) of the closed form
    # (dense grid refined by brentq on y' = 0 to 1e-15 s: both exact to rounding)
    assert m.overshoot == pytest.approx(100 * (ymax - 1), rel=1e-9)


#: The damped pair that analyze once placed on (w, q) of every vehicle: 2 max|open-loop eigenvalue| and damping 0.7
#: (dk2003: eigenvalues -31.1974 and 15.5458 rad/s), now asked for in the configuration.
DK_PAIR = ('[design]\nfeedback_states = ["w", "q"]\nnatural_frequency = 62.3948\ndamping = 0.7\n\n[simulation]\n'
           'controller = "place"')


@pytest.mark.parametrize("name", ["paper", "dk2003", "paper_montecarlo", "dk2003_montecarlo", "dk2003-pair"])
def test_analyze_prints_no_huge_overshoot(name):
    if name == "dk2003-pair":
        text = (EXAMPLES / "dk2003.toml").read_text()
        text = text.replace(text[text.index("[design]"):text.index('controller = "gain"') + len('controller = "gain"')],
                            DK_PAIR)
        an = run_analysis(loads_config(text))
    else:
        an = run_analysis(load_config(EXAMPLES / f"{name}.toml"))
    if name == "dk2003":   # its configured gain leaves a growing pair: no steps, with the reason
        assert an.steps is None and "not asymptotically stable" in an.steps_note
        return
    for key, m in an.steps.metrics.items():
        r = an.steps.responses[key[1]]
        y = r.x[:, r.state_names.index(key[0])]
        assert m.overshoot is None or m.overshoot <= metrics.PERCENT_LIMIT, key
        if m.overshoot is None:
            # undefined with the peak to read; or a steady state that is zero (q of a loop that holds depth)
            assert "read the peak" in m.note or m.note.startswith("zero steady state"), key
            assert m.peak >= np.max(np.abs(y)) * (1 - 1e-3), key
    if name == "paper":  # the 967.7 % of issue 10 (DC gain -0.0038), now undefined with the peak
        q = an.steps.metrics[("q", "delta_f")]
        assert q.overshoot is None and abs(q.steady_state) < 0.01 and q.peak > 10 * abs(q.steady_state)
        assert an.steps.metrics[("q", "delta_c")].overshoot == pytest.approx(24.13, abs=0.01)  # regression
    elif name == "dk2003-pair":  # dk2003 w / delta_c: 292 % before
        assert an.steps.metrics[("w", "delta_c")].overshoot is None

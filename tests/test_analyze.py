"""``supercav analyze`` says where its poles come from and that it does not analyse a configured controller
other than its placement."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from supercav.io.config import load_config
from supercav.io.report import analysis_markdown, analysis_results
from supercav.jobs.analyze import run_analysis

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def test_given_poles_are_said_to_be_given():
    an = run_analysis(load_config(EXAMPLES / "paper.toml"))
    assert an.poles_source == "given in [design] poles" and an.configured_controller is None
    assert "(given in [design] poles)" in analysis_markdown(an)
    assert "Note:" not in analysis_markdown(an)


def test_the_default_pair_states_its_rule_and_a_configured_gain_is_named():
    an = run_analysis(load_config(EXAMPLES / "dk2003.toml"))
    big = float(np.max(np.abs(an.open_loop.eigenvalues)))
    # DesignSpec.resolve_poles: natural frequency 2 max|eig|, damping 0.7 -> -0.7 wn +- j wn sqrt(1 - 0.49)
    wn = 2.0 * big
    assert np.allclose(np.sort_complex(an.placement.requested),
                       np.sort_complex([-0.7 * wn + 1j * wn * np.sqrt(0.51), -0.7 * wn - 1j * wn * np.sqrt(0.51)]),
                       rtol=1e-12)
    assert an.poles_source == (f"the damped pair of natural frequency {wn:.6g} rad/s (the default rule: twice the "
                               f"largest open-loop eigenvalue magnitude, {big:.6g} rad/s) and damping 0.7 ([design] "
                               "damping, default 0.7)")
    assert an.configured_controller.startswith("the configuration's controller (gain: the gain given in [design] "
                                               "on z, theta, w, q) is not what analyze analyses")
    d = analysis_results(an)["design"]
    assert d["poles_source"] == an.poles_source and d["configured_controller"] == an.configured_controller
    assert f"Note: {an.configured_controller}." in analysis_markdown(an)


def test_a_natural_frequency_given_is_said_to_be_given(tmp_path):
    text = (EXAMPLES / "paper.toml").read_text().replace(
        "poles = [[-6136.991, 6939.319], [-6136.991, -6939.319]]", "natural_frequency = 500.0\ndamping = 0.9")
    (tmp_path / "p.toml").write_text(text)
    an = run_analysis(load_config(tmp_path / "p.toml"))
    assert an.poles_source == ("the damped pair of natural frequency 500 rad/s ([design] natural_frequency) and "
                               "damping 0.9 ([design] damping, default 0.7)")
    assert np.allclose(np.abs(an.placement.requested), 500.0, rtol=1e-12)
    assert np.allclose(-np.real(an.placement.requested) / 500.0, 0.9, rtol=1e-12)

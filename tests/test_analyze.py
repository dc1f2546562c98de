"""``supercav analyze`` analyses the controller the configuration asks for, as every other command, and says where
its poles, gain or weights come from."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import scipy.linalg

from helpers import run
from supercav.io.config import load_config, loads_config
from supercav.io.report import analysis_markdown, analysis_results
from supercav.jobs.analyze import run_analysis
from supercav.jobs.simulate import run_simulation

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def test_given_poles_are_said_to_be_given():
    an = run_analysis(load_config(EXAMPLES / "paper.toml"))
    assert an.controller.name == "place" and an.controller.feedback_states == ("w", "q")
    assert an.source == ("robust pole placement on w, q (the default feedback states) of the poles given in "
                         "[design] poles")
    assert f"The configured controller (place): {an.source}." in analysis_markdown(an)
    assert np.allclose(np.sort_complex(an.steps.poles), np.sort_complex(an.placement.requested), rtol=1e-9)


def test_a_configured_gain_is_the_one_analysed_and_an_unstable_loop_has_no_steps(tmp_path):
    """dk2003.toml gives a gain over (z, theta, w, q): analyze analyses that gain (it used to place default poles
    on (w, q) instead); its linear closed loop has a growing pair (the tail-slap cycle is its nonlinear limit), so
    there are no step metrics and no Fig. 2, with the reason."""
    cfg = load_config(EXAMPLES / "dk2003.toml")
    an = run_analysis(cfg)
    K = np.array([[-0.1, 1.0, 0.0, 0.2], [0.0, 0.0, 0.0, 0.0]])   # examples/dk2003.toml [design] gain
    assert an.controller.name == "gain" and np.array_equal(an.controller.feedback_gain, K)
    assert an.source == "the gain given in [design] gain on z, theta, w, q ([design] feedback_states)"
    # the closed loop recomputed from the full linearization: the same poles, one pair in the right half-plane
    full = an.full
    idx = [full.state_names.index(s) for s in ("z", "theta", "w", "q")]
    poles = np.linalg.eigvals(full.A[np.ix_(idx, idx)] - full.B[idx] @ K)
    d = analysis_results(an)["design"]
    assert np.allclose(np.sort_complex(np.array([complex(*p) if isinstance(p, list) else p
                                                 for p in d["closed_loop_poles"]])), np.sort_complex(poles))
    assert np.sum(poles.real > 0) == 2
    assert an.steps is None and an.steps_note.startswith("the closed loop on z, theta, w, q is not asymptotically "
                                                         "stable (pole 0.44")
    # simulate uses the same gain
    job = run_simulation(cfg.vehicle, cfg.op, cfg.design, cfg.simulation)
    assert np.array_equal(job.controller.K, an.controller.K)
    out = tmp_path / "an"
    code, printed, _ = run(["analyze", str(EXAMPLES / "dk2003.toml"), "--out", str(out)])
    assert code == 0 and printed.startswith("controller: gain, the gain given in [design] gain")
    assert not (out / "fig2_closed_loop.png").exists() and (out / "fig1_open_loop.png").exists()
    report = (out / "report.md").read_text()
    assert "No steps: the closed loop on z, theta, w, q is not asymptotically stable" in report
    assert "fig2_closed_loop.png" not in report


def test_an_lqr_controller_is_analysed_with_its_weights():
    cfg = load_config(EXAMPLES / "paper_montecarlo.toml")   # [simulation] controller = "lqr"
    an = run_analysis(cfg)
    assert an.controller.name == "lqr" and an.source == ("LQR on w, q (the default feedback states) with Bryson's "
                                                         "rule weights (the default)")
    # the LQR gain against scipy's Riccati solution on the 2-state model with Bryson's weights
    sub = an.closed_loop
    from supercav.control.core import bryson_weights
    Q, R = bryson_weights(("w", "q"), 2)
    P = scipy.linalg.solve_continuous_are(sub.A, sub.B, Q, R)
    assert np.allclose(an.controller.feedback_gain, np.linalg.solve(R, sub.B.T @ P), rtol=1e-8, atol=1e-12)
    assert an.steps is not None and np.all(an.steps.poles.real < 0)


def test_a_natural_frequency_given_is_said_to_be_given_and_used_by_every_command():
    text = (EXAMPLES / "paper.toml").read_text().replace(
        "poles = [[-6136.991, 6939.319], [-6136.991, -6939.319]]", "natural_frequency = 500.0\ndamping = 0.9")
    cfg = loads_config(text)
    an = run_analysis(cfg)
    assert an.source == ("robust pole placement on w, q (the default feedback states) of the damped pair of natural "
                         "frequency 500 rad/s ([design] natural_frequency) and damping 0.9 ([design] damping, default "
                         "0.7)")
    assert np.allclose(np.abs(an.placement.requested), 500.0, rtol=1e-12)
    assert np.allclose(-np.real(an.placement.requested) / 500.0, 0.9, rtol=1e-12)
    # simulate places the same pair (it placed the default LQR poles, ignoring natural_frequency)
    job = run_simulation(cfg.vehicle, cfg.op, cfg.design, cfg.simulation)
    sub = job.linear.reduced(("w", "q"))
    got = np.linalg.eigvals(sub.A - sub.B @ job.controller.feedback_gain)
    assert np.allclose(np.sort_complex(got), np.sort_complex(an.placement.requested), rtol=1e-8)


def test_place_without_poles_takes_the_default_lqr_poles_in_every_command():
    text = (EXAMPLES / "paper.toml").read_text().replace(
        "poles = [[-6136.991, 6939.319], [-6136.991, -6939.319]]", "").replace(
        "[simulation]", '[simulation]\ncontroller = "place"')
    an = run_analysis(loads_config(text))
    assert an.source.endswith("of the poles of the default LQR design (Bryson's rule weights): no [design] poles or "
                              "natural_frequency")
    lqr = run_analysis(loads_config(text.replace('controller = "place"', 'controller = "lqr"')))
    assert np.allclose(np.sort_complex(an.placement.requested), np.sort_complex(lqr.steps.poles), rtol=1e-9)

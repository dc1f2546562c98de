"""Monte Carlo outputs a reader acts on: the invalid reasons as text with numbers (never ``#``), and the
figures (P(stable | valid) with the invalid fraction apart, the named influence metric with its band over
every uncertain parameter and validity, the nonlinear runs' own figures)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import pytest

#: End-to-end through the command line, subprocesses or the shipped examples: the fast set is -m 'not slow'.
pytestmark = pytest.mark.slow

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"


def _run_cli(argv):
    from supercav.io.cli_montecarlo import add_montecarlo_parser

    parser = argparse.ArgumentParser(prog="supercav")
    add_montecarlo_parser(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(argv)
    return args.func(args)


# -- invalid reasons: grouped by kind, written with their numbers -------------------------------------

def test_reason_groups_write_ranges_not_placeholders():
    from supercav.montecarlo.summary import ReasonGroups

    g = ReasonGroups()
    g.update(["the cavity radius at the fins (0.0493 m at sigma = 0.0352) is smaller than the body radius (0.0508 m)",
              "the cavity radius at the fins (0.0471 m at sigma = 0.0381) is smaller than the body radius (0.0508 m)",
              "offset -2.5 rad", "offset -0.5 rad"])
    counts = g.counts()
    assert counts == {"the cavity radius at the fins (0.0471-0.0493 m at sigma = 0.0352-0.0381) is smaller than the "
                      "body radius (0.0508 m)": 2, "offset -2.5 to -0.5 rad": 2}
    assert [d["count"] for d in g.groups()] == [2, 2] and "0.0493 m" in g.groups()[0]["example"]


def test_cli_prints_reasons_with_numbers(tmp_path, capsys):
    out = tmp_path / "mc"
    assert _run_cli(["montecarlo", str(EXAMPLES / "dk2003_montecarlo.toml"), "--n", "300", "--seed", "2011",
                     "--out", str(out), "--no-figures"]) == 0
    printed = capsys.readouterr().out
    s = json.loads((out / "summary.json").read_text())
    assert s["invalid"]["count"] > 0  # sigma up to 0.04: the example has invalid samples
    assert "invalid x" in printed and "#" not in printed
    assert "#" not in json.dumps(s["invalid"])
    assert sum(s["invalid"]["by_reason"].values()) == s["invalid"]["count"]


# -- figures ----------------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """The dk2003 example, linear and --nonlinear, same seed (invalid samples from sigma; planing, saturation)."""
    base = tmp_path_factory.mktemp("mc")
    for name, extra in (("lin", []), ("nl", ["--nonlinear"])):
        assert _run_cli(["montecarlo", str(EXAMPLES / "dk2003_montecarlo.toml"), "--n", "400", "--seed", "2011",
                         "--out", str(base / name), *extra]) == 0
    return base


def _captured(monkeypatch, fn, *args):
    """The figure ``fn`` draws (save_figure intercepted before it closes it)."""
    from supercav.io import plotting_montecarlo as pm

    got = {}
    monkeypatch.setattr(pm, "save_figure", lambda fig, path: got.setdefault("fig", fig) and Path(path))
    fn(*args)
    return got["fig"]


def _problem_and_columns(nonlinear):
    from supercav.io.loading import load_problem
    from supercav.montecarlo.runner import run_montecarlo

    _, prob = load_problem(EXAMPLES / "dk2003_montecarlo.toml", nonlinear=nonlinear)
    res = run_montecarlo(prob, 400, 2011, progress=None)
    return prob, res.columns


def test_nonlinear_runs_have_their_own_figures(runs):
    lin = {p.name: p.read_bytes() for p in (runs / "lin").glob("*.png")}
    nl = {p.name: p.read_bytes() for p in (runs / "nl").glob("*.png")}
    assert {"mc_nonlinear.png", "mc_nonlinear_parameters.png"} <= set(nl) - set(lin)
    for name, data in lin.items():  # no figure of the nonlinear run is the linear run's
        assert nl[name] != data, name
    assert len(set(nl.values())) == len(nl)  # nor another figure of its own run


def test_stability_figure_is_given_valid_and_shows_the_invalid_fraction(monkeypatch):
    from supercav.io.plotting_montecarlo import plot_stability_vs_parameters

    prob, cols = _problem_and_columns(False)
    valid, stable = np.asarray(cols["valid"], bool), np.asarray(cols["stable"], bool)
    assert (~valid).any() and stable[valid].all()  # the case of issue 10: P(stable | valid) = 1
    fig = _captured(monkeypatch, plot_stability_vs_parameters, cols, prob, "x.png")
    labels = [ax.get_xlabel() for ax in fig.axes]
    assert any("operating_point.sigma" in s for s in labels)  # sigma drives the invalid samples: shown
    for ax in fig.axes:
        lines = {ln.get_label(): ln for ln in ax.get_lines()}
        assert np.all(np.asarray(lines["P(stable | valid)"].get_ydata()) == 1.0)  # never dips for invalid ones
        inv = np.asarray(lines["fraction invalid"].get_ydata())
        assert np.all((inv >= 0) & (inv <= 1))
    sig = next(ax for ax in fig.axes if "operating_point.sigma" in ax.get_xlabel())
    assert max({ln.get_label(): ln for ln in sig.get_lines()}["fraction invalid"].get_ydata()) > 0.2
    legend = [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
    assert any("Wilson 95 % interval" in t for t in legend)  # the band is named


def test_influence_names_its_metric_covers_every_parameter_and_validity(monkeypatch):
    from supercav.io.plotting_montecarlo import plot_influence
    from supercav.montecarlo.summary import influence_all

    prob, cols = _problem_and_columns(False)
    fig = _captured(monkeypatch, plot_influence, cols, prob, "x.png")
    assert "Spearman" in fig._suptitle.get_text() and "95 %" in fig._suptitle.get_text()
    ticks = {t.get_text() for t in fig.axes[0].get_yticklabels()}
    assert ticks == set(prob.uncertainty.paths)  # every uncertain parameter, sigma included
    assert any("validity" in ax.get_title() for ax in fig.axes)
    inf = influence_all(cols, prob.uncertainty.paths)
    ranking = inf["valid"]["ranking"]
    assert ranking[0]["parameter"] == "operating_point.sigma" and ranking[0]["spearman"] < 0  # higher sigma: invalid
    for d in ranking + inf["abscissa"]["ranking"]:
        if d["spearman"] is not None:
            assert d["ci95"][0] <= d["spearman"] <= d["ci95"][1]
    assert "Fisher z" in inf["valid"]["metric"]


def test_parameter_axes_have_few_ticks_and_the_pole_cloud_no_empty_half_plane(monkeypatch):
    # the sigma axis of mc_stability had 7 ticks of 6 characters in 3.4 inches (0.02250.02500.0275...)
    from supercav.io.plotting_montecarlo import plot_histograms, plot_pole_cloud, plot_stability_vs_parameters

    prob, cols = _problem_and_columns(False)
    for fn, args in ((plot_stability_vs_parameters, (cols, prob, "x.png")), (plot_histograms, (cols, "x.png"))):
        fig = _captured(monkeypatch, fn, *args)
        for ax in fig.axes:
            lo, hi = ax.get_xlim()
            shown = [t for t in ax.get_xticks() if lo <= t <= hi]
            assert 2 <= len(shown) <= 6, (fn.__name__, ax.get_xlabel(), shown)
    fig = _captured(monkeypatch, plot_pole_cloud, cols, prob, "x.png")
    ax = fig.axes[0]
    re = np.concatenate([np.asarray(cols[f"pole{k}_re"])[np.asarray(cols["valid"], bool)]
                         for k in range(len(prob.analysis_states))])
    assert np.all(re < 0)  # every valid sample stable: the right half-plane holds no pole
    # the axis ends at the linear threshold right of 0: the imaginary axis and a margin, no empty half-plane
    assert ax.get_xscale() == "symlog" and ax.get_xlim()[1] == ax.xaxis.get_transform().linthresh


def test_influence_says_why_a_correlation_is_undefined(monkeypatch):
    from supercav.io.plotting_montecarlo import plot_influence

    prob, cols = _problem_and_columns(False)
    cols = dict(cols)
    cols["valid"] = np.ones_like(np.asarray(cols["valid"]), dtype=bool)  # every sample valid: validity constant
    fig = _captured(monkeypatch, plot_influence, cols, prob, "x.png")
    panel = next(ax for ax in fig.axes if "validity" in ax.get_title())
    assert [t.get_text() for t in panel.texts] == [f"undefined:\nevery sample is valid\n({len(cols['valid'])} of "
                                                   f"{len(cols['valid'])})"]

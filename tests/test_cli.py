"""Command line: reproduce, analyze, identify; exit code 2 on bad input."""

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from supercav.io.cli import main
from supercav.io.config import load_config
from reference import cao2011

#: End-to-end through the command line, subprocesses or the shipped examples: the fast set is -m 'not slow'.
pytestmark = pytest.mark.slow

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "paper.toml"


@pytest.fixture(scope="module")
def reproduced(tmp_path_factory):
    out = tmp_path_factory.mktemp("repro")
    assert main(["reproduce", "--out", str(out)]) == 0
    return out


def test_reproduce_writes_everything(reproduced):
    for name in ("report.md", "results.json", "fig1_open_loop.png", "fig2_closed_loop.png"):
        assert (reproduced / name).stat().st_size > 0
    assert (reproduced / "fig1_open_loop.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_results_json_keys(reproduced):
    d = json.loads((reproduced / "results.json").read_text())
    required = {
        "paper": {"A", "B", "K"},
        "model": {"A", "B", "A_numeric", "B_numeric"},
        "identified": {"mass_kg", "pitch_inertia_kg_m2", "x_cavitator_m", "x_fin_m", "fin_immersed_area_m2"},
        "agreement": {"A_digits", "B_digits", "sign_mismatch", "entries", "outlier", "full_digits",
                      "linearization_point"},
        "open_loop": {"eigenvalues", "controllable", "t_reach_1e30_s"},
        "design": {"poles", "K", "K_alternatives", "cond_X"},
        "step": {"dc_gain", "rise_time_s", "overshoot_pct", "settling_time_s"},
    }
    for sec, keys in required.items():
        assert keys <= set(d[sec]), (sec, keys - set(d[sec]))
    assert set(d["open_loop"]["t_reach_1e30_s"]) == {"w", "q"}
    assert d["agreement"]["sign_mismatch"] == ["B11"]
    ag = d["agreement"]
    assert [e["name"] for e in ag["entries"]] == ["A11", "A12", "A21", "A22", "B11", "B12", "B21", "B22"]
    assert all({"digits", "printed_digits", "half_units", "fitted"} <= set(e) for e in ag["entries"])
    assert ag["full_digits"] == sum(e["digits"] == e["printed_digits"] for e in ag["entries"])
    assert ag["outlier"]["entry"] == "A22" and ag["linearization_point"] == "zero"
    # the written numbers recomputed from the written matrices: poles eig(A - B K) and DC gain -(A - B K)^-1 B
    # on the printed (33)-(34) the design is made on, open-loop eigenvalues eig(A)
    A, B, K = (np.array(m, dtype=float) for m in (d["paper"]["A"], d["paper"]["B"], d["design"]["K"]))
    poles = np.sort_complex(np.array([complex(re, im) for re, im in d["design"]["poles"]]))
    # |poles| ~ 9e3 rad/s, ||B K|| ~ 2e5: eig to ~1e-12 relative; 1e-9 is rounding with room
    assert np.allclose(poles, np.sort_complex(np.linalg.eigvals(A - B @ K)), rtol=1e-9, atol=0)
    assert np.allclose(d["step"]["dc_gain"], -np.linalg.solve(A - B @ K, B), rtol=1e-9, atol=0)  # same
    assert np.allclose(np.sort(d["open_loop"]["eigenvalues"]), np.sort(np.linalg.eigvals(A).real),
                       rtol=1e-12, atol=0)  # real pair of a 2x2: rounding
    assert d["identified"]["x_cavitator_m"] > 0 > d["identified"]["x_fin_m"]  # from the CG, positive forward
    # (37) reproduced to its printed 4 decimals
    K = d["design"]["K"]
    assert [[round(v, 4) for v in row] for row in K] == d["paper"]["K"]
    assert "NaN" not in (reproduced / "results.json").read_text()
    hw = d["hardware"]
    assert hw["zoh_control_rate_hz"] > hw["settings"]["control_rate_hz"]  # the finding of section 8
    # the printed plant's limits are close to the identified plant's (B11 of the other sign): 6.89 and 19.0 kHz
    pp = hw["printed_plant_control_rate_hz"]
    assert pp["zoh"] == pytest.approx(hw["zoh_control_rate_hz"], rel=0.05)
    assert pp["zoh_one_sample_delay"] == pytest.approx(hw["zoh_one_sample_delay_control_rate_hz"], rel=0.05)
    assert hw["zoh_one_sample_delay_control_rate_hz"] > hw["delay_margin_rate_hz"] > hw["zoh_control_rate_hz"]
    assert hw["cases"]["ideal, continuous"]["verdict"] == "settled"


def test_report_states_what_was_not_reproduced(reproduced):
    text = (reproduced / "report.md").read_text()
    assert "What could not be reproduced" in text and "B11" in text
    assert "design on real hardware" in text and "kHz" in text
    assert "fig1_open_loop.png" in text and "fig2_closed_loop.png" in text


def test_analyze_example(tmp_path, capsys):
    assert main(["analyze", str(EXAMPLE), "--out", str(tmp_path)]) == 0
    d = json.loads((tmp_path / "results.json").read_text())
    assert d["design"]["cond_X"] == pytest.approx(1.0, abs=1e-9)
    assert "trim:" in capsys.readouterr().out


def test_identify_command(tmp_path, capsys):
    assert main(["identify", "--json", str(tmp_path / "id.json")]) == 0
    out = capsys.readouterr().out
    assert "B11" in out and "OPPOSITE" in out
    d = json.loads((tmp_path / "id.json").read_text())
    # by hand: at zero incidence B11 = -q S_c C_x0 (1 + sigma) / m (eq. 1, cos e sin e -> e), q = rho u0^2 / 2;
    # m from the printed |B11| [Cao2011, eq. 34], with the preset's u0, sigma, r_n, C_x0 (examples/paper.toml)
    cfg = load_config(EXAMPLE)
    q = 0.5 * cfg.vehicle.water.density * cfg.op.speed**2
    area = math.pi * cfg.vehicle.cavitator.radius**2
    b11 = abs(cao2011.values(cao2011.B34)[0][0])
    m_hand = q * area * cfg.vehicle.cavitator.drag_coefficient * (1 + cfg.op.sigma) / b11
    # B11 printed to 6 digits and fitted to 1.5e-6 relative (entries[B11].relative_error)
    assert d["params"]["mass_kg"] == pytest.approx(m_hand, rel=5e-6)


def _write(tmp_path, text):
    p = tmp_path / "v.toml"
    p.write_text(text)
    return str(p)


BASE = EXAMPLE.read_text()


@pytest.mark.parametrize("mutate, match", [
    (lambda s: s + "\n[bogus]\nx = 1\n", "unknown key"),
    (lambda s: s.replace("sigma = 0.02", "sigma = -0.02"), "sigma must be > 0"),
    (lambda s: s.replace("[cavitator]\nradius = 0.0191", "[cavitator]\nradius = 0.07"), "smaller than the body"),
    (lambda s: s.replace("speed = 124.0", "speed = nan"), "finite"),
    (lambda s: s.replace("span = 0.07398876792577862", "span = 0.03"), "not controllable by the fins"),
    (lambda s: s.replace("[-6136.991, -6939.319]", "[-6136.991, -6000.0]"), "conjugate pairs"),
    (lambda s: s.replace("[[-6136.991, 6939.319], [-6136.991, -6939.319]]", "[[-5.0, 0.0]]"), "1 given for 2 feedback states"),
    (lambda s: s + "[[", "malformed TOML"),
])
def test_bad_input_exit_code_2_one_line(tmp_path, capsys, mutate, match):
    cfg = _write(tmp_path, mutate(BASE))
    assert main(["analyze", cfg, "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and err.startswith("supercav: error:")
    assert __import__("re").search(match, err), err
    assert not (tmp_path / "o" / "results.json").exists()


def test_missing_config_and_bad_matrix(capsys):
    assert main(["analyze", "/nonexistent.toml"]) == 2
    assert main(["identify", "--A", "1,2;3"]) == 2
    err = capsys.readouterr().err
    assert "cannot read configuration" in err and "--A must be 2x2" in err


def test_console_script_usage_error_exit_2():
    r = subprocess.run([sys.executable, "-m", "supercav.io.cli", "frobnicate"], capture_output=True, text=True)
    assert r.returncode == 2 and "invalid choice" in r.stderr


def test_readme_table_matches_the_reproduction(reproduced):
    d = json.loads((reproduced / "results.json").read_text())
    readme = (ROOT / "README.md").read_text()
    t = d["open_loop"]["t_reach_1e30_s"]
    assert f"{t['w']:.5f} s, {t['q']:.5f} s" in readme
    for e in d["agreement"]["entries"]:
        model = f"{e['model']:.7g}" if e["sign_ok"] else f"**-**{abs(e['model']):.7g}"
        assert f"| {e['name']} | {e['printed']:g} | {model} | {e['digits']} of {e['printed_digits']}" in readme, e
    ag, flat = d["agreement"], " ".join(readme.split())
    assert f"**{ag['full_digits']} of the {ag['n_entries']} entries reproduce all their printed digits**" in flat
    assert f"The outlier is {ag['outlier']['entry']}" in flat
    assert f"{ag['outlier']['identity_value']:.7g}" in flat and f"{ag['outlier']['model']:.7g}" in flat
    assert f"mean density of {d['identified']['mean_density_ratio']:.2f}" in flat
    assert "python3 -m pytest" in readme and "supercav reproduce" in readme


# -- issue 10: internal errors, flags, help, version ------------------------------------------------------------

DK = str(ROOT / "examples" / "dk2003.toml")


def test_internal_error_is_exit_1_and_debug_shows_the_traceback(tmp_path, monkeypatch, capsys):
    import supercav.jobs.analyze as job

    def bug(cfg, **kw):
        return 1 * None  # a TypeError inside the computation: a bug, not bad input

    monkeypatch.setattr(job, "run_analysis", bug)
    assert main(["analyze", str(EXAMPLE), "--out", str(tmp_path / "o")]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "internal error (TypeError: unsupported operand" in err and "--debug" in err
    assert main(["--debug", "analyze", str(EXAMPLE), "--out", str(tmp_path / "o")]) == 1
    err = capsys.readouterr().err
    assert "Traceback (most recent call last)" in err and "internal error (TypeError" in err.splitlines()[-1]
    assert main(["analyze", str(EXAMPLE), "--out", str(tmp_path / "o"), "--debug"]) == 1  # accepted anywhere


def test_a_library_valueerror_is_internal_too(tmp_path, monkeypatch, capsys):
    import supercav.jobs.analyze as job

    import numpy as np

    monkeypatch.setattr(job, "run_analysis", lambda cfg, **kw: np.linspace(0.0, 1.0, -1))  # raised inside numpy
    assert main(["analyze", str(EXAMPLE), "--out", str(tmp_path / "o")]) == 1
    assert "internal error (ValueError raised inside numpy" in capsys.readouterr().err


def test_identify_dk2003_names_what_it_needs(capsys):
    assert main(["identify", DK]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and 'fins = "paper"' in err and "[fins] chord" in err and "benchmark" in err


def test_identify_readme_syntax_with_leading_minus(capsys):
    import shlex

    line = next(ln for ln in (ROOT / "README.md").read_text().splitlines() if ln.startswith("supercav identify --A '-"))
    argv = shlex.split(line)[1:]
    assert main(argv) == 0
    assert "B11" in capsys.readouterr().out
    assert main(["identify", "--A", "-1e300,1;1,1"]) == 2  # the value is read as a value, then checked
    assert "--A entries must lie in" in capsys.readouterr().err


@pytest.mark.parametrize("argv, match", [
    (["simulate", DK, "--t-end", "nan"], r"--t-end must be > 0 and <= 3600 \[s\]"),
    (["simulate", DK, "--t-end", "-1"], r"--t-end must be > 0"),
    (["reproduce", "--control-rate", "-5"], r"--control-rate must be > 0 and <= 1e\+07 \[Hz\]"),
    (["reproduce", "--deflection-limit-deg", "1e300"], r"--deflection-limit-deg must be > 0 and <= 90 \[deg\]"),
    (["schedule", str(EXAMPLE), "--speed", "-1:2:3", "--sigma", "0.02"], r"--speed values must be > 0"),
    (["schedule", str(EXAMPLE), "--speed", "1e300:2e300:2", "--sigma", "0.02"], r"<= 1500 \[m/s\]"),
    (["schedule", str(EXAMPLE), "--speed", "100", "--sigma", "0.02", "--ramp", "100:1e9:1"], r"--ramp needs"),
    (["simulate", DK, "--t-end", "x"], r"argument --t-end: invalid float value"),
    (["simulate"], r"required: CONFIG.toml"),
])
def test_numeric_flags_are_checked_by_name_on_one_line(tmp_path, capsys, argv, match):
    assert main(argv + ["--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and __import__("re").search(match, err), err


def test_version_and_help(capsys):
    import argparse

    from supercav.io.cli import build_parser

    assert main(["--version"]) == 0
    assert capsys.readouterr().out.startswith("supercav ")
    sub = next(a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction))
    for name, p in sub.choices.items():
        assert p.description, name
        assert name == "identify" or "writes into --out (default supercav-out/" in p.epilog, name
    mc = sub.choices["montecarlo"].format_help()
    assert "feedback_states" in mc and "gain schedule file" in mc and "JSON" in mc


def test_ctrl_c_is_one_line_and_130(monkeypatch, capsys, tmp_path):
    import supercav.jobs.analyze as job

    def interrupted(cfg, **kw):
        raise KeyboardInterrupt

    monkeypatch.setattr(job, "run_analysis", interrupted)
    assert main(["analyze", str(EXAMPLE), "--out", str(tmp_path / "o")]) == 130
    assert capsys.readouterr().err == "supercav: interrupted\n"


def test_warnings_are_one_line(monkeypatch, capsys, tmp_path):
    import warnings

    import supercav.jobs.analyze as job

    def warns(cfg, **kw):
        from supercav.io.config import load_config

        warnings.warn("first line\nsecond line", RuntimeWarning)
        load_config("/nonexistent/c.toml")  # a check of supercav: bad input

    monkeypatch.setattr(job, "run_analysis", warns)
    assert main(["analyze", str(EXAMPLE), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.splitlines()
    assert err[0] == "supercav: warning: first line" and err[1].startswith("supercav: error: cannot read") and len(err) == 2


def test_quick_start_is_two_commands_in_a_virtual_environment():
    text = (ROOT / "README.md").read_text()
    block = text.split("## Quick start", 1)[1].split("```", 2)[1]
    commands = [ln for ln in block.splitlines() if ln.strip()]
    assert len(commands) == 2
    assert commands[0].startswith("python3 -m venv .venv && . .venv/bin/activate && ") and \
        commands[0].endswith("supercav reproduce")
    assert "pytest" in commands[1] and "minutes" in text.split("## Quick start", 1)[1].split("##", 1)[0]
    ci = (ROOT / ".ci" / "run").read_text()
    assert commands[0] in ci and commands[1] in ci  # CI runs the README's two commands as written


# -- issue 13: empty output names, long values ------------------------------------------------------------------

MC_EXAMPLE = str(ROOT / "examples" / "dk2003_montecarlo.toml")


@pytest.mark.parametrize("argv", [
    ["reproduce"], ["analyze", DK], ["simulate", DK, "--t-end", "0.02"],
    ["montecarlo", MC_EXAMPLE, "--n", "2", "--seed", "1", "--no-figures"],
    ["schedule", DK, "--speed", "70:80:2", "--sigma", "0.02:0.03:2"],
])
@pytest.mark.parametrize("empty", ["", "  "])
def test_an_empty_out_is_refused_on_one_line(tmp_path, monkeypatch, capsys, argv, empty):
    """``--out ''`` named the current folder (montecarlo) or silently the default one: refused, nothing written."""
    monkeypatch.chdir(tmp_path)
    assert main(argv + ["--out", empty]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--out must name a folder, got " in err and "leave --out out" in err, err
    assert list(tmp_path.iterdir()) == []


def test_an_empty_json_is_refused_on_one_line(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert main(["identify", "--json", ""]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--json must name a file, got ''" in err
    assert list(tmp_path.iterdir()) == []


def test_a_huge_error_line_is_cut_in_its_middle(tmp_path, monkeypatch, capsys):
    """The last guard of every message: a check that echoes a 1 MB value still prints one short line, with its
    start (what is wrong) and its end (the allowed range)."""
    import supercav.jobs.analyze as job
    from supercav.io.cli import MAX_ERROR_LINE

    def echoes(cfg, **kw):
        raise ValueError("[x].y must be a number, got " + "7" * 1_000_000 + " (allowed: 0 to 1)")

    monkeypatch.setattr(job, "run_analysis", echoes)
    assert main(["analyze", str(EXAMPLE), "--out", str(tmp_path / "o")]) == 1  # raised in a test: "internal"
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and len(err) < MAX_ERROR_LINE + 300 and "characters cut" in err, len(err)
    assert "[x].y must be a number" in err and "(allowed: 0 to 1)" in err

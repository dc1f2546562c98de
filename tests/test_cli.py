"""Command line: reproduce, analyze, identify; exit code 2 on bad input."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

from supercav.io.cli import main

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
        "agreement": {"A_digits", "B_digits", "sign_mismatch"},
        "open_loop": {"eigenvalues", "controllable", "t_reach_1e30_s"},
        "design": {"poles", "K", "K_alternatives", "cond_X"},
        "step": {"dc_gain", "rise_time_s", "overshoot_pct", "settling_time_s"},
    }
    for sec, keys in required.items():
        assert keys <= set(d[sec]), (sec, keys - set(d[sec]))
    assert set(d["open_loop"]["t_reach_1e30_s"]) == {"w", "q"}
    assert d["agreement"]["sign_mismatch"] == ["B11"]
    assert len(d["design"]["poles"][0]) == 2  # complex as [re, im]
    assert len(d["step"]["dc_gain"]) == 2 and len(d["step"]["dc_gain"][0]) == 2
    assert d["identified"]["x_cavitator_m"] > 0 > d["identified"]["x_fin_m"]  # from the CG, positive forward
    # (37) reproduced to its printed 4 decimals
    K = d["design"]["K"]
    assert [[round(v, 4) for v in row] for row in K] == d["paper"]["K"]
    assert "NaN" not in (reproduced / "results.json").read_text()
    hw = d["hardware"]
    assert hw["required_control_rate_hz"] > hw["settings"]["control_rate_hz"]  # the finding of section 8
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
    assert json.loads((tmp_path / "id.json").read_text())["params"]["mass_kg"] > 0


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

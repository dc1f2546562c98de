"""Every command of the README's table on every file in examples/, as a new user runs them.

Fails on a traceback or internal error, an exit code other than the documented ones, a NaN, an infinity or
a placeholder in anything printed or written, a figure identical to one written by another command, and an
outcome that changes when the integration step is halved (``simulate --check-step``; the hardware cases
of ``reproduce`` are always checked at half their step).  Runs are shortened where a flag allows it
(``--t-end``, small N, small grids) without changing what they exercise.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import pytest

from helpers import check_outputs, run

#: End-to-end through the command line, subprocesses or the shipped examples: the fast set is -m 'not slow'.
pytestmark = pytest.mark.slow

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = sorted((ROOT / "examples").glob("*.toml"))
#: A speed x sigma grid around each example's operating point, and a short ramp inside it.
GRIDS = {"paper": ("120:128:2", "0.019:0.021:2", "121:127:0.01"),
         "dk2003": ("70:80:2", "0.028:0.032:2", "72:78:0.05")}
#: Simulated time of the simulate runs (the examples' own t_end for paper, 0.2 s; dk2003's 20 s limit cycle
#: shortened to its first planing episode).
T_END = {"paper": None, "dk2003": "2"}

FIGURES: dict = {}   # sha256 of a figure -> the command that wrote it


def _family(path: Path) -> str:
    return "paper" if path.stem.startswith("paper") else "dk2003"


def _run_ok(argv, out: Path, command: str, expect=(0,)) -> tuple:
    rc, stdout, stderr = run(argv)
    text = stdout + stderr
    assert "Traceback" not in text and "internal error" not in text, text[-3000:]
    assert rc in expect, f"{' '.join(map(str, argv))}: exit {rc}\n{text[-2000:]}"
    if rc == 2:   # a documented refusal: one line naming the problem
        lines = [ln for ln in stderr.splitlines() if ln.startswith("supercav: error:")]
        assert len(lines) == 1, stderr
        return rc, stdout, stderr
    bad = check_outputs(out, stdout)
    assert not bad, bad
    for png in sorted(out.glob("*.png")):
        digest = hashlib.sha256(png.read_bytes()).hexdigest()
        other = FIGURES.setdefault(digest, command)
        assert other == command, f"{png.name} of {command} is byte-identical to a figure of {other}"
    return rc, stdout, stderr


def test_reproduce(tmp_path):
    out = tmp_path / "rep"
    _run_ok(["reproduce", "--out", str(out)], out, "reproduce")
    res = json.loads((out / "results.json").read_text())
    for label, case in res["hardware"]["cases"].items():
        assert case["step_check"]["same_outcome"], (label, case["step_check"]["message"])


@pytest.mark.parametrize("example", EXAMPLES, ids=lambda p: p.stem)
def test_analyze(example, tmp_path):
    out = tmp_path / "an"
    _run_ok(["analyze", str(example), "--out", str(out)], out, "analyze")


@pytest.mark.parametrize("example", [None] + EXAMPLES, ids=lambda p: "printed" if p is None else p.stem)
def test_identify(example, tmp_path):
    out = tmp_path / "id"
    out.mkdir()
    argv = ["identify"] + ([str(example)] if example else []) + ["--json", str(out / "identify.json")]
    # the identification fits the paper's cavitator and fin models: the benchmark's linear ones are refused
    expect = (2,) if example is not None and _family(example) == "dk2003" else (0,)
    rc, stdout, stderr = _run_ok(argv, out, "identify", expect)
    if rc == 2:
        assert "fins" in stderr and "paper" in stderr


@pytest.mark.parametrize("flags, point", [(("--at", "both", "--leave-out", "none"), "zero"),
                                          (("--at", "trim", "--leave-out", "B22"), "trim")], ids=["both-none", "trim-B22"])
def test_identify_search_flags(flags, point, tmp_path):
    # the README table's --at / --leave-out on the printed matrices: the per-entry table, every entry named once
    out = tmp_path / "id"
    out.mkdir()
    _, stdout, _ = _run_ok(["identify", *flags, "--json", str(out / "identify.json")], out, "identify")
    assert f"expansion point: {point}" in stdout
    for name in ("A11", "A12", "A21", "A22", "B11", "B12", "B21", "B22"):
        assert sum(ln.startswith(name + " ") for ln in stdout.splitlines()) == 1, name
    data = json.loads((out / "identify.json").read_text())
    assert data["linearization_point"] == point and data["left_out"] == (None if flags[3] == "none" else flags[3])


@pytest.mark.parametrize("example", EXAMPLES, ids=lambda p: p.stem)
@pytest.mark.parametrize("nonlinear", [False, True], ids=["linear", "nonlinear"])
def test_montecarlo(example, nonlinear, tmp_path):
    out = tmp_path / "mc"
    argv = ["montecarlo", str(example), "--n", "40" if nonlinear else "300", "--seed", "1", "--out", str(out)]
    has_uncertainty = "[uncertainty" in example.read_text()
    rc, stdout, stderr = _run_ok(argv + (["--nonlinear"] if nonlinear else []), out,
                                 "montecarlo-nonlinear" if nonlinear else "montecarlo",
                                 (0,) if has_uncertainty else (2,))
    if rc == 2:
        assert "no [uncertainty] section" in stderr
        return
    summary = json.loads((out / "summary.json").read_text())
    assert summary["n_samples"] == (40 if nonlinear else 300)
    if nonlinear:
        assert (out / "mc_nonlinear.png").exists()


@pytest.mark.parametrize("example", EXAMPLES, ids=lambda p: p.stem)
def test_schedule(example, tmp_path):
    out = tmp_path / "sch"
    speed, sigma, ramp = GRIDS[_family(example)]
    _run_ok(["schedule", str(example), "--speed", speed, "--sigma", sigma, "--ramp", ramp, "--out", str(out)],
            out, "schedule")
    assert (out / "schedule.toml").exists() and (out / "schedule_ramp.png").exists()


@pytest.mark.parametrize("example", EXAMPLES, ids=lambda p: p.stem)
def test_simulate_outcome_does_not_depend_on_the_step(example, tmp_path):
    out = tmp_path / "sim"
    t_end = T_END[_family(example)]
    argv = ["simulate", str(example), "--check-step", "--out", str(out)] + (["--t-end", t_end] if t_end else [])
    _run_ok(argv, out, "simulate")
    check = json.loads((out / "results.json").read_text())["step_check"]
    assert check["same_outcome"], check["message"]

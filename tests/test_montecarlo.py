"""Monte Carlo: the one evaluator (N samples or one), its independent oracle, the runner, summary and CLI."""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from pathlib import Path

import numpy as np
import pytest

from supercav.control.design import DesignSpec
from supercav.eom import PitchModel
from supercav.io.loading import load_problem
from supercav.io.config import load_config
from supercav.jobs.montecarlo import nominal_controller
from supercav.linearization import linearize
from supercav.montecarlo.evaluate import evaluate_chunk, evaluate_sample, make_problem
from supercav.montecarlo.problem import record_columns
from supercav.simulate.metrics import step_info
from supercav.trimming import trim
from supercav.uncertainty import apply_values, sample_values
from helpers import DK_UNC, PAPER_UNC, mc_problem as _problem, quiet as _quiet, run as run_cli_in_process

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"

@pytest.fixture(scope="module")
def paper_problem():
    return _problem("paper", PAPER_UNC)


@pytest.fixture(scope="module")
def dk_problem():
    return _problem("dk2003", DK_UNC)


def _same(a, b):
    """Bit-for-bit equality of two columns (NaN equal to NaN)."""
    a, b = np.asarray(a), np.asarray(b)
    if a.dtype.kind == "f":
        return a.shape == b.shape and np.array_equal(a.view(np.int64), np.asarray(b, dtype=float).view(np.int64))
    return a.shape == b.shape and all(x == y for x, y in zip(a.tolist(), b.tolist()))


# -- the one evaluator: N samples at once or one by one give the same bits ----------------------------

@pytest.mark.parametrize("which", ["paper", "dk"])
def test_one_sample_is_the_batch_row(which, paper_problem, dk_problem):
    prob = paper_problem if which == "paper" else dk_problem
    n = 80
    cols = evaluate_chunk(prob, 5, 0, n)
    vals = sample_values(prob.uncertainty, 5, 0, n)
    assert cols["valid"].sum() >= n // 2  # the test exercises the valid path
    assert (~cols["valid"]).any()  # and the invalid one (rel_std 0.5 on the inertia; sigma on dk2003)
    for i in range(n):
        rec = evaluate_sample(prob, {p: vals[p][i] for p in prob.uncertainty.paths}, i)
        for c in record_columns(prob):
            assert _same([rec[c]], [cols[c][i]]), (i, c, rec[c], cols[c][i])


def _oracle(prob, values):
    """An independent route: central-difference linearization, the exact sampled step response by the matrix
    exponential and the sampled step metrics (no eigen-decomposition, no refinement).

    The step response on the grid ``t_k = k h`` is ``y_k = s_k[o]`` with ``s_{k+1} = Phi s_k``, ``s_0 = (0, 1)``
    and ``Phi = expm([[A_cl, b], [0, 0]] h)``: one exponential and 20,000 products of a small matrix (exact to
    rounding, about 20,000 eps relative, where 20,001 exponentials cost 8 s a sample)."""
    v, op = apply_values(prob.vehicle, prob.op, values)
    try:
        tp = trim(PitchModel(v, op))
    except ValueError:
        return None
    lm = linearize(tp, method="numeric")
    names = lm.state_names
    ia = [names.index(s) for s in prob.analysis_states]
    Acl = (lm.A - lm.B @ prob.controller.K)[np.ix_(ia, ia)]
    poles = np.linalg.eigvals(Acl)
    out = {"abscissa": poles.real.max()}
    st = prob.settings
    j, o = ("delta_c", "delta_f").index(st.step_input), prob.analysis_states.index(st.step_output)
    t = np.linspace(0.0, 10.0 / np.min(np.abs(poles.real)), 20001)
    W = np.zeros((1, len(ia)))
    W[0, o] = 1.0
    import scipy.linalg as sla

    b = lm.B[ia][:, j]
    Phi = sla.expm(np.block([[Acl, b[:, None]], [np.zeros((1, len(ia) + 1))]]) * (t[1] - t[0]))
    s = np.zeros(len(ia) + 1)
    s[-1] = 1.0
    y = np.empty(len(t))
    for k in range(len(t)):
        y[k] = s[o]
        s = Phi @ s
    dc = -np.linalg.solve(Acl, b)[o]
    m = step_info(t, y, dc)
    out.update(dc_gain=dc, rise_time_s=m.rise_time, settling_time_s=m.settling_time, overshoot_pct=m.overshoot)
    return out


@pytest.mark.parametrize("which", ["paper", "dk"])
def test_evaluator_agrees_with_an_independent_oracle(which, paper_problem, dk_problem):
    prob = paper_problem if which == "paper" else dk_problem
    n = 6
    cols = evaluate_chunk(prob, 5, 0, n)
    vals = sample_values(prob.uncertainty, 5, 0, n)
    checked = 0
    for i in range(n):
        if not cols["stable"][i]:
            continue
        ref = _oracle(prob, {p: vals[p][i] for p in prob.uncertainty.paths})
        checked += 1
        # central differences: 1e-7 relative on the Jacobian (eps^(2/3)), hence on the poles and gains
        assert cols["abscissa"][i] == pytest.approx(ref["abscissa"], rel=1e-6)
        assert cols["dc_gain"][i] == pytest.approx(ref["dc_gain"], rel=1e-6)
        # 20001 samples and linear interpolation of the sampled metrics: (dt/T)^2 ~ 1e-8 and the Jacobian
        for key in ("rise_time_s", "settling_time_s"):
            if ref[key] is not None:
                assert cols[key][i] == pytest.approx(ref[key], rel=1e-5), key
        if ref["overshoot_pct"] is not None and ref["overshoot_pct"] > 1:
            assert cols["overshoot_pct"][i] == pytest.approx(ref["overshoot_pct"], rel=1e-4)
    assert checked >= 3


def test_invalid_samples_are_recorded(paper_problem):
    cols = evaluate_chunk(paper_problem, 5, 0, 200)
    bad = ~cols["valid"]
    assert bad.any()  # rel_std 0.5 on the inertia draws negative values
    assert all("pitch_inertia must be > 0" in r or "no trim" in r or "cavity" in r for r in cols["reason"][bad])
    assert any("pitch_inertia must be > 0" in r for r in cols["reason"][bad])
    assert np.all(np.isnan(cols["abscissa"][bad])) and len(cols["index"]) == 200


def test_scheduled_gain_per_sample(tmp_path):
    cfg = load_config(EXAMPLES / "paper_montecarlo.toml")
    from supercav.control.schedule import build_schedule
    from supercav.io.config import dumps_schedule

    res = build_schedule(cfg.vehicle, cfg.op, nominal_controller(cfg, "place"), [115.0, 124.0, 133.0],
                         [0.019, 0.02, 0.021], "place")
    path = tmp_path / "schedule.toml"
    path.write_text(dumps_schedule(res.schedule))
    _, prob = load_problem(EXAMPLES / "paper_montecarlo.toml", controller=str(path))
    assert prob.controller.name == "schedule"
    cols = evaluate_chunk(prob, 1, 0, 10)
    fixed = evaluate_chunk(dataclasses.replace(prob, controller=dataclasses.replace(prob.controller, schedule=None)),
                           1, 0, 10)
    # the scheduled gain differs from the nominal fixed gain away from the nominal point
    assert not np.allclose(fixed["abscissa"], cols["abscissa"], rtol=1e-6)


# -- runner: determinism, resume, interrupt, outputs --------------------------------------------

from supercav.montecarlo.runner import Progress, run_montecarlo  # noqa: E402
from supercav.io.tables import read_table, write_table  # noqa: E402
from supercav.montecarlo.summary import summarize, wilson_interval  # noqa: E402


@pytest.fixture(scope="module")
def reference_run(dk_problem):
    return run_montecarlo(dk_problem, 60, 9, chunk_size=60, progress=_quiet(60))


@pytest.mark.parametrize("chunk", [1, 7, 25])
def test_identical_whatever_the_chunk_size(dk_problem, reference_run, chunk):
    res = run_montecarlo(dk_problem, 60, 9, chunk_size=chunk, progress=_quiet(60))
    for c, col in reference_run.columns.items():
        assert _same(col, res.columns[c]), c


@pytest.mark.parametrize("sampler", ["sobol", "lhs"])
def test_identical_whatever_the_chunk_size_for_qmc(dk_problem, sampler):
    prob = dataclasses.replace(dk_problem, settings=dataclasses.replace(dk_problem.settings, sampler=sampler))
    a = run_montecarlo(prob, 40, 3, chunk_size=40, progress=_quiet(40))
    b = run_montecarlo(prob, 40, 3, chunk_size=9, progress=_quiet(40))
    for c, col in a.columns.items():
        assert _same(col, b.columns[c]), (sampler, c)
    assert prob.digest() != dk_problem.digest()  # a resume never mixes samplers


def test_resume_after_interrupt(dk_problem, reference_run, tmp_path):
    calls = []

    def stop_after_two(a, b):
        calls.append((a, b))
        if len(calls) == 2:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_montecarlo(dk_problem, 60, 9, out=tmp_path, chunk_size=20, progress=_quiet(60), on_chunk=stop_after_two)
    kept = sorted((tmp_path / "chunks").glob("chunk-*.npz"))
    assert len(kept) == 2
    assert not [p for p in (tmp_path / "chunks").iterdir() if p.name.startswith(".")]  # no temporary left
    res = run_montecarlo(dk_problem, 60, 9, out=tmp_path, chunk_size=20, resume=True, progress=_quiet(60))
    assert (res.computed, res.reused) == (1, 2)
    for c, col in reference_run.columns.items():
        assert _same(col, res.columns[c]), c


def test_resume_refuses_another_run(dk_problem, tmp_path):
    run_montecarlo(dk_problem, 10, 1, out=tmp_path, chunk_size=5, progress=_quiet(10))
    with pytest.raises(ValueError, match="another run .*seed"):
        run_montecarlo(dk_problem, 10, 2, out=tmp_path, chunk_size=5, resume=True, progress=_quiet(10))


def test_atomic_table_write_keeps_old_file(tmp_path, monkeypatch):
    cols = {"index": np.arange(3), "x": np.array([1.0, np.nan, 3.0]), "valid": np.array([True, False, True]),
            "reason": np.array(["", "bad, really", ""], dtype=object)}
    path = write_table(cols, tmp_path, fmt="csv")
    before = path.read_bytes()
    back = read_table(path)
    assert back["reason"][1] == "bad, really" and np.isnan(back["x"][1]) and back["valid"].tolist() == [True, False, True]

    def boom(*a, **k):
        raise RuntimeError("crash while writing")

    import csv as csv_mod
    monkeypatch.setattr(csv_mod, "writer", boom)
    with pytest.raises(RuntimeError):
        write_table({**cols, "x": np.zeros(3)}, tmp_path, fmt="csv")
    assert path.read_bytes() == before
    assert [p.name for p in tmp_path.iterdir()] == ["samples.csv"]


def test_wilson_interval():
    lo, hi = wilson_interval(0, 10)
    assert lo == 0.0 and hi == pytest.approx(0.2775, abs=1e-4)  # textbook value for 0/10 at 95 %
    lo, hi = wilson_interval(10, 10)
    assert hi == 1.0 and lo == pytest.approx(0.7225, abs=1e-4)


def test_summary_counts_invalid(paper_problem):
    res = run_montecarlo(paper_problem, 120, 5, chunk_size=50, progress=_quiet(120))
    s = summarize(res.columns, paper_problem, 120, 5)
    bad = int((~res.columns["valid"]).sum())
    assert bad > 0 and s["invalid"]["count"] == bad and sum(s["invalid"]["by_reason"].values()) == bad
    assert s["valid"] + bad == 120
    st = s["stability"]
    assert st["ci95_given_valid"][0] <= st["probability_given_valid"] <= st["ci95_given_valid"][1]
    # the worst: the 5 valid samples of largest abscissa, each value from its own row (the invalid ones, NaN
    # abscissa, left out); recomputed by np.lexsort over the valid rows (every field: test_montecarlo_summary)
    c = res.columns
    ok = np.flatnonzero(c["valid"])
    rows = ok[np.lexsort((ok, -np.asarray(c["abscissa"], dtype=float)[ok]))][:5]
    assert [w["index"] for w in s["worst"]] == np.asarray(c["index"])[rows].tolist()
    for w, i in zip(s["worst"], rows):  # the same float64 copied out: exact
        assert (w["abscissa_rad_s"], w["damping"], w["stable"]) == (c["abscissa"][i], c["damping"][i], c["stable"][i])
        assert w["parameters"] == {p: c[p][i] for p in paper_problem.uncertainty.paths}
    json.dumps(s, allow_nan=False)  # summary.json must be strict JSON (NaN replaced on writing)


def test_progress_reports_on_a_plain_stream():
    import io

    buf = io.StringIO()  # not a terminal: plain lines, at most one per every_s seconds and at the end
    bar = Progress(100, stream=buf, every_s=0.0)
    bar.update(40)
    bar.update(60)
    bar.close()
    lines = buf.getvalue().splitlines()
    assert "40/100 samples" in lines[0] and "100.0 %" in lines[-1] and "ETA" in lines[0]
    quiet = io.StringIO()
    Progress(10, stream=quiet, enabled=False).update(5)
    assert quiet.getvalue() == ""


# -- command line ------------------------------------------------------------------------------

def _run_cli(argv):
    from supercav.io.cli_montecarlo import add_montecarlo_parser

    parser = argparse.ArgumentParser(prog="supercav")
    add_montecarlo_parser(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(argv)
    return args.func(args)


def test_cli_writes_outputs(tmp_path, capsys):
    out = tmp_path / "mc"
    assert _run_cli(["montecarlo", str(EXAMPLES / "dk2003_montecarlo.toml"), "--n", "40", "--seed", "3",
                     "--out", str(out), "--chunk-size", "16"]) == 0
    table = out / "samples.parquet" if (out / "samples.parquet").exists() else out / "samples.csv"
    cols = read_table(table)
    assert len(cols["index"]) == 40 and cols["index"].tolist() == list(range(40))
    s = json.loads((out / "summary.json").read_text())
    assert s["n_samples"] == 40 and "ci95_given_valid" in s["stability"]
    for name in ("mc_poles.png", "mc_histograms.png", "mc_stability.png"):
        assert (out / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "P(stable" in capsys.readouterr().out


def test_cli_gain_file_and_bad_input(tmp_path):
    gain = tmp_path / "k.json"
    gain.write_text(json.dumps({"feedback_states": ["w", "q"], "gain": [[0.05, 0.98], [-0.35, -0.08]]}))
    out = tmp_path / "g"
    assert _run_cli(["montecarlo", str(EXAMPLES / "paper_montecarlo.toml"), "--n", "8", "--seed", "0",
                     "--controller", str(gain), "--out", str(out), "--no-figures"]) == 0
    assert json.loads((out / "summary.json").read_text())["controller"]["name"] == "file"
    bad = tmp_path / "bad.toml"
    bad.write_text((EXAMPLES / "paper.toml").read_text()
                   + '\n[uncertainty."mass.mass"]\ndistribution = "normal"\nstd = -1.0\n')
    with pytest.raises(ValueError, match="std must be >= 0"):
        _run_cli(["montecarlo", str(bad), "--n", "4", "--seed", "0", "--out", str(tmp_path / "b")])
    with pytest.raises(ValueError, match="no \\[uncertainty\\] section"):
        _run_cli(["montecarlo", str(EXAMPLES / "paper.toml"), "--n", "4", "--seed", "0", "--out", str(tmp_path)])
    with pytest.raises(ValueError, match=r"--n must be an integer in \[1, 1e\+12\], got 0"):
        _run_cli(["montecarlo", str(EXAMPLES / "paper_montecarlo.toml"), "--n", "0", "--seed", "0"])


def test_place_uses_the_configured_poles():
    cfg = load_config(EXAMPLES / "paper_montecarlo.toml")
    c = nominal_controller(cfg, "place")
    assert c.name == "place" and c.feedback_states == ("w", "q")
    # the [design] poles of the example, placed on the nominal (w, q) model: the placement's accuracy
    assert np.allclose(np.sort_complex(c.design.poles), np.sort_complex(np.asarray(cfg.design.poles)), rtol=1e-9)
    assert DesignSpec().controller == "lqr"


# -- Dask ---------------------------------------------------------------------------------------

@pytest.mark.distributed
def test_unreachable_scheduler_fails_before_work(dk_problem, tmp_path):
    pytest.importorskip("distributed")
    with pytest.raises(ValueError, match="did not answer"):
        run_montecarlo(dk_problem, 10, 1, out=tmp_path / "x", scheduler="tcp://127.0.0.1:9", progress=_quiet(10))
    assert not (tmp_path / "x").exists()  # no work, no files


@pytest.mark.distributed
def test_dask_local_cluster_identical(dk_problem, reference_run):
    pytest.importorskip("distributed")
    res = run_montecarlo(dk_problem, 60, 9, workers=2, chunk_size=13, progress=_quiet(60))
    for c, col in reference_run.columns.items():
        assert _same(col, res.columns[c]), c


def test_numerics_import_without_matplotlib():
    import subprocess

    code = ("import sys; sys.modules['matplotlib'] = None\n"
            "import supercav.montecarlo, supercav.montecarlo.runner, supercav.montecarlo.summary, "
            "supercav.uncertainty, supercav.io.cli_montecarlo\n")
    subprocess.run([sys.executable, "-c", code], check=True)


# -- sizes that cannot work (issue 13, item 3) ------------------------------------------------------------------

def _main_within(argv, seconds=60):
    """The command line in process; a run past ``seconds`` fails the test (it was not refused up front)."""
    rc, _, err = run_cli_in_process(argv, seconds)
    return rc, err


MC_DK = str(EXAMPLES / "dk2003_montecarlo.toml")


def test_a_run_that_cannot_fit_is_refused_at_once_with_its_estimate(tmp_path):
    """10^12 samples: a table of 10^12 x 31 x 8 bytes = 248 TB, in memory for the summary: refused before any
    work, with the estimate and the largest run this machine holds (it used to start and run for years)."""
    out = tmp_path / "big"
    rc, err = _main_within(["montecarlo", MC_DK, "--n", "1000000000000", "--seed", "1", "--out", str(out)])
    lines = [ln for ln in err.splitlines() if "error" in ln]
    assert rc == 2 and len(lines) == 1, err
    line = lines[0]
    assert "n = 1000000000000 samples (--n) cannot fit" in line and "248 TB" in line and "31 columns x 8 bytes" in line
    assert "of memory" in line and "of one core" in line and "allowed here n in [1, " in line
    assert not out.exists()


def test_more_than_the_largest_run_is_refused_with_its_estimate(tmp_path):
    rc, err = _main_within(["montecarlo", MC_DK, "--n", "100000000000000", "--seed", "1", "--out", str(tmp_path / "o")])
    assert rc == 2 and err.count("error") == 1, err
    assert "n (--n) must be an integer in [1, 1e+12]" in err and "24.8 PB" in err and "years of one core" in err
    assert not (tmp_path / "o").exists()


def test_the_estimate_and_the_limit(dk_problem, tmp_path, monkeypatch):
    import supercav.montecarlo.runner as runner

    cols = len(record_columns(dk_problem))
    est = runner.estimate_run(dk_problem, 10**6)
    # memory: the fitted peak of the command, 2 bytes per table byte and 320 MB (runner.MEMORY_PER_TABLE_BYTE)
    assert (est.columns, est.table_bytes, est.memory_bytes, est.disk_bytes) == (
        cols, 8 * cols * 10**6, 2 * 8 * cols * 10**6 + 320 * 10**6, 16 * cols * 10**6)
    assert est.cpu_s == pytest.approx(10**6 * runner.SAMPLE_CPU_S)
    # room for 30 samples: 80 % of the machine holds the fixed part and twice the table of 30 samples
    monkeypatch.setattr(runner, "_physical_memory", lambda: (320 * 10**6 + 2 * 8 * cols * 30) / 0.8)
    assert len(run_montecarlo(dk_problem, 30, 1, progress=_quiet(30)).columns["index"]) == 30
    with pytest.raises(ValueError, match=r"n = 31 samples \(--n\) cannot fit: .* this machine has .* allowed here n in \[1, 30\]$"):
        run_montecarlo(dk_problem, 31, 1)
    monkeypatch.setattr(runner, "_physical_memory", lambda: None)
    monkeypatch.setattr(runner, "_free_disk", lambda path: 2 * 8 * cols * 20)  # chunks and table of 20 samples
    with pytest.raises(ValueError, match=r"n = 21 samples \(--n\) cannot fit: .* of disk are free in .* allowed here n in \[1, 20\]"):
        run_montecarlo(dk_problem, 21, 1, out=tmp_path / "o")
    assert not (tmp_path / "o").exists()
    run_montecarlo(dk_problem, 20, 1, out=tmp_path / "o")


def test_chunks_are_generated_lazily():
    import types

    from supercav.montecarlo.runner import chunk_bounds

    g = chunk_bounds(10**12, 1)
    assert isinstance(g, types.GeneratorType) and next(g) == (0, 1) and next(g) == (1, 2)


@pytest.mark.parametrize("argv, match", [
    (["montecarlo", MC_DK, "--n", "4", "--seed", "1", "--chunk-size", str(2**63 - 1)],
     r"--chunk-size must be an integer in \[1, 1e\+07\], got 9223372036854775807"),
    (["montecarlo", MC_DK, "--n", "4", "--seed", "1", "--chunk-size", "0"], r"--chunk-size must be an integer in \[1"),
    (["montecarlo", MC_DK, "--n", "4", "--seed", "1", "--workers", "100000"],
     r"--workers must be an integer in \[1, 1024\], got 100000"),
    (["schedule", MC_DK, "--speed", "60:90:99999999999999", "--sigma", "0.02:0.03:2"],
     r"--speed must have at most 1000 points \(a design at each\), got N = 99999999999999"),
    (["schedule", MC_DK, "--speed", "60:90:2", "--sigma", "0.02:0.03:9999999999999999999999"],
     r"--sigma must have at most 1000 points"),
    (["schedule", MC_DK, "--speed", "70:80:2", "--sigma", "0.02:0.03:2", "--ramp", "70:80:1", "--ramp-segments",
      "1000000000"], r"--ramp-segments must be >= 1 and <= 100000 .* got 1000000000"),
    (["schedule", MC_DK, "--speed", "70:80:2", "--sigma", "0.02:0.03:2", "--ramp", "70:80:1", "--ramp-segments",
      "1e9"], r"--ramp-segments: invalid int value: '1e9'"),
])
def test_sizes_that_cannot_work_are_refused_on_one_line(tmp_path, argv, match):
    import re

    rc, err = _main_within(argv + ["--out", str(tmp_path / "o")], 30)
    assert rc == 2 and err.count("error") == 1 and re.search(match, err), err
    assert not (tmp_path / "o").exists()


def test_nonlinear_initial_offsets_are_checked_as_simulate_checks_them():
    """make_problem(nonlinear=True) checks the offsets with simulate's check (a NaN disturbance was accepted)."""
    cfg = load_config(EXAMPLES / "dk2003_montecarlo.toml")
    ctrl = nominal_controller(cfg)
    for bad, match in ((float("nan"), r"\[simulation\] initial offset of 'w' must be a number in \[-1500, 1500\]"),
                       (1e9, r"initial offset of 'w' must be a number in"), ([1.0], "got \\[1.0\\]")):
        with pytest.raises(ValueError, match=match):
            make_problem(cfg.vehicle, cfg.op, cfg.uncertainty, cfg.montecarlo, ctrl, actuators=cfg.actuators,
                         nonlinear=True, initial={"w": bad})
    with pytest.raises(ValueError, match=r"\[simulation\] initial offset of 'w'"):
        from supercav.jobs.spec import SimulationSettings
        SimulationSettings(initial=(("w", float("nan")),))

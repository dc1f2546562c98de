"""The options of ``supercav montecarlo`` and ``supercav schedule`` that a new user's run got wrong:

- a run refused for want of dask.distributed leaves no folder behind (the retry is not blocked);
- ``--resume --force`` is refused (it ignored ``--force``);
- a folder holding an interrupted run is refused with a message that names ``--resume``;
- ``--controller lqrr`` (a typo of a design) is refused as such, not read as a missing file;
- ``--n 1e3`` is read as 1000 samples (``--help`` says "1 to 1e12"); a fraction is refused;
- ``--speed 110:140:1`` is refused (one point: the end 140 was dropped);
- the memory a run may plan leaves headroom (the fitted peak of the command, against a share of the machine);
- a resumed run removes the half-written temporary file of a writer that was killed.

The command-line cases run in process on the paper's Monte Carlo example (100 samples, no figures).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest

from supercav.io.cli import main
from supercav.io.cli_montecarlo import _whole
from supercav.io.cli_schedule import parse_range
from supercav.io.loading import load_problem
from supercav.montecarlo import chunks as chunk_files
from supercav.montecarlo import runner

ROOT = Path(__file__).resolve().parents[1]
MC = str(ROOT / "examples" / "paper_montecarlo.toml")


def _mc(out, *extra):
    return main(["montecarlo", MC, "--seed", "1", "--out", str(out), "--no-figures", *extra])


@pytest.mark.slow
def test_a_run_refused_without_dask_leaves_no_folder(tmp_path, monkeypatch, capsys):
    out = tmp_path / "mc"
    monkeypatch.setitem(sys.modules, "distributed", None)  # import distributed -> ImportError
    assert _mc(out, "--n", "100", "--workers", "2") == 2
    assert capsys.readouterr().err.strip().splitlines()[-1] == (
        "supercav: error: workers > 1 and a scheduler (--workers, --scheduler) need dask.distributed: pip install 'supercav[distributed]'")
    assert not out.exists()
    monkeypatch.delitem(sys.modules, "distributed")
    assert _mc(out, "--n", "100") == 0  # the retry is not blocked


@pytest.mark.slow
def test_resume_and_force_together_are_refused(tmp_path, capsys):
    assert _mc(tmp_path / "mc", "--n", "100", "--resume", "--force") == 2
    assert capsys.readouterr().err.strip() == (
        "supercav: error: --resume and --force contradict each other: --resume completes the run in --out, "
        "--force replaces it; give one")


@pytest.mark.slow
def test_an_interrupted_run_is_refused_with_resume_named_and_resumed_cleanly(tmp_path, capsys):
    out = tmp_path / "mc"
    assert _mc(out, "--n", "2500", "--chunk-size", "1000") == 0
    # what an interrupted run leaves: its manifest and finished chunks, no outputs and no marker of a finished run
    for f in (".supercav-run.json", "samples.parquet", "samples.csv", "summary.json"):
        (out / f).unlink(missing_ok=True)
    last = chunk_files.chunk_path(out / "chunks", 2000, 2500)
    last.unlink()
    stale = out / "chunks" / f".{last.stem}-k9x3.npz"  # atomic_path's temporary name, left by a kill -9
    stale.write_bytes(b"half a chunk")
    capsys.readouterr()
    assert _mc(out, "--n", "2500", "--chunk-size", "1000") == 2
    assert capsys.readouterr().err.strip() == (
        f"supercav: error: --out {str(out)!r} holds a Monte Carlo run (seed 1, 2500 samples); use --resume to "
        "complete it, --force to replace it, or another --out")
    assert _mc(out, "--n", "2500", "--chunk-size", "1000", "--resume") == 0
    assert "computed 1 chunk(s), reused 2" in capsys.readouterr().out
    assert not stale.exists() and last.exists()


@pytest.mark.slow
def test_a_mistyped_design_name_is_refused_as_such(tmp_path, capsys):
    assert _mc(tmp_path / "mc", "--n", "100", "--controller", "lqrr") == 2
    assert capsys.readouterr().err.strip() == (
        "supercav: error: --controller must be 'place', 'lqr' or a controller file (.toml or .json), got 'lqrr': "
        "no such design and no such file")
    # a missing file with a file's suffix is still reported as a file that cannot be read
    with pytest.raises(ValueError, match=r"^cannot read the controller file 'gain\.toml'"):
        load_problem(MC, controller="gain.toml")


@pytest.mark.slow
def test_n_in_e_notation_is_read_as_a_whole_number(tmp_path):
    out = tmp_path / "mc"
    assert _mc(out, "--n", "1e2") == 0
    assert json.loads((out / "summary.json").read_text())["n_samples"] == 100


def test_the_sample_count_parser():
    assert _whole("1000") == 1000 and _whole("1e3") == 1000 and _whole("2.5e3") == 2500 and _whole("1E12") == 10**12
    for bad in ("1.5", "1e-3", "abc", "inf", "nan", ""):
        with pytest.raises(Exception, match=r"^must be a whole number \(1000 or 1e3\), got "):
            _whole(bad)


def test_a_one_point_range_must_not_drop_its_end():
    with pytest.raises(ValueError) as err:
        parse_range("110:140:1", "speed")
    assert str(err.value) == ("--speed A:B:1 is the one point A, and B = '140' would be dropped: give A alone or "
                              "N >= 2 points, got '110:140:1'")
    assert parse_range("110:110:1", "speed").tolist() == [110.0]  # A = B: one point, nothing dropped
    assert parse_range("110", "speed").tolist() == [110.0]
    assert parse_range("110:140:4", "speed").tolist() == [110.0, 120.0, 130.0, 140.0]


def test_the_memory_a_run_plans_leaves_headroom(monkeypatch):
    _, problem = load_problem(MC)
    est = runner.estimate_run(problem, 10**6)
    table = 10**6 * est.columns * 8
    assert est.table_bytes == table
    assert est.memory_bytes == 2 * table + 320 * 10**6  # the line through the two measured peaks, rounded up
    # a machine with exactly the memory the run needs: refused (only 80 % may be planned)
    monkeypatch.setattr(runner, "_physical_memory", lambda: est.memory_bytes)
    monkeypatch.setattr(runner, "_free_disk", lambda path: None)
    with pytest.raises(ValueError) as err:
        runner._check_fits(problem, 10**6, None, False)
    room = 0.8 * est.memory_bytes - 320 * 10**6
    most = int(room // (2.0 * est.columns * 8))
    assert str(err.value).endswith(f"(a run may plan 80% of it): allowed here n in [1, {most}]")
    assert 0.6 * 10**6 < most < 0.7 * 10**6  # (0.8 (2 T + F) - F) / 2 T with T = 432 MB, F = 320 MB
    runner._check_fits(problem, most, None, False)  # the largest allowed run fits
    with pytest.raises(ValueError):
        runner._check_fits(problem, most + 2, None, False)
    monkeypatch.setattr(runner, "_physical_memory", lambda: int(np.ceil(est.memory_bytes / 0.8)))
    runner._check_fits(problem, 10**6, None, False)

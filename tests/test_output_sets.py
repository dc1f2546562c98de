"""All or nothing: a command's outputs are renamed into place together, and a failure leaves no partial
folder; the open-loop crossing does not depend on the window, and overflowing responses are drawn."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import supercav.io.report as report
from reference import cao2011
from supercav._atomic import atomic_write_text, output_folder, output_set
from supercav.io.config import dumps_config, load_config, loads_config
from supercav.jobs.analyze import run_analysis
from supercav.simulate.linear import first_crossing

#: End-to-end through the command line, subprocesses or the shipped examples: the fast set is -m 'not slow'.
pytestmark = pytest.mark.slow

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
A_PAPER = np.array(cao2011.values(cao2011.A33))  # [Cao2011, eq. 33], as printed
B_PAPER = np.array(cao2011.values(cao2011.B34))  # [Cao2011, eq. 34]


def test_output_set_renames_all_or_none(tmp_path):
    (tmp_path / "a.txt").write_text("old")
    with pytest.raises(RuntimeError):
        with output_set():
            atomic_write_text(tmp_path / "a.txt", "new")
            atomic_write_text(tmp_path / "b.txt", "new")
            assert (tmp_path / "a.txt").read_text() == "old"   # nothing renamed before the end
            raise RuntimeError("a figure cannot be drawn")
    assert (tmp_path / "a.txt").read_text() == "old" and not (tmp_path / "b.txt").exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.txt"]   # no temporary file left
    with output_set():
        atomic_write_text(tmp_path / "a.txt", "new")
        atomic_write_text(tmp_path / "b.txt", "new")
    assert (tmp_path / "a.txt").read_text() == "new" == (tmp_path / "b.txt").read_text()


def test_a_plotting_failure_leaves_no_output_folder(tmp_path, monkeypatch):
    an = run_analysis(load_config(EXAMPLES / "paper.toml"))

    def broken(*args, **kwargs):
        raise OverflowError("cannot convert float infinity to integer")

    monkeypatch.setattr(report, "plot_closed_loop", broken)
    out = tmp_path / "new"
    with pytest.raises(OverflowError):
        report.write_analysis(an, out)
    assert not out.exists()
    used = tmp_path / "used"
    used.mkdir()
    (used / "results.json").write_text("{}")
    with pytest.raises(OverflowError):
        report.write_analysis(an, used)
    assert sorted(p.name for p in used.iterdir()) == ["results.json"]   # the earlier output as it was
    assert (used / "results.json").read_text() == "{}"


@pytest.mark.parametrize("t_max", [1.2, 10.0, 3000.0, 1e5, 1e9])
def test_first_crossing_does_not_depend_on_the_window(t_max):
    # the printed model crosses 1e30 at 0.8376 s / 0.8419 s (reproduce); a long window used to miss it
    u = np.radians([1.0, 1.0])
    assert first_crossing(A_PAPER, B_PAPER, u, 0, 1e30, t_max) == pytest.approx(0.8376121408625, rel=1e-12)
    assert first_crossing(A_PAPER, B_PAPER, u, 1, 1e30, t_max) == pytest.approx(0.8419105356108, rel=1e-12)


def test_long_open_loop_window_writes_every_output(tmp_path):
    cfg = load_config(EXAMPLES / "paper.toml")
    text = dumps_config(cfg)
    cfg = loads_config(text.replace(f"t_end = {cfg.analysis.open_loop_t_end!r}", "t_end = 3000.0", 1))
    assert cfg.analysis.open_loop_t_end == 3000.0
    an = run_analysis(cfg)
    assert an.open_loop.t_reach["w"] == pytest.approx(0.8434, rel=1e-3)
    paths = report.write_analysis(an, tmp_path / "out")
    assert all(p.exists() and p.stat().st_size > 0 for p in paths.values())


def test_output_folder_keeps_an_existing_folder(tmp_path):
    with output_folder(tmp_path) as out:
        atomic_write_text(out / "x.txt", "1")
    assert (tmp_path / "x.txt").read_text() == "1"

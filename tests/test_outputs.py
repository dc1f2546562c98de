"""Output folders: one default folder per command, no overwrite of another run, folder locks (two writers,
one folder), chunks of another run never reused, progress on stderr."""

from __future__ import annotations

import contextlib
import io
import json
import os
import shutil
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from supercav._atomic import LOCK_NAME, FolderLocked, folder_lock
from supercav._progress import Progress
from supercav.io.cli import main
from supercav.io.loading import load_problem
from supercav.io.outputs import MARKER, OutputFolder, default_out
from supercav.montecarlo.chunks import ChunkRecomputed
from supercav.montecarlo.runner import run_montecarlo

#: End-to-end through the command line, subprocesses or the shipped examples: the fast set is -m 'not slow'.
pytestmark = pytest.mark.slow

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"
MC = str(EXAMPLES / "dk2003_montecarlo.toml")


@pytest.fixture(scope="module")
def problem():
    return load_problem(MC)[1]


def _chunk_stamps(folder: Path) -> list:
    out = []
    for f in sorted((folder / "chunks").glob("chunk-*.npz")):
        with np.load(f, allow_pickle=False) as z:
            out.append(json.loads(str(z["__stamp__"])))
    return out


# -- default folders, refusals ---------------------------------------------------------------------------------

def test_each_command_has_its_own_default_folder():
    assert default_out("reproduce") == Path("supercav-out/reproduce")
    names = {default_out(c, "examples/dk2003.toml") for c in ("analyze", "simulate", "montecarlo", "schedule")}
    assert len(names) == 4 and Path("supercav-out/simulate-dk2003") in names


def test_analyze_defaults_and_refuses_another_run(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert main(["analyze", str(EXAMPLES / "paper.toml")]) == 0
    first = tmp_path / "supercav-out" / "analyze-paper"
    report = (first / "report.md").read_bytes()
    assert json.loads((first / MARKER).read_text())["identity"]["command"] == "analyze"
    assert main(["analyze", str(EXAMPLES / "paper.toml")]) == 0  # the same run again: its own results replaced
    capsys.readouterr()
    # another configuration into the same folder: refused before computing, nothing touched
    assert main(["analyze", str(EXAMPLES / "dk2003.toml"), "--out", str(first)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "holds the results of another run (analyze paper.toml)" in err and "--force" in err
    assert (first / "report.md").read_bytes() == report
    # --force replaces them; a file of the earlier run that this one does not write is removed
    (first / "fig_extra.png").write_bytes(b"x")
    marker = json.loads((first / MARKER).read_text())
    marker["files"].append("fig_extra.png")
    (first / MARKER).write_text(json.dumps(marker))
    assert main(["analyze", str(EXAMPLES / "dk2003.toml"), "--out", str(first), "--force"]) == 0
    assert not (first / "fig_extra.png").exists()
    assert json.loads((first / MARKER).read_text())["identity"]["config"].endswith("dk2003.toml")
    assert not (first / LOCK_NAME).exists()


def test_simulate_refuses_the_folder_of_reproduce(tmp_path, capsys):
    out = tmp_path / "r"
    out.mkdir()
    (out / "report.md").write_text("# an earlier report\n")
    (out / "results.json").write_text("{}")
    assert main(["simulate", str(EXAMPLES / "dk2003.toml"), "--t-end", "0.01", "--out", str(out)]) == 2
    assert "holds results of an earlier run" in capsys.readouterr().err
    assert (out / "report.md").read_text() == "# an earlier report\n"


def test_out_is_checked_before_computing(tmp_path, monkeypatch, capsys):
    import supercav.jobs.analyze as job

    def never(*a, **k):
        raise AssertionError("computed before --out was checked")

    monkeypatch.setattr(job, "run_analysis", never)
    (tmp_path / "afile").write_text("x")
    assert main(["analyze", str(EXAMPLES / "paper.toml"), "--out", str(tmp_path / "afile")]) == 2
    assert main(["analyze", str(EXAMPLES / "paper.toml"), "--out", str(tmp_path / "afile" / "sub")]) == 2
    err = capsys.readouterr().err.splitlines()
    assert "is a file, not a folder" in err[0] and "cannot be created" in err[1]
    monkeypatch.setattr(os, "access", lambda *a, **k: False)
    assert main(["analyze", str(EXAMPLES / "paper.toml"), "--out", str(tmp_path / "new")]) == 2
    assert "is not writable" in capsys.readouterr().err
    assert not (tmp_path / "new").exists()


def test_errno_errors_are_one_line_naming_the_path(tmp_path, monkeypatch, capsys):
    import supercav.io.report as report

    def denied(an, out):
        raise PermissionError(13, "Permission denied", str(Path(out) / "report.md"))

    monkeypatch.setattr(report, "write_analysis", denied)
    assert main(["analyze", str(EXAMPLES / "paper.toml"), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "report.md" in err and "Permission denied" in err and "Errno" not in err
    assert not (tmp_path / "o").exists()  # created by the run, left empty: removed


def test_identify_json_never_replaces_another_file(tmp_path, capsys):
    other = tmp_path / "results.json"
    other.write_text('{"paper": {}}')
    assert main(["identify", "--json", str(other)]) == 2
    assert "not an output of this command" in capsys.readouterr().err and other.read_text() == '{"paper": {}}'
    mine = tmp_path / "id.json"
    assert main(["identify", "--json", str(mine)]) == 0 and main(["identify", "--json", str(mine)]) == 0


# -- Monte Carlo folders --------------------------------------------------------------------------------------

def test_montecarlo_rerun_needs_resume_or_force(tmp_path, capsys):
    out = str(tmp_path / "mc")
    base = ["montecarlo", MC, "--n", "6", "--seed", "1", "--chunk-size", "3", "--out", out, "--no-figures"]
    assert main(base) == 0
    table = sorted(Path(out).glob("samples.*"))[0].read_bytes()
    capsys.readouterr()
    assert main(base) == 2
    err = capsys.readouterr().err
    assert "holds a Monte Carlo run (seed 1, 6 samples)" in err and "--resume" in err
    assert main(base[:5] + ["2"] + base[6:]) == 2  # another seed: refused too
    assert main(base + ["--resume"]) == 0 and "reused 2" in capsys.readouterr().out
    assert sorted(Path(out).glob("samples.*"))[0].read_bytes() == table
    assert main(base[:5] + ["2"] + base[6:] + ["--force"]) == 0
    assert {s["seed"] for s in _chunk_stamps(Path(out))} == {2}
    assert json.loads((Path(out) / "chunks" / "manifest.json").read_text())["seed"] == 2


def test_two_writers_one_folder_the_second_is_refused(problem, tmp_path):
    """Two runs (seeds 1 and 2) start into one folder at the same time: one writes, the other is refused at once;
    the folder then holds one run only, its manifest and every chunk of the same seed."""
    out = tmp_path / "mc"
    gate, results = threading.Event(), {}
    barrier = threading.Barrier(2)

    def hold(a, b):
        gate.wait(30)  # the writer holds the folder while the other starts

    def writer(seed):
        barrier.wait()
        try:
            results[seed] = run_montecarlo(problem, 8, seed, out=out, chunk_size=4, on_chunk=hold)
        except FolderLocked as exc:
            results[seed] = exc
        finally:
            gate.set()

    threads = [threading.Thread(target=writer, args=(s,)) for s in (1, 2)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(60)
    refused = [s for s, r in results.items() if isinstance(r, FolderLocked)]
    assert len(refused) == 1 and "in use by another supercav run" in str(results[refused[0]])
    assert f"pid {os.getpid()}" in str(results[refused[0]])
    winner = ({1, 2} - set(refused)).pop()
    manifest = json.loads((out / "chunks" / "manifest.json").read_text())
    assert manifest["seed"] == winner and {s["seed"] for s in _chunk_stamps(out)} == {winner}
    assert not (out / LOCK_NAME).exists()


def test_the_command_line_is_refused_while_another_writes(tmp_path, capsys):
    out = tmp_path / "mc"
    held, release = threading.Event(), threading.Event()

    def other():
        with folder_lock(out):
            held.set()
            release.wait(30)

    t = threading.Thread(target=other)
    t.start()
    held.wait(10)
    try:
        assert main(["montecarlo", MC, "--n", "2", "--seed", "1", "--out", str(out), "--no-figures"]) == 2
    finally:
        release.set()
        t.join()
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "in use by another supercav run" in err


def test_a_lock_left_by_a_dead_process_is_taken_over(tmp_path):
    folder = tmp_path / "f"
    folder.mkdir()
    (folder / LOCK_NAME).write_text(json.dumps({"pid": 2**22 + 12345, "host": "h", "time": "t"}))
    with folder_lock(folder):  # its flock died with it
        assert json.loads((folder / LOCK_NAME).read_text())["pid"] == os.getpid()
        with folder_lock(folder):  # re-entrant in the holding thread
            pass
    assert not (folder / LOCK_NAME).exists()


def test_resume_never_reuses_a_foreign_chunk(problem, tmp_path):
    ref = run_montecarlo(problem, 8, 1, chunk_size=4)
    a, b = tmp_path / "a", tmp_path / "b"
    run_montecarlo(problem, 8, 1, out=a, chunk_size=4)
    run_montecarlo(problem, 8, 2, out=b, chunk_size=4)
    name = "chunk-0000000000004-0000000000008.npz"
    shutil.copy(b / "chunks" / name, a / "chunks" / name)  # a seed-2 chunk in the seed-1 folder
    with pytest.warns(ChunkRecomputed, match="another run"):
        res = run_montecarlo(problem, 8, 1, out=a, chunk_size=4, resume=True)
    assert (res.computed, res.reused) == (1, 1) and "another run (seed differs)" in res.recomputed[0]
    for c in ref.columns:
        x, y = np.asarray(ref.columns[c]), np.asarray(res.columns[c])
        assert np.array_equal(x, y) if x.dtype.kind not in "fc" else np.array_equal(x, y, equal_nan=True), c
    assert {s["seed"] for s in _chunk_stamps(a)} == {1}
    # a chunk of another chunking left in the folder is removed, never kept beside the manifest
    (a / "chunks" / "chunk-0000000000000-0000000000003.npz").write_bytes(b"junk")
    run_montecarlo(problem, 8, 1, out=a, chunk_size=4, resume=True)
    assert sorted(p.name for p in (a / "chunks").glob("chunk-*")) == [
        "chunk-0000000000000-0000000000004.npz", name]


# -- progress --------------------------------------------------------------------------------------------------

def test_progress_plain_lines_for_a_stage_and_a_count():
    buf = io.StringIO()
    with Progress(None, stream=buf, every_s=0.5, label="reproduce") as p:
        p.set_stage("identifying")
        time.sleep(1.3)  # the heartbeat writes while the stage runs
    lines = buf.getvalue().splitlines()
    assert lines and all(line.startswith("reproduce: identifying (") and "elapsed" in line for line in lines)
    buf = io.StringIO()
    p = Progress(4, stream=buf, every_s=0.0, label="schedule", unit="stages", heartbeat=False)
    p(2, 4)
    p(4)
    p.close()
    assert "2/4 stages" in buf.getvalue() and "100.0 %" in buf.getvalue().splitlines()[-1]


def test_runner_takes_a_callback_and_prints_nothing_itself(problem, capsys):
    seen = []
    run_montecarlo(problem, 6, 1, chunk_size=2, progress=lambda done, total: seen.append((done, total)))
    assert seen == [(2, 6), (4, 6), (6, 6)]
    run_montecarlo(problem, 4, 1)
    assert capsys.readouterr().err == ""


def test_montecarlo_command_reports_progress_when_not_a_terminal(tmp_path, capsys):
    assert main(["montecarlo", MC, "--n", "3", "--seed", "1", "--out", str(tmp_path / "m"), "--no-figures"]) == 0
    assert "montecarlo: 100.0 % (3/3 samples" in capsys.readouterr().err


def test_output_folder_identity_includes_the_options(tmp_path):
    a = OutputFolder(tmp_path / "x", "simulate", EXAMPLES / "dk2003.toml", {"t_end": 1.0})
    with a:
        (tmp_path / "x" / "report.md").write_text("r")
        a.finish([tmp_path / "x" / "report.md"])
    with pytest.raises(ValueError, match=r"another run \(simulate dk2003.toml t_end 1.0\)"):
        OutputFolder(tmp_path / "x", "simulate", EXAMPLES / "dk2003.toml", {"t_end": 2.0}).check()
    OutputFolder(tmp_path / "x", "simulate", EXAMPLES / "dk2003.toml", {"t_end": 1.0}).check()


@pytest.mark.distributed
def test_ctrl_c_on_a_dask_run_is_one_line(tmp_path):
    """SIGINT to the whole process group (a Ctrl-C in a terminal): the workers ignore it, the command says so on
    one line, keeps its chunks and exits 130 (it printed 71 lines of tracebacks)."""
    pytest.importorskip("distributed")
    import signal
    import subprocess
    import sys

    out = tmp_path / "mc"
    env = dict(os.environ, PYTHONPATH=str(ROOT / "src"))
    # stderr to a file, and the command's own exit awaited (not the end of its pipes): a worker process that is
    # still closing down holds an inherited pipe open after the command has exited, on a loaded machine for
    # minutes (a pipe made communicate() time out with the command long gone)
    log = tmp_path / "stderr.txt"
    with open(log, "w", encoding="utf-8") as fh:
        p = subprocess.Popen([sys.executable, "-m", "supercav", "montecarlo", MC, "--n", "1000000", "--seed", "1",
                              "--workers", "2", "--chunk-size", "100", "--out", str(out), "--no-figures"],
                             stdout=subprocess.DEVNULL, stderr=fh, text=True, env=env, start_new_session=True,
                             # a Ctrl-C reaches a terminal's command with SIGINT at its default, whatever this
                             # test process inherited (an ignored SIGINT would be inherited, and Python keeps it)
                             preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
        try:
            t0 = time.time()
            while time.time() - t0 < 120 and not list((out / "chunks").glob("chunk-*.npz")):
                time.sleep(0.2)
            os.killpg(p.pid, signal.SIGINT)
            try:
                p.wait(timeout=120)
            except subprocess.TimeoutExpired:
                raise AssertionError(f"no exit 120 s after SIGINT (chunks: {len(list((out / 'chunks').glob('*.npz')))}"
                                     f", this process's SIGINT: {signal.getsignal(signal.SIGINT)}): "
                                     f"{log.read_text(encoding='utf-8')[-1500:]}") from None
        finally:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(p.pid, signal.SIGKILL)  # the command if it hangs, and any worker still closing down
    err = log.read_text(encoding="utf-8")
    # the command's own lines: exactly one says it was interrupted (a loaded machine may add a log line of the
    # Dask scheduler, which is not the command's and is not a traceback)
    lines = [ln for ln in err.splitlines() if ln.startswith("supercav:")]
    assert p.returncode == 130 and len(lines) == 1 and lines[0].startswith("supercav: interrupted:"), err[-2000:]
    assert "Traceback" not in err, err[-2000:]


@pytest.mark.parametrize("other, why", [
    ({"seed": 2}, "seed differs"),
    ({"n": 12}, "n differs"),
    ({"sampler": "sobol"}, "digest differs"),
    ({"rename": True}, "index range or row count does not match its name"),
])
def test_a_chunk_of_another_run_is_rejected(problem, tmp_path, other, why):
    import dataclasses

    name = "chunk-0000000000004-0000000000008.npz"
    a, b = tmp_path / "a", tmp_path / "b"
    run_montecarlo(problem, 8, 1, out=a, chunk_size=4)
    if other.get("rename"):
        shutil.copy(a / "chunks" / "chunk-0000000000000-0000000000004.npz", a / "chunks" / name)
    else:
        prob = problem if "sampler" not in other else dataclasses.replace(
            problem, settings=dataclasses.replace(problem.settings, sampler=other["sampler"]))
        run_montecarlo(prob, other.get("n", 8), other.get("seed", 1), out=b, chunk_size=4)
        shutil.copy(b / "chunks" / name, a / "chunks" / name)
    with pytest.warns(ChunkRecomputed, match=name):
        res = run_montecarlo(problem, 8, 1, out=a, chunk_size=4, resume=True)
    assert res.reused == 1 and res.computed == 1 and why in res.recomputed[0]
    assert {(s["seed"], s["n"], s["digest"]) for s in _chunk_stamps(a)} == {(1, 8, problem.digest())}


def _popen(args):
    import subprocess
    import sys

    env = dict(os.environ, PYTHONPATH=str(ROOT / "src"))
    return subprocess.Popen([sys.executable, "-m", "supercav", *args], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=env)


def _wait_for(cond, p, limit=120):
    t0 = time.time()
    while time.time() - t0 < limit and p.poll() is None and not cond():
        time.sleep(0.05)
    assert p.poll() is None, "the command ended before the signal could be sent"


def test_sigterm_ends_like_ctrl_c_and_leaves_no_empty_folder(tmp_path):
    """A SIGTERM (a batch system's or a container's stop) while a command computes: one line, exit 143, and
    the output folder it created is removed again, lock included (a SIGTERM used to kill the process where it
    stood, leaving an empty folder with its lock)."""
    import signal

    out = tmp_path / "sim"
    p = _popen(["simulate", str(EXAMPLES / "dk2003.toml"), "--t-end", "20", "--out", str(out)])
    try:
        _wait_for(out.exists, p)
        time.sleep(0.3)
        p.send_signal(signal.SIGTERM)
        _, err = p.communicate(timeout=120)
    finally:
        if p.poll() is None:
            p.kill()
    lines = [ln for ln in err.splitlines() if ln.startswith("supercav:")]
    assert p.returncode == 143 and lines == ["supercav: terminated (SIGTERM)"], err[-2000:]
    assert "Traceback" not in err and not out.exists()


def test_sigterm_on_a_monte_carlo_run_keeps_its_chunks(tmp_path):
    import signal

    out = tmp_path / "mc"
    p = _popen(["montecarlo", MC, "--n", "1000000", "--seed", "1", "--chunk-size", "100", "--out", str(out),
                "--no-figures"])
    try:
        _wait_for(lambda: bool(list((out / "chunks").glob("chunk-*.npz"))), p)
        p.send_signal(signal.SIGTERM)
        _, err = p.communicate(timeout=120)
    finally:
        if p.poll() is None:
            p.kill()
    assert p.returncode == 143 and "Traceback" not in err, err[-2000:]
    assert [ln for ln in err.splitlines() if ln.startswith("supercav:")][-1].startswith("supercav: interrupted:")
    assert list((out / "chunks").glob("chunk-*.npz"))

"""Fault injection into the Monte Carlo chunk cache (issue 13, items 1 and 2).

A small finished run (``examples/dk2003_montecarlo.toml``, 200 samples in 4 chunks of 50) loses its
table (``samples.parquet``, or ``samples.csv`` without pyarrow) and ``summary.json``; one chunk file is
damaged (truncated, zero length, a flipped byte,
a copy of its neighbour, rewritten with fewer rows, restamped by hand, of another run or format, a folder
in its place) and the run is resumed.  Every fault ends in the uncorrupted run's outputs (the samples table
byte for byte, the same summary) with one warning naming the file and the reason, or in a one-line refusal
(exit 2) naming the file: never a traceback, an internal error or a silently wrong table.

A fresh run (``--force``) into the folder of a finished run that fails (a full disk while it writes its
chunks or its outputs, an interrupt) leaves the finished run's chunks and outputs as they were.
"""

from __future__ import annotations

import errno
import importlib.util
import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from helpers import run
from supercav.montecarlo import chunks as chunk_files

#: End-to-end through the command line, subprocesses or the shipped examples: the fast set is -m 'not slow'.
pytestmark = pytest.mark.slow

#: the per-sample table the run writes: Parquet with pyarrow (the tables extra), CSV without
TABLE = "samples.parquet" if importlib.util.find_spec("pyarrow") else "samples.csv"

ROOT = Path(__file__).resolve().parents[1]
MC = str(ROOT / "examples" / "dk2003_montecarlo.toml")
N, CHUNK = 200, 50
NAMES = [f"chunk-{a:013d}-{min(N, a + CHUNK):013d}.npz" for a in range(0, N, CHUNK)]
VICTIM = NAMES[1]


def mc(out, *extra, seed=1):
    return run(["montecarlo", MC, "--n", str(N), "--seed", str(seed), "--chunk-size", str(CHUNK), "--out", str(out),
                "--no-figures", *extra])


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """A finished run (seed 1) and a finished run of another seed (for foreign chunks)."""
    base = tmp_path_factory.mktemp("faults")
    ref, other = base / "ref", base / "other"
    for out, seed in ((ref, 1), (other, 2)):
        rc, _, err = mc(out, seed=seed)
        assert rc == 0, err
    return ref, other


def _snapshot(folder: Path) -> dict:
    """Every file under ``folder`` (but a staging folder) with its bytes."""
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*"))
            if p.is_file() and chunk_files.STAGING not in p.parts}


# -- the faults -----------------------------------------------------------------------------------------------

def _arrays(p: Path) -> dict:
    with np.load(p) as z:
        return {k: z[k] for k in z.files}


def _restamp(p: Path, arrays: dict, **changes) -> None:
    """Rewrite a chunk with ``arrays`` and a stamp whose checksum matches them (as a careless writer would)."""
    meta = json.loads(str(arrays.pop("__stamp__")))
    meta.update(changes, checksum=chunk_files._digest_arrays(arrays))
    np.savez(p, __stamp__=np.array(json.dumps(meta)), **arrays)


def truncated(p, ctx):
    b = p.read_bytes()
    p.write_bytes(b[:len(b) // 2])


def zero_length(p, ctx):
    p.write_bytes(b"")


def flipped_byte(p, ctx):
    b = bytearray(p.read_bytes())
    b[len(b) // 2] ^= 0x01
    p.write_bytes(bytes(b))


def neighbour_copy(p, ctx):
    shutil.copy(p.parent / NAMES[0], p)


def fewer_rows(p, ctx):  # rewritten with 25 rows instead of 50, the stamp kept
    d = _arrays(p)
    np.savez(p, **{k: (v if k == "__stamp__" else v[:25]) for k, v in d.items()})


def fewer_rows_restamped(p, ctx):  # 25 rows, the stamp's row count and checksum rewritten to match
    d = _arrays(p)
    _restamp(p, {k: (v if k == "__stamp__" else v[:25]) for k, v in d.items()}, rows=25)


def shuffled_indices_restamped(p, ctx):  # the right count, but indices of another chunk
    d = _arrays(p)
    d["index"] = d["index"] - CHUNK
    _restamp(p, d)


def short_column_restamped(p, ctx):  # the index intact, one column cut
    d = _arrays(p)
    d["abscissa"] = d["abscissa"][:25]
    _restamp(p, d)


def stamp_not_a_table(p, ctx):
    d = _arrays(p)
    d["__stamp__"] = np.array("[1, 2]")
    np.savez(p, **d)


def another_format(p, ctx):
    d = _arrays(p)
    del d["__stamp__"]
    np.savez(p, **d)


def pickled_column(p, ctx):
    d = _arrays(p)
    d["reason"] = np.array([object()] * CHUNK, dtype=object)
    np.savez(p, **d)


def another_run(p, ctx):
    shutil.copy(ctx["other"] / "chunks" / p.name, p)


def not_a_zip(p, ctx):
    p.write_text("not a chunk")


RECOMPUTED = {  # fault -> a word of the reason the warning gives
    "truncated to half": (truncated, "unreadable"),
    "zero length": (zero_length, "zero length"),
    "one flipped byte": (flipped_byte, "unreadable"),
    "a copy of its neighbour": (neighbour_copy, "index range"),
    "rewritten with fewer rows": (fewer_rows, "checksum"),
    "fewer rows, restamped": (fewer_rows_restamped, "row count"),
    "indices of another chunk, restamped": (shuffled_indices_restamped, "sample indices"),
    "a short column, restamped": (short_column_restamped, "abscissa"),
    "a stamp that is not a table": (stamp_not_a_table, "not a table"),
    "another format": (another_format, "no stamp"),
    "a pickled column": (pickled_column, "unreadable"),
    "a chunk of another run": (another_run, "seed differs"),
    "not a zip file": (not_a_zip, "unreadable"),
}


def _damaged_copy(runs, tmp_path) -> Path:
    ref, _ = runs
    d = tmp_path / "run"
    shutil.copytree(ref, d)
    (d / TABLE).unlink()
    (d / "summary.json").unlink()
    return d


@pytest.mark.parametrize("fault", list(RECOMPUTED))
def test_a_bad_chunk_is_recomputed_with_one_warning(runs, tmp_path, fault):
    ref, other = runs
    d = _damaged_copy(runs, tmp_path)
    damage, why = RECOMPUTED[fault]
    damage(d / "chunks" / VICTIM, {"other": other})
    rc, out, err = mc(d, "--resume")
    assert rc == 0, err
    assert "Traceback" not in err and "internal error" not in err
    warned = [ln for ln in err.splitlines() if "warning" in ln]
    assert len(warned) == 1 and VICTIM in warned[0] and why in warned[0] and "recomputed" in warned[0], err
    assert "computed 1 chunk(s), reused 3" in out
    # the uncorrupted run's outputs: the table byte for byte, the same summary
    assert (d / TABLE).read_bytes() == (ref / TABLE).read_bytes()
    assert json.loads((d / "summary.json").read_text()) == json.loads((ref / "summary.json").read_text())
    # and the chunk is good again: a second resume reuses all four
    (d / TABLE).unlink()
    rc, out, err = mc(d, "--resume")
    assert rc == 0 and "computed 0 chunk(s), reused 4" in out and "warning" not in err


def test_a_flipped_byte_anywhere_is_caught_or_harmless(runs, tmp_path):
    """One flipped bit at 24 places spread over the file (zip headers, the stamp, the columns, the central
    directory): the chunk is recomputed with a warning, or, where the flip leaves its content intact (a zip
    timestamp), reused after its checksum has confirmed the content.  The table is right either way."""
    ref, _ = runs
    size = (ref / "chunks" / VICTIM).stat().st_size
    outcomes = set()
    for k, pos in enumerate(np.linspace(0, size - 1, 24).astype(int)):
        d = _damaged_copy(runs, tmp_path / str(k))
        p = d / "chunks" / VICTIM
        b = bytearray(p.read_bytes())
        b[pos] ^= 0x10
        p.write_bytes(bytes(b))
        rc, out, err = mc(d, "--resume")
        assert rc == 0 and "Traceback" not in err and "internal error" not in err, (pos, err)
        warned = [ln for ln in err.splitlines() if "warning" in ln]
        assert (len(warned) == 1 and VICTIM in warned[0] and "computed 1 chunk(s), reused 3" in out) or \
            (not warned and "computed 0 chunk(s), reused 4" in out), (pos, err, out)
        outcomes.add(bool(warned))
        assert (d / TABLE).read_bytes() == (ref / TABLE).read_bytes(), pos
        shutil.rmtree(tmp_path / str(k))
    assert True in outcomes  # most flips are caught (the few harmless ones are reused)


def test_every_damaged_chunk_is_named_and_recomputed(runs, tmp_path):
    ref, other = runs
    d = _damaged_copy(runs, tmp_path)
    truncated(d / "chunks" / NAMES[0], {})
    another_run(d / "chunks" / NAMES[2], {"other": other})
    fewer_rows(d / "chunks" / NAMES[3], {})
    rc, out, err = mc(d, "--resume")
    assert rc == 0 and "computed 3 chunk(s), reused 1" in out
    warned = [ln for ln in err.splitlines() if "warning" in ln]
    assert [n for n in NAMES if any(n in w for w in warned)] == [NAMES[0], NAMES[2], NAMES[3]]
    assert (d / TABLE).read_bytes() == (ref / TABLE).read_bytes()


def test_a_folder_named_like_a_chunk_is_refused_before_any_work(runs, tmp_path):
    d = _damaged_copy(runs, tmp_path)
    last = d / "chunks" / NAMES[-1]
    last.unlink()
    last.mkdir()
    (last / "notes.txt").write_text("a user's file")
    (d / "chunks" / NAMES[0]).unlink()
    rc, _, err = mc(d, "--resume")
    lines = err.strip().splitlines()
    errors = [ln for ln in lines if "error" in ln]
    assert rc == 2 and len(errors) == 1 and NAMES[-1] in errors[0] and "folder" in errors[0], err
    assert not (d / "chunks" / NAMES[0]).exists()  # refused before any chunk was computed
    assert (last / "notes.txt").read_text() == "a user's file"  # not removed: supercav did not write it


@pytest.mark.parametrize("damage", ["garbage", "a list", "a folder"])
def test_a_bad_manifest_is_a_one_line_refusal(runs, tmp_path, damage):
    d = _damaged_copy(runs, tmp_path)
    m = d / "chunks" / "manifest.json"
    if damage == "garbage":
        m.write_bytes(b"\x00\xff{")
    elif damage == "a list":
        m.write_text("[1, 2]")
    else:
        m.unlink()
        m.mkdir()
    rc, _, err = mc(d, "--resume")
    errors = [ln for ln in err.splitlines() if "error" in ln]
    assert rc == 2 and len(errors) == 1 and "manifest.json" in errors[0], err


def test_the_library_warns_and_records_the_reason(runs, tmp_path):
    from supercav.io.loading import load_problem
    from supercav.montecarlo.runner import run_montecarlo

    d = _damaged_copy(runs, tmp_path)
    zero_length(d / "chunks" / VICTIM, {})
    _, prob = load_problem(MC)
    with pytest.warns(chunk_files.ChunkRecomputed, match=VICTIM):
        res = run_montecarlo(prob, N, 1, out=d, chunk_size=CHUNK, resume=True)
    assert (res.computed, res.reused) == (1, 3) and res.recomputed == (f"{VICTIM}: empty (zero length)",)
    assert np.array_equal(res.columns["index"], np.arange(N))


# -- a failed fresh run leaves the previous run intact (item 2) -------------------------------------------------

def _disk_full(*args, **kwargs):
    raise OSError(errno.ENOSPC, "No space left on device")


def _fail_on_second(func, exc):
    calls = []

    def wrapper(*args, **kwargs):
        calls.append(1)
        if len(calls) == 2:
            raise exc
        return func(*args, **kwargs)
    return wrapper


@pytest.mark.parametrize("where", ["a chunk file", "the table", "the figures", "an interrupt"])
def test_a_failed_fresh_run_leaves_the_finished_run_intact(runs, tmp_path, monkeypatch, where):
    import supercav.io.plotting_montecarlo as plotting
    import supercav.io.tables as tables
    import supercav.montecarlo.runner as runner

    ref, _ = runs
    d = tmp_path / "run"
    shutil.copytree(ref, d)
    before = _snapshot(d)
    extra = ["--no-figures"]
    if where == "a chunk file":  # the disk fills up while the new run writes its second chunk
        monkeypatch.setattr(runner, "save_chunk", _fail_on_second(runner.save_chunk, OSError(errno.ENOSPC, "No space "
                                                                                              "left on device")))
    elif where == "the table":  # ... after every chunk, while the table is written
        monkeypatch.setattr(tables, "write_table", _disk_full)
    elif where == "the figures":  # ... after the table and the summary, while the figures are drawn
        monkeypatch.setattr(plotting, "write_figures", _disk_full)
        extra = []
    else:
        monkeypatch.setattr(runner, "evaluate_chunk", _fail_on_second(runner.evaluate_chunk, KeyboardInterrupt()))
    rc, _, err = run(["montecarlo", MC, "--n", str(N), "--seed", "3", "--chunk-size", str(CHUNK), "--out", str(d),
                      "--force", *extra])
    assert rc == (130 if where == "an interrupt" else 2), err
    last = err.strip().splitlines()[-1]
    assert ("untouched" in last) if where == "an interrupt" else ("No space left on device" in last), err
    assert _snapshot(d) == before  # the finished run's chunks, manifest, table, summary and record, byte for byte

    # the failed run is completed by --resume from its own chunks (the --force it was started with holds: no
    # second --force, which --resume refuses), and then replaces the finished run
    monkeypatch.undo()
    rc, out, err = run(["montecarlo", MC, "--n", str(N), "--seed", "3", "--chunk-size", str(CHUNK), "--out", str(d),
                        "--resume", "--no-figures"])
    assert rc == 0, err
    kept = 4 if where in ("the table", "the figures") else 1
    assert f"reused {kept}" in out
    assert not (d / chunk_files.STAGING).exists() and not list(d.glob(".chunks-old-*"))
    stamps = set()
    for name in NAMES:
        with np.load(d / "chunks" / name) as z:
            stamps.add(json.loads(str(z["__stamp__"]))["seed"])
    assert stamps == {3} and sorted(p.name for p in (d / "chunks").iterdir()) == sorted(NAMES + ["manifest.json"])
    clean = tmp_path / "clean"
    assert run(["montecarlo", MC, "--n", str(N), "--seed", "3", "--chunk-size", str(CHUNK), "--out", str(clean),
                "--no-figures"])[0] == 0
    assert (d / TABLE).read_bytes() == (clean / TABLE).read_bytes()


def test_a_fresh_run_replaces_the_previous_chunks_only_when_done(runs, tmp_path):
    """The library: a fresh run into a folder of another run writes beside it and promotes its chunks at the end;
    files in the old chunk folder that supercav did not write are kept (hidden) with a warning."""
    from supercav.io.loading import load_problem
    from supercav.montecarlo.runner import run_montecarlo

    ref, _ = runs
    d = tmp_path / "run"
    shutil.copytree(ref, d)
    (d / "chunks" / "notes.txt").write_text("mine")
    _, prob = load_problem(MC)
    seen = []

    def during(a, b):
        seen.append(sorted(p.name for p in (d / "chunks").glob("chunk-*")))

    with pytest.warns(UserWarning, match="notes.txt"):
        res = run_montecarlo(prob, N, 4, out=d, chunk_size=CHUNK, on_chunk=during, keep_columns=False)
    assert all(s == NAMES for s in seen)  # the old chunks stayed in place while the new run computed
    assert res.folder == d / "chunks" and len(res.columns["index"]) == N
    assert not (d / chunk_files.STAGING).exists()
    old = list(d.glob(".chunks-old-*"))
    assert len(old) == 1 and [p.name for p in old[0].iterdir()] == ["notes.txt"]


def test_a_stale_staging_folder_never_replaces_a_resumed_run(runs, tmp_path, monkeypatch):
    """A failed fresh run of seed 3 leaves its partial chunks in the staging folder; resuming the finished seed-1
    run in place afterwards keeps the seed-1 chunks (the stale staging folder is not promoted)."""
    import supercav.montecarlo.runner as runner

    ref, _ = runs
    d = tmp_path / "run"
    shutil.copytree(ref, d)
    monkeypatch.setattr(runner, "save_chunk", _fail_on_second(runner.save_chunk, OSError(errno.ENOSPC, "full")))
    assert run(["montecarlo", MC, "--n", str(N), "--seed", "3", "--chunk-size", str(CHUNK), "--out", str(d),
                "--force", "--no-figures"])[0] == 2
    monkeypatch.undo()
    assert (d / chunk_files.STAGING).is_dir()
    (d / TABLE).unlink()
    (d / "chunks" / VICTIM).unlink()
    rc, out, err = mc(d, "--resume")
    assert rc == 0 and "computed 1 chunk(s), reused 3" in out, err
    for name in NAMES:
        with np.load(d / "chunks" / name) as z:
            assert json.loads(str(z["__stamp__"]))["seed"] == 1
    assert (d / TABLE).read_bytes() == (ref / TABLE).read_bytes()


@pytest.mark.parametrize("case", ["a pipe named like a chunk", "chunks is a file", "the staging name is a file"])
def test_what_supercav_did_not_write_is_refused_on_one_line(runs, tmp_path, case):
    import os

    d = _damaged_copy(runs, tmp_path)
    extra = ["--resume"]
    if case == "a pipe named like a chunk":  # reading it would block for ever
        (d / "chunks" / VICTIM).unlink()
        os.mkfifo(d / "chunks" / VICTIM)
        named = VICTIM
    elif case == "chunks is a file":
        shutil.rmtree(d / "chunks")
        (d / "chunks").write_text("mine")
        named = "chunks"
    else:
        (d / chunk_files.STAGING).write_text("mine")
        extra, named = ["--force"], chunk_files.STAGING
    rc, _, err = mc(d, *extra)
    errors = [ln for ln in err.splitlines() if "error" in ln]
    assert rc == 2 and len(errors) == 1 and named in errors[0] and "did not write it" in errors[0], err

"""The chunk files of a Monte Carlo run: written stamped, checked before reuse, replaced only after success.

A run's output folder ``OUT`` holds its chunk files in ``OUT/chunks/chunk-<start>-<stop>.npz`` beside a
``manifest.json`` that names the run (problem digest, n, seed, chunk size).  Every chunk file carries its
stamp (:func:`save_chunk`): the run's identity (format, problem digest, seed, n), its bounds
``start, stop``, its row count and a SHA-256 checksum of its content.  :func:`load_chunk` reuses a file
only when all of these hold *and* every column has one row per sample and the ``index`` column is exactly
``start..stop-1`` (so that the chunks of a run hold every sample index exactly once); a file that fails
any check (truncated, zero length, a flipped byte, a copy of its neighbour, rewritten with fewer rows, of
another run or format, not a file) is reported with the reason and recomputed, never reused and never a
traceback.  A folder named like a chunk (which this package never writes) is refused before any work
(:func:`prepare_folder`): it is not removed, since supercav did not write it.

A fresh run (no ``resume``) into a folder that holds chunk files does not touch them: it writes into the
staging folder ``OUT/.chunks-new`` (:data:`STAGING`), and :func:`promote` moves it into place once the run
has succeeded (the runner at its end, or the command line after the final outputs are written).  A run
that fails or is interrupted leaves the previous run's chunks, and its outputs, as they were; its own
finished chunks stay in the staging folder, where ``resume`` finds them (by their manifest).
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import shutil
import tempfile
import warnings
from pathlib import Path

import numpy as np

from supercav._atomic import atomic_path, atomic_write_text
from supercav._validate import brief

__all__ = ["CHUNK_FORMAT", "MANIFEST_FORMAT", "CHUNKS", "STAGING", "ChunkRecomputed", "chunk_bounds", "chunk_path",
           "save_chunk", "load_chunk", "manifest", "choose_folder", "prepare_folder", "promote", "StoredColumns"]

#: Format stamp of the chunk files (a chunk of another format is recomputed).
CHUNK_FORMAT = "supercav-montecarlo-chunk/2"
#: Format stamp of the manifest.
MANIFEST_FORMAT = "supercav-montecarlo-chunks/2"
#: The chunk folder of a run, inside its output folder.
CHUNKS = "chunks"
#: Where a fresh run writes while the folder still holds the chunks of a previous run (:func:`promote`).
STAGING = ".chunks-new"
#: The chunk files found unusable that are named one by one in warnings (the rest are counted in one more).
WARN_FIRST = 10

_CHUNK_NAME = re.compile(r"chunk-(\d+)-(\d+)\.npz")
#: Temporary files of :func:`supercav._atomic.atomic_path` in a chunk folder.
_TEMP_NAME = re.compile(r"\.(chunk-\d+-\d+|manifest)-.+")


class ChunkRecomputed(UserWarning):
    """A chunk file found on ``resume`` could not be reused (the message names it and the reason)."""


def chunk_bounds(n: int, chunk_size: int):
    """``(start, stop)`` pairs covering ``0..n-1``, generated lazily (any ``n`` starts at once)."""
    for a in range(0, n, chunk_size):
        yield a, min(n, a + chunk_size)


def chunk_path(folder: Path, a: int, b: int) -> Path:
    """The file of the chunk ``a..b-1`` in ``folder``."""
    return Path(folder) / f"chunk-{a:013d}-{b:013d}.npz"


def _digest_arrays(arrays: dict) -> str:
    h = hashlib.sha256()
    for k in sorted(arrays):
        v = np.ascontiguousarray(arrays[k])
        h.update(k.encode())
        h.update(str(v.dtype).encode())
        h.update(v.tobytes())
    return h.hexdigest()


def save_chunk(path: Path, cols: dict, stamp: dict) -> None:
    """Write one chunk's columns atomically with its stamp (``stamp`` holds the run identity and the bounds)."""
    arrays = {k: (np.array([str(s) for s in v], dtype=str) if v.dtype == object else v) for k, v in cols.items()}
    meta = dict(stamp, rows=int(len(cols["index"])), checksum=_digest_arrays(arrays))
    if path.is_dir():
        raise ValueError(f"cannot write the chunk file {path}: a folder of that name is in the way; remove it")
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as fh:
            np.savez(fh, __stamp__=np.array(json.dumps(meta, sort_keys=True)), **arrays)


def load_chunk(path: Path, names, stamp: dict, a: int, b: int):
    """The columns of a chunk file, or ``(None, why)`` when it cannot be reused (any defect: never raises but
    for an interrupt)."""
    try:
        return _load_chunk(path, names, stamp, a, b)
    except (KeyboardInterrupt, SystemExit):
        raise
    except BaseException as exc:  # noqa: BLE001 - the file is untrusted data: whatever fails, it is not reused
        return None, f"unreadable ({type(exc).__name__})"


def _load_chunk(path: Path, names, stamp: dict, a: int, b: int):
    if not path.is_file():
        return None, "not a file"
    if path.stat().st_size == 0:
        return None, "empty (zero length)"
    with np.load(path, allow_pickle=False) as z:
        if "__stamp__" not in z.files:
            return None, "no stamp (another format)"
        meta = json.loads(str(z["__stamp__"]))
        if not isinstance(meta, dict):
            return None, "its stamp is not a table"
        for k, v in stamp.items():
            if meta.get(k) != v:
                return None, f"it belongs to another run ({k} differs)"
        if (meta.get("start"), meta.get("stop"), meta.get("rows")) != (a, b, b - a):
            return None, (f"its index range or row count does not match its name (its stamp: samples "
                          f"{brief(meta.get('start'))} to {brief(meta.get('stop'))}, {brief(meta.get('rows'))} "
                          f"rows; its name: {a} to {b}, {b - a} rows)")
        missing = [c for c in names if c not in z.files]
        if missing:
            return None, f"columns {missing[:3]} are missing"
        arrays = {c: z[c] for c in names}
    if _digest_arrays(arrays) != meta.get("checksum"):
        return None, "its checksum does not match its content"
    for c in names:
        v = arrays[c]
        if v.shape != (b - a,) or v.dtype.kind not in "biufU":
            return None, f"its column {c!r} holds {v.shape} values of {v.dtype}, not one number per sample"
    if not np.array_equal(arrays["index"], np.arange(a, b)):
        return None, "its sample indices are not its range"
    return {c: (arrays[c].astype(object) if arrays[c].dtype.kind == "U" else arrays[c]) for c in names}, ""


def manifest(problem, n, seed, chunk_size) -> dict:
    """The manifest of a run: what a resumed run must match."""
    return {"format": MANIFEST_FORMAT, "digest": problem.digest(), "n": n, "seed": seed, "chunk_size": chunk_size}


def _read_manifest(folder: Path):
    """The manifest in ``folder`` as a dict, ``None`` when there is none, ``False`` when it is unreadable."""
    mpath = folder / "manifest.json"
    if not (mpath.exists() or mpath.is_symlink()):
        return None
    try:
        old = json.loads(mpath.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return False
    return old if isinstance(old, dict) else False


def _holds_entries(folder: Path) -> bool:
    try:
        return folder.is_dir() and any(True for _ in folder.iterdir())
    except OSError:
        return True


def choose_folder(out: Path, man: dict, resume: bool) -> Path:
    """The chunk folder of a run into ``out``: ``out/chunks``, or the staging folder :data:`STAGING` for a fresh
    run while ``out/chunks`` holds a previous run's files (and for a resumed run whose own chunks are there)."""
    chunks, staging = out / CHUNKS, out / STAGING
    if resume:
        if _read_manifest(chunks) != man and _read_manifest(staging) == man:
            return staging  # a fresh run into a folder of another run, interrupted: its chunks are here
        return chunks
    if staging.is_dir() and not staging.is_symlink():
        shutil.rmtree(staging)  # what a fresh run abandoned (written by supercav, never a user's)
    elif staging.exists() or staging.is_symlink():
        raise ValueError(f"{staging} is in the way of the chunk files: it is a file, and supercav did not write it; "
                         "remove it or use another --out")
    return staging if _holds_entries(chunks) else chunks


def prepare_folder(folder: Path, man: dict, resume: bool) -> None:
    """Check the manifest of a resumed run and the chunk names (a folder named like a chunk is refused); remove
    the chunk files that are not of this run's chunking and the temporary files of a writer that was killed;
    write this run's manifest.  Called with the folder locked, before any work."""
    if (folder.exists() or folder.is_symlink()) and not folder.is_dir():
        raise ValueError(f"{folder} is a file, not a folder of chunk files: supercav did not write it; remove it or "
                         "use another --out")
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ValueError(f"cannot create the output folder {folder}: {exc.strerror or exc}") from None
    mpath = folder / "manifest.json"
    if resume:
        old = _read_manifest(folder)
        if old is False:
            raise ValueError(f"cannot resume: {mpath} is unreadable or not a manifest of supercav montecarlo; "
                             "use another --out or run without --resume")
        diff = [k for k in man if old is not None and old.get(k) != man[k]]
        if diff:
            raise ValueError(f"cannot resume: the chunks in {folder} belong to another run (different "
                             f"{', '.join(diff)}); use another --out or run without --resume")
    n, cs = man["n"], man["chunk_size"]
    for f in folder.iterdir():
        if _TEMP_NAME.fullmatch(f.name) and f.is_file() and not f.is_symlink():
            f.unlink()  # the half-written file of a writer that was killed (the folder is locked: none writes now)
            continue
        m = _CHUNK_NAME.fullmatch(f.name)
        if m is None:
            continue
        if f.is_dir() or not (f.is_file() or f.is_symlink()):
            what = "a folder" if f.is_dir() else "not a regular file"
            raise ValueError(f"{f} is named like a chunk file but is {what}: supercav did not write it and does not "
                             "remove it; remove it or use another --out")
        a, b = int(m.group(1)), int(m.group(2))
        if not resume or a % cs or b != min(n, a + cs) or a >= n:
            f.unlink()  # a chunk of another run (or chunking) never stays beside this run's manifest
    if mpath.is_dir():
        raise ValueError(f"{mpath} is a folder: supercav did not write it; remove it or use another --out")
    atomic_write_text(mpath, json.dumps(man, indent=2) + "\n")


def _remove_ours(folder: Path) -> list:
    """Remove the files of a chunk folder that supercav writes, then the folder; the names left (not ours)."""
    left = []
    for f in folder.iterdir():
        if f.is_file() and (_CHUNK_NAME.fullmatch(f.name) or _TEMP_NAME.fullmatch(f.name)
                            or f.name == "manifest.json"):
            f.unlink()
        else:
            left.append(f.name)
    if not left:
        folder.rmdir()
    return left


def promote(folder) -> Path:
    """Move the chunk folder of a finished run into place as ``OUT/chunks`` when it is the staging folder
    :data:`STAGING` (a fresh run written beside a previous one), removing the previous chunk files (only the
    files supercav writes: a folder holding others is kept, hidden, with a warning).  A run that wrote into
    ``OUT/chunks`` itself is left as it is.  Returns the chunk folder."""
    folder = Path(folder)
    out = folder.parent
    chunks, staging = out / CHUNKS, out / STAGING
    if folder.name != STAGING or not staging.is_dir():
        return folder
    old = None
    if chunks.exists() or chunks.is_symlink():
        old = Path(tempfile.mkdtemp(prefix=".chunks-old-", dir=out))
        old.rmdir()
        os.replace(chunks, old)
    os.replace(staging, chunks)
    if old is not None:
        left = _remove_ours(old) if old.is_dir() and not old.is_symlink() else None
        if left is None:
            old.unlink()
        elif left:
            warnings.warn(f"the previous chunk folder holds files that supercav did not write ({', '.join(left[:3])}"
                          f"{', ...' if len(left) > 3 else ''}): kept in {old}", UserWarning, stacklevel=2)
    return chunks


class StoredColumns:
    """The table of a run kept on disk: ``columns[name]`` reads one column back from every chunk file."""

    def __init__(self, folder: Path, n: int, chunk_size: int, names):
        self.folder, self.n, self.chunk_size, self.names = Path(folder), n, chunk_size, tuple(names)

    def __contains__(self, name) -> bool:
        return name in self.names

    def __iter__(self):
        return iter(self.names)

    def keys(self):
        return self.names

    def chunks(self):
        """The chunk tables in order, one at a time."""
        for a, b in chunk_bounds(self.n, self.chunk_size):
            with np.load(chunk_path(self.folder, a, b), allow_pickle=False) as z:
                yield {c: (z[c].astype(object) if z[c].dtype.kind == "U" else z[c]) for c in self.names}

    def __getitem__(self, name):
        if name not in self.names:
            raise KeyError(name)
        parts = []
        for a, b in chunk_bounds(self.n, self.chunk_size):
            with np.load(chunk_path(self.folder, a, b), allow_pickle=False) as z:
                v = z[name]
                parts.append(v.astype(object) if v.dtype.kind == "U" else v)
        return np.concatenate(parts)

    def items(self):
        return ((k, self[k]) for k in self.names)

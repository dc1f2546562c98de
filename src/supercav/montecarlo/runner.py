"""Chunked execution: in process or on dask.distributed, with checked chunk files, resume and progress.

Samples ``0..n-1`` are cut into chunks of ``chunk_size`` (generated lazily: a run of any size starts at
once); each chunk is evaluated by :func:`supercav.montecarlo.evaluate.evaluate_chunk` and, when an
output folder is given, written at once (atomically) to ``OUT/chunks/chunk-<start>-<stop>.npz`` beside a
``manifest.json`` that names the run (problem digest, n, seed, chunk size).  Every chunk file carries its
stamp: the run's identity, its sample index range, its row count and a SHA-256 checksum of its content.
A run with ``resume=True`` reuses the chunk files whose stamp matches this run and whose content is
intact, and recomputes every other one (truncated, corrupted, foreign, short, duplicated): a chunk is
never reused on trust.  While a run writes, its folder is locked (:func:`supercav._atomic.folder_lock`:
a second writer is refused at once); a run without ``resume`` first removes the chunk files it finds, and a
resumed run removes those whose names are not of its chunking, so that the folder never holds chunks of
another run beside its manifest.  A Ctrl-C (``KeyboardInterrupt``) stops after closing the cluster, and every
chunk finished before it stays on disk.

Since a sample's values and results depend only on the seed and its index, the assembled table is
identical bit for bit whatever the chunk size, the worker count or the order in which chunks complete.
With ``keep_columns=False`` (an output folder needed) the results stay on disk: memory is bounded by the
chunk size, and :attr:`RunResult.columns` reads a column back from the chunk files when asked.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import logging
import os
import re
import signal
import threading
import time
import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from supercav._atomic import atomic_path, atomic_write_text, folder_lock
from supercav._progress import Progress
from supercav.montecarlo.evaluate import evaluate_chunk
from supercav.montecarlo.problem import MonteCarloProblem, record_columns
from supercav.uncertainty import check_seed

__all__ = ["Progress", "RunResult", "StoredColumns", "run_montecarlo", "chunk_bounds", "SCHEDULER_TIMEOUT_S",
           "CHUNK_FORMAT", "MAX_SAMPLES"]

#: Time a ``--scheduler`` address gets to answer before the run is refused [s].
SCHEDULER_TIMEOUT_S = 5.0
#: Format stamp of the chunk files (a chunk of another format is recomputed).
CHUNK_FORMAT = "supercav-montecarlo-chunk/2"
#: Largest run: 10^12 samples (at about 30 us per sample a year of one core).
MAX_SAMPLES = 10**12

_CHUNK_DIR = "chunks"


def chunk_bounds(n: int, chunk_size: int):
    """``(start, stop)`` pairs covering ``0..n-1``, generated lazily."""
    for a in range(0, n, chunk_size):
        yield a, min(n, a + chunk_size)


def _chunk_path(folder: Path, a: int, b: int) -> Path:
    return folder / f"chunk-{a:013d}-{b:013d}.npz"


def _digest_arrays(arrays: dict) -> str:
    h = hashlib.sha256()
    for k in sorted(arrays):
        v = np.ascontiguousarray(arrays[k])
        h.update(k.encode())
        h.update(str(v.dtype).encode())
        h.update(v.tobytes())
    return h.hexdigest()


def _save_chunk(path: Path, cols: dict, stamp: dict) -> None:
    arrays = {k: (np.array([str(s) for s in v], dtype=str) if v.dtype == object else v) for k, v in cols.items()}
    meta = dict(stamp, rows=int(len(cols["index"])), checksum=_digest_arrays(arrays))
    if path.is_dir():
        raise ValueError(f"cannot write the chunk file {path}: a folder of that name is in the way")
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as fh:
            np.savez(fh, __stamp__=np.array(json.dumps(meta, sort_keys=True)), **arrays)


def _load_chunk(path: Path, names, stamp: dict, a: int, b: int):
    """The columns of a chunk file, or ``(None, why)`` when it cannot be reused."""
    try:
        if not path.is_file():
            return None, "not a file"
        with np.load(path, allow_pickle=False) as z:
            if "__stamp__" not in z.files:
                return None, "no stamp (another format)"
            meta = json.loads(str(z["__stamp__"]))
            for k, v in stamp.items():
                if meta.get(k) != v:
                    return None, f"it belongs to another run ({k} differs)"
            if (meta.get("start"), meta.get("stop")) != (a, b) or meta.get("rows") != b - a:
                return None, "its index range or row count does not match its name"
            missing = [c for c in names if c not in z.files]
            if missing:
                return None, f"columns {missing[:3]} are missing"
            arrays = {c: z[c] for c in names}
    except (OSError, ValueError, EOFError, zipfile.BadZipFile, json.JSONDecodeError, KeyError) as exc:
        return None, f"unreadable ({type(exc).__name__})"
    if _digest_arrays(arrays) != meta.get("checksum"):
        return None, "its checksum does not match its content"
    idx = arrays["index"]
    if idx.shape != (b - a,) or not np.array_equal(idx, np.arange(a, b)):
        return None, "its sample indices are not its range"
    return {c: (arrays[c].astype(object) if arrays[c].dtype.kind == "U" else arrays[c]) for c in names}, ""


@dataclass(frozen=True)
class RunResult:
    """A finished run.

    Attributes
    ----------
    columns : dict or StoredColumns
        The per-sample table, ``{column: ndarray (n,)}`` in record order (read from the chunk files on
        demand with ``keep_columns=False``).
    n, seed, chunk_size : int
    computed, reused : int
        Chunks computed by this call and chunks reused from a previous run (``resume``).
    recomputed : tuple of str
        Chunk files found but not reused, each with the reason.
    elapsed_s : float
        Wall time of this call [s].
    folder : Path or None
        The chunk folder.
    """

    columns: object
    n: int
    seed: int
    chunk_size: int
    computed: int
    reused: int
    elapsed_s: float
    recomputed: tuple = ()
    folder: Path | None = None


class _Counter:
    """The ``progress`` argument of :func:`run_montecarlo` as ``update(k)`` / ``close()``."""

    def __init__(self, progress, n):
        self.progress, self.n, self.done = progress, n, 0

    def update(self, k):
        self.done += k
        if self.progress is None:
            return
        if hasattr(self.progress, "update"):
            self.progress.update(k)
        else:
            self.progress(self.done, self.n)

    def close(self):
        if hasattr(self.progress, "close"):
            self.progress.close()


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
            with np.load(_chunk_path(self.folder, a, b), allow_pickle=False) as z:
                yield {c: (z[c].astype(object) if z[c].dtype.kind == "U" else z[c]) for c in self.names}

    def __getitem__(self, name):
        if name not in self.names:
            raise KeyError(name)
        parts = []
        for a, b in chunk_bounds(self.n, self.chunk_size):
            with np.load(_chunk_path(self.folder, a, b), allow_pickle=False) as z:
                v = z[name]
                parts.append(v.astype(object) if v.dtype.kind == "U" else v)
        return np.concatenate(parts)

    def items(self):
        return ((k, self[k]) for k in self.names)


def _manifest(problem, n, seed, chunk_size) -> dict:
    return {"format": "supercav-montecarlo-chunks/2", "digest": problem.digest(), "n": n, "seed": seed,
            "chunk_size": chunk_size}


_CHUNK_NAME = re.compile(r"chunk-(\d+)-(\d+)\.npz")


def _prepare_folder(folder: Path, manifest: dict, resume: bool) -> None:
    """Check the manifest of a resumed run; remove the chunk files that are not of this run's chunking (all of
    them without ``resume``); write this run's manifest.  Called with the folder locked."""
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ValueError(f"cannot create the output folder {folder}: {exc.strerror or exc}") from None
    mpath = folder / "manifest.json"
    if resume and mpath.exists():
        try:
            old = json.loads(mpath.read_text(encoding="utf-8"))
        except (OSError, json.JSONDecodeError, UnicodeDecodeError) as exc:
            raise ValueError(f"cannot resume: {mpath} is unreadable ({type(exc).__name__})") from None
        if not isinstance(old, dict):
            raise ValueError(f"cannot resume: {mpath} is not a manifest of supercav montecarlo")
        diff = [k for k in manifest if old.get(k) != manifest[k]]
        if diff:
            raise ValueError(f"cannot resume: the chunks in {folder} belong to another run (different "
                             f"{', '.join(diff)}); use another --out or run without --resume")
    n, cs = manifest["n"], manifest["chunk_size"]
    for f in folder.iterdir():
        m = _CHUNK_NAME.fullmatch(f.name)
        if m is None or not f.is_file():
            continue
        a, b = int(m.group(1)), int(m.group(2))
        if not resume or a % cs or b != min(n, a + cs) or a >= n:
            f.unlink()  # a chunk of another run (or chunking) never stays beside this run's manifest
    atomic_write_text(mpath, json.dumps(manifest, indent=2) + "\n")


#: The dask configuration variable of the worker processes' log level.
_WORKER_LOG = "DASK_LOGGING__DISTRIBUTED"


def _client(workers: int, scheduler: str | None):
    try:
        from distributed import Client, LocalCluster
    except ImportError:
        raise ValueError("--workers > 1 and --scheduler need dask.distributed: "
                         "pip install 'supercav[distributed]'") from None
    if scheduler:
        try:
            return Client(scheduler, timeout=f"{SCHEDULER_TIMEOUT_S}s"), None
        except (OSError, TimeoutError, ValueError) as exc:
            raise ValueError(f"the Dask scheduler at {scheduler!r} did not answer within {SCHEDULER_TIMEOUT_S:g} s "
                             f"({type(exc).__name__}); no work was started") from None
    # The worker processes are started with SIGINT ignored (they inherit it): a Ctrl-C in the terminal reaches
    # the whole process group, and only this process should see it (it then closes the cluster) instead of
    # every worker printing its own traceback.
    # Their log is kept to errors (the environment they start with): a task cancelled by an interrupt is
    # not worth a warning of its own.
    main = threading.current_thread() is threading.main_thread()
    old = signal.signal(signal.SIGINT, signal.SIG_IGN) if main else None
    env = os.environ.get(_WORKER_LOG)
    os.environ[_WORKER_LOG] = "error"
    try:
        # silence_logs: the scheduler and nannies of this process log errors only (a loaded machine otherwise
        # prints 'event loop was unresponsive' warnings between the progress lines)
        cluster = LocalCluster(n_workers=int(workers), threads_per_worker=1, processes=True, dashboard_address=None,
                               silence_logs=logging.ERROR)
    finally:
        if main:
            signal.signal(signal.SIGINT, old)
        if env is None:
            os.environ.pop(_WORKER_LOG, None)
        else:
            os.environ[_WORKER_LOG] = env
    return Client(cluster), cluster


def _check_args(n, seed, workers, cs, resume, out, keep_columns):
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or not 1 <= n <= MAX_SAMPLES:
        raise ValueError(f"--n must be an integer in [1, {MAX_SAMPLES:.0e}] (samples), got {n!r}")
    seed = check_seed(seed)
    if isinstance(workers, bool) or not isinstance(workers, (int, np.integer)) or not 1 <= workers <= 1024:
        raise ValueError(f"--workers must be an integer in [1, 1024], got {workers!r}")
    if isinstance(cs, bool) or not isinstance(cs, (int, np.integer)) or not 1 <= cs <= 10_000_000:
        raise ValueError(f"chunk size must be an integer in [1, 10000000] (a chunk is held in memory), got {cs!r}")
    if resume and out is None:
        raise ValueError("--resume needs the output folder of the interrupted run (--out)")
    if not keep_columns and out is None:
        raise ValueError("keep_columns=False needs an output folder (the results stay on disk)")
    return seed


def run_montecarlo(problem: MonteCarloProblem, n: int, seed: int, *, out=None, resume: bool = False,
                   workers: int = 1, scheduler: str | None = None, chunk_size: int | None = None,
                   progress: Progress | None = None, on_chunk=None, keep_columns: bool = True) -> RunResult:
    """Evaluate samples ``0..n-1`` of ``problem`` in chunks.

    Parameters
    ----------
    problem : MonteCarloProblem
    n : int
        Number of samples, ``1 <= n <= 10^12``.
    seed : int
        Run seed, >= 0.
    out : path, optional
        Output folder; chunk files go to ``out/chunks`` (needed by ``resume``).
    resume : bool
        Reuse the intact chunk files of the same run found in ``out/chunks`` (the others are recomputed).
    workers : int
        ``> 1``: a dask.distributed ``LocalCluster`` of that many single-thread processes.
    scheduler : str, optional
        Address of a running Dask scheduler (checked before any work starts).
    chunk_size : int, optional
        Default ``problem.settings.chunk_size``.
    progress : Progress or callable, optional
        Told of the samples done: ``progress.update(k)`` (a :class:`supercav._progress.Progress`, closed at the
        end) or ``progress(done, n)``; default None (silent: the library prints nothing).
    on_chunk : callable, optional
        ``on_chunk(start, stop)`` after each chunk is stored (tests use it to interrupt).
    keep_columns : bool
        False: keep the results on disk only (memory bounded by the chunk size); needs ``out``.

    Returns
    -------
    RunResult

    Raises
    ------
    ValueError
        Bad ``n``, ``seed``, ``workers`` or chunk size; a scheduler that does not answer; chunks of
        another run on ``resume``; :class:`supercav._atomic.FolderLocked` when another run writes into ``out``.
    KeyboardInterrupt
        Re-raised after a Ctrl-C, the finished chunks kept on disk.
    """
    t0 = time.perf_counter()
    cs = chunk_size if chunk_size is not None else problem.settings.chunk_size
    seed = _check_args(n, seed, workers, cs, resume, out, keep_columns)
    n, cs = int(n), int(cs)
    names = record_columns(problem)
    folder = Path(out) / _CHUNK_DIR if out is not None else None
    stamp = {"format": CHUNK_FORMAT, "digest": problem.digest(), "seed": seed, "n": n}
    with contextlib.ExitStack() as stack:
        client = None
        if scheduler:  # checked before any work or file: a refused run leaves no folder
            client, _ = _client(workers, scheduler)
            stack.callback(client.close)
        if folder is not None:
            stack.enter_context(folder_lock(out))  # a second writer is refused here, before any work
        if client is None and workers > 1:
            client, cluster = _client(workers, None)
            stack.callback(cluster.close)
            stack.callback(client.close)  # closed first
        return _run(problem, n, seed, cs, names, folder, stamp, resume, client, progress, on_chunk, keep_columns,
                    t0)


def _run(problem, n, seed, cs, names, folder, stamp, resume, client, progress, on_chunk, keep_columns,
         t0) -> RunResult:
    results, recomputed = {}, []
    reused = computed = 0
    if folder is not None:
        _prepare_folder(folder, _manifest(problem, n, seed, cs), resume)
    bar = _Counter(progress, n)

    def store(ab, cols):
        nonlocal computed
        if folder is not None:
            _save_chunk(_chunk_path(folder, *ab), cols, dict(stamp, start=ab[0], stop=ab[1]))
        if keep_columns:
            results[ab] = cols
        computed += 1
        bar.update(ab[1] - ab[0])
        if on_chunk is not None:
            on_chunk(*ab)

    def todo():
        nonlocal reused
        for ab in chunk_bounds(n, cs):
            if resume:
                p = _chunk_path(folder, *ab)
                if p.exists():
                    cols, why = _load_chunk(p, names, stamp, *ab)
                    if cols is not None:
                        reused += 1
                        if keep_columns:
                            results[ab] = cols
                        bar.update(ab[1] - ab[0])
                        continue
                    recomputed.append(f"{p.name}: {why}")
            yield ab

    try:
        if client is None:
            for ab in todo():
                store(ab, evaluate_chunk(problem, seed, *ab, n))
        else:
            from distributed import as_completed

            pf = client.scatter(problem, broadcast=True)
            pending = todo()
            limit = 2 * max(1, len(client.scheduler_info().get("workers", {})))
            futs = {}
            for ab in pending:  # a bounded number of tasks in flight: any n starts at once
                futs[client.submit(evaluate_chunk, pf, seed, *ab, n, pure=False)] = ab
                if len(futs) >= limit:
                    break
            ac = as_completed(list(futs))
            try:
                for fut in ac:
                    store(futs.pop(fut), fut.result())
                    nxt = next(pending, None)
                    if nxt is not None:
                        f2 = client.submit(evaluate_chunk, pf, seed, *nxt, n, pure=False)
                        futs[f2] = nxt
                        ac.add(f2)
            finally:
                for fut in futs:
                    if not fut.done():
                        fut.cancel()
    finally:
        bar.close()
    if keep_columns:
        columns = {c: np.concatenate([results[ab][c] for ab in chunk_bounds(n, cs)]) for c in names}
    else:
        columns = StoredColumns(folder, n, cs, names)
    return RunResult(columns, n, seed, cs, computed, reused, time.perf_counter() - t0, tuple(recomputed), folder)


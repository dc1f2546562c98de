"""Chunked execution: in process or on dask.distributed, with checked chunk files, resume and progress.

Samples ``0..n-1`` are cut into chunks of ``chunk_size`` (generated lazily: a run of any size starts at
once); each chunk is evaluated by :func:`supercav.montecarlo.evaluate.evaluate_chunk` and, when an
output folder is given, written at once (atomically) as a stamped chunk file (:mod:`.chunks`: the run's
identity, the chunk's sample index range, its row count and a checksum).  A run with ``resume=True``
reuses the chunk files that pass every check and recomputes every other one, with a warning
(:class:`~supercav.montecarlo.chunks.ChunkRecomputed`) naming the file and the reason: a chunk is never
reused on trust.  While a run writes, its folder is locked (:func:`supercav._atomic.folder_lock`: a
second writer is refused at once).  A fresh run into a folder that holds a previous run's chunks writes
beside them and replaces them only when it has succeeded (:func:`supercav.montecarlo.chunks.promote`).
A Ctrl-C stops after closing the cluster (:class:`RunInterrupted`, a ``KeyboardInterrupt``), and every
chunk finished before it stays on disk.

Before any work the run is sized (:func:`estimate_run`): one that cannot fit (its table in memory for
the summary, its chunk files and table on disk) is refused with the estimate.

Since a sample's values and results depend only on the seed and its index, the assembled table is
identical bit for bit whatever the chunk size, the worker count or the order in which chunks complete.
With ``keep_columns=False`` (an output folder needed) the results stay on disk: memory is bounded by the
chunk size while the chunks are computed, and :attr:`RunResult.columns` reads a column back from the chunk
files when asked.
"""

from __future__ import annotations

import contextlib
import logging
import os
import shutil
import signal
import threading
import time
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from supercav._atomic import folder_lock
from supercav._progress import Progress
from supercav._validate import brief
from supercav.limits import MAX_CHUNK_SIZE, MAX_SAMPLES, MAX_WORKERS
from supercav.montecarlo.chunks import (CHUNK_FORMAT, STAGING, WARN_FIRST, ChunkRecomputed, StoredColumns,
                                        choose_folder, chunk_bounds, chunk_path, load_chunk, manifest,
                                        prepare_folder, promote, save_chunk)
from supercav.montecarlo.evaluate import evaluate_chunk
from supercav.montecarlo.problem import MonteCarloProblem, record_columns
from supercav.uncertainty import check_seed

__all__ = ["Progress", "RunResult", "RunInterrupted", "RunEstimate", "StoredColumns", "run_montecarlo",
           "estimate_run", "chunk_bounds", "promote", "SCHEDULER_TIMEOUT_S", "CHUNK_FORMAT"]

#: Time a ``--scheduler`` address gets to answer before the run is refused [s].
SCHEDULER_TIMEOUT_S = 5.0
#: CPU time of one sample's linear analysis (draw, trim, linearization, poles, step metrics) [s]: 26 us
#: (paper_montecarlo) and 49 us (dk2003_montecarlo) measured in chunks of 1000; for the estimate only.
SAMPLE_CPU_S = 40e-6
#: CPU time of one Runge-Kutta step of one sample's nonlinear run [s]: 4.6 us measured (dk2003_montecarlo,
#: 626 steps, 2.9 ms per sample); for the estimate only.
NONLINEAR_STEP_CPU_S = 4.6e-6
#: Peak resident memory of ``supercav montecarlo`` per byte of the table, and its fixed part [B]: a line through
#: the two measured peaks of dk2003_montecarlo, 388 MB at n = 2e5 (a 50 MB table) and 739 MB at n = 1e6 (a 248 MB
#: table), rounded up (1.77 and 300 MB fitted).
MEMORY_PER_TABLE_BYTE = 2.0
MEMORY_FIXED_BYTES = 320 * 10**6
#: Share of the machine's memory a run may plan to use: the rest is left to the system and other processes.
MEMORY_SHARE = 0.8


@dataclass(frozen=True)
class RunEstimate:
    """What a run needs, estimated before it starts (:func:`estimate_run`).

    Attributes
    ----------
    n, columns : int
        Samples and columns of the per-sample table.
    table_bytes : int
        ``n * columns * 8`` [B]: the table alone, as 8-byte numbers (a lower bound of the Parquet file and of
        the chunk files, each).
    memory_bytes : int
        Peak memory of the command [B], :data:`MEMORY_PER_TABLE_BYTE` ``* table_bytes +``
        :data:`MEMORY_FIXED_BYTES`: the summary holds the table's columns, and the table writer and the
        figures copy some of them.
    disk_bytes : int
        Disk the run writes [B]: its chunk files and the table, ``2 * table_bytes`` at least.
    cpu_s : float
        CPU time at :data:`SAMPLE_CPU_S` per sample (and :data:`NONLINEAR_STEP_CPU_S` per nonlinear step) [s].
    """

    n: int
    columns: int
    table_bytes: int
    memory_bytes: int
    disk_bytes: int
    cpu_s: float

    def text(self) -> str:
        """One phrase: the table, the memory, the disk and the time."""
        return (f"its table alone is {self.n:.3g} samples x {self.columns} columns x 8 bytes = "
                f"{_bytes(self.table_bytes)}, held in memory by the summary (the run needs about "
                f"{_bytes(self.memory_bytes)}) and written twice (chunk files and "
                f"samples table: {_bytes(self.disk_bytes)} of disk), and it would take about "
                f"{_duration(self.cpu_s)} of one core")


def _bytes(b: float) -> str:
    for unit, k in (("PB", 1e15), ("TB", 1e12), ("GB", 1e9), ("MB", 1e6), ("kB", 1e3)):
        if b >= k:
            return f"{b / k:.3g} {unit}"
    return f"{int(b)} B"


def _duration(s: float) -> str:
    for unit, k in (("years", 3.156e7), ("days", 86400.0), ("hours", 3600.0), ("minutes", 60.0)):
        if s >= k:
            return f"{s / k:.3g} {unit}"
    return f"{s:.2g} s"


def estimate_run(problem: MonteCarloProblem, n: int) -> RunEstimate:
    """The memory, disk and CPU time of a run of ``n`` samples of ``problem`` (lower bounds; see
    :class:`RunEstimate`)."""
    cols = len(record_columns(problem))
    table = int(n) * cols * 8
    per = SAMPLE_CPU_S
    if problem.nonlinear is not None:
        per += NONLINEAR_STEP_CPU_S * problem.nonlinear.steps
    memory = int(MEMORY_PER_TABLE_BYTE * table) + MEMORY_FIXED_BYTES
    return RunEstimate(int(n), cols, table, memory, 2 * table, float(n) * per)


def _physical_memory() -> int | None:
    """Memory of this machine (or of this process's cgroup, when less) [B]; None when unknown."""
    total = None
    with contextlib.suppress(ValueError, OSError, AttributeError):
        total = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    with contextlib.suppress(OSError, ValueError):
        text = Path("/sys/fs/cgroup/memory.max").read_text().strip()
        if text.isdigit():
            total = int(text) if total is None else min(total, int(text))
    return total if total and total > 0 else None


def _free_disk(path: Path) -> int | None:
    p = Path(path).absolute()
    while not p.exists() and p.parent != p:
        p = p.parent
    try:
        return shutil.disk_usage(p).free
    except OSError:
        return None


def _check_fits(problem, n: int, out, resume: bool) -> None:
    """Refuse (ValueError, one line) a run whose table cannot be held in memory or written to disk."""
    est = estimate_run(problem, n)
    mem = _physical_memory()
    free = _free_disk(out) if out is not None else None
    need_disk = est.table_bytes if resume else est.disk_bytes  # resumed: its chunk files are (partly) written
    per = est.columns * 8
    limits = []
    if mem is not None and est.memory_bytes > MEMORY_SHARE * mem:
        room = MEMORY_SHARE * mem - MEMORY_FIXED_BYTES
        limits.append((room // (MEMORY_PER_TABLE_BYTE * per),
                       f"this machine has {_bytes(mem)} of memory (a run may plan {MEMORY_SHARE:.0%} of it)"))
    if free is not None and need_disk > free:
        limits.append((free // (per if resume else 2 * per), f"{_bytes(free)} of disk are free in {out}"))
    if limits:
        most = int(max(1, min(v for v, _ in limits)))
        raise ValueError(f"n = {n} samples (--n) cannot fit: {est.text()}; {' and '.join(w for _, w in limits)}: allowed "
                         f"here n in [1, {most}]")


class RunInterrupted(KeyboardInterrupt):
    """A Ctrl-C during a run: ``folder`` holds the ``kept`` chunk files finished before it."""

    def __init__(self, folder, kept: int):
        super().__init__(f"interrupted: {kept} finished chunk(s) kept in {folder}")
        self.folder, self.kept = folder, kept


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
        The chunk folder (the staging folder of a fresh run not yet promoted: ``commit=False``).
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


#: The dask configuration variable of the worker processes' log level.
_WORKER_LOG = "DASK_LOGGING__DISTRIBUTED"


def _require_distributed() -> None:
    """Refuse (ValueError, one line) a distributed run when dask.distributed cannot be imported."""
    try:
        import distributed  # noqa: F401
    except ImportError:
        raise ValueError("workers > 1 and a scheduler (--workers, --scheduler) need dask.distributed: "
                         "pip install 'supercav[distributed]'") from None


def _client(workers: int, scheduler: str | None):
    _require_distributed()
    from distributed import Client, LocalCluster

    if scheduler:
        try:
            return Client(scheduler, timeout=f"{SCHEDULER_TIMEOUT_S}s"), None
        except (OSError, TimeoutError, ValueError) as exc:
            raise ValueError(f"the Dask scheduler at {brief(scheduler)} did not answer within "
                             f"{SCHEDULER_TIMEOUT_S:g} s "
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


def _check_args(problem, n, seed, workers, cs, resume, out, keep_columns):
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or not 1 <= n <= MAX_SAMPLES:
        extra = f" ({estimate_run(problem, n).text()})" if isinstance(n, (int, np.integer)) and n > MAX_SAMPLES else ""
        raise ValueError(f"n (--n) must be an integer in [1, {MAX_SAMPLES:.0e}] (samples), got {brief(n)}{extra}")
    seed = check_seed(seed)
    if isinstance(workers, bool) or not isinstance(workers, (int, np.integer)) or not 1 <= workers <= MAX_WORKERS:
        raise ValueError(f"workers (--workers) must be an integer in [1, {MAX_WORKERS}], got {brief(workers)}")
    if isinstance(cs, bool) or not isinstance(cs, (int, np.integer)) or not 1 <= cs <= MAX_CHUNK_SIZE:
        raise ValueError(f"chunk_size (--chunk-size) must be an integer in [1, {MAX_CHUNK_SIZE}] (samples; a chunk is held in "
                         f"memory), got {brief(cs)}")
    if resume and out is None:
        raise ValueError("resume (--resume) needs the output folder of the interrupted run (out, --out)")
    if workers > 1:  # before any folder or file: a refused run leaves nothing behind
        _require_distributed()
    if not keep_columns and out is None:
        raise ValueError("keep_columns=False needs an output folder (the results stay on disk)")
    _check_fits(problem, int(n), out, resume)
    return seed


def run_montecarlo(problem: MonteCarloProblem, n: int, seed: int, *, out=None, resume: bool = False,
                   workers: int = 1, scheduler: str | None = None, chunk_size: int | None = None,
                   progress: Progress | None = None, on_chunk=None, keep_columns: bool = True,
                   commit: bool = True) -> RunResult:
    """Evaluate samples ``0..n-1`` of ``problem`` in chunks.

    Parameters
    ----------
    problem : MonteCarloProblem
    n : int
        Number of samples, ``1 <= n <= 10^12`` and within what this machine can hold (:func:`estimate_run`).
    seed : int
        Run seed, >= 0.
    out : path, optional
        Output folder; chunk files go to ``out/chunks`` (needed by ``resume``).
    resume : bool
        Reuse the intact chunk files of the same run found in ``out`` (the others are recomputed, each with a
        :class:`~supercav.montecarlo.chunks.ChunkRecomputed` warning).
    workers : int
        ``> 1``: a dask.distributed ``LocalCluster`` of that many single-thread processes.
    scheduler : str, optional
        Address of a running Dask scheduler (checked before any work starts).
    chunk_size : int, optional
        Default ``problem.settings.chunk_size``; at most :data:`MAX_CHUNK_SIZE`.
    progress : Progress or callable, optional
        Told of the samples done: ``progress.update(k)`` (a :class:`supercav._progress.Progress`, closed at the
        end) or ``progress(done, n)``; default None (silent: the library prints nothing).
    on_chunk : callable, optional
        ``on_chunk(start, stop)`` after each chunk is stored (tests use it to interrupt).
    keep_columns : bool
        False: keep the results on disk only (memory bounded by the chunk size); needs ``out``.
    commit : bool
        A fresh run into a folder holding a previous run's chunks writes beside them: True replaces them
        when this call has succeeded; False leaves that to the caller (:func:`promote` ``(result.folder)``,
        after it has written its own outputs: the command line), and :attr:`RunResult.folder` is the
        staging folder.

    Returns
    -------
    RunResult

    Raises
    ------
    ValueError
        Bad ``n``, ``seed``, ``workers`` or chunk size; a run that cannot fit; a scheduler that does not answer;
        chunks of another run on ``resume``; a folder named like a chunk file;
        :class:`supercav._atomic.FolderLocked` when another run writes into ``out``.
    RunInterrupted
        A ``KeyboardInterrupt``, re-raised after a Ctrl-C, the finished chunks kept on disk.
    """
    t0 = time.perf_counter()
    cs = chunk_size if chunk_size is not None else problem.settings.chunk_size
    seed = _check_args(problem, n, seed, workers, cs, resume, out, keep_columns)
    n, cs = int(n), int(cs)
    names = record_columns(problem)
    stamp = {"format": CHUNK_FORMAT, "digest": problem.digest(), "seed": seed, "n": n}
    with contextlib.ExitStack() as stack:
        client = None
        if scheduler:  # checked before any work or file: a refused run leaves no folder
            client, _ = _client(workers, scheduler)
            stack.callback(client.close)
        folder = None
        if out is not None:
            stack.enter_context(folder_lock(out))  # a second writer is refused here, before any work
            man = manifest(problem, n, seed, cs)
            folder = choose_folder(Path(out), man, resume)
            prepare_folder(folder, man, resume)
        if client is None and workers > 1:
            client, cluster = _client(workers, None)
            stack.callback(cluster.close)
            stack.callback(client.close)  # closed first
        res = _run(problem, n, seed, cs, names, folder, stamp, resume, client, progress, on_chunk, keep_columns,
                   t0)
        if folder is not None and commit and folder.name == STAGING:
            final = promote(folder)
            columns = res.columns if keep_columns else StoredColumns(final, n, cs, names)
            res = RunResult(columns, n, seed, cs, res.computed, res.reused, res.elapsed_s, res.recomputed, final)
        return res


def _run(problem, n, seed, cs, names, folder, stamp, resume, client, progress, on_chunk, keep_columns,
         t0) -> RunResult:
    results, recomputed = {}, []
    reused = computed = 0
    bar = _Counter(progress, n)

    def store(ab, cols):
        nonlocal computed
        if folder is not None:
            save_chunk(chunk_path(folder, *ab), cols, dict(stamp, start=ab[0], stop=ab[1]))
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
                p = chunk_path(folder, *ab)
                if p.exists() or p.is_symlink():
                    cols, why = load_chunk(p, names, stamp, *ab)
                    if cols is not None:
                        reused += 1
                        if keep_columns:
                            results[ab] = cols
                        bar.update(ab[1] - ab[0])
                        continue
                    recomputed.append(f"{p.name}: {why}")
                    if len(recomputed) <= WARN_FIRST:
                        warnings.warn(f"chunk file {p} not reused: {why}; recomputed", ChunkRecomputed,
                                      stacklevel=4)  # todo <- _run <- run_montecarlo <- its caller
            yield ab

    try:
        if client is None:
            for ab in todo():
                store(ab, evaluate_chunk(problem, seed, *ab, n))
        else:
            _run_dask(client, problem, seed, n, todo(), store)
    except KeyboardInterrupt:
        if folder is None:
            raise
        kept = sum(1 for _ in folder.glob("chunk-*.npz"))
        raise RunInterrupted(folder, kept) from None
    finally:
        bar.close()
    if len(recomputed) > WARN_FIRST:
        warnings.warn(f"{len(recomputed) - WARN_FIRST} more chunk files in {folder} not reused: recomputed",
                      ChunkRecomputed, stacklevel=3)
    if keep_columns:
        columns = {c: np.concatenate([results[ab][c] for ab in chunk_bounds(n, cs)]) for c in names}
    else:
        columns = StoredColumns(folder, n, cs, names)
    return RunResult(columns, n, seed, cs, computed, reused, time.perf_counter() - t0, tuple(recomputed), folder)


def _run_dask(client, problem, seed, n, pending, store) -> None:
    """The chunks of ``pending`` on the cluster, a bounded number of tasks in flight (any n starts at once)."""
    from distributed import as_completed

    pf = client.scatter(problem, broadcast=True)
    limit = 2 * max(1, len(client.scheduler_info().get("workers", {})))
    futs = {}
    for ab in pending:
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

"""Atomic file output (write to a temporary file in the target folder, then rename) and folder locks.

The bottom of the house (like :mod:`supercav._validate`): every layer that writes a file (the chunk files
of the Monte Carlo runner, the reports and tables of :mod:`supercav.io`) writes it through here, so that
a crash or an interrupt never leaves a half-written file; :func:`folder_lock` keeps a second writer out
of a folder while a run writes into it.  Inside :func:`output_set` the renames wait for the end of the
set: a command that fails while writing its outputs (a figure that cannot be drawn, a full disk) leaves
none of them, and the previous ones, if any, as they were.
"""

from __future__ import annotations

import contextlib
import contextvars
import datetime
import json
import os
import socket
import sys
import tempfile
import threading
import time
from pathlib import Path

try:
    import fcntl
except ImportError:  # pragma: no cover - not POSIX: exclusive creation only
    fcntl = None

__all__ = ["atomic_path", "atomic_write_text", "output_set", "output_folder", "folder_lock", "FolderLocked",
           "LOCK_NAME"]

#: Name of the lock file inside a locked folder.
LOCK_NAME = ".supercav.lock"

#: The pending renames ``(tmp, path)`` of the innermost :func:`output_set`, or None outside one.
_PENDING: contextvars.ContextVar = contextvars.ContextVar("supercav_output_set", default=None)


@contextlib.contextmanager
def atomic_path(path):
    """Yield a temporary path next to ``path``; on success rename it onto ``path``.

    A crash or an exception leaves ``path`` as it was (no half-written file).
    The file gets the usual permissions (``0666`` less the umask).
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.stem}-", suffix=path.suffix, dir=path.parent)
    os.close(fd)
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp, 0o666 & ~umask)
    pending = _PENDING.get()
    ok = False
    try:
        yield Path(tmp)
        if pending is None:
            os.replace(tmp, path)
        else:
            pending.append((tmp, path))
        ok = True
    finally:
        if not (ok and pending is not None) and os.path.exists(tmp):
            os.remove(tmp)


@contextlib.contextmanager
def output_set():
    """All or nothing: the files written through :func:`atomic_path` inside the block are renamed into
    place together when it ends without an exception; on an exception every one is removed and no
    target changes.  Nested sets join the outer one."""
    if _PENDING.get() is not None:
        yield
        return
    pending: list = []
    token = _PENDING.set(pending)
    try:
        yield
    except BaseException:
        for tmp, _ in pending:
            if os.path.exists(tmp):
                os.remove(tmp)
        raise
    finally:
        _PENDING.reset(token)
    for tmp, path in pending:
        os.replace(tmp, path)


def atomic_write_text(path, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically; return the path."""
    with atomic_path(path) as tmp:
        tmp.write_text(text, encoding="utf-8")
    return Path(path)


@contextlib.contextmanager
def output_folder(out):
    """:func:`output_set` for the outputs of one command in the folder ``out`` (created if missing, and
    removed again, when still empty, if the writing fails); yields the folder as a Path."""
    out = Path(out)
    created = not out.exists()
    out.mkdir(parents=True, exist_ok=True)
    try:
        with output_set():
            yield out
    except BaseException:
        if created:
            with contextlib.suppress(OSError):
                out.rmdir()
        raise


class FolderLocked(ValueError):
    """Another run writes into the folder (a ``ValueError``: the command line prints it on one line)."""


_HELD: dict = {}  # (real path, thread id) -> [fd, depth]: the locks this process holds
_HELD_GUARD = threading.Lock()


_NO_DETAILS = "a run that left no details"


def _holder(text: str) -> str:
    try:
        info = json.loads(text)
        return f"pid {info['pid']} on {info['host']} since {info['time']}"
    except (ValueError, KeyError, TypeError):
        return _NO_DETAILS


def _lock_text() -> bytes:
    now = datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")
    return json.dumps({"pid": os.getpid(), "host": socket.gethostname(), "time": now,
                       "command": " ".join(sys.argv[:1] + sys.argv[1:8])[:300]}).encode()


def _pid_alive(pid) -> bool:
    try:
        os.kill(int(pid), 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OverflowError, ValueError, TypeError):
        return True
    return True


def _acquire_exclusive(path: Path) -> int:
    """Lock by exclusive creation (no ``flock``): a stale lock of a dead process on this host is reported."""
    try:
        fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_EXCL, 0o666)
    except FileExistsError:
        text = path.read_text(encoding="utf-8", errors="replace")
        try:
            info = json.loads(text)
            stale = info.get("host") == socket.gethostname() and not _pid_alive(info.get("pid"))
        except (ValueError, AttributeError):
            stale = False
        if stale:
            raise FolderLocked(f"{path.parent} holds a stale lock of {_holder(text)}, which is no longer running; "
                               f"remove it to go on: rm {path}") from None
        raise FolderLocked(f"{path.parent} is in use by another supercav run ({_holder(text)}); wait for it to "
                           f"finish or choose another output folder") from None
    os.write(fd, _lock_text())
    return fd


def _acquire(folder: Path) -> tuple[int, bool]:
    path = folder / LOCK_NAME
    if fcntl is None:
        return _acquire_exclusive(path), False
    for _ in range(100):
        fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o666)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            text = ""
            for _ in range(50):  # the holder writes its details just after it takes the lock
                os.lseek(fd, 0, os.SEEK_SET)
                text = os.read(fd, 4096).decode("utf-8", errors="replace")
                if _holder(text) != _NO_DETAILS:
                    break
                time.sleep(0.01)
            os.close(fd)
            raise FolderLocked(f"{folder} is in use by another supercav run ({_holder(text)}); wait for it to "
                               "finish or choose another output folder") from None
        except OSError:  # a file system without flock (some network mounts): exclusive creation
            os.close(fd)
            return _acquire_exclusive(path), False
        try:  # the holder before us may have removed the file after we opened it: lock the file the path names
            same = os.stat(path).st_ino == os.fstat(fd).st_ino
        except FileNotFoundError:
            same = False
        if same:
            os.ftruncate(fd, 0)  # a lock left by a killed process is taken over here: its flock died with it
            os.write(fd, _lock_text())
            return fd, True
        os.close(fd)
    raise FolderLocked(f"cannot lock {folder}: its lock file keeps changing")  # pragma: no cover


@contextlib.contextmanager
def folder_lock(folder):
    """Hold the folder's lock (``FOLDER/.supercav.lock``, created with the folder) while the block runs.

    The lock is an ``fcntl.flock`` on the lock file, which records the holder's pid, host and start
    time: it dies with its process, so a lock left by a killed run is taken over safely.  A second
    writer (another process or another thread) gets :class:`FolderLocked` at once, naming the holder.
    Re-entrant in the thread that holds it.  Where ``flock`` is unavailable the lock file is created
    exclusively (``O_CREAT | O_EXCL``) and a stale one is reported with the command that clears it.
    """
    folder = Path(folder)
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ValueError(f"cannot create the output folder {str(folder)!r}: {exc.strerror or exc}") from None
    key = (os.path.realpath(folder), threading.get_ident())
    with _HELD_GUARD:
        held = _HELD.get(key)
        if held is not None:
            held[1] += 1
    if held is not None:
        try:
            yield folder
        finally:
            with _HELD_GUARD:
                held[1] -= 1
        return
    fd, flocked = _acquire(folder)
    with _HELD_GUARD:
        _HELD[key] = [fd, 1]
    try:
        yield folder
    finally:
        with _HELD_GUARD:
            del _HELD[key]
        with contextlib.suppress(OSError):
            os.remove(folder / LOCK_NAME)  # removed while still held: a waiting opener sees a new file
        os.close(fd)

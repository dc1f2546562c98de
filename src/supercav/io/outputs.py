"""Output folders of the commands: one default folder per command, no silent overwrite, one-line errors.

Every command writes into its own folder (``--out``), by default ``supercav-out/<command>`` for
``reproduce`` and ``supercav-out/<command>-<stem of the configuration>`` for the others
(:func:`default_out`), so that no command replaces another's report.  A folder that holds the results of
*another run* is refused before anything is computed, unless ``force``; another run is one of another
command, another configuration file or other options (a rerun with the same command line replaces its
own results).  A run records itself in the folder in :data:`MARKER` (command, configuration, options,
the files written): on a rerun, the files of the earlier run that this one does not write again are
removed, so no figure of another run is left beside the new ones.  A folder without a marker that
holds files of the names supercav writes is another run's as well.

While a command computes and writes, its folder is locked (:func:`supercav._atomic.folder_lock`): a second
writer is refused at once.  A folder that this run created and left empty (bad input) is removed again.
"""

from __future__ import annotations

import datetime
import json
import os
from pathlib import Path

from supercav._atomic import LOCK_NAME, atomic_write_text, folder_lock
from supercav._validate import brief

__all__ = ["DEFAULT_ROOT", "MARKER", "KNOWN_OUTPUTS", "default_out", "out_folder", "OutputFolder",
           "check_output_file"]

#: Folder under which every command has its default output folder.
DEFAULT_ROOT = "supercav-out"
#: The record of the run that wrote a folder (JSON).
MARKER = ".supercav-run.json"
#: Names supercav writes into an output folder (a folder without a marker that holds one of them holds
#: results of an earlier run).
KNOWN_OUTPUTS = ("results.json", "report.md", "summary.json", "samples.csv", "samples.parquet", "schedule.toml",
                 "schedule_check.json", "chunks", "manifest.json")


def default_out(command: str, config=None) -> Path:
    """``supercav-out/<command>``, or ``supercav-out/<command>-<config stem>`` for a configuration file."""
    if config is None:
        return Path(DEFAULT_ROOT) / command
    stem = "".join(c if c.isalnum() or c in "-_." else "_" for c in Path(config).stem) or "config"
    return Path(DEFAULT_ROOT) / f"{command}-{stem}"


def out_folder(value, command: str, config=None, flag: str = "--out") -> Path:
    """The output folder of a command: ``value`` (the ``--out`` flag) or, when it is None, :func:`default_out`.

    An empty value (``--out ''``, or only blanks) is refused with one line: it would mean the current
    folder, which is never meant."""
    if value is None:
        return default_out(command, config)
    if not str(value).strip():
        raise ValueError(f"{flag} must name a folder, got {brief(str(value))} (leave {flag} out for the default "
                         f"{default_out(command, config)})")
    return Path(value)


def _nearest_existing(path: Path) -> Path:
    p = path
    while not p.exists():
        if p.parent == p:
            break
        p = p.parent
    return p


def _check_writable_folder(path: Path, flag: str) -> None:
    """A one-line ValueError unless ``path`` is (or can be created as) a writable folder."""
    if path.exists() and not path.is_dir():
        raise ValueError(f"{flag} {str(path)!r} is a file, not a folder")
    base = _nearest_existing(path.absolute())
    if not base.is_dir():
        raise ValueError(f"{flag} {str(path)!r} cannot be created: {str(base)!r} is a file, not a folder")
    if not os.access(base, os.W_OK | os.X_OK):
        what = "is not writable" if base == path.absolute() else f"cannot be created ({str(base)!r} is not writable)"
        raise ValueError(f"{flag} {str(path)!r} {what}")


def _read_marker(folder: Path):
    try:
        data = json.loads((folder / MARKER).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    return data if isinstance(data, dict) else None


def _describe(identity: dict) -> str:
    opts = " ".join(f"{k} {v}" for k, v in identity.get("options", {}).items())
    cfg = identity.get("config")
    return " ".join(x for x in (identity.get("command", "?"), cfg and Path(cfg).name, opts) if x)


class OutputFolder:
    """The output folder of one command run: checked before the work, locked while it runs, recorded after.

    Parameters
    ----------
    path : path
        The folder (``--out``).
    command : str
        The subcommand.
    config : path or None
        Its configuration file.
    options : dict
        The options that decide the results (a rerun with other options is another run).
    force : bool
        Replace another run's results (``--force``).
    allow : tuple of str
        Names of :data:`KNOWN_OUTPUTS` that do not make a folder without a marker another run's (the chunks
        of an interrupted Monte Carlo run that ``--resume`` completes).
    flag : str
        How the folder is named in messages.

    Use as a context manager around the computation and the writing; :meth:`finish` records the files.
    """

    def __init__(self, path, command: str, config=None, options: dict | None = None, *, force: bool = False,
                 allow: tuple = (), flag: str = "--out"):
        self.path = Path(path)
        self.flag = flag
        self.force = bool(force)
        self.allow = tuple(allow)
        self.identity = {"command": command, "config": None if config is None else str(Path(config).resolve()),
                         "options": {k: v for k, v in sorted((options or {}).items()) if v not in (None, False)}}
        self.previous = None
        self._created = False
        self._stack = None

    # -- before the work ------------------------------------------------------------------------------------

    def check(self) -> None:
        """Refuse (ValueError, one line) a folder that cannot be written or that holds another run's results."""
        _check_writable_folder(self.path, self.flag)
        if not self.path.is_dir():
            return
        self.previous = _read_marker(self.path)
        if self.force:
            return
        if self.previous is not None:
            old = self.previous.get("identity", {})
            if old != self.identity:
                raise ValueError(f"{self.flag} {str(self.path)!r} holds the results of another run "
                                 f"({_describe(old)}); use --force to replace them, or another {self.flag}")
            return
        clash = sorted(n for n in KNOWN_OUTPUTS if n not in self.allow and (self.path / n).exists())
        if clash:
            raise ValueError(f"{self.flag} {str(self.path)!r} holds results of an earlier run ({', '.join(clash[:3])}); "
                             f"use --force to replace them, or another {self.flag}")

    def __enter__(self):
        self.check()
        self._created = not self.path.exists()
        self._lock = folder_lock(self.path)
        self._lock.__enter__()
        # checked again under the lock: a writer that finished between the check and the lock
        if not self._created:
            self.check()
        return self

    def __exit__(self, et, ev, tb):
        try:
            self._lock.__exit__(et, ev, tb)
        finally:
            if self._created and et is not None:
                try:
                    self.path.rmdir()  # created by this run and left empty: removed again
                except OSError:
                    pass
        return False

    # -- after the work -------------------------------------------------------------------------------------

    def finish(self, paths) -> Path:
        """Record this run in the folder (the files in ``paths``); remove the earlier run's other files."""
        names = sorted({Path(p).name if Path(p).parent.resolve() == self.path.resolve() else
                        os.path.relpath(Path(p), self.path) for p in paths})
        if self.previous is not None:
            for old in self.previous.get("files", ()):
                if not isinstance(old, str) or old in names or "/" in old or old.startswith(".") or \
                        old in (MARKER, LOCK_NAME):
                    continue
                target = self.path / old
                if target.is_file():
                    target.unlink()
        now = datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")
        return atomic_write_text(self.path / MARKER, json.dumps(
            {"identity": self.identity, "files": names, "finished": now}, indent=2) + "\n")


def check_output_file(path, *, force: bool = False, flag: str = "--json", kind_key: str | None = None) -> Path:
    """Check an output file before the work: its folder writable, not a folder itself, and, unless ``force``,
    not an existing file other than one of this command (a JSON object holding ``kind_key``)."""
    if not str(path).strip():
        raise ValueError(f"{flag} must name a file, got {brief(str(path))}")
    p = Path(path)
    if p.is_dir():
        raise ValueError(f"{flag} {str(p)!r} is a folder, not a file")
    _check_writable_folder(p.parent if str(p.parent) else Path("."), f"the folder of {flag}")
    if p.exists() and not force:
        ours = False
        if kind_key is not None:
            try:
                ours = kind_key in json.loads(p.read_text(encoding="utf-8"))
            except (OSError, ValueError, TypeError):
                ours = False
        if not ours:
            raise ValueError(f"{flag} {str(p)!r} exists and is not an output of this command; use --force to "
                             "replace it, or another file")
    return p

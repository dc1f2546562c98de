"""How a command ends: exit statuses, one-line messages for every failure, SIGTERM handled as a Ctrl-C.

Exit codes: 0 success; 2 bad input (a check of the input failed, a file cannot be read or written), on one
line of stderr; 1 an internal error (an exception that no check of the input raised: a bug), on one line
that says so, with its traceback under ``--debug``; 130 a Ctrl-C and 143 a SIGTERM, on one line, after the
command removed what it had not finished.
"""

from __future__ import annotations

import contextlib
import signal
import sys
import traceback
import warnings

__all__ = ["EXIT_OK", "EXIT_INTERNAL", "EXIT_BAD_INPUT", "EXIT_INTERRUPTED", "EXIT_TERMINATED", "MAX_ERROR_LINE",
           "Terminated", "sigterm_as_interrupt", "run_command", "say", "one_line_warning"]

EXIT_OK, EXIT_INTERNAL, EXIT_BAD_INPUT, EXIT_INTERRUPTED = 0, 1, 2, 130
#: exit status after a SIGTERM (128 + 15, as a shell reports a process ended by it)
EXIT_TERMINATED = 143


class Terminated(KeyboardInterrupt):
    """A SIGTERM, raised where the command is, so that it ends as after a Ctrl-C: temporary files and an
    output folder it created left empty are removed, the lock is released, finished chunks are kept."""


#: set when a SIGTERM arrived (a command that reports its own interruption, as montecarlo does, then exits 143)
_SIGTERM_SEEN: list = []


def _on_sigterm(signum, frame):
    _SIGTERM_SEEN.append(signum)
    raise Terminated("terminated (SIGTERM)")


@contextlib.contextmanager
def sigterm_as_interrupt():
    """Within the block a SIGTERM raises :class:`Terminated` (in the main thread; elsewhere the handler of
    the embedding program stays); the previous handler is restored after it."""
    _SIGTERM_SEEN.clear()
    try:
        previous = signal.signal(signal.SIGTERM, _on_sigterm)
    except ValueError:  # not the main thread
        previous = None
    try:
        yield
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)


def say(msg: str) -> None:
    """One line on stderr, flushed."""
    print(msg, file=sys.stderr, flush=True)


def one_line_warning(message, category, filename, lineno, file=None, line=None):
    text = _cut(str(message).strip().splitlines()[0]) if str(message).strip() else category.__name__
    print(f"supercav: warning: {text}", file=sys.stderr, flush=True)


def _is_ours(exc: BaseException) -> bool:
    """Was ``exc`` raised by supercav's own code (a check), not inside a library it calls?"""
    tb = exc.__traceback__
    last = None
    while tb is not None:
        last = tb
        tb = tb.tb_next
    return last is not None and str(last.tb_frame.f_globals.get("__name__", "")).startswith("supercav")


#: Longest error line printed [characters]: a longer one (a value a check echoed whole) is cut in its middle.
MAX_ERROR_LINE = 1000


def _cut(line: str) -> str:
    """``line`` cut in its middle to :data:`MAX_ERROR_LINE` characters: the start (what) and the end (the allowed
    range) are kept."""
    if len(line) <= MAX_ERROR_LINE:
        return line
    half = MAX_ERROR_LINE // 2 - 20
    return f"{line[:half]} ...[{len(line) - 2 * half} characters cut]... {line[-half:]}"


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip()
    return _cut(text.splitlines()[0] if text else type(exc).__name__)


def run_command(func, args, debug: bool) -> int:
    """``func(args)``, every failure turned into one line on stderr and its exit status."""
    try:
        with warnings.catch_warnings():
            warnings.showwarning = one_line_warning
            rc = func(args)
        return EXIT_TERMINATED if rc == EXIT_INTERRUPTED and _SIGTERM_SEEN else rc
    except Terminated:
        say("supercav: terminated (SIGTERM)")
        return EXIT_TERMINATED
    except KeyboardInterrupt:
        say("supercav: interrupted")
        return EXIT_INTERRUPTED
    except OSError as exc:  # a file that cannot be read or written: one line naming it
        if debug:
            traceback.print_exc()
        where = f" {exc.filename!r}" if exc.filename else ""
        say(f"supercav: error: cannot access{where}: {exc.strerror or _first_line(exc)}")
        return EXIT_BAD_INPUT
    except ValueError as exc:
        if debug:
            traceback.print_exc()
        if _is_ours(exc):
            say(f"supercav: error: {_first_line(exc)}")
            return EXIT_BAD_INPUT
        say(f"supercav: internal error ({type(exc).__name__} raised inside {_origin(exc)}: {_first_line(exc)}); "
             "this is a bug: please report it with the command line" + ("" if debug else "; --debug shows the "
                                                                        "traceback"))
        return EXIT_INTERNAL
    except Exception as exc:  # noqa: BLE001 - everything else is a bug, said so on one line
        if debug:
            traceback.print_exc()
        say(f"supercav: internal error ({type(exc).__name__}: {_first_line(exc)}); this is a bug: please report "
             "it with the command line" + ("" if debug else "; --debug shows the traceback"))
        return EXIT_INTERNAL


def _origin(exc: BaseException) -> str:
    tb = exc.__traceback__
    while tb is not None and tb.tb_next is not None:
        tb = tb.tb_next
    return str(tb.tb_frame.f_globals.get("__name__", "?")).split(".")[0] if tb is not None else "?"

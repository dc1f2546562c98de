"""Reading data files (TOML, JSON) with one-line errors; the atomic writes of :mod:`supercav._atomic`."""

from __future__ import annotations

import json
import tomllib
from pathlib import Path

from supercav._atomic import atomic_path, atomic_write_text

__all__ = ["atomic_path", "atomic_write_text", "read_text", "read_data"]


def read_text(path, what: str) -> str:
    """UTF-8 text of ``path``; a ValueError naming ``what`` and the path when it cannot be read."""
    p = Path(path)
    try:
        return p.read_text(encoding="utf-8")
    except OSError as exc:
        raise ValueError(f"cannot read {what} {str(p)!r}: {exc.strerror or exc}") from None
    except UnicodeDecodeError as exc:
        raise ValueError(f"cannot read {what} {str(p)!r}: not UTF-8 text (byte {exc.start})") from None


def check_config_readable(path) -> None:
    """Refuse a configuration file that cannot be read (one line naming it), before a command imports the
    model: a missing or unreadable file is refused in a fraction of a second."""
    read_text(path, "configuration")


def read_data(path, what: str) -> dict:
    """A JSON (``.json``) or TOML (anything else) file as a dict; a ValueError naming it when invalid."""
    p = Path(path)
    text = read_text(p, what)
    try:
        return json.loads(text) if p.suffix.lower() == ".json" else tomllib.loads(text)
    except (json.JSONDecodeError, tomllib.TOMLDecodeError) as exc:
        raise ValueError(f"{what} {str(p)!r} is not valid {p.suffix or 'TOML'}: {str(exc).splitlines()[0]}") from None
    except RecursionError:  # a value nested thousands deep: the parsers recurse
        raise ValueError(f"{what} {str(p)!r} is not valid {p.suffix or 'TOML'}: values nested too deeply") from None

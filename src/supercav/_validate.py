"""Validation shared by the parameter dataclasses and the models, for one value or an array of samples.

Every check raises ``ValueError`` with a message that names the field, its unit and the allowed
range, so that a user can act on it.  Nothing is ever clipped.

A value may be a number or an array over samples (shape ``(N,)``): the parameter dataclasses and
:class:`supercav.eom.PitchModel` hold one vehicle or N vehicles alike.  For an array the check
applies to every element; the message then names the first bad sample, its index and its value.
Inside :func:`collecting` a failed check does not raise: it is recorded with the samples it
concerns, so that a batch of N vehicles can be built in one go and each bad sample kept with its
own reason (the Monte Carlo marks those samples invalid); :meth:`Collector.reasons` gives, per
sample, the message of the first check it failed, worded exactly as the error one vehicle raises.
"""

from __future__ import annotations

import contextlib
import contextvars
import math
from dataclasses import fields, is_dataclass, replace
from numbers import Real

import numpy as np

__all__ = ["brief", "finite", "positive", "nonnegative", "sign", "finite_array", "require", "collecting", "Collector",
           "is_batch", "as_value", "stack_last", "take_samples"]

_COLLECTOR: contextvars.ContextVar = contextvars.ContextVar("supercav_validation_collector", default=None)


class Collector:
    """Failed checks recorded inside :func:`collecting`: ``(bad mask or True, message(i))`` in order."""

    def __init__(self):
        self.failures = []

    def add(self, bad, message) -> None:
        self.failures.append((bad, message))

    def reasons(self, n: int) -> np.ndarray:
        """Per sample of a batch of ``n``: the message of the first failed check, ``""`` when none failed."""
        out = np.full(n, "", dtype=object)
        for bad, message in self.failures:
            mask = np.broadcast_to(np.asarray(bad, dtype=bool), (n,))
            for i in np.flatnonzero(mask & (out == "")):
                out[i] = message(int(i))
        return out

    def invalid(self, n: int) -> np.ndarray:
        """Boolean mask (n,) of the samples that failed some check."""
        bad = np.zeros(n, dtype=bool)
        for b, _ in self.failures:
            bad |= np.broadcast_to(np.asarray(b, dtype=bool), (n,))
        return bad


@contextlib.contextmanager
def collecting():
    """Record failed checks instead of raising them (see the module docstring); yields the :class:`Collector`.

    Examples
    --------
    >>> import numpy as np
    >>> with collecting() as col:
    ...     _ = positive("Body", "radius", np.array([0.05, -1.0]), "m")
    >>> col.reasons(2).tolist()
    ['', 'Body.radius must be > 0 [m], got -1.0']
    """
    col = Collector()
    token = _COLLECTOR.set(col)
    try:
        with np.errstate(all="ignore"):  # the bad samples may give NaN downstream; they are dropped
            yield col
    finally:
        _COLLECTOR.reset(token)


def is_batch(value) -> bool:
    """True for an array of samples (ndim >= 1)."""
    return isinstance(value, np.ndarray) and value.ndim >= 1


def as_value(v):
    """A 0-d array or a numpy scalar as a Python float; arrays over samples unchanged."""
    if type(v) is np.ndarray:
        return float(v) if v.ndim == 0 else v
    if isinstance(v, np.floating):
        return float(v)
    return v


def stack_last(cols) -> np.ndarray:
    """Stack numbers or arrays over samples on a new last axis (numbers: a plain 1-D array, fast)."""
    shape = None
    for c in cols:
        if isinstance(c, np.ndarray) and c.ndim:
            shape = c.shape if shape is None or shape == c.shape else np.broadcast_shapes(shape, c.shape)
    if shape is None:
        return np.array(cols, dtype=float)
    out = np.empty(shape + (len(cols),))
    for i, c in enumerate(cols):
        out[..., i] = c
    return out


def _plain(value):
    """A numpy scalar as the Python number it holds (its repr is ``nan``, not ``np.float64(nan)``)."""
    return value.item() if isinstance(value, np.generic) else value


def _pick(value, i):
    return value if i is None or np.ndim(value) == 0 else np.asarray(value).reshape(-1)[i]


def require(bad, message) -> None:
    """Fail a check where ``bad`` is True: raise ``ValueError(message(i))`` for the first bad sample ``i``
    (``i`` None for a number), or record it inside :func:`collecting`.

    Parameters
    ----------
    bad : bool or ndarray of bool
        Where the check fails.
    message : callable
        ``message(i) -> str`` for sample ``i`` (None: a single vehicle); the text a user reads.
    """
    if np.ndim(bad) == 0:
        if not bool(bad):
            return
        col = _COLLECTOR.get()
        if col is not None:
            col.add(True, lambda i: message(None))
            return
        raise ValueError(message(None))
    bad = np.asarray(bad, dtype=bool)
    if not bad.any():
        return
    col = _COLLECTOR.get()
    if col is not None:
        col.add(bad.reshape(-1), message)
        return
    i = int(np.flatnonzero(bad.reshape(-1))[0])
    n = bad.size
    raise ValueError(message(i) + (f" (sample index {i} of {n}, from 0)" if n > 1 else ""))


def _real(owner: str, name: str, value, unit: str):
    if isinstance(value, np.ndarray):
        if value.dtype.kind not in "fiu" or value.dtype == bool:
            raise ValueError(f"{owner}.{name} must be real numbers [{unit}], got an array of {value.dtype}")
        return value.astype(float, copy=False)
    if isinstance(value, bool) or not isinstance(value, (Real, np.floating, np.integer)):
        raise ValueError(f"{owner}.{name} must be a real number [{unit}], got {brief(value)}")
    return float(value)


def brief(value, limit: int = 60) -> str:
    """``repr(value)``, cut to ``limit`` characters with an ellipsis: how an error message echoes a value (a
    1 MB value is never echoed back whole).

    Examples
    --------
    >>> brief([0.5] * 1000, 20)
    '[0.5, 0.5, 0.5, 0.5,...'
    """
    text = " ".join(repr(value).split())  # one line: numpy writes the rows of an array on lines of their own
    return text if len(text) <= limit else text[:limit] + "..."


def finite(owner: str, name: str, value, unit: str):
    """Check a finite real number (or array of them); returns it as float (or float array)."""
    v = _real(owner, name, value, unit)
    if isinstance(v, np.ndarray):
        require(~np.isfinite(v), lambda i: f"{owner}.{name} must be finite [{unit}], got {brief(_plain(_pick(v, i)))}")
        return v
    if not math.isfinite(v):
        require(True, lambda i: f"{owner}.{name} must be finite [{unit}], got {brief(v)}")
    return v


def positive(owner: str, name: str, value, unit: str):
    """Check a finite, strictly positive number (or array)."""
    v = finite(owner, name, value, unit)
    if isinstance(v, float):
        if not v > 0.0 and math.isfinite(v):
            require(True, lambda i: f"{owner}.{name} must be > 0 [{unit}], got {brief(v)}")
        return v
    require(np.logical_not(v > 0.0) & np.isfinite(v),
            lambda i: f"{owner}.{name} must be > 0 [{unit}], got {brief(float(_pick(v, i)))}")
    return v


def nonnegative(owner: str, name: str, value, unit: str):
    """Check a finite number >= 0 (or array)."""
    v = finite(owner, name, value, unit)
    if isinstance(v, float):
        if not v >= 0.0 and math.isfinite(v):
            require(True, lambda i: f"{owner}.{name} must be >= 0 [{unit}], got {brief(v)}")
        return v
    require(np.logical_not(v >= 0.0) & np.isfinite(v),
            lambda i: f"{owner}.{name} must be >= 0 [{unit}], got {brief(float(_pick(v, i)))}")
    return v


def sign(owner: str, name: str, value) -> int:
    """Check a sign flag, +1 or -1."""
    if value not in (1, -1) or isinstance(value, bool):
        raise ValueError(f"{owner}.{name} must be +1 or -1, got {brief(value)}")
    return int(value)


def finite_array(name: str, value, ndim: int | None = None) -> np.ndarray:
    """Return a real float array after checking it is finite (and of the given rank)."""
    try:
        raw = np.asarray(value)
        if raw.dtype.kind == "c":
            raise ValueError(f"{name} must be real, got complex values")
        arr = raw.astype(float)
    except (TypeError, ValueError) as exc:
        msg = str(exc) if "must be real" in str(exc) else f"{name} must be an array of real numbers: {exc}"
        raise ValueError(msg) from None
    if ndim is not None and arr.ndim != ndim:
        raise ValueError(f"{name} must be {ndim}-dimensional, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} contains NaN or inf")
    return arr


_SCALARS = (int, float, str, bool, type(None), np.floating, np.integer, np.bool_)


def _take_unchecked(value, idx):
    """:func:`_take` without checks: every array in the dataclasses' ``__dict__`` indexed (fields, derived
    fields and cached values alike), the objects copied."""
    if is_batch(value):
        return value[idx]
    if not is_dataclass(value) or isinstance(value, type):
        return value
    changed = None
    for k, v in value.__dict__.items():
        if isinstance(v, _SCALARS):
            continue
        nv = _take_unchecked(v, idx)
        if nv is not v:
            if changed is None:
                changed = {}
            changed[k] = nv
    if changed is None:
        return value
    new = object.__new__(type(value))  # already checked: the subset of valid samples is valid
    new.__dict__.update(value.__dict__)
    new.__dict__.update(changed)
    return new


def _take(value, idx, check):
    if not check:
        return _take_unchecked(value, idx)
    if is_batch(value):
        return value[idx]
    if is_dataclass(value) and not isinstance(value, type):
        names = [f.name for f in fields(value) if f.init]
        changes = {k: _take(getattr(value, k), idx, check) for k in names}
        changed = {k: v for k, v in changes.items() if v is not getattr(value, k)}
        return replace(value, **changed) if changed else value
    return value


def take_samples(obj, idx, *, check: bool = True):
    """The samples ``idx`` of a parameter dataclass tree whose fields may be arrays over samples.

    Every array field (shape ``(N,)``) is indexed, nested dataclasses recursively; numbers and strings
    are kept.  With ``check`` the dataclasses are rebuilt with :func:`dataclasses.replace` (their checks
    run again on the kept samples); without, the objects are copied with their fields indexed, derived
    fields included (for objects already checked: the fast path of a running simulation).
    """
    return _take(obj, idx, check)

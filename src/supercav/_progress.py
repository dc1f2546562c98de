"""Progress of a long computation on a stream: a tqdm bar on a terminal, plain periodic lines otherwise.

The bottom of the house (like :mod:`supercav._atomic`): the Monte Carlo runner counts samples with it and
the command line wraps every long command in one.  The library never prints by itself: a job takes an
optional ``progress`` (this object, or any callable ``progress(done, total)``), default None.

A :class:`Progress` counts towards a ``total`` (``update(k)`` adds ``k``; calling it,
``progress(done, total)``, sets the position), or, with ``total=None``, shows the stage and the elapsed
time only.  On a terminal it draws a tqdm bar; on anything else (a log file, a pipe, CI) it writes one
plain line at most every ``every_s`` seconds and at the end, and a background
heartbeat keeps those lines coming while a single step runs long.
"""

from __future__ import annotations

import math
import sys
import threading
import time

__all__ = ["Progress"]


class Progress:
    """Progress on ``stream`` (default ``sys.stderr``).

    Parameters
    ----------
    total : int or None
        Units to complete; None: unknown (the stage and elapsed time are shown).
    stream : file, optional
        Default ``sys.stderr``.
    enabled : bool, optional
        Force on or off (default: on).
    label : str
        Name of the computation (the start of every line).
    every_s : float
        Seconds between the plain-text lines when ``stream`` is not a terminal.
    unit : str
        Name of the counted units (plural), e.g. ``"samples"``.
    heartbeat : bool
        Keep reporting while no update comes (a thread that wakes every ``max(every_s, 0.5)`` s).

    Examples
    --------
    >>> import io
    >>> buf = io.StringIO()
    >>> with Progress(4, stream=buf, every_s=0.0, label="demo", unit="steps", heartbeat=False) as p:
    ...     p.update(2)
    ...     p.update(2)
    >>> buf.getvalue().splitlines()[-1].startswith("demo: 100.0 % (4/4 steps")
    True
    """

    def __init__(self, total: int | None = None, stream=None, enabled: bool | None = None, label: str = "montecarlo",
                 every_s: float = 10.0, unit: str = "samples", heartbeat: bool = True):
        self.total = None if total is None else max(int(total), 0)
        self.stream = stream if stream is not None else sys.stderr
        self.enabled = True if enabled is None else bool(enabled)
        self.label = label
        self.stage = ""
        self.every_s = float(every_s)
        self.unit = unit
        self.done = 0
        self.t0 = time.perf_counter()
        self._last = self.t0
        self._closed = False
        self._lock = threading.Lock()
        isatty = getattr(self.stream, "isatty", None)
        try:
            self.tty = bool(isatty and isatty())
        except (ValueError, OSError):  # a closed stream
            self.tty = False
        self._bar = None
        self._stop = threading.Event()
        self._thread = None
        if not self.enabled:
            return
        if self.tty:
            from tqdm import tqdm

            self._bar = tqdm(total=self.total, desc=label, unit=unit.rstrip("s") or "it", file=self.stream,
                             dynamic_ncols=True, smoothing=0.1, leave=self.total is not None)
        if heartbeat:
            self._thread = threading.Thread(target=self._beat, name=f"progress-{label}", daemon=True)
            self._thread.start()

    # -- reporting ---------------------------------------------------------------------------------------

    def line(self) -> str:
        """The current state as one line of text."""
        el = time.perf_counter() - self.t0
        stage = f" {self.stage}" if self.stage else ""
        if self.total is None:
            return f"{self.label}:{stage} ({el:.0f} s elapsed)"
        rate = self.done / el if el > 0 else 0.0
        left = (self.total - self.done) / rate if rate > 0 else math.inf
        frac = self.done / self.total if self.total else 1.0
        eta = f"{left:.0f} s" if math.isfinite(left) else "?"
        return (f"{self.label}:{stage} {100 * frac:5.1f} % ({self.done}/{self.total} {self.unit}, "
                f"{rate:.3g}/s, ETA {eta})")

    def _write(self) -> None:
        self._last = time.perf_counter()
        try:
            self.stream.write(self.line() + "\n")
            self.stream.flush()
        except (ValueError, OSError):  # the stream was closed under us: stop reporting
            self.enabled = False

    def _beat(self) -> None:
        period = max(self.every_s, 0.5)
        while not self._stop.wait(period if self._bar is None else 0.5):
            with self._lock:
                if self._closed or not self.enabled:
                    return
                if self._bar is not None:
                    self._bar.refresh()
                elif time.perf_counter() - self._last >= self.every_s:
                    self._write()

    # -- the counting interface --------------------------------------------------------------------------

    def update(self, k: int = 1) -> None:
        """``k`` more units done."""
        with self._lock:
            self.done += int(k)
            if not self.enabled or self._closed:
                return
            if self._bar is not None:
                self._bar.update(int(k))
                return
            finished = self.total is not None and self.done >= self.total
            if time.perf_counter() - self._last >= self.every_s or finished:
                self._write()

    def __call__(self, done: int, total: int | None = None) -> None:
        """Set the position: ``done`` of ``total`` (the callback form the jobs take)."""
        if total is not None and total != self.total:
            with self._lock:
                self.total = max(int(total), 0)
                if self._bar is not None:
                    self._bar.total = self.total
        self.update(int(done) - self.done)

    def set_stage(self, text: str) -> None:
        """Name the current stage (shown on the bar at once; in the next plain line otherwise, so that a
        short command writes nothing)."""
        with self._lock:
            self.stage = str(text)
            if self._bar is not None and self.enabled and not self._closed:
                self._bar.set_description(f"{self.label}: {self.stage}" if self.stage else self.label)

    def close(self) -> None:
        """Stop reporting (the bar is closed; the heartbeat stops)."""
        with self._lock:
            if self._closed:
                return
            self._closed = True
            self._stop.set()
            if self._bar is not None:
                self._bar.close()
        if self._thread is not None and self._thread is not threading.current_thread():
            self._thread.join(timeout=2.0)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False

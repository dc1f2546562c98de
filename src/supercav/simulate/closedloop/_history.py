"""Past states of one run of a delay model: cubic Hermite interpolation between step nodes.

Private to :mod:`supercav.simulate.closedloop`; one :class:`History` per run (runs of a batch
step to their own event times, so each has its own nodes).
"""

from __future__ import annotations

import bisect

import numpy as np

from supercav._validate import brief


class History:
    """Past states of one run: cubic Hermite interpolation between its step nodes.

    Each accepted step stores its end state and the derivative at both of its
    ends (left and right limits differ where the input jumps), so the
    interpolant is third-order accurate on every step [Bellen2003, sec. 4.1].

    Parameters
    ----------
    history : ndarray (n,) or callable
        The state for ``t < t0``: a constant, or ``h(t) -> x`` [state units].
    n : int
        Number of states.
    t0 : float
        Start time [s].
    x0 : ndarray (n,)
        State at ``t0``.
    """

    def __init__(self, history, n: int, t0: float, x0: np.ndarray):
        self.n = n
        if callable(history):
            self.func, self.const = history, None
        else:
            h = np.asarray(history, dtype=float)
            if h.shape != (n,):
                raise ValueError(f"SimulationSpec.history must have shape ({n},) (one value per state),"
                                 f" got {h.shape}")
            self.func, self.const = None, h
        self.t = [t0]
        self.x = [x0.copy()]
        self.d_right = [None]   # derivative at node k, start of step k -> k+1
        self.d_left = [None]    # derivative at node k, end of step k-1 -> k

    def before_start(self, td: float) -> np.ndarray:
        if self.const is not None:
            return self.const
        v = np.asarray(self.func(td), dtype=float)
        if v.shape != (self.n,) or not np.isfinite(v).all():
            raise ValueError(f"SimulationSpec.history(t) must return a finite array of shape ({self.n},)"
                             f" for t < 0, got {brief(v)} at t = {td:g} s")
        return v

    def __call__(self, td: float) -> np.ndarray:
        """The state [state units] at time ``td`` [s] <= the last node."""
        if td < self.t[0]:
            return self.before_start(td)
        k = bisect.bisect_right(self.t, td) - 1
        if k >= len(self.t) - 1:
            return self.x[-1]   # td at (or within rounding of) the last node
        ta, tb = self.t[k], self.t[k + 1]
        h = tb - ta
        s = (td - ta) / h
        s2, s3 = s * s, s * s * s
        return ((2 * s3 - 3 * s2 + 1) * self.x[k] + (s3 - 2 * s2 + s) * h * self.d_right[k]
                + (3 * s2 - 2 * s3) * self.x[k + 1] + (s3 - s2) * h * self.d_left[k + 1])

    def push(self, d_start, t_end, x_end, d_end, keep_after: float):
        """Store an accepted step: derivative at its start, its end time, state and derivative."""
        self.d_right[-1] = d_start
        self.t.append(t_end)
        self.x.append(x_end.copy())
        self.d_left.append(d_end)
        self.d_right.append(None)
        if len(self.t) > 4096:
            k = bisect.bisect_right(self.t, keep_after) - 2
            if k > 1024:
                del self.t[1:k], self.x[1:k], self.d_right[1:k], self.d_left[1:k]


def delayed_states(hists, t, delay: float) -> np.ndarray:
    """States ``(N, n)`` of the runs ``hists`` a ``delay`` [s] before ``t`` (float or (N,))."""
    if len(hists) == 1:
        return hists[0](float(np.ravel(t)[0]) - delay)[None, :]
    ts = np.broadcast_to(np.asarray(t, dtype=float), (len(hists),))
    return np.stack([h(float(ti) - delay) for h, ti in zip(hists, ts)])

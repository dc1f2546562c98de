"""Periodic orbits (tail slap) in the tail of a closed-loop run.

The orbit is found from the upward zero crossings of one signal after its
mean over the tail is removed, with hysteresis so that noise or small
harmonics do not count as crossings.  A periodic orbit is accepted when the
periods between crossings (or between every second or third crossing, for an
orbit that crosses several times per period) agree within ``rtol`` and the
peak-to-peak amplitude of the signal does not drift by more than ``rtol``
across the cycles, which rejects decaying and growing oscillations.

With a planing output the orbit's wall contacts are analysed as well (:class:`TailSlaps`).  The
orbit found from ``w`` is the slow envelope (porpoising) of the motion; within each of its wall
episodes the tail may strike the same wall several times in quick succession, which is what the
literature calls tail slap.  Both are reported: the envelope period, and the slaps per episode, their
frequency and contact durations.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from supercav._validate import brief
from supercav.simulate.response import TimeResponse

__all__ = ["LimitCycle", "LimitCycleSearch", "TailSlaps", "find_limit_cycle", "detect_limit_cycle",
           "tail_slaps"]


@dataclass(frozen=True)
class TailSlaps:
    """The wall contacts of a periodic orbit, grouped into wall episodes.

    A contact is an interval with a nonzero planing output (its ends refined by the located
    switching events); consecutive contacts belong to one episode while they are on the same wall
    (the sign of the planing force) and less than a quarter of the envelope period apart.

    Attributes
    ----------
    n_contacts, n_episodes : int
        Contacts and whole episodes inside the orbit's window.
    slaps_per_episode : float
        Mean number of contacts per episode.
    slaps_range : tuple of int
        Fewest and most contacts in one episode.
    slap_frequency : float or None
        Contacts per second within an episode [Hz]: the mean over episodes of ``(n - 1)`` over the time
        from the first to the last contact start; None when no episode has two contacts.
    slap_interval : float or None
        ``1 / slap_frequency`` [s].
    contact_duration : tuple of float
        Shortest, mean and longest contact [s].
    episode_duration : float
        Mean time from the first contact start to the last contact end of an episode [s].
    walls : tuple of int
        The wall of each episode: the sign of its planing force (+1 or -1).
    """

    n_contacts: int
    n_episodes: int
    slaps_per_episode: float
    slaps_range: tuple
    slap_frequency: float | None
    slap_interval: float | None
    contact_duration: tuple
    episode_duration: float
    walls: tuple


@dataclass(frozen=True, eq=False)
class LimitCycle:
    """A periodic orbit and its metrics, over a whole number of cycles.

    Attributes
    ----------
    signal : str
        The signal whose crossings define the cycles.
    period : float
        Mean period [s].
    frequency : float
        ``1 / period`` [Hz].
    n_cycles : int
        Whole cycles analysed.
    t_start, t_end : float
        Window of those cycles [s].
    period_spread : float
        Largest relative deviation of one cycle's period from the mean.
    amplitude_spread : float
        Relative change of the signal's peak-to-peak value across the cycles.
    peak_to_peak : dict of str -> float
        ``max - min`` of every state over the window [state units].
    mean : dict of str -> float
        Time mean of every state over the window [state units].
    deflection_peak_to_peak : dict of str -> float
        ``max - min`` of every actual deflection [rad].
    planing_output : str or None
        Name of the output used for planing.
    planing_fraction : float or None
        Fraction of the time with a nonzero planing output, in [0, 1];
        refined with the located switching events when there are any.
    peak_planing_force : float or None
        Largest ``|planing output|`` over the window [output units, N].
    slaps : TailSlaps or None
        The wall contacts within the window, by episode (None without planing output or contact).
    """

    signal: str
    period: float
    frequency: float
    n_cycles: int
    t_start: float
    t_end: float
    period_spread: float
    amplitude_spread: float
    peak_to_peak: dict
    mean: dict
    deflection_peak_to_peak: dict
    planing_output: str | None
    planing_fraction: float | None
    peak_planing_force: float | None
    slaps: TailSlaps | None = None


@dataclass(frozen=True)
class LimitCycleSearch:
    """Outcome of :func:`find_limit_cycle`: the orbit, or None with the reason."""

    cycle: LimitCycle | None
    reason: str


#: A tail whose range is at most this share of the whole run's range has settled (what is left is rounding).
SETTLED_SHARE = 1e-9


def _signal(result: TimeResponse, name: str) -> np.ndarray:
    if name in result.state_names:
        return result.state(name)
    if name in result.outputs:
        return np.asarray(result.outputs[name], dtype=float)
    raise ValueError(f"unknown signal {name!r}: states are {', '.join(result.state_names)}; outputs are"
                     f" {', '.join(result.outputs) or 'none'}")


def _upward_crossings(t, s, hyst):
    """Times of upward zero crossings of ``s``, each after a dip below ``-hyst``."""
    up = np.nonzero((s[:-1] < 0.0) & (s[1:] >= 0.0))[0] + 1
    lows = np.concatenate([[0], np.cumsum(s < -hyst)])   # lows[i] = count of s[:i] below -hyst
    out, last = [], 0
    for i in up:
        if lows[i] - lows[last] > 0:
            out.append(t[i - 1] - s[i - 1] * (t[i] - t[i - 1]) / (s[i] - s[i - 1]))
            last = i
    return np.array(out)


def _planing_fraction(t, contact, events, t0, t1):
    """Fraction of [t0, t1] in contact: samples, refined by located switching times."""
    inside = [e for e in events if t0 < e < t1]
    if not inside:
        w = np.diff(t)
        c = contact.astype(float)
        return float(np.sum(w * 0.5 * (c[:-1] + c[1:])) / (t[-1] - t[0]))
    bounds = [t0, *inside, t1]
    # the contact between two located events is that of the records strictly inside; an interval shorter than a
    # record interval has none, and takes the state of its neighbour toggled (each event switches the contact)
    states = []
    for a, b in zip(bounds[:-1], bounds[1:]):
        sel = (t > a) & (t < b)
        states.append(bool(np.mean(contact[sel]) >= 0.5) if np.any(sel) else None)
    if all(s is None for s in states):
        states[0] = bool(contact[np.argmin(np.abs(t - 0.5 * (bounds[0] + bounds[1])))])
    for k in range(1, len(states)):   # forward from a known interval, then backward
        if states[k] is None and states[k - 1] is not None:
            states[k] = not states[k - 1]
    for k in range(len(states) - 2, -1, -1):
        if states[k] is None:
            states[k] = not states[k + 1]
    on_time = sum((b - a) * st for a, b, st in zip(bounds[:-1], bounds[1:], states))
    return on_time / (t1 - t0)


def find_limit_cycle(result: TimeResponse, signal: str = "w", *, planing_output: str | None = None,
                     transient_fraction: float = 0.5, rtol: float = 0.02, min_cycles: int = 3,
                     hysteresis: float = 0.1) -> LimitCycleSearch:
    """Look for a periodic orbit in the tail of a run.

    Parameters
    ----------
    result : TimeResponse
        A single run (``result.run(i)`` picks run ``i`` of N runs).
    signal : str
        State (or output) whose upward crossings of its tail mean define the
        cycles, e.g. the heave velocity ``"w"``.
    planing_output : str, optional
        Name of an output of ``result.outputs`` that is nonzero (or True)
        while planing, e.g. the planing force [N].
    transient_fraction : float
        Fraction of the run discarded as transient, in [0, 1).
    rtol : float
        Relative tolerance on the agreement of the periods and on the drift
        of the amplitude across cycles, > 0.
    min_cycles : int
        Whole cycles required, >= 2.
    hysteresis : float
        Dip below the mean required between two crossings, as a fraction of
        the signal's half range, in [0, 1).

    Returns
    -------
    LimitCycleSearch
        ``cycle`` is None when no periodic orbit is found, and ``reason``
        says why (run stopped, signal settled, too few cycles, inconsistent
        periods, drifting amplitude).
    """
    if not isinstance(result, TimeResponse):
        raise TypeError("result must be a TimeResponse")
    if result.n_runs is not None:
        raise ValueError("find_limit_cycle needs a single run: use result.run(i) for run i of N runs")
    if not 0.0 <= transient_fraction < 1.0:
        raise ValueError(f"transient_fraction must be in [0, 1), got {brief(transient_fraction)}")
    if not rtol > 0.0:
        raise ValueError(f"rtol must be > 0, got {brief(rtol)}")
    if int(min_cycles) != min_cycles or min_cycles < 2:
        raise ValueError(f"min_cycles must be an integer >= 2, got {brief(min_cycles)}")
    if not 0.0 <= hysteresis < 1.0:
        raise ValueError(f"hysteresis must be in [0, 1), got {brief(hysteresis)}")
    sig_all = _signal(result, signal)
    contact_all = None
    if planing_output is not None:
        if planing_output not in result.outputs:
            raise ValueError(f"unknown planing output {planing_output!r}; outputs are"
                             f" {', '.join(result.outputs) or 'none (the model has no outputs method)'}")
        contact_all = np.asarray(result.outputs[planing_output], dtype=float)
    if result.stopped:
        return LimitCycleSearch(None, f"the run stopped before t_end ({result.message}): no periodic orbit")
    t = result.t
    t_cut = t[0] + transient_fraction * (t[-1] - t[0])
    tail = t >= t_cut
    tt, s = t[tail], sig_all[tail] - np.mean(sig_all[tail])
    span = float(np.ptp(s)) if s.size else 0.0
    scale = float(np.max(np.abs(sig_all[tail]))) if s.size else 0.0
    # settled: what is left in the tail is rounding, not motion (a share of the run's own range, so that the
    # crossings of numerical noise around a settled value are never read as a period)
    floor = max(SETTLED_SHARE * float(np.ptp(sig_all)), 1e-12 * scale, np.finfo(float).tiny)
    if s.size < 4 * min_cycles or span <= floor:
        return LimitCycleSearch(None, f"{signal!r} is constant over the tail (range {span:.3g}): the response"
                                " settled, no oscillation")
    tc = _upward_crossings(tt, s, hysteresis * 0.5 * span)
    # a drift crosses its mean once, an oscillation at least once each way: one crossing is no oscillation,
    # an up and a down crossing without a whole cycle are too few cycles, not no oscillation
    if tc.size + _upward_crossings(tt, -s, hysteresis * 0.5 * span).size < 2:
        return LimitCycleSearch(None, f"{signal!r} does not oscillate in the tail (t >= {t_cut:.4g} s):"
                                " the response settles or drifts without a periodic orbit")
    if tc.size < min_cycles + 1:
        return LimitCycleSearch(None, f"only {tc.size - 1} whole oscillation cycle(s) of {signal!r}"
                                f" in the tail (t >= {t_cut:.4g} s); need {min_cycles}: too few to judge a"
                                " periodic orbit (a longer run has more)")
    reasons = []
    for k in (1, 2, 3):
        marks = tc[::k]
        if marks.size < min_cycles + 1:
            break
        periods = np.diff(marks)
        p = float(np.mean(periods))
        p_spread = float(np.max(np.abs(periods - p)) / p)
        if p_spread > rtol:
            reasons.append(f"grouping {k}: periods differ by up to {100 * p_spread:.3g}%")
            continue
        amps = np.array([np.ptp(s[(tt >= a) & (tt <= b)]) for a, b in zip(marks[:-1], marks[1:])])
        a_spread = float((np.max(amps) - np.min(amps)) / np.mean(amps))
        if a_spread > rtol:
            trend = "decaying" if amps[-1] < amps[0] else "growing"
            return LimitCycleSearch(None, f"the cycle amplitude of {signal!r} drifts by {100 * a_spread:.3g}%"
                                    f" across {amps.size} cycles (> rtol = {100 * rtol:.3g}%): a {trend}"
                                    " oscillation, not a periodic orbit")
        return LimitCycleSearch(_metrics(result, signal, marks, p, p_spread, a_spread, planing_output,
                                         contact_all), "periodic orbit found")
    return LimitCycleSearch(None, f"no consistent period for {signal!r} (rtol = {100 * rtol:.3g}%): "
                            + "; ".join(reasons))


def _metrics(result, signal, marks, period, p_spread, a_spread, planing_output, contact_all):
    t0, t1 = float(marks[0]), float(marks[-1])
    win = (result.t >= t0) & (result.t <= t1)
    tw = result.t[win]
    ptp = {nm: float(np.ptp(result.x[win, i])) for i, nm in enumerate(result.state_names)}
    wts = np.diff(tw)
    mean = {nm: float(np.sum(0.5 * wts * (result.x[win, i][1:] + result.x[win, i][:-1])) / (tw[-1] - tw[0]))
            for i, nm in enumerate(result.state_names)}
    dptp = {nm: float(np.ptp(result.u[win, i])) for i, nm in enumerate(result.input_names)}
    frac = peak = slaps = None
    if planing_output is not None:
        o = contact_all[win]
        frac = _planing_fraction(tw, o != 0.0, result.events.get("switching", ()), t0, t1)
        peak = float(np.max(np.abs(o)))
        slaps = tail_slaps(result.t, contact_all, result.events.get("switching", ()), t0, t1, period)
    return LimitCycle(signal=signal, period=period, frequency=1.0 / period, n_cycles=int(marks.size - 1),
                      t_start=t0, t_end=t1, period_spread=p_spread, amplitude_spread=a_spread,
                      peak_to_peak=ptp, mean=mean, deflection_peak_to_peak=dptp,
                      planing_output=planing_output, planing_fraction=frac, peak_planing_force=peak,
                      slaps=slaps)


def _contacts(t, force, events):
    """Contact intervals ``(start, end, wall)`` of a planing output; ends at the located events."""
    on = force != 0.0
    ev = np.sort(np.asarray(list(events), dtype=float))

    def edge(i):  # the transition between samples i and i + 1
        k = int(np.searchsorted(ev, t[i], side="left"))
        return float(ev[k]) if k < ev.size and ev[k] <= t[i + 1] else float(0.5 * (t[i] + t[i + 1]))

    d = np.diff(on.astype(np.int8))
    ups, downs = np.nonzero(d == 1)[0], np.nonzero(d == -1)[0]
    out = []
    for i in ups:
        later = downs[downs > i]
        if later.size == 0:
            break  # still in contact at the end of the run
        j = int(later[0])
        seg = force[i + 1:j + 1]
        out.append((edge(i), edge(j), int(np.sign(seg[np.argmax(np.abs(seg))]))))
    return out


def tail_slaps(t, force, events, t0: float, t1: float, period: float) -> TailSlaps | None:
    """Group the wall contacts inside ``[t0, t1]`` into episodes (see :class:`TailSlaps`).

    Parameters
    ----------
    t : ndarray
        Record times [s].
    force : ndarray
        Planing output at those times (nonzero in contact) [N].
    events : sequence of float
        Located contact switching times [s].
    t0, t1 : float
        Window [s] (whole envelope cycles); only episodes entirely inside it count.
    period : float
        Envelope period [s]: contacts more than a quarter of it apart start a new episode.

    Returns
    -------
    TailSlaps or None
        None when no whole episode lies in the window.
    """
    contacts = [c for c in _contacts(np.asarray(t, float), np.asarray(force, float), events)]
    episodes = []
    for c in contacts:
        if episodes and episodes[-1][-1][2] == c[2] and c[0] - episodes[-1][-1][1] < 0.25 * period:
            episodes[-1].append(c)
        else:
            episodes.append([c])
    # whole episodes only: inside the window, and not cut by the start or the end of the record
    episodes = [e for e in episodes if e[0][0] >= t0 and e[-1][1] <= t1]
    if not episodes:
        return None
    counts = np.array([len(e) for e in episodes])
    freqs = [(len(e) - 1) / (e[-1][0] - e[0][0]) for e in episodes if len(e) > 1 and e[-1][0] > e[0][0]]
    dur = np.array([c[1] - c[0] for e in episodes for c in e])
    f = float(np.mean(freqs)) if freqs else None
    return TailSlaps(n_contacts=int(counts.sum()), n_episodes=len(episodes), slaps_per_episode=float(counts.mean()),
                     slaps_range=(int(counts.min()), int(counts.max())), slap_frequency=f,
                     slap_interval=None if f is None else 1.0 / f,
                     contact_duration=(float(dur.min()), float(dur.mean()), float(dur.max())),
                     episode_duration=float(np.mean([e[-1][1] - e[0][0] for e in episodes])),
                     walls=tuple(e[0][2] for e in episodes))


def detect_limit_cycle(result: TimeResponse, signal: str = "w", *, planing_output: str | None = None,
                       transient_fraction: float = 0.5, rtol: float = 0.02) -> LimitCycle | None:
    """The periodic orbit in the tail of ``result``, or None (see :func:`find_limit_cycle` for why).

    Examples
    --------
    >>> import numpy as np
    >>> from supercav.simulate.closedloop import SimulationSpec, simulate_closed_loop, zero_policy
    >>> class Oscillator:
    ...     state_names, input_names = ("w", "q"), ("u",)
    ...     def rhs(self, t, x, u):
    ...         return np.array([x[1], -x[0]])
    >>> r = simulate_closed_loop(Oscillator(), [1.0, 0.0], zero_policy(1), SimulationSpec(60.0, 0.01))
    >>> round(detect_limit_cycle(r).period, 4)
    6.2832
    """
    return find_limit_cycle(result, signal, planing_output=planing_output,
                            transient_fraction=transient_fraction, rtol=rtol).cycle

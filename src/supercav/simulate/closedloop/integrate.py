"""Fixed-step nonlinear closed-loop integration with located events, for one run or N runs.

The augmented state is the model state followed by the deflections of the actuators that have
a lag.  Each step is one classical Runge-Kutta step (order 4) of the augmented system.  The node
grid (equal steps ``k dt``, or growing steps, :attr:`SimulationSpec.nodes`) is merged with the
control sample instants ``j T`` and, for a delay model, the breakpoints ``k tau`` (k = 1..4)
where the derivatives of the solution jump [Bellen2003, sec. 3.1], so that no step straddles a
jump of the right-hand side.

N runs (``x0`` of shape ``(N, n)``) advance together on the shared nodes.  Everything else is
per run: a run whose switching function (``model.switching``, the planing contact) or kink
function (a command crossing its actuator's position limit, under continuous control) changes
sign over a step has the first root located by the Illinois variant of regula falsi on the step
fraction ``theta``, each trial being a Runge-Kutta step of ``theta h`` from the step start
[Hairer1993, sec. II.6]; that run's step is accepted at the far side of the root and restarted
from there toward the common node, so that no step integrates across the kink and the method
keeps its order.  A run that diverges is frozen (it holds its last state) while the others go
on.  Every operation acts row by row: a run's result does not depend on the other runs of its
batch, to the last bit.

References: [Hairer1993] Hairer, Norsett, Wanner, Solving Ordinary Differential Equations I,
2nd ed., Springer 1993.  [Bellen2003] Bellen, Zennaro, Numerical Methods for Delay Differential
Equations, OUP 2003.
"""

from __future__ import annotations

import math

import numpy as np

from supercav._validate import brief, finite_array
from supercav.simulate.closedloop._grid import node_schedule
from supercav.simulate.closedloop._history import History
from supercav.simulate.closedloop._plant import Plant, actuator_arrays
from supercav.simulate.closedloop._record import Book
from supercav.simulate.closedloop._stepping import Stepper
from supercav.simulate.closedloop.spec import Actuator, SimulationSpec
from supercav.simulate.response import TimeResponse

__all__ = ["simulate_closed_loop"]


def _per_state(value, n, field_name):
    arr = np.asarray(value, dtype=float)
    if arr.ndim == 1 and arr.size != n:
        raise ValueError(f"SimulationSpec.{field_name} must be a scalar or have one value per state ({n}),"
                         f" got {arr.size}")
    return np.broadcast_to(arr, (n,)).copy()


def _bounds(value, N, n):
    """Divergence bounds (N, n), one row per run."""
    arr = np.asarray(value, dtype=float)
    if arr.ndim == 2:
        if arr.shape != (N, n):
            raise ValueError(f"SimulationSpec.divergence_limit per run must have shape ({N}, {n}), got {arr.shape}")
        return arr
    return np.broadcast_to(_per_state(arr, n, "divergence_limit"), (N, n)).copy()


def _check_model(model):
    for attr in ("state_names", "input_names"):
        if not hasattr(model, attr):
            raise TypeError(f"the model must have {attr!r} (tuple of str)")
    delay = getattr(model, "delay", None)
    if delay is not None:
        if isinstance(delay, bool) or not isinstance(delay, (int, float, np.floating, np.integer)) \
                or not math.isfinite(float(delay)) or float(delay) < 0:
            raise ValueError(f"model.delay must be a finite number >= 0 [s] or None, got {brief(delay)}")
        delay = float(delay) if float(delay) > 0 else None
    if delay is not None and not callable(getattr(model, "rhs_delayed", None)):
        raise TypeError("a model with a delay must provide rhs_delayed(t, x, u, x_delayed)")
    if delay is None and not callable(getattr(model, "rhs", None)):
        raise TypeError("the model must provide rhs(t, x, u) -> xdot")
    return delay


def _initial(x0, u_trim, index, n, m, names, inames):
    """``(X0 (N, n), U0 (N, m), index (N,), single)`` from the arguments."""
    X0 = finite_array("x0", x0)
    if X0.ndim == 1:
        if X0.shape != (n,):
            raise ValueError(f"x0 must have one value per state ({n}: {', '.join(names)}), got shape {X0.shape}")
        single, X0 = True, X0[None, :]
    elif X0.ndim == 2 and X0.shape[0] >= 1:
        if X0.shape[1] != n:
            raise ValueError(f"x0 must have one value per state ({n}: {', '.join(names)}) in each row, got shape"
                             f" {X0.shape}")
        single = False
    else:
        raise ValueError(f"x0 must have shape (n,) for one run or (N, n) for N runs, got shape {X0.shape}")
    N = X0.shape[0]
    U0 = np.zeros(m) if u_trim is None else finite_array("u_trim", u_trim)
    if U0.shape not in ((m,), (N, m)):
        raise ValueError(f"u_trim must have one value per input ({m}: {', '.join(inames)})"
                         + ("" if single else f", or shape ({N}, {m})") + f", got shape {U0.shape}")
    U0 = np.broadcast_to(U0, (N, m)).copy()
    if index is None:
        index = np.arange(N)
    else:
        index = np.asarray(index)
        if index.shape != (N,) or index.dtype.kind not in "iu" or np.any(index < 0):
            raise ValueError(f"index must be {N} integers >= 0 (one per run), got {brief(index)}")
    return X0, U0, index, single


def simulate_closed_loop(model, x0, policy, spec: SimulationSpec, *, u_trim=None, index=None) -> TimeResponse:
    """Simulate a nonlinear model under a controller policy with actuators, sampling and noise.

    Parameters
    ----------
    model : ClosedLoopModel or DelayedModel
        ``state_names``, ``input_names``, ``rhs(t, x, u)``; optional
        ``switching(x)``, ``outputs(x, u)``, or ``delay`` with
        ``rhs_delayed(t, x, u, x_delayed)``; ``batched = True`` (and ``take``)
        for a model that takes a sample axis (see :mod:`supercav.simulate.closedloop`).
    x0 : array_like, shape (n,) or (N, n)
        Initial state [state units], finite: one run, or N runs advanced
        together on one node grid.
    policy : callable
        ``policy(t, x_measured) -> u_command`` [rad]; called at each sample
        instant with sample-and-hold, or at every Runge-Kutta stage (and
        event-location trial) under continuous control.  A batched policy
        (:func:`linear_state_feedback`) takes the states of the runs
        ``(N, n)`` at once, of any subset of them (runs stop, events are
        located run by run): one that holds per-run data provides
        ``take(idx)``; any other policy is called run by run.
    spec : SimulationSpec
        Step grid, control period, actuators (values may be arrays, one per
        run), noise, divergence bounds (one per run and state possible).
    u_trim : array_like, shape (m,) or (N, m), optional
        Initial deflections [rad] of the actuators that have a state (a lag
        or a rate limit); default zero.  Must lie within the deflection
        limits.
    index : array_like of int, shape (N,), optional
        Global indices of the N runs, default ``arange(N)``: run ``i`` draws
        its measurement noise from ``SeedSequence(spec.seed,
        spawn_key=(index[i],))``, so a run's noise does not depend on its
        batch.  (A single run draws from ``SeedSequence(spec.seed)``.)

    Returns
    -------
    TimeResponse
        ``t`` (T,) and ``x`` (T, n) for one run; ``x`` (N, T, n), inputs
        (N, T, m), outputs (N, T) for N runs, a run that stopped holding its
        last state.  ``stopped`` is True (per run) with a message naming the
        state and the time when the state exceeded ``spec.divergence_limit``
        or stopped being finite; no array holds NaN or inf.  ``events``:
        ``"switching"`` (located sign changes of ``model.switching`` [s]),
        ``"switching_sign"`` (the sign after each), ``"position_saturation"``
        and ``"rate_saturation"`` (input name -> intervals [s]), for N runs
        one entry per run.  ``saturation``: per input a
        :class:`SaturationSummary` (totals as arrays (N,) for N runs).
        ``info``: ``n_steps`` (accepted steps, per run), ``dt``, ``spec``,
        ``saturated_time`` (time [s] with any actuator at a limit) and
        ``switching_positive_time`` (time [s] with ``switching > 0``, e.g. in
        planing contact), per run.

    Raises
    ------
    ValueError
        Bad sizes, non-finite ``x0``, a delay model without
        ``spec.history``, a step longer than the delay or than an actuator
        time constant, a policy returning the wrong shape; for one run also
        ``x0`` beyond the divergence limit or ``u_trim`` beyond a deflection
        limit (a run of a batch stops at ``t = 0`` with the reason instead).

    Examples
    --------
    >>> import numpy as np
    >>> from supercav.simulate.closedloop import SimulationSpec, zero_policy
    >>> class Decay:
    ...     state_names, input_names = ("x",), ("u",)
    ...     def rhs(self, t, x, u):
    ...         return -x + u
    >>> r = simulate_closed_loop(Decay(), [1.0], zero_policy(1), SimulationSpec(t_end=1.0, dt=0.01))
    >>> round(float(r.x[-1, 0]), 9) == round(float(np.exp(-1.0)), 9)
    True
    >>> rb = simulate_closed_loop(Decay(), [[1.0], [2.0]], zero_policy(1), SimulationSpec(t_end=1.0, dt=0.01))
    >>> rb.x.shape, bool(rb.x[0, -1, 0] == r.x[-1, 0])
    ((2, 101, 1), True)
    """
    if not isinstance(spec, SimulationSpec):
        raise TypeError("spec must be a SimulationSpec")
    if not callable(policy):
        raise TypeError("policy must be a callable policy(t, x_measured) -> u_command")
    delay = _check_model(model)
    names, inames = tuple(model.state_names), tuple(model.input_names)
    n, m = len(names), len(inames)
    X0, U0, index, single = _initial(x0, u_trim, index, n, m, names, inames)
    N = X0.shape[0]
    runs = getattr(policy, "n_runs", None)
    if runs is not None and runs != N:
        raise ValueError(f"the policy holds data for {runs} runs, x0 has {N}")
    bound = _bounds(spec.divergence_limit, N, n)
    noise = None
    if spec.noise_std is not None:
        noise = _per_state(spec.noise_std, n, "noise_std")
        noise = noise if np.any(noise > 0) else None
    # the largest step [s]: dt with equal steps (the last may be shorter), else the grown one
    max_step = spec.dt if not spec.growing else float(np.max(np.diff(spec.nodes))) * (1 - 1e-12)
    if delay is None and spec.history is not None:
        raise ValueError("SimulationSpec.history is set but the model has no delay")
    hists = None
    if delay is not None:
        if spec.history is None:
            raise ValueError(
                f"the model has a delay of {delay:g} s: SimulationSpec.history must give the state for"
                " t < 0 (a constant array of one value per state or a callable h(t) -> x)")
        if max_step > delay:
            raise ValueError(f"SimulationSpec.dt = {spec.dt:g} s must be <= the model delay {delay:g} s"
                             " (the delayed state must lie in the computed past)")
        hist = spec.history
        if not callable(hist) and np.ndim(hist) == 2 and hist.shape[0] != N:
            raise ValueError(f"SimulationSpec.history per run must have shape ({N}, {n}), got {hist.shape}")
        hists = [History(hist if callable(hist) or np.ndim(hist) == 1 else hist[i], n, 0.0, X0[i])
                 for i in range(N)]
    acts = spec.actuators if spec.actuators is not None else tuple(Actuator() for _ in range(m))
    if len(acts) != m:
        raise ValueError(f"SimulationSpec.actuators must have one Actuator per input ({m}: "
                         f"{', '.join(inames)}), got {len(acts)}")
    arrays = actuator_arrays(acts, N)
    for j, a in enumerate(acts):
        if a.has_lag and max_step > float(np.min(a.time_constant)):
            raise ValueError(
                f"SimulationSpec.dt = {spec.dt:g} s exceeds the time constant {float(np.min(a.time_constant)):g} s"
                f" of the actuator of {inames[j]!r}: the explicit RK4 step must be <= every actuator time_constant")
    rngs = None
    if noise is not None:
        seqs = ([np.random.SeedSequence(spec.seed)] if single else
                [np.random.SeedSequence(spec.seed, spawn_key=(int(i),)) for i in index])
        rngs = [np.random.default_rng(s) for s in seqs]
    continuous = spec.control_period is None
    plant = Plant(model, policy, n=n, m=m, names=names, input_names=inames, delay=delay, single=single,
                  continuous=continuous, acts=arrays, bound=bound, noise=noise,
                  kinks=spec.locate_kinks and continuous, hists=hists, rngs=rngs, rows=np.arange(N))
    book = Book(N, n, m, switching=plant._sw is not None, ideal=plant.ideal)
    y = np.concatenate([X0, U0[:, plant.lag]], axis=1) if plant.nlag else X0.copy()
    ramp = U0[:, plant.ramp].copy()
    start_bad = _start_checks(plant, X0, U0, acts, bound, names, inames)
    if single and start_bad:
        raise ValueError(start_bad[0][1])
    times, flags = node_schedule(spec, delay)
    stepper = Stepper(plant, book, spec, times, flags)
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        stepper.run(y, ramp, start_bad)
    if not book.rec_t:
        raise ValueError(f"the run stopped before the first record: {book.message[0]}")
    return book.response(single=single, names=names, input_names=inames, t_end=float(times[-1]), spec=spec,
                         index=index)


def _start_checks(plant, X0, U0, acts, bound, names, inames):
    """Runs that cannot start: ``[(row, reason)]`` (x0 beyond its bound, a stateful actuator
    starting beyond its deflection limit)."""
    bad = []
    over = np.abs(X0) > bound
    for r in np.flatnonzero(over.any(axis=1)):
        i = int(np.flatnonzero(over[r])[0])
        at = "" if X0.shape[0] == 1 else f"run {r}: "
        bad.append((int(r), f"{at}x0[{i}] = {X0[r, i]:g} ({names[i]}) already exceeds the divergence limit"
                            f" {np.broadcast_to(bound, X0.shape)[r, i]:g}"))
    state = np.array([a.has_state for a in acts], dtype=bool)
    out = (np.abs(U0) > plant.lim) & state
    for r in np.flatnonzero(out.any(axis=1)):
        if any(b[0] == r for b in bad):
            continue
        j = int(np.flatnonzero(out[r])[0])
        at = f"u_trim[{j}]" if X0.shape[0] == 1 else f"run {r}: u_trim[{r}, {j}]"
        bad.append((int(r), f"{at} = {U0[r, j]:g} rad ({inames[j]}) lies outside the deflection limit"
                            f" +-{np.broadcast_to(plant.lim, U0.shape)[r, j]:g} rad of its actuator"))
    return bad

"""Paths of batched and per-run data that no other fast test reaches, each against an independent reference:

- :class:`ScheduledStateFeedback` with one cavitation number per run (sigma of shape (N,)): the command of
  each run is the bilinear gain at its own sigma (computed here by hand) and that of a single-run policy;
- the nonlinear Monte Carlo summary of a run where no sample is valid: no divergence probability and no
  interval (None, as for the linear stability entries), not the Wilson interval of 0 out of 0;
- a closed-loop model whose ``switching`` attribute is not callable (a flag): treated as no switching
  function, the run identical to that of the same model without the attribute;
- :func:`step_info` on integer times: the same metrics, and float arrays, as on the same times as floats;
- :meth:`TimeResponse.run` on a batch whose saturation entries are per-run tuples or lists: the entry of run i;
- :func:`check_actuator_values` on values that are not floats (an int, a bool, a Fraction, a numeric string,
  None): the same verdict as on their float values, and a ValueError naming the path for a missing one;
- :func:`sample_values` on a grid given integer values: float arrays.
"""

from __future__ import annotations

import json
from fractions import Fraction

import numpy as np
import pytest

from supercav.control.schedule import GainSchedule, ScheduledStateFeedback
from supercav.eom import INPUT_NAMES
from supercav.montecarlo.runner import run_montecarlo
from supercav.montecarlo.summary import summarize
from supercav.simulate.closedloop import (Actuator, SaturationSummary, SimulationSpec, linear_state_feedback,
                                          simulate_closed_loop)
from supercav.simulate.metrics import step_info
from supercav.simulate.response import TimeResponse
from supercav.uncertainty import Distribution, UncertaintySpec, apply_actuators, check_actuator_values, sample_values
from helpers import EXAMPLES, Oscillator, load_problem_text, quiet


# -- a gain schedule with one sigma per run ---------------------------------------------------------------

STATES = ("z", "theta", "w", "q")
FB = ("theta", "w", "q")
SPEEDS, SIGMAS = (60.0, 90.0), (0.02, 0.04)


def _schedule():
    m, nf = len(INPUT_NAMES), len(FB)
    # distinct gains at the four corners (exact binary fractions): any mix-up of corners changes the command
    G = (np.arange(2 * 2 * m * nf, dtype=float).reshape(2, 2, m, nf) + 1.0) / 8.0
    G[1, 0] *= -1.0
    G[0, 1] += 3.0
    return GainSchedule(SPEEDS, SIGMAS, FB, G)


def _bilinear(G, speed, sigma):
    """Bilinear gain by hand on the 2 x 2 grid, the fractions clipped to [0, 1] (held at the edges)."""
    ts = min(max((speed - SPEEDS[0]) / (SPEEDS[1] - SPEEDS[0]), 0.0), 1.0)
    tg = min(max((sigma - SIGMAS[0]) / (SIGMAS[1] - SIGMAS[0]), 0.0), 1.0)
    return ((1 - ts) * (1 - tg) * G[0, 0] + ts * (1 - tg) * G[1, 0] + (1 - ts) * tg * G[0, 1]
            + ts * tg * G[1, 1])


def test_scheduled_feedback_with_one_sigma_per_run():
    sched = _schedule()
    x_trim = np.array([0.5, 0.01, 0.2, 0.0])
    u_trim = np.array([0.03, -0.02])
    sigma = np.array([0.02, 0.03, 0.05])       # on the grid, inside, beyond it (held at 0.04)
    speed = 75.0                               # no "u" state: the operating speed schedules
    X = np.array([[0.1, 0.02, 0.5, -0.3], [0.7, -0.01, 0.1, 0.2], [0.0, 0.05, -0.4, 0.6]])
    pol = ScheduledStateFeedback(sched, x_trim, u_trim, STATES, speed, sigma)
    assert pol.n_runs == 3
    got = pol(0.0, X)
    assert got.shape == (3, 2) and got.dtype == np.float64
    idx = [STATES.index(s) for s in FB]
    for i in range(3):
        K = _bilinear(sched.gains, speed, float(sigma[i]))
        ref = u_trim - K @ (X[i, idx] - x_trim[idx])
        # another summation order (matmul vs column by column) and interpolation expression: rounding only
        np.testing.assert_allclose(got[i], ref, rtol=1e-13, atol=1e-15)
        # a single-run policy at that sigma gives the same bits (a run's command does not depend on its batch)
        single = ScheduledStateFeedback(sched, x_trim, u_trim, STATES, speed, float(sigma[i]))
        assert np.array_equal(single(0.0, X[i]), got[i])
        assert np.array_equal(pol.take([i])(0.0, X[i:i + 1])[0], got[i])
    # the policy keeps its own copy of the per-run sigmas
    sigma[:] = 0.02
    assert np.array_equal(pol(0.0, X), got)


# -- a nonlinear Monte Carlo summary without a valid sample -------------------------------------------------

def test_nonlinear_summary_without_valid_samples():
    # sigma = 0.05 on every sample: the benchmark cavity (1.33 m) is shorter than the body (1.8 m), so every
    # sample is invalid and no nonlinear run is made
    text = (EXAMPLES / "dk2003_montecarlo.toml").read_text().replace("nonlinear_t_end = 1.0", "nonlinear_t_end = 0.1")
    old = 'distribution = "truncnormal"\nmean = 0.03\nstd = 0.004\nlow = 0.02\nhigh = 0.04'
    assert old in text
    text = text.replace(old, 'distribution = "grid"\nvalues = [0.05]')
    prob = load_problem_text(text, nonlinear=True, controller="place")[1]
    n = 4
    res = run_montecarlo(prob, n, 3, chunk_size=50, progress=quiet(n))
    assert not np.any(res.columns["valid"])
    s = summarize(res.columns, prob, n, 3)
    nl = s["nonlinear"]
    assert nl["runs"] == 0 and nl["diverged"] == 0 and nl["with_contact"] == 0
    # no valid run: the probability and its interval are undefined (None), like the linear entries
    assert nl["probability_diverged"] is None
    assert nl["ci95_diverged"] is None
    assert s["stability"]["ci95_given_valid"] is None
    assert all(v is None for v in nl["metrics"].values())
    json.dumps(s, allow_nan=False)


# -- a model with a switching attribute that is not a function ----------------------------------------------

class FlaggedOscillator(Oscillator):
    """The oscillator with a ``switching`` flag (not a function): no switching function."""

    switching = False


def test_non_callable_switching_attribute_is_no_switching_function():
    spec = SimulationSpec(t_end=0.5, dt=0.01)
    pol = linear_state_feedback([[1.0, 0.5]], [0.0, 0.0], [0.0])
    ref = simulate_closed_loop(Oscillator(), [1.0, 0.0], pol, spec)
    got = simulate_closed_loop(FlaggedOscillator(), [1.0, 0.0], pol, spec)
    # the same model without the attribute: the same steps, bit for bit
    assert np.array_equal(got.t, ref.t) and np.array_equal(got.x, ref.x)
    assert got.events.get("switching", ()) == ref.events.get("switching", ()) == ()
    assert got.info["switching_positive_time"] is None and ref.info["switching_positive_time"] is None
    assert got.message == "completed"


# -- step metrics on integer times ------------------------------------------------------------------------

def test_step_info_on_integer_times_equals_float_times():
    ti = np.arange(0, 60)                       # int64 times [s]
    tf = ti.astype(float)
    y = np.vstack([1.0 - np.exp(-tf / 5.0) * np.cos(tf / 3.0), 2.0 * (1.0 - np.exp(-tf / 8.0))])
    a, b = step_info(ti, y, [1.0, 2.0]), step_info(tf, y, [1.0, 2.0])
    for name in ("steady_state", "rise_time", "settling_time", "settling_min", "settling_max", "overshoot",
                 "undershoot", "peak", "peak_time"):
        va, vb = getattr(a, name), getattr(b, name)
        assert va.dtype == np.float64, name    # a batch returns float arrays, whatever the dtype of t
        assert np.array_equal(va, vb, equal_nan=True), name   # the same numbers: int -> float is exact
    assert a.note.tolist() == b.note.tolist()
    one = step_info(ti, y[0], 1.0)
    assert type(one.peak_time) is float and one.peak_time == b.peak_time[0]


# -- TimeResponse.run with per-run saturation entries -------------------------------------------------------

def test_time_response_run_picks_per_run_saturation_entries():
    t = np.linspace(0.0, 1.0, 3)
    x = np.zeros((2, 3, 1))
    per_run = tuple(SaturationSummary("u", 0.1 * (i + 1), 0.0, ((0.0, 0.1 * (i + 1)),), ()) for i in range(2))
    shared = SaturationSummary("v", np.array([0.2, 0.3]), np.array([0.0, 0.0]), (((0.0, 0.2),), ((0.0, 0.3),)),
                               ((), ()))
    r = TimeResponse(t, x, ("x",), ("u", "v", "w"), saturation=(per_run, shared, ["a", "b"]))
    for i, tp in enumerate((0.2, 0.3)):
        sat = r.run(i).saturation
        assert sat[0] is per_run[i]            # a per-run tuple: run i's entry
        assert sat[1] == SaturationSummary("v", tp, 0.0, ((0.0, tp),), ())   # a summary of N runs: its run(i)
        assert sat[2] == ["a", "b"][i]         # a per-run list: run i's entry


# -- actuator values of other types ----------------------------------------------------------------------

ACTS = (Actuator(deflection_limit=0.35, rate_limit=5.0), Actuator(deflection_limit=0.35, rate_limit=5.0))


@pytest.mark.parametrize("value", [2, True, Fraction(3, 10), "0.3", np.float32(0.3)])
def test_actuator_values_of_other_types_are_checked_as_floats(value):
    # each is > 0 as a float: accepted, and applied as that float
    check_actuator_values(ACTS, {"actuators.rate_limit": value})
    acts = apply_actuators(ACTS, {"actuators.rate_limit": value})
    assert [a.rate_limit for a in acts] == [float(value)] * 2


@pytest.mark.parametrize("value, shown", [(0, "0.0"), (False, "0.0"), (Fraction(-1, 2), "-0.5"),
                                          ("-1", "-1.0"), (None, "nan")])
def test_actuator_values_of_other_types_refused_with_the_path(value, shown):
    # as a float each is <= 0 or NaN (None): the message of the float value, naming the path
    with pytest.raises(ValueError) as err:
        check_actuator_values(ACTS, {"actuators.delta_c.rate_limit": value})
    assert str(err.value).startswith("actuators.delta_c.rate_limit must be > 0 [")
    assert str(err.value).endswith(f"got {shown}")


# -- a grid of integer values ----------------------------------------------------------------------------

def test_grid_of_integer_values_samples_floats():
    spec = UncertaintySpec((Distribution("operating_point.speed", "grid", values=(70, 75, 80)),
                            Distribution("mass.mass", "grid", values=(22, 23))))
    vals = sample_values(spec, 0, 1, 8)
    # Cartesian product, the last parameter fastest: cells 1..7 mod 6
    assert vals["operating_point.speed"].dtype == np.float64 and vals["mass.mass"].dtype == np.float64
    assert vals["operating_point.speed"].tolist() == [70.0, 75.0, 75.0, 80.0, 80.0, 70.0, 70.0]
    assert vals["mass.mass"].tolist() == [23.0, 22.0, 23.0, 22.0, 23.0, 22.0, 23.0]

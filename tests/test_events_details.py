"""Details of the closed loop's event location and of the limit-cycle analysis that no other fast test pins
down, each against an independent reference (the exact root of the switching function, a closed-form
state, a hand computation of the documented rule):

- the Illinois rule of the event location on both sides: a regula falsi that keeps one end converges only
  linearly (here by 1 - 1/20 a trial) and ends its MAX_LOCATE trials far from the root;
- a secant trial that rounds onto the end of its bracket is replaced by the midpoint;
- the signs of the kink functions refreshed at a node where new noise moves the command across a
  position limit: the kink later in that step is located, and RK4 stays exact on each piece;
- the planing fraction of a first interval of the window that holds no sample (the sample nearest to
  its midpoint);
- the mean episode duration of the tail slaps (from the first contact start to the last contact end).
"""

from __future__ import annotations

import numpy as np
import pytest

from helpers import Ramp
from supercav.simulate.closedloop import Actuator, SimulationSpec, simulate_closed_loop, zero_policy
from supercav.simulate.closedloop.limitcycle import _planing_fraction, tail_slaps


def _switching_times(g, tol):
    # one step of h = 1 s from x = 0: the step fraction is the time [s]
    spec = SimulationSpec(t_end=1.0, dt=1.0, event_tol=tol)
    return simulate_closed_loop(Ramp(g), [0.0], zero_policy(1), spec).events["switching"]


# -- the Illinois rule --------------------------------------------------------------------------------

def test_event_location_halves_the_near_end_kept_twice():
    # concave g = x^(1/20) - 0.5^(1/20), root 0.5: every secant trial lands beyond the root (the far side)
    # and the start of the step (g = -0.966) is kept; without halving it, the trials approach the root by
    # the factor 1 - g'(r) r / |g(0)| = 1 - 1/20 each, still 2e-3 away after the 100 trials of MAX_LOCATE
    t = _switching_times(lambda x: x ** 0.05 - 0.5 ** 0.05, 1e-12)
    # the event is the far side of the final bracket: past the root by at most about tol of the step
    assert len(t) == 1 and 0.0 <= t[0] - 0.5 <= 1e-11


def test_event_location_halves_the_far_end_kept_twice():
    # the mirror image, convex g = 0.5^(1/20) - (1 - x)^(1/20), root 0.5: every trial falls short of the
    # root, the end of the step is kept; without halving it the bracket never closes on the far side and
    # the event would be the step end (1.0) after MAX_LOCATE trials
    t = _switching_times(lambda x: 0.5 ** 0.05 - (1.0 - x) ** 0.05, 1e-12)
    assert len(t) == 1 and 0.0 <= t[0] - 0.5 <= 1e-11


def test_a_secant_trial_on_the_bracket_end_is_replaced_by_the_midpoint():
    # g = x - 0.5 below the root and 2^-200 (x - 0.5) above it: g(0) = -0.5, g(1) = 2^-201, so the secant
    # trial 1 - 2^-201 / (0.5 + 2^-201) rounds to 1.0, the end of the bracket, which says nothing new; the
    # midpoint 0.5 is the exact root (g = 0).  event_tol = 1e-300 (in (0, 0.5)) keeps the far side
    # |g(1)| * 1 = 2^-201 from passing for "within tol of the secant root".
    t = _switching_times(lambda x: (x - 0.5) if x < 0.5 else (x - 0.5) * 2.0 ** -200, 1e-300)
    assert t == (0.5,)


# -- kink signs refreshed with new noise -------------------------------------------------------------

class _IntegratorAndProbe:
    """a' = u (the deflection); p' = 0 from p = 0, so the measured p is the noise drawn at the node."""

    state_names, input_names = ("a", "p"), ("d",)

    def rhs(self, t, x, u):
        return np.array([u[0], 0.0])


class _DropAtTheSecondDraw:
    """Command ``8 t``, lowered by 0.75 while the second noise sample is held (counted by its value)."""

    def __init__(self):
        self.draws = []

    def __call__(self, t, xm):
        if not self.draws or xm[1] != self.draws[-1]:
            self.draws.append(xm[1])
        return np.array([8.0 * t - (0.75 if len(self.draws) == 2 else 0.0)])


def test_a_kink_after_a_noise_jump_below_the_limit_is_located():
    lim = 0.5
    spec = SimulationSpec(t_end=0.375, dt=0.125, actuators=(Actuator(deflection_limit=lim),),
                          noise_std=(0.0, 1.0), seed=3)
    policy = _DropAtTheSecondDraw()
    r = simulate_closed_loop(_IntegratorAndProbe(), [0.0, 0.0], policy, spec)
    # continuous control with noise: a new sample at each node; the command 8 t is at the limit from 1/16 s,
    # at 0.125 s it jumps to 1 - 0.75 = 0.25 (below the limit) and reaches it again at 1.25 / 8 = 0.15625 s
    assert len(policy.draws) == 4 and r.u_command[1, 0] == 0.25
    # a = integral of min(c, lim): 8 t^2 / 2 to 1/64, then 0.5 t: 3/64 at 0.125 s; then the ramp from 0.25
    # to 0.5 over 1/32 s (3/256) and 0.5 to 0.25 s (3/64): 27/256; then 0.5 t: 43/256 at 0.375 s
    exact = np.array([0.0, 3.0 / 64.0, 27.0 / 256.0, 43.0 / 256.0])
    # RK4 is exact on the linear and constant pieces when each kink is a step end: rounding only (an unlocated
    # kink leaves an error of 1e-3 here)
    assert np.allclose(r.x[:, 0], exact, rtol=0.0, atol=1e-15)


# -- limit cycles: the planing fraction and the tail slaps -------------------------------------------

def test_planing_fraction_of_a_first_interval_without_samples():
    # samples at whole seconds, the window [0, 10]; contact switches off at 0.5 s and on at 5.5 s: in contact
    # on [0, 0.5) and [5.5, 10] (the samples 0 and 6..10), 5 s of 10
    t = np.arange(0.0, 11.0)
    contact = (t < 0.5) | (t > 5.5)
    # the interval [0, 0.5] holds no sample strictly inside: its state is the sample nearest to its midpoint
    # 0.25, t = 0 (in contact); the next two hold samples 1..5 (off) and 6..9 (on)
    assert _planing_fraction(t, contact, (0.5, 5.5), 0.0, 10.0) == pytest.approx(0.5, rel=1e-15, abs=0.0)


def test_tail_slaps_episode_duration_runs_to_the_last_contact_end():
    # samples every 0.1 s; two episodes on the upper wall (+1), one of two contacts, one of one contact,
    # 4 s apart (more than a quarter of the 4 s period: separate episodes); the 0.02 s gaps are below it
    t = np.round(np.arange(0.0, 10.0 + 1e-9, 0.1), 12)
    f = np.zeros(t.size)
    f[(t >= 1.0) & (t <= 1.3)] = 1.0     # contact 1: samples 1.0..1.3
    f[(t >= 1.5) & (t <= 1.8)] = 2.0     # contact 2: samples 1.5..1.8
    f[(t >= 5.0) & (t <= 5.9)] = 1.5     # contact 3: samples 5.0..5.9
    # located switching times between the samples: each contact starts and ends there
    events = (0.95, 1.35, 1.45, 1.85, 4.95, 5.92)
    s = tail_slaps(t, f, events, 0.0, 10.0, 4.0)
    assert s.n_episodes == 2 and s.slaps_range == (1, 2) and s.walls == (1, 1)
    # first contact start to last contact end: 1.85 - 0.95 = 0.9 s and 5.92 - 4.95 = 0.97 s; mean 0.935 s
    assert s.episode_duration == pytest.approx(0.935, rel=1e-13, abs=0.0)

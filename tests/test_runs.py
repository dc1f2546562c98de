"""One closed-loop run path (supercav.runs): one step rule, one set-up, the same run from every command."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from helpers import load_problem_text
from supercav.control.schedule import build_schedule
from supercav.eom import PitchModel
from supercav.io.config import load_config
from supercav.jobs.hardware import hardware_study
from supercav.jobs.montecarlo import nominal_controller
from supercav.jobs.schedule import ramp_check
from supercav.linearization import linearize
from supercav.montecarlo.nonlinear import run_batch
from supercav.runs import choose_step, contact_poles, initial_state, run_closed_loop, run_spec
from supercav.simulate.closedloop import RK4_LAMBDA_DT, Actuator, simulate_closed_loop
from supercav.trimming import trim
from supercav.vehicle import preset

from reference import cao2011

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def test_step_rule_grows_only_where_nothing_re_excites_the_fast_modes():
    poles = [-100.0, -2.0 + 3.0j, -2.0 - 3.0j]
    free = choose_step(poles, 10.0)
    assert free.growing and free.dt == pytest.approx(RK4_LAMBDA_DT / 100.0)
    assert free.lam_dt == pytest.approx(RK4_LAMBDA_DT * free.dt_max_factor)
    lag = Actuator(deflection_limit=0.3, time_constant=0.001)
    rate = Actuator(deflection_limit=0.3, rate_limit=5.0)
    for kw in ({"actuators": (lag, lag)}, {"actuators": (rate, rate)}, {"control_period": 0.01},
               {"delay": True}, {"dt_growth": 1.0}, {"dt": 0.003}):
        st = choose_step(poles, 10.0, **kw)
        assert not st.growing, kw
        h = np.diff(st.nodes(10.0))
        assert np.allclose(h, h[0], rtol=1e-9, atol=0) and h[0] == pytest.approx(st.dt, rel=1e-9)
    # a position limit alone has no state: the grid may grow; a planing model grows it to twice its first step
    assert choose_step(poles, 10.0, actuators=(Actuator(deflection_limit=0.3),) * 2).growing
    pl = choose_step(poles, 10.0, planing=True)
    assert pl.growing and pl.dt_max_factor == 2.0 and np.diff(pl.nodes(10.0)).max() <= 2.0 * pl.dt * (1 + 1e-12)
    # the lag bounds the step; a given step is divided evenly into the run and warned about beyond RK4's interval
    assert choose_step(poles, 10.0, actuators=(lag, lag)).dt == pytest.approx(0.001)
    given = choose_step(poles, 1.0, dt=0.03)
    assert given.dt == pytest.approx(1.0 / 34) and "beyond the stability interval" in given.warning


def test_initial_state_names_the_states():
    x = initial_state(("w", "q"), np.array([[1.0, 2.0], [3.0, 4.0]]), (("q", 0.5),))
    assert x.tolist() == [[1.0, 2.5], [3.0, 4.5]]
    with pytest.raises(ValueError, match=r"^initial offset for unknown state 'z'; states are \('w', 'q'\)$"):
        initial_state(("w", "q"), np.zeros(2), (("z", 1.0),))


def test_growing_grid_across_planing_contacts_changes_at_half_the_step():
    """Why a planing model grows its grid to twice its first step only: on the dk2003 example (16 located contacts in
    3 s) the final heave rate moves by more than 1e-3 (relative) when the step is halved on the usual grid (to 6
    times), by less than 1e-4 on the planing grid (to 2 times; measured 4.7e-5), and by less than 1e-6 on equal
    steps (measured 1.9e-7)."""
    cfg = load_config(EXAMPLES / "dk2003.toml")
    m = PitchModel(cfg.vehicle, cfg.op)
    tp = trim(m)
    ctrl = nominal_controller(cfg)
    x0 = initial_state(m.state_names, tp.x, cfg.simulation.initial)
    poles = np.concatenate([ctrl.poles, contact_poles(tp.model, tp.x, tp.u, ctrl.K)])
    policy = ctrl.policy(tp.x, tp.u)
    iw = m.state_names.index("w")

    def change(step):
        ends = []
        for st in (step, step.halved()):
            r = simulate_closed_loop(tp.model, x0, policy, run_spec(st, 3.0, bounds=tuple(m.bounds())), u_trim=tp.u)
            assert not r.stopped and len(r.events["switching"]) >= 10
            ends.append(r.x[-1, iw])
        return abs(ends[0] - ends[1]) / abs(ends[1])

    wide = choose_step(poles, 3.0, planing=False)   # the grid as if nothing re-excited the fast modes
    planing = choose_step(poles, 3.0, planing=True)
    equal = choose_step(poles, 3.0, dt_growth=1.0)
    assert wide.dt_max_factor == 6.0 and planing.dt_max_factor == 2.0 and not equal.growing
    assert change(wide) > 1e-3
    assert change(planing) < 1e-4
    assert change(equal) < 1e-6


def test_ramp_takes_the_one_step_rule():
    """The ramp's default step is |lambda| dt = 0.25 on its fastest closed-loop pole (it took 0.2 of its own)."""
    cfg = load_config(EXAMPLES / "dk2003.toml")
    cfg = dataclasses.replace(cfg, simulation=dataclasses.replace(cfg.simulation, dt=None))
    sched = build_schedule(cfg.vehicle, cfg.op, nominal_controller(cfg, "lqr"), [65.0, 75.0, 85.0], [0.028, 0.032],
                           "lqr").schedule
    r = ramp_check(cfg, sched, 68.0, 82.0, 0.1, segments=10, disturbance={"w": 0.2})
    fastest = 0.0
    for piece in r["pieces"]:   # each piece's closed loop recomputed from its speed
        op = dataclasses.replace(cfg.op, speed=piece["speed_m_s"])
        lm = linearize(trim(PitchModel(cfg.vehicle.without_cavity_memory(), op)))
        K = sched.full_gain_at(piece["speed_m_s"], cfg.op.sigma, lm.state_names)[0]
        fastest = max(fastest, float(np.abs(np.linalg.eigvals(lm.A - lm.B @ K)).max()))
    per_piece = 0.1 / 10 / r["dt_s"]
    assert per_piece == pytest.approx(round(per_piece), abs=1e-6)   # whole steps per piece
    # shortened to divide a piece of 0.01 s into whole steps: at most one step in ~30 shorter
    assert RK4_LAMBDA_DT * (1 - 1 / 25) < fastest * r["dt_s"] <= RK4_LAMBDA_DT * (1 + 1e-12)


def test_montecarlo_nominal_run_is_the_single_run():
    """The Monte Carlo's batched nonlinear run of the nominal sample is the one closed-loop run of that vehicle:
    the same step grid (the planing model on equal steps, as simulate), controller and actuators; the columns
    differ only by the located events' tolerance (1e-2 of a step in the Monte Carlo, 1e-12 in the single run)."""
    text = (EXAMPLES / "dk2003_montecarlo.toml").read_text().replace("nonlinear_t_end = 1.0", "nonlinear_t_end = 0.2")
    text = text.split('[uncertainty."actuators.deflection_limit"]')[0]
    prob = load_problem_text(text, nonlinear=True)[1]
    spec = prob.nonlinear
    tp = trim(PitchModel(prob.vehicle, prob.op))
    ctrl = prob.controller
    single = run_closed_loop(tp.model, tp.x, tp.u, ctrl, spec.t_end, offsets=spec.disturbance,
                             actuators=prob.actuators)
    assert np.array_equal(single.spec.nodes, spec.nodes)   # one grid: equal steps of the one rule
    bm = trim(PitchModel(prob.vehicle, dataclasses.replace(prob.op, speed=np.full(1, prob.op.speed))))
    cols = run_batch(bm.model, bm.x, bm.u, ctrl, spec)
    r = single.result
    iw, iq = r.state_names.index("w"), r.state_names.index("q")
    assert not cols["nl_diverged"][0] and not r.stopped
    assert cols["nl_max_dev_q"][0] == pytest.approx(np.abs(r.x[:, iq] - tp.x[iq]).max(), rel=1e-5)
    assert cols["nl_final_dev_w"][0] == pytest.approx(r.x[-1, iw] - tp.x[iw], rel=1e-5, abs=1e-9)


def test_hardware_cases_are_closed_loop_runs():
    """Each hardware case is the one run of the paper gain as a Controller: the ideal continuous case on the
    growing grid of the rule (it had equal steps of its own), the others on equal steps."""
    K37 = np.array(cao2011.values(cao2011.K37))  # [Cao2011, eq. 37]
    h = hardware_study(PitchModel(*preset("paper")), K37)
    ideal, lagged = h.cases[0], h.cases[1]
    hi = np.diff(ideal.result.t)
    assert hi.max() > 3 * hi[0]          # grows after the transient
    hl = np.diff(lagged.result.t)
    assert np.allclose(hl, hl[0], rtol=1e-9, atol=0)
    assert np.array_equal(h.K[:, [1, 2]], K37) and ideal.step_check.same_outcome
    # no "the actuators are ideal" hint in the study, whose ideal case is ideal on purpose
    assert not any("actuators are ideal" in w for c in h.cases for w in c.run_check.warnings)


def test_step_choice_in_words_and_the_spec_it_makes():
    poles = [-100.0]
    grow = choose_step(poles, 1.0)
    assert grow.grid_text(1.0) == (f"{len(grow.nodes(1.0)) - 1} steps from 0.0025 s growing after 40 steps by 1.05 a "
                                   "step to 0.015 s, set by |lambda| dt = 0.25 on the fastest closed-loop pole (100 rad/s)")
    lag = Actuator(deflection_limit=0.3, time_constant=0.002)
    eq = choose_step(poles, 1.0, actuators=(lag,), control_period=0.05)
    assert eq.grid_text(1.0) == ("500 equal steps of 0.002 s, set by the actuator lag 0.002 s, equal because of an "
                                 "actuator lag or rate limit, sample-and-hold")
    pl = choose_step(poles, 1.0, planing=True)
    assert pl.grid_text(1.0).endswith("to 0.005 s, set by |lambda| dt = 0.25 on the fastest closed-loop pole (100 "
                                      "rad/s); with a planing model at most 2 times (each contact re-excites the "
                                      "contact dynamics)")
    assert choose_step(poles, 1.0, dt=0.01).grid_text(1.0) == ("100 equal steps of 0.01 s, set by given in the "
                                                               "configuration, equal because of a given step")
    # the halved grid: half the first step, the same growth; lam_dt halves with it
    half = grow.halved()
    assert half.dt == grow.dt / 2 and half.growing and half.lam_dt == grow.lam_dt / 2
    assert len(half.nodes(1.0)) > len(grow.nodes(1.0))
    # the spec: every node recorded, or about `records` of them
    spec = run_spec(eq, 1.0, records=50)
    assert spec.record_every == 10 and spec.dt == pytest.approx(0.002, rel=1e-12) and spec.dt_growth == 1.0
    gspec = run_spec(grow, 1.0)
    assert gspec.record_every == 1 and (gspec.dt_growth, gspec.dt_max_factor, gspec.hold_steps) == (1.05, 6.0, 40)


def test_lag_check_and_contact_poles_without_planing():
    from supercav.runs import lag_shorter_than_step

    assert lag_shorter_than_step([0.0, 1e-4, 1e-3, 2e-3], 1e-3).tolist() == [False, True, False, False]
    m = PitchModel(*preset("paper"))
    tp = trim(m)
    assert contact_poles(tp.model, tp.x, tp.u, np.zeros((2, 5))).size == 0


def test_run_closed_loop_warns_about_an_unstable_given_step():
    """A given step beyond RK4's stability interval on the fastest pole: the run's warnings say so first."""
    m = PitchModel(*preset("paper"))
    tp = trim(m)
    K37 = np.array(cao2011.values(cao2011.K37))
    from supercav.control.design import DesignSpec, design_controller

    ctrl = design_controller(linearize(tp), DesignSpec(controller="gain", gain=tuple(map(tuple, K37)),
                                                       feedback_states=("w", "q")))
    fastest = float(np.abs(ctrl.poles).max())
    run = run_closed_loop(tp.model, tp.x, tp.u, ctrl, 0.002, offsets=(("w", 0.001),), dt=3.0 / fastest)
    assert run.warnings[0].startswith("[simulation] dt = ") and "beyond the stability interval of RK4" in run.warnings[0]
    assert run.step.lam_dt == pytest.approx(fastest * run.step.dt, rel=1e-12) and run.step.lam_dt <= 3.0


def test_hardware_study_of_an_unstable_gain_says_so():
    """A (w, q) gain that leaves the linear loop unstable has no margins: one clear refusal, not min() of nothing."""
    with pytest.raises(ValueError, match=r"^the gain on \(w, q\) leaves the linear loop unstable \(poles "):
        hardware_study(PitchModel(*preset("paper")), np.zeros((2, 2)))

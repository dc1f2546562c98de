"""Monte Carlo --nonlinear: the closed-loop runs of every sample through the one integrator, against an
independent solve_ivp reference (tests/oracles.py) and single runs of the scalar model."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import pytest

from helpers import load_problem_text, quiet as _quiet
from oracles import solve_ivp_sample
from supercav.io.cli_montecarlo import add_montecarlo_parser
from supercav.io.config_uncertainty import parse_montecarlo as parse_settings
from supercav.io.config_uncertainty import parse_uncertainty
from supercav.io.tables import read_table
from supercav.montecarlo.evaluate import evaluate_chunk
from supercav.montecarlo.runner import run_montecarlo
from supercav.uncertainty import sample_values

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"


def _same(a, b):
    """Bit-for-bit equality of two columns (NaN equal to NaN)."""
    a, b = np.asarray(a), np.asarray(b)
    if a.dtype.kind == "f":
        return a.shape == b.shape and np.array_equal(a.view(np.int64), np.asarray(b, dtype=float).view(np.int64))
    return a.shape == b.shape and all(x == y for x, y in zip(a.tolist(), b.tolist()))


def _run_cli(argv):
    parser = argparse.ArgumentParser(prog="supercav")
    add_montecarlo_parser(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(argv)
    return args.func(args)


# -- nonlinear closed loop (--nonlinear) ----------------------------------------------------------

@pytest.fixture(scope="module")
def dk_nonlinear():
    text = (EXAMPLES / "dk2003_montecarlo.toml").read_text().replace(
        "nonlinear_t_end = 1.0", "nonlinear_t_end = 0.1")  # short runs keep the test fast
    return load_problem_text(text, nonlinear=True)[1]


def _check_against_solve_ivp(prob, cols, vals, n, **ivp):
    """Compare the batched nonlinear columns of ``n`` samples with the per-sample solve_ivp
    reference: peak pitch-rate deviation to 1e-3 relative (room above the measured RK4
    errors for other samples), final heave deviation to 1e-3 m/s (of the 1 m/s
    disturbance); invalid samples must be invalid in both; at least 6 compared."""
    checked = 0
    for i in range(n):
        ref = solve_ivp_sample(prob, {p: vals[p][i] for p in prob.uncertainty.paths}, **ivp)
        if ref is None:
            assert not cols["valid"][i]
            continue
        checked += 1
        assert cols["nl_max_dev_q"][i] == pytest.approx(ref["nl_max_dev_q"], rel=1e-3)
        assert abs(cols["nl_final_dev_w"][i] - ref["nl_final_dev_w"]) < 1e-3
    assert checked >= 6


def test_nonlinear_batched_matches_solve_ivp(dk_nonlinear):
    prob = dk_nonlinear
    n = 12
    cols = evaluate_chunk(prob, 2, 0, n)
    vals = sample_values(prob.uncertainty, 2, 0, n)
    # RK4 at |lambda| dt = 0.25 of the fastest pole, kinks located: measured 4.9e-5 relative on the
    # peak pitch rate (benchmark, 100 runs of 1 s)
    _check_against_solve_ivp(prob, cols, vals, n)
    assert not cols["nl_diverged"][cols["valid"]].any()


def test_nonlinear_identical_whatever_the_chunk_size(dk_nonlinear):
    a = run_montecarlo(dk_nonlinear, 24, 4, chunk_size=24, progress=_quiet(24))
    b = run_montecarlo(dk_nonlinear, 24, 4, chunk_size=5, progress=_quiet(24))
    assert "nl_max_dev_q" in a.columns
    for c, col in a.columns.items():
        assert _same(col, b.columns[c]), c


def test_nonlinear_planing_contact_is_per_sample(dk_nonlinear):
    import dataclasses

    prob = dataclasses.replace(dk_nonlinear, nonlinear=dataclasses.replace(dk_nonlinear.nonlinear,
                                                                          disturbance=(("w", 2.0),)))
    cols = evaluate_chunk(prob, 3, 0, 30)
    frac = cols["nl_contact_fraction"][cols["valid"]]
    assert (frac > 0).any() and (frac == 0).any()  # some samples plane, others do not



# -- actuator rate limits and lags in the batched nonlinear runs ---------------------------------

def _check_against_single_runs(prob, seed, n):
    """The nonlinear columns of ``n`` samples are those of single runs of
    :func:`simulate_closed_loop` on the scalar :class:`PitchModel` of each sample, with the sample's
    actuators and the same spec (:meth:`NonlinearSpec.simulation_spec`): ``run_batch`` is the one
    integrator on the batched model.  Same code, same steps, same located events: the batch row equals
    the single run to rounding (measured 1e-13: the trim of N samples at once and of one).  Returns the columns."""
    import dataclasses

    from supercav.eom import PitchModel
    from supercav.uncertainty import apply_actuators, apply_values
    from supercav.simulate.closedloop import linear_state_feedback, simulate_closed_loop
    from supercav.trimming import trim

    nl = prob.nonlinear
    cols = evaluate_chunk(prob, seed, 0, n)
    vals = sample_values(prob.uncertainty, seed, 0, n)
    K = np.asarray(prob.controller.K)
    checked = contact = 0
    for i in range(n):
        if not cols["valid"][i]:
            continue
        sample = {p: vals[p][i] for p in prob.uncertainty.paths}
        v, op = apply_values(prob.vehicle, prob.op, sample)
        acts = apply_actuators(nl.nominal_actuators(), sample)   # the example's uncertain limit applied
        tp = trim(PitchModel(v, op))
        names = tp.model.state_names
        x0 = tp.x.copy()
        for k, val in nl.disturbance:
            x0[names.index(k)] += val
        spec = dataclasses.replace(nl.simulation_spec(acts, tp.model.bounds()[None]),
                                   divergence_limit=tuple(tp.model.bounds()))
        res = simulate_closed_loop(tp.model, x0, linear_state_feedback(K, tp.x, tp.u), spec, u_trim=tp.u)
        iw, iq = names.index("w"), names.index("q")
        assert cols["nl_max_dev_q"][i] == pytest.approx(np.abs(res.x[:, iq] - tp.x[iq]).max(), rel=1e-11)
        assert cols["nl_final_dev_w"][i] == pytest.approx(res.x[-1, iw] - tp.x[iw], rel=1e-10, abs=1e-13)
        assert cols["nl_saturated_fraction"][i] == pytest.approx(res.info["saturated_time"] / nl.t_end, abs=1e-12)
        assert cols["nl_contact_fraction"][i] == pytest.approx(res.info["switching_positive_time"] / nl.t_end,
                                                               abs=1e-12)
        checked += 1
        contact += bool(res.events["switching"])
    assert checked >= 6 and contact >= 1   # runs with planing contact, located in both
    return cols


def test_nonlinear_rate_limit_and_lag_are_the_integrators(dk_nonlinear):
    import dataclasses

    prob0 = dk_nonlinear
    nl = prob0.nonlinear
    # delta_c: rate limit and lag; delta_f: rate limit without lag (the ramp of closedloop)
    prob = dataclasses.replace(prob0, nonlinear=dataclasses.replace(nl, rate_limit=(3.0, 2.0),
                                                                    time_constant=(0.004, 0.0)))
    n = 8
    cols = _check_against_single_runs(prob, 5, n)
    ideal = evaluate_chunk(prob0, 5, 0, n)
    ok = cols["valid"]
    # the slow actuators change the response (a run with position limits only differs), and saturate
    assert np.all(np.abs(cols["nl_max_dev_q"][ok] / ideal["nl_max_dev_q"][ok] - 1) > 0.1)
    assert np.all(cols["nl_saturated_fraction"][ok] > 0)
    # without the kinks located, the same runs within the accuracy of the fixed-step method
    plain = evaluate_chunk(dataclasses.replace(prob, nonlinear=dataclasses.replace(prob.nonlinear,
                                                                                  locate_kinks=False)), 5, 0, n)
    assert np.allclose(plain["nl_max_dev_q"][ok], cols["nl_max_dev_q"][ok], rtol=1e-3)


@pytest.fixture(scope="module")
def dk_nonlinear_nominal_limits():
    """dk_nonlinear with the deflection limit at its nominal 20 deg (the example's uncertain limit removed)."""
    text = (EXAMPLES / "dk2003_montecarlo.toml").read_text().replace(
        "nonlinear_t_end = 1.0", "nonlinear_t_end = 0.1").split('[uncertainty."actuators.deflection_limit"]')[0]
    prob = load_problem_text(text, nonlinear=True)[1]
    assert not any(p.startswith("actuators.") for p in prob.uncertainty.paths)
    return prob


def test_nonlinear_kink_location_is_more_accurate(dk_nonlinear_nominal_limits):
    import dataclasses

    # at the nominal limit (the samples the 10x below was measured on; with the example's uncertain
    # limit the largest error of these 10 samples is a smooth one, the same with and without the splitting)
    prob = dk_nonlinear_nominal_limits
    plain = dataclasses.replace(prob, nonlinear=dataclasses.replace(prob.nonlinear, locate_kinks=False))
    n = 10
    a, b = evaluate_chunk(prob, 2, 0, n), evaluate_chunk(plain, 2, 0, n)
    vals = sample_values(prob.uncertainty, 2, 0, n)
    ea, eb = [], []
    for i in range(n):
        ref = solve_ivp_sample(prob, {p: vals[p][i] for p in prob.uncertainty.paths}, rtol=1e-11, atol=1e-13)
        if ref is None:
            continue
        ea.append(abs(a["nl_max_dev_q"][i] / ref["nl_max_dev_q"] - 1))
        eb.append(abs(b["nl_max_dev_q"][i] / ref["nl_max_dev_q"] - 1))
    assert (a["nl_saturated_fraction"][a["valid"]] > 0).any()  # the runs cross the position limits
    # splitting the steps at the limit crossings removes the first-order error of the kink (measured: 10x)
    assert max(ea) < 0.5 * max(eb)


def test_nonlinear_event_tolerance_of_the_monte_carlo(dk_nonlinear_nominal_limits):
    import dataclasses

    from supercav.montecarlo.nonlinear import EVENT_TOL

    prob = dk_nonlinear_nominal_limits
    tight = dataclasses.replace(prob, nonlinear=dataclasses.replace(prob.nonlinear, event_tol=1e-12))
    assert prob.nonlinear.event_tol == EVENT_TOL > 1e-12
    a, b = evaluate_chunk(prob, 2, 0, 10), evaluate_chunk(tight, 2, 0, 10)
    v = a["valid"]
    assert (a["nl_saturated_fraction"][v] > 0).any()   # kinks at the limits, located
    # the step ends past a kink by about tol h: measured 2.4e-6 relative on the peak pitch rate and
    # 1.2e-7 m/s on the final heave, 20 times below the RK4 error (5e-5 relative, benchmark); the
    # saturated intervals end at the located crossings, to tol h (3e-6 s) each (measured 7e-5 of 0.1 s)
    assert np.allclose(a["nl_max_dev_q"][v], b["nl_max_dev_q"][v], rtol=1e-5, atol=0)
    assert np.allclose(a["nl_final_dev_w"][v], b["nl_final_dev_w"][v], rtol=0, atol=1e-6)
    assert np.allclose(a["nl_saturated_fraction"][v], b["nl_saturated_fraction"][v], rtol=0, atol=5e-4)


def test_nonlinear_actuators_from_the_config():
    text = (EXAMPLES / "dk2003_montecarlo.toml").read_text().replace(
        "nonlinear_t_end = 1.0", "nonlinear_t_end = 0.05").replace(
        "deflection_limit_deg = 20.0", "deflection_limit_deg = 20.0\nrate_limit_deg = 300.0\n"
                                       "[actuators.delta_c]\ntime_constant = 0.0001")
    prob = load_problem_text(text, nonlinear=True)[1]
    nl = prob.nonlinear
    assert nl.rate_limit == pytest.approx((np.radians(300.0),) * 2) and nl.time_constant == (0.0001, 0.0)
    assert nl.steps_dt <= 0.0001  # the default step resolves the lag
    cols = evaluate_chunk(prob, 1, 0, 4)
    assert not cols["nl_diverged"][cols["valid"]].any()


def test_nonlinear_spec_rejects_a_step_longer_than_the_lag(dk_nonlinear):
    import dataclasses

    with pytest.raises(ValueError, match="time_constant"):
        dataclasses.replace(dk_nonlinear.nonlinear, dt=1e-3, time_constant=(1e-4, 0.0))
    with pytest.raises(ValueError, match="rate_limit"):
        dataclasses.replace(dk_nonlinear.nonlinear, rate_limit=(-1.0, None))



# -- the step grid of the nonlinear runs -----------------------------------------------------------

def test_nonlinear_step_grid():
    import dataclasses

    from supercav.montecarlo.nonlinear import NonlinearSpec

    spec = NonlinearSpec(t_end=1.0, dt=3e-4, disturbance=(("w", 1.0),), deflection_limit=(0.3, 0.3),
                         limits=(1e3,) * 5)
    t = spec.nodes
    h = np.diff(t)
    assert t[0] == 0.0 and t[-1] == 1.0 and np.all(h > 0)
    assert spec.steps == len(h) and spec.steps < 1.0 / 3e-4 / 4  # far fewer than the equal steps
    assert np.allclose(h[:spec.hold_steps], h[0]) and h[0] <= 3e-4 and spec.steps_dt == h[0]
    assert h.max() <= spec.dt_max_factor * 3e-4 * (1 + 1e-12)
    assert np.all(h[1:] <= spec.dt_growth * h[:-1] * (1 + 1e-12))
    fixed = dataclasses.replace(spec, dt_growth=1.0)
    assert np.array_equal(fixed.nodes, np.linspace(0.0, 1.0, 3334 + 1))
    lagged = dataclasses.replace(spec, time_constant=(0.01, 0.01))  # actuator states: equal steps
    assert np.allclose(np.diff(lagged.nodes), lagged.steps_dt)
    for bad in ({"dt_growth": 0.9}, {"dt_max_factor": 0.5}, {"hold_steps": -1}):
        with pytest.raises(ValueError):
            dataclasses.replace(spec, **bad)


def test_nonlinear_growing_steps_match_equal_steps():
    """The default grid of a model without planing (growing steps after the initial transient) gives the
    equal-step results."""
    import dataclasses

    prob = load_problem_text(_dk_text(planing="none"), nonlinear=True)[1]
    fixed = dataclasses.replace(prob, nonlinear=dataclasses.replace(prob.nonlinear, dt_growth=1.0))
    assert prob.nonlinear.steps < fixed.nonlinear.steps
    a = evaluate_chunk(prob, 2, 0, 12)
    b = evaluate_chunk(fixed, 2, 0, 12)
    v = a["valid"]
    assert v.sum() >= 6 and not a["nl_diverged"][v].any()
    # the peaks are maxima over each grid's own nodes (equal steps against growing ones): a peak between
    # two nodes of one grid is cut by up to (h/T)^2 of a pitch-rate period; measured 1.2e-3 on the planing
    # model's samples when it still grew (against DOP853 on the growing grid's nodes the growing grid was the
    # more accurate, 7e-6)
    assert np.allclose(a["nl_max_dev_q"][v], b["nl_max_dev_q"][v], rtol=3e-3)
    assert np.allclose(a["nl_final_dev_w"][v], b["nl_final_dev_w"][v], atol=1e-4)
    assert np.allclose(a["nl_saturated_fraction"][v], b["nl_saturated_fraction"][v], atol=0.02)


def test_planing_model_grows_its_grid_to_twice_its_first_step(dk_nonlinear):
    """With a planing model the one step rule grows the grid to at most 2 times its first step whatever the
    growth settings ask (each contact re-excites the contact dynamics: supercav.runs.choose_step)."""
    nl = dk_nonlinear.nonlinear
    assert (nl.dt_growth, nl.dt_max_factor, nl.hold_steps) == (1.05, 2.0, 40)
    h = np.diff(nl.nodes)
    assert np.allclose(h[:40], h[0], rtol=1e-9, atol=0) and h.max() <= 2.0 * h[0] * (1 + 1e-9)
    assert h.max() > 1.9 * h[0]


# -- uncertain actuator limits (actuators.*) -------------------------------------------------------

def _dk_text(t_end=0.1, actuators="deflection_limit_deg = 20.0", uncertainty="", montecarlo="", planing="benchmark"):
    """The dk2003 example with short runs, its [actuators] body replaced, its own uncertain limit removed and
    ``uncertainty`` tables appended (after the others: the draws of the other parameters stay the same);
    ``planing = "none"`` for a model whose grid may grow."""
    text = (EXAMPLES / "dk2003_montecarlo.toml").read_text().split('[uncertainty."actuators.deflection_limit"]')[0]
    text = text.replace('planing = "benchmark"', f'planing = "{planing}"')
    text = text.replace("nonlinear_t_end = 1.0", f"nonlinear_t_end = {t_end}\n{montecarlo}")
    return text.replace("deflection_limit_deg = 20.0", actuators) + "\n" + uncertainty


def _unc(path, **table):
    """One [uncertainty."path"] table as TOML text."""
    body = "\n".join(f"{k} = {v!r}" if not isinstance(v, str) else f'{k} = "{v}"' for k, v in table.items())
    return f'\n[uncertainty."{path}"]\n{body}\n'


def _load(text, nonlinear=True):
    return load_problem_text(text, nonlinear=nonlinear)[1]


@pytest.mark.parametrize("actuators, path, match", [
    ("deflection_limit_deg = 20.0", "actuators.delta_c.stiffness", "unknown parameter 'actuators.delta_c.stiffness'"),
    ("deflection_limit_deg = 20.0", "actuators.delta_x.rate_limit", "unknown parameter 'actuators.delta_x"),
    ("deflection_limit_deg = 20.0", "actuators.delta_c.deflection_limit_deg", "no _deg variant"),
    ("deflection_limit_deg = 20.0", "actuators.delta_c.rate_limit", "nominal rate_limit of delta_c is unset"),
    ("deflection_limit_deg = 20.0", "actuators.time_constant", "unset \\(0 = no lag\\)"),
    ("deflection_limit_deg = 20.0\n[actuators.delta_f]\ndeflection_limit_deg = 25.0", "actuators.deflection_limit",
     "nominal values differ"),
])
def test_actuator_path_validation(actuators, path, match):
    with pytest.raises(ValueError, match=match):
        _load(_dk_text(actuators=actuators, uncertainty=_unc(path, distribution="normal", rel_std=0.1)))


def test_actuator_path_needs_actuators_and_no_double_listing(paper):
    v, op = paper
    with pytest.raises(ValueError, match="needs an \\[actuators\\] section"):  # paper.toml: ideal actuators
        parse_uncertainty({"actuators.delta_c.deflection_limit": {"distribution": "normal", "rel_std": 0.1}}, v, op)
    text = _dk_text(uncertainty=_unc("actuators.deflection_limit", distribution="normal", rel_std=0.1)
                    + _unc("actuators.delta_f.deflection_limit", distribution="normal", rel_std=0.1))
    with pytest.raises(ValueError, match="both set the deflection_limit of delta_f"):
        _load(text)


def test_actuator_nominal_and_common_draw():
    from supercav.uncertainty import actuator_overrides, apply_actuators

    prob = _load(_dk_text(actuators="deflection_limit_deg = 20.0\nrate_limit = 5.0",
                          uncertainty=_unc("actuators.deflection_limit", distribution="normal", rel_std=0.1)
                          + _unc("actuators.delta_f.rate_limit", distribution="uniform", low=4.0, high=6.0)))
    d = dict((x.path, x) for x in prob.uncertainty.distributions)
    assert dict(d["actuators.deflection_limit"].params)["loc"] == pytest.approx(np.radians(20.0))  # the nominal, rad
    assert prob.nominal()["actuators.delta_f.rate_limit"] == 5.0
    vals = sample_values(prob.uncertainty, 3, 0, 5)
    ov = actuator_overrides(vals)
    assert ov["deflection_limit"][0] is ov["deflection_limit"][1]  # one draw for both inputs
    assert ov["rate_limit"][0] is None and _same(ov["rate_limit"][1], vals["actuators.delta_f.rate_limit"])
    acts = apply_actuators(prob.actuators, {p: vals[p][2] for p in vals})
    assert acts[0].deflection_limit == acts[1].deflection_limit == vals["actuators.deflection_limit"][2]
    assert acts[0].rate_limit == 5.0 and acts[1].rate_limit == vals["actuators.delta_f.rate_limit"][2]


def test_actuator_invalid_samples_are_recorded():
    from supercav.montecarlo.summary import summarize

    # wide spreads: some limits are drawn negative, some lags shorter than the RK4 step
    unc = (_unc("actuators.delta_c.deflection_limit", distribution="normal", rel_std=0.8)
           + _unc("actuators.delta_c.time_constant", distribution="uniform", low=0.0, high=0.004))
    text = _dk_text(actuators="deflection_limit_deg = 20.0\n[actuators.delta_c]\ntime_constant = 0.002",
                    uncertainty=unc)
    nl, lin = _load(text), _load(text, nonlinear=False)
    assert nl.nonlinear.steps_dt <= 0.1 * 0.002 * (1 + 1e-12)  # uniform from 0: the step floored at a tenth
    n = 120
    a, b = evaluate_chunk(nl, 4, 0, n), evaluate_chunk(lin, 4, 0, n)
    vals = sample_values(nl.uncertainty, 4, 0, n)
    L, tau = vals["actuators.delta_c.deflection_limit"], vals["actuators.delta_c.time_constant"]
    reasons = a["reason"]
    neg = np.array(["actuators.delta_c.deflection_limit must be > 0" in r for r in reasons])
    short = np.array(["actuators.delta_c.time_constant" in r and "shorter than the RK4 step" in r for r in reasons])
    assert neg.any() and short.any()
    assert np.array_equal(neg, L <= 0)  # every negative draw, and only those (the check comes first)
    assert np.array_equal(short, (L > 0) & (tau < nl.nonlinear.steps_dt))
    assert np.all(np.isnan(a["abscissa"][neg | short])) and np.all(np.isnan(a["nl_max_dev_q"][neg | short]))
    assert _same(a["actuators.delta_c.deflection_limit"], L)  # the drawn values are in the table, invalid too
    # the linear analysis alone: a negative limit is still a non-physical sample, a short lag is not
    assert _same(b["reason"][~short], a["reason"][~short]) and (b["reason"][short] == "").any()
    assert not any("RK4" in r for r in b["reason"])
    s = summarize(a, nl, n, 4)
    assert s["invalid"]["count"] == int((~a["valid"]).sum()) >= int(neg.sum() + short.sum())
    # the linear results do not depend on the actuators: the same bits as without the actuator parameters
    plain = evaluate_chunk(_load(_dk_text(), nonlinear=False), 4, 0, n)
    ok = b["valid"]
    for c in ("abscissa", "damping", "pole0_re", "rise_time_s", "settling_time_s", "trim_delta_c"):
        assert _same(b[c][ok], plain[c][ok]), c


def test_nonlinear_uncertain_actuators_match_solve_ivp():
    unc = (_unc("actuators.deflection_limit", distribution="lognormal", log_std=0.3)
           + _unc("actuators.delta_c.time_constant", distribution="uniform", rel_half_width=0.5))
    prob = _load(_dk_text(actuators="deflection_limit_deg = 20.0\n[actuators.delta_c]\ntime_constant = 0.002",
                          uncertainty=unc))
    n = 10
    cols = evaluate_chunk(prob, 2, 0, n)
    vals = sample_values(prob.uncertainty, 2, 0, n)
    nominal = evaluate_chunk(_load(_dk_text(actuators="deflection_limit_deg = 20.0\n[actuators.delta_c]\n"
                                                      "time_constant = 0.002")), 2, 0, n)
    # as test_nonlinear_batched_matches_solve_ivp (RK4 at |lambda| dt = 0.25, kinks located; the lag's rate
    # clip is a kink not located): measured 8e-5 relative on the peak pitch rate, 5e-8 m/s on the final dw
    _check_against_solve_ivp(prob, cols, vals, n, rtol=1e-11, atol=1e-13)
    v = cols["valid"]
    assert (cols["nl_saturated_fraction"][v] > 0).any()  # the runs reach their (sampled) limits
    # the sampled limits and lags change the runs (the nominal actuators give other results)
    assert np.max(np.abs(cols["nl_max_dev_q"][v] / nominal["nl_max_dev_q"][v] - 1)) > 1e-2


def test_nonlinear_uncertain_rate_limits_are_the_integrators():
    # delta_c: lag and rate limit, delta_f: rate limit without a lag (the ramp), all three per sample
    unc = (_unc("actuators.delta_c.rate_limit", distribution="uniform", low=2.0, high=4.0)
           + _unc("actuators.delta_f.rate_limit", distribution="lognormal", log_std=0.3)
           + _unc("actuators.delta_c.time_constant", distribution="uniform", low=0.003, high=0.005))
    prob = _load(_dk_text(actuators="deflection_limit_deg = 20.0\n[actuators.delta_c]\nrate_limit = 3.0\n"
                                    "time_constant = 0.004\n[actuators.delta_f]\nrate_limit = 2.0",
                          uncertainty=unc))
    vals = sample_values(prob.uncertainty, 5, 0, 8)
    acts = apply_actuators_of(prob, {p: vals[p][0] for p in prob.uncertainty.paths})
    assert (acts[0].rate_limit, acts[1].rate_limit) == (vals["actuators.delta_c.rate_limit"][0],
                                                        vals["actuators.delta_f.rate_limit"][0])
    _check_against_single_runs(prob, 5, 8)   # each sample with its own actuator values


def apply_actuators_of(prob, sample):
    from supercav.uncertainty import apply_actuators

    return apply_actuators(prob.actuators, sample)


def test_nonlinear_uncertain_actuators_identical_whatever_the_chunk_size():
    unc = (_unc("actuators.deflection_limit", distribution="lognormal", log_std=0.3)
           + _unc("actuators.delta_c.rate_limit", distribution="uniform", low=2.0, high=4.0)
           + _unc("actuators.delta_c.time_constant", distribution="uniform", low=0.003, high=0.005)
           + _unc("actuators.delta_f.rate_limit", distribution="lognormal", log_std=0.3))
    prob = _load(_dk_text(actuators="deflection_limit_deg = 20.0\n[actuators.delta_c]\nrate_limit = 3.0\n"
                                    "time_constant = 0.004\n[actuators.delta_f]\nrate_limit = 2.0",
                          uncertainty=unc))
    a = run_montecarlo(prob, 24, 4, chunk_size=24, progress=_quiet(24))
    assert a.columns["valid"].sum() >= 12 and (a.columns["nl_saturated_fraction"][a.columns["valid"]] > 0).any()
    for chunk in (1, 5):
        b = run_montecarlo(prob, 24, 4, chunk_size=chunk, progress=_quiet(24))
        for c, col in a.columns.items():
            assert _same(col, b.columns[c]), (chunk, c)


def test_run_batch_rejects_bad_actuator_arrays(dk_nonlinear):
    from dataclasses import replace

    from supercav.eom import PitchModel
    from supercav.montecarlo.nonlinear import run_batch
    from supercav.trimming import trim

    prob = dk_nonlinear
    v, op = prob.vehicle, prob.op
    tp = trim(PitchModel(v, replace(op, speed=np.full(3, op.speed))))
    bm, x, u = tp.model, tp.x, tp.u
    K = prob.controller
    with pytest.raises(ValueError, match="unset in the nominal run"):
        run_batch(bm, x, u, K, prob.nonlinear, actuators={"rate_limit": [np.ones(3), None]})
    with pytest.raises(ValueError, match="finite and > 0"):
        run_batch(bm, x, u, K, prob.nonlinear, actuators={"deflection_limit": [np.array([0.3, -0.1, 0.3]), None]})
    with pytest.raises(ValueError, match="shape"):
        run_batch(bm, x, u, K, prob.nonlinear, actuators={"deflection_limit": [np.ones(2), None]})


def test_cli_notes_actuators_without_nonlinear(tmp_path, capsys):
    out = tmp_path / "lin"
    assert _run_cli(["montecarlo", str(EXAMPLES / "dk2003_montecarlo.toml"), "--n", "6", "--seed", "0",
                     "--out", str(out), "--no-figures"]) == 0
    assert "actuators.deflection_limit act on the --nonlinear runs only" in capsys.readouterr().err
    assert "actuators.deflection_limit" in read_table(next(out.glob("samples.*")))



# -- [montecarlo] step-grid settings ------------------------------------------------------------------

@pytest.mark.parametrize("table, match", [
    ({"nonlinear_dt_growth": 0.9}, "nonlinear_dt_growth must be a finite number >= 1"),
    ({"nonlinear_dt_growth": "1.05"}, "nonlinear_dt_growth must be a finite number >= 1"),
    ({"nonlinear_dt_growth": float("inf")}, "nonlinear_dt_growth must be a finite number >= 1"),
    ({"nonlinear_dt_max_factor": 0.5}, "nonlinear_dt_max_factor must be a finite number >= 1"),
    ({"nonlinear_hold_steps": -1}, "nonlinear_hold_steps must be an integer >= 0"),
    ({"nonlinear_hold_steps": 2.5}, "nonlinear_hold_steps must be an integer >= 0"),
    ({"nonlinear_hold_steps": True}, "nonlinear_hold_steps must be an integer >= 0"),
    ({"nonlinear_dt_grow": 1.0}, "unknown key"),
])
def test_step_grid_settings_validation(table, match):
    with pytest.raises(ValueError, match=match):
        parse_settings(table)


def test_step_grid_settings_reach_the_runs(tmp_path):
    default = _load(_dk_text(planing="none"))   # no planing: the grid may grow
    assert default.nonlinear.steps < round(0.1 / default.nonlinear.steps_dt)  # the growing grid
    equal = _load(_dk_text(montecarlo="nonlinear_dt_growth = 1", planing="none"))
    nl = equal.nonlinear
    # equal steps divide the run (supercav.runs.choose_step): the first step of the growing grid, shortened to fit
    assert nl.dt_growth == 1.0 and nl.dt == 0.1 / np.ceil(0.1 / default.nonlinear.dt) <= default.nonlinear.dt
    assert np.array_equal(nl.nodes, np.linspace(0.0, 0.1, int(np.ceil(0.1 / nl.dt - 1e-9)) + 1))  # equal steps
    custom = _load(_dk_text(montecarlo="nonlinear_dt_growth = 1.1\nnonlinear_dt_max_factor = 3\n"
                                       "nonlinear_hold_steps = 10", planing="none")).nonlinear
    h = np.diff(custom.nodes)
    assert (custom.dt_growth, custom.dt_max_factor, custom.hold_steps) == (1.1, 3.0, 10)
    assert np.allclose(h[:10], h[0]) and h[10] == pytest.approx(1.1 * h[0]) and h.max() == pytest.approx(3 * h[0])
    assert default.digest() != equal.digest()  # a resume does not mix the two
    # end to end: the command with equal steps
    cfg = tmp_path / "equal.toml"
    cfg.write_text(_dk_text(montecarlo="nonlinear_dt_growth = 1", planing="none"))
    out = tmp_path / "eq"
    assert _run_cli(["montecarlo", str(cfg), "--n", "8", "--seed", "2", "--nonlinear", "--out", str(out),
                     "--no-figures"]) == 0
    s = json.loads((out / "summary.json").read_text())
    assert s["nonlinear"]["runs"] == s["valid"] > 0
    cols = read_table(next(out.glob("samples.*")))
    ref = evaluate_chunk(equal, 2, 0, 8)
    v = ref["valid"]
    assert np.allclose(cols["nl_max_dev_q"][v], ref["nl_max_dev_q"][v], rtol=1e-12)

"""supercav simulate: designs on the full model, the nonlinear closed loop, tail slap, and the
paper's design on real hardware."""

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

from supercav.control import loop_margins, lqr
from supercav.control.design import DesignSpec, design_controller
from supercav.eom import PitchModel
from supercav.io.cli import main
from supercav.io.config import dumps_schedule, load_config
from supercav.jobs.hardware import hardware_study
from supercav.jobs.montecarlo import nominal_controller
from reference import cao2011
from supercav.jobs.simulate import SimulationWarning, run_simulation
from supercav.jobs.spec import SimulationSettings
from supercav.linearization import linearize
from supercav.simulate.closedloop import Actuator
from supercav.trimming import trim
from supercav.vehicle import preset

PAPER_K = np.array(cao2011.values(cao2011.K37))  # [Cao2011, eq. 37]

ROOT = Path(__file__).resolve().parents[1]
DK_EXAMPLE = ROOT / "examples" / "dk2003.toml"
TAIL_SLAP_K = np.array([[-0.1, 1.0, 0.0, 0.2], [0.0, 0.0, 0.0, 0.0]])  # examples/dk2003.toml


GAIN = DesignSpec(controller="gain", gain=TAIL_SLAP_K, feedback_states=("z", "theta", "w", "q"))


@pytest.fixture(scope="module")
def dk():
    return PitchModel(*preset("dk2003"))


def _run(model, design=GAIN, actuators=None, **settings):
    return run_simulation(model.vehicle, model.op, design, SimulationSettings(**settings), actuators)


@pytest.fixture(scope="module")
def tail_slap(dk):
    return _run(dk, t_end=20.0, dt=1e-3)


def test_limit_cycle_found_and_characterised(tail_slap):
    lc = tail_slap.limit_cycle.cycle
    assert lc is not None, tail_slap.limit_cycle.reason
    # regression, not validation: the documented controller of examples/dk2003.toml
    assert lc.period == pytest.approx(1.7195, rel=1e-3)
    assert lc.peak_to_peak["w"] == pytest.approx(3.555, rel=1e-3)
    assert 0.2 < lc.planing_fraction < 0.4
    assert lc.peak_planing_force == pytest.approx(150.9, rel=1e-2)
    # the tail slaps both walls: planing force of both signs
    f = tail_slap.result.outputs["planing_force_N"]
    assert f.max() > 100 and f.min() < -100


def test_tail_slap_converges_under_step_refinement(dk):
    runs = [_run(dk, t_end=4.0, dt=dt) for dt in (2e-3, 1e-3, 5e-4, 2.5e-4)]
    ref = runs[-1].result.x[-1]
    e = [np.abs(r.result.x[-1] - ref).max() for r in runs[:-1]]
    # fourth-order RK with located contact events: the error falls ~16x per halving; ask for 4x
    assert e[0] > 4 * e[1] > 16 * e[2]
    assert e[2] < 1e-6
    ev = [len(r.result.events["switching"]) for r in runs]
    assert len(set(ev)) == 1 and ev[0] > 10  # the same contact sequence at every step size


def test_lqr_design_on_the_4_state_model_has_guaranteed_margins(dk):
    tp = trim(dk)
    lm = linearize(tp)
    d = design_controller(lm, DesignSpec(controller="lqr"))
    assert np.all(d.poles.real < 0)
    for m in d.margins:
        # Kalman's guarantees for LQR with diagonal R: phase margin >= 60 deg, gain down to 1/2
        assert m.phase_margin_deg >= 60.0 - 1e-6
        assert m.gain_margin_lower <= 0.5 + 1e-9
    pl = design_controller(lm, DesignSpec(controller="place"))
    assert np.allclose(np.sort_complex(pl.poles), np.sort_complex(d.poles), rtol=1e-8)  # same poles, robust X


def test_lqr_rejects_bad_weights():
    with pytest.raises(ValueError, match="positive definite"):
        lqr([[0.0, 1.0], [0.0, 0.0]], [[0.0], [1.0]], R=[[0.0]])


def test_contact_at_the_initial_condition_is_an_error(dk):
    with pytest.raises(ValueError, match="initial condition puts the tail in contact"):
        _run(dk, DesignSpec(), t_end=1.0, initial={"w": 3.0})


def test_diverging_run_stops_with_a_message_and_no_nan(dk):
    with pytest.warns(SimulationWarning, match="planing force leaves the range of its formula"):
        job = _run(dk, DesignSpec(controller="none"), t_end=3.0, dt=1e-3, initial={"w": 0.5})
    assert job.result.stopped and "exceeded" in job.result.message
    r = job.result
    assert np.all(np.isfinite(r.x))
    # stopped at the first record beyond the model's divergence bounds (|w| <= 0.2 V ...), and it says which
    over = np.flatnonzero(np.any(np.abs(r.x) > dk.bounds(), axis=1))
    assert over.tolist() == [len(r.t) - 1] and r.t[-1] == r.t_stop
    k = int(np.flatnonzero(np.abs(r.x[-1]) > dk.bounds())[0])
    assert f"state {r.state_names[k]!r} = {r.x[-1, k]:.6g} exceeded the divergence limit {dk.bounds()[k]:g}" \
        in r.message
    assert job.limit_cycle.cycle is None and "stopped" in job.limit_cycle.reason


def test_cavity_memory_delay_model_runs(dk):
    v = dk.vehicle
    mem = PitchModel(dataclasses.replace(v, components=dataclasses.replace(v.components, cavity_memory=True)),
                     dk.op)
    assert mem.delay == pytest.approx(1.8 / 75.0, rel=1e-12)  # L_t / V
    job = _run(mem, DesignSpec(controller="lqr"), t_end=1.0, dt=1e-3, initial={"w": 0.5})
    assert not job.result.stopped
    # memory changes the planing geometry: the transom offset now lags the cavitator's path.  Recomputed from
    # the recorded states: d(t) = depth of the transom at t - depth of the cavitator at t - L_t/V, depth(x_p) =
    # z - (x_p - x_ref) theta (small angle), the trim state before t = 0; stations from the geometry
    r, geo = job.result, mem.vehicle
    x_c, x_t = geo.mass.cg_station - geo.cavitator.station, geo.mass.cg_station - geo.body.length
    x_ref = x_c if geo.components.reference == "cavitator" else 0.0
    assert mem.small_angle  # the depth below uses theta, not sin(theta)
    lag = int(round(mem.delay / 1e-3))  # 24 records: the delay falls on the record grid
    assert np.allclose(r.t[lag:] - r.t[:-lag], mem.delay, rtol=0, atol=1e-12)  # rounding of the times only
    iz, ith = r.state_names.index("z"), r.state_names.index("theta")
    z_d, th_d = (np.concatenate([np.full(lag, job.trim.x[k]), r.x[:-lag, k]]) for k in (iz, ith))
    d_ref = (r.x[:, iz] - (x_t - x_ref) * r.x[:, ith]) - (z_d - (x_c - x_ref) * th_d)
    d = r.outputs["transom_offset_m"]
    # the history is the recorded nodes themselves at t - L_t/V (Hermite at a node): rounding only, offsets ~1e-2 m
    assert np.allclose(d, d_ref, rtol=0, atol=1e-12)
    # and it is not the instantaneous offset L_t w_c / V (w_c = w here): the two differ by ~1e-2 m
    inst = geo.transom_distance * r.x[:, r.state_names.index("w")] / mem.op.speed
    assert np.max(np.abs(d - inst)) > 1e-3


def test_paper_design_on_real_hardware():
    h = hardware_study(PitchModel(*preset("paper")), PAPER_K)
    out = h.outcomes()
    assert out["ideal, continuous"]["verdict"] == "settled"
    assert out["actuators, sampled at 1000 Hz"]["verdict"] in ("diverged", "departing")
    assert out["actuators, sampled at 1000 Hz"]["saturated"]
    # the least control rates: the loop on (w, q) discretised for a zero-order hold (scipy's cont2discrete, an
    # independent discretisation) is stable just above the rate and unstable just below it
    from scipy.signal import cont2discrete

    sub = linearize(trim(PitchModel(*preset("paper")))).reduced(("w", "q"))
    for rate, delay in ((h.zoh_rate_hz, 0), (h.zoh_delay_rate_hz, 1)):
        for f, stable in ((1 + 1e-6, True), (1 - 1e-6, False)):
            Phi, Gam, *_ = cont2discrete((sub.A, sub.B, np.eye(2), np.zeros((2, 2))), 1 / (f * rate), method="zoh")
            M = Phi - Gam @ PAPER_K if delay == 0 else np.block([[Phi, Gam], [-PAPER_K, np.zeros((2, 2))]])
            assert (np.max(np.abs(np.linalg.eigvals(M))) < 1) == stable, (rate, delay, f)
    assert 6e3 < h.zoh_rate_hz < 8e3 and 17e3 < h.zoh_delay_rate_hz < 21e3  # issue 17: ~7 kHz and ~19 kHz
    dmin = min(m.delay_margin_s for m in h.margins)
    assert h.delay_margin_rate_hz == pytest.approx(1 / dmin, rel=1e-12)  # reported as a scale, not a requirement
    assert h.printed_plant_rates_hz is None  # only reproduce passes the printed plant
    # saturation threshold by hand: |K_w| w = delta_max
    assert h.saturation_disturbance_w == pytest.approx(np.radians(20) / 11.5640, rel=1e-12)


def test_simulate_cli_writes_results_and_figures(tmp_path, capsys):
    assert main(["simulate", str(DK_EXAMPLE), "--out", str(tmp_path)]) == 0
    d = json.loads((tmp_path / "results.json").read_text())
    for key in ("trim", "linear_model", "controller", "simulation", "limit_cycle"):
        assert key in d
    assert d["limit_cycle"]["found"] and d["linear_model"]["states"] == ["z", "theta", "w", "q"]
    for name in ("time_histories.png", "side_view.png", "report.md"):
        assert (tmp_path / name).stat().st_size > 0
    out = capsys.readouterr().out
    assert "limit cycle: envelope period 1.719 s" in out
    assert "tail slap: 9 slaps per wall episode" in out and "at 24.5 Hz" in out
    assert "under cavitator = linear-v2: the same gain's linear closed loop is stable" in out
    assert d["variant"]["other"] == "linear-v2" and d["variant"]["closed_loop_stable"] is True
    assert "NaN" not in (tmp_path / "results.json").read_text()


def _cfg(tmp_path, extra):
    p = tmp_path / "v.toml"
    p.write_text(DK_EXAMPLE.read_text() + extra)
    return str(p)


@pytest.mark.parametrize("extra, match", [
    ("\n[actuators]\ndeflection_limit_deg = 0.0\n", "deflection_limit must be > 0"),
    ("\n[actuators]\nrate_limit = -1.0\n", "rate_limit must be > 0"),
    ("\n[actuators]\nsize = 3\n", "unknown key"),
])
def test_simulate_bad_hardware_exit_2(tmp_path, capsys, extra, match):
    assert main(["simulate", _cfg(tmp_path, extra), "--out", str(tmp_path / "o")]) == 2
    assert match in capsys.readouterr().err


def test_control_period_longer_than_the_run_exit_2(tmp_path, capsys):
    cfg = DK_EXAMPLE.read_text().replace("t_end = 20.0", "t_end = 0.5\ncontrol_period = 1.0")
    p = tmp_path / "v.toml"
    p.write_text(cfg)
    assert main(["simulate", str(p), "--out", str(tmp_path / "o")]) == 2
    assert "control_period must be <= t_end" in capsys.readouterr().err


def test_actuators_from_toml(tmp_path):
    cfg = load_config(_cfg(tmp_path, "\n[actuators]\ndeflection_limit_deg = 15.0\nrate_limit_deg = 300.0\n"
                                      "time_constant = 0.01\n[actuators.delta_f]\ntime_constant = 0.02\n"))
    a_c, a_f = cfg.actuators
    assert a_c == Actuator(np.radians(15.0), np.radians(300.0), 0.01)  # _deg converted at the edge
    assert a_f.time_constant == 0.02 and a_f.deflection_limit == a_c.deflection_limit
    text = DK_EXAMPLE.read_text().replace("initial_w = 0.5", "initial_w = 0.5\nsnapshots = [1.0, 2.5]")
    p = tmp_path / "snap.toml"
    p.write_text(text)
    assert load_config(p).simulation.snapshots == (1.0, 2.5)  # the side view's chosen instants


def test_loop_margins_of_known_loops():
    # L(s) = 2/(s+1): |L| = 1 at w = sqrt(3), phase -60 deg -> PM = 120 deg; stable for every gain k > 0
    m = loop_margins([[-1.0]], [[1.0]], [[2.0]])[0]
    assert m.crossover_rad_s == pytest.approx(np.sqrt(3), rel=1e-9)
    assert m.phase_margin_deg == pytest.approx(120.0, rel=1e-9)
    assert m.gain_margin_upper == np.inf and m.gain_margin_lower == 0.0
    assert m.delay_margin_s == pytest.approx(np.radians(120.0) / np.sqrt(3), rel=1e-9)
    # unstable plant L(s) = 2/(s-1): closed-loop pole 1 - 2k, stable for k > 1/2; PM = 180 - 120 = 60 deg
    m = loop_margins([[1.0]], [[1.0]], [[2.0]])[0]
    assert m.gain_margin_lower == pytest.approx(0.5, rel=1e-9)  # bisection to 60 halvings of log k
    assert m.phase_margin_deg == pytest.approx(60.0, rel=1e-9)


# -- gain schedule (supercav schedule) in supercav simulate ---------------------------------------

@pytest.fixture(scope="module")
def dk_schedule():
    from supercav.control.schedule import build_schedule

    cfg = load_config(DK_EXAMPLE)
    return build_schedule(cfg.vehicle, cfg.op, nominal_controller(cfg, "lqr"), [65.0, 75.0, 85.0], [0.028, 0.032],
                          "lqr").schedule


def test_simulate_with_a_schedule_file(tmp_path, capsys, dk_schedule):
    (tmp_path / "sub").mkdir()
    (tmp_path / "sub" / "schedule.toml").write_text(dumps_schedule(dk_schedule))
    text = DK_EXAMPLE.read_text().replace('controller = "gain"', 'schedule = "sub/schedule.toml"').replace(
        "t_end = 20.0", "t_end = 0.3").replace("gain = [[-0.1, 1.0, 0.0, 0.2], [0.0, 0.0, 0.0, 0.0]]", "")
    cfg_path = tmp_path / "cfg" / "v.toml"
    cfg_path.parent.mkdir()
    cfg_path.write_text(text.replace('"sub/schedule.toml"', '"../sub/schedule.toml"'))
    cfg = load_config(cfg_path)
    # resolved relative to the configuration file, and the controller set to "schedule"
    assert cfg.design.controller == "schedule"
    assert Path(cfg.design.schedule).resolve() == (tmp_path / "sub" / "schedule.toml").resolve()
    job = run_simulation(cfg.vehicle, cfg.op, cfg.design, cfg.simulation, cfg.actuators, schedule=dk_schedule)
    idx = [job.linear.state_names.index(s) for s in dk_schedule.feedback_states]
    # at the operating point (75 m/s, sigma 0.03: a grid speed, mid-cell sigma) the gain is the schedule's there
    assert np.array_equal(job.controller.K[:, idx], dk_schedule.gain_at(75.0, 0.03)[0])
    assert job.result.message == "completed" and np.all(job.controller.poles.real < 0)
    assert main(["simulate", str(cfg_path), "--out", str(tmp_path / "o")]) == 0
    assert "controller schedule" in capsys.readouterr().out


def test_schedule_controller_needs_a_file(tmp_path, capsys):
    with pytest.raises(ValueError, match="schedule"):
        DesignSpec(controller="schedule")
    p = tmp_path / "v.toml"
    p.write_text(DK_EXAMPLE.read_text().replace('controller = "gain"', 'schedule = "missing.toml"'))
    assert main(["simulate", str(p), "--out", str(tmp_path / "o")]) == 2
    assert "cannot read the gain schedule" in capsys.readouterr().err


def test_scheduled_feedback_follows_the_speed_state():
    from supercav.control.schedule import ScheduledStateFeedback, build_schedule

    model = PitchModel(*preset("paper"))  # dynamic speed: the u state schedules the gain
    cfg = load_config(ROOT / "examples" / "paper.toml")
    sched = build_schedule(cfg.vehicle, cfg.op, nominal_controller(cfg, "place"), [115.0, 124.0, 133.0],
                           [0.019, 0.021], "place").schedule
    tp = trim(model)
    pol = ScheduledStateFeedback(sched, tp.x, tp.u, model.state_names, model.op.speed, model.op.sigma)
    names = model.state_names
    x = tp.x.copy()
    x[names.index("w")] += 0.1
    idx = [names.index(s) for s in sched.feedback_states]
    for u in (118.0, 124.0, 140.0):
        x[names.index("u")] = u
        K = sched.gain_at(u, model.op.sigma)[0]
        assert np.allclose(pol(0.0, x), tp.u - K @ (x[idx] - tp.x[idx]), rtol=1e-15, atol=0)
    x[names.index("u")] = 118.0
    y = x.copy()
    y[names.index("u")] = 130.0
    assert not np.allclose(pol(0.0, x), pol(0.0, y))  # the gain moves with the speed


def test_default_step_resolves_the_closed_loop_and_says_why(dk):
    job = _run(dk, DesignSpec(controller="lqr"), t_end=0.2)
    st = job.step
    assert st.dt > 0 and "fastest closed-loop pole" in st.reason or "lag" in st.reason or "t_end" in st.reason
    assert st.lam_dt <= 1.5 + 1e-12  # the largest step inside the RK4 stability interval, with margin
    assert st.fastest >= np.max(np.abs(job.controller.poles))  # the contact dynamics included


def test_a_step_beyond_the_rk4_stability_interval_warns(dk):
    with pytest.warns(SimulationWarning) as record:
        job = _run(dk, DesignSpec(controller="lqr"), t_end=0.05, dt=0.01)
    # the unstable step makes the deflections and the planing leave the model: each finding is its own warning
    assert any("stability interval of RK4" in str(w.message) for w in record)
    assert len(job.warnings) == len(record) >= 2


def test_check_step_reports_the_outcome_at_half_the_step(dk):
    job = run_simulation(dk.vehicle, dk.op, DesignSpec(controller="lqr"), SimulationSettings(t_end=0.2),
                         check_step=True)
    assert job.step_check.same_outcome and job.step_check.dt_half == pytest.approx(job.step.dt / 2)


def test_scheduled_feedback_on_a_batch_interpolates_per_run():
    from supercav.control.schedule import GainSchedule
    from supercav.control.schedule import ScheduledStateFeedback
    from supercav.simulate.closedloop import SimulationSpec, simulate_closed_loop

    model = PitchModel(*preset("paper"))  # dynamic speed: the u state schedules the gain
    names = model.state_names
    rng = np.random.default_rng(2)
    sched = GainSchedule((115.0, 124.0, 133.0), (0.019, 0.021), ("w", "q"), rng.normal(0.0, 0.3, (3, 2, 2, 2)))
    tp = trim(model)
    pol = ScheduledStateFeedback(sched, tp.x, tp.u, names, model.op.speed, model.op.sigma)
    X = np.repeat(tp.x[None, :], 4, axis=0)
    X[:, names.index("u")] = [118.0, 124.0, 131.0, 140.0]
    X[:, names.index("w")] += [0.1, -0.2, 0.05, 0.3]
    batch = pol(0.0, X)
    assert batch.shape == (4, 2)
    for i in range(4):   # each run's gain at its own speed; the same operations as one run: same bits
        assert np.array_equal(batch[i], pol(0.0, X[i]))
        K = sched.gain_at(X[i, names.index("u")], model.op.sigma)[0]
        idx = [names.index(s) for s in sched.feedback_states]
        assert np.allclose(batch[i], tp.u - K @ (X[i, idx] - tp.x[idx]), rtol=1e-14, atol=1e-16)
    # a short batch of two runs of the scalar model is the two single runs, bit for bit
    x0 = X[:2].copy()
    spec = SimulationSpec(t_end=2e-4, dt=1e-5)
    r = simulate_closed_loop(model, x0, pol, spec, u_trim=tp.u)
    for i in range(2):
        one = simulate_closed_loop(model, x0[i], pol, spec, u_trim=tp.u)
        assert np.array_equal(one.x, r.x[i]) and np.array_equal(one.u_command, r.u_command[i])


@pytest.mark.slow
def test_a_run_that_left_its_model_says_so_on_the_run_line_and_in_the_report(tmp_path, capsys):
    # the paper example with the default 0.5 m/s heave: its gain (37) commands about 9 rad of fin per m/s of w,
    # 270 deg at t = 0, beyond the 45 deg of the C cos e sin e force law: the run goes on but is not physical
    text = (ROOT / "examples" / "paper.toml").read_text().replace("initial_w = 0.02", "initial_w = 0.5")
    cfg = tmp_path / "paper_big.toml"
    cfg.write_text(text)
    assert main(["simulate", str(cfg), "--out", str(tmp_path / "o")]) == 0
    run_line = [ln for ln in capsys.readouterr().out.splitlines() if ln.startswith("run: ")][0]
    assert run_line.startswith("run: left its model at t = 0 s (not physical after that: see the warning)")
    d = json.loads((tmp_path / "o" / "results.json").read_text())
    assert d["simulation"]["outcome"] == "left its model" and d["simulation"]["left_model_t_s"] == 0.0
    assert d["run_check"]["peak_deflection_deg"]["delta_f"] > 200
    assert "; left its model at t = 0 s (it ran to its end" in (tmp_path / "o" / "report.md").read_text()


@pytest.mark.slow
def test_the_shipped_paper_example_stays_in_its_model(tmp_path, capsys):
    assert main(["simulate", str(ROOT / "examples" / "paper.toml"), "--out", str(tmp_path)]) == 0
    d = json.loads((tmp_path / "results.json").read_text())
    assert d["simulation"]["outcome"] == "completed" and d["simulation"]["left_model_t_s"] is None
    # the fin's peak is about K22 w0 = 9.02 rad per m/s x 0.02 m/s = 10.3 deg, plus the transient of q
    assert 10.0 < d["run_check"]["peak_deflection_deg"]["delta_f"] < 45.0

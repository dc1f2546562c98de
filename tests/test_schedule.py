"""Gain schedules: designs over speed and cavitation number, bilinear gains, the off-grid check, the CLI, and
the schedule flown along a speed ramp on the nonlinear model."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import pytest

from supercav._atomic import LOCK_NAME
from supercav.control.schedule import build_schedule
from supercav.io.cli_schedule import add_schedule_parser, parse_ramp, parse_range
from supercav.io.loading import load_problem
from supercav.io.config import dumps_schedule, load_config
from supercav.io.outputs import MARKER
from supercav.jobs.montecarlo import nominal_controller
from supercav.jobs.schedule import ramp_check
from supercav.montecarlo.evaluate import evaluate_chunk, evaluate_sample
from supercav.uncertainty import sample_values

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"


def _build(cfg, speeds, sigmas, kind):
    return build_schedule(cfg.vehicle, cfg.op, nominal_controller(cfg, None if cfg.design.controller in ("lqr", "place")
                                                                  else "lqr"), speeds, sigmas, kind)


# -- gain schedule ------------------------------------------------------------------------------

@pytest.mark.parametrize("text", ["100:130", "130:100:3", "a:b:3", "100:130:0", "-1:2:3"])
def test_schedule_range_errors(text):
    with pytest.raises(ValueError, match="--speed"):
        parse_range(text, "speed")


@pytest.fixture(scope="module")
def paper_schedule():
    cfg = load_config(EXAMPLES / "paper.toml")
    return cfg, _build(cfg, [115.0, 124.0, 133.0], [0.019, 0.02, 0.021], "place")


def test_schedule_designs_and_interpolates(paper_schedule):
    cfg, res = paper_schedule
    s = res.schedule
    assert s.gains.shape == (3, 3, 2, 2)
    # at a grid node the interpolation returns the node's gain (weights 1, 0, 0, 0)
    assert np.array_equal(s.gain_at([124.0], [0.02])[0], s.gains[1, 1])
    # placement of two poles with two inputs is exact (normal closed loop): rounding only
    assert np.nanmax(res.grid_pole_error) < 1e-9
    c = res.checks
    assert c["points"] == 4 and c["all_stable"]
    # bilinear gains between designs that place the same poles move them by little: a regression bound
    assert max(c["pole_error_vs_target"]) < 0.2
    # held at the edges outside the grid
    assert np.array_equal(s.gain_at([200.0], [0.05])[0], s.gains[2, 2])


def test_schedule_file_drives_montecarlo(paper_schedule, tmp_path):
    cfg, res = paper_schedule
    path = tmp_path / "schedule.toml"
    path.write_text(dumps_schedule(res.schedule))
    _, prob = load_problem(EXAMPLES / "paper_montecarlo.toml", controller=str(path))
    assert prob.controller.name == "schedule"
    cols = evaluate_chunk(prob, 1, 0, 10)
    vals = sample_values(prob.uncertainty, 1, 0, 10)
    for i in range(10):
        rec = evaluate_sample(prob, {p: vals[p][i] for p in prob.uncertainty.paths}, i)
        # the same evaluator with the per-sample scheduled gain, one sample or ten: the same bits
        assert cols["abscissa"][i] == rec["abscissa"] or (np.isnan(cols["abscissa"][i]) and np.isnan(rec["abscissa"]))
    # the scheduled gain differs from the nominal fixed gain away from the nominal point
    fixed = evaluate_chunk(dataclasses_replace_controller(prob), 1, 0, 10)
    assert not np.allclose(fixed["abscissa"], cols["abscissa"], rtol=1e-6)


def dataclasses_replace_controller(prob):
    import dataclasses

    return dataclasses.replace(prob, controller=dataclasses.replace(prob.controller, schedule=None))


def test_schedule_cli(tmp_path):
    parser = argparse.ArgumentParser(prog="supercav")
    add_schedule_parser(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(["schedule", str(EXAMPLES / "dk2003_montecarlo.toml"), "--speed", "70:80:2",
                              "--sigma", "0.028:0.032:2", "--controller", "lqr", "--out", str(tmp_path)])
    assert args.func(args) == 0
    import tomllib

    data = tomllib.loads((tmp_path / "schedule.toml").read_text())
    assert np.array(data["gains"]).shape == (2, 2, 2, 4)
    assert json.loads((tmp_path / "results.json").read_text())["off_grid"]["points"] == 1


# -- gain schedule along a speed ramp --------------------------------------------------------------

@pytest.fixture(scope="module")
def dk_schedule():
    cfg = load_config(EXAMPLES / "dk2003.toml")
    return cfg, _build(cfg, [65.0, 75.0, 85.0], [0.028, 0.032], "lqr").schedule


@pytest.mark.parametrize("text", ["70:80", "70:80:0", "70:70:1", "a:80:1", "-70:80:1"])
def test_ramp_range_errors(text):
    with pytest.raises(ValueError, match="--ramp"):
        parse_ramp(text)


def test_ramp_check_schedules_the_gain(dk_schedule):
    cfg, sched = dk_schedule
    r = ramp_check(cfg, sched, 68.0, 82.0, 0.1, segments=10, disturbance={"w": 0.2})
    f = ramp_check(cfg, sched, 68.0, 82.0, 0.1, segments=10, dt=r["dt_s"], disturbance={"w": 0.2}, scheduled=False)
    assert r["stable"] and not r["diverged"] and r["frozen_all_stable"] and r["within_grid"]
    assert len(r["pieces"]) == 10 and r["t_reached_s"] == pytest.approx(0.1)
    speeds = [p["speed_m_s"] for p in r["pieces"]]
    assert speeds[0] == pytest.approx(68.7) and speeds[-1] == pytest.approx(81.3)  # piece midpoints
    for p in r["pieces"]:  # the gain of each piece is the schedule at its speed
        assert np.allclose(p["gain"], sched.gain_at(p["speed_m_s"], cfg.op.sigma)[0], rtol=1e-14, atol=0)
    for p in f["pieces"]:  # fixed: held at the start speed
        assert np.allclose(p["gain"], sched.gain_at(68.0, cfg.op.sigma)[0], rtol=1e-14, atol=0)
    # the scheduled and the fixed gain give different runs (the ramp crosses half the grid)
    assert r["peak_dev_q_rad_s"] != pytest.approx(f["peak_dev_q_rad_s"], rel=1e-6)
    # the heave offset decays (LQR poles at -7 rad/s and faster): less than the initial 0.2 m/s at 0.1 s
    assert r["peak_dev_w_m_s"] == pytest.approx(0.2) and abs(r["final_dev_w_m_s"]) < 0.2


def test_ramp_too_long_refused_with_its_estimate(dk_schedule):
    # regression: a 3600 s ramp at the RK4 step of a fast closed loop (about 1e8 steps, hours and
    # gigabytes of history) ran without end; it is refused before any integration, with its estimate
    cfg, sched = dk_schedule
    with pytest.raises(ValueError, match=r"ramp: 3600 s .* steps, about .* h and .* GB .* at most 1e\+06 steps"):
        ramp_check(cfg, sched, 68.0, 82.0, 3600.0)


def test_ramp_of_one_piece_is_the_scheduled_simulation(dk_schedule):
    import dataclasses

    from supercav.jobs.simulate import run_simulation

    cfg, sched = dk_schedule
    r = ramp_check(cfg, sched, 74.0, 76.0, 0.05, segments=1, disturbance={"w": 0.5})
    st = dataclasses.replace(cfg.simulation, t_end=0.05, dt=r["dt_s"], initial={"w": 0.5})
    design = dataclasses.replace(cfg.design, controller="schedule", schedule="in memory")
    job = run_simulation(cfg.vehicle, cfg.op, design, st, cfg.actuators, schedule=sched)
    names = job.result.state_names
    dq = np.abs(job.result.x[:, names.index("q")] - job.trim.x[names.index("q")]).max()
    # one piece at the nominal 75 m/s = supercav simulate with the schedule (same steps): rounding only
    assert r["peak_dev_q_rad_s"] == pytest.approx(dq, rel=1e-12)


def test_schedule_cli_ramp(tmp_path, capsys):
    parser = argparse.ArgumentParser(prog="supercav")
    add_schedule_parser(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(["schedule", str(EXAMPLES / "dk2003_montecarlo.toml"), "--speed", "70:80:2",
                              "--sigma", "0.028:0.032:2", "--controller", "lqr", "--out", str(tmp_path),
                              "--ramp", "71:79:0.05", "--ramp-segments", "4"])
    assert args.func(args) == 0
    ramp = json.loads((tmp_path / "results.json").read_text())["ramp"]
    assert ramp["scheduled"]["segments"] == 4 and len(ramp["scheduled"]["pieces"]) == 4
    assert ramp["scheduled"]["stable"] and "stable" in ramp["fixed_gain_at_start"]
    assert "ramp 71 -> 79 m/s" in capsys.readouterr().out




# -- the configuration's design, the verdict with a tolerance, the outputs (issue 10, items 4 and 10) ------

def test_schedule_places_the_configured_poles():
    from supercav.jobs.schedule import run_schedule, schedule_design

    cfg = load_config(EXAMPLES / "paper.toml")  # [design] poles, controller left at its default
    d = schedule_design(cfg)
    assert d.method == "place" and "[design] poles" in d.note
    job = run_schedule(cfg, [120.0, 128.0], [0.02])
    want = np.sort_complex(np.asarray(cfg.design.poles))
    assert np.allclose(np.sort_complex(job.result.target_poles), want, rtol=1e-12)  # the requested poles, not LQR's
    assert np.nanmax(job.result.grid_pole_error) < 1e-9  # two poles, two inputs: exact to rounding
    assert schedule_design(cfg, "lqr").method == "lqr"  # the flag still chooses


def test_schedule_uses_the_configured_lqr_weights():
    import dataclasses

    from supercav.control.core import lqr
    from supercav.control.schedule import linear_grid
    from supercav.jobs.schedule import run_schedule

    cfg = load_config(EXAMPLES / "dk2003_montecarlo.toml")
    q = (4.0, 1.0, 0.5, 0.1)
    cfg = dataclasses.replace(cfg, design=dataclasses.replace(cfg.design, lqr_q=q, lqr_r=(2.0, 3.0)))
    job = run_schedule(cfg, [70.0, 80.0], [0.03])
    assert job.design.method == "lqr" and "lqr_q" in job.design.note
    A, B, _ = linear_grid(cfg.vehicle.without_cavity_memory(), cfg.op, np.array([70.0]), np.array([0.03]),
                          job.result.schedule.feedback_states)
    K = lqr(A[0], B[0], np.diag(q), np.diag([2.0, 3.0])).K
    assert np.allclose(job.result.schedule.gains[0, 0], K, rtol=1e-12, atol=0)  # the same Riccati solution


def test_fixed_gain_configuration_says_why_lqr():
    from supercav.jobs.schedule import schedule_design

    d = schedule_design(load_config(EXAMPLES / "dk2003.toml"))  # [design] gain: no method to repeat
    assert d.method == "lqr" and "fixed gain" in d.warning


def test_ramp_verdict_has_a_tolerance_and_names_the_pole():
    # the schedule of issue 10: LQR poles placed at every grid point (the old default); its frozen-time
    # pitch-attitude mode sits at about +2e-5 rad/s at 118 m/s (a 14-hour time constant)
    cfg = load_config(EXAMPLES / "paper.toml")
    nominal = nominal_controller(cfg, "lqr")
    sched = build_schedule(cfg.vehicle, cfg.op, nominal, [115.0, 124.0, 133.0], [0.02], "place").schedule
    r = ramp_check(cfg, sched, 118.0, 130.0, 0.02, segments=3)
    fz = r["frozen"]
    assert not fz["strictly_stable"]  # the textbook test calls it unstable ...
    re = fz["deciding"]["pole"][0]
    assert 1e-6 < re < 1e-4 and fz["deciding"]["state"] == "theta" and "speed 120 m/s" in fz["deciding"]["label"]  # the first piece's midpoint
    assert fz["stable"] and r["stable"] and r["verdict"].startswith("stable")  # ... it doubles in hours
    assert fz["deciding"]["growth_over_horizon"] < 1.0001
    assert fz["deciding"]["time_to_double_s"] > 3600
    # over a horizon of 14 hours the same pole decides the other way
    from supercav.control.analysis import frozen_time_stability
    from supercav.eom import PitchModel
    from supercav.linearization import linearize
    from supercav.trimming import trim
    import dataclasses

    lm = linearize(trim(PitchModel(cfg.vehicle, dataclasses.replace(cfg.op, speed=118.0))))
    K = sched.full_gain_at(118.0, 0.02, lm.state_names)[0]
    assert not frozen_time_stability(lm.A - lm.B @ K, 14 * 3600.0, lm.state_names).stable


def test_ramp_outside_the_force_model_is_not_stable():
    # the paper's [design] poles with a 0.5 m/s heave offset command the fins past 300 deg (the shipped example
    # starts from 0.02 m/s, which stays inside the force model)
    import dataclasses

    from supercav.jobs.schedule import run_schedule

    cfg = load_config(EXAMPLES / "paper.toml")
    cfg = dataclasses.replace(cfg, simulation=dataclasses.replace(cfg.simulation, initial=(("w", 0.5),)))
    job = run_schedule(cfg, [118.0, 130.0], [0.02], ramp=(119.0, 121.0, 0.01), segments=2)
    r = job.ramp.data
    assert not r["deflections_in_model"] and not r["stable"] and "outside the model" in r["verdict"]
    assert max(r["peak_deflection_rad"].values()) > np.pi / 4


def test_schedule_cli_writes_report_and_figures_and_warns_off_grid(tmp_path, capsys):
    parser = argparse.ArgumentParser(prog="supercav")
    add_schedule_parser(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(["schedule", str(EXAMPLES / "dk2003_montecarlo.toml"), "--speed", "70:80:2",
                              "--sigma", "0.028:0.032:2", "--out", str(tmp_path), "--ramp", "68:79:0.05",
                              "--ramp-segments", "4"])
    assert args.func(args) == 0
    cap = capsys.readouterr()
    assert "leaves the schedule's speed grid" in cap.err  # 68 m/s is below the grid's 70
    for name in ("schedule.toml", "results.json", "report.md", "schedule_gains.png", "schedule_ramp.png"):
        assert (tmp_path / name).exists(), name
    gains, ramp = (tmp_path / "schedule_gains.png").read_bytes(), (tmp_path / "schedule_ramp.png").read_bytes()
    assert gains[:8] == b"\x89PNG\r\n\x1a\n" and ramp[:8] == b"\x89PNG\r\n\x1a\n" and gains != ramp
    res = json.loads((tmp_path / "results.json").read_text())
    assert res["warnings"] and res["ramp"]["scheduled"]["within_grid"] is False
    report = (tmp_path / "report.md").read_text()
    assert "schedule_gains.png" in report and "schedule_ramp.png" in report and "leaves the schedule's" in report
    fz = res["ramp"]["scheduled"]["frozen"]
    assert f"{fz['tolerance_rad_s']:.3g}" in report  # the tolerance is the computed one
    assert "#" not in report.replace("# Gain schedule", "").replace("## ", "")
    left = [p.name for p in tmp_path.glob(".*") if p.name not in (MARKER, LOCK_NAME)]
    assert not left  # atomic writes leave no temporary files (the run record stays)


def test_simulate_flies_a_schedule_file_from_the_command_line(tmp_path, capsys):
    from supercav.io.cli import main

    parser = argparse.ArgumentParser(prog="supercav")
    add_schedule_parser(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(["schedule", str(EXAMPLES / "dk2003_montecarlo.toml"), "--speed", "70:80:2",
                              "--sigma", "0.028:0.032:2", "--out", str(tmp_path / "s")])
    assert args.func(args) == 0
    sched = tmp_path / "s" / "schedule.toml"
    assert main(["simulate", str(EXAMPLES / "dk2003_montecarlo.toml"), "--schedule", str(sched), "--t-end", "0.05",
                 "--out", str(tmp_path / "sim")]) == 0
    assert "controller schedule" in capsys.readouterr().out
    assert main(["simulate", str(EXAMPLES / "dk2003_montecarlo.toml"), "--controller", "schedule",
                 "--out", str(tmp_path / "sim2")]) == 2  # no schedule file: one line, exit 2
    assert "--schedule FILE" in capsys.readouterr().err


def test_schedule_figures_have_one_legend_below_the_panels(monkeypatch):
    # the legends were drawn inside a panel: over the data (schedule_gains) and naming the held gain's dashed
    # line in the speed panel, where only the scheduling speed is drawn (schedule_ramp)
    from supercav.io import report_schedule
    from supercav.jobs.schedule import run_schedule

    kept = []
    monkeypatch.setattr(report_schedule, "save_figure", lambda fig, path: kept.append(fig) or Path(path))
    cfg = load_config(EXAMPLES / "dk2003.toml")
    job = run_schedule(cfg, [70.0, 80.0], [0.03], ramp=(72.0, 78.0, 0.05), segments=3)
    report_schedule.plot_schedule_gains(job, "g.png")
    report_schedule.plot_ramp(job, "r.png")
    gains, ramp = kept
    for fig in (gains, ramp):
        assert all(ax.get_legend() is None for ax in fig.axes) and len(fig.legends) == 1
    assert [t.get_text() for t in gains.legends[0].get_texts()] == [
        "sigma 0.03", "along the ramp (sigma 0.03)"]
    assert [t.get_text() for t in ramp.legends[0].get_texts()] == [
        "scheduled gain", "gain held at 72 m/s", "delta_c", "delta_f"]
    speed = ramp.axes[0]
    assert speed.get_ylabel() == "scheduling speed [m/s]" and len(speed.get_lines()) == 1

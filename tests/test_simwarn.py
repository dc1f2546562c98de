"""Right answers or a clear warning (issue 10, items 1-3, 5, 13): the integration step does not decide the
outcome, a run that leaves its model says so, and every sentence and figure of a report comes from the run."""

import dataclasses
import json
import math
import warnings
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

import supercav.io.plotting as plotting
from supercav.control.design import DesignSpec
from supercav.eom import PitchModel
from supercav.io.cli import main
from supercav.io.config import load_config
from supercav.io.report import _hardware_block, reproduce_markdown
from supercav.io.report_hardware import hardware_markdown
from supercav.io.report_simulate import simulation_results
from supercav.runs import check as runcheck
from supercav.jobs.hardware import hardware_study
from reference import cao2011
from supercav.jobs.reproduce import run_reproduction
from supercav.jobs.simulate import SimulationWarning, run_simulation
from supercav.simulate.closedloop import RK4_STABILITY, Actuator
from supercav.trimming import MAX_TRIM_DEFLECTION
from supercav.vehicle import preset

#: End-to-end through the command line, subprocesses or the shipped examples: the fast set is -m 'not slow'.
pytestmark = pytest.mark.slow

PAPER_K = np.array(cao2011.values(cao2011.K37))  # [Cao2011, eq. 37]

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = {"paper": ROOT / "examples" / "paper.toml", "dk2003": ROOT / "examples" / "dk2003.toml"}
#: Short runs that still hold each example's outcome: the open-loop paper vehicle leaves its bound at about
#: 0.05 s, the open-loop dk2003 one at about 0.29 s; the closed loops settle their fast transient well before.
SHORT_T_END = {"paper": 0.06, "dk2003": 0.4}


#: The heave gust of these checks on the paper vehicle [m/s]: 0.5 m/s, with which the paper's gains command the
#: fins far past the 45 deg of the force model (the shipped example starts from 0.02 m/s, inside it).
PAPER_GUST = (("w", 0.5),)


def _paper_gust_file(tmp_path) -> Path:
    """examples/paper.toml with the 0.5 m/s gust of :data:`PAPER_GUST`."""
    (tmp_path / "cfg").mkdir(exist_ok=True)
    p = tmp_path / "cfg" / "paper.toml"
    p.write_text(EXAMPLES["paper"].read_text().replace("initial_w = 0.02", "initial_w = 0.5"))
    return p


def _job(example, controller, *, t_end=None, actuators="config", check_step=False, **settings):
    if example == "paper":
        settings.setdefault("initial", PAPER_GUST)
    cfg = load_config(EXAMPLES[example])
    design = cfg.design
    if controller == "gain" and design.gain is None:  # the paper's own gain (37) on (w, q)
        design = DesignSpec(controller="gain", gain=PAPER_K, feedback_states=("w", "q"))
    else:
        design = dataclasses.replace(design, controller=controller)
    sim = dataclasses.replace(cfg.simulation, t_end=t_end or SHORT_T_END[example], **settings)
    acts = cfg.actuators if actuators == "config" else actuators
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SimulationWarning)
        return run_simulation(cfg.vehicle, cfg.op, design, sim, acts, check_step=check_step)


# -- item 1: the step does not decide the outcome -------------------------------------------------------

@pytest.mark.parametrize("example", ["paper", "dk2003"])
@pytest.mark.parametrize("controller", ["place", "lqr", "gain", "none"])
def test_outcome_does_not_change_at_half_the_step(example, controller):
    job = _job(example, controller, check_step=True)
    c = job.step_check
    if job.check.left_model_t is None:
        assert c.same_outcome, c.message
    else:  # a run that leaves its model may depend on the step, but never silently
        assert job.warnings and (c.same_outcome or any("outcome changes" in w for w in job.warnings))
        return
    assert c.dt_half == pytest.approx(job.step.dt / 2)
    # the outcome compared: completed or diverged, the divergence time, every peak value
    assert (c.t_stop[0] is None) == (c.t_stop[1] is None) == (not job.result.stopped)
    if job.result.stopped:  # timed where the bound was passed, to well within one step
        assert abs(c.t_stop[0] - c.t_stop[1]) < 0.1 * job.step.dt * 6
    assert {"w", "q", "delta_c [deg]", "delta_f [deg]"} <= set(c.peaks)
    for name in ("w", "delta_c [deg]", "delta_f [deg]"):  # peaks well above the nil floor of compare_runs
        p, q = c.peaks[name]
        assert abs(p - q) <= 0.01 * max(abs(p), abs(q)), name
    # the default step keeps the fastest pole inside the stability interval of RK4
    assert job.step.lam_dt < RK4_STABILITY


def test_the_paper_gain_inside_its_model_does_not_depend_on_the_step():
    # (37) on a 0.5 m/s gust commands about 330 deg (outside the force model from t = 0, at either step; the
    # chaotic rest of the run is no result); on the 0.01 m/s of docs/hardware.md it stays inside the +-45 deg
    # and the whole run does not depend on the step
    big = _job("paper", "gain", check_step=True)
    assert big.check.deflection_beyond_t["delta_f"] == 0.0
    # it leaves its model at t = 0 at both steps: that is its outcome; what follows is compared nowhere
    assert big.step_check.same_outcome and big.step_check.t_stop == (0.0, 0.0)
    assert "both runs left their model" in big.step_check.message
    assert any("outside the range of the surface force model" in w for w in big.warnings)
    small = _job("paper", "gain", check_step=True, initial=(("w", 0.01),))
    assert small.check.left_model_t is None and not small.warnings
    assert small.step_check.same_outcome, small.step_check.message


def test_the_open_loop_examples_diverge_as_vehicles():
    # without control both vehicles are unstable (eigenvalues +82 and +15.5 rad/s): a property of the vehicle
    for example in ("paper", "dk2003"):
        job = _job(example, "none", check_step=True)
        assert job.result.stopped and job.step_check.same_outcome


def test_a_step_beyond_rk4_is_written_into_the_report(tmp_path):
    cfg = load_config(EXAMPLES["dk2003"])
    with pytest.warns(SimulationWarning) as record:
        job = run_simulation(cfg.vehicle, cfg.op, DesignSpec(controller="lqr"),
                             dataclasses.replace(cfg.simulation, t_end=0.05, dt=0.01))
    assert "stability interval of RK4" in str(record[0].message)
    res = simulation_results(job)
    assert res["simulation"]["dt_reason"] == "given in the configuration"
    assert any("stability interval of RK4" in w for w in res["warnings"])


def test_paper_example_runs_in_a_short_window():
    cfg = load_config(EXAMPLES["paper"])
    # the transient (1 ms w-q loop, 33 ms speed mode) fits; 10 s took about a minute at these poles
    assert cfg.simulation.t_end <= 0.5
    text = EXAMPLES["paper"].read_text()
    assert "t_end" in text and "ideal" in text.lower()


def test_simulate_report_states_the_step_and_why(tmp_path, capsys):
    assert main(["simulate", str(_paper_gust_file(tmp_path)), "--controller", "none", "--check-step",
                 "--t-end", "0.06", "--out", str(tmp_path)]) == 0
    d = json.loads((tmp_path / "results.json").read_text())
    sim = d["simulation"]
    assert sim["dt_s"] > 0 and sim["dt_reason"] in ("t_end / 100", "|lambda| dt = 0.25 on the fastest closed-loop "
                                                   "pole (373.5 rad/s)")
    assert d["step_check"]["same_outcome"] and len(d["step_check"]["t_divergence_s"]) == 2
    report = (tmp_path / "report.md").read_text()
    assert f"step {sim['dt_s']:.4g} s ({sim['dt_reason']}" in report
    # a diverged run is described by when and which bound it passed
    div = sim["divergence"]
    assert div["state"] == "w" and div["bound"] == pytest.approx(0.2 * 124.0)
    assert f"diverged at t = {div['t_s']:.5g} s (|w| passed the bound 24.8 m/s" in report
    assert "Step check (rerun at dt/2" in report


# -- item 2: deflections beyond the force model ---------------------------------------------------------

def test_one_deflection_bound_for_trim_and_runs():
    assert runcheck.MAX_DEFLECTION is MAX_TRIM_DEFLECTION and math.degrees(MAX_TRIM_DEFLECTION) == 45.0


def test_paper_place_deflection_beyond_the_force_model_warns(tmp_path, capsys):
    cfg = load_config(_paper_gust_file(tmp_path))
    assert cfg.actuators is None  # the paper example's actuators are ideal, and say so
    with pytest.warns(SimulationWarning, match="delta_f reached .* deg .*outside the range of the surface force"):
        job = run_simulation(cfg.vehicle, cfg.op, dataclasses.replace(cfg.design, controller="place"),
                             dataclasses.replace(cfg.simulation, t_end=0.01))
    pk = job.check.peak_deflection_deg
    assert pk["delta_f"] > 200.0  # the gain of these poles on a 0.5 m/s gust: about 275 deg
    assert pk["delta_f"] == pytest.approx(np.degrees(np.max(np.abs(job.result.u[:, 1]))), rel=1e-12)
    assert job.check.deflection_beyond_t["delta_f"] == pytest.approx(0.0, abs=1e-12)
    assert main(["simulate", str(_paper_gust_file(tmp_path)), "--controller", "place", "--t-end", "0.01",
                 "--out", str(tmp_path / "o")]) == 0
    out, err = capsys.readouterr()
    assert "peak deflection: delta_c" in out and "actuators ideal" in out
    assert "supercav: warning: delta_f reached" in err
    d = json.loads((tmp_path / "o" / "results.json").read_text())
    assert d["actuators"]["ideal"] is True and d["run_check"]["deflection_range_deg"] == 45.0
    report = (tmp_path / "o" / "report.md").read_text()
    assert "Actuators: ideal" in report and "Peak deflections: delta_c" in report and "### Warnings" in report


def test_limited_actuators_keep_the_deflection_in_range():
    act = Actuator(math.radians(20.0), math.radians(400.0), 0.005)
    job = _job("paper", "place", t_end=0.01, actuators=(act, act))
    assert max(job.check.peak_deflection_deg.values()) <= 20.0 + 1e-9
    assert not any("deflection" in w or "reached" in w for w in job.warnings)


# -- item 3: the hull and the cavity wall ----------------------------------------------------------------

def test_the_hull_through_the_wall_is_flagged_without_planing():
    job = _job("paper", "none")
    c = job.check
    assert not c.planing and c.wall_crossing_t is not None
    assert c.wall_crossing_t < float(job.result.t_stop)  # it leaves the cavity before it diverges
    assert any("crosses the cavity wall" in w for w in job.warnings)
    # the measure is the switching function h' of PitchModel: the same vehicle with a planing model
    v = job.trim.model.vehicle
    wet = PitchModel(dataclasses.replace(v, components=dataclasses.replace(v.components, planing="benchmark")),
                     job.trim.model.op)
    h = job.trim.model.immersion(job.result.outputs["transom_offset_m"])
    hs = wet.switching(job.result.x)
    assert np.allclose(h, hs, rtol=0, atol=1e-12)
    # the time and the peak from h' of the recorded states: its first zero, linear between the two records
    t, k = job.result.t, int(np.argmax(hs > 0))
    t_cross = t[k - 1] - hs[k - 1] * (t[k] - t[k - 1]) / (hs[k] - hs[k - 1])
    assert k > 0 and c.wall_crossing_t == pytest.approx(t_cross, rel=0, abs=1e-12)  # h' to 1e-12, |dh'/dt| >> 1
    assert c.peak_immersion == pytest.approx(hs.max(), rel=0, abs=1e-12)


def test_planing_beyond_its_formula_is_flagged():
    job = _job("dk2003", "none")
    c = job.check
    assert c.planing and c.wall_crossing_t is None
    assert c.planing_beyond_t is not None and c.planing_beyond_t < float(job.result.t_stop)
    assert c.peak_immersion > runcheck.PLANING_MAX_IMMERSION and c.peak_planing_force_N > 1000.0
    # recomputed from the recorded states: h' = |d|/R - R', d = L_t w_c / V (no cavity memory, small angle),
    # the first crossing of h' = 1 linear between records, and the planing force of [DK2003] by hand,
    # F = -rho pi R^2 V^2 [1 - (R'/(h'+R'))^2] (1+h')/(1+2h') d/L_t where h' > 0
    m, r = job.trim.model, job.result
    R, L, V = m.vehicle.body.radius, m.vehicle.transom_distance, float(m.op.speed)
    Rp = (m.cavity_radius_transom - R) / R
    x = dict(zip(r.state_names, r.x.T))
    d = L * (x["w"] + x["q"] * (m.x_ref - m.x_c)) / V
    h = np.abs(d) / R - Rp
    t, k = r.t, int(np.argmax(h > 1.0))
    # h' and the times from the same records: rounding only
    t_cross = t[k - 1] + (1.0 - h[k - 1]) * (t[k] - t[k - 1]) / (h[k] - h[k - 1])
    assert k > 0 and c.planing_beyond_t == pytest.approx(t_cross, rel=1e-12)
    assert c.peak_immersion == pytest.approx(h.max(), rel=1e-12)
    f = np.where(h > 0, -m.vehicle.water.density * math.pi * R**2 * V**2 * (1 - (Rp / (h + Rp)) ** 2)
                 * (1 + h) / (1 + 2 * h) * d / L, 0.0)
    assert c.peak_planing_force_N == pytest.approx(np.abs(f).max(), rel=1e-12)  # the same arithmetic reordered
    assert any("planing force leaves the range of its formula" in w for w in job.warnings)


def test_the_tail_slap_limit_cycle_stays_inside_the_planing_formula():
    job = _job("dk2003", "gain", t_end=4.0)
    m = job.trim.model
    h = m.switching(job.result.x)  # h' of the recorded states (no cavity memory in examples/dk2003.toml)
    assert job.check.planing_beyond_t is None and job.check.peak_immersion < runcheck.PLANING_MAX_IMMERSION
    assert job.check.peak_immersion == pytest.approx(h.max(), rel=1e-12) and h.max() > 0  # rounding; it slaps
    assert not job.warnings


# -- item 5: reproduce sentences computed ----------------------------------------------------------------

@pytest.fixture(scope="module")
def rep():
    return run_reproduction()


def test_reproduce_prints_the_preset_geometry(rep):
    cfg = rep.preset.config
    v = cfg.vehicle
    other = dataclasses.replace(v, body=dataclasses.replace(v.body, radius=0.0612))
    text = reproduce_markdown(dataclasses.replace(rep, preset=dataclasses.replace(
        rep.preset, config=dataclasses.replace(cfg, vehicle=other))))
    assert "R = 0.0612 m" in text and "R = 0.05808 m" not in text


def test_reproduce_fig1_window_is_computed(rep):
    text = reproduce_markdown(rep)
    assert "both inside the 0-1.2 s window of the paper's Fig. 1" in text
    # the end values against the closed form x(t) = A^-1 (e^{At} - I) B u of (33)-(34) from rest
    import scipy.linalg

    from supercav.jobs.printed import PAPER_A, PAPER_B

    A, B = PAPER_A.values, PAPER_B.values
    x = np.linalg.solve(A, (scipy.linalg.expm(A * 1.2) - np.eye(2)) @ B @ np.radians([1.0, 1.0]))
    assert f"|w| = {abs(x[0]):.2g}, |q| = {abs(x[1]):.2g} at t = 1.2 s" in text
    assert abs(x[0]) > 1e40  # far beyond the 1e30 the paper's figure reaches
    late = dataclasses.replace(rep.paper_open_loop, t_reach={"w": 1.5, "q": None})
    text = reproduce_markdown(dataclasses.replace(rep, paper_open_loop=late))
    assert "inside the 0-1.2 s window" not in text.replace("not inside the 0-1.2 s", "")
    assert "|q| does not reach 1e30" in text


def test_reproduce_delta_c_sentence_is_computed(rep):
    assert "respond more strongly to delta_c than to delta_f, as the paper notes" in reproduce_markdown(rep)
    swapped = dataclasses.replace(rep.paper_steps, dc_gain=rep.paper_steps.dc_gain[:, ::-1])
    text = reproduce_markdown(dataclasses.replace(rep, paper_steps=swapped))
    assert "as the paper notes" not in text and "unlike the paper's remark" in text


def test_hardware_section_times_diverged_runs_and_states_its_steps():
    h = hardware_study(PitchModel(*preset("paper")), PAPER_K)
    out = h.outcomes()
    diverged = [o for o in out.values() if o["verdict"] == "diverged"]
    assert diverged
    for o in diverged:  # no peak that is only the stop limit
        assert o["peak_dw_m_s"] is None and o["divergence"]["state"] == "w"
        assert o["divergence"]["t_s"] <= o["t_end_s"]
    for o in out.values():
        assert o["dt_s"] > 0 and o["dt_reason"] and o["step_check"] is not None
        assert set(o["peak_deflection_deg"]) == {"delta_c", "delta_f"}
    # the ideal sampled loop commands thousands of degrees: it leaves its model, and says when
    ideal_sampled = out["ideal, sampled at 1000 Hz"]
    assert ideal_sampled["left_model_t_s"] is not None and max(ideal_sampled["peak_deflection_deg"].values()) > 45
    text = "\n".join(hardware_markdown(_hardware_block(SimpleNamespace(hardware=h)), 124.0))
    assert "passed the bound 24.8 m/s" in text and "24.8 | 24.8" not in text
    # each case's grid: the ideal continuous one grows (nothing re-excites its fast mode), the others are equal
    assert ("Steps (the one step rule of every closed-loop run, supercav.runs.choose_step, as `simulate`): ideal, "
            "continuous: ") in text
    assert out["ideal, continuous"]["grid"].split(" steps from ")[1].startswith(f"{out['ideal, continuous']['dt_s']:.3g} s growing")
    for label in ("actuators, continuous", "ideal, sampled at 1000 Hz", "actuators, sampled at 1000 Hz"):
        assert " equal steps of " in out[label]["grid"] and f"{label}: {out[label]['grid']}" in text
    assert "equal because of an actuator lag or rate limit" in out["actuators, continuous"]["grid"]
    assert out["ideal, sampled at 1000 Hz"]["grid"].endswith("equal because of sample-and-hold")


# -- item 13: figures ------------------------------------------------------------------------------------

@pytest.fixture()
def figures(monkeypatch):
    kept = []

    def keep(fig, path):
        kept.append(fig)
        return Path(path)

    monkeypatch.setattr(plotting, "save_figure", keep)
    return kept


def test_fig2_has_a_legend(rep, figures):
    plotting.plot_closed_loop(rep.paper_steps, "f.png")
    labels = [t.get_text() for lg in figures[0].legends for t in lg.get_texts()]
    assert {"response", "DC gain", "2 % settling time"} <= set(labels)


def test_open_loop_threshold_drawn_only_where_reached(figures):
    from supercav.jobs.analyze import run_analysis

    an = run_analysis(load_config(EXAMPLES["dk2003"]))
    assert all(t is None for t in an.open_loop.t_reach.values())  # reaches about 1e8, not 1e30
    plotting.plot_open_loop(an.open_loop, "f.png")
    for ax in figures[0].axes:
        assert not any(np.allclose(line.get_ydata(), an.open_loop.crossing_level) for line in ax.lines[1:])
        assert any("does not reach" in t.get_text() for t in ax.texts)
        assert ax.get_ylim()[1] < 1e12


def test_side_view_of_a_diverged_run(figures):
    job = _job("paper", "none")
    r = job.result
    plotting.plot_side_view(job.trim.model, r, [float(r.t[-1]), 0.0, 0.02], "f.png")
    fig = figures[0]
    assert "diverged at t =" in fig._suptitle.get_text() and "cavity wall" in fig._suptitle.get_text()
    shown = []
    for ax in fig.axes:
        assert ax.get_ylabel() == "z [m]"
        lo, hi = ax.get_ylim()
        assert lo > hi  # z down
        for patch in ax.patches:  # the whole hull and its fins inside the panel
            ys = patch.get_path().vertices[:, 1]
            assert ys.max() <= lo + 1e-12 and ys.min() >= hi - 1e-12
        label = next(t.get_text() for t in ax.texts if t.get_text().startswith("t = "))
        shown.append(float(label.split("t = ")[1].split(" s")[0]))
    assert shown == sorted(shown)  # panels in time order


def test_time_histories_show_the_force_model_range_when_left(figures):
    job = _job("paper", "place", t_end=0.01)
    plotting.plot_time_histories(job.result, "f.png")
    fig = figures[0]
    assert "beyond the +-45 deg of the force model" in fig._suptitle.get_text()
    panel = next(ax for ax in fig.axes if ax.get_ylabel() == "deflection [deg]")
    assert any(np.allclose(line.get_ydata(), 45.0) for line in panel.lines)


def test_time_histories_without_planing_have_no_planing_panel_and_a_time_axis_per_column(figures):
    job = _job("paper", "place", t_end=0.01)
    for planing, n_panels in ((False, 6), (True, 7)):  # u, w, q, theta, z, deflections (+ planing)
        plotting.plot_time_histories(job.result, "f.png", planing=planing)
        fig = figures[-1]
        shown = [ax for ax in fig.axes if ax.get_visible()]
        assert len(shown) == n_panels
        assert ("planing force [N]" in [ax.get_ylabel() for ax in shown]) is planing
        # every column ends in a panel with the time axis, its tick labels drawn
        for col in (0, 1):
            low = [ax for ax in shown if ax.get_subplotspec().colspan.start == col][-1]
            assert low.get_xlabel() == "t [s]"
            assert all(t.get_visible() for t in low.get_xticklabels()) and low.get_xticklabels()


def test_one_divergence_time_in_the_run_line_the_report_and_both_figures(tmp_path, capsys, figures):
    # the open-loop paper vehicle: |w| passes its bound 0.2 u0 between two steps; the run line and the time
    # histories gave the stop time (the next step), the side view and the report the crossing
    from supercav.runs.check import divergence

    job = _job("paper", "none")
    t_div, state, bound = divergence(job.result, job.trim.model.bounds())
    assert state == "w" and bound == pytest.approx(0.2 * 124.0) and t_div < float(job.result.t_stop)
    plotting.plot_time_histories(job.result, "f.png", bounds=job.trim.model.bounds())
    plotting.plot_side_view(job.trim.model, job.result, [0.0, float(job.result.t[-1])], "s.png")
    for fig in figures:
        assert f"diverged at t = {t_div:.4g} s" in fig._suptitle.get_text()
    assert main(["simulate", str(_paper_gust_file(tmp_path)), "--controller", "none", "--t-end", "0.2",
                 "--out", str(tmp_path / "o")]) == 0
    line = next(ln for ln in capsys.readouterr().out.splitlines() if ln.startswith("run: "))
    d = json.loads((tmp_path / "o" / "results.json").read_text())["simulation"]["divergence"]
    assert line.startswith(f"run: diverged at t = {d['t_s']:.5g} s (|w| passed its bound 24.8); stopped at t = ")
    assert f"diverged at t = {d['t_s']:.5g} s (|w| passed the bound 24.8" in (tmp_path / "o" / "report.md").read_text()


def test_the_step_check_compares_runs_inside_their_model_only():
    # the hardware case "ideal, sampled at 1000 Hz" leaves its model at 1.98 ms (delta_f beyond 45 deg) at
    # dt and at dt/2; its chaotic tail differs by tens of percent between the steps and is not compared
    study = hardware_study(PitchModel(*preset("paper")), PAPER_K)
    case = next(c for c in study.cases if c.label.startswith("ideal, sampled"))
    la, lb = case.step_check.t_stop
    assert la == pytest.approx(1.98e-3, rel=0.01) and abs(la - lb) <= 2 * case.dt
    assert case.step_check.same_outcome and "inside the model" in case.step_check.message


def test_reproduce_states_where_the_printed_a_and_b_put_the_cavitator(rep):
    # the model's B21 / B11 is the lever -m x_c / I_y of the cavitator force (the fin force has no delta_c
    # term): with x_c > 0 (ahead of the CG) B11 and B21 have opposite signs, the printed (34) has them alike
    text = reproduce_markdown(rep)
    best = rep.identification.best
    lever = -best.params["mass_kg"] * best.vehicle.x_cavitator / best.params["pitch_inertia_kg_m2"]
    assert best.vehicle.x_cavitator > 0 and best.B[0, 0] * best.B[1, 0] < 0
    assert best.B[1, 0] / best.B[0, 0] == pytest.approx(lever, rel=1e-3)
    assert (f"the printed A places the cavitator ahead of the centre of gravity (the station fitted to the printed "
            f"entries is x_c = {best.vehicle.x_cavitator:.4g} m ahead)") in text
    assert f"(the model's B21 / B11 = {best.B[1, 0] / best.B[0, 0]:.4g}, -m x_c / I_y = {lever:.4g})" in text
    assert "The printed A and B disagree" in text


def test_reproduce_states_the_mean_density_with_both_radii(rep):
    # m / (rho (7/9) pi R^2 L): 5.9411 kg over the paper's R = 0.05808 m and the benchmark's 0.0508 m, L = 1.8 m
    ident = rep.identification
    m = ident.best.params["mass_kg"]
    for radius, expected in ((0.05808, 0.4004), (0.0508, 0.5234)):
        ratio = m / (1000.0 * 7.0 / 9.0 * math.pi * radius**2 * 1.8)
        assert ratio == pytest.approx(expected, abs=1e-4) and ident.mean_density_ratio_for(radius) == pytest.approx(
            ratio, rel=1e-12)
    text = reproduce_markdown(rep)
    assert ("a mean density of 0.40 of water's with the paper's body radius 0.05808 m (0.52 with the benchmark's "
            "0.0508 m): lighter than water either way") in text

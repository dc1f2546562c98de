"""Details of the numerics and their plumbing that no other fast test pins down, each against an
independent reference (a closed form, scipy, a hand computation or the documented rule):

- the exact linear responses (:mod:`supercav.simulate.linear`): the initial-state term against the
  closed form of a diagonal system, and the argument checks naming the offending argument;
- :meth:`TimeResponse.to_dataframe` refusing N runs and taking one (pandas replaced by a stand-in);
- the closed loop: a run stopped by divergence while a rate-limited actuator ramps holds the ramp; two
  position-limit kinks in one step are located in time order (RK4 exact on each piece); the event
  location's stopping rule (by hand); a run that turns non-finite after a located event; the messages of
  ``linear_state_feedback`` and ``check_initial``;
- limit cycles: chatter at the zero crossings is not a cycle (hysteresis); the planing fraction with a
  slap between two samples right after the first mark; the root refinement's 4-ulp stopping rule;
- the Monte Carlo runner: its wall time, the warning and reason of a chunk file without a stamp, the
  message without dask.distributed, the worker environment it restores, the workers' range and the
  machine's memory (the cgroup's when less); the evaluation of a sample without trim beside a valid one;
  the checks of the nonlinear spec and of the analysis states;
- the summary: the Wilson interval of no trials and the metric text of the influence ranking (its
  Fisher-z interval recomputed from scipy's Spearman rho);
- distributions: a grid's quantile at q = 0.5 (its documented rule) and its ppf refused;
- the configuration reader and writer: a zero-spread truncnormal bounded on one side reads back to the
  same spec; uniform in scipy form, lognormal of zero spread, planform area with chord or span, the
  correlation's symmetry tolerance, the settings' type messages, the [design] weights' range, the
  schedule and fin reading messages.
"""

from __future__ import annotations

import math
import os
import sys
import time
import tomllib
import types
from pathlib import Path

import numpy as np
import pytest

from helpers import Ramp
from supercav.simulate.closedloop import Actuator, SimulationSpec, constant_policy, simulate_closed_loop
from supercav.simulate.linear import first_crossing, step_response
from supercav.simulate.response import TimeResponse

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"


# -- exact linear responses -----------------------------------------------------------------------

def test_step_response_from_an_initial_state_is_the_closed_form():
    a = np.array([-1.0, -2.0])
    b = np.array([1.0, 3.0])
    x0 = np.array([1.0, 2.0])
    t = np.array([0.0, 0.25, 0.5, 1.0, 2.0])
    r = step_response(np.diag(a), b[:, None], [1.0], t, x0=x0)
    # x_i(t) = e^{a_i t} x0_i + (e^{a_i t} - 1) / a_i * b_i (diagonal A: decoupled scalar ODEs)
    exact = np.exp(np.outer(t, a)) * x0 + np.expm1(np.outer(t, a)) / a * b
    # a few ulps of rounding in the eigen-decomposition route
    assert np.allclose(r.x, exact, rtol=1e-13, atol=1e-15)


def test_linear_argument_checks_name_the_argument():
    with pytest.raises(ValueError, match=r"^A contains NaN or inf"):
        step_response([[math.nan]], [[1.0]], [1.0], [0.0, 1.0])
    # a scalar time is not a grid (otherwise an IndexError deep inside)
    with pytest.raises(ValueError, match=r"^t must be 1-dimensional, got shape \(\)"):
        step_response([[-1.0]], [[1.0]], [1.0], 1.0)
    with pytest.raises(ValueError, match=r"^t must be 1-dimensional, got shape \(1, 2\)"):
        step_response([[-1.0]], [[1.0]], [1.0], [[0.0, 1.0]])
    # a 1-D B is refused, not taken as B @ u = a scalar forcing
    with pytest.raises(ValueError, match=r"^B must be 2-dimensional, got shape \(1,\)"):
        first_crossing([[-1.0]], [1.0], [1.0], 0, 0.5, 10.0)
    # the 2-D B of the same system crosses 0.5 at t = ln 2 (x = 1 - e^{-t})
    t = first_crossing([[-1.0]], [[1.0]], [1.0], 0, 0.5, 10.0)
    assert t == pytest.approx(math.log(2.0), rel=1e-12)  # Brent to 1e-14 relative, on the exact response


# -- TimeResponse.to_dataframe ---------------------------------------------------------------------

class _FakeFrame:
    def __init__(self, data, index=None):
        self.data, self.index = data, index


def _fake_pandas():
    pd = types.ModuleType("pandas")
    pd.DataFrame = _FakeFrame
    pd.Index = lambda values, name=None: (np.asarray(values), name)
    return pd


def test_to_dataframe_takes_one_run_and_refuses_n(monkeypatch):
    monkeypatch.setitem(sys.modules, "pandas", _fake_pandas())  # the test does not need pandas installed
    t = np.array([0.0, 0.5, 1.0])
    one = TimeResponse(t=t, x=np.column_stack([t, 2 * t]), state_names=("w", "q"))
    df = one.to_dataframe()
    assert list(df.data) == ["w", "q"]
    assert np.array_equal(df.data["q"], 2 * t)
    assert np.array_equal(df.index[0], t) and df.index[1] == "t_s"
    many = TimeResponse(t=t, x=np.zeros((2, 3, 2)), state_names=("w", "q"))
    with pytest.raises(ValueError, match=r"to_dataframe needs a single run: use run\(i\)"):
        many.to_dataframe()


# -- closed loop: a run stopped while its rate-limited actuator ramps -----------------------------

class _Linear1:
    """x' = 5 x + u (unstable)."""

    state_names, input_names = ("w",), ("d",)

    def rhs(self, t, x, u):
        return 5.0 * x + u


def test_divergence_stop_holds_the_ramp_of_a_rate_limited_actuator():
    rate = 0.1
    spec = SimulationSpec(t_end=5.0, dt=1e-3, divergence_limit=1e3, actuators=(Actuator(rate_limit=rate),))
    r = simulate_closed_loop(_Linear1(), [1.0], constant_policy([1.0]), spec)
    assert r.stopped and "divergence limit" in r.message
    # x' = 5 x + rate t from x = 1: x = (1 + rate/25) e^{5t} - rate t / 5 - rate / 25 reaches 1e3 at
    # about ln(1e3) / 5 = 1.38 s; the deflection there is the ramp rate * t, far below the command 1
    assert 1.3 < r.t_stop < 1.45   # the closed form above, to the step
    assert r.u[-1, 0] == pytest.approx(rate * r.t_stop, rel=1e-9)  # the ramp is integrated exactly
    assert r.u_command[-1, 0] == 1.0


# -- the Monte Carlo runner -------------------------------------------------------------------------

@pytest.fixture(scope="module")
def mc_problem():
    from supercav.io.loading import load_problem

    return load_problem(EXAMPLES / "dk2003_montecarlo.toml")[1]


def test_elapsed_is_the_wall_time_of_the_call(mc_problem):
    from supercav.montecarlo.runner import run_montecarlo

    t0 = time.perf_counter()
    res = run_montecarlo(mc_problem, 4, 1, chunk_size=2)
    wall = time.perf_counter() - t0
    assert 0.0 < res.elapsed_s <= wall


def test_a_chunk_file_without_stamp_is_recomputed_with_its_reason(mc_problem, tmp_path):
    from supercav.montecarlo.chunks import ChunkRecomputed
    from supercav.montecarlo.runner import run_montecarlo

    ref = run_montecarlo(mc_problem, 4, 1, chunk_size=2)
    run_montecarlo(mc_problem, 4, 1, out=tmp_path, chunk_size=2)
    name = "chunk-0000000000002-0000000000004.npz"
    path = tmp_path / "chunks" / name
    np.savez(path, index=np.arange(2, 4))  # a chunk of another format: no stamp
    with pytest.warns(ChunkRecomputed, match=r"not reused: no stamp \(another format\); recomputed"):
        res = run_montecarlo(mc_problem, 4, 1, out=tmp_path, chunk_size=2, resume=True)
    assert res.recomputed == (f"{name}: no stamp (another format)",)
    assert (res.reused, res.computed) == (1, 1)
    assert np.array_equal(np.asarray(res.columns["index"]), np.asarray(ref.columns["index"]))


def test_workers_without_dask_distributed_name_the_extra(mc_problem, monkeypatch):
    from supercav.montecarlo.runner import run_montecarlo

    monkeypatch.setitem(sys.modules, "distributed", None)  # an import of it fails, installed or not
    with pytest.raises(ValueError, match=r"need dask\.distributed: pip install 'supercav\[distributed\]'$"):
        run_montecarlo(mc_problem, 4, 1, workers=2)


def test_local_cluster_restores_the_worker_log_environment(monkeypatch):
    from supercav.montecarlo import runner

    seen = {}

    class LocalCluster:
        def __init__(self, **kw):
            seen.update(kw, env=os.environ.get(runner._WORKER_LOG))

    class Client:
        def __init__(self, cluster):
            self.cluster = cluster

    fake = types.ModuleType("distributed")
    fake.LocalCluster, fake.Client = LocalCluster, Client
    monkeypatch.setitem(sys.modules, "distributed", fake)
    monkeypatch.setenv(runner._WORKER_LOG, "info")
    client, cluster = runner._client(3, None)
    assert client.cluster is cluster
    assert seen["env"] == "error" and seen["n_workers"] == 3 and seen["threads_per_worker"] == 1
    assert os.environ[runner._WORKER_LOG] == "info"   # the user's setting, as it was
    monkeypatch.delenv(runner._WORKER_LOG)
    runner._client(2, None)
    assert runner._WORKER_LOG not in os.environ


# -- the summary ------------------------------------------------------------------------------------

def test_wilson_interval_of_no_trials_is_everything():
    from supercav.montecarlo.summary import wilson_interval

    assert wilson_interval(0, 0) == (0.0, 1.0)   # no trials: no information about the proportion
    # one success in one trial: centre (1 + z^2/2) / (1 + z^2), half z sqrt(z^2/4) / (1 + z^2), so
    # lo = 1 / (1 + z^2) (by hand)
    z = 1.959963984540054
    lo, hi = wilson_interval(1, 1)
    assert hi == 1.0
    assert lo == pytest.approx(1.0 / (1 + z * z), rel=1e-12)  # rounding only


def test_influence_metric_text_and_its_fisher_interval():
    from scipy.stats import spearmanr

    from supercav.montecarlo.summary import influence_all

    rng = np.random.default_rng(3)
    n = 40
    p = rng.normal(size=n)
    cols = {"valid": np.ones(n, dtype=bool), "abscissa": p + 0.5 * rng.normal(size=n), "par": p}
    out = influence_all(cols, ["par"])
    entry = out["abscissa"]
    assert entry["metric"] == "Spearman rank correlation, 95 % interval by Fisher z (se 1.06 / sqrt(n - 3))"
    rank = entry["ranking"][0]
    rho = spearmanr(p, cols["abscissa"]).statistic
    half = 1.959963984540054 * 1.06 / math.sqrt(n - 3)  # the interval the metric text names
    assert rank["spearman"] == pytest.approx(rho, rel=1e-12)  # same statistic, rounding only
    assert rank["ci95"] == pytest.approx([math.tanh(math.atanh(rho) - half), math.tanh(math.atanh(rho) + half)],
                                         rel=1e-12)  # rounding only


# -- distributions and the configuration writer -----------------------------------------------------

def test_grid_quantile_at_one_half_is_the_largest_value():
    from supercav.uncertainty.distributions import Distribution

    g = Distribution("operating_point.speed", "grid", values=(3.0, 1.0, 2.0))
    # the rule: the smallest value at q < 0.5, else the largest
    assert g.quantile(0.5) == 3.0
    assert g.quantile(0.4999) == 1.0
    assert g.quantile(0.9) == 3.0


def test_constant_bounded_on_one_side_reads_back():
    from supercav.io.config_uncertainty import dumps_uncertainty, parse_uncertainty
    from supercav.vehicle import preset

    v, op = preset("paper")
    table = {"operating_point.speed": {"distribution": "truncnormal", "mean": 50.0, "std": 0.0, "high": 60.0}}
    spec = parse_uncertainty(table, v, op)
    lines = dumps_uncertainty(spec)
    assert not any(ln.startswith("low") for ln in lines)   # no lower bound: none written
    assert "high = 60.0" in lines
    again = parse_uncertainty(tomllib.loads("\n".join(lines))["uncertainty"], v, op)
    assert again == spec


def test_uniform_in_scipy_form_with_scale_only_takes_loc_zero():
    from scipy.stats import uniform

    from supercav.io.config_uncertainty import parse_uncertainty
    from supercav.vehicle import preset

    v, op = preset("paper")
    spec = parse_uncertainty({"operating_point.speed": {"distribution": "uniform", "scale": 2.0}}, v, op)
    d = spec.distributions[0]
    assert d.family == "uniform" and dict(d.params) == {"loc": 0.0, "scale": 2.0}   # scipy's default loc
    u = np.array([0.1, 0.5, 0.9])
    assert np.allclose(d.ppf(u), uniform(loc=0.0, scale=2.0).ppf(u), rtol=1e-15, atol=0)  # rounding only
    with pytest.raises(ValueError, match="give loc and scale .scipy form. or low and high, not both"):
        parse_uncertainty({"operating_point.speed": {"distribution": "uniform", "scale": 2.0, "low": 1.0}}, v, op)


def test_a_grid_is_not_drawn_by_its_ppf():
    from supercav.uncertainty.distributions import Distribution

    g = Distribution("operating_point.speed", "grid", values=(1.0, 2.0))
    with pytest.raises(ValueError, match=r"^operating_point\.speed: a grid is not drawn$"):
        g.ppf(np.array([0.5]))


# -- Monte Carlo: checks and the evaluation with a failed trim ------------------------------------

def test_nonlinear_hold_steps_must_be_a_whole_number():
    from supercav.montecarlo.nonlinear import NonlinearSpec

    base = dict(t_end=1.0, dt=0.01, disturbance=(), deflection_limit=(None, None), limits=())
    assert NonlinearSpec(**base, hold_steps=3).hold_steps == 3
    for bad, shown in ((-1, "-1"), (2.5, "2.5")):
        with pytest.raises(ValueError, match=rf"^nonlinear hold_steps must be an integer >= 0, got {shown}"):
            NonlinearSpec(**base, hold_steps=bad)


@pytest.fixture(scope="module")
def paper_mass_problem():
    from supercav.io.config import load_config
    from supercav.io.config_uncertainty import parse_uncertainty
    from supercav.jobs.montecarlo import nominal_controller
    from supercav.montecarlo.evaluate import make_problem
    from supercav.montecarlo.problem import MonteCarloSettings

    cfg = load_config(EXAMPLES / "paper.toml")
    spec = parse_uncertainty({"mass.mass": {"distribution": "normal", "rel_std": 0.05}}, cfg.vehicle, cfg.op)
    ctrl = nominal_controller(cfg, "lqr")
    return cfg, spec, ctrl, make_problem(cfg.vehicle, cfg.op, spec, MonteCarloSettings(), ctrl)


def test_analysis_states_not_of_the_model_are_named(paper_mass_problem):
    from supercav.montecarlo.evaluate import make_problem
    from supercav.montecarlo.problem import MonteCarloSettings

    cfg, spec, ctrl, _ = paper_mass_problem
    with pytest.raises(ValueError, match=r"^\[montecarlo\]\.analysis_states \['bogus'\] are not states of the model"):
        make_problem(cfg.vehicle, cfg.op, spec, MonteCarloSettings(analysis_states=("w", "bogus")), ctrl)


def test_a_sample_without_trim_beside_one_with_it(paper_mass_problem):
    from supercav.montecarlo.evaluate import evaluate_values
    from supercav.trimming import trim
    from supercav.eom import PitchModel
    from supercav.uncertainty import apply_values

    cfg, _, _, prob = paper_mass_problem
    m0 = prob.vehicle.mass.mass
    cols = evaluate_values(prob, {"mass.mass": np.array([m0, 1e4 * m0])}, [0, 1])
    # ten thousand times the weight: the fins cannot carry it (no trim within +-45 deg)
    assert not cols["valid"][1] and "no trim" in cols["reason"][1]
    assert cols["valid"][0] and cols["reason"][0] == ""
    v, op = apply_values(prob.vehicle, prob.op, {"mass.mass": np.array([m0])})
    tp = trim(PitchModel(v, op))
    # the valid sample's trim is the direct trim of its model (the same Newton iteration)
    assert cols["trim_delta_c"][0] == pytest.approx(float(np.ravel(tp.u[..., 0])[0]), rel=1e-12, abs=1e-15)


def test_workers_beyond_1024_are_refused(mc_problem, monkeypatch):
    from supercav.montecarlo.runner import run_montecarlo

    monkeypatch.setitem(sys.modules, "distributed", None)  # never a cluster, whatever the check does
    with pytest.raises(ValueError, match=r"^workers \(--workers\) must be an integer in \[1, 1024\], got 1025"):
        run_montecarlo(mc_problem, 4, 1, workers=1025)


class _CgroupPath:
    """``pathlib.Path`` of the runner, with the cgroup memory limit file reading ``TEXT``."""

    TEXT = ""

    def __init__(self, p):
        self.p = str(p)

    def read_text(self):
        if self.p != "/sys/fs/cgroup/memory.max":
            raise OSError(self.p)
        return self.TEXT


def test_memory_is_the_least_of_the_machine_and_its_cgroup(mc_problem, monkeypatch):
    from supercav.montecarlo import runner
    from supercav.montecarlo.problem import record_columns

    monkeypatch.setattr(runner, "Path", _CgroupPath)
    monkeypatch.setattr(_CgroupPath, "TEXT", "1000000000\n")  # a 1 GB cgroup
    monkeypatch.setattr(runner.os, "sysconf", lambda name: 4096 if name == "SC_PAGE_SIZE" else 4 * 2**20)  # 16 GiB
    assert runner._physical_memory() == 10**9
    per = len(record_columns(mc_problem)) * 8
    # the samples whose planned peak (twice the table and 320 MB) fits in 80 % of 1 GB
    most = int((0.8 * 10**9 - 320 * 10**6) // (2.0 * per))
    with pytest.raises(ValueError, match=rf"this machine has 1 GB of memory \(a run may plan 80% of it\): allowed "
                                         rf"here n in \[1, {most}\]"):
        runner.run_montecarlo(mc_problem, 10**9, 1)

    def no_sysconf(name):
        raise ValueError(name)

    monkeypatch.setattr(runner.os, "sysconf", no_sysconf)   # the machine's size unknown: the cgroup's
    monkeypatch.setattr(_CgroupPath, "TEXT", "2000000000")
    assert runner._physical_memory() == 2 * 10**9
    monkeypatch.setattr(_CgroupPath, "TEXT", "max")         # no cgroup limit either: unknown
    assert runner._physical_memory() is None


# -- step metrics: the stopping rule of the root refinement ----------------------------------------

class _StubCurve:
    """``f(t) = t - r`` with its slope reported as 1.5: Newton creeps toward ``r`` by 2/3 of the gap."""

    def __init__(self, r):
        self.r = r

    def terms(self, t, orders, idx=None):
        t = np.asarray(t, dtype=float)
        return tuple(t - self.r if k == 0 else np.full_like(t, 1.5) for k in orders)


def test_root_refinement_stops_on_a_step_of_four_ulps():
    from supercav.simulate._closedform import refine_root as _refine_root

    eps = np.finfo(float).eps
    # from t = 1: f = -6 eps, step 6 eps / 1.5 = 4 eps (exact) = 4 eps |t|: converged, frozen at 1 + 4 eps
    t = _refine_root(_StubCurve(1.0 + 6 * eps), 0.0, np.array([0.5]), np.array([2.0]), np.array([1.0]))
    assert t[0] == 1.0 + 4 * eps
    # a step larger than 4 eps |t| goes on: from t = 1 - 8 eps the next step is 8 eps (twice the bound)
    t = _refine_root(_StubCurve(1.0 + 4 * eps), 0.0, np.array([0.5]), np.array([2.0]), np.array([1.0 - 8 * eps]))
    assert t[0] > 1.0   # stepped past 1 - 8 eps + 8 eps = 1 toward the root


# -- the configuration reader: more rules ------------------------------------------------------------

def test_reader_rules_lognormal_zero_spread_planform_settings_and_correlation():
    from supercav.io.config_uncertainty import parse_uncertainty
    from supercav.montecarlo.problem import MonteCarloSettings
    from supercav.vehicle import preset

    v, op = preset("paper")
    # log_std = 0: the constant median (the documented rule: a spread of zero makes a constant)
    spec = parse_uncertainty({"mass.mass": {"distribution": "lognormal", "median": 12.5, "log_std": 0.0}}, v, op)
    d = spec.distributions[0]
    assert (d.path, d.family, d.params) == ("mass.mass", "constant", (("value", 12.5),))
    with pytest.raises(ValueError, match="cannot vary together with fins.chord or fins.span$"):
        parse_uncertainty({"fins.planform_area": {"distribution": "normal", "rel_std": 0.1},
                           "fins.span": {"distribution": "normal", "rel_std": 0.1}}, v, op)
    with pytest.raises(ValueError, match=r"^\[montecarlo\]\.step_input must be a string, got 3"):
        MonteCarloSettings(step_input=3)
    two = {"mass.mass": {"distribution": "normal", "rel_std": 0.05},
           "operating_point.speed": {"distribution": "normal", "rel_std": 0.05}}
    ok = parse_uncertainty(dict(two, correlation={"parameters": ["mass.mass", "operating_point.speed"],
                                                  "matrix": [[1.0, 0.5], [0.5 + 1e-13, 1.0]]}), v, op)
    assert ok.correlated == ("mass.mass", "operating_point.speed")
    # an asymmetry of 1e-10 is beyond the 1e-12 the reader allows for rounding
    with pytest.raises(ValueError, match="matrix must be symmetric with a unit diagonal"):
        parse_uncertainty(dict(two, correlation={"parameters": ["mass.mass", "operating_point.speed"],
                                                 "matrix": [[1.0, 0.5], [0.5 + 1e-10, 1.0]]}), v, op)


def _paper_text(old: str, new: str) -> str:
    text = (EXAMPLES / "paper.toml").read_text(encoding="utf-8")
    assert text.count(old) == 1
    return text.replace(old, new)


def test_config_messages_of_design_weights_schedule_and_fin_reading():
    from supercav.io.config import loads_config

    poles = "poles = [[-6136.991, 6939.319], [-6136.991, -6939.319]]"
    # the range of config_ranges: an LQR weight in (0, 1e12]
    with pytest.raises(ValueError, match=r"^\[design\] lqr_q\[1\] must be > 0 and <= 1e\+12 \[1/state unit\^2\]"):
        loads_config(_paper_text(poles, "lqr_q = [1.0, 1e13]"))
    with pytest.raises(ValueError, match=r"^\[design\] lqr_r\[0\] must be a number, got 'x'"):
        loads_config(_paper_text(poles, 'lqr_r = ["x"]'))
    with pytest.raises(ValueError, match=r"^\[simulation\] schedule must be the path of a gain schedule file "
                                         r"\(supercav schedule\), got ''"):
        loads_config(_paper_text("[simulation]\n", '[simulation]\nschedule = ""\n'))
    with pytest.raises(ValueError, match=r"^\[readings\.fins\]\.lift_sign must be an integer, got 1\.5"):
        loads_config(_paper_text("[readings.fins]\nlift_sign = -1", "[readings.fins]\nlift_sign = 1.5"))


# -- closed loop: two position-limit kinks in one step ---------------------------------------------

class _TwoIntegrators:
    state_names, input_names = ("a", "b"), ("d0", "d1")

    def rhs(self, t, x, u):
        return np.array([u[0], u[1]])


def test_the_earlier_of_two_kinks_in_a_step_is_located_first():
    lim = 0.125
    spec = SimulationSpec(t_end=0.25, dt=0.125, actuators=(Actuator(deflection_limit=lim),
                                                           Actuator(deflection_limit=lim)))
    # continuous control: the commands 8 t and 2 t reach the limit at t = 1/64 and 1/16, both in the first step
    r = simulate_closed_loop(_TwoIntegrators(), [0.0, 0.0], lambda t, x: np.array([8.0 * t, 2.0 * t]), spec)

    def ramp(k, t):   # x = integral of min(k t, lim): k t^2 / 2, then a line from t_k = lim / k
        tk = lim / k
        return np.where(t < tk, 0.5 * k * t * t, 0.5 * k * tk * tk + lim * (t - tk))

    # RK4 is exact on the quadratic and linear pieces when each step ends on its kink: rounding only
    assert np.allclose(r.x[:, 0], ramp(8.0, r.t), rtol=0, atol=1e-14)
    assert np.allclose(r.x[:, 1], ramp(2.0, r.t), rtol=0, atol=1e-14)


# -- limit cycles: crossings and the planing fraction -----------------------------------------------

def test_chatter_at_the_crossings_does_not_count_as_cycles():
    from supercav.simulate.closedloop import find_limit_cycle

    t = np.arange(0.0, 10.0 + 1e-9, 1e-3)
    # period 1 s; a 100 Hz ripple of 0.1 (slope 63 >> 2 pi) makes each zero crossing chatter: six upward
    # crossings a cycle, none after a dip below the hysteresis 0.5 * 1.1 (the ripple spans only 0.2)
    w = np.sin(2 * np.pi * (t - 0.1234)) - 0.1 * np.sin(2 * np.pi * 100 * (t - 0.1234))
    tail = t >= 5.0
    raw = np.diff(np.sign(w[tail] - w[tail].mean())) > 0
    assert np.count_nonzero(raw) == 30   # the chatter is there
    found = find_limit_cycle(TimeResponse(t=t, x=w[:, None], state_names=("w",)), "w", hysteresis=0.5)
    assert found.cycle is not None, found.reason
    assert found.cycle.period == pytest.approx(1.0, rel=1e-9)  # exactly periodic signal: rounding only
    assert found.cycle.n_cycles == 4


def test_planing_fraction_with_a_slap_right_after_the_first_mark():
    from supercav.simulate.closedloop import find_limit_cycle

    dt, ph = 0.01, 0.002
    t = np.arange(0.0, 10.0 + 1e-9, dt)
    w = np.sin(2 * np.pi * (t - ph))
    force = np.where(w > 0.5, 1.0, 0.0)   # "planing" from phase 1/12 to 5/12 of each cycle, seen by the samples
    # and a slap of 3 ms from phase 0.003 to 0.006, between two samples: only its located events show it
    events = tuple(sorted(k + ph + p for k in range(10) for p in (0.003, 0.006, 1 / 12, 5 / 12)))
    r = TimeResponse(t=t, x=w[:, None], state_names=("w",), outputs={"F": force}, events={"switching": events})
    c = find_limit_cycle(r, "w", planing_output="F").cycle
    # the crossing at 5.002 s follows no dip inside the tail (t >= 5 s): the cycles run from 6.002 s
    assert c is not None and c.n_cycles == 3 and c.t_start == pytest.approx(6.002, abs=1e-5)  # the tail mean
    #                                                         (about -2.5e-5) shifts the crossings by 4e-6 s
    # on 1/3 of each whole cycle plus the slap (the window starts in the sample interval that holds it)
    assert c.planing_fraction == pytest.approx(1 / 3 + 0.003, abs=1e-9)  # whole cycles: rounding only


# -- closed loop: event location and the runs stopped inside an event step ------------------------

def _switching_times(g, tol):
    from supercav.simulate.closedloop import zero_policy

    spec = SimulationSpec(t_end=2.0, dt=1.0, event_tol=tol)
    return simulate_closed_loop(Ramp(g), [0.0], zero_policy(1), spec).events["switching"]


def test_event_location_stops_when_the_far_side_is_within_tol():
    # g = x - 0.75, tol 0.25: the root lies exactly tol before the step end, |g(1)| * 1 = tol * |g(1) - g(0)|:
    # "a root within tol of the step end costs no trial at all", the event is the step end
    assert _switching_times(lambda x: x - 0.75, 0.25) == (1.0,)
    # g = x^3 - 0.6 (root 0.843), tol 0.2: regula falsi tries 0.6 (g = -0.384) and 1 - 0.4 * 0.4 / 0.784
    # = 0.796 (g = -0.096), both short of the root; then the far side 1 is within tol of the secant root,
    # 0.4 * (1 - 0.796) = 0.082 <= 0.2 * (0.4 + 0.096) = 0.099: the event is the step end (by hand)
    assert _switching_times(lambda x: x ** 3 - 0.6, 0.2) == (1.0,)
    # a tight tol: the root itself, within tol of a step (regula falsi with the Illinois rule)
    t = _switching_times(lambda x: x ** 3 - 0.6, 1e-12)
    assert t[0] == pytest.approx(0.6 ** (1 / 3), abs=2e-12)   # the far side, within tol of the step


class _HoleAfterTheEvent(Ramp):
    """x' = 1 but NaN near x = 0.75, which only the RK4 stages of the rest of the step after the event at
    x = 0.5 reach (the full step's stages sit at x = 0, 0.5, 0.5 and 1)."""

    def rhs(self, t, x, u):
        return np.array([math.nan if abs(x[0] - 0.75) < 0.01 else 1.0])


def test_a_run_that_turns_non_finite_after_a_located_event_stops_there():
    from supercav.simulate.closedloop import zero_policy

    spec = SimulationSpec(t_end=2.0, dt=1.0)
    r = simulate_closed_loop(_HoleAfterTheEvent(lambda x: x - 0.5), [0.0], zero_policy(1), spec)
    # linear g: the first regula falsi trial is the root x = 0.5 exactly; the rest of the step from there
    # meets the NaN, and the run stops at the start of that sub-step
    assert r.stopped and r.t_stop == 0.5
    assert r.message == "non-finite value in state 'x' during the step from t = 0.5 s: the run diverged"
    assert r.t[-1] == 0.5 and r.x[-1, 0] == 0.5   # held at the event, x = t
    for arr in (r.t, r.x, r.u):
        assert np.all(np.isfinite(arr))


def test_closed_loop_argument_messages():
    from supercav.simulate.closedloop import linear_state_feedback
    from supercav.simulate.closedloop.spec import check_initial

    with pytest.raises(ValueError, match=r"^x_trim contains NaN or inf"):
        linear_state_feedback([[1.0]], [math.nan], [0.0])
    # a state without a bound of its own: 1e6 state units
    assert check_initial("[simulation]", {"x": 2.0}) == (("x", 2.0),)
    with pytest.raises(ValueError, match=r"^\[simulation\] initial offset of 'x' must be a number in "
                                         r"\[-1e\+06, 1e\+06\] \[state units\] \(far from any trim\), got 2000000\.0"):
        check_initial("[simulation]", {"x": 2e6})


class _ClockDriven:
    """x' = t + u: RK4 is exact on the cubic of a constant u (x = t^2 / 2 + u t)."""

    state_names, input_names = ("x",), ("d",)

    def rhs(self, t, x, u):
        return np.array([t + u[0]])


@pytest.mark.parametrize("acts", [None, (Actuator(deflection_limit=0.5),)], ids=["ideal", "limited"])
def test_a_time_dependent_model_is_integrated_exactly(acts):
    spec = SimulationSpec(t_end=1.0, dt=0.125, actuators=acts)
    r = simulate_closed_loop(_ClockDriven(), [0.0], constant_policy([0.25]), spec)
    # every RK4 stage at its own time: exact for a polynomial of degree <= 4 in t (rounding only)
    assert np.allclose(r.x[:, 0], 0.5 * r.t ** 2 + 0.25 * r.t, rtol=0, atol=1e-15)


class _Doubler:
    """x' = 1 with the output 2 x, not batched: called run by run."""

    state_names, input_names = ("x",), ("u",)

    def rhs(self, t, x, u):
        return np.array([1.0])

    def outputs(self, x, u):
        return {"double": 2.0 * x[0]}


def test_outputs_of_an_unbatched_model_over_n_runs():
    from supercav.simulate.closedloop import zero_policy

    r = simulate_closed_loop(_Doubler(), [[0.0], [1.0]], zero_policy(1), SimulationSpec(t_end=0.5, dt=0.125))
    assert r.outputs["double"].shape == (2, r.t.size)
    assert np.allclose(r.outputs["double"], 2.0 * (np.array([[0.0], [1.0]]) + r.t), rtol=0, atol=1e-15)  # x = x0 + t


class _NoiseIntegrator:
    """a' = 0 (a = 0) and y' = u: under u = measured a the run integrates the measurement noise of a."""

    state_names, input_names = ("a", "y"), ("u",)

    def rhs(self, t, x, u):
        return np.array([0.0, u[0]])


def test_continuous_control_holds_the_noise_over_the_rk4_stages():
    spec = SimulationSpec(t_end=1.0, dt=0.125, noise_std=0.1, seed=7)
    r = simulate_closed_loop(_NoiseIntegrator(), [0.0, 0.0], lambda t, x: np.array([x[0]]), spec)
    eta = r.u_command[:, 0]   # the command at each node: the noise on a (a = 0), drawn at the node
    assert np.all(eta != 0.0) and np.all(r.x[:, 0] == 0.0)
    # the noise is held over the stages, so each step adds h * eta exactly (rounding only)
    assert np.allclose(r.x[1:, 1], np.cumsum(0.125 * eta[:-1]), rtol=0, atol=1e-15)


def test_simulation_spec_and_actuator_count_messages():
    with pytest.raises(ValueError, match=r"noise_std must be a number or a 1-D sequence \[state units\], got 'x'"):
        SimulationSpec(t_end=1.0, dt=0.1, noise_std="x")
    with pytest.raises(ValueError, match=r"divergence_limit must be a number or a 1-D sequence or a 2-D array "
                                         r"\(N, n\) \[state units\]"):
        SimulationSpec(t_end=1.0, dt=0.1, divergence_limit=np.ones((2, 2, 2)))
    spec = SimulationSpec(t_end=0.25, dt=0.125, actuators=(Actuator(deflection_limit=0.5),))
    with pytest.raises(ValueError, match=r"must have one Actuator per input \(2: d0, d1\), got 1"):
        simulate_closed_loop(_TwoIntegrators(), [0.0, 0.0], constant_policy([0.0, 0.0]), spec)


def test_simulation_spec_names_itself_and_freezes_its_limit_array():
    with pytest.raises(ValueError, match=r"^SimulationSpec\.dt must be <= t_end = 1 \[s\], got 2"):
        SimulationSpec(t_end=1.0, dt=2.0)
    limits = np.array([[1.0, 2.0], [3.0, 4.0]])   # one bound per run and state
    spec = SimulationSpec(t_end=1.0, dt=0.1, divergence_limit=limits)
    limits[0, 0] = 9.0   # the caller's array is not the spec's
    assert spec.divergence_limit[0, 0] == 1.0
    with pytest.raises(ValueError, match="read-only"):   # a frozen spec: its array cannot be written either
        spec.divergence_limit[0, 0] = 5.0


def test_equal_steps_when_the_growth_is_one_and_the_tolerance_message():
    # growth 1 (whatever the largest step): equal steps k dt, the last node moved to t_end (documented rule)
    spec = SimulationSpec(t_end=1.0, dt=0.3, dt_growth=1.0, dt_max_factor=2.0)
    assert np.array_equal(spec.nodes, np.append(np.arange(4) * 0.3, 1.0))
    with pytest.raises(ValueError, match=r"event_tol must be in \(0, 0\.5\) \[fraction of a step\], got 0\.5$"):
        SimulationSpec(t_end=1.0, dt=0.1, event_tol=0.5)


def test_time_response_stop_time_defaults_to_the_last_time():
    t = np.array([0.0, 0.5, 2.0])
    assert TimeResponse(t=t, x=np.zeros((3, 1)), state_names=("w",)).t_stop == 2.0
    many = TimeResponse(t=t, x=np.zeros((4, 3, 1)), state_names=("w",))
    assert np.array_equal(many.t_stop, np.full(4, 2.0))   # one per run

"""The refusals of :mod:`supercav.montecarlo` checked as whole messages, one small bad input each:

- the run settings (``[montecarlo]``, :class:`MonteCarloSettings`) and their check against the controller's
  model in :func:`make_problem` (analysis states, step input and output, the nominal model, the
  ``--nonlinear`` disturbance);
- the nonlinear runs (:mod:`.nonlinear`): every field of :class:`NonlinearSpec`, its check of a sample's
  actuator values, and the per-sample actuators of :func:`run_batch`; the reason a drawn lag shorter than
  the RK4 step gives an invalid sample (:mod:`.evaluate`);
- the runner's arguments (:func:`run_montecarlo`: ``n``, seed, workers, chunk size, resume, on-disk columns),
  the sizing refusal (memory and disk made small by hand) and the interrupt;
- the chunk folder and files (:mod:`.chunks`): a file or folder in the way, an unreadable or foreign manifest
  on resume, and every reason :func:`load_chunk` gives for a chunk it does not reuse; the on-disk columns.

Why whole messages: the message is the user-facing behaviour (the project's rule: one line naming the field,
the value, the unit and what is allowed), and a partial ``match`` lets a mutated text pass (a literal wrapped
as ``"XX...XX"``, upper-cased, or a helper's argument replaced by None still contains the fragment).  Each
case compares ``str(err)`` with the exact text and checks the exception's exact type.  A message that names
a temporary folder is written with ``{tmp}`` for it.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import sys
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from supercav.eom import PitchModel
from supercav.io.config import load_config, loads_config
from supercav.jobs.montecarlo import nominal_controller
from supercav.montecarlo import runner
from supercav.montecarlo.chunks import (CHUNK_FORMAT, MANIFEST_FORMAT, StoredColumns, load_chunk, manifest,
                                        prepare_folder, save_chunk)
from supercav.montecarlo.evaluate import evaluate_sample, evaluate_values, make_problem
from supercav.montecarlo.nonlinear import NonlinearSpec, run_batch
from supercav.montecarlo.problem import MonteCarloSettings
from supercav.montecarlo.runner import RunInterrupted, run_montecarlo
from supercav.trimming import trim
from supercav.vehicle import preset

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "paper_montecarlo.toml"
#: The paper example with a lagged actuator whose time constant is uncertain (for the nonlinear runs).
LAGGED = """
[actuators]
time_constant = 0.001

[uncertainty."actuators.time_constant"]
distribution = "uniform"
low = 0.0009
high = 0.0011
"""
STATES = "('u', 'w', 'q', 'theta', 'z')"


@pytest.fixture(scope="module")
def mc():
    """The paper Monte Carlo problem, the same with a lagged actuator and 0.01 s nonlinear runs of 1e-4 s
    steps, and the trim of the paper preset (for run_batch)."""
    cfg = load_config(EXAMPLE)
    ctrl = nominal_controller(cfg)
    prob = make_problem(cfg.vehicle, cfg.op, cfg.uncertainty, cfg.montecarlo, ctrl)
    lag_cfg = loads_config(EXAMPLE.read_text() + LAGGED)
    short = dataclasses.replace(lag_cfg.montecarlo, nonlinear_t_end=0.01, nonlinear_dt=1e-4)
    lagged = make_problem(lag_cfg.vehicle, lag_cfg.op, lag_cfg.uncertainty, short, ctrl,
                          actuators=lag_cfg.actuators, nonlinear=True)
    tp = trim(PitchModel(*preset("paper")))
    return SimpleNamespace(cfg=cfg, ctrl=ctrl, prob=prob, lag_cfg=lag_cfg, lagged=lagged, tp=tp)


def _case(id_, call, text, exc=ValueError, marks=()):
    return pytest.param(call, exc, text, id=id_, marks=marks)


def _refused(call, exc, text):
    with pytest.raises(exc) as err:
        call()
    assert type(err.value) is exc
    assert str(err.value) == text


# -- montecarlo/problem.py: MonteCarloSettings ------------------------------------------------------

M = MonteCarloSettings

SETTINGS_CASES = [
    _case("t_end-zero", lambda: M(nonlinear_t_end=0.0),
          "[montecarlo].nonlinear_t_end must be a finite number > 0 [s], got 0.0"),
    _case("t_end-string", lambda: M(nonlinear_t_end="1 s"),
          "[montecarlo].nonlinear_t_end must be a finite number > 0 [s], got '1 s'"),
    _case("t_end-bool", lambda: M(nonlinear_t_end=True),
          "[montecarlo].nonlinear_t_end must be a finite number > 0 [s], got True"),
    _case("dt-negative", lambda: M(nonlinear_dt=-1e-4),
          "[montecarlo].nonlinear_dt must be a finite number > 0 [s], got -0.0001"),
    _case("dt-nan", lambda: M(nonlinear_dt=math.nan),
          "[montecarlo].nonlinear_dt must be a finite number > 0 [s], got nan"),
    _case("growth-below-one", lambda: M(nonlinear_dt_growth=0.5),
          "[montecarlo].nonlinear_dt_growth must be a finite number >= 1 (1 = equal steps), got 0.5"),
    _case("growth-string", lambda: M(nonlinear_dt_growth="1.05"),
          "[montecarlo].nonlinear_dt_growth must be a finite number >= 1 (1 = equal steps), got '1.05'"),
    _case("max-factor-below-one", lambda: M(nonlinear_dt_max_factor=0.9),
          "[montecarlo].nonlinear_dt_max_factor must be a finite number >= 1 (largest step / nonlinear_dt), "
          "got 0.9"),
    _case("hold-negative", lambda: M(nonlinear_hold_steps=-1),
          "[montecarlo].nonlinear_hold_steps must be an integer >= 0 (steps of nonlinear_dt before the "
          "growth), got -1"),
    _case("hold-float", lambda: M(nonlinear_hold_steps=40.0),
          "[montecarlo].nonlinear_hold_steps must be an integer >= 0 (steps of nonlinear_dt before the "
          "growth), got 40.0"),
    _case("step-samples-few", lambda: M(step_samples=8),
          "[montecarlo].step_samples must be an integer >= 16, got 8"),
    _case("chunk-zero", lambda: M(chunk_size=0), "[montecarlo].chunk_size must be an integer >= 1, got 0"),
    _case("chunk-bool", lambda: M(chunk_size=True),
          "[montecarlo].chunk_size must be an integer >= 1, got True"),
    _case("chunk-float", lambda: M(chunk_size=1e3),
          "[montecarlo].chunk_size must be an integer >= 1, got 1000.0"),
    _case("sampler-unknown", lambda: M(sampler="halton"),
          "[montecarlo].sampler must be one of random, sobol, lhs, got 'halton'"),
    _case("step-input-number", lambda: M(step_input=0), "[montecarlo].step_input must be a string, got 0"),
    _case("step-output-none", lambda: M(step_output=None),
          "[montecarlo].step_output must be a string, got None"),
    _case("analysis-states-empty", lambda: M(analysis_states=[]),
          "[montecarlo].analysis_states must be a non-empty list of state names"),
    _case("analysis-states-string", lambda: M(analysis_states="w"),
          "[montecarlo].analysis_states must be a non-empty list of state names"),
    _case("analysis-states-number", lambda: M(analysis_states=("w", 1)),
          "[montecarlo].analysis_states must be a non-empty list of state names"),
]


@pytest.mark.parametrize("call, exc, text", SETTINGS_CASES)
def test_settings_refusals(call, exc, text):
    _refused(call, exc, text)


# -- montecarlo/problem.py (check_settings) and evaluate.py (make_problem) --------------------------

def _make(c, settings=None, **kw):
    return make_problem(c.cfg.vehicle, c.cfg.op, c.cfg.uncertainty, settings or M(), c.ctrl, **kw)


PROBLEM_CASES = [
    _case("analysis-state-unknown", lambda c: _make(c, M(analysis_states=("w", "alpha"))),
          f"[montecarlo].analysis_states ['alpha'] are not states of the model {STATES}"),
    _case("step-output-not-analysed", lambda c: _make(c, M(step_output="theta")),
          "[montecarlo].step_output 'theta' must be one of the analysis states ('w', 'q')"),
    _case("step-input-unknown", lambda c: _make(c, M(step_input="delta_x")),
          "[montecarlo].step_input must be one of delta_c, delta_f, got 'delta_x'"),
    _case("nominal-cavity-too-short",
          lambda c: make_problem(c.cfg.vehicle, dataclasses.replace(c.cfg.op, sigma=0.2), c.cfg.uncertainty,
                                 M(), c.ctrl),
          "the nominal model cannot be analysed: the cavity (length 0.4197 m at sigma = 0.2) is shorter than "
          "the body behind the cavitator (1.8 m): lower sigma; this model needs the body inside its cavity"),
    _case("actuator-path-without-actuators",
          lambda c: make_problem(c.lag_cfg.vehicle, c.lag_cfg.op, c.lag_cfg.uncertainty, M(), c.ctrl),
          "parameter 'actuators.time_constant' needs an [actuators] section with its nominal value (the "
          "configuration has none: ideal actuators)"),
    _case("disturbance-unknown-state", lambda c: _make(c, nonlinear=True, initial={"alpha": 0.1}),
          f"nonlinear disturbance of unknown state 'alpha'; states are {STATES}"),
    _case("disturbance-nan", lambda c: _make(c, nonlinear=True, initial={"w": math.nan}),
          "[simulation] initial offset of 'w' must be a number in [-1500, 1500] [m/s] (the speed of sound in "
          "water), got nan"),
]


@pytest.mark.parametrize("call, exc, text", PROBLEM_CASES)
def test_problem_refusals(mc, call, exc, text):
    _refused(lambda: call(mc), exc, text)


def test_a_drawn_lag_shorter_than_the_step_is_an_invalid_sample_with_the_reason(mc):
    prob = mc.lagged
    assert prob.nonlinear.steps_dt == 1e-4
    nom = prob.nominal()
    reasons = {}
    for lag in (1e-5, -1.0):
        values = {p: np.array([v]) for p, v in nom.items()}
        values["actuators.time_constant"] = np.array([lag])
        cols = evaluate_values(prob, values, [3])
        assert not cols["valid"][0]
        reasons[lag] = cols["reason"][0]
    assert reasons[1e-5] == ("actuators.time_constant = 1e-05 s is shorter than the RK4 step 0.0001 s of the "
                             "nonlinear run")
    assert reasons[-1.0] == "actuators.time_constant must be >= 0 [s], got -1.0"
    rec = evaluate_sample(prob, dict(nom, **{"actuators.time_constant": 2e-5}), 4)
    assert rec["valid"] is False
    assert rec["reason"] == ("actuators.time_constant = 2e-05 s is shorter than the RK4 step 0.0001 s of the "
                             "nonlinear run")


# -- montecarlo/nonlinear.py ------------------------------------------------------------------------

def _nl(**kw):
    args = dict(t_end=1.0, dt=1e-3, disturbance=(), deflection_limit=(None, None), limits=())
    args.update(kw)
    return lambda: NonlinearSpec(**args)


def _check_values(values, **kw):
    return lambda: _nl(**kw)().check_actuator_values(values)


NONLINEAR_SPEC_CASES = [
    _case("t_end-zero", _nl(t_end=0.0), "nonlinear t_end must be finite and > 0 [s], got 0.0"),
    _case("t_end-negative", _nl(t_end=-1.0), "nonlinear t_end must be finite and > 0 [s], got -1.0"),
    _case("t_end-inf", _nl(t_end=math.inf), "nonlinear t_end must be finite and > 0 [s], got inf"),
    _case("t_end-text", _nl(t_end="1"), "nonlinear t_end must be a real number, got '1'"),
    _case("growth-inf", _nl(dt_growth=math.inf), "nonlinear dt_growth must be finite and >= 1, got inf"),
    _case("dt-zero", _nl(dt=0.0), "nonlinear dt must be in (0, t_end = 1] [s], got 0.0"),
    _case("dt-beyond-t_end", _nl(dt=2.0), "nonlinear dt must be in (0, t_end = 1] [s], got 2.0"),
    _case("dt-nan", _nl(dt=math.nan), "nonlinear dt must be in (0, t_end = 1] [s], got nan"),
    _case("growth-below-one", _nl(dt_growth=0.9), "nonlinear dt_growth must be finite and >= 1, got 0.9"),
    _case("max-factor-nan", _nl(dt_max_factor=math.nan), "nonlinear dt_max_factor must be finite and >= 1, got nan"),
    _case("hold-negative", _nl(hold_steps=-2), "nonlinear hold_steps must be an integer >= 0, got -2"),
    _case("hold-fraction", _nl(hold_steps=2.5), "nonlinear hold_steps must be an integer >= 0, got 2.5"),
    _case("event-tol-half", _nl(event_tol=0.5), "nonlinear event_tol must be in (0, 0.5), got 0.5"),
    _case("event-tol-zero", _nl(event_tol=0.0), "nonlinear event_tol must be in (0, 0.5), got 0.0"),
    _case("rate-limit-count", _nl(rate_limit=(5.0,)),
          "nonlinear rate_limit needs one entry per input (2) or none, got 1"),
    _case("time-constant-count", _nl(time_constant=(0.01, 0.01, 0.01)),
          "nonlinear time_constant needs one entry per input (2) or none, got 3"),
    _case("rate-limit-zero", _nl(rate_limit=(5.0, 0.0)),
          "nonlinear rate_limit entries must be > 0 [rad/s] or None, got 0.0"),
    _case("time-constant-negative", _nl(time_constant=(0.01, -0.01)),
          "nonlinear time_constant entries must be >= 0 [s], got -0.01"),
    _case("time-constant-below-step", _nl(time_constant=(0.01, 5e-4)),
          "nonlinear dt = 0.001 s exceeds the actuator time constant 0.0005 s: the explicit RK4 step must be "
          "<= every actuator time_constant"),
    _case("sample-rate-limit-unset", _check_values({"actuators.delta_f.rate_limit": 5.0}),
          "actuators.delta_f.rate_limit: the rate_limit of delta_f is unset in the nonlinear run"),
    _case("sample-deflection-limit-unset",
          _check_values({"mass.mass": 5.0, "actuators.deflection_limit": 0.3}, deflection_limit=(0.3, None)),
          "actuators.deflection_limit: the deflection_limit of delta_f is unset in the nonlinear run"),
    _case("sample-lag-unset", _check_values({"actuators.delta_c.time_constant": 0.01}),
          "actuators.delta_c.time_constant: the time_constant of delta_c is unset in the nonlinear run"),
    _case("sample-lag-below-step",
          _check_values({"actuators.time_constant": 1e-4}, time_constant=(0.01, 0.01)),
          "actuators.time_constant = 0.0001 s is shorter than the RK4 step 0.001 s of the nonlinear run"),
]


@pytest.mark.parametrize("call, exc, text", NONLINEAR_SPEC_CASES)
def test_nonlinear_spec_refusals(call, exc, text):
    _refused(call, exc, text)


#: One run of 10 steps: a position limit on delta_c and a lag on delta_c, none on delta_f.
BATCH_SPEC = NonlinearSpec(t_end=0.01, dt=1e-3, disturbance=(("w", 0.5),), deflection_limit=(0.3, None),
                           limits=(1e3,) * 5, time_constant=(0.01, 0.0))


def _batch(spec=BATCH_SPEC, actuators=None):
    def call(c):
        return run_batch(c.tp.model, c.tp.x[None], c.tp.u[None], c.ctrl, spec, actuators=actuators)
    return call


RUN_BATCH_CASES = [
    _case("disturbance-unknown-state", _batch(dataclasses.replace(BATCH_SPEC, disturbance=(("alpha", 0.1),))),
          f"nonlinear disturbance of unknown state 'alpha'; states are {STATES}"),
    _case("field-unknown", _batch(actuators={"lag": [None, None]}),
          "run_batch: unknown actuator field 'lag'; fields are deflection_limit, rate_limit, time_constant"),
    _case("entries-per-input", _batch(actuators={"deflection_limit": [np.array([0.3])]}),
          "run_batch: actuators['deflection_limit'] needs one entry per input (2), got 1"),
    _case("deflection-limit-unset", _batch(actuators={"deflection_limit": [None, np.array([0.3])]}),
          "run_batch: the deflection_limit of input 1 is unset in the nominal run: it cannot vary per "
          "sample"),
    _case("lag-unset", _batch(actuators={"time_constant": [None, np.array([0.01])]}),
          "run_batch: the time_constant of input 1 is unset in the nominal run: it cannot vary per sample"),
    _case("rate-limit-unset", _batch(actuators={"rate_limit": [np.array([5.0]), None]}),
          "run_batch: the rate_limit of input 0 is unset in the nominal run: it cannot vary per sample"),
    _case("samples-shape", _batch(actuators={"deflection_limit": [np.array([0.3, 0.3]), None]}),
          "run_batch: actuators['deflection_limit'][0] must have shape (1,), got (2,)"),
    _case("lag-below-step", _batch(actuators={"time_constant": [np.array([1e-4]), None]}),
          "run_batch: per-sample time constants of input 0 must be >= the RK4 step 0.001 s"),
    _case("deflection-limit-negative", _batch(actuators={"deflection_limit": [np.array([-0.3]), None]}),
          "run_batch: per-sample deflection_limit of input 0 must be finite and > 0"),
]


@pytest.mark.parametrize("call, exc, text", RUN_BATCH_CASES)
def test_run_batch_refusals(mc, call, exc, text):
    _refused(lambda: call(mc), exc, text)


# -- montecarlo/runner.py ---------------------------------------------------------------------------

RUNNER_CASES = [
    _case("n-zero", lambda c: run_montecarlo(c.prob, 0, seed=1),
          "n (--n) must be an integer in [1, 1e+12] (samples), got 0"),
    _case("n-float", lambda c: run_montecarlo(c.prob, 10.0, seed=1),
          "n (--n) must be an integer in [1, 1e+12] (samples), got 10.0"),
    _case("n-bool", lambda c: run_montecarlo(c.prob, True, seed=1),
          "n (--n) must be an integer in [1, 1e+12] (samples), got True"),
    _case("n-beyond-the-largest-run", lambda c: run_montecarlo(c.prob, 10**13, seed=1),
          "n (--n) must be an integer in [1, 1e+12] (samples), got 10000000000000 (its table alone is 1e+13 "
          "samples x 27 columns x 8 bytes = 2.16 PB, held in memory by the summary (the run needs about 4.32 "
          "PB) and written twice (chunk files and samples table: 4.32 PB of disk), and it would take about "
          "12.7 years of one core)"),
    _case("seed-negative", lambda c: run_montecarlo(c.prob, 10, seed=-1),
          "seed must be an integer >= 0, got -1"),
    _case("seed-float", lambda c: run_montecarlo(c.prob, 10, seed=1.0),
          "seed must be an integer >= 0, got 1.0"),
    _case("workers-zero", lambda c: run_montecarlo(c.prob, 10, seed=1, workers=0),
          "workers (--workers) must be an integer in [1, 1024], got 0"),
    _case("workers-many", lambda c: run_montecarlo(c.prob, 10, seed=1, workers=2048),
          "workers (--workers) must be an integer in [1, 1024], got 2048"),
    _case("chunk-zero", lambda c: run_montecarlo(c.prob, 10, seed=1, chunk_size=0),
          "chunk_size (--chunk-size) must be an integer in [1, 10000000] (samples; a chunk is held in memory), got 0"),
    _case("chunk-beyond-the-largest", lambda c: run_montecarlo(c.prob, 10, seed=1, chunk_size=10**7 + 1),
          "chunk_size (--chunk-size) must be an integer in [1, 10000000] (samples; a chunk is held in memory), "
          "got 10000001"),
    _case("resume-without-out", lambda c: run_montecarlo(c.prob, 10, seed=1, resume=True),
          "resume (--resume) needs the output folder of the interrupted run (out, --out)"),
    _case("on-disk-columns-without-out", lambda c: run_montecarlo(c.prob, 10, seed=1, keep_columns=False),
          "keep_columns=False needs an output folder (the results stay on disk)"),
]


@pytest.mark.parametrize("call, exc, text", RUNNER_CASES)
def test_runner_refusals(mc, call, exc, text):
    _refused(lambda: call(mc), exc, text)


def test_a_run_that_cannot_fit_says_what_it_needs_and_what_is_allowed(mc, tmp_path, monkeypatch):
    monkeypatch.setattr(runner, "_physical_memory", lambda: 10**9)
    monkeypatch.setattr(runner, "_free_disk", lambda path: None)
    _refused(lambda: run_montecarlo(mc.prob, 10**7, 1), ValueError,
             "n = 10000000 samples (--n) cannot fit: its table alone is 1e+07 samples x 27 columns x 8 bytes = 2.16 GB, "
             "held in memory by the summary (the run needs about 4.64 GB) and written twice (chunk files and "
             "samples table: 4.32 GB of disk), and it would take about 6.67 minutes of one core; this "
             "machine has 1 GB of memory (a run may plan 80% of it): allowed here n in [1, 1111111]")
    monkeypatch.setattr(runner, "_physical_memory", lambda: None)
    monkeypatch.setattr(runner, "_free_disk", lambda path: 10**6)
    out = tmp_path / "out"
    need = ("n = 10000 samples (--n) cannot fit: its table alone is 1e+04 samples x 27 columns x 8 bytes = 2.16 MB, held "
            "in memory by the summary (the run needs about 324 MB) and written twice (chunk files and "
            "samples table: 4.32 MB of disk), and it would take about 0.4 s of one core; ")
    _refused(lambda: run_montecarlo(mc.prob, 10**4, 1, out=out), ValueError,
             need + f"1 MB of disk are free in {out}: allowed here n in [1, 2314]")
    _refused(lambda: run_montecarlo(mc.prob, 10**4, 1, out=out, resume=True), ValueError,
             need + f"1 MB of disk are free in {out}: allowed here n in [1, 4629]")
    assert not out.exists()


def test_workers_without_dask_distributed(mc, monkeypatch):
    monkeypatch.setitem(sys.modules, "distributed", None)  # its import fails, installed or not
    _refused(lambda: run_montecarlo(mc.prob, 2, 1, workers=2), ValueError,
             "workers > 1 and a scheduler (--workers, --scheduler) need dask.distributed: pip install 'supercav[distributed]'")


def test_an_interrupt_names_the_chunks_kept(mc, tmp_path):
    def interrupt(start, stop):
        raise KeyboardInterrupt

    out = tmp_path / "out"
    _refused(lambda: run_montecarlo(mc.prob, 4, 1, out=out, chunk_size=2, on_chunk=interrupt), RunInterrupted,
             f"interrupted: 1 finished chunk(s) kept in {out / 'chunks'}")


# -- montecarlo/chunks.py: the folder ---------------------------------------------------------------

MAN = {"format": MANIFEST_FORMAT, "digest": "0123456789abcdef", "n": 4, "seed": 1, "chunk_size": 2}
CHUNK_NAME = "chunk-0000000000000-0000000000002.npz"


def _staging_is_a_file(c, tmp):
    (tmp / ".chunks-new").write_text("mine")
    run_montecarlo(c.prob, 2, 1, out=tmp)


def _resume_with_a_broken_manifest(c, tmp):
    (tmp / "chunks").mkdir()
    (tmp / "chunks" / "manifest.json").write_text("{")
    run_montecarlo(c.prob, 2, 1, out=tmp, resume=True)


def _resume_another_seed(c, tmp):
    (tmp / "chunks").mkdir()
    (tmp / "chunks" / "manifest.json").write_text(json.dumps(manifest(c.prob, 2, 2, 1000)))
    run_montecarlo(c.prob, 2, 1, out=tmp, resume=True)


def _folder_is_a_file(c, tmp):
    (tmp / "chunks").write_text("mine")
    prepare_folder(tmp / "chunks", MAN, False)


def _parent_is_a_file(c, tmp):
    (tmp / "out").write_text("mine")
    prepare_folder(tmp / "out" / "chunks", MAN, False)


def _chunk_named_folder(c, tmp):
    (tmp / "chunks" / CHUNK_NAME).mkdir(parents=True)
    prepare_folder(tmp / "chunks", MAN, False)


def _chunk_named_fifo(c, tmp):
    (tmp / "chunks").mkdir()
    os.mkfifo(tmp / "chunks" / CHUNK_NAME)
    prepare_folder(tmp / "chunks", MAN, False)


def _manifest_is_a_folder(c, tmp):
    (tmp / "chunks" / "manifest.json").mkdir(parents=True)
    prepare_folder(tmp / "chunks", MAN, False)


def _chunk_file_is_a_folder(c, tmp):
    (tmp / CHUNK_NAME).mkdir()
    save_chunk(tmp / CHUNK_NAME, {"index": np.arange(2)}, {})


FOLDER_CASES = [
    _case("staging-is-a-file", _staging_is_a_file,
          "{tmp}/.chunks-new is in the way of the chunk files: it is a file, and supercav did not write it; "
          "remove it or use another --out"),
    _case("resume-broken-manifest", _resume_with_a_broken_manifest,
          "cannot resume: {tmp}/chunks/manifest.json is unreadable or not a manifest of supercav montecarlo; "
          "use another --out or run without --resume"),
    _case("resume-another-run", _resume_another_seed,
          "cannot resume: the chunks in {tmp}/chunks belong to another run (different seed); use another "
          "--out or run without --resume"),
    _case("chunk-folder-is-a-file", _folder_is_a_file,
          "{tmp}/chunks is a file, not a folder of chunk files: supercav did not write it; remove it or use "
          "another --out"),
    _case("cannot-create", _parent_is_a_file,
          "cannot create the output folder {tmp}/out/chunks: Not a directory"),
    _case("folder-named-like-a-chunk", _chunk_named_folder,
          "{tmp}/chunks/" + CHUNK_NAME + " is named like a chunk file but is a folder: supercav did not "
          "write it and does not remove it; remove it or use another --out"),
    _case("fifo-named-like-a-chunk", _chunk_named_fifo,
          "{tmp}/chunks/" + CHUNK_NAME + " is named like a chunk file but is not a regular file: supercav "
          "did not write it and does not remove it; remove it or use another --out",
          marks=pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="no named pipes here")),
    _case("manifest-is-a-folder", _manifest_is_a_folder,
          "{tmp}/chunks/manifest.json is a folder: supercav did not write it; remove it or use another "
          "--out"),
    _case("chunk-file-is-a-folder", _chunk_file_is_a_folder,
          "cannot write the chunk file {tmp}/" + CHUNK_NAME + ": a folder of that name is in the way; "
          "remove it"),
]


@pytest.mark.parametrize("call, exc, text", FOLDER_CASES)
def test_chunk_folder_refusals(mc, tmp_path, call, exc, text):
    _refused(lambda: call(mc, tmp_path), exc, text.format(tmp=tmp_path))


def test_on_disk_columns_refuse_an_unknown_column(tmp_path):
    cols = StoredColumns(tmp_path, 4, 2, ("index", "valid"))
    with pytest.raises(KeyError) as err:
        cols["abscissa"]
    assert type(err.value) is KeyError
    assert err.value.args == ("abscissa",)


# -- montecarlo/chunks.py: why a chunk file is not reused -------------------------------------------

STAMP = {"format": CHUNK_FORMAT, "digest": "0123456789abcdef", "seed": 1, "n": 4}
NAMES = ("index", "x")


def _good(path, index=(0, 1), x=None):
    save_chunk(path, {"index": np.array(index, dtype=np.int64), "x": np.zeros(2) if x is None else x},
               dict(STAMP, start=0, stop=2))
    return path


def _a_folder(p):
    p.mkdir()
    return load_chunk(p, NAMES, STAMP, 0, 2)


def _zero_length(p):
    p.write_bytes(b"")
    return load_chunk(p, NAMES, STAMP, 0, 2)


def _no_stamp(p):
    np.savez(p, index=np.arange(2), x=np.zeros(2))
    return load_chunk(p, NAMES, STAMP, 0, 2)


def _stamp_a_list(p):
    np.savez(p, __stamp__=np.array(json.dumps([1, 2])), index=np.arange(2))
    return load_chunk(p, NAMES, STAMP, 0, 2)


def _another_seed(p):
    return load_chunk(_good(p), NAMES, dict(STAMP, seed=2), 0, 2)


def _another_range(p):
    return load_chunk(_good(p), NAMES, STAMP, 2, 4)


def _missing_column(p):
    return load_chunk(_good(p), NAMES + ("y",), STAMP, 0, 2)


def _altered_content(p):
    with np.load(_good(p)) as z:
        meta = str(z["__stamp__"])
    np.savez(p, __stamp__=np.array(meta), index=np.arange(2), x=np.ones(2))  # the stamp of other values
    return load_chunk(p, NAMES, STAMP, 0, 2)


def _two_numbers_per_sample(p):
    return load_chunk(_good(p, x=np.zeros((2, 2))), NAMES, STAMP, 0, 2)


def _other_indices(p):
    return load_chunk(_good(p, index=(5, 6)), NAMES, STAMP, 0, 2)


def _not_a_zip(p):
    p.write_bytes(b"not a chunk file")
    return load_chunk(p, NAMES, STAMP, 0, 2)


def _truncated(p):
    data = _good(p).read_bytes()
    p.write_bytes(data[:100])
    return load_chunk(p, NAMES, STAMP, 0, 2)


@pytest.mark.parametrize("damage, reason", [
    pytest.param(_a_folder, "not a file", id="a-folder"),
    pytest.param(_zero_length, "empty (zero length)", id="zero-length"),
    pytest.param(_no_stamp, "no stamp (another format)", id="no-stamp"),
    pytest.param(_stamp_a_list, "its stamp is not a table", id="stamp-a-list"),
    pytest.param(_another_seed, "it belongs to another run (seed differs)", id="another-run"),
    pytest.param(_another_range, "its index range or row count does not match its name (its stamp: samples 0 "
                                 "to 2, 2 rows; its name: 2 to 4, 2 rows)", id="another-range"),
    pytest.param(_missing_column, "columns ['y'] are missing", id="missing-column"),
    pytest.param(_altered_content, "its checksum does not match its content", id="altered-content"),
    pytest.param(_two_numbers_per_sample, "its column 'x' holds (2, 2) values of float64, not one number per "
                                          "sample", id="two-numbers-per-sample"),
    pytest.param(_other_indices, "its sample indices are not its range", id="other-indices"),
    pytest.param(_not_a_zip, "unreadable (ValueError)", id="not-a-zip"),
    pytest.param(_truncated, "unreadable (BadZipFile)", id="truncated"),
])
def test_why_a_chunk_file_is_not_reused(tmp_path, damage, reason):
    cols, why = damage(tmp_path / CHUNK_NAME)
    assert cols is None
    assert why == reason


def test_an_intact_chunk_file_is_reused(tmp_path):
    cols, why = load_chunk(_good(tmp_path / CHUNK_NAME), NAMES, STAMP, 0, 2)
    assert why == ""
    assert cols["index"].tolist() == [0, 1]

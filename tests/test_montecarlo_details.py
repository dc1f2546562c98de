"""Details of the Monte Carlo runner and its chunk folders that no other fast test pins down, each against
the documented rule, a hand count or an independent run:

- the chunk folder: the refusal of a file in the way of the staging folder (its whole message), and the
  previous chunk folder kept hidden (``.chunks-old-*``) when it holds files supercav did not write;
- the problem: an explicit ``[montecarlo] nonlinear_dt`` is the first Runge-Kutta step of the runs;
- the nonlinear batch: a sample stopped at ``t = 0`` has no time to take fractions of (NaN), silently;
- the runner: a ``progress(done, n)`` callable told the running count and the total, the counts of a
  fresh run promoted over a previous one, and a run on a Dask scheduler equal bit for bit to the
  in-process run.
"""

from __future__ import annotations

import dataclasses
import warnings
from pathlib import Path

import numpy as np
import pytest

from supercav.io.config import loads_config
from supercav.jobs.montecarlo import nominal_controller, problem_from_config
from supercav.montecarlo.chunks import CHUNKS, STAGING, choose_folder, promote
from supercav.montecarlo.runner import run_montecarlo

ROOT = Path(__file__).resolve().parents[1]
DK_TEXT = (ROOT / "examples" / "dk2003_montecarlo.toml").read_text()


def _problem(text, nonlinear=False):
    cfg = loads_config(text)
    return problem_from_config(cfg, nominal_controller(cfg, None), nonlinear=nonlinear)


@pytest.fixture(scope="module")
def dk_linear():
    """The shipped dk2003 Monte Carlo problem, linear analysis only (a few ms per sample)."""
    return _problem(DK_TEXT)


def _same(a, b):
    """Bit-for-bit equality of two columns (NaN equal to NaN)."""
    a, b = np.asarray(a), np.asarray(b)
    if a.dtype.kind == "f":
        b = np.asarray(b, dtype=float)
        return a.shape == b.shape and np.array_equal(a.view(np.int64), b.view(np.int64))
    return a.shape == b.shape and a.tolist() == b.tolist()


# -- the chunk folder -------------------------------------------------------------------------------------

def test_a_file_in_the_way_of_the_staging_folder_is_refused(tmp_path):
    staging = tmp_path / STAGING
    staging.write_text("not ours")
    with pytest.raises(ValueError) as err:
        choose_folder(tmp_path, {}, False)
    assert str(err.value) == (f"{staging} is in the way of the chunk files: it is a file, and supercav "
                              "did not write it; remove it or use another --out")
    assert staging.read_text() == "not ours"   # left as it was


def test_previous_chunks_with_foreign_files_are_kept_hidden(tmp_path):
    old_chunks = tmp_path / CHUNKS
    old_chunks.mkdir()
    (old_chunks / "notes.txt").write_text("a user's file")
    (old_chunks / "manifest.json").write_text("{}")   # supercav's: removed
    staging = tmp_path / STAGING
    staging.mkdir()
    (staging / "manifest.json").write_text('{"new": 1}')
    with pytest.warns(UserWarning) as rec:
        final = promote(staging)
    assert final == old_chunks and (final / "manifest.json").read_text() == '{"new": 1}'
    kept = [p for p in tmp_path.iterdir() if p.name not in (CHUNKS,)]
    assert len(kept) == 1
    # the docstring's rule: a folder holding others is kept, hidden: a dot name, ".chunks-old-" + a suffix
    assert kept[0].name.startswith(".chunks-old-")
    assert sorted(p.name for p in kept[0].iterdir()) == ["notes.txt"]
    assert [str(w.message) for w in rec] == [f"the previous chunk folder holds files that supercav did not "
                                             f"write (notes.txt): kept in {kept[0]}"]


# -- the problem and the nonlinear batch ----------------------------------------------------------------

def test_explicit_nonlinear_dt_is_the_first_step():
    # 1.23 ms, well below the default (|lambda| dt = 0.25 on the fastest closed-loop pole) and t_end = 0.1 s:
    # a given step is taken in equal steps that divide the run (supercav.runs.choose_step): 0.1 s / 82
    text = DK_TEXT.replace("nonlinear_t_end = 1.0", "nonlinear_t_end = 0.1\nnonlinear_dt = 0.00123")
    prob = _problem(text, nonlinear=True)
    assert prob.settings.nonlinear_dt == 0.00123
    assert prob.nonlinear.dt == 0.1 / 82 and 0.1 / 82 <= 0.00123 < 0.1 / 81
    assert np.allclose(np.diff(prob.nonlinear.nodes), 0.1 / 82, rtol=1e-12, atol=0)
    default = _problem(DK_TEXT.replace("nonlinear_t_end = 1.0", "nonlinear_t_end = 0.1"), nonlinear=True)
    assert default.nonlinear.dt != 0.00123   # the default step differs: the setting is what was used


def test_sample_stopped_at_start_has_nan_fractions_without_warnings():
    from supercav.eom import PitchModel
    from supercav.montecarlo.nonlinear import run_batch
    from supercav.trimming import trim

    prob = _problem(DK_TEXT.replace("nonlinear_t_end = 1.0", "nonlinear_t_end = 0.01"), nonlinear=True)
    op = dataclasses.replace(prob.op, speed=np.full(2, prob.op.speed))
    tp = trim(PitchModel(prob.vehicle, op))
    # w = 100 m/s is beyond the divergence bound 0.2 u0 = 15 m/s of w: both runs stop at t = 0, so the
    # fractions of the time reached are 0 / 0, undefined (NaN), and numpy must not warn about them
    spec = dataclasses.replace(prob.nonlinear, disturbance=(("w", 100.0),))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        cols = run_batch(tp.model, tp.x, tp.u, prob.controller, spec)
    assert cols["nl_diverged"].tolist() == [True, True]
    assert cols["nl_t_end_s"].tolist() == [0.0, 0.0]
    assert np.isnan(cols["nl_contact_fraction"]).all() and np.isnan(cols["nl_saturated_fraction"]).all()


# -- the runner -------------------------------------------------------------------------------------------

def test_progress_callable_is_told_done_and_total(dk_linear):
    calls = []
    run_montecarlo(dk_linear, 5, 3, chunk_size=2, progress=lambda done, n: calls.append((done, n)))
    # chunks [0, 2), [2, 4), [4, 5): the running count after each, and the total n = 5
    assert calls == [(2, 5), (4, 5), (5, 5)]


def test_fresh_run_over_a_previous_one_reports_its_counts(dk_linear, tmp_path):
    out = tmp_path / "run"
    first = run_montecarlo(dk_linear, 4, 1, chunk_size=2, out=out)
    assert first.folder == out / CHUNKS and (first.computed, first.reused) == (2, 0)
    # a fresh run of another seed into the same folder: written into the staging folder, then promoted
    second = run_montecarlo(dk_linear, 4, 2, chunk_size=2, out=out)
    assert second.folder == out / CHUNKS
    assert (second.n, second.seed, second.chunk_size) == (4, 2, 2)
    assert (second.computed, second.reused, second.recomputed) == (2, 0, ())   # 4 samples in chunks of 2
    assert isinstance(second.elapsed_s, float) and second.elapsed_s > 0
    assert not (out / STAGING).exists()


@pytest.mark.distributed
def test_run_on_a_dask_scheduler_equals_the_in_process_run(dk_linear):
    distributed = pytest.importorskip("distributed")
    ref = run_montecarlo(dk_linear, 3, 7, chunk_size=2)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")   # dask's own notices (ports, resources) are not under test
        with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False,
                                      dashboard_address=None) as cluster:
            res = run_montecarlo(dk_linear, 3, 7, chunk_size=2, scheduler=cluster.scheduler_address)
    assert res.computed == 2
    for c, col in ref.columns.items():
        assert _same(col, res.columns[c]), c

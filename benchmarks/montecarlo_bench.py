"""Monte Carlo benchmark: the batched evaluator against the loops a user writes, in one process.

The same N samples of examples/<config>_montecarlo.toml are analysed (trim, analytic linearization,
closed-loop poles of the fixed nominal controller, step response of ``step_input`` on ``step_output``):

(a) this package: ``run_montecarlo`` in process (chunks of 1000), exact step metrics;
(b) the python-control user's loop, per sample: this package's scalar ``trim`` + ``linearize``, then
    ``control.ss`` + ``control.step_response`` on 200 points + ``numpy.linalg.eigvals`` (no metrics);
    timed on the first ``--baseline-n`` samples and scaled to N (a loop's time is proportional to N);
(c) the plain scipy loop per sample: scalar ``trim`` + ``linearize`` + ``eigvals`` + the matrix
    exponential at each of ``step_samples`` times and the sampled step metrics of ``step_info``;
(d) this package's evaluator one sample at a time (``evaluate_sample``, N = 1 through the same code);
(e) with ``--dask-n M``: M samples in process and on a dask LocalCluster of ``--workers`` processes;
(f) with ``--million``: 1,000,000 samples in process into an output folder (streamed chunk by chunk),
    with the peak resident set size.

Agreement: largest relative difference of the poles' abscissa and the DC gain between (a) and (c).
Run: ``OPENBLAS_NUM_THREADS=1 python benchmarks/montecarlo_bench.py --config paper --n 10000``.
(The nonlinear runs are measured by ``benchmarks/nonlinear_bench.py``.)
"""

from __future__ import annotations

import argparse
import os
import resource
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import scipy.linalg as sla

from supercav.eom import PitchModel
from supercav.io.loading import load_problem
from supercav.linearization import linearize
from supercav.montecarlo import Progress, evaluate_sample, run_montecarlo
from supercav.simulate.metrics import step_info
from supercav.trimming import trim
from supercav.uncertainty import apply_values, sample_values

ROOT = Path(__file__).resolve().parents[1]


def _quiet(n):
    return Progress(n, enabled=False)


def _closed(prob, lm):
    names = lm.state_names
    ia = [names.index(s) for s in prob.analysis_states]
    Acl = (lm.A - lm.B @ prob.controller.K)[np.ix_(ia, ia)]
    j = ("delta_c", "delta_f").index(prob.settings.step_input)
    o = prob.analysis_states.index(prob.settings.step_output)
    return Acl, lm.B[ia][:, j], o


def _first_steps(prob, values):
    """What both loops do first for one sample: scalar trim and linearization, the closed loop and its
    poles; None for an invalid sample."""
    try:
        v, op = apply_values(prob.vehicle, prob.op, values)
        lm = linearize(trim(PitchModel(v, op)))
    except ValueError:
        return None
    Acl, b, o = _closed(prob, lm)
    poles = np.linalg.eigvals(Acl)
    return Acl, b, o, poles, {"abscissa": float(poles.real.max())}


def python_control_loop(prob, values):
    """(b) The python-control user's loop for one sample; None for an invalid one."""
    import control

    first = _first_steps(prob, values)
    if first is None:
        return None
    Acl, b, o, poles, out = first
    if out["abscissa"] < 0:
        C = np.zeros((1, Acl.shape[0]))
        C[0, o] = 1.0
        T = np.linspace(0.0, 10.0 / np.min(np.abs(poles.real)), 200)
        resp = control.step_response(control.ss(Acl, b[:, None], C, np.zeros((1, 1))), T=T)
        out["y_end"] = float(np.asarray(resp.outputs).reshape(-1)[-1])
    return out


def scipy_loop(prob, values):
    """(c) The plain scipy loop for one sample: expm at every time sample, the sampled metrics."""
    first = _first_steps(prob, values)
    if first is None:
        return None
    Acl, b, o, poles, out = first
    if out["abscissa"] < 0:
        n = Acl.shape[0]
        M = np.zeros((n + 1, n + 1))
        M[:n, :n], M[:n, n] = Acl, b
        t = np.linspace(0.0, 10.0 / np.min(np.abs(poles.real)), prob.settings.step_samples)
        y = np.array([sla.expm(M * ti)[o, n] for ti in t])
        dc = float(-np.linalg.solve(Acl, b)[o])
        m = step_info(t, y, dc)
        out.update(dc_gain=dc, rise_time_s=m.rise_time)
    return out


def _agreement(cols, recs, key):
    worst = 0.0
    for i, rec in enumerate(recs):
        if rec is None or rec.get(key) is None or not np.isfinite(cols[key][i]):
            continue
        worst = max(worst, abs(rec[key] - cols[key][i]) / max(abs(rec[key]), 1e-300))
    return worst


def _timed_loop(fn, prob, per):
    t0 = time.perf_counter()
    recs = [fn(prob, v) for v in per]
    return (time.perf_counter() - t0) / len(per), recs


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", default="paper", help="paper or dk2003 (examples/<name>_montecarlo.toml) or a path")
    ap.add_argument("--n", type=int, default=10000)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--baseline-n", type=int, default=300, dest="baseline_n")
    ap.add_argument("--dask-n", type=int, default=0, dest="dask_n")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--million", action="store_true", help="also 1,000,000 samples streamed to a folder")
    a = ap.parse_args(argv)
    path = Path(a.config) if a.config.endswith(".toml") else ROOT / "examples" / f"{a.config}_montecarlo.toml"
    _, prob = load_problem(path)
    print(f"config {path.name}: {len(prob.uncertainty.paths)} uncertain parameters, controller "
          f"{prob.controller.name}, analysis states {prob.analysis_states}, {prob.settings.step_samples} bracketing "
          f"step samples; N = {a.n}; {os.cpu_count()} CPUs, numpy {np.__version__}")
    run_montecarlo(prob, 2000, a.seed, progress=_quiet(2000))  # warm-up (imports, caches)
    ta = np.inf
    for _ in range(3):
        t0 = time.perf_counter()
        res = run_montecarlo(prob, a.n, a.seed, chunk_size=1000, progress=_quiet(a.n))
        ta = min(ta, time.perf_counter() - t0)
    cols = res.columns
    per_a = ta / a.n
    print(f"(a) this package, batched         : {ta:8.3f} s for {a.n} samples ({per_a * 1e6:7.1f} us/sample); "
          f"valid {int(cols['valid'].sum())}, stable {int(cols['stable'].sum())}  [best of 3]")
    m = min(a.baseline_n, a.n)
    vals = sample_values(prob.uncertainty, a.seed, 0, m)
    per = [{p: vals[p][i] for p in prob.uncertainty.paths} for i in range(m)]
    try:
        import control
    except ImportError:
        print("(b) python-control               : not installed (pip install 'supercav[control]')")
    else:
        tb, _ = _timed_loop(python_control_loop, prob, per)
        print(f"(b) python-control {control.__version__:<8s} loop   : {tb * a.n:8.3f} s for {a.n} samples "
              f"({tb * 1e6:7.1f} us/sample, measured on {m}); ratio (b)/(a) = {tb / per_a:,.1f}")
    tc, recs = _timed_loop(scipy_loop, prob, per)
    print(f"(c) scipy loop (expm x {prob.settings.step_samples})      : {tc * a.n:8.3f} s for {a.n} samples "
          f"({tc * 1e6:7.1f} us/sample, measured on {m}); ratio (c)/(a) = {tc / per_a:,.1f}")
    print(f"    agreement (a) vs (c), max rel. diff: abscissa {_agreement(cols, recs, 'abscissa'):.1e}, "
          f"dc_gain {_agreement(cols, recs, 'dc_gain'):.1e}, rise_time_s {_agreement(cols, recs, 'rise_time_s'):.1e} "
          f"(sampled metrics on {prob.settings.step_samples} points against exact ones)")
    td, _ = _timed_loop(lambda p, v: evaluate_sample(p, v), prob, per)
    print(f"(d) this package, one at a time   : {td * a.n:8.3f} s for {a.n} samples ({td * 1e6:7.1f} us/sample); "
          f"ratio (d)/(a) = {td / per_a:,.1f}")
    if a.dask_n:
        try:
            from distributed import LocalCluster
        except ImportError:
            print("(e) dask: not installed (pip install 'supercav[distributed]')")
        else:
            t0 = time.perf_counter()
            r1 = run_montecarlo(prob, a.dask_n, a.seed, chunk_size=5000, progress=_quiet(a.dask_n))
            t1 = time.perf_counter() - t0
            with LocalCluster(n_workers=a.workers, threads_per_worker=1, processes=True,
                              dashboard_address=None) as cluster:
                t0 = time.perf_counter()
                r3 = run_montecarlo(prob, a.dask_n, a.seed, chunk_size=5000, scheduler=cluster.scheduler_address,
                                    progress=_quiet(a.dask_n))
                t3 = time.perf_counter() - t0
            same = all(np.array_equal(np.asarray(r1.columns[c]).astype(str), np.asarray(r3.columns[c]).astype(str))
                       for c in r1.columns)
            print(f"(e) N = {a.dask_n}: in process {t1:.2f} s; on a running dask LocalCluster of {a.workers} workers "
                  f"{t3:.2f} s (speedup {t1 / t3:.2f}); identical: {same}")
    if a.million:
        with tempfile.TemporaryDirectory() as tmp:
            rss0 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
            t0 = time.perf_counter()
            r = run_montecarlo(prob, 1_000_000, a.seed, out=tmp, chunk_size=1000, keep_columns=False,
                               progress=_quiet(1_000_000))
            t1 = time.perf_counter() - t0
            rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
            print(f"(f) 1,000,000 samples streamed to a folder: {t1:.1f} s ({t1:.0f} us per 1000 samples), "
                  f"{r.computed} chunks; peak RSS {rss:.0f} MiB (before the run: {rss0:.0f} MiB)")
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"max resident set size of this process: {rss:.0f} MiB")
    return 0


if __name__ == "__main__":
    sys.exit(main())

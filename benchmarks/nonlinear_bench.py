"""Nonlinear Monte Carlo benchmark: the batched closed-loop runs against per-sample solve_ivp loops.

The same N samples of examples/<config>_montecarlo.toml run the ``--nonlinear`` closed loop (each
sample from its trim with the configured disturbance, deflection limits, lags):

(a) this package: ``run_montecarlo`` with the nonlinear runs, batched RK4 on the nodes of the run
    (the linear analysis included), and the linear analysis alone, so the nonlinear part by difference;
(b) a loop of :func:`scipy.integrate.solve_ivp` per sample on the scalar ``PitchModel.rhs``
    (``tests/oracles.py``, which shares no code with the batched integrator): RK45 at rtol 1e-6 and
    1e-8, LSODA at 1e-6; timed on the first ``--baseline-n`` samples and scaled to N.

Accuracy: every run against DOP853 at rtol 1e-11 on the same nodes (the peak pitch-rate deviation and
the final heave-rate deviation).  solve_ivp does not locate the planing-contact switching; the batched
integrator does (``locate_kinks``).
Run: ``OPENBLAS_NUM_THREADS=1 python benchmarks/nonlinear_bench.py --config dk2003 --n 1000``.
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import resource
import sys
import time
from pathlib import Path

import numpy as np

from supercav.io.loading import load_problem
from supercav.montecarlo import Progress, run_montecarlo
from supercav.uncertainty import sample_values

ROOT = Path(__file__).resolve().parents[1]


def _oracle():
    spec = importlib.util.spec_from_file_location("supercav_oracles", ROOT / "tests" / "oracles.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod.solve_ivp_sample


def _quiet(n):
    return Progress(n, enabled=False)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", default="dk2003", help="paper or dk2003 (examples/<name>_montecarlo.toml) or a path")
    ap.add_argument("--n", type=int, default=1000)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--baseline-n", type=int, default=100, dest="baseline_n")
    a = ap.parse_args(argv)
    path = Path(a.config) if a.config.endswith(".toml") else ROOT / "examples" / f"{a.config}_montecarlo.toml"
    solve_ivp_sample = _oracle()
    _, prob = load_problem(path, nonlinear=True)
    _, lin = load_problem(path, nonlinear=False)  # the same samples, linear analysis only
    spec = prob.nonlinear
    N = a.n
    print(f"config {path.name}: {len(prob.uncertainty.paths)} uncertain parameters, controller "
          f"{prob.controller.name}; N = {N}; {os.cpu_count()} CPUs, numpy {np.__version__}")
    run_montecarlo(prob, 20, a.seed, progress=_quiet(20))  # warm-up (imports, caches)
    te = tlin = np.inf
    for _ in range(3):
        t0 = time.perf_counter()
        res = run_montecarlo(prob, N, a.seed, chunk_size=1000, progress=_quiet(N))
        te = min(te, time.perf_counter() - t0)
        t0 = time.perf_counter()
        run_montecarlo(lin, N, a.seed, chunk_size=1000, progress=_quiet(N))
        tlin = min(tlin, time.perf_counter() - t0)
    c = res.columns
    valid = c["valid"]
    limits = [None if L is None else round(float(np.degrees(L)), 3) for L in spec.deflection_limit]
    drawn = [p for p in prob.uncertainty.paths if p.startswith("actuators.")] or "none"
    print(f"(a) nonlinear {spec.t_end:g} s runs, disturbance {dict(spec.disturbance)}, limits {limits} deg "
          f"(nominal; drawn per sample: {drawn}), RK4 dt = {spec.dt:.3g} s growing to "
          f"{np.diff(spec.nodes).max():.3g} s, {spec.steps} steps: batched {te:.3f} s for {N} samples (linear "
          f"analysis included) [best of 3]; {int(valid.sum())} valid, "
          f"{int((c['nl_contact_fraction'][valid] > 0).sum())} with planing contact, "
          f"{int(c['nl_diverged'][valid].sum())} diverged; the linear analysis alone {tlin:.3f} s, so the "
          f"nonlinear runs {te - tlin:.3f} s ({(te - tlin) / N * 1e6:.0f} us/sample)")
    m = min(a.baseline_n, N)
    vals = sample_values(prob.uncertainty, a.seed, 0, m)
    per = [{p: vals[p][i] for p in prob.uncertainty.paths} for i in range(m)]
    truth = [solve_ivp_sample(prob, per[i], method="DOP853", rtol=1e-11, atol=1e-13) for i in range(m)]
    for method, rtol, atol in (("RK45", 1e-6, 1e-9), ("RK45", 1e-8, 1e-11), ("LSODA", 1e-6, 1e-9)):
        t0 = time.perf_counter()
        runs = [solve_ivp_sample(prob, per[i], method=method, rtol=rtol, atol=atol) for i in range(m)]
        tl = (time.perf_counter() - t0) / m * N
        err_l = max(abs(r["nl_max_dev_q"] - g["nl_max_dev_q"]) / g["nl_max_dev_q"] for r, g in zip(runs, truth) if g)
        print(f"(b) solve_ivp {method} rtol {rtol:g} loop: {tl:8.2f} s for {N} (measured on {m}); ratio "
              f"{tl / te:6.1f} ({tl / (te - tlin):6.1f} against the nonlinear runs alone); max rel. error of the "
              f"peak |dq| {err_l:.2e}")
    err_b = max(abs(c["nl_max_dev_q"][i] - g["nl_max_dev_q"]) / g["nl_max_dev_q"] for i, g in enumerate(truth) if g)
    err_f = max(abs(c["nl_final_dev_w"][i] - g["nl_final_dev_w"]) for i, g in enumerate(truth) if g)
    contact = [i for i, g in enumerate(truth) if g and c["nl_contact_fraction"][i] > 0]
    err_c = max((abs(c["nl_max_dev_q"][i] - truth[i]["nl_max_dev_q"]) / truth[i]["nl_max_dev_q"] for i in contact),
                default=float("nan"))
    print(f"    batched RK4 vs DOP853 (rtol 1e-11) on {m}: max rel. error of the peak |dq| {err_b:.2e} "
          f"({len(contact)} runs with contact: {err_c:.2e}); max |error| of the final dw {err_f:.2e} m/s")
    print("    (all errors against DOP853 at rtol 1e-11 on the same nodes; solve_ivp does not locate the contact "
          "switching)")
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"max resident set size of this process: {rss:.0f} MiB")
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""The Monte Carlo summary (summary.json) checked number by number against the sample table.

Every entry of :func:`supercav.montecarlo.summary.summarize` is recomputed here from ``res.columns`` with
plain numpy and scipy, by routes of its own: the Wilson intervals by :func:`scipy.stats.binomtest`, the
percentiles by linear interpolation on the sorted values written out, the means by ``math.fsum``, the
Spearman coefficients as the Pearson correlation of mid-ranks, the worst samples by a Python sort of the
valid rows, the invalid reasons by a tokenizer of their own, the nominal poles by a central-difference
linearization of the nominal trim.  The runs are small: the paper problem with its LQR (every valid sample
stable), the dk2003 problem with pole placement (stable and unstable samples: the step metrics are taken
over the stable ones) and a short --nonlinear dk2003 run (diverged and planing samples).
"""

from __future__ import annotations

import json
import math
import re

import numpy as np
import pytest
from scipy.stats import binomtest, norm, rankdata, spearmanr

from supercav.eom import PitchModel
from supercav.io.config import load_config
from supercav.linearization import linearize
from supercav.montecarlo.runner import run_montecarlo
from supercav.montecarlo.summary import summarize
from supercav.trimming import trim
from helpers import DK_UNC, EXAMPLES, PAPER_UNC, load_problem_text, mc_problem as _problem, quiet as _quiet

#: Metrics summarised (summary.py docstring: "percentiles, over the stable samples for the step metrics").
LINEAR_METRICS = ("abscissa", "damping", "wn_least_damped", "trim_delta_c", "trim_delta_f")
STEP_METRICS = ("dc_gain", "rise_time_s", "overshoot_pct", "undershoot_pct", "settling_time_s", "peak",
                "peak_time_s")
NONLINEAR_METRICS = ("nl_max_dev_w", "nl_max_dev_q", "nl_final_dev_w", "nl_contact_fraction",
                     "nl_saturated_fraction")
PCTS = (1, 5, 25, 50, 75, 95, 99)
TOP_KEYS = {"n_samples", "seed", "controller", "analysis_states", "step", "uncertainty", "nominal", "valid",
            "invalid", "stability", "metrics", "worst", "influence", "influence_by_outcome"}
N_WORST = 5  # "Number of worst samples listed" (summary.WORST, documented in summary.json)
Z = norm.ppf(0.975)


# -- the runs --------------------------------------------------------------------------------------

N = 300


@pytest.fixture(scope="module")
def paper_run():
    prob = _problem("paper", PAPER_UNC)  # rel_std 0.5 on the inertia: invalid samples
    res = run_montecarlo(prob, N, 11, chunk_size=70, progress=_quiet(N))
    return prob, res.columns, summarize(res.columns, prob, N, 11)


@pytest.fixture(scope="module")
def dk_run():
    prob = _problem("dk2003", DK_UNC, controller="place")  # some valid samples unstable, some invalid (sigma)
    res = run_montecarlo(prob, N, 11, chunk_size=70, progress=_quiet(N))
    return prob, res.columns, summarize(res.columns, prob, N, 11)


NL = 160


@pytest.fixture(scope="module")
def nl_run():
    text = (EXAMPLES / "dk2003_montecarlo.toml").read_text().replace("nonlinear_t_end = 1.0",
                                                                      "nonlinear_t_end = 0.1")  # fast
    prob = load_problem_text(text, nonlinear=True, controller="place")[1]  # place: most runs saturate and diverge
    res = run_montecarlo(prob, NL, 4, chunk_size=50, progress=_quiet(NL))
    return prob, res.columns, summarize(res.columns, prob, NL, 4)


# -- independent references --------------------------------------------------------------------------

def _wilson(k, n):
    """scipy's Wilson score interval (no continuity correction), 95 %."""
    ci = binomtest(int(k), int(n)).proportion_ci(confidence_level=0.95, method="wilson")
    return [float(ci.low), float(ci.high)]


def _check_wilson(got, k, n):
    ref = _wilson(k, n)
    # scipy's own algebra and z: rounding only
    assert got == pytest.approx(ref, abs=1e-12), (k, n)
    if k == 0:
        assert got[0] == 0.0  # the exact end (documented: no 1e-16 left by rounding)
    if k == n:
        assert got[1] == 1.0


def _percentile(sorted_x, p):
    """Linear interpolation between closest ranks (numpy's default 'linear' method, written out)."""
    h = (len(sorted_x) - 1) * p / 100.0
    lo = math.floor(h)
    hi = min(lo + 1, len(sorted_x) - 1)
    return sorted_x[lo] + (h - lo) * (sorted_x[hi] - sorted_x[lo])


def _check_pct(got, values, what):
    vals = sorted(float(v) for v in values if math.isfinite(v))
    if not vals:
        assert got is None, what
        return
    assert set(got) == {f"p{p}" for p in PCTS} | {"count", "min", "max", "mean"}, what
    assert got["count"] == len(vals) and got["min"] == vals[0] and got["max"] == vals[-1], what
    scale = max(abs(vals[0]), abs(vals[-1]))
    # another interpolation expression and summation order: rounding, relative to the column's scale
    tol = 1e-13 * scale
    assert got["mean"] == pytest.approx(math.fsum(vals) / len(vals), rel=1e-12, abs=tol), what
    for p in PCTS:
        assert got[f"p{p}"] == pytest.approx(_percentile(vals, p), rel=1e-12, abs=tol), (what, p)


def _spearman(x, y):
    """Spearman's rho as the Pearson correlation of mid-ranks, cross-checked with scipy.stats.spearmanr."""
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    ok = np.isfinite(x) & np.isfinite(y)
    x, y = x[ok], y[ok]
    n = int(ok.sum())
    if n < 4 or np.all(x == x[0]) or np.all(y == y[0]):
        return None, None, n
    rho = float(np.corrcoef(rankdata(x), rankdata(y))[0, 1])
    assert rho == pytest.approx(spearmanr(x, y).statistic, abs=1e-12)  # two routes: rounding only
    # Fisher z with the rank-coefficient standard error 1.06 / sqrt(n - 3) (Fieller, Hartley and Pearson 1957)
    half = Z * 1.06 / math.sqrt(n - 3)
    return rho, [math.tanh(math.atanh(rho) - half), math.tanh(math.atanh(rho) + half)], n


def _check_ranking(ranking, cols, paths, target, over_all):
    valid = np.asarray(cols["valid"], dtype=bool)
    rows = np.ones(len(valid), dtype=bool) if over_all else valid
    y = np.asarray(cols[target], dtype=float)[rows]
    assert sorted(d["parameter"] for d in ranking) == sorted(paths)
    ref = {p: _spearman(np.asarray(cols[p], dtype=float)[rows], y) for p in paths}
    for d in ranking:
        rho, ci, n = ref[d["parameter"]]
        assert d["outcome"] == target and d["n"] == n, d
        if rho is None:
            assert d["spearman"] is None and d["ci95"] is None, d
        else:
            # mid-rank Pearson vs spearmanr, and the same Fisher z: rounding only
            assert d["spearman"] == pytest.approx(rho, abs=1e-12), d
            assert d["ci95"] == pytest.approx(ci, abs=1e-12), d
    # ranked by |rho|, the undefined ones last
    mags = [abs(ref[d["parameter"]][0]) if ref[d["parameter"]][0] is not None else -1.0 for d in ranking]
    assert all(a >= b - 1e-12 for a, b in zip(mags, mags[1:])), (target, mags)  # ties: rounding
    return ref


_SPLIT = re.compile(r"(\s+|[()\[\],;:=])")


def _numbers(reason):
    """The reason's tokens that parse as numbers (split on spaces and punctuation: a tokenizer of its own)."""
    out = []
    for tok in _SPLIT.split(reason):
        try:
            out.append(float(tok))
        except ValueError:
            pass
    return out


def _words(reason):
    return tuple("#" if _isnum(t) else t for t in _SPLIT.split(reason))


def _isnum(tok):
    try:
        float(tok)
        return True
    except ValueError:
        return False


def _check_invalid(inv, cols, n):
    valid = np.asarray(cols["valid"], dtype=bool)
    reasons = [str(r) for r in np.asarray(cols["reason"])[~valid]]
    assert inv["count"] == n - int(valid.sum()) == len(reasons)
    assert all(np.asarray(cols["reason"])[valid] == "")  # a valid sample has no reason
    kinds = {}
    for r in reasons:
        kinds.setdefault(_words(r), []).append(r)
    groups = inv["groups"]
    assert len(groups) == len(kinds) and sum(g["count"] for g in groups) == len(reasons)
    assert inv["by_reason"] == {g["reason"]: g["count"] for g in groups}
    counts = [g["count"] for g in groups]
    assert counts == sorted(counts, reverse=True)  # the most frequent kind first
    for g in groups:
        members = kinds[_words(g["example"])]
        assert g["example"] in members and g["count"] == len(members), g
        # the text: each number as written when the same in every member, else its range min-max over them
        nums = np.array([_numbers(r) for r in members])
        toks = _SPLIT.split(g["example"])
        k = 0
        for i, t in enumerate(toks):
            if _isnum(t):
                lo, hi = nums[:, k].min(), nums[:, k].max()
                if lo != hi:
                    toks[i] = f"{lo:.4g}{'-' if lo >= 0 else ' to '}{hi:.4g}"
                k += 1
        assert g["reason"] == "".join(toks), g


def _check_worst(worst, cols, paths):
    valid = np.asarray(cols["valid"], dtype=bool)
    stable = np.asarray(cols["stable"], dtype=bool)
    absc = np.asarray(cols["abscissa"], dtype=float)
    index = np.asarray(cols["index"])
    assert np.array_equal(index, np.arange(len(index)))  # the row is the sample: index checks the row
    # the worst: the valid samples of largest abscissa (least stable first), ties by sample index
    rows = sorted(np.flatnonzero(valid).tolist(), key=lambda i: (-absc[i], i))[:N_WORST]
    assert len(worst) == len(rows)
    for w, i in zip(worst, rows):
        assert w["index"] == int(index[i])
        assert w["stable"] == bool(stable[i])
        assert w["abscissa_rad_s"] == float(absc[i])
        assert w["damping"] == float(cols["damping"][i])
        assert w["parameters"] == {p: float(cols[p][i]) for p in paths}, w["index"]
    return rows


def _nominal_closed_loop_poles(prob):
    """Poles of the nominal closed loop on the analysis states: central-difference Jacobian of the trim."""
    lm = linearize(trim(PitchModel(prob.vehicle, prob.op)), method="numeric")
    ia = [lm.state_names.index(s) for s in prob.analysis_states]
    K = np.asarray(prob.controller.K)
    return np.linalg.eigvals((lm.A - lm.B @ K)[np.ix_(ia, ia)])


def _nominal_from_config(cfg, path):
    head, attr = path.split(".")
    return getattr(cfg.op if head == "operating_point" else getattr(cfg.vehicle, head), attr)


def _check_summary(s, prob, cols, n, seed):
    paths = prob.uncertainty.paths
    valid = np.asarray(cols["valid"], dtype=bool)
    stable = np.asarray(cols["stable"], dtype=bool) & valid
    nv, ns = int(valid.sum()), int(stable.sum())
    assert s["n_samples"] == n == len(valid) and s["seed"] == seed and s["valid"] == nv
    _check_invalid(s["invalid"], cols, n)
    st = s["stability"]
    assert st["stable"] == ns and st["interval"] == "Wilson score, 95 %"
    assert st["probability_all"] == ns / n and st["probability_given_valid"] == (ns / nv if nv else None)
    _check_wilson(st["ci95_all"], ns, n)
    if nv:
        _check_wilson(st["ci95_given_valid"], ns, nv)
    else:
        assert st["ci95_given_valid"] is None
    assert set(s["metrics"]) == set(LINEAR_METRICS + STEP_METRICS)
    for m in LINEAR_METRICS:
        _check_pct(s["metrics"][m], np.asarray(cols[m], dtype=float)[valid], m)
    for m in STEP_METRICS:
        _check_pct(s["metrics"][m], np.asarray(cols[m], dtype=float)[stable], m)
    _check_worst(s["worst"], cols, paths)
    inf = s["influence_by_outcome"]
    expect = {"abscissa": False, "valid": True} | ({"nl_diverged": False, "nl_max_dev_q": False}
                                                  if prob.nonlinear is not None else {})
    assert set(inf) == set(expect)
    for target, over_all in expect.items():
        assert "Spearman" in inf[target]["metric"] and "1.06" in inf[target]["metric"]
        assert inf[target]["over"].endswith("all samples" if over_all else "valid samples"), inf[target]["over"]
        _check_ranking(inf[target]["ranking"], cols, paths, target, over_all)
    assert s["influence"] == inf["abscissa"]["ranking"]
    json.dumps(s, allow_nan=False)  # summary.json is strict JSON


def _check_problem_entries(s, prob, cfg, unc_ref):
    """controller, states, step, uncertainty and nominal entries against the configuration and a linearization."""
    c = s["controller"]
    K = np.asarray(prob.controller.K)
    assert np.array_equal(np.array(c["K"]), K) and c["state_names"] == list(prob.controller.state_names)
    assert c["feedback_states"] == list(prob.controller.feedback_states) == s["analysis_states"]
    poles = np.array([complex(*p) for p in c["nominal_poles"]])
    ref = _nominal_closed_loop_poles(prob)
    assert len(poles) == len(prob.analysis_states)
    # central differences: ~1e-7 relative to the Jacobian's scale, hence to the largest pole
    assert np.allclose(np.sort_complex(poles), np.sort_complex(ref), rtol=0, atol=1e-6 * np.max(np.abs(ref)))
    assert s["nominal"] == pytest.approx({p: _nominal_from_config(cfg, p) for p in prob.uncertainty.paths},
                                         rel=1e-15)  # the config's numbers (the mass may be derived: rounding)
    assert set(s["uncertainty"]) == set(unc_ref)
    for p, ref_d in unc_ref.items():
        got = s["uncertainty"][p]
        assert set(got) == set(ref_d), p
        assert got["distribution"] == ref_d["distribution"]
        # the spread from the TOML form (rel_std x nominal, high - low, ...): rounding only
        assert {k: v for k, v in got.items() if k != "distribution"} == pytest.approx(
            {k: v for k, v in ref_d.items() if k != "distribution"}, rel=1e-12), p


def _paper_uncertainty(nom):
    return {
        "operating_point.speed": {"distribution": "norm", "loc": nom["operating_point.speed"],
                                  "scale": 0.05 * nom["operating_point.speed"]},
        "operating_point.sigma": {"distribution": "uniform", "loc": 0.017, "scale": 0.023 - 0.017},
        "cavitator.drag_coefficient": {"distribution": "norm", "loc": nom["cavitator.drag_coefficient"],
                                       "scale": 0.1 * nom["cavitator.drag_coefficient"], "low": 0.6, "high": 1.0},
        "mass.mass": {"distribution": "lognorm", "s": 0.1, "loc": 0.0, "scale": nom["mass.mass"]},  # median nominal
        "mass.pitch_inertia": {"distribution": "norm", "loc": nom["mass.pitch_inertia"],
                               "scale": 0.5 * nom["mass.pitch_inertia"]},
        "fins.span": {"distribution": "norm", "loc": nom["fins.span"], "scale": 0.05 * nom["fins.span"]},
    }


def _dk_uncertainty(nom):
    cg = nom["mass.cg_station"]
    return {
        "operating_point.speed": {"distribution": "norm", "loc": nom["operating_point.speed"],
                                  "scale": 0.1 * nom["operating_point.speed"]},
        "operating_point.sigma": {"distribution": "norm", "loc": 0.03, "scale": 0.01, "low": 0.005, "high": 0.06},
        "fins.effectiveness": {"distribution": "norm", "loc": nom["fins.effectiveness"],
                               "scale": 0.3 * nom["fins.effectiveness"]},
        "mass.cg_station": {"distribution": "uniform", "loc": 0.95 * cg, "scale": 0.1 * cg},
    }


# -- the tests ------------------------------------------------------------------------------------------

def test_paper_summary_number_by_number(paper_run):
    prob, cols, s = paper_run
    valid = np.asarray(cols["valid"], dtype=bool)
    assert 0 < (~valid).sum() < N // 10  # the invalid path is exercised (negative inertia draws)
    assert set(s) == TOP_KEYS  # every entry is checked below: a new one must be added here
    _check_summary(s, prob, cols, N, 11)
    cfg = load_config(EXAMPLES / "paper.toml")
    _check_problem_entries(s, prob, cfg, _paper_uncertainty({p: _nominal_from_config(cfg, p)
                                                            for p in prob.uncertainty.paths}))
    assert s["step"] == {"input": "delta_c", "output": "w"}  # MonteCarloSettings' defaults (none given)
    # the drawn values honour the described distributions' bounds
    assert np.all((cols["operating_point.sigma"] >= 0.017) & (cols["operating_point.sigma"] <= 0.023))
    assert np.all((cols["cavitator.drag_coefficient"] >= 0.6) & (cols["cavitator.drag_coefficient"] <= 1.0))


def test_dk2003_summary_number_by_number(dk_run):
    prob, cols, s = dk_run
    valid = np.asarray(cols["valid"], dtype=bool)
    stable = np.asarray(cols["stable"], dtype=bool) & valid
    # the run exercises every selection: invalid samples, valid unstable ones, stable ones
    assert (~valid).sum() > 10 and 10 < (valid & ~stable).sum() < valid.sum() - 10
    # the step metrics of an unstable sample are not in the table: stable vs valid selection is visible
    assert np.isnan(cols["rise_time_s"][valid & ~stable]).all()
    assert not np.array_equal(cols["abscissa"][valid], cols["abscissa"][stable])
    assert not s["worst"][0]["stable"]  # the worst samples are unstable ones
    assert set(s) == TOP_KEYS
    _check_summary(s, prob, cols, N, 11)
    cfg = load_config(EXAMPLES / "dk2003.toml")
    _check_problem_entries(s, prob, cfg, _dk_uncertainty({p: _nominal_from_config(cfg, p)
                                                         for p in prob.uncertainty.paths}))
    # several invalid kinds (the cavity too short, the hull wetted, a negative fin effectiveness)
    assert len(s["invalid"]["groups"]) >= 2


def test_nonlinear_summary_number_by_number(nl_run):
    prob, cols, s = nl_run
    valid = np.asarray(cols["valid"], dtype=bool)
    div = np.asarray(cols["nl_diverged"], dtype=bool) & valid
    contact = (np.asarray(cols["nl_contact_fraction"], dtype=float) > 0) & valid
    nv = int(valid.sum())
    assert 0 < div.sum() < nv and 0 < contact.sum() < nv  # both outcomes present
    assert set(s) == TOP_KEYS | {"nonlinear"}
    _check_summary(s, prob, cols, NL, 4)
    nl = s["nonlinear"]
    assert set(nl) == {"t_end_s", "dt_s", "grid", "disturbance", "deflection_limit_rad", "runs", "diverged",
                       "probability_diverged", "ci95_diverged", "with_contact", "metrics"}
    # the planing model's grid, its number of steps and why (supercav.runs.StepChoice.grid_text)
    steps = len(prob.nonlinear.nodes) - 1
    assert nl["grid"].startswith(f"{steps} steps from ") and nl["grid"].endswith(
        "with a planing model at most 2 times (each contact re-excites the contact dynamics)")
    assert nl["t_end_s"] == 0.1  # the configuration's (edited) nonlinear_t_end
    assert nl["disturbance"] == {"w": 1.0}  # [simulation] initial_w = 1.0
    # [actuators] deflection_limit_deg = 20 for both inputs
    assert nl["deflection_limit_rad"] == pytest.approx([math.radians(20.0)] * 2, rel=1e-15)  # deg -> rad rounding
    assert nl["dt_s"] == prob.nonlinear.dt
    assert nl["runs"] == nv and nl["diverged"] == int(div.sum()) and nl["with_contact"] == int(contact.sum())
    assert nl["probability_diverged"] == div.sum() / nv
    _check_wilson(nl["ci95_diverged"], int(div.sum()), nv)
    assert set(nl["metrics"]) == set(NONLINEAR_METRICS)
    for m in NONLINEAR_METRICS:
        _check_pct(nl["metrics"][m], np.asarray(cols[m], dtype=float)[valid], m)


def test_summary_of_a_table_on_disk_is_the_same(dk_run, tmp_path):
    # keep_columns=False: the columns are read back from the chunk files and the reasons counted chunk by chunk
    prob, _, s = dk_run
    res = run_montecarlo(prob, N, 11, out=tmp_path, chunk_size=70, progress=_quiet(N), keep_columns=False)
    assert not isinstance(res.columns, dict)
    assert json.loads(json.dumps(summarize(res.columns, prob, N, 11))) == json.loads(json.dumps(s))


def test_summary_with_few_or_no_valid_samples(dk_run):
    prob, cols, _ = dk_run
    n = 40
    few = {c: np.array(v[:n], copy=True) for c, v in cols.items()}
    keep = np.flatnonzero(few["valid"])[:3]  # three valid samples: fewer than the worst list holds
    drop = np.setdiff1d(np.arange(n), keep)
    few["valid"][drop] = False
    few["reason"][drop] = [f"made invalid (sample {i})" for i in drop]
    s = summarize(few, prob, n, 11)
    assert s["valid"] == 3 and len(s["worst"]) == 3
    _check_summary(s, prob, few, n, 11)
    assert list(s["invalid"]["by_reason"].values()) == [n - 3]  # one kind, its numbers a range
    none = dict(few, valid=np.zeros(n, dtype=bool))
    none["reason"] = np.array(["made invalid (sample 1)"] * n, dtype=object)
    s0 = summarize(none, prob, n, 11)
    assert s0["valid"] == 0 and s0["worst"] == [] and all(v is None for v in s0["metrics"].values())
    assert s0["stability"]["probability_given_valid"] is None and s0["stability"]["ci95_given_valid"] is None
    assert s0["invalid"]["by_reason"] == {"made invalid (sample 1)": n}
    _check_summary(s0, prob, none, n, 11)

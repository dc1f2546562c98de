"""Fuzzing the command line: mutated example configurations through every command, in process.

A seeded mutator takes a configuration of ``examples/`` and changes it the way a hostile or careless user
would (numbers replaced by 0, -1, NaN, inf, 1e300, -1e300, huge integers, strings, booleans, tables;
values nested 1000 deep; keys deleted, duplicated or added; sections removed; the text truncated or not
UTF-8), then runs ``analyze``, ``identify``, ``simulate`` (short ``--t-end``), ``schedule`` (a 2 x 2 grid)
or ``montecarlo`` (a few samples) on it through :func:`supercav.io.cli.main`.  Every run must end with
exit code 0 or 2 (never a traceback or an internal error), a failure on one line of stderr, and a success
with finite numbers and no placeholder (``#``, ``nan``, ``inf``) in what it printed and wrote; the
valid samples of a Monte Carlo table must be finite.

CI runs :data:`CI_MUTANTS` mutants (well under a minute); ``SUPERCAV_FUZZ=N`` runs N (each seed its own
mutant, so a failure is reproduced by its seed alone).
"""

from __future__ import annotations

import json
import math
import os
import re
import tomllib
from pathlib import Path

import numpy as np
import pytest

from helpers import check_outputs, run


#: End-to-end through the command line, subprocesses or the shipped examples: the fast set is -m 'not slow'.
pytestmark = pytest.mark.slow

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = {p.stem: p.read_text(encoding="utf-8") for p in sorted((ROOT / "examples").glob("*.toml"))}
#: Mutants run by CI (each a few milliseconds when refused, about a second when it runs).
CI_MUTANTS = 40
N_MUTANTS = int(os.environ.get("SUPERCAV_FUZZ", CI_MUTANTS))

HOSTILE = [0, 0.0, -1, -1.0, math.nan, math.inf, -math.inf, 1e300, -1e300, 1e-300, 10**30, 2**63, -(2**63),
           "x", "", True, [], {}, [1.0, "x"], {"a": 1}]


# -- a TOML writer for mutated data (inf, nan, huge integers, mixed arrays) ------------------------------------

def _key(k: str) -> str:
    return k if re.fullmatch(r"[A-Za-z0-9_-]+", k) else json.dumps(k)


def _value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return "nan" if math.isnan(v) else ("inf" if v > 0 else "-inf") if math.isinf(v) else repr(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, list):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{_key(k)} = {_value(x)}" for k, x in v.items()) + "}"
    raise TypeError(type(v))


def dumps(data: dict, prefix: str = "") -> str:
    """TOML text of ``data`` (tables as ``[a.b]`` sections, everything else inline)."""
    out = [f"[{prefix}]"] if prefix else []
    out += [f"{_key(k)} = {_value(v)}" for k, v in data.items() if not isinstance(v, dict)]
    for k, v in data.items():
        if isinstance(v, dict):
            out += ["", dumps(v, f"{prefix}.{_key(k)}" if prefix else _key(k))]
    return "\n".join(out) + "\n"


# -- the mutator ---------------------------------------------------------------------------------------------

def _leaves(data, path=()):
    for k, v in data.items():
        if isinstance(v, dict):
            yield from _leaves(v, path + (k,))
        else:
            yield path + (k,), v


def _get(data, path):
    for k in path[:-1]:
        data = data[k]
    return data


def mutate(text: str, rng: np.random.Generator) -> str | bytes:
    """One mutant of a configuration text (bytes when it is not UTF-8)."""
    kind = rng.choice(["leaf"] * 4 + ["scale"] * 4 + ["delete", "section", "add", "list", "deep", "dup", "cut",
                                                      "bytes"])
    if kind == "bytes":
        cut = int(rng.integers(len(text)))
        return text[:cut].encode() + b"\xff\xfe" + text[cut:].encode()
    if kind == "cut":
        return text[:int(rng.integers(len(text)))]
    if kind == "dup":
        lines = text.splitlines()
        keyed = [i for i, line in enumerate(lines) if re.match(r"\s*\w+\s*=", line)]
        i = int(rng.choice(keyed))
        return "\n".join(lines[:i + 1] + [lines[i]] + lines[i + 1:]) + "\n"
    if kind == "deep":
        depth = int(rng.choice([50, 1000, 5000]))
        lines = text.splitlines()
        keyed = [i for i, line in enumerate(lines) if re.match(r"\s*\w+\s*=", line)]
        i = int(rng.choice(keyed))
        nest = ("[" * depth + "1" + "]" * depth) if rng.random() < 0.5 else ("{a = " * depth + "1" + "}" * depth)
        lines[i] = lines[i].split("=")[0] + "= " + nest
        return "\n".join(lines) + "\n"
    data = tomllib.loads(text)
    for _ in range(int(rng.integers(1, 3))):
        leaves = list(_leaves(data))
        if not leaves:
            break
        path, v = leaves[int(rng.integers(len(leaves)))]
        parent = _get(data, path)
        if kind == "leaf":
            parent[path[-1]] = HOSTILE[int(rng.integers(len(HOSTILE)))]
        elif kind == "scale" and isinstance(v, (int, float)) and not isinstance(v, bool):
            factor = float(rng.choice([0.5, 0.9, 1.1, 2.0] if rng.random() < 0.7 else [-1.0, 0.0, 1e-3, 1e3]))
            parent[path[-1]] = type(v)(v * factor)
        elif kind == "delete":
            del parent[path[-1]]
        elif kind == "section" and data:
            del data[list(data)[int(rng.integers(len(data)))]]
        elif kind == "add":
            parent[str(rng.choice(["bogus", "t_end", "speed", "mass", "seed"])) + "_x" * int(rng.integers(2))] = 1.0
        elif kind == "list" and isinstance(v, list):
            parent[path[-1]] = v[: int(rng.integers(len(v) + 1))] if rng.random() < 0.5 else v + v
        else:
            parent[path[-1]] = HOSTILE[int(rng.integers(len(HOSTILE)))]
    return dumps(data)


# -- the commands ---------------------------------------------------------------------------------------------

def _speed(text):
    try:
        return float(tomllib.loads(text)["operating_point"]["speed"])
    except Exception:  # noqa: BLE001 - the mutant's own speed, or the paper's
        return 124.0


HOSTILE_FLAGS = ["nan", "inf", "-inf", "-1", "0", "-0", "1e300", "1e-300", "abc", "", "-", ":", "1:2", "1:2:0",
                 "1:2:1e9", "99999999999999999999", "-20.0072,145.866;248.057,-271.07", "1,2;3", "1e300,1;1,1"]


def _flag_mutant(argv: list, rng) -> list:
    """``argv`` with the value of one flag (or an added ``--A``/``--B``/``--t-end``) replaced by a hostile one."""
    argv = list(argv)
    if argv[0] == "identify" and rng.random() < 0.5:
        return argv + [str(rng.choice(["--A", "--B"])), str(rng.choice(HOSTILE_FLAGS))]
    valued = [i for i, a in enumerate(argv[:-1]) if a.startswith("--") and a not in ("--out", "--no-figures",
                                                                                     "--nonlinear")]
    if valued:
        argv[int(rng.choice(valued)) + 1] = str(rng.choice(HOSTILE_FLAGS))
    return argv


def commands(stem: str, original: str, cfg: str, out: str, rng) -> list:
    """The command line of one run of the mutant ``cfg`` (of the example ``stem``); one in five with a hostile
    flag value."""
    argv = _commands(stem, original, cfg, out, rng)
    return _flag_mutant(argv, rng) if rng.random() < 0.2 else argv


def _commands(stem: str, original: str, cfg: str, out: str, rng) -> list:
    if "montecarlo" in stem:
        nl = ["--nonlinear"] if rng.random() < 0.3 else []
        return ["montecarlo", cfg, "--n", str(int(rng.integers(1, 5))), "--seed", "1", "--out", out] + nl + (
            ["--no-figures"] if rng.random() < 0.7 else [])
    v = _speed(original)
    choice = rng.choice(["analyze", "identify", "simulate", "simulate", "schedule"])
    if choice == "analyze":
        return ["analyze", cfg, "--out", out]
    if choice == "identify":
        return ["identify", cfg]
    if choice == "simulate":
        return ["simulate", cfg, "--t-end", "0.02", "--out", out]
    return ["schedule", cfg, "--speed", f"{0.95 * v:g}:{1.05 * v:g}:2", "--sigma", "0.018:0.03:2", "--out", out]


def fuzz_one(seed: int, tmp: Path) -> str | None:
    """Run mutant ``seed``; a description of what went wrong, or None."""
    rng = np.random.default_rng(seed)
    stem = list(EXAMPLES)[seed % len(EXAMPLES)]
    text = mutate(EXAMPLES[stem], rng)
    cfg = tmp / f"m{seed}.toml"
    (cfg.write_bytes if isinstance(text, bytes) else cfg.write_text)(text)
    out = tmp / f"o{seed}"
    argv = commands(stem, EXAMPLES[stem], str(cfg), str(out), rng)
    rc, stdout, stderr = run(argv)
    err = stderr.strip().splitlines()
    errors = [e for e in err if re.match(r"supercav( \w+)?: error", e) or "internal error" in e or "Traceback" in e]
    if rc not in (0, 2) or any("Traceback" in e or "internal error" in e for e in err):
        return f"seed {seed} ({stem}, {' '.join(argv[:1] + argv[2:])}): exit {rc}: {' | '.join(err[-2:])}"
    if rc == 2 and len(errors) != 1:
        return f"seed {seed} ({stem}, {argv[0]}): exit 2 without exactly one error line: {err[-3:]}"
    if rc == 0:
        bad = check_outputs(out, stdout)
        if bad:
            return f"seed {seed} ({stem}, {argv[0]}): {bad[:3]}"
    return None


def test_mutants_exit_cleanly(tmp_path):
    failures = []
    for seed in range(N_MUTANTS):
        why = fuzz_one(seed, tmp_path)
        if why:
            failures.append(why)
    assert not failures, f"{len(failures)} of {N_MUTANTS} mutants failed:\n" + "\n".join(failures[:20])


def test_the_mutator_makes_hostile_input():
    rng = np.random.default_rng(0)
    texts = [mutate(EXAMPLES["paper"], rng) for _ in range(60)]
    parsed = 0
    for t in texts:
        try:
            tomllib.loads(t) if isinstance(t, str) else None
            parsed += 1
        except (tomllib.TOMLDecodeError, RecursionError):
            pass
    assert any(isinstance(t, bytes) for t in texts) and parsed < len(texts) and parsed > len(texts) // 2
    assert dumps(tomllib.loads(EXAMPLES["dk2003_montecarlo"])) and tomllib.loads(dumps(
        {"a": {"b.c": {"x": math.inf, "y": [1, "s", 10**30]}}})) == {"a": {"b.c": {"x": math.inf,
                                                                                  "y": [1, "s", 10**30]}}}


@pytest.mark.parametrize("text, match", [
    ("[operating_point]\nspeed = " + "[" * 1000 + "1" + "]" * 1000 + "\n", "nested too deeply"),
    (EXAMPLES["dk2003"].replace("dt = 0.001", "dt = 0"), r"\[simulation\]\.dt must be .*> 0"),
    (EXAMPLES["dk2003"].replace("dt = 0.001", "dt = nan"), r"\[simulation\]\.dt must be a finite number"),
    (EXAMPLES["dk2003"].replace("t_end = 20.0", "t_end = inf"), r"\[simulation\]\.t_end must be a finite"),
    (EXAMPLES["dk2003"].replace("t_end = 20.0", "t_end = 1e300"), r"t_end must be > 0 and <= 3600 \[s\]"),
    (EXAMPLES["dk2003"].replace("speed = 75.0", "speed = 1e300"), r"speed must be > 0 and <= 1500 \[m/s\]"),
])
def test_issue_cases_are_one_line(tmp_path, text, match):
    cfg = tmp_path / "c.toml"
    cfg.write_text(text)
    for argv in (["simulate", str(cfg), "--out", str(tmp_path / "o")], ["identify", str(cfg)]):
        rc, _, err = run(argv)
        assert rc == 2 and err.count("\n") == 1 and re.search(match, err), (argv[0], err)


@pytest.mark.parametrize("edit, match", [
    (("nonlinear_t_end = 1.0", "nonlinear_t_end = 1e300"), r"nonlinear_t_end must be in \[1e-06, 3600\] \[s\]"),
    (("log_std = 0.30", "log_std = 1e300"), r"log_std = 1e\+300 spreads"),
])
def test_montecarlo_issue_cases(tmp_path, edit, match):
    cfg = tmp_path / "c.toml"
    cfg.write_text(EXAMPLES["dk2003_montecarlo"].replace(*edit))
    assert edit[1] in cfg.read_text()
    rc, _, err = run(["montecarlo", str(cfg), "--n", "2", "--seed", "1", "--out", str(tmp_path / "o")])
    assert rc == 2 and err.strip().count("\n") == 0 and re.search(match, err), err
    assert not (tmp_path / "o").exists()


# -- issue 13: values echoed back cut, the messages that did not help --------------------------------------------

#: A 1 MB value of each kind (a string, a list) put in place of a configuration value.
LONG_VALUES = {"a 1 MB string": "x" * 1_000_000, "a list of 20,000 numbers": [0.25] * 20_000}
#: Longest error line allowed for a long value: the message with the value cut to about 60 characters.
SHORT_LINE = 600
#: Messages of numpy/Python that reached users and name neither the key nor its range.
UNHELPFUL = ("SVD did not converge", "unhashable type", "Maximum allowed size exceeded",
             "cannot convert float NaN to integer", "setting an array element with a sequence", "Unable to allocate")


def _every_key_once():
    """``(example stem, path)`` for every key of the examples, each key once (its first example)."""
    seen = {}
    for stem, text in EXAMPLES.items():
        for path, _ in _leaves(tomllib.loads(text)):
            seen.setdefault(path, stem)
    return [(stem, path) for path, stem in seen.items()]


def _argv(stem, cfg, out):
    if "montecarlo" in stem:
        return ["montecarlo", str(cfg), "--n", "2", "--seed", "1", "--out", str(out), "--no-figures"]
    return ["analyze", str(cfg), "--out", str(out)]


@pytest.mark.parametrize("kind", list(LONG_VALUES))
def test_a_long_value_anywhere_is_echoed_cut(tmp_path, kind):
    """Every key of every example set to a 1 MB value: refused on one short line (or accepted: a free-text
    value), never echoed back whole."""
    bad = []
    for k, (stem, path) in enumerate(_every_key_once()):
        data = tomllib.loads(EXAMPLES[stem])
        _get(data, path)[path[-1]] = LONG_VALUES[kind]
        cfg = tmp_path / f"c{k}.toml"
        cfg.write_text(dumps(data))
        rc, _, err = run(_argv(stem, cfg, tmp_path / f"o{k}"))
        lines = err.strip().splitlines()
        errors = [ln for ln in lines if "error" in ln]
        if rc not in (0, 2) or (rc == 2 and (len(errors) != 1 or len(errors[0]) > SHORT_LINE)) or \
                any(u in err for u in UNHELPFUL):
            bad.append(f"{'.'.join(path)}: exit {rc}: {(errors or lines or [''])[-1][:200]} ({len(err)} chars)")
        cfg.unlink()
    assert not bad, "\n".join(bad)


_MC = "dk2003_montecarlo"
_CORR = "\n[uncertainty.correlation]\nparameters = [\"mass.mass\", \"mass.cg_station\"]\nmatrix = "


@pytest.mark.parametrize("stem, edit, match", [
    # a list of 100,000 weights for 4 feedback states: a 100,000 x 100,000 matrix was allocated (MemoryError)
    (_MC, ('feedback_states = ["z", "theta", "w", "q"]', 'feedback_states = ["z", "theta", "w", "q"]\nlqr_q = '
           + json.dumps([1.0] * 100_000)), r"lqr_q needs 4 entries \(one per feedback state z, theta, w, q\) and "
                                           r"lqr_r 2 \(one per input\), got 100000 in lqr_q"),
    # a ragged correlation matrix: numpy's 'setting an array element with a sequence ... inhomogeneous shape'
    (_MC, (None, _CORR + "[[1.0, 0.5], [0.5]]"),
     r"\[uncertainty.correlation\]: matrix must be 2x2 finite numbers \(a row and a column per listed parameter\), "
     r"got \(\(1.0, 0.5\), \(0.5,\)\)"),
    (_MC, (None, _CORR + "[[1.0, 1e300], [1e300, 1.0]]"),
     r"matrix must be 2x2 finite numbers in \[-1, 1\] \(correlations; positive definite\)"),
    (_MC, ('kinematics = "small-angle"', 'kinematics = "' + "k" * 1_000_000 + '"'),
     r"Components.kinematics must be one of exact, small-angle; got 'k{59}\.\.\.$"),
    (_MC, ('step_input = "delta_c"', "step_input = " + json.dumps([0.5] * 100_000)),
     r"\[montecarlo\].step_input must be a string, got \[0.5, 0.5, .{30,50}\.\.\.$"),
    (_MC, ('distribution = "lognormal"', 'distribution = "' + "d" * 1_000_000 + '"'),
     r"distribution must be one of normal, .* got 'd{59}\.\.\.$"),
    (_MC, ('[uncertainty."mass.mass"]', '[uncertainty."' + "m" * 1_000_000 + '"]'), r"unknown parameter 'm{59}\.\.\."),
    (_MC, ("chunk_size = 1000", "chunk_size = " + json.dumps("c" * 1_000_000)),
     r"\[montecarlo\].chunk_size must be an integer >= 1, got 'c{59}\.\.\.$"),
    (_MC, ("chunk_size = 1000", "chunk_size = nan"), r"\[montecarlo\].chunk_size must be an integer >= 1, got nan"),
    (_MC, ("count = 2", "count = nan"), r"\[fins\].count must be an integer in \[1, 64\], got nan"),
    (_MC, ("initial_w = 1.0", "initial_w = nan"), r"\[simulation\].initial_w must be finite, got nan"),
])
def test_messages_name_the_key_the_value_cut_and_the_range(tmp_path, stem, edit, match):
    cfg = tmp_path / "c.toml"
    assert edit[0] is None or edit[0] in EXAMPLES[stem]
    cfg.write_text(EXAMPLES[stem] + edit[1] + "\n" if edit[0] is None else EXAMPLES[stem].replace(*edit, 1))
    for nl in ([], ["--nonlinear"]):
        rc, _, err = run(_argv(stem, cfg, tmp_path / "o") + nl)
        line = err.strip().splitlines()[-1]
        assert rc == 2 and err.count("error") == 1 and len(line) < SHORT_LINE, (nl, len(err), line[:300])
        assert re.search(match, line) and not any(u in err for u in UNHELPFUL), line[:300]

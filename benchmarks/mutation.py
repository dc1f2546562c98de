"""Mutation score of the core packages: run mutmut, then write its score, survivors and equivalence reasons.

Usage (from the repository root, outside CI: the whole core takes hours on 2 cores)::

    pip install -e ".[test,mutation]"
    python benchmarks/mutation.py                        # mutmut run over [tool.mutmut] only_mutate, then the report
    python benchmarks/mutation.py "supercav.jacobian.*"  # only these mutants (mutmut's name globs), then the report
    python benchmarks/mutation.py --sample 0.012         # a seeded random 1.2 % of the core's mutants
    python benchmarks/mutation.py --report-only          # the report of what mutants/ holds (with --sample: of it)

mutmut keeps its results in ``mutants/`` (ignored by git) and re-tests only the functions whose code, or whose
tests, changed since, so a long run can be done in pieces.  The report, ``benchmarks/README_mutation.md``'s
results section, is written between its two marker lines:

- per module: mutants generated, checked, killed (a test failed; a timeout counts as killed), survived, judged
  equivalent, and the score ``killed / (checked - equivalent)``;
- every surviving mutant with its change; those listed in ``benchmarks/mutation_equivalent.toml`` with the
  reason they cannot change a result, the others as open.  An entry whose recorded change no longer matches the
  mutant of that name (the function changed and mutmut renumbered) is reported stale and counts as open.

A mutant that no selected test reaches ("no tests") counts against the score: it is a line nothing checks.

``--sample RATE`` takes each generated mutant with probability RATE, decided by a hash of the seed and the
mutant's name (``sha256("seed:name")``), and runs only those: the same mutant is in or out of the sample
whatever else changed, so a rerun after a code change re-tests the same ones.  The score is then an
estimate of the whole core's, given with its 95 % Wilson interval (mutant sampling: Wong and Mathur 1995,
"Reducing the cost of mutation testing: an empirical study", J. Systems and Software 31).
"""

from __future__ import annotations

import argparse
import datetime as _dt
import hashlib
import json
import os
import subprocess
import sys
import tomllib
from collections import Counter, defaultdict
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
EQUIVALENT = ROOT / "benchmarks" / "mutation_equivalent.toml"
REPORT = ROOT / "benchmarks" / "README_mutation.md"
BEGIN, END = "<!-- mutation results: begin (written by benchmarks/mutation.py) -->", "<!-- mutation results: end -->"
KILLED = {"killed", "timeout", "caught by type check", "segfault"}
UNCHECKED = {"not checked", "skipped", "check was interrupted by user"}


def _status_map():
    from mutmut.stats import status_by_exit_code  # the tool's own reading of its exit codes

    return status_by_exit_code


def load_results(root: Path = ROOT) -> dict[str, tuple[str, str]]:
    """``{mutant name: (module file, status)}`` from mutmut's ``.meta`` files under ``mutants/``."""
    status = _status_map()
    out = {}
    for meta in sorted((root / "mutants").rglob("*.py.meta")):
        data = json.loads(meta.read_text(encoding="utf-8"))
        module = meta.relative_to(root / "mutants").as_posix()[: -len(".meta")]
        for name, code in data["exit_code_by_key"].items():
            out[name] = (module, status[code])
    return out


def mutant_change(name: str) -> str:
    """The mutant's changed lines as ``- old`` / ``+ new`` (from ``mutmut show``), one string."""
    text = subprocess.run([sys.executable, "-m", "mutmut", "show", name], cwd=ROOT, capture_output=True,
                          text=True, check=True).stdout
    lines = [ln for ln in text.splitlines()
             if ln[:1] in "+-" and not ln.startswith(("+++", "---"))]
    return " | ".join(ln[0] + " " + ln[1:].strip() for ln in lines)


def load_equivalent(path: Path = EQUIVALENT) -> dict[str, dict]:
    if not path.exists():
        return {}
    data = tomllib.loads(path.read_text(encoding="utf-8"))
    return {e["mutant"]: e for e in data.get("equivalent", [])}


def generate(root: Path = ROOT) -> None:
    """Let mutmut generate the mutants and map the tests to functions without running a mutant.

    ``mutmut run`` with a name that matches no mutant does exactly that (it stops with "nothing matches" after
    its stats run), so the sample can be drawn from the generated names."""
    subprocess.run([sys.executable, "-m", "mutmut", "run", "supercav.__generate_only__"], cwd=root,
                   capture_output=True, text=True)
    if not load_results(root):
        raise SystemExit("mutmut generated no mutants: check [tool.mutmut] in pyproject.toml")


def in_sample(name: str, rate: float, seed: int) -> bool:
    """Whether mutant ``name`` is in the seeded sample of ``rate`` (a hash: stable under other changes)."""
    h = int(hashlib.sha256(f"{seed}:{name}".encode()).hexdigest()[:16], 16)
    return h < rate * 2.0**64


def wilson(k: int, n: int) -> tuple[float, float]:
    from scipy.stats import binomtest

    ci = binomtest(k, n).proportion_ci(confidence_level=0.95, method="wilson")
    return float(ci.low), float(ci.high)


def report(results, equivalent, sample=None) -> str:
    by_module = defaultdict(Counter)
    survivors = []
    for name, (module, st) in results.items():
        c = by_module[module]
        c["generated"] += 1
        e = equivalent.get(name)
        if st in UNCHECKED and e is not None and e["change"].strip() == mutant_change(name):
            st = "survived"  # judged equivalent on its change (not re-run: no test can kill it)
        if st in UNCHECKED:
            continue
        c["checked"] += 1
        if st in KILLED:
            c["killed"] += 1
            continue
        change = mutant_change(name)
        if e is not None and e["change"].strip() == change:
            c["equivalent"] += 1
            survivors.append((module, name, st, change, e["reason"]))
        else:
            c["open"] += 1
            why = "stale entry: the recorded change was " + repr(e["change"]) if e is not None else ""
            survivors.append((module, name, st, change, why))
    tot = sum(by_module.values(), Counter())

    def score(c):
        den = c["checked"] - c["equivalent"]
        return f"{100.0 * c['killed'] / den:.1f} %" if den else "-"

    import mutmut

    cfg = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["tool"]["mutmut"]
    what = ("every generated mutant" if sample is None else
            f"a random sample of {sample[0]} of the {sample[1]} generated mutants (rate {sample[3]:g}, seed {sample[2]})")
    lines = [BEGIN, "",
             f"Run of {_dt.date.today().isoformat()} over {what}, mutmut {mutmut.__version__}, Python "
             f"{sys.version.split()[0]}; test selection `{' '.join(cfg['pytest_add_cli_args_test_selection'])}`.",
             "", "| module | mutants | checked | killed | survived: equivalent | survived: open | score |",
             "|---|---:|---:|---:|---:|---:|---:|"]
    for module in sorted(by_module):
        c = by_module[module]
        lines.append(f"| `{module}` | {c['generated']} | {c['checked']} | {c['killed']} | {c['equivalent']} | "
                     f"{c['open']} | {score(c)} |")
    lines.append(f"| **all checked** | {tot['generated']} | {tot['checked']} | {tot['killed']} | "
                 f"{tot['equivalent']} | {tot['open']} | **{score(tot)}** |")
    den = tot["checked"] - tot["equivalent"]
    if sample is not None and den:
        lo, hi = wilson(tot["killed"], den)
        lines += ["", f"Estimate for the whole core: {100 * tot['killed'] / den:.1f} % of the non-equivalent mutants "
                  f"killed, 95 % Wilson interval {100 * lo:.1f}-{100 * hi:.1f} %."]
    lines += ["", "Score: killed / (checked - equivalent); a timeout counts as killed, a mutant no selected test "
              "reaches (\"no tests\") as open. Modules with checked = 0 were not run yet.", ""]
    open_ = [s for s in survivors if s[4] == "" or s[4].startswith("stale")]
    eq = [s for s in survivors if s not in open_]
    lines += [f"### Open survivors ({len(open_)})", ""]
    lines += [f"- `{n}` ({st}): `{ch}`" + (f" ({why})" if why else "") for _, n, st, ch, why in open_] or ["none"]
    lines += ["", f"### Equivalent survivors ({len(eq)})", "",
              "Each cannot change a result the package returns (the reason beside it); recorded in "
              "`benchmarks/mutation_equivalent.toml`.", ""]
    lines += [f"- `{n}`: `{ch}`: {why}" for _, n, st, ch, why in eq] or ["none"]
    lines += ["", END]
    return "\n".join(lines)


def write_report(text: str, path: Path = REPORT) -> None:
    old = path.read_text(encoding="utf-8")
    if BEGIN not in old or END not in old:
        raise SystemExit(f"{path.name}: the marker lines of the results section are missing")
    new = old[: old.index(BEGIN)] + text + old[old.index(END) + len(END):]
    tmp = path.with_suffix(".md.tmp")
    tmp.write_text(new, encoding="utf-8")
    os.replace(tmp, path)  # atomic


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("names", nargs="*", help="mutant name globs for mutmut run (default: every mutant)")
    ap.add_argument("--report-only", action="store_true", help="only write the report of mutants/")
    ap.add_argument("--max-children", type=int, default=os.cpu_count() or 1, help="parallel mutant runs")
    ap.add_argument("--sample", type=float, help="run (and report) only a seeded random share (0-1] of the mutants")
    ap.add_argument("--seed", type=int, default=1, help="seed of --sample (default 1)")
    a = ap.parse_args(argv)
    if a.sample is not None and (not 0.0 < a.sample <= 1.0 or a.names):
        ap.error("--sample takes a share in (0, 1] and no mutant names")
    names = list(a.names)
    if a.sample is not None and not a.report_only:
        generate()  # the current code's mutants: the sample is drawn from them
        population = load_results()
        equivalent = load_equivalent()
        # a survivor is re-tested (tests change), but not one judged equivalent: no test can kill it
        names = [n for n, (_, st) in population.items() if in_sample(n, a.sample, a.seed) and st not in KILLED
                 and not (n in equivalent and equivalent[n]["change"].strip() == mutant_change(n))]
    if not a.report_only and (names or a.sample is None):  # a sample all killed needs no run
        rc = subprocess.run([sys.executable, "-m", "mutmut", "run", "--max-children", str(a.max_children),
                             *names], cwd=ROOT).returncode
        if rc != 0:
            print(f"mutmut run ended with exit code {rc} (its output above says why)", file=sys.stderr)
            return 2
    results = load_results()
    if not results:
        print("no mutmut results under mutants/: run without --report-only first", file=sys.stderr)
        return 2
    sample = None
    if a.sample is not None:
        chosen = {k: v for k, v in results.items() if in_sample(k, a.sample, a.seed)}
        sample = (len(chosen), len(results), a.seed, a.sample)
        results = chosen
    text = report(results, load_equivalent(), sample)
    write_report(text)
    print(text.split("### Open")[0].replace(BEGIN, "").strip())
    print(f"wrote {REPORT.relative_to(ROOT)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

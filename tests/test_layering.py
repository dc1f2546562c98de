"""The house: imports point one way (physics -> numerics -> control -> Monte Carlo -> jobs -> shells), no cycle,
no function-level import of the package outside the command line; physics and numerics import without matplotlib."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

#: Checks of the source text (sizes, imports): meaningless on mutated source, so not in the mutation run.
pytestmark = pytest.mark.source

SRC = Path(__file__).resolve().parents[1] / "src"
PKG = SRC / "supercav"

#: Layers, lowest first: a module may import its own layer and those below it only.
LAYERS = [
    ("supercav._validate", "supercav._atomic", "supercav._progress", "supercav._lazy", "supercav.limits"),
    ("supercav.hydro", "supercav.vehicle", "supercav.rigidbody"),
    ("supercav.eom", "supercav.jacobian"),
    ("supercav.trimming", "supercav.linearization"),
    ("supercav.simulate",),
    ("supercav.control",),
    ("supercav.runs",),
    ("supercav.uncertainty",),
    ("supercav.montecarlo",),
    ("supercav.jobs",),
    ("supercav.io",),
    ("supercav", "supercav.__main__"),
]
#: Modules whose function-level imports of the package are allowed (start-up time of the command line): exactly
#: the three modules of the command line.
LAZY_OK = ("supercav.io.cli", "supercav.io.cli_montecarlo", "supercav.io.cli_schedule")


def _modules():
    out = {}
    for f in PKG.rglob("*.py"):
        rel = f.relative_to(SRC).with_suffix("")
        parts = list(rel.parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = f
    return out


MODULES = _modules()


def _layer(mod: str) -> int:
    best, rank = -1, None
    for k, names in enumerate(LAYERS):
        for n in names:
            if (mod == n or mod.startswith(n + ".")) and len(n) > best:
                best, rank = len(n), k
    assert rank is not None, mod
    return rank


def _resolve(name: str) -> str | None:
    """The package module an imported dotted name lives in."""
    while name and name not in MODULES:
        name = name.rpartition(".")[0]
    return name or None


def _imports(mod: str, path: Path):
    """(target module, lazy?) for every import of the package in ``mod``."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    pkg = mod if path.name == "__init__.py" else mod.rpartition(".")[0]
    top_level = set(id(n) for n in tree.body)
    out = []
    for node in ast.walk(tree):
        names = []
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                up = pkg.split(".")[: len(pkg.split(".")) - (node.level - 1)]
                base = ".".join(up + ([base] if base else []))
            names = [f"{base}.{a.name}" for a in node.names] or [base]
        for n in names:
            if n == "supercav" or n.startswith("supercav."):
                target = _resolve(n)
                if target and target != mod:
                    out.append((target, id(node) not in top_level))
    return out


GRAPH = {m: _imports(m, p) for m, p in MODULES.items()}


def test_imports_point_down_the_layers():
    bad = [f"{m} -> {t}" for m, edges in GRAPH.items() for t, _ in edges
           if _layer(t) > _layer(m) and not (m == "supercav" or m == "supercav.__main__")]
    assert not bad, "imports that point up: " + "; ".join(sorted(bad))


def test_no_import_cycle_lazy_imports_included():
    state, stack, cycles = {}, [], []

    def visit(m):
        state[m] = 1
        stack.append(m)
        for t, _ in GRAPH.get(m, ()):
            if state.get(t) == 1:
                cycles.append(stack[stack.index(t):] + [t])
            elif t not in state:
                visit(t)
        stack.pop()
        state[m] = 2

    for m in sorted(GRAPH):
        if m not in state:
            visit(m)
    assert not cycles, "import cycles: " + "; ".join(" -> ".join(c) for c in cycles)


def test_no_function_level_imports_of_the_package_outside_the_cli():
    lazy = [f"{m} -> {t}" for m, edges in GRAPH.items() for t, is_lazy in edges
            if is_lazy and m not in LAZY_OK]
    assert not lazy, "function-level imports: " + "; ".join(sorted(lazy))


def _private_names(tree) -> set:
    """The private names (one leading underscore) a module defines: functions, classes, module globals and
    attributes it assigns (``self._x = ...``)."""
    names = set()
    for n in ast.walk(tree):
        if isinstance(n, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            names.add(n.name)
        elif isinstance(n, ast.Attribute) and isinstance(n.ctx, ast.Store):
            names.add(n.attr)
        elif isinstance(n, ast.Name) and isinstance(n.ctx, ast.Store):
            names.add(n.id)
    return {x for x in names if x.startswith("_") and not x.startswith("__")}


def _package(mod: str) -> str:
    """The unit that owns ``mod``'s privates: its subpackage (``supercav.control.placement``), or the module
    itself for a module at the top of the package (``supercav.eom``, ``supercav.jacobian``)."""
    pkg = mod if MODULES[mod].name == "__init__.py" else mod.rpartition(".")[0]
    return mod if pkg == "supercav" else pkg


TREES = {m: ast.parse(p.read_text(encoding="utf-8")) for m, p in MODULES.items()}
PRIVATE = {m: _private_names(t) for m, t in TREES.items()}


def test_no_private_name_of_another_package_is_used():
    # a private name is the defining package's business: another package (the Jacobian, the trim, the plots
    # calling PitchModel privates) uses the public API; modules of one package may share their privates
    bad = []
    for m, tree in TREES.items():
        for n in ast.walk(tree):
            if isinstance(n, ast.ImportFrom) and n.module and n.module.startswith("supercav") and not n.level:
                src = _resolve(n.module)
                for a in n.names:
                    if a.name.startswith("_") and not a.name.startswith("__") and src and \
                            _package(src) != _package(m):
                        bad.append(f"{m}: from {n.module} import {a.name}")
            elif isinstance(n, ast.Attribute) and isinstance(n.ctx, ast.Load) and n.attr.startswith("_") \
                    and not n.attr.startswith("__") and n.attr not in PRIVATE[m] \
                    and not (isinstance(n.value, ast.Name) and n.value.id in ("self", "cls")):
                owners = [o for o, names in PRIVATE.items() if n.attr in names and _package(o) != _package(m)]
                if owners and not any(_package(o) == _package(m) for o, names in PRIVATE.items() if n.attr in names):
                    bad.append(f"{m}: {ast.unparse(n)} (defined in {', '.join(sorted(owners))})")
    assert not bad, "private names used across packages: " + "; ".join(sorted(set(bad)))


def test_files_stay_small():
    big = [f"{p.relative_to(SRC)} ({n} lines)" for p in PKG.rglob("*.py")
           if (n := len(p.read_text(encoding="utf-8").splitlines())) > 520]
    assert not big, "files over about 500 lines: " + ", ".join(big)


def test_physics_and_numerics_import_without_matplotlib():
    code = ("import sys; sys.modules['matplotlib'] = None\n"
            "import supercav, supercav.vehicle, supercav.hydro.cavity, supercav.hydro.surface, supercav.hydro.planing, "
            "supercav.eom, supercav.trimming, supercav.linearization, supercav.simulate.linear, supercav.simulate.metrics, "
            "supercav.simulate.closedloop, supercav.control, supercav.control.design, supercav.control.schedule, "
            "supercav.control.analysis, supercav.uncertainty, supercav.montecarlo, supercav.jobs.analyze, "
            "supercav.jobs.reproduce, supercav.jobs.simulate, supercav.jobs.montecarlo, supercav.io.config\n")
    subprocess.run([sys.executable, "-c", code], check=True)


def test_no_package_attribute_shadows_a_submodule():
    # `import supercav.linearize as l` used to give the function of that name, not the module
    import importlib
    import pkgutil

    import supercav

    bad = []

    def walk(pkg):
        for m in pkgutil.iter_modules(pkg.__path__):
            if m.name == "__main__":
                continue
            mod = importlib.import_module(f"{pkg.__name__}.{m.name}")
            attr = getattr(pkg, m.name, mod)
            if attr is not mod:
                bad.append(f"{pkg.__name__}.{m.name} is a {type(attr).__name__}")
            if m.ispkg:
                walk(mod)

    walk(supercav)
    assert not bad, bad

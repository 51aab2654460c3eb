"""The design card's layering, checked on the imports of every source file.

energy imports neither routing nor app; routing does not import app. Inside app, the use
cases (``app.services``), the schemas and the job machinery never import the HTTP layer or
the command line, and the HTTP layer does not import the command line, so each layer can be
used without the ones above it.

And no import cycle anywhere among the project's modules: every import statement counts,
at module level, inside functions and under ``TYPE_CHECKING`` alike (a cycle hidden in a
function is still a cycle in the design).
"""

from __future__ import annotations

import ast
import itertools
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
# validation/ (model against measurements, not shipped) stands on energy and routing only.
FORBIDDEN = {"energy": {"routing", "app", "validation"}, "routing": {"app", "validation"},
             "validation": {"app"}}


# app's sub-packages: (package, what it must not import).
APP_FORBIDDEN = {
    "app.services": {"app.api", "app.cli"},
    "app.schemas": {"app.api", "app.cli"},
    "app.jobs": {"app.api", "app.cli"},
    "app.api": {"app.cli"},
}


def imported_modules(path: Path) -> set[str]:
    """Every absolute module name ``path`` imports (also inside functions)."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    names: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.add(node.module)
            # ``from app import api`` imports the sub-package app.api.
            names.update(f"{node.module}.{alias.name}" for alias in node.names)
    return names


def imported_packages(path: Path) -> set[str]:
    """The top-level packages ``path`` imports."""
    return {name.split(".")[0] for name in imported_modules(path)}


def _inside(module: str, package: str) -> bool:
    return module == package or module.startswith(package + ".")


@pytest.mark.parametrize("package", sorted(FORBIDDEN))
def test_package_does_not_import_the_layers_above_it(package):
    files = sorted((ROOT / package).rglob("*.py"))
    assert files, f"no sources found under {package}/"
    offenders = {
        str(f.relative_to(ROOT)): sorted(imported_packages(f) & FORBIDDEN[package]) for f in files
    }
    assert {f: bad for f, bad in offenders.items() if bad} == {}


@pytest.mark.parametrize("package", sorted(APP_FORBIDDEN))
def test_app_layer_does_not_import_the_layers_above_it(package):
    folder = ROOT / package.replace(".", "/")
    files = sorted(folder.rglob("*.py")) if folder.is_dir() else []
    single = folder.with_suffix(".py")
    if single.is_file():
        files.append(single)
    assert files, f"no sources found for {package}"
    offenders = {}
    for f in files:
        bad = sorted(
            m for m in imported_modules(f) if any(_inside(m, p) for p in APP_FORBIDDEN[package])
        )
        if bad:
            offenders[str(f.relative_to(ROOT))] = bad
    assert offenders == {}


def test_nothing_reads_the_shared_folder_at_run_time():
    """The project stands on its own: no source refers to ../shared."""
    hits = [
        str(f.relative_to(ROOT))
        for pkg in ("energy", "routing", "app", "validation")
        for f in (ROOT / pkg).rglob("*.py")
        if "../shared" in f.read_text(encoding="utf-8")
        or "/work/shared" in f.read_text(encoding="utf-8")
    ]
    assert hits == []


PROJECT = ("energy", "routing", "app", "validation")


def project_modules() -> dict[str, Path]:
    """Every project module by dotted name (a package by its ``__init__.py``)."""
    out: dict[str, Path] = {}
    for pkg in PROJECT:
        for f in (ROOT / pkg).rglob("*.py"):
            parts = list(f.relative_to(ROOT).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts = parts[:-1]
            out[".".join(parts)] = f
    return out


def module_imports(name: str, path: Path, modules: dict[str, Path]) -> set[str]:
    """The project modules ``name`` imports, by any import statement anywhere in it.

    ``from a.b import c`` is an import of ``a.b.c`` when that is a module, else of ``a.b``;
    relative imports are resolved against the module's package.
    """

    def resolve(dotted: str) -> str | None:
        while dotted and dotted not in modules:
            dotted = dotted.rpartition(".")[0]
        return dotted or None

    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found: set[str | None] = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            found.update(resolve(alias.name) for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                parts = package.split(".")[: len(package.split(".")) - (node.level - 1)]
                base = ".".join([*parts, base] if base else parts)
            for alias in node.names:
                full = f"{base}.{alias.name}"
                found.add(full if full in modules else resolve(base))
    return {m for m in found if m is not None and m != name}


def import_cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of ``graph`` with more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    counter = itertools.count()
    cycles: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = next(counter)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph.get(v, ())):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                cycles.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return cycles


def test_no_import_cycle_among_project_modules():
    modules = project_modules()
    graph = {name: module_imports(name, path, modules) for name, path in modules.items()}
    assert graph["routing.model.problem_data"], "the import reader found nothing"
    assert import_cycles(graph) == []


def test_cycle_finder_sees_imports_hidden_in_functions_and_type_checking(tmp_path):
    # The two cycles issue 16 found, in miniature: one through a function-level import,
    # one through a TYPE_CHECKING import.
    pkg = tmp_path / "p"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "a.py").write_text("def f():\n    from p.b import g\n")
    (pkg / "b.py").write_text("from p import a\ng = 1\n")
    (pkg / "c.py").write_text("from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n"
                              "    from .d import D\n")
    (pkg / "d.py").write_text("def h():\n    import p.c\n")
    modules = {"p": pkg / "__init__.py", **{f"p.{m}": pkg / f"{m}.py" for m in "abcd"}}
    graph = {name: module_imports(name, path, modules) for name, path in modules.items()}
    assert import_cycles(graph) == [["p.a", "p.b"], ["p.c", "p.d"]]


# Modules that may import OR-Tools: where it does real work (none since the old routing
# model went but CP-SAT for exact multi-trip timed schedules, issue 21).
ORTOOLS_USERS: set[str] = {"routing.time.cpsat"}


def test_ortools_is_imported_only_where_it_does_real_work():
    modules = project_modules()
    users = {
        name for name, path in modules.items()
        if any(m == "ortools" or m.startswith("ortools.") for m in imported_modules(path))
    }
    assert users == ORTOOLS_USERS

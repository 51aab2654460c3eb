"""The code's shape: no function in routing/ longer than 80 lines, unless it says why; the
objective compared only where the cost model owns it.

A function may be longer when its docstring says why, starting with "Long on purpose".
``solve()`` is held to 60 lines. Functions of app/ over 80 lines are listed as a warning
(app/ is being split by other work; the list is what is left to do there).
"""

from __future__ import annotations

import ast
import warnings
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
MAX_LINES = 80
SOLVE_MAX_LINES = 60
WHY = "Long on purpose"


def long_functions(package: str, limit: int = MAX_LINES) -> list[tuple[str, int, str]]:
    """(file:line, length, name) of every function in ``package`` longer than ``limit``,
    leaving out those whose docstring says why."""
    out = []
    for path in sorted((ROOT / package).rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if not isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
                continue
            length = node.end_lineno - node.lineno + 1
            if length > limit and WHY not in (ast.get_docstring(node) or ""):
                out.append((f"{path.relative_to(ROOT)}:{node.lineno}", length, node.name))
    return out


def test_no_routing_function_is_longer_than_80_lines():
    assert long_functions("routing") == []


def test_solve_only_dispatches_in_at_most_60_lines():
    tree = ast.parse((ROOT / "routing" / "solve.py").read_text(encoding="utf-8"))
    (solve,) = [n for n in tree.body if isinstance(n, ast.FunctionDef) and n.name == "solve"]
    assert solve.end_lineno - solve.lineno + 1 <= SOLVE_MAX_LINES


def test_long_function_finder_sees_a_long_function(tmp_path, monkeypatch):
    pkg = tmp_path / "pkg"
    pkg.mkdir()
    body = "\n".join(f"    x{i} = {i}" for i in range(MAX_LINES))
    (pkg / "m.py").write_text(f"def long():\n{body}\n\n\ndef why():\n    '''{WHY}: data.'''\n"
                              f"{body}\n")
    monkeypatch.setattr(__import__(__name__), "ROOT", tmp_path)
    assert [name for *_, name in long_functions("pkg")] == ["long"]


def test_app_functions_over_80_lines_are_listed():
    found = long_functions("app")
    if found:
        warnings.warn(
            "app/ functions over 80 lines: "
            + "; ".join(f"{name} ({n} lines, {where})" for where, n, name in found),
            stacklevel=1,
        )
    assert all(n > MAX_LINES for _, n, _ in found)


# Where the objective's rules live: ProblemData (length_objective, objective_arc_costs,
# least_objective_per_m, objective_of, sortie_cost) in routing/model/. Solvers and services ask
# it and never compare ``objective`` themselves.
OBJECTIVE_OWNER = "routing/model"


def _names_objective(x: ast.AST) -> bool:
    return (isinstance(x, ast.Attribute) and x.attr == "objective") or (
        isinstance(x, ast.Name) and x.id == "objective"
    )


def _is_words(x: ast.AST) -> bool:
    """A string, or a tuple, list or set of them (``objective in ("energy", ...)``)."""
    if isinstance(x, ast.Tuple | ast.List | ast.Set):
        return bool(x.elts) and all(_is_words(e) for e in x.elts)
    return isinstance(x, ast.Constant) and isinstance(x.value, str)


def objective_comparisons(*folders: str) -> list[str]:
    """file:line of every comparison of an ``objective`` name or attribute with its kind (a
    string) in ``folders``, outside ``OBJECTIVE_OWNER``; comparing objective values (numbers,
    ``out.objective <= best``) is not a branch on the kind."""
    found = []
    for folder in folders:
        for path in sorted((ROOT / folder).rglob("*.py")):
            rel = path.relative_to(ROOT).as_posix()
            if rel.startswith(OBJECTIVE_OWNER + "/"):
                continue
            for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
                sides = [node.left, *node.comparators] if isinstance(node, ast.Compare) else []
                if any(map(_names_objective, sides)) and any(map(_is_words, sides)):
                    found.append(f"{rel}:{node.lineno}")
    return found


def test_solvers_and_services_never_compare_the_objective():
    assert objective_comparisons("routing", "app/services") == []


def test_objective_finder_sees_a_comparison(tmp_path, monkeypatch):
    (tmp_path / "pkg").mkdir()
    (tmp_path / "pkg" / "m.py").write_text(
        "def f(data, objective, out, best):\n    a = data.objective == 'energy'\n"
        "    b = out.objective <= best\n"
        "    return objective in ('distance',)\n"
    )
    monkeypatch.setattr(__import__(__name__), "ROOT", tmp_path)
    assert objective_comparisons("pkg") == ["pkg/m.py:2", "pkg/m.py:4"]


# Calls that take a solver's budget (seconds, or ``time.perf_counter() + seconds``).
SOLVERS = {"solve", "solve_timed", "pool_search", "column_generation_bound", "solve_by_sectors",
           "sector_duals", "repartition", "partition_pool", "price_and_fix", "exact_timed"}
SLOW_BUDGET_S = 5.0


def _seconds(node: ast.AST) -> float | None:
    if isinstance(node, ast.BinOp) and isinstance(node.op, ast.Add):
        node = node.right  # time.perf_counter() + seconds
    if isinstance(node, ast.Constant) and type(node.value) in (int, float):
        return float(node.value)
    return None


def budgets_s(fn: ast.AST) -> list[float]:
    """Every literal solver budget in ``fn``: solver arguments and ``time_limit_s`` values."""
    out = []
    for node in ast.walk(fn):
        if isinstance(node, ast.Call):
            func = node.func
            name = func.attr if isinstance(func, ast.Attribute) else getattr(func, "id", None)
            if name in SOLVERS:
                out += [s for a in [*node.args, *(k.value for k in node.keywords)]
                        if (s := _seconds(a)) is not None]
        elif isinstance(node, ast.Dict):
            out += [s for k, v in zip(node.keys, node.values, strict=True)
                    if isinstance(k, ast.Constant) and k.value == "time_limit_s"
                    and (s := _seconds(v)) is not None]
    return out


def unmarked_slow_solver_tests(folder: Path) -> list[str]:
    """Tests (or the helpers they call) giving a solver more than 5 s, not marked slow."""
    found = []
    for path in sorted(folder.rglob("test_*.py")):
        tree = ast.parse(path.read_text(encoding="utf-8"))
        helpers = {n.name: budgets_s(n) for n in tree.body
                   if isinstance(n, ast.FunctionDef) and not n.name.startswith("test_")}
        for fn in tree.body:
            if not (isinstance(fn, ast.FunctionDef) and fn.name.startswith("test_")):
                continue
            spent = budgets_s(fn) + [s for c in ast.walk(fn) if isinstance(c, ast.Call)
                                     for s in helpers.get(getattr(c.func, "id", ""), [])]
            marked = any("slow" in ast.unparse(d) for d in fn.decorator_list)
            if any(s > SLOW_BUDGET_S for s in spent) and not marked:
                found.append(f"{path.relative_to(ROOT)}::{fn.name}")
    return found


def test_routing_solver_tests_with_budgets_over_5_s_are_marked_slow():
    assert unmarked_slow_solver_tests(ROOT / "tests" / "routing") == []

"""Import on demand: a command imports only what it runs (issue 18).

Each check runs a fresh interpreter and reads ``sys.modules`` after the command, so it
counts what was imported, not how long it took (no timing on a loaded machine).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[3]

_PROBE = """
import contextlib, io, json, sys
from app.cli.main import main
out = io.StringIO()
with contextlib.redirect_stdout(out):
    code = main(sys.argv[1:])
print(json.dumps({"code": code, "out": out.getvalue(), "modules": sorted(sys.modules)}))
"""


def _modules_after(*argv: str, env: dict[str, str] | None = None) -> tuple[dict, set[str]]:
    done = subprocess.run(
        [sys.executable, "-c", _PROBE, *argv],
        capture_output=True, text=True, cwd=ROOT, check=True, timeout=300, env=env,
    )
    report = json.loads(done.stdout.strip().splitlines()[-1])
    return report, set(report["modules"])


def _loaded(modules: set[str], package: str) -> list[str]:
    return sorted(m for m in modules if m == package or m.startswith(package + "."))


def test_optimum_on_a_preset_imports_no_planner_server_or_plotting():
    report, modules = _modules_after("optimum", "examples/optimum.json")
    assert report["code"] == 0
    assert json.loads(report["out"])["c_j_per_m_per_kg"] > 0
    for heavy in ("routing", "app.schemas.routes", "fastapi", "uvicorn", "sqlalchemy",
                  "numba", "ortools", "matplotlib", "energy.calibration", "scipy",
                  "importlib.metadata"):
        assert not _loaded(modules, heavy), f"optimum imported {heavy}"


def test_plan_imports_no_server_plotting_or_scipy_stats():
    report, modules = _modules_after("plan", "examples/plan_davis.json")
    assert report["code"] == 0
    assert json.loads(report["out"])["sorties"]
    for heavy in ("fastapi", "uvicorn", "sqlalchemy", "matplotlib", "scipy.stats", "scipy.optimize",
                  "energy.calibration", "app.cli.calibrate", "app.cli.serve"):
        assert not _loaded(modules, heavy), f"plan imported {heavy}"


def test_importing_energy_loads_no_solver_until_a_name_is_used():
    code = (
        "import sys, energy, energy.errors\n"
        "before = {m for m in sys.modules if m.startswith(('energy.', 'scipy'))}\n"
        "energy.get_drone('m100')\n"
        "print(sorted(before))\n"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          cwd=ROOT, check=True, timeout=120)
    assert done.stdout.strip() == "['energy.errors']"


def test_every_public_energy_name_resolves():
    import energy

    for name in energy.__all__:
        assert getattr(energy, name) is not None
    with pytest.raises(AttributeError):
        energy.no_such_name  # noqa: B018


def test_help_still_lists_every_command():
    from app.cli.main import COMMANDS

    done = subprocess.run([sys.executable, "-m", "app.cli.main", "--help"],
                          capture_output=True, text=True, cwd=ROOT, check=True, timeout=120)
    for name in COMMANDS:
        assert name in done.stdout


def test_pydantic_plugins_are_looked_for_only_when_asked():
    # Off by default (pydantic's PYDANTIC_DISABLE_PLUGINS, the loader not even imported);
    # an empty setting turns them back on, and the answer is the same.
    env = {k: v for k, v in os.environ.items() if k != "PYDANTIC_DISABLE_PLUGINS"}
    quiet, modules = _modules_after("optimum", "examples/optimum.json", env=env)
    assert "importlib.metadata" not in modules
    env["PYDANTIC_DISABLE_PLUGINS"] = ""
    asked, modules = _modules_after("optimum", "examples/optimum.json", env=env)
    assert "importlib.metadata" in modules
    assert json.loads(asked["out"]) == json.loads(quiet["out"])

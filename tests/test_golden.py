"""The golden set: plans and energy answers recorded before the routing restructure.

``tests/golden/make_golden.py`` wrote ``tests/golden/golden.json`` on the code before
issue 16's refactor; this replays every request and asks for the same answers: energies
and times to 1e-9 relative, the same sorties (drone, stops in order, vehicle), the same
status, method and unserved deliveries. A refactor that changes any of them changed what
users get.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from tests.golden.cases import plan_summary, run

GOLDEN = json.loads((Path(__file__).parent / "golden" / "golden.json").read_text())
REL = 1e-9
# Lower bounds come from LP and MILP solvers' duals: equal to their tolerances only.
BOUND_REL = 1e-6


def _close(got, want, rel: float, where: str) -> None:
    if isinstance(want, dict):
        assert isinstance(got, dict) and set(got) == set(want), where
        for k in want:
            _close(got[k], want[k], rel, f"{where}.{k}")
    elif isinstance(want, list):
        assert isinstance(got, list) and len(got) == len(want), where
        for k, (g, w) in enumerate(zip(got, want, strict=True)):
            _close(g, w, rel, f"{where}[{k}]")
    elif isinstance(want, float) and not isinstance(want, bool):
        assert isinstance(got, int | float), where
        assert math.isclose(got, want, rel_tol=rel, abs_tol=1e-9), f"{where}: {got} != {want}"
    else:
        assert got == want, f"{where}: {got!r} != {want!r}"


@pytest.mark.parametrize("name", sorted(GOLDEN["plans"]))
def test_plan_matches_golden(name: str) -> None:
    case = GOLDEN["plans"][name]
    got = plan_summary(run("plan", case["request"]), case["request"])
    want = dict(case["expected"])
    got_bound, want_bound = got.pop("lower_bound"), want.pop("lower_bound")
    _close(got, want, REL, name)
    if want_bound is None:
        assert got_bound is None
    else:
        assert math.isclose(got_bound, want_bound, rel_tol=BOUND_REL), (got_bound, want_bound)


@pytest.mark.parametrize("name", sorted(GOLDEN["energy"]))
def test_energy_answer_matches_golden(name: str) -> None:
    case = GOLDEN["energy"][name]
    got = run(case["kind"], case["request"])
    got.pop("runtime_s", None)
    _close(got, case["expected"], REL, name)


def test_golden_set_covers_the_issue() -> None:
    # At least 30 plans, with every kind of plan issue 16 names.
    plans = GOLDEN["plans"]
    assert len(plans) >= 30
    requests = [c["request"] for c in plans.values()]
    assert any(r["solver"]["method"] == "heuristic" for r in requests)
    assert any("distance_matrix_m" in r for r in requests)
    assert any(r.get("objective") == "distance" for r in requests)
    assert any(any("time_window" in d for d in r["deliveries"]) for r in requests)
    assert any((r.get("conditions") or {}).get("wind") for r in requests)
    assert any(c["expected"]["unserved"] for c in plans.values())
    assert {c["kind"] for c in GOLDEN["energy"].values()} == {"optimum", "range", "mission",
                                                              "curve"}

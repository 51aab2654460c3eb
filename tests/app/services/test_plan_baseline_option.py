"""``solver.baseline``: the shortest-distance baseline never takes time from the plan unless
asked (issue 17), and says why when it is left out."""

from __future__ import annotations

import copy
import json
from pathlib import Path

import pytest

from app.schemas.routes import PlanRequest
from app.services.plan import plan

GOLDEN = json.loads((Path(__file__).parents[2] / "golden" / "golden.json").read_text())
# A timed plan of 5 deliveries: its method keeps no candidate sorties to partition.
TIMED = GOLDEN["plans"]["timed_exact_0"]


def _plan(**solver) -> object:
    body = copy.deepcopy(TIMED["request"])
    body["solver"] = {**body["solver"], "time_limit_s": 4, **solver}
    return plan(PlanRequest.model_validate(body))


def test_auto_spends_only_what_the_plan_left_on_a_distance_solve() -> None:
    out = _plan()
    # The exact timed plan ends long before its limit: the baseline is the recorded one.
    want = TIMED["expected"]["baselines"]["shortest_distance_energy_j"]
    assert out.baselines.shortest_distance_energy_j == pytest.approx(want, rel=1e-9)
    assert "distance solve of its own" in out.baselines.note


def test_off_gives_no_baseline_and_says_so() -> None:
    out = _plan(baseline="off")
    assert out.baselines.shortest_distance_energy_j is None
    assert "solver.baseline is off" in out.baselines.note
    assert out.total_energy_j == pytest.approx(_plan().total_energy_j, rel=1e-9)


def test_a_deterministic_run_keeps_its_leftover_time_unless_asked() -> None:
    out = _plan(deterministic=True)
    assert out.baselines.shortest_distance_energy_j is None
    assert "deterministic" in out.baselines.note and 'baseline: "solve"' in out.baselines.note
    asked = _plan(deterministic=True, baseline="solve")
    assert asked.baselines.shortest_distance_energy_j is not None
    assert asked.baselines.shortest_distance_energy_j > 0


def test_an_unknown_baseline_mode_is_refused_by_name() -> None:
    body = copy.deepcopy(TIMED["request"])
    body["solver"]["baseline"] = "sometimes"
    with pytest.raises(ValueError, match="baseline"):
        PlanRequest.model_validate(body)

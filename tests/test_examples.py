"""Every example request in examples/ runs as documented, so the docs cannot rot."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from app.jobs.runner import execute, run_job

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
# Which endpoint each top-level example is a body of.
KINDS = {
    "optimum.json": "optimum",
    "optimum_inline_drone.json": "optimum",
    "range.json": "range",
    "mission.json": "mission",
    "curve.json": "curve",
    "plan_davis.json": "plan",
    "plan_matrix.json": "plan",
    "plan_airspace.json": "plan",
}


def test_every_example_is_listed():
    present = {p.name for p in EXAMPLES.glob("*.json")} - {"tmotor28_bench.json"}
    assert present == set(KINDS)


@pytest.mark.parametrize("name", sorted(KINDS))
def test_example_request_succeeds(name):
    body = json.loads((EXAMPLES / name).read_text())
    result = execute(KINDS[name], body)
    if KINDS[name] == "plan":
        assert result["status"] == "optimal"
        assert result["unserved"] == []
    elif KINDS[name] == "curve":
        assert [p["speed_mps"] for p in result["points"]] == body["speeds_mps"]
        assert min(p["epm_j_per_m"] for p in result["points"]) >= result["optimum"]["epm_j_per_m"]
    else:
        # The answer is the scaling law applied to the request's payload.
        assert result["speed_mps"] > 0
        if KINDS[name] == "mission":
            assert result["feasible"] == (result["battery_fraction"] <= 1)


def test_batch_examples_are_valid_envelopes_that_succeed():
    envelopes = [json.loads(p.read_text()) for p in sorted((EXAMPLES / "jobs").glob("*.json"))]
    for line in (EXAMPLES / "jobs" / "fleet_sizing.jsonl").read_text().splitlines():
        envelopes.append(json.loads(line))
    assert len(envelopes) == 10
    for envelope in envelopes:
        out = run_job(envelope)
        assert out["status"] == "succeeded", out.get("error")


def test_fleet_sizing_ranges_shrink_with_payload():
    lines = (EXAMPLES / "jobs" / "fleet_sizing.jsonl").read_text().splitlines()
    ranges = [run_job(json.loads(line))["result"]["range_m"] for line in lines]
    assert ranges == sorted(ranges, reverse=True)


def test_csv_example_gives_the_json_examples_deliveries(tmp_path):
    from app.csv_io import read_text, request_with_csv
    from app.schemas.routes import PlanRequest

    body = json.loads((EXAMPLES / "plan_davis.json").read_text())
    from_csv = request_with_csv(body, read_text(str(EXAMPLES / "deliveries_davis.csv")),
                                "deliveries_davis.csv")  # fmt: skip
    assert from_csv == PlanRequest.model_validate(body)


def test_airspace_example_bends_legs_around_its_zone():
    result = execute("plan", json.loads((EXAMPLES / "plan_airspace.json").read_text()))
    assert any(len(leg["path"]) > 2 for s in result["sorties"] for leg in s["legs"])
    assert result["makespan_at"].startswith("2026-06-01T")

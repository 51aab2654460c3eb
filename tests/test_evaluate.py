"""droneroute evaluate / POST /v1/routes/evaluate: a given plan priced like the planner's."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from app.schemas.routes import EvaluateRequest, PlanRequest
from app.services.evaluate import evaluate
from app.services.plan import plan
from energy import InfeasibleError
from tests.conftest import wait_warm

BASE = {
    "depot": {"id": "hub", "x_m": 0, "y_m": 0},
    "deliveries": [
        {"id": "a", "x_m": 1500, "y_m": 200, "payload_kg": 0.5, "hover_s": 20},
        {"id": "b", "x_m": -800, "y_m": 1200, "payload_kg": 1.0},
        {"id": "c", "x_m": 300, "y_m": -1700, "payload_kg": 2.0},
    ],
    "fleet": [{"drone": "octo-16", "count": 2}],
    "conditions": {"wind": {"speed_mps": 5, "from_deg": 300}, "cruise_altitude_m": 40},
    "solver": {"method": "exact", "time_limit_s": 5},
}


def body(sorties: list[dict], **extra) -> dict:
    return {**BASE, **extra, "sorties": sorties}


def test_evaluating_the_planners_own_plan_gives_its_numbers():
    planned = plan(PlanRequest.model_validate(BASE))
    given = [{"drone": s.drone, "stops": s.stops} for s in planned.sorties]
    ev = evaluate(EvaluateRequest.model_validate(body(given)))
    assert ev.status == "feasible"
    assert ev.violations == []
    assert ev.method == "given"
    assert ev.total_energy_j == pytest.approx(planned.total_energy_j, rel=1e-9)
    for a, b in zip(ev.sorties, planned.sorties, strict=True):
        assert a.energy_j == pytest.approx(b.energy_j, rel=1e-9)
        assert a.flight_time_s == pytest.approx(b.flight_time_s, rel=1e-9)
        assert a.energy_breakdown_j == pytest.approx(b.energy_breakdown_j, rel=1e-9)
        for la, lb in zip(a.legs, b.legs, strict=True):
            assert la.energy_j == pytest.approx(lb.energy_j, rel=1e-9)


def test_order_matters_in_wind():
    there = evaluate(EvaluateRequest.model_validate(body([{"drone": "octo-16",
                                                          "stops": ["a", "b", "c"]}])))
    back = evaluate(EvaluateRequest.model_validate(body([{"drone": "octo-16",
                                                         "stops": ["c", "b", "a"]}])))
    assert there.total_distance_m == pytest.approx(back.total_distance_m, rel=1e-12)
    assert abs(there.total_energy_j / back.total_energy_j - 1) > 1e-3


def test_violations_are_named():
    heavy = {**BASE, "deliveries": [*BASE["deliveries"],
                                    {"id": "d", "x_m": 100, "y_m": 100, "payload_kg": 6.0}]}
    req = EvaluateRequest.model_validate(
        {**heavy, "sorties": [{"drone": "octo-16", "stops": ["a", "b", "c", "d"]},
                              {"drone": "octo-16", "stops": ["a"]}]}
    )
    ev = evaluate(req)
    assert ev.status == "infeasible"
    text = "\n".join(ev.violations)
    assert "payload" in text and "max_payload_kg" in text
    assert "delivery a is served 2 times" in text
    assert ev.unserved == []
    missing = evaluate(EvaluateRequest.model_validate(body([{"drone": "octo-16",
                                                            "stops": ["a"]}])))
    assert missing.status == "infeasible"
    assert {u.id for u in missing.unserved} == {"b", "c"}


def test_battery_violation_in_wh():
    far = {**BASE, "deliveries": [
        {"id": f"p{i}", "x_m": 9000 * (-1) ** i, "y_m": 7000 * (i % 3 - 1), "payload_kg": 1.5}
        for i in range(6)
    ]}
    ev = evaluate(EvaluateRequest.model_validate(
        {**far, "sorties": [{"drone": "octo-16", "stops": [f"p{i}" for i in range(6)]}]}
    ))
    assert ev.status == "infeasible"
    assert any("Wh" in v and "usable battery" in v for v in ev.violations)
    assert ev.sorties[0].battery_fraction > 1


@pytest.mark.parametrize(
    ("sorties", "field"),
    [
        ([{"drone": "octo-16", "stops": ["a", "zz"]}], "sorties.0.stops.1"),
        ([{"drone": "octo-16", "stops": ["a"]}, {"drone": "octo-16", "stops": ["hub"]}],
         "sorties.1.stops.0"),
        ([{"drone": "m100", "stops": ["a"]}], "sorties.0.drone"),
    ],
)
def test_unknown_stops_and_drones_are_bad_input(sorties, field):
    with pytest.raises(InfeasibleError) as err:
        evaluate(EvaluateRequest.model_validate(body(sorties)))
    assert err.value.field == field


def test_http_endpoint(tmp_path):
    from fastapi.testclient import TestClient

    from app.main import create_app
    from tests.conftest import service_settings

    app = create_app(service_settings(tmp_path, run_workers=False))
    with TestClient(app) as c:
        wait_warm(c)  # the workers warm up after the server starts
        ok = c.post("/v1/routes/evaluate", json=body([{"drone": "octo-16",
                                                        "stops": ["a", "b", "c"]}]))
        bad = c.post("/v1/routes/evaluate", json=body([{"drone": "octo-16",
                                                         "stops": ["a", "nope"]}]))
    assert ok.status_code == 200
    assert ok.json()["status"] == "feasible"
    assert ok.json()["sorties"][0]["legs"][0]["airspeed_mps"] > 0
    assert bad.status_code == 422
    assert bad.headers["content-type"].startswith("application/problem+json")
    locs = [e["loc"] for e in bad.json()["errors"]]
    assert ["body", "sorties", 0, "stops", 1] in locs


def run_cli(doc: dict) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "app.cli.main", "evaluate", "-"],
        input=json.dumps(doc),
        capture_output=True,
        text=True,
        timeout=120,
    )


def test_cli_exit_codes():
    ok = run_cli(body([{"drone": "octo-16", "stops": ["a", "b", "c"]}]))
    assert ok.returncode == 0, ok.stderr
    assert json.loads(ok.stdout)["status"] == "feasible"
    short = run_cli(body([{"drone": "octo-16", "stops": ["a", "b"]}]))
    assert short.returncode == 3
    assert json.loads(short.stdout)["status"] == "infeasible"
    assert "delivery c is not served" in short.stderr
    bad = run_cli(body([{"drone": "octo-16", "stops": ["a", "x"]}]))
    assert bad.returncode == 2
    problem = json.loads(bad.stderr)
    assert problem["status"] == 422
    assert ["sorties", 0, "stops", 1] in [e["loc"] for e in problem["errors"]]


def test_a_payload_over_the_mtow_names_the_margin():
    """Issue 19: an m100 given 2 kg of payload room is still held to DJI's 3.6 kg MTOW; a
    sortie over it is a violation naming max_takeoff_mass_kg."""
    from energy import PRESETS

    roomy = PRESETS["m100"].model_dump(mode="json") | {"max_payload_kg": 2.0}
    req = {
        "depot": {"id": "hub", "x_m": 0, "y_m": 0},
        "deliveries": [
            {"id": "a", "x_m": 800, "y_m": 200, "payload_kg": 0.7},
            {"id": "b", "x_m": -500, "y_m": 600, "payload_kg": 0.7},
        ],
        "fleet": [{"drone": roomy, "count": 1}],
        "solver": {"method": "exact", "time_limit_s": 5},
        "sorties": [{"drone": roomy["name"], "stops": ["a", "b"]}],
    }
    ev = evaluate(EvaluateRequest.model_validate(req))
    assert ev.status == "infeasible"
    assert any("max_takeoff_mass_kg" in v for v in ev.violations), ev.violations
    # A parcel heavier than the MTOW allows is unserved, the reason naming the MTOW.
    over = {**req, "deliveries": [*req["deliveries"],
                                  {"id": "c", "x_m": 300, "y_m": 300, "payload_kg": 1.3}]}
    out = plan(PlanRequest.model_validate({k: v for k, v in over.items() if k != "sorties"}))
    (missed,) = out.unserved
    assert missed.id == "c" and "max_takeoff_mass_kg" in missed.reason, missed.reason
    # Planned, each parcel flies alone: every leg within the MTOW.
    planned = plan(PlanRequest.model_validate({k: v for k, v in req.items() if k != "sorties"}))
    assert planned.unserved == [] and all(len(s.stops) == 1 for s in planned.sorties)
    assert all(leg.mass_kg <= 3.6 + 1e-9 for s in planned.sorties for leg in s.legs)


def _windowed(latest_s: float) -> dict:
    """BASE with deliveries a and c both due by ``latest_s``: one drone cannot do both."""
    deliveries = [dict(d) for d in BASE["deliveries"]]
    for d in deliveries:
        if d["id"] in ("a", "c"):
            d["time_window"] = {"earliest_s": 0, "latest_s": latest_s}
    return {**BASE, "deliveries": deliveries}


def _given(base: dict, pins: list) -> EvaluateRequest:
    sorties = [{"drone": "octo-16", "stops": [s], "vehicle": v}
               for s, v in zip(["a", "c", "b"], pins, strict=True)]
    return EvaluateRequest.model_validate({**base, "sorties": sorties})


@pytest.mark.parametrize("vehicle", ["octo-16#7", "octo-16#2", "alta8#0", 2])
def test_unknown_vehicle_is_bad_input(vehicle):
    # The fleet has two octo-16s: octo-16#0, #1 (fleet-wide vehicles 0 and 1).
    with pytest.raises(InfeasibleError) as err:
        evaluate(_given(BASE, [None, vehicle, None]))
    assert err.value.field == "sorties.1.vehicle"
    assert "octo-16#0..#1" in str(err.value)


@pytest.mark.parametrize("vehicle", [-1, "octo-16#x", "octo-16#²"])
def test_a_malformed_vehicle_is_refused_by_the_schema_naming_the_field(vehicle):
    from pydantic import ValidationError

    with pytest.raises(ValidationError) as err:
        _given(BASE, [None, vehicle, None])
    assert all(e["loc"][:3] == ("sorties", 1, "vehicle") for e in err.value.errors())


def test_overlapping_sorties_of_one_drone_are_a_violation_and_not_moved():
    base = _windowed(250.0)
    apart = evaluate(_given(base, ["octo-16#0", "octo-16#1", None]))
    assert apart.status == "feasible", apart.violations
    assert [s.vehicle_id for s in apart.sorties[:2]] == ["octo-16#0", "octo-16#1"]
    together = evaluate(_given(base, ["octo-16#0", 0, None]))
    assert together.status == "infeasible"
    assert any("delivery c" in v and "pinned to octo-16#0" in v and "overlaps" in v
               for v in together.violations), together.violations
    # The pinned sortie that fits keeps its drone; the other is not moved to octo-16#1.
    assert together.sorties[0].vehicle_id == "octo-16#0"
    assert all(s.vehicle_id != "octo-16#1" or s.stops != ["c"] for s in together.sorties)


def test_pinned_sorties_keep_their_drone():
    ev = evaluate(_given(BASE, ["octo-16#1", "octo-16#1", 0]))
    assert ev.status == "feasible", ev.violations
    assert [s.vehicle_id for s in ev.sorties] == ["octo-16#1", "octo-16#1", "octo-16#0"]

"""Issue 22: every input that validates is answered (no 500), and jobs are checked first.

Each case was a 500 (or a job that "succeeded" with null energies, or a 202 for a job that
could never run) against a real server.
"""

from __future__ import annotations

import math

import pytest

from energy import PRESETS

DEPOT = {"id": "hub", "lat": 38.54, "lon": -121.74}
ONE = [{"id": "a", "lat": 38.55, "lon": -121.74, "payload_kg": 0.5}]
BASE = {"depot": DEPOT, "deliveries": ONE, "fleet": [{"drone": "octo-16", "count": 1}]}
CREEP = {"cruise_altitude_m": 3000, "climb_rate_mps": 1e-305}
SINK = {"cruise_altitude_m": 3000, "descent_rate_mps": 1e-305}


def _finite(value: object) -> bool:
    if isinstance(value, float):
        return math.isfinite(value)
    if isinstance(value, dict):
        return all(_finite(v) for v in value.values())
    if isinstance(value, list):
        return all(_finite(v) for v in value)
    return True


def _locs(body: dict) -> list[str]:
    return [".".join(map(str, e["loc"])) for e in body.get("errors") or []]


def test_every_delivery_at_the_depot_with_the_heuristic(client) -> None:
    at_depot = [{"id": f"d{i}", "lat": DEPOT["lat"], "lon": DEPOT["lon"], "payload_kg": 0.5}
                for i in range(4)]
    for conditions in (None, {"cruise_altitude_m": 60, "wind": {"speed_mps": 5}}):
        body = {**BASE, "deliveries": at_depot, "solver": {"method": "heuristic",
                                                          "time_limit_s": 1}}
        if conditions:
            body["conditions"] = conditions
        r = client.post("/v1/routes/plan", json=body)
        assert r.status_code == 200, r.text
        plan = r.json()
        assert plan["status"] in ("feasible", "optimal") and _finite(plan)
        assert {s for so in plan["sorties"] for s in so["stops"]} == {d["id"] for d in at_depot}


@pytest.mark.parametrize(("conditions", "field"), [(CREEP, "climb_rate_mps"),
                                                   (SINK, "descent_rate_mps")])
def test_vanishing_vertical_rate_is_a_422_naming_it(client, conditions, field) -> None:
    mission = {"drone": "octo-16", "payload_kg": 1.0, "distance_m": 1000,
               "conditions": conditions}
    r = client.post("/v1/energy/mission", json=mission)
    assert r.status_code == 422 and any(loc.endswith(field) for loc in _locs(r.json())), r.text
    evaluate = {**BASE, "conditions": conditions, "sorties": [{"drone": "octo-16",
                                                               "stops": ["a"]}]}
    r = client.post("/v1/routes/evaluate", json=evaluate)
    assert r.status_code == 422 and any(loc.endswith(field) for loc in _locs(r.json())), r.text
    # As a job it is refused at the door, not run to a "success" with null energies.
    r = client.post("/v1/jobs", json={"kind": "mission", "request": mission})
    assert r.status_code == 422, r.text
    assert any(loc == f"body.request.conditions.{field}" for loc in _locs(r.json()))


@pytest.mark.parametrize("label", ["octo-16#²", "octo-16#" + "9" * 5000, "octo-16#-1"])
def test_bad_vehicle_labels_are_422s(client, label) -> None:
    body = {**BASE, "sorties": [{"drone": "octo-16", "stops": ["a"], "vehicle": label}]}
    r = client.post("/v1/routes/evaluate", json=body)
    assert r.status_code == 422, r.text
    assert any(loc.startswith("body.sorties.0.vehicle") for loc in _locs(r.json()))
    r = client.post("/v1/jobs", json={"kind": "evaluate", "request": body})
    assert r.status_code == 422, r.text


def test_a_good_vehicle_label_is_still_taken(client) -> None:
    body = {**BASE, "sorties": [{"drone": "octo-16", "stops": ["a"], "vehicle": "octo-16#0"}]}
    r = client.post("/v1/routes/evaluate", json=body)
    assert r.status_code == 200, r.text
    assert r.json()["sorties"][0]["vehicle_id"] == "octo-16#0"


def test_jobs_that_cannot_run_are_refused_before_the_202(client) -> None:
    weak = PRESETS["m100"].model_dump(mode="json")
    weak.update(name="weak", max_rotor_speed_radps=480.0)  # lifts 2.3 kg of its 3.7 kg
    plan = {**BASE, "fleet": [{"drone": weak, "count": 1}]}
    r = client.post("/v1/jobs", json={"kind": "plan", "request": plan})
    assert r.status_code == 422, r.text
    assert any(loc.startswith("body.request.fleet.0.drone") for loc in _locs(r.json()))
    unknown_stop = {**BASE, "sorties": [{"drone": "octo-16", "stops": ["nowhere"]}]}
    r = client.post("/v1/jobs", json={"kind": "evaluate", "request": unknown_stop})
    assert r.status_code == 422, r.text
    assert "body.request.sorties.0.stops.0" in _locs(r.json())
    unknown_drone = {**BASE, "sorties": [{"drone": "m100", "stops": ["a"]}]}
    r = client.post("/v1/jobs", json={"kind": "evaluate", "request": unknown_drone})
    assert r.status_code == 422 and "body.request.sorties.0.drone" in _locs(r.json()), r.text


def test_a_non_finite_answer_is_a_refusal_not_a_null(monkeypatch) -> None:
    """Whatever slips past validation: a job never 'succeeds' with null energies."""
    import dataclasses

    from app.jobs.runner import run_request
    from app.services import registry
    from app.services.registry import _non_finite

    assert _non_finite({"a": [1.0, {"b": math.inf}]}) == "a.1.b"
    assert _non_finite({"a": [1.0, {"b": 2}], "c": "x"}) is None
    case = registry.get("mission")
    real = case.function

    def infinite(req):  # type: ignore[no-untyped-def]
        out = real(req)
        return out.model_copy(update={"energy_j": math.inf})

    broken = dataclasses.replace(case, function=infinite)
    real_get = registry.get
    monkeypatch.setattr(registry, "get", lambda kind: broken if kind == "mission"
                        else real_get(kind))
    result, problem = run_request(
        "mission", {"drone": "octo-16", "payload_kg": 1.0, "distance_m": 1000}
    )
    assert result is None and problem["status"] == 422
    assert "energy_j" in problem["detail"]

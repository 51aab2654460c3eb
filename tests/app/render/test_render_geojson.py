"""GeoJSON of a plan: a valid RFC 7946 FeatureCollection whose features match the plan."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
from render_cases import city, matrix_body, planar_body, planned, synthetic

from app.render.geojson import MEDIA_TYPE, plan_geojson
from tests.app.checks import rfc7946_errors

ROOT = Path(__file__).resolve().parents[3]


def test_checker_rejects_broken_collections() -> None:
    good = {"type": "FeatureCollection", "features": [
        {"type": "Feature", "geometry": {"type": "Point", "coordinates": [1.0, 2.0]},
         "properties": {}}]}  # fmt: skip
    assert rfc7946_errors(good) == []
    bad_lat = json.loads(json.dumps(good))
    bad_lat["features"][0]["geometry"]["coordinates"] = [2.0, 95.0]
    short_line = json.loads(json.dumps(good))
    short_line["features"][0]["geometry"] = {"type": "LineString", "coordinates": [[0, 0]]}
    no_props = json.loads(json.dumps(good))
    del no_props["features"][0]["properties"]
    foreign_coordinates = json.loads(json.dumps(good)) | {"coordinates": "x, y"}
    for doc in (bad_lat, short_line, no_props, {"type": "Feature"}, foreign_coordinates):
        assert rfc7946_errors(doc), doc


def test_geo_plan_is_a_valid_collection_matching_the_plan() -> None:
    req, resp = planned(city(12))
    doc = json.loads(json.dumps(plan_geojson(req, resp), allow_nan=False))
    assert rfc7946_errors(doc) == []
    kinds = [f["properties"]["kind"] for f in doc["features"]]
    assert kinds.count("depot") == 1
    assert kinds.count("delivery") == len(req.deliveries)
    assert kinds.count("sortie") == len(resp.sorties)
    where = {d.id: [d.lon, d.lat] for d in [req.depot, *req.deliveries]}
    for f in doc["features"]:
        p = f["properties"]
        if p["kind"] == "sortie":
            s = resp.sorties[p["sortie"]]
            path = [req.depot.id, *s.stops, req.depot.id]
            assert f["geometry"]["type"] == "LineString"
            for pos, pid in zip(f["geometry"]["coordinates"], path, strict=True):
                assert pos == pytest.approx(where[pid], abs=1e-6)  # [lon, lat], not [lat, lon]
            assert p["stops"] == s.stops
            assert p["energy_j"] == pytest.approx(s.energy_j, rel=1e-12)
            assert p["battery_fraction"] == pytest.approx(s.battery_fraction, rel=1e-12)
            assert p["drone"] == s.drone
            # One convention with the plan JSON: vehicle the integer, vehicle_id the name.
            assert p["vehicle"] == s.vehicle and isinstance(p["vehicle"], int)
            assert p["vehicle_id"].startswith(f"{s.drone}#")
        elif p["kind"] == "delivery":
            assert f["geometry"]["coordinates"] == pytest.approx(where[p["id"]], abs=1e-6)
            if "sortie" in p:
                assert p["id"] in resp.sorties[p["sortie"]].stops
                assert p["vehicle"] == resp.sorties[p["sortie"]].vehicle
    box = doc["bbox"]
    assert box[0] <= min(v[0] for v in where.values()) and box[3] >= max(
        v[1] for v in where.values()
    )


def test_unserved_delivery_is_a_point_with_its_reason() -> None:
    req, resp = planned(city(6))
    assert [u.id for u in resp.unserved] == [req.deliveries[-1].id]  # the too-heavy parcel
    doc = plan_geojson(req, resp)
    points = {f["properties"]["id"]: f for f in doc["features"]
              if f["properties"]["kind"] == "delivery"}  # fmt: skip
    bad = points[req.deliveries[-1].id]["properties"]
    assert bad["unserved"] is True and "kg" in bad["reason"]
    assert all(not p["properties"]["unserved"] for k, p in points.items() if k != bad["id"])


def test_times_appear_when_the_plan_has_them() -> None:
    req, resp = synthetic(city(11), per_sortie=4, times=True)
    doc = plan_geojson(req, resp)
    sorties = [f["properties"] for f in doc["features"] if f["properties"]["kind"] == "sortie"]
    assert [p["start_s"] for p in sorties] == [s.start_s for s in resp.sorties]
    first = resp.sorties[0]
    stop = next(f["properties"] for f in doc["features"]
                if f["properties"].get("id") == first.stops[0])  # fmt: skip
    assert stop["arrive_s"] == pytest.approx(first.legs[0].arrive_s, rel=1e-12)
    assert stop["depart_s"] == pytest.approx(first.legs[1].depart_s, rel=1e-12)
    # Without times, no null time fields.
    req, resp = synthetic(city(11), per_sortie=4, times=False)
    untimed = plan_geojson(req, resp)
    assert all("start_s" not in f["properties"] for f in untimed["features"])


def test_planar_plan_keeps_metres_and_matrix_plan_has_null_geometry() -> None:
    req, resp = planned(planar_body(6))
    doc = plan_geojson(req, resp)
    assert rfc7946_errors(doc, geo=False) == []
    assert "x_m" in doc["coordinate_system"] and "bbox" not in doc
    d0 = next(f for f in doc["features"] if f["properties"].get("id") == req.deliveries[0].id)
    assert d0["geometry"]["coordinates"] == pytest.approx(
        [req.deliveries[0].x_m, req.deliveries[0].y_m], abs=1e-3
    )
    req, resp = planned(matrix_body())
    doc = plan_geojson(req, resp)
    assert rfc7946_errors(doc) == []
    assert all(f["geometry"] is None for f in doc["features"])
    assert sum(f["properties"]["kind"] == "sortie" for f in doc["features"]) == len(resp.sorties)


def test_cli_plan_writes_geojson(tmp_path: Path) -> None:
    body = city(5)
    req_path = tmp_path / "req.json"
    req_path.write_text(json.dumps(body))
    out = tmp_path / "plan.geojson"
    run = subprocess.run(
        [sys.executable, "-m", "app.cli.main", "plan", str(req_path), "--geojson", str(out)],
        capture_output=True, text=True, cwd=ROOT, timeout=120, check=False,
    )  # fmt: skip
    assert run.returncode == 3, run.stderr  # the too-heavy parcel: infeasible
    doc = json.loads(out.read_text())
    assert rfc7946_errors(doc) == []
    plan = json.loads(run.stdout)
    assert sum(f["properties"]["kind"] == "sortie" for f in doc["features"]) == len(
        plan["sorties"]
    )


def test_http_plan_as_geojson(client) -> None:
    body = city(6)
    r = client.post("/v1/routes/plan?format=geojson", json=body)
    assert r.status_code == 200, r.text
    assert r.headers["content-type"].startswith(MEDIA_TYPE)
    doc = r.json()
    assert rfc7946_errors(doc) == []
    assert sum(f["properties"]["kind"] == "delivery" for f in doc["features"]) == 6
    plain = client.post("/v1/routes/plan", json=body)
    assert plain.headers["content-type"].startswith("application/json")
    assert "sorties" in plain.json()
    # Content negotiation: the Accept header alone asks for GeoJSON too.
    negotiated = client.post(
        "/v1/routes/plan", json=body, headers={"Accept": "application/geo+json"}
    )
    assert negotiated.headers["content-type"].startswith(MEDIA_TYPE)
    assert rfc7946_errors(negotiated.json()) == []
    preferred_json = client.post(
        "/v1/routes/plan", json=body,
        headers={"Accept": "application/json, application/geo+json;q=0.5"},
    )  # fmt: skip
    assert "sorties" in preferred_json.json()
    bad = client.post("/v1/routes/plan?format=kml", json=body)
    assert bad.status_code == 422


def test_plan_with_no_sortie_is_still_valid() -> None:
    req, resp = synthetic(city(5), per_sortie=2)
    reasons = [{"id": d.id, "reason": "no drone carries it"} for d in req.deliveries]
    nothing = type(resp).model_validate(
        resp.model_copy(update={"sorties": [], "unserved": reasons}).model_dump(by_alias=True)
    )
    doc = plan_geojson(req, nothing)
    assert rfc7946_errors(doc) == []
    assert all(f["properties"].get("unserved", False) for f in doc["features"][1:])

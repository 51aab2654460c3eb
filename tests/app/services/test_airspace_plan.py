"""No-fly zones through the plan service (issue 20): legs around zones, priced on the path."""

from __future__ import annotations

import itertools
import json
import math

import pytest
import shapely

from app.render.geojson import plan_geojson
from app.schemas.energy import MissionRequest
from app.schemas.routes import EvaluateRequest, PlanRequest
from app.services.energy import mission
from app.services.evaluate import evaluate
from app.services.plan import plan
from energy import InfeasibleError
from tests.app.checks import rfc7946_errors

BOX = [[400, -200], [600, -200], [600, 200], [400, 200]]
WALL = [[-200, 900], [200, 900], [200, 1300], [-200, 1300]]


def _body(**extra) -> dict:
    return {
        "depot": {"id": "hub", "x_m": 0, "y_m": 0},
        "deliveries": [
            {"id": "behind", "x_m": 1000, "y_m": 0, "payload_kg": 1.0},
            {"id": "inside", "x_m": 500, "y_m": 0, "payload_kg": 1.0},
            {"id": "free", "x_m": -300, "y_m": 400, "payload_kg": 0.5},
            {"id": "far", "x_m": 50, "y_m": 1600, "payload_kg": 0.7},
        ],
        "fleet": [{"drone": "octo-16", "count": 2}],
        "airspace": {"buffer_m": 40.0, "no_fly_zones": [
            {"id": "A", "polygon": BOX},
            {"id": "B", "polygon": {"type": "Polygon", "coordinates": [WALL]}},
        ]},
        "solver": {"method": "exact", "time_limit_s": 5},
        **extra,
    }  # fmt: skip


def _zones() -> list[shapely.Polygon]:
    return [shapely.Polygon(BOX), shapely.Polygon(WALL)]


def test_legs_go_around_zones_and_keep_the_buffer() -> None:
    req = PlanRequest.model_validate(_body())
    resp = plan(req)
    assert [(u.id, "'A'" in u.reason and "inside" in u.reason) for u in resp.unserved] == [
        ("inside", True)
    ]
    served = {k for s in resp.sorties for k in s.stops}
    assert served == {"behind", "free", "far"}
    bent = 0
    for s in resp.sorties:
        for leg in s.legs:
            line = shapely.LineString(leg.path)
            length = sum(math.dist(a, b) for a, b in zip(leg.path, leg.path[1:], strict=False))
            assert leg.distance_m == pytest.approx(length, rel=1e-12)
            assert all(z.distance(line) >= 40.0 - 1e-6 for z in _zones())
            bent += len(leg.path) > 2
            (x0, y0), (x1, y1) = leg.path[0], leg.path[1]
            first = math.degrees(math.atan2(x1 - x0, y1 - y0)) % 360.0
            assert leg.heading_deg == pytest.approx(first, abs=1e-6)  # its first segment
    assert bent >= 2  # out to "behind" and back both bend around A


WIND = {"wind": {"speed_mps": 6.0, "from_deg": 250}}


@pytest.mark.parametrize("conditions", [None, WIND], ids=["calm", "wind"])
def test_plan_energy_equals_evaluate_and_the_missions_of_its_segments(conditions) -> None:
    extra = {} if conditions is None else {"conditions": conditions}
    body = _body(**extra)
    body["deliveries"][0]["time_window"] = {"earliest_s": 300.0, "latest_s": 3000.0}
    req = PlanRequest.model_validate(body)
    resp = plan(req)
    given = [{"drone": s.drone, "stops": s.stops} for s in resp.sorties]
    ev = evaluate(EvaluateRequest.model_validate({**body, "sorties": given}))
    assert ev.total_energy_j == pytest.approx(resp.total_energy_j, rel=1e-9)
    total = 0.0
    bent = 0
    for s in resp.sorties:
        for leg in s.legs:
            bent += len(leg.path) > 2
            leg_j = leg_s = 0.0
            for a, b in itertools.pairwise(leg.path):
                track = math.degrees(math.atan2(b[0] - a[0], b[1] - a[1])) % 360.0
                m = mission(MissionRequest.model_validate(
                    {"drone": s.drone, "payload_kg": leg.payload_kg, "distance_m": math.dist(a, b),
                     "heading_deg": track, **extra}
                ))  # fmt: skip
                leg_j += m.energy_j
                leg_s += m.flight_time_s
            # Each segment on its own heading: energy and time of the leg, and of the plan.
            assert leg.energy_j == pytest.approx(leg_j, rel=1e-6)
            assert leg.time_s == pytest.approx(leg_s, rel=1e-6)
            total += leg_j
    assert bent >= 2
    assert total == pytest.approx(resp.total_energy_j, rel=1e-6)


def test_evaluate_names_the_zone_of_a_stop_inside_it() -> None:
    given = [{"drone": "octo-16", "stops": ["inside", "free"]}]
    ev = evaluate(EvaluateRequest.model_validate({**_body(), "sorties": given}))
    assert ev.status == "infeasible"
    assert any("delivery inside: inside no-fly zone 'A'" in v for v in ev.violations)


def test_depot_inside_a_zone_is_a_422_naming_it_over_http(client) -> None:
    body = _body()
    body["airspace"]["no_fly_zones"].append({"id": "home", "polygon": [[-9, -9], [9, -9], [9, 9]]})
    r = client.post("/v1/routes/plan", json=body)
    assert r.status_code == 422
    problem = r.json()
    assert "'home'" in problem["detail"]
    assert "no_fly_zones" in json.dumps(problem)


def test_a_delivery_walled_in_is_unreachable_naming_the_zone() -> None:
    ring = {"type": "Polygon", "coordinates": [
        [[-1000, 2000], [1000, 2000], [1000, 4000], [-1000, 4000]],
        [[-500, 2500], [500, 2500], [500, 3500], [-500, 3500]]]}  # fmt: skip
    body = _body()
    body["deliveries"].append({"id": "walled", "x_m": 0, "y_m": 3000, "payload_kg": 0.5})
    body["airspace"]["no_fly_zones"].append({"id": "R", "polygon": ring})
    resp = plan(PlanRequest.model_validate(body))
    reasons = {u.id: u.reason for u in resp.unserved}
    assert "unreachable" in reasons["walled"] and "'R'" in reasons["walled"]


def test_depot_inside_a_zone_is_refused_naming_the_field() -> None:
    body = _body()
    body["airspace"]["no_fly_zones"].append({"id": "home", "polygon": [[-9, -9], [9, -9], [9, 9]]})
    with pytest.raises(InfeasibleError) as exc:
        plan(PlanRequest.model_validate(body))
    assert exc.value.field == "airspace.no_fly_zones.2" and "'home'" in str(exc.value)


def test_zones_in_wind_keep_the_buffer_and_serve_what_can_be_reached() -> None:
    resp = plan(PlanRequest.model_validate(_body(conditions=WIND)))
    assert [u.id for u in resp.unserved] == ["inside"]
    for s in resp.sorties:
        for leg in s.legs:
            line = shapely.LineString(leg.path)
            assert all(z.distance(line) >= 40.0 - 1e-6 for z in _zones())


def test_geojson_follows_the_paths_and_draws_the_zones() -> None:
    req = PlanRequest.model_validate(_body())
    resp = plan(req)
    doc = json.loads(json.dumps(plan_geojson(req, resp)))
    assert rfc7946_errors(doc, geo=False) == []
    zones = [f for f in doc["features"] if f["properties"]["kind"] == "no_fly_zone"]
    assert [z["properties"]["id"] for z in zones] == ["A", "B"]
    assert all(z["geometry"]["coordinates"][0][0] == z["geometry"]["coordinates"][0][-1]
               for z in zones)  # fmt: skip
    for f in doc["features"]:
        if f["properties"]["kind"] == "sortie":
            line = shapely.LineString(f["geometry"]["coordinates"])
            assert all(z.distance(line) >= 40.0 - 1e-3 for z in _zones())


def test_lat_lon_paths_come_back_in_lon_lat() -> None:
    # A square zone straight between a Davis hub and its delivery.
    zone = [[-121.752, 38.538], [-121.748, 38.538], [-121.748, 38.542], [-121.752, 38.542]]
    body = {
        "depot": {"id": "hub", "lat": 38.54, "lon": -121.76},
        "deliveries": [{"id": "p", "lat": 38.54, "lon": -121.74, "payload_kg": 1.0}],
        "fleet": [{"drone": "octo-16"}],
        "airspace": {"buffer_m": 20, "no_fly_zones": [{"id": "Z", "polygon": zone}]},
        "solver": {"method": "exact", "time_limit_s": 3},
    }
    resp = plan(PlanRequest.model_validate(body))
    leg = resp.sorties[0].legs[0]
    assert leg.path[0] == pytest.approx([-121.76, 38.54]) and leg.path[-1] == pytest.approx(
        [-121.74, 38.54]
    )
    assert len(leg.path) > 2
    assert all(not shapely.Polygon(zone).contains(shapely.Point(p)) for p in leg.path)


def test_png_and_html_draw_the_zones_and_follow_the_paths() -> None:
    import matplotlib.pyplot as plt

    from app.render.html_map import plan_map_html
    from app.render.png import GID_SORTIE, GID_ZONE, plan_figure

    req = PlanRequest.model_validate(_body())
    resp = plan(req)
    fig = plan_figure(req, resp)
    try:
        ax = fig.axes[0]
        assert len([p for p in ax.patches if p.get_gid() == GID_ZONE]) == 2
        lines = [ln for ln in ax.lines if ln.get_gid() == GID_SORTIE]
        # Each sortie's line has one vertex per path point (bent legs add corners).
        want = sorted(1 + sum(len(leg.path) - 1 for leg in s.legs) for s in resp.sorties)
        assert sorted(len(ln.get_xdata()) for ln in lines) == want
    finally:
        plt.close(fig)
    geo = {
        "depot": {"id": "hub", "lat": 38.54, "lon": -121.76},
        "deliveries": [{"id": "p", "lat": 38.54, "lon": -121.74, "payload_kg": 1.0}],
        "fleet": [{"drone": "octo-16"}],
        "airspace": {"no_fly_zones": [{"id": "Zed", "polygon": [
            [-121.752, 38.538], [-121.748, 38.538], [-121.748, 38.542]]}]},
        "solver": {"method": "exact", "time_limit_s": 3},
    }  # fmt: skip
    greq = PlanRequest.model_validate(geo)
    page = plan_map_html(greq, plan(greq))
    assert "no-fly zone <b>Zed</b>" in page


def test_mission_from_origin_to_destination_goes_around_the_zones_in_wind(client) -> None:
    body = {"drone": "octo-16", "payload_kg": 1.0, "conditions": WIND,
            "origin": {"x_m": 0, "y_m": 0}, "destination": {"x_m": 1000, "y_m": 0},
            "airspace": _body()["airspace"]}  # fmt: skip
    r = client.post("/v1/energy/mission", json=body)
    assert r.status_code == 200, r.text
    out = r.json()
    path = out["path"]
    assert len(path) > 2 and path[0] == [0, 0] and path[-1] == [1000, 0]
    line = shapely.LineString(path)
    assert all(z.distance(line) >= 40.0 - 1e-6 for z in _zones())
    assert out["distance_m"] == pytest.approx(
        sum(math.dist(a, b) for a, b in itertools.pairwise(path)), rel=1e-12)
    # The same as the missions of its segments, each on its own heading.
    parts = []
    for a, b in itertools.pairwise(path):
        track = math.degrees(math.atan2(b[0] - a[0], b[1] - a[1])) % 360.0
        parts.append(mission(MissionRequest.model_validate(
            {"drone": "octo-16", "payload_kg": 1.0, "distance_m": math.dist(a, b),
             "heading_deg": track, "conditions": WIND})))  # fmt: skip
    assert out["energy_breakdown_j"]["cruise"] == pytest.approx(
        sum(p.energy_breakdown_j.cruise for p in parts), rel=1e-12)
    straight = client.post("/v1/energy/mission", json={**body, "airspace": None}).json()
    assert straight["path"] == [[0, 0], [1000, 0]] and straight["distance_m"] == 1000
    assert straight["energy_j"] < out["energy_j"]


@pytest.mark.parametrize(("change", "field"), [
    ({"destination": {"x_m": 500, "y_m": 0}}, "airspace.no_fly_zones.0"),
    ({"distance_m": 100.0}, "distance_m"),
    ({"heading_deg": 90.0}, "heading_deg"),
    ({"destination": None}, "destination"),
    ({"origin": None, "destination": None, "distance_m": 100.0}, "airspace"),
])  # fmt: skip
def test_mission_route_errors_name_the_field(client, change, field) -> None:
    body = {"drone": "octo-16", "payload_kg": 1.0, "origin": {"x_m": 0, "y_m": 0},
            "destination": {"x_m": 1000, "y_m": 0}, "airspace": _body()["airspace"]}  # fmt: skip
    body = {k: v for k, v in {**body, **change}.items() if v is not None}
    r = client.post("/v1/energy/mission", json=body)
    assert r.status_code == 422, r.text
    locs = [".".join(str(x) for x in e["loc"] if x != "body") for e in r.json()["errors"]]
    assert field in locs

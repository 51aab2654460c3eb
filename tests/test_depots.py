"""Several depots through the plan service (issue 20): each fleet entry flies from its hub.

The exact plan over the hubs is checked against a brute force in
``tests/routing/exact/test_multi_depot.py``; here: the request's shape, every sortie flown
from its own hub as the single-depot service would price it, and the clear 422s for what
several depots do not take yet.
"""

from __future__ import annotations

import copy

import pytest
from pydantic import ValidationError

from app.schemas.routes import EvaluateRequest, PlanRequest
from app.services.evaluate import evaluate
from app.services.plan import plan
from energy import InfeasibleError

HUBS = [{"id": "west", "x_m": -2500, "y_m": 0}, {"id": "east", "x_m": 2500, "y_m": 300}]
SPOTS = [(-3000, 800, 1.0), (-2000, -900, 0.5), (2800, 1000, 1.2), (2000, -700, 0.8),
         (0, 200, 0.4), (-500, 1500, 0.9)]  # fmt: skip


def _body(**extra) -> dict:
    return {
        "depots": copy.deepcopy(HUBS),
        "deliveries": [{"id": f"d{k}", "x_m": x, "y_m": y, "payload_kg": q}
                       for k, (x, y, q) in enumerate(SPOTS)],
        "fleet": [{"drone": "octo-16", "count": 1, "depot": "west"},
                  {"drone": "m100", "count": 1, "depot": "east"}],
        "solver": {"method": "exact", "time_limit_s": 5},
        **extra,
    }


def test_each_sortie_flies_from_its_hub_priced_as_from_that_depot() -> None:
    resp = plan(PlanRequest.model_validate(_body()))
    assert resp.status == "optimal" and resp.method == "exact"
    hub_of = {0: "west", 1: "east"}
    total = 0.0
    for s in resp.sorties:
        assert s.depot == hub_of[s.fleet_index]
        assert s.legs[0].from_ == s.depot and s.legs[-1].to == s.depot
        # The same sortie evaluated by the single-depot service with its hub as the depot.
        one = _body()
        del one["depots"]
        one["depot"] = next(h for h in HUBS if h["id"] == s.depot)
        one["fleet"] = [{k: v for k, v in e.items() if k != "depot"} for e in one["fleet"]]
        one["sorties"] = [{"drone": s.drone, "stops": s.stops}]
        ev = evaluate(EvaluateRequest.model_validate(one))
        assert ev.sorties[0].energy_j == pytest.approx(s.energy_j, rel=1e-9)
        total += s.energy_j
    assert total == pytest.approx(resp.total_energy_j, rel=1e-12)
    served = sorted(i for s in resp.sorties for i in s.stops)
    assert served + sorted(u.id for u in resp.unserved) == sorted(f"d{k}" for k in range(6))
    assert {s.depot for s in resp.sorties} == {"west", "east"}


def test_a_plan_request_with_depots_reads_back_as_itself() -> None:
    req = PlanRequest.model_validate(_body())
    again = PlanRequest.model_validate_json(req.model_dump_json())
    assert again.depots == req.depots and again.depot == req.depots[0]


def test_one_item_depots_is_the_depot() -> None:
    single = _body(fleet=[{"drone": "octo-16", "count": 2}])
    single["depots"] = single["depots"][:1]
    as_list = plan(PlanRequest.model_validate(single))
    single["depot"] = single.pop("depots")[0]
    as_depot = plan(PlanRequest.model_validate(single))
    assert as_list.total_energy_j == pytest.approx(as_depot.total_energy_j, rel=1e-12)


@pytest.mark.parametrize(("change", "loc"), [
    ({"depot": HUBS[1]}, ("depots",)),
    ({"fleet": [{"drone": "octo-16"}, {"drone": "m100", "depot": "east"}]}, ("fleet", 0, "depot")),
    ({"fleet": [{"drone": "octo-16", "depot": "north"}]}, ("fleet", 0, "depot")),
    ({"depots": [HUBS[0], {**HUBS[1], "id": "west"}]}, ("depots", 1, "id")),
    ({"depots": [HUBS[0], {"id": "east", "lat": 38.5, "lon": -121.7}]}, ("depots", 1)),
])  # fmt: skip
def test_bad_depots_name_the_field(change, loc) -> None:
    with pytest.raises(ValidationError) as exc:
        PlanRequest.model_validate(_body(**change))
    assert exc.value.errors()[0]["loc"] == loc


def test_the_heuristic_plans_several_depots_too() -> None:
    body = _body(solver={"method": "heuristic", "time_limit_s": 2})
    resp = plan(PlanRequest.model_validate(body))
    exact = plan(PlanRequest.model_validate(_body()))
    assert resp.method == "heuristic" and resp.status == "feasible"
    assert sorted(i for s in resp.sorties for i in s.stops) == sorted(
        i for s in exact.sorties for i in s.stops)
    assert resp.total_energy_j >= exact.total_energy_j * (1 - 1e-9)
    for s in resp.sorties:
        assert s.legs[0].from_ == s.depot == {0: "west", 1: "east"}[s.fleet_index]


def _timed_body(method: str = "auto") -> dict:
    body = _body(solver={"method": method, "time_limit_s": 3})
    for k, d in enumerate(body["deliveries"]):
        d["time_window"] = {"earliest_s": 300 * k, "latest_s": 300 * k + 900}
    body["fleet"][0].update(shift_s=3000, battery_swap_s=120, count=2)
    body["fleet"][1].update(battery_swap_s=60)
    return body


def test_several_depots_with_windows_shifts_and_swaps_round_trip_through_evaluate() -> None:
    body = _timed_body()
    resp = plan(PlanRequest.model_validate(body))
    assert resp.status == "feasible" and resp.method == "heuristic" and not resp.unserved
    window = {d["id"]: d["time_window"] for d in body["deliveries"]}
    for day in resp.schedule:
        for st in day.stops:
            w = window[st.id]
            assert w["earliest_s"] - 1e-6 <= st.arrive_s + st.wait_s <= w["latest_s"] + 1e-6
        assert day.end_s <= (3000 + 1e-6 if day.fleet_index == 0 else float("inf"))
    for s in resp.sorties:
        assert s.depot == ("west", "east")[s.fleet_index] and s.legs[0].from_ == s.depot
    ev = evaluate(EvaluateRequest.model_validate({**body, "sorties": _given(resp)}))
    assert ev.status == "feasible" and not ev.violations
    assert ev.total_energy_j == pytest.approx(resp.total_energy_j, rel=1e-9)
    assert ev.makespan_s == pytest.approx(resp.makespan_s, rel=1e-9)


def test_evaluate_in_time_names_a_window_the_given_sorties_miss() -> None:
    body = _timed_body()
    # d0 (window 0..900 s) flown after d5 (1500..2400 s) on one sortie: d0 is late.
    given = [{"drone": "octo-16", "stops": ["d5", "d0", "d1"], "depot": "west"},
             {"drone": "octo-16", "stops": ["d2"]}, {"drone": "m100", "stops": ["d3"]},
             {"drone": "m100", "stops": ["d4"]}]  # fmt: skip
    ev = evaluate(EvaluateRequest.model_validate({**body, "sorties": given}))
    assert ev.status == "infeasible"
    assert ev.violations and all("time window" in v for v in ev.violations), ev.violations
    assert any(v.startswith("delivery d0:") for v in ev.violations)


def test_several_depots_in_time_refuse_only_the_exact_method(client) -> None:
    with pytest.raises(InfeasibleError) as exc:
        plan(PlanRequest.model_validate(_timed_body("exact")))
    assert exc.value.field == "depots"
    r = client.post("/v1/routes/plan", json=_timed_body("exact"))
    assert r.status_code == 422 and "depots" in str(r.json())
    r = client.post("/v1/routes/plan", json=_timed_body("heuristic"))
    assert r.status_code == 200, r.text


def _given(resp) -> list[dict]:
    return [{"drone": s.drone, "stops": s.stops, "depot": s.depot, "vehicle": s.vehicle}
            for s in resp.sorties]  # fmt: skip


def test_plan_then_evaluate_with_several_depots_gives_the_same_energy() -> None:
    resp = plan(PlanRequest.model_validate(_body()))
    ev = evaluate(EvaluateRequest.model_validate(_body(sorties=_given(resp))))
    assert ev.status == "feasible" and not ev.violations
    assert ev.total_energy_j == pytest.approx(resp.total_energy_j, rel=1e-9)
    assert [(s.depot, s.stops) for s in ev.sorties] == [(s.depot, s.stops) for s in resp.sorties]
    for a, b in zip(ev.sorties, resp.sorties, strict=True):
        assert a.energy_j == pytest.approx(b.energy_j, rel=1e-9)
        assert a.legs[0].from_ == a.depot and a.legs[-1].to == a.depot


def _one_depot_energy(depot: dict, stops: list[str]) -> float:
    one = _body(fleet=[{"drone": "octo-16", "count": 1}])
    del one["depots"]
    one["depot"] = depot
    one["sorties"] = [{"drone": "octo-16", "stops": stops}]
    return evaluate(EvaluateRequest.model_validate(one)).total_energy_j


def test_evaluate_prices_each_sortie_from_the_depot_it_names() -> None:
    # One drone type at both hubs: the same stops cost what they cost from the named hub.
    fleet = [{"drone": "octo-16", "count": 1, "depot": "west"},
             {"drone": "octo-16", "count": 1, "depot": "east"}]  # fmt: skip
    west = [{"drone": "octo-16", "stops": ["d0", "d1", "d4", "d5"], "depot": "west"},
            {"drone": "octo-16", "stops": ["d2", "d3"], "depot": "east"}]  # fmt: skip
    east = [{**west[0], "depot": "east"}, {**west[1], "depot": "west"}]
    a = evaluate(EvaluateRequest.model_validate(_body(fleet=fleet, sorties=west)))
    b = evaluate(EvaluateRequest.model_validate(_body(fleet=fleet, sorties=east)))
    assert a.status == b.status == "feasible"
    for ev, given in ((a, west), (b, east)):
        for s, g in zip(ev.sorties, given, strict=True):
            assert s.depot == g["depot"] and s.fleet_index == ("west", "east").index(g["depot"])
            hub = next(h for h in HUBS if h["id"] == g["depot"])
            assert s.energy_j == pytest.approx(_one_depot_energy(hub, g["stops"]), rel=1e-9)
    # Flying each group from its nearer hub is cheaper: the hub really changes the price.
    assert a.total_energy_j < b.total_energy_j


def test_evaluate_with_several_depots_names_what_breaks() -> None:
    given = [{"drone": "octo-16", "stops": ["d0", "d1", "d4", "d5"]},
             {"drone": "m100", "stops": ["d3", "d4"]}]  # fmt: skip
    ev = evaluate(EvaluateRequest.model_validate(_body(sorties=given)))
    assert ev.status == "infeasible"
    assert any("d4 is served 2 times" in v for v in ev.violations), ev.violations
    assert any("d2 is not served" in v for v in ev.violations)
    # The depot may be left out when the drone flies from one hub only: it is that hub.
    assert [s.depot for s in ev.sorties] == ["west", "east"]


@pytest.mark.parametrize(("fleet", "sortie"), [
    (None, {"drone": "octo-16", "stops": ["d0"], "depot": "north"}),
    (None, {"drone": "octo-16", "stops": ["d0"], "depot": "east"}),
    ([{"drone": "octo-16", "depot": "west"}, {"drone": "octo-16", "depot": "east"}],
     {"drone": "octo-16", "stops": ["d0"]}),
])  # fmt: skip
def test_a_bad_sortie_depot_is_a_422_naming_it(fleet, sortie, client) -> None:
    first = {"drone": "octo-16", "stops": ["d1"], "depot": "west"}
    body = _body(sorties=[first, sortie],
                 **({"fleet": fleet} if fleet else {}))
    with pytest.raises(InfeasibleError) as exc:
        evaluate(EvaluateRequest.model_validate(body))
    assert exc.value.field == "sorties.1.depot"
    r = client.post("/v1/routes/evaluate", json=body)
    assert r.status_code == 422, r.text
    assert ["body", "sorties", 1, "depot"] in [e["loc"] for e in r.json()["errors"]]


def test_plan_then_evaluate_with_several_depots_over_http(client) -> None:
    plan_out = client.post("/v1/routes/plan", json=_body())
    assert plan_out.status_code == 200, plan_out.text
    given = [{k: s[k] for k in ("drone", "stops", "depot", "vehicle")}
             for s in plan_out.json()["sorties"]]  # fmt: skip
    r = client.post("/v1/routes/evaluate", json=_body(sorties=given))
    assert r.status_code == 200, r.text
    assert r.json()["status"] == "feasible"
    assert r.json()["total_energy_j"] == pytest.approx(plan_out.json()["total_energy_j"],
                                                       rel=1e-9)


def test_the_maps_draw_every_hub() -> None:
    from app.render.geojson import plan_geojson
    from app.render.html_map import plan_map_html
    from app.render.png import plan_figure

    # Geographic, for the HTML map: metres become degrees about Davis.
    body = _body()
    for p in [*body["depots"], *body["deliveries"]]:
        p["lat"], p["lon"] = 38.54 + p.pop("y_m") / 111_000.0, -121.76 + p.pop("x_m") / 87_000.0
    req = PlanRequest.model_validate(body)
    resp = plan(req)
    doc = plan_geojson(req, resp)
    drawn = {f["properties"]["id"]: f["geometry"]["coordinates"] for f in doc["features"]
             if f["properties"].get("kind") == "depot"}  # fmt: skip
    assert set(drawn) == {h["id"] for h in body["depots"]}
    for h in body["depots"]:
        assert drawn[h["id"]] == pytest.approx([h["lon"], h["lat"]], abs=1e-6)
    page = plan_map_html(req, resp)
    assert all(f"depot {h['id']}" in page for h in body["depots"])
    fig = plan_figure(req, resp)
    squares = [c for ax in fig.axes for c in ax.collections
               if len(c.get_sizes()) and c.get_sizes()[0] == 110]  # fmt: skip
    assert len(squares) == len(body["depots"])


def test_a_several_depot_plan_over_http(client) -> None:
    r = client.post("/v1/routes/plan", json=_body())
    assert r.status_code == 200, r.text
    out = r.json()
    assert {s["depot"] for s in out["sorties"]} == {"west", "east"}
    geo = client.post("/v1/routes/plan", json=_body(), headers={"Accept": "application/geo+json"})
    assert geo.status_code == 200
    assert sum(f["properties"].get("kind") == "depot" for f in geo.json()["features"]) == 2


def test_a_one_depot_evaluate_checks_a_sortie_depot_too() -> None:
    body = _body(fleet=[{"drone": "octo-16", "count": 1}])
    body["depot"] = body.pop("depots")[0]
    body["sorties"] = [{"drone": "octo-16", "stops": [f"d{k}"], "depot": "west"}
                       for k in range(6)]  # fmt: skip
    assert evaluate(EvaluateRequest.model_validate(body)).sorties[0].stops == ["d0"]
    body["sorties"][2]["depot"] = "east"
    with pytest.raises(InfeasibleError) as exc:
        evaluate(EvaluateRequest.model_validate(body))
    assert exc.value.field == "sorties.2.depot"


def test_several_depot_plans_report_a_lower_bound_and_its_kind() -> None:
    exact = plan(PlanRequest.model_validate(_body()))
    assert exact.status == "optimal" and exact.bound_kind is not None
    assert exact.lower_bound_j == pytest.approx(exact.total_energy_j, rel=1e-9)
    assert exact.gap == pytest.approx(0.0, abs=1e-9)
    heuristic = plan(PlanRequest.model_validate(
        _body(solver={"method": "heuristic", "time_limit_s": 2})))
    assert heuristic.bound_kind is not None and heuristic.lower_bound_j is not None
    # Over every assignment to the hubs, so never above the proven optimum either.
    assert 0.0 < heuristic.lower_bound_j <= exact.total_energy_j * (1 + 1e-9)
    assert heuristic.gap == pytest.approx(
        1 - heuristic.lower_bound_j / heuristic.total_energy_j, abs=1e-9)
    timed = plan(PlanRequest.model_validate(_timed_body()))
    assert timed.bound_kind.startswith("untimed relaxation")
    assert 0.0 < timed.lower_bound_j <= timed.total_energy_j * (1 + 1e-9)

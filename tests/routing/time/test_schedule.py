"""Plans in time: every leg, stop, window, swap and shift re-checked on every plan.

Two independent checks run on each plan: ``routing.check.schedule`` (recomputes every
time from distance / ground speed with the energy core, no cost-model time) and, here, the
response itself (each leg's arrive_s − depart_s against distance_m / speed_mps, windows on
the visit starts, swaps and shifts per drone).
"""

from __future__ import annotations

import copy
import dataclasses
import itertools
import re

import numpy as np
import pytest

import routing
from app.schemas.routes import EvaluateRequest, PlanRequest
from app.services.evaluate import evaluate
from app.services.plan import plan
from app.services.problem import build_problem
from routing.check.schedule import evaluate_schedule
from routing.time.schedule import build_schedule, sortie_profile
from routing.time.timed import solve_timed
from tests.routing.factories import timed_request as request

REL = 1e-9


def check_response(body: dict, resp) -> None:
    """The response's own times: legs, stops, windows, swaps, shifts, makespan."""
    req = PlanRequest.model_validate(body)
    by_id = {d.id: d for d in req.deliveries}
    cond = req.conditions
    alt = 0.0 if cond is None or cond.cruise_altitude_m is None else cond.cruise_altitude_m
    climb = alt / (3.0 if cond is None else cond.climb_rate_mps)
    descent = alt / (2.0 if cond is None else cond.descent_rate_mps)
    ends = []
    for s in resp.sorties:
        assert s.vehicle_id is not None and s.vehicle_id.startswith(f"{s.drone}#")
        assert s.legs[0].depart_s == pytest.approx(s.start_s + climb, rel=REL, abs=1e-6)
        assert s.legs[-1].arrive_s == pytest.approx(s.end_s - descent, rel=REL, abs=1e-6)
        for leg in s.legs:
            assert leg.arrive_s - leg.depart_s == pytest.approx(
                leg.distance_m / leg.speed_mps, rel=1e-7, abs=1e-6)
        for leg, nxt in zip(s.legs, s.legs[1:], strict=False):
            d = by_id[leg.to]
            ground = nxt.depart_s - leg.arrive_s
            assert ground >= descent + d.hover_s + climb - 1e-6
            visit = nxt.depart_s - (descent + d.hover_s + climb)
            if d.time_window is not None:
                assert d.time_window.earliest_s - 1e-6 <= visit <= d.time_window.latest_s + 1e-6
        ends.append(s.end_s)
    assert resp.makespan_s == pytest.approx(max(ends, default=0.0), rel=REL)
    for day in resp.schedule:
        entry = req.fleet[day.fleet_index]
        flights = [resp.sorties[i] for i in day.sorties]
        assert all(f.vehicle_id == day.vehicle_id for f in flights)
        assert [f.sortie_of_vehicle for f in flights] == list(range(len(flights)))
        for a, b in itertools.pairwise(flights):
            assert b.start_s - a.end_s >= entry.battery_swap_s - 1e-6
        if entry.shift_s is not None:
            assert flights[-1].end_s <= entry.shift_s + 1e-6
    for day in resp.schedule:
        for st in day.stops:
            assert st.hover_wait_s == st.wait_s >= 0.0
    served = [i for s in resp.sorties for i in s.stops]
    assert len(served) == len(set(served))
    assert set(served) | {u.id for u in resp.unserved} == set(by_id)


def check_routing(body: dict) -> routing.Result:
    """The same plan through routing, its schedule re-checked by evaluate_schedule."""
    data, *_ = build_problem(PlanRequest.model_validate(body))
    res = routing.solve(data, "auto", 1.0)
    sched = res.schedule if res.schedule is not None else build_schedule(data, res.sorties)
    check = evaluate_schedule(data, sched)
    assert check.violations == ()
    served = {i for s in res.sorties for i in s.stops}
    assert routing.evaluate(data, res.sorties, served=served).feasible
    return res


CASES = {
    "no time limits": request(8, 1),
    "windows": request(8, 2, windows=4),
    "windows, hover, altitude": request(
        8, 3, windows=3, hover_s=15.0, conditions={"cruise_altitude_m": 40}),
    "wind and windows": request(
        7, 4, windows=3, conditions={"wind": {"speed_mps": 5.0, "from_deg": 250.0},
                                     "cruise_altitude_m": 30}),
    "shift, two types": request(
        9, 5, windows=2, priorities=True,
        fleet=[{"drone": "octo-16", "count": 1, "battery_swap_s": 300.0, "shift_s": 2400.0},
               {"drone": "alta8", "count": 2, "battery_swap_s": 120.0, "shift_s": 1800.0}]),
    "heuristic, 30 deliveries": request(30, 6, windows=10),
}


@pytest.mark.parametrize("name", sorted(CASES))
def test_every_plan_keeps_its_times(name):
    body = CASES[name]
    resp = plan(PlanRequest.model_validate(body))
    check_response(body, resp)
    check_routing(body)


def test_impossible_window_is_unserved_with_its_reason():
    body = request(4, 7)
    body["deliveries"][0].update(x_m=3000.0, y_m=0.0, time_window={"earliest_s": 0.0,
                                                                  "latest_s": 30.0})
    resp = plan(PlanRequest.model_validate(body))
    assert resp.status == "infeasible"
    [u] = resp.unserved
    assert u.id == "p0"
    m = re.search(r"earliest possible arrival, ([\d.]+) s, is ([\d.]+) s after", u.reason)
    assert m and float(m.group(1)) - float(m.group(2)) == pytest.approx(30.0, abs=0.11)
    check_response(body, resp)


def test_battery_reason_in_wh_and_km():
    body = request(3, 8)
    body["deliveries"][0].update(x_m=40_000.0, y_m=0.0)
    resp = plan(PlanRequest.model_validate(body))
    [u] = resp.unserved
    m = re.search(r"needs ([\d.]+) Wh, ([\d.]+) Wh over the ([\d.]+) Wh usable battery of "
                  r"octo-16 \(([\d.]+) km beyond range\)", u.reason)
    assert m, u.reason
    need, over, usable, km = map(float, m.groups())
    assert need - usable == pytest.approx(over, abs=0.11)
    # Beyond range: a fraction over/need of the 80 km round trip, at most (stops cost too).
    assert 0 < km <= 80.0 * over / need + 0.1


def test_short_shift_drops_lowest_priority_first():
    body = request(6, 9, fleet=[{"drone": "octo-16", "count": 1, "shift_s": 900.0}],
                   side_m=5000.0)
    for k, d in enumerate(body["deliveries"]):
        d["priority"] = 2 if k < 2 else 0
    body["solver"]["method"] = "exact"
    resp = plan(PlanRequest.model_validate(body))
    served = {i for s in resp.sorties for i in s.stops}
    assert resp.unserved and {"p0", "p1"} <= served
    assert all(u.id not in ("p0", "p1") for u in resp.unserved)
    check_response(body, resp)


def test_forced_wait_is_hovered_and_priced():
    """Two drop-offs 150 m apart whose windows force a hover between them."""
    body = request(2, 10)
    body["deliveries"][0].update(x_m=1500.0, y_m=0.0, payload_kg=1.0,
                                 time_window={"earliest_s": 0.0, "latest_s": 200.0})
    body["deliveries"][1].update(x_m=1500.0, y_m=150.0, payload_kg=1.0,
                                 time_window={"earliest_s": 230.0, "latest_s": 260.0})
    body["fleet"] = [{"drone": "octo-16", "count": 1}]
    data, *_ = build_problem(PlanRequest.model_validate(body))
    res = solve_timed(data, "exact", 5.0)
    [ts] = res.schedule.sorties
    waits = [st.wait_s for st in ts.stops]
    assert ts.sortie.stops == (1, 2) and waits[0] == 0 and waits[1] > 0
    assert ts.stops[1].arrive_s + waits[1] == pytest.approx(230.0, rel=REL)
    power = float(routing.CostModel(data).hover_power_w(0, 1.0))
    assert ts.wait_energy_j == pytest.approx(waits[1] * power, rel=1e-9)
    assert evaluate_schedule(data, res.schedule).violations == ()
    resp = plan(PlanRequest.model_validate(body))
    price = data.cost.price_sortie(0, (1, 2))
    assert resp.sorties[0].energy_j == pytest.approx(price.energy_j + ts.wait_energy_j, rel=1e-9)
    check_response(body, resp)


def test_a_late_window_is_waited_for_on_the_ground():
    """One drop-off opening at 30 min: the drone takes off late and hovers 0 s."""
    body = request(1, 16)
    body["deliveries"][0].update(x_m=1200.0, y_m=0.0, payload_kg=1.0,
                                 time_window={"earliest_s": 1800.0, "latest_s": 2400.0})
    body["fleet"] = [{"drone": "octo-16", "count": 1}]
    resp = plan(PlanRequest.model_validate(body))
    [day] = resp.schedule
    [stop] = day.stops
    assert stop.hover_wait_s == 0.0
    assert stop.arrive_s == pytest.approx(1800.0, rel=1e-9)
    assert day.start_s > 1000.0
    assert resp.sorties[0].energy_breakdown_j is None or (
        resp.sorties[0].energy_breakdown_j.get("hover", 0.0) >= 0.0)
    check_response(body, resp)


def test_take_off_minimises_hover_and_evaluate_agrees():
    """No take-off time hovers less than the schedule's; the evaluate endpoint, given the
    plan's sorties, reports the same hover waits and energy, and the checker passes."""
    body = request(3, 17)
    for k, (x, e) in enumerate(((900.0, 400.0), (1000.0, 420.0), (1100.0, 900.0))):
        body["deliveries"][k].update(x_m=x, y_m=50.0 * k, payload_kg=0.6,
                                     time_window={"earliest_s": e, "latest_s": e + 60.0})
    body["fleet"] = [{"drone": "octo-16", "count": 1}]
    data, *_ = build_problem(PlanRequest.model_validate(body))
    from routing.time.schedule import times_at

    res = solve_timed(data, "exact", 5.0)
    assert evaluate_schedule(data, res.schedule).violations == ()
    for ts in res.schedule.sorties:
        p = sortie_profile(data, ts.sortie.vehicle_type, ts.sortie.stops)
        for take in np.linspace(0.0, p.latest_start_s, 25):
            stops, _, wait_j = times_at(p, float(take))
            if all(st.arrive_s + st.wait_s <= data.latest_s[st.delivery] + 1e-6
                   for st in stops):
                assert wait_j >= ts.wait_energy_j - 1e-9
    resp = plan(PlanRequest.model_validate(body))
    check_response(body, resp)
    ev_body = copy.deepcopy(body)
    ev_body["sorties"] = [{"drone": s.drone, "stops": s.stops, "vehicle": s.vehicle_id}
                          for s in resp.sorties]
    ev = evaluate(EvaluateRequest.model_validate(ev_body))
    assert ev.status == "feasible"
    assert ev.total_energy_j == pytest.approx(resp.total_energy_j, rel=1e-9)
    waits = sorted(st.hover_wait_s for d in resp.schedule for st in d.stops)
    assert sorted(st.hover_wait_s for d in ev.schedule for st in d.stops) == pytest.approx(
        waits, rel=1e-9, abs=1e-9)


def test_checker_catches_each_kind_of_violation():
    body = request(6, 11, windows=2, fleet=[{"drone": "octo-16", "count": 1,
                                            "battery_swap_s": 200.0, "shift_s": 7200.0}])
    data, *_ = build_problem(PlanRequest.model_validate(body))
    sched = routing.solve(data, "auto", 3.0).schedule
    assert len(sched.sorties) >= 2 and evaluate_schedule(data, sched).feasible

    def broken(k, **changes):
        bad = copy.deepcopy(sched)
        sorties = list(bad.sorties)
        sorties[k] = dataclasses.replace(sorties[k], **changes)
        return evaluate_schedule(data, dataclasses.replace(bad, sorties=tuple(sorties)))

    first, second = sched.sorties[0], sched.sorties[1]
    st = first.stops[0]
    late = dataclasses.replace(st, arrive_s=st.arrive_s + 5.0)
    assert any("arrives" in v for v in broken(0, stops=(late, *first.stops[1:])).violations)
    early = second.start_s - 100.0
    moved = broken(1, start_s=early).violations
    assert any("battery_swap_s" in v or "arrives" in v for v in moved)
    long = broken(1, end_s=8000.0).violations
    assert any("shift_s" in v for v in long) and any("lands" in v for v in long)
    j = first.stops[0].delivery
    data2 = dataclasses.replace(data, latest_s=np.where(np.arange(7) == j, 1.0, data.latest_s),
                                earliest_s=np.zeros(7))
    assert any("after latest_s" in v for v in evaluate_schedule(data2, sched).violations)


def test_untimed_plan_gets_a_schedule_and_is_deterministic():
    body = request(10, 12, fleet=[{"drone": "octo-16", "count": 3, "battery_swap_s": 90.0}])
    a = plan(PlanRequest.model_validate(body))
    b = plan(PlanRequest.model_validate(body))
    assert a.makespan_s > 0 and a.schedule
    key = [(s.vehicle_id, s.stops, s.start_s) for s in a.sorties]
    assert key == [(s.vehicle_id, s.stops, s.start_s) for s in b.sorties]
    check_response(body, a)
    data, *_ = build_problem(PlanRequest.model_validate(body))
    sorties = routing.solve(data, "auto", 2.0).sorties
    assert build_schedule(data, sorties) == build_schedule(data, sorties)


def test_evaluate_names_a_missed_window():
    body = request(3, 13)
    body["deliveries"][1]["time_window"] = {"earliest_s": 0.0, "latest_s": 20.0}
    body["sorties"] = [{"drone": "octo-16", "stops": ["p0", "p1", "p2"], "vehicle": "octo-16#0"}]
    resp = evaluate(EvaluateRequest.model_validate(body))
    assert resp.status == "infeasible"
    assert any("p1" in v and "window" in v for v in resp.violations)


def test_profile_energy_does_not_depend_on_take_off():
    """The scheduling premise: any take-off in [release, latest] flies the same energy."""
    body = request(3, 14, windows=3)
    data, *_ = build_problem(PlanRequest.model_validate(body))
    from routing.time.schedule import times_at

    for stops in ((1, 2, 3), (3, 1, 2), (2, 3)):
        p = sortie_profile(data, 0, stops)
        if not p.window_ok or p.latest_start_s < p.release_s:
            continue
        for take in np.linspace(p.release_s, p.latest_start_s, 4):
            _, end, wait_j = times_at(p, float(take))
            assert wait_j == pytest.approx(p.wait_energy_j, rel=1e-9, abs=1e-9)
            assert end - take == pytest.approx(p.duration_s, rel=1e-9)


def test_solve_dispatches_on_windows_and_shifts_only():
    body = request(6, 15)
    data, *_ = build_problem(PlanRequest.model_validate(body))
    assert routing.solve(data, "auto", 2.0).schedule is None
    shifted = dataclasses.replace(
        data, vehicle_types=tuple(dataclasses.replace(vt, shift_s=7200.0)
                                  for vt in data.vehicle_types))
    res = routing.solve(shifted, "auto", 2.0)
    assert res.schedule is not None and res.method_reason.startswith("time windows or shifts")
    windowed = dataclasses.replace(data, latest_s=np.r_[1e9, np.full(6, 5000.0)])
    assert routing.solve(windowed, "auto", 2.0).schedule is not None


def test_heuristic_keeps_high_priorities_when_the_shift_is_short():
    body = request(24, 16, fleet=[{"drone": "octo-16", "count": 1, "battery_swap_s": 120.0,
                                   "shift_s": 1800.0}], priorities=False)
    for k, d in enumerate(body["deliveries"]):
        d["priority"] = 5 if k % 4 == 0 else 0
    body["solver"]["method"] = "heuristic"
    resp = plan(PlanRequest.model_validate(body))
    served = {i for s in resp.sorties for i in s.stops}
    high = {d["id"] for d in body["deliveries"] if d["priority"] == 5}
    assert resp.status == "infeasible" and high <= served
    for u in resp.unserved:
        assert "shift" in u.reason or "busy" in u.reason, u.reason
    check_response(body, resp)
    check_routing(body)


def test_same_drone_in_two_fleet_entries_gets_distinct_labels():
    body = request(4, 17, fleet=[{"drone": "octo-16", "count": 2},
                                 {"drone": "octo-16", "count": 1, "shift_s": 5000.0}])
    data, *_ = build_problem(PlanRequest.model_validate(body))
    sorties = [routing.Sortie(0, (1,)), routing.Sortie(0, (2,)), routing.Sortie(1, (3, 4))]
    sched = build_schedule(data, sorties, drones=[0, 1, 0])
    labels = {ts.sortie.stops: ts.vehicle for ts in sched.sorties}
    assert labels == {(1,): "octo-16#0", (2,): "octo-16#1", (3, 4): "octo-16#2"}
    assert evaluate_schedule(data, sched).violations == ()


def mixed(seed: int) -> dict:
    """A random mix of every time feature: windows, hover, altitude, wind, shifts, swaps,
    priorities, one or two drone types."""
    rng = np.random.default_rng(100 + seed)
    n = int(rng.integers(12, 21))
    fleet = [{"drone": "octo-16", "count": int(rng.integers(1, 3)),
              "battery_swap_s": float(rng.uniform(0, 600)),
              "shift_s": float(rng.uniform(2400, 6000)) if rng.random() < 0.6 else None}]
    if rng.random() < 0.5:
        fleet.append({"drone": "alta8", "count": 1, "battery_swap_s": 120.0,
                      "shift_s": float(rng.uniform(1800, 4000))})
    cond = {"cruise_altitude_m": float(rng.uniform(20, 60))}
    if rng.random() < 0.5:
        cond["wind"] = {"speed_mps": float(rng.uniform(1, 6)),
                        "from_deg": float(rng.uniform(0, 360))}
    body = request(n, 200 + seed, windows=n // 3, fleet=fleet, hover_s=float(rng.uniform(0, 30)),
                   conditions=cond, priorities=True)
    body["solver"]["time_limit_s"] = 1.0
    return body


@pytest.mark.parametrize("seed", range(6))
def test_random_mixes_keep_every_time(seed):
    body = mixed(seed)
    resp = plan(PlanRequest.model_validate(body))
    check_response(body, resp)
    check_routing(body)
    for u in resp.unserved:
        assert re.search(r"\d s|Wh", u.reason), u.reason


def test_heuristic_on_a_tiny_instance_with_a_sortie_limit():
    """Fewer deliveries than the neighbour lists are long, one sortie per drone."""
    body = request(4, 3, windows=2, fleet=[{"drone": "octo-16", "count": 1, "shift_s": 7200.0}])
    body["max_sorties_per_drone"] = 1
    body["solver"]["method"] = "heuristic"
    resp = plan(PlanRequest.model_validate(body))
    assert len(resp.sorties) == 1
    check_response(body, resp)

"""Issues 22/17: evaluate's schedule and report read what pricing computed.

The cost model remembers the exact vertical power per (type, rate, mass), the search-grade
offsets and energies per sortie, and prices a batch of sorties at once; the schedule skips
the gaps of a drone's day that cannot hold a flight. None of it may change a number: the
answers are compared with the same ones computed with every cache off.
"""

from __future__ import annotations

import math
import random

import pytest

import energy.vertical
import routing.model.cost_model as cost_model
from app.schemas.routes import EvaluateRequest, PlanRequest
from app.services.evaluate import evaluate
from app.services.problem import build_problem
from app.services.report import report_sorties
from routing.model.result import Sortie
from routing.time import schedule as schedule_mod
from routing.time.schedule import TIME_TOL_S, _Drone, sortie_profile
from tests.app.factories import plan_body

WIND = {"cruise_altitude_m": 60, "wind": {"speed_mps": 5, "from_deg": 270}}


def _windy_evaluate(n: int, payloads: tuple[float, ...] = (0.4, 0.9, 1.7)) -> dict:
    """``n`` deliveries in wind, some with windows and hover, flown in 1-3 stop sorties;
    each 2-stop sortie must hover for its second window (the first closes before)."""
    rng = random.Random(7)
    deliveries = []
    for i in range(n):
        d = {"id": f"d{i}", "lat": 38.54 + rng.uniform(-0.02, 0.02),
             "lon": -121.76 + rng.uniform(-0.02, 0.02), "payload_kg": payloads[i % len(payloads)],
             "hover_s": 15.0 * (i % 2)}  # fmt: skip
        if i % 6 == 0:
            d["time_window"] = {"earliest_s": rng.uniform(0, 2000), "latest_s": 1e5}
        deliveries.append(d)
    sorties, i, size = [], 0, 0
    while i < n:
        k = min(size % 3 + 1, n - i)
        size += 1
        stops = deliveries[i:i + k]
        if k == 2:
            stops[0]["time_window"] = {"earliest_s": 0.0, "latest_s": 900.0}
            stops[1]["time_window"] = {"earliest_s": 1500.0, "latest_s": 1e5}
        sorties.append({"drone": "octo-16", "stops": [d["id"] for d in stops]})
        i += k
    return {"depot": {"id": "hub", "lat": 38.54, "lon": -121.76}, "deliveries": deliveries,
            "fleet": [{"drone": "octo-16", "count": 4}], "conditions": WIND,
            "sorties": sorties}  # fmt: skip


def _assert_same(a, b, path: str = "") -> None:
    """Equal structures; floats to 1e-12 relative (1e-9 absolute beside zero)."""
    if isinstance(a, dict):
        assert a.keys() == b.keys(), path
        for k in a:
            _assert_same(a[k], b[k], f"{path}.{k}")
    elif isinstance(a, list):
        assert len(a) == len(b), path
        for k, (x, y) in enumerate(zip(a, b, strict=True)):
            _assert_same(x, y, f"{path}[{k}]")
    elif isinstance(a, float) and isinstance(b, float):
        assert math.isclose(a, b, rel_tol=1e-12, abs_tol=1e-9), (path, a, b)
    else:
        assert a == b, (path, a, b)


def _no_caches(monkeypatch) -> None:
    # Every per-problem memo of the cost model stores nothing: each number is computed
    # where it is used, as before the caches.
    monkeypatch.setattr(cost_model, "_PRICE_CACHE_MAX", 0)


@pytest.mark.parametrize("arcs", [True, False], ids=["arc-series", "table"])
def test_windy_evaluate_reports_the_same_numbers_as_without_caches(monkeypatch, arcs) -> None:
    if not arcs:  # the per-arc series off: legs from the energy core's table, as at 2,000
        monkeypatch.setattr(cost_model, "_ARC_COEF_BUDGET", 0)
    body = _windy_evaluate(60)
    cached = evaluate(EvaluateRequest.model_validate(body)).model_dump()
    _no_caches(monkeypatch)
    fresh = evaluate(EvaluateRequest.model_validate(body)).model_dump()
    for r in (cached, fresh):
        r.pop("runtime_s")
    # Forced hovers, and (the 2-stop sorties crowd the windows) some left unplaced.
    assert any(st["wait_s"] > 0 for day in cached["schedule"] for st in day["stops"])
    assert cached["violations"] and len(cached["sorties"]) == len(body["sorties"])
    _assert_same(cached, fresh)


def test_windy_plan_report_is_the_same_as_without_caches(monkeypatch) -> None:
    body = plan_body(24, 1.0)
    body["conditions"] = WIND
    body["fleet"] = [{"drone": "octo-16", "count": 3}]
    req = PlanRequest.model_validate(body)
    # A plan's own sorties (2-3 stops each), reported as the plan endpoint reports them.
    sorties = [Sortie(0, tuple(range(k, min(k + 3, 25)))) for k in range(1, 25, 3)]

    def report() -> list[dict]:
        data, _, _, labels, ids = build_problem(req)
        out, sched, days = report_sorties(req, data, labels, ids, sorties)
        return [s.model_dump() for s in out] + [d.model_dump() for d in days] + [
            {"makespan_s": sched.makespan_s, "wait_j": sched.wait_energy_j}]

    cached = report()
    _no_caches(monkeypatch)
    _assert_same(cached, report())


def test_evaluate_solves_each_vertical_power_once(monkeypatch) -> None:
    """Calls into the energy core's hover/climb/descent power: one per (rate, mass), not
    one per stop, take-off and landing (four or more per sortie before)."""
    body = _windy_evaluate(90)
    evaluate(EvaluateRequest.model_validate(body))  # the types' series and ceilings, shared
    seen: list[tuple[float, float]] = []
    calls = []
    real = energy.vertical.segment_power_w

    def counting(drone, mass, rate, wind=0.0):
        masses = [float(m) for m in (mass if hasattr(mass, "__len__") else [mass])]
        calls.append(len(masses))
        seen.extend((float(rate), m) for m in masses)
        return real(drone, mass, rate, wind)

    monkeypatch.setattr(energy.vertical, "segment_power_w", counting)
    answer = evaluate(EvaluateRequest.model_validate(body))
    assert len(answer.sorties) == len(body["sorties"])
    assert seen, "exact pricing asks the energy core"
    assert len(seen) == len(set(seen))  # each (rate, mass) once
    # Three parcel weights: a handful of masses per rate, whatever the number of sorties.
    assert len(set(seen)) <= 3 * 7
    # One batch: a call per part (the stops' hover, descent and climb, the take-offs, the
    # landing), each for the masses not solved yet.
    assert len(calls) <= 5
    assert len(calls) < len(body["sorties"])


def _walk_slot(day: _Drone, p) -> float | None:
    """The earliest take-off by walking every gap of the day (the reference)."""
    prev_end = None
    for k in range(len(day.booked) + 1):
        ready = 0.0 if prev_end is None else prev_end + day.swap_s
        t = p.takeoff_s(ready)
        if t is None or t + p.duration_s > day.shift_s + TIME_TOL_S:
            return None
        if k == len(day.booked) or t + p.duration_s + day.swap_s <= day.booked[k][0] + TIME_TOL_S:
            return t
        prev_end = day.booked[k][1]
    return None


def test_slot_skips_only_gaps_that_cannot_hold_the_flight() -> None:
    data, *_ = build_problem(EvaluateRequest.model_validate(_windy_evaluate(12)))
    profiles = [sortie_profile(data, 0, (j,)) for j in range(1, 13)]
    rng = random.Random(3)
    checked = 0
    for _ in range(300):
        day = _Drone(0, 0, swap_s=rng.choice([0.0, 60.0]), shift_s=rng.uniform(4e3, 2e4),
                     booked=[])  # fmt: skip
        clock = rng.uniform(0, 900)
        for job in range(rng.randrange(0, 12)):  # disjoint bookings with gaps of any width
            length = rng.uniform(200, 900)
            day.booked.append((clock, clock + length, job))
            clock += length + day.swap_s + rng.choice([0.0, 10.0, rng.uniform(0, 2500)])
        p = rng.choice(profiles)
        if rng.random() < 0.5:  # a later release, as a window gives
            p = schedule_mod.SortieProfile(**{
                **{f: getattr(p, f) for f in p.__dataclass_fields__},
                "release_s": rng.uniform(0, 5000), "latest_start_s": rng.uniform(5e3, 2e4)})
        assert day.slot(p) == _walk_slot(day, p)
        checked += day.slot(p) is not None
    assert checked > 50  # most draws do fit somewhere

"""The routing cost model: paper mode is Eq. 35 exactly; wind, altitude and hover are priced
by the energy core's own functions; every solver and report goes through it."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from app.schemas.energy import MissionRequest
from app.schemas.routes import PlanRequest
from app.services.energy import mission
from app.services.plan import plan
from app.services.problem import build_problem
from energy import (
    InfeasibleError,
    cruise_in_wind,
    get_drone,
    hover_power_w,
    solve_optimum,
)
from energy.conditions import FlightConditions
from energy.vertical import segment_power_w
from routing import ProblemData, Sortie, VehicleType, evaluate, solve
from routing.model.cost_model import track_deg_geo, track_deg_planar
from tests.routing.factories import WIND, paper_drone, vehicle


def planar(n: int, seed: int, spread_m: float = 3000.0):
    rng = np.random.default_rng(seed)
    xy = rng.uniform(-spread_m, spread_m, size=(n + 1, 2))
    xy[0] = 0.0
    d = np.hypot(xy[:, None, 0] - xy[None, :, 0], xy[:, None, 1] - xy[None, :, 1])
    q = np.concatenate([[0.0], rng.uniform(0.2, 2.0, size=n)])
    return xy, d, q


def eq35_j(c: float, m: float, d: np.ndarray, q: np.ndarray, stops) -> float:
    """Paper Eq. 35 for one sortie, written out independently of the code under test."""
    path = [0, *stops, 0]
    total = 0.0
    for k in range(len(path) - 1):
        on_board = sum(q[s] for s in stops[k:])
        total += c * (m + on_board) * d[path[k], path[k + 1]]
    return total


# -- paper mode ---------------------------------------------------------------------------
@pytest.mark.parametrize("with_drone", [False, True])
def test_paper_mode_is_eq35_exactly(with_drone):
    _, d, q = planar(6, 1)
    vt = vehicle(paper_drone()) if with_drone else VehicleType("t", 6.9, 10.0, 8.0, 2.88e6)
    data = ProblemData(d, q, (vt,))
    cost = data.cost
    assert cost.is_linear
    c, m = vt.c_j_per_m_per_kg, vt.empty_mass_kg
    i, j = np.indices(d.shape)
    assert np.allclose(cost.leg_energy_j(0, i, j, 1.3), c * (m + 1.3) * d, rtol=1e-12, atol=0)
    fixed, per_kg = cost.linearised(0)
    assert np.allclose(fixed, c * m * d, rtol=1e-12, atol=0)
    assert np.allclose(per_kg, c * d, rtol=1e-12, atol=0)
    for stops in ([1], [2, 5, 3], [6, 4, 1, 2]):
        expect = eq35_j(c, m, d, q, stops)
        assert cost.sortie_energy_j(0, stops) == pytest.approx(expect, rel=1e-12)
        assert cost.price_sortie(0, stops).energy_j == pytest.approx(expect, rel=1e-12)
    assert float(cost.stop_energy_j(0, 3, 1.0)) == 0.0
    assert float(cost.takeoff_energy_j(0, 2.0)) == 0.0 and cost.landing_energy_j(0) == 0.0


@pytest.mark.slow
def test_paper_mode_plan_energy_is_eq35_of_its_sorties():
    """The exact plan's objective is the sum of Eq. 35 over its sorties, and no partition
    into sorties found by brute force is cheaper."""
    _, d, q = planar(5, 2)
    vt = VehicleType("t", 6.9, 10.0, 3.0, 2.0e6)
    data = ProblemData(d, q, (vt,))
    res = solve(data, "exact", 20.0)
    total = sum(eq35_j(6.9, 10.0, d, q, list(s.stops)) for s in res.sorties)
    assert res.objective == pytest.approx(total, rel=1e-9)

    def best_sortie(group):
        costs = [
            eq35_j(6.9, 10.0, d, q, list(p))
            for p in itertools.permutations(group)
            if sum(q[i] for i in group) <= 3.0 + 1e-9
        ]
        return min(costs, default=math.inf)

    def partitions(items):
        if not items:
            yield []
            return
        first, rest = items[0], items[1:]
        for k in range(len(rest) + 1):
            for combo in itertools.combinations(rest, k):
                left = [x for x in rest if x not in combo]
                for tail in partitions(left):
                    yield [(first, *combo), *tail]

    brute = min(sum(best_sortie(g) for g in part) for part in partitions([1, 2, 3, 4, 5]))
    assert res.objective == pytest.approx(brute, rel=1e-9)


# -- directions ---------------------------------------------------------------------------
def test_track_directions():
    tr = track_deg_planar([0.0, 0.0, 100.0, -5.0], [0.0, 100.0, 0.0, -5.0])
    assert tr[0, 1] == pytest.approx(0.0, abs=1e-12)  # north
    assert tr[0, 2] == pytest.approx(90.0, abs=1e-12)  # east
    assert tr[1, 0] == pytest.approx(180.0, abs=1e-12)
    assert tr[0, 3] == pytest.approx(225.0, abs=1e-12)
    g = track_deg_geo([0.0, 1.0, 0.0], [0.0, 0.0, 1.0])
    assert g[0, 1] == pytest.approx(0.0, abs=1e-9)
    assert g[0, 2] == pytest.approx(90.0, abs=1e-9)
    assert g[2, 0] == pytest.approx(270.0, abs=1e-9)
    # Great circles are not rhumb lines: eastward from 45°N starts north of east.
    h = track_deg_geo([45.0, 45.0], [0.0, 10.0])
    assert 80.0 < h[0, 1] < 90.0


def test_wind_makes_legs_asymmetric_and_calm_keeps_them_symmetric():
    xy, d, q = planar(4, 3)
    tr = track_deg_planar(xy[:, 0], xy[:, 1])
    drone = get_drone("octo-16")
    windy = ProblemData(d, q, (vehicle(drone),), conditions=FlightConditions(wind=WIND),
                        track_deg=tr)
    calm = ProblemData(d, q, (vehicle(drone),), track_deg=tr)
    i, j = np.triu_indices(5, 1)
    ew, ew_back = windy.cost.leg_energy_j(0, i, j, 1.0), windy.cost.leg_energy_j(0, j, i, 1.0)
    ec, ec_back = calm.cost.leg_energy_j(0, i, j, 1.0), calm.cost.leg_energy_j(0, j, i, 1.0)
    assert np.allclose(ec, ec_back, rtol=1e-12)
    assert np.all(np.abs(ew / ew_back - 1) > 1e-3)
    # A downwind leg (wind from the west blows east) costs less than its way back.
    east = int(np.argmax(np.sin(np.radians(tr[i, j]))))
    assert ew[east] < ew_back[east]
    tw = windy.cost.leg_time_s(0, i, j, 1.0)
    assert tw[east] < windy.cost.leg_time_s(0, j, i, 1.0)[east]


def test_wind_needs_directions():
    _, d, q = planar(3, 4)
    with pytest.raises(ValueError, match=r"conditions\.wind"):
        ProblemData(d, q, (vehicle(get_drone("octo-16")),),
                    conditions=FlightConditions(wind=WIND))
    body = {
        "depot": {"id": "hub"},
        "deliveries": [{"id": f"p{i}", "payload_kg": 1.0} for i in range(3)],
        "fleet": [{"drone": "octo-16"}],
        "distance_matrix_m": d.tolist(),
        "conditions": {"wind": {"speed_mps": 5, "from_deg": 90}},
    }
    with pytest.raises(InfeasibleError) as err:
        build_problem(PlanRequest.model_validate(body))
    assert err.value.field == "conditions.wind"


# -- exact pricing --------------------------------------------------------------------------
def windy_data(n: int, seed: int, altitude_m: float | None = 60.0, hover_s: float = 15.0):
    xy, d, q = planar(n, seed)
    tr = track_deg_planar(xy[:, 0], xy[:, 1])
    cond = FlightConditions(wind=WIND, cruise_altitude_m=altitude_m)
    hover = np.concatenate([[0.0], np.full(n, hover_s)])
    return ProblemData(d, q, (vehicle(get_drone("octo-16")),), conditions=cond, track_deg=tr,
                       hover_s=hover)


def test_price_sortie_is_the_energy_core_leg_by_leg():
    """Independent sum from the energy core's functions: cruise, climbs, descents, hover."""
    data = windy_data(5, 5)
    drone = data.vehicle_types[0].drone
    stops = [3, 1, 4]
    cond = data.conditions
    h, vc, vd = cond.cruise_altitude_m, cond.climb_rate_mps, cond.descent_rate_mps
    m = drone.empty_mass_kg
    q = data.payloads_kg
    on_board = sum(q[s] for s in stops)
    path = [0, *stops, 0]
    expect = float(segment_power_w(drone, m + on_board, vc, WIND.speed_mps)) * h / vc
    for a, b in itertools.pairwise(path):
        wc = cruise_in_wind(drone, m + on_board, data.track_deg[a, b], WIND)
        expect += float(wc.epm_j_per_m) * data.distance_m[a, b]
        if b:
            expect += float(segment_power_w(drone, m + on_board, -vd, WIND.speed_mps)) * h / vd
            hover_w = float(segment_power_w(drone, m + on_board, 0.0, WIND.speed_mps))
            expect += hover_w * data.hover_s[b]
            on_board -= q[b]
            expect += float(segment_power_w(drone, m + on_board, vc, WIND.speed_mps)) * h / vc
    expect += float(segment_power_w(drone, m, -vd, WIND.speed_mps)) * h / vd
    price = data.cost.price_sortie(0, stops)
    assert price.energy_j == pytest.approx(expect, rel=1e-9)
    assert sum(price.energy_breakdown_j.values()) == pytest.approx(expect, rel=1e-12)
    assert price.energy_breakdown_j["hover"] > 0 and price.energy_breakdown_j["climb"] > 0
    # The evaluator reports exactly this price; the search grade agrees with it closely.
    ev = evaluate(data, [Sortie(0, tuple(stops))], served=set(stops))
    assert ev.sorties[0].energy_j == pytest.approx(price.energy_j, rel=1e-12)
    assert data.cost.sortie_energy_j(0, stops) == pytest.approx(price.energy_j, rel=1e-6)
    # Times: legs at the ground speed, plus the vertical phases and the hovers.
    legs = sum(leg.time_s for leg in price.legs)
    vertical = (h / vc + h / vd) * (1 + len(stops)) + data.hover_s[stops].sum()
    assert price.time_s == pytest.approx(legs + vertical, rel=1e-12)
    assert data.cost.sortie_time_s(0, stops) == pytest.approx(price.time_s, rel=1e-6)


def test_linearisation_meets_the_leg_at_empty_and_full_load():
    data = windy_data(4, 6, altitude_m=None, hover_s=0.0)
    fixed, per_kg = data.cost.linearised(0)
    i, j = np.indices(fixed.shape)
    top = data.vehicle_types[0].max_payload_kg
    assert np.allclose(fixed, data.cost.leg_energy_j(0, i, j, 0.0), rtol=1e-12)
    assert np.allclose(fixed + per_kg * top, data.cost.leg_energy_j(0, i, j, top), rtol=1e-9)
    assert not data.cost.is_linear


def test_plan_legs_are_priced_as_the_mission_endpoint_prices_them():
    body = {
        "depot": {"id": "hub", "x_m": 0, "y_m": 0},
        "deliveries": [
            {"id": "a", "x_m": 2500, "y_m": 300, "payload_kg": 1.5},
            {"id": "b", "x_m": -1800, "y_m": 2200, "payload_kg": 2.0},
            {"id": "c", "x_m": 600, "y_m": -2600, "payload_kg": 0.7},
        ],
        "fleet": [{"drone": "octo-16", "count": 1}],
        "conditions": {"wind": {"speed_mps": 6, "from_deg": 250}},
        "solver": {"method": "exact", "time_limit_s": 5},
    }
    resp = plan(PlanRequest.model_validate(body))
    legs = [leg for s in resp.sorties for leg in s.legs]
    assert legs
    for leg in legs:
        m = mission(
            MissionRequest.model_validate(
                {
                    "drone": "octo-16",
                    "payload_kg": leg.payload_kg,
                    "distance_m": leg.distance_m,
                    "heading_deg": leg.heading_deg,
                    "conditions": body["conditions"],
                }
            )
        )
        assert leg.energy_j == pytest.approx(m.energy_j, rel=1e-9)
        assert leg.speed_mps == pytest.approx(m.ground_speed_mps, rel=1e-9)
        assert leg.airspeed_mps == pytest.approx(m.airspeed_mps, rel=1e-9)
    # Each sortie's energy is the sum of its legs (no altitude, no hover here).
    for s in resp.sorties:
        assert s.energy_j == pytest.approx(sum(leg.energy_j for leg in s.legs), rel=1e-12)


@pytest.mark.parametrize("seed", range(3))
@pytest.mark.slow
def test_wind_aware_plan_never_costs_more_than_the_calm_plan_flown_in_wind(seed):
    windy = windy_data(7, 10 + seed, altitude_m=30.0, hover_s=10.0)
    calm = ProblemData(windy.distance_m, windy.payloads_kg, windy.vehicle_types,
                       track_deg=windy.track_deg, hover_s=windy.hover_s,
                       conditions=FlightConditions(cruise_altitude_m=30.0))
    aware = solve(windy, "exact", 30.0)
    naive = solve(calm, "exact", 30.0)
    assert aware.status == "optimal"
    naive_in_wind = evaluate(windy, naive.sorties)
    assert naive_in_wind.feasible
    assert aware.objective <= naive_in_wind.objective * (1 + 1e-9)


def test_heuristic_in_wind_is_feasible_when_priced_exactly():
    """Whatever the search (search-grade, linearised prices) returns holds when priced
    exactly: every sortie within its battery, the objective the exact sum."""
    data = windy_data(25, 7, altitude_m=40.0, hover_s=5.0)
    res = solve(data, "heuristic", 5.0)
    served = {i for s in res.sorties for i in s.stops}
    assert served  # the search found a plan
    ev = evaluate(data, res.sorties, served=served)
    assert ev.feasible
    assert res.objective == pytest.approx(ev.objective, rel=1e-12)
    assert res.lower_bound is None or res.lower_bound <= ev.objective * (1 + 1e-9)


def test_subset_carries_every_field_and_shares_the_tables():
    data = windy_data(6, 8)
    sub = data.subset([0, 4, 2])
    assert sub.conditions == data.conditions
    assert np.array_equal(sub.track_deg, data.track_deg[np.ix_([0, 4, 2], [0, 4, 2])])
    assert np.array_equal(sub.hover_s, data.hover_s[[0, 4, 2]])
    assert sub.cost._types is data.cost._types
    assert sub.cost.price_sortie(0, [1, 2]).energy_j == pytest.approx(
        data.cost.price_sortie(0, [4, 2]).energy_j, rel=1e-12
    )


def test_payload_is_capped_where_the_rotors_cannot_hover():
    """A drop-off hover at a mass the rotors cannot hold is never planned; that parcel is
    unserved on payload, not a crash."""
    drone = get_drone("octo-16")
    top = drone.max_payload_kg
    body = {
        "depot": {"id": "hub", "x_m": 0, "y_m": 0},
        "deliveries": [{"id": "a", "x_m": 900, "y_m": 100, "payload_kg": 0.5, "hover_s": 30}],
        "fleet": [{"drone": "octo-16"}],
        "conditions": {"cruise_altitude_m": 50},
    }
    data, *_ = build_problem(PlanRequest.model_validate(body))
    cap = data.vehicle_types[0].max_payload_kg
    assert cap <= top
    m = drone.empty_mass_kg + cap
    assert math.isfinite(float(data.cost.hover_power_w(0, cap)))
    assert float(hover_power_w(drone, m)) > 0


def test_paper_mode_plan_report_is_c_m_d():
    """A still-air plan with an avionics-free drone reports every leg as C·m·d at V*(m)."""
    drone = paper_drone()
    body = {
        "depot": {"id": "hub", "x_m": 0, "y_m": 0},
        "deliveries": [
            {"id": "a", "x_m": 2000, "y_m": 500, "payload_kg": 1.0},
            {"id": "b", "x_m": -1500, "y_m": 1000, "payload_kg": 2.5},
            {"id": "c", "x_m": 400, "y_m": -2200, "payload_kg": 0.6},
        ],
        "fleet": [{"drone": drone.model_dump(mode="json")}],
        "solver": {"method": "exact", "time_limit_s": 5},
    }
    resp = plan(PlanRequest.model_validate(body))
    opt = solve_optimum(drone)
    for s in resp.sorties:
        for leg in s.legs:
            assert leg.energy_j == pytest.approx(
                opt.c_j_per_m_per_kg * leg.mass_kg * leg.distance_m, rel=1e-12
            )
            assert leg.speed_mps == pytest.approx(opt.speed_mps(leg.mass_kg), rel=1e-12)
            assert leg.airspeed_mps == pytest.approx(leg.speed_mps, rel=1e-12)
        assert s.energy_breakdown_j["hover"] == 0 and s.energy_breakdown_j["climb"] == 0
    assert resp.baselines.fleet_choice_saving_fraction == pytest.approx(0.0, abs=1e-12)
    assert resp.baselines.routing_saving_fraction == pytest.approx(
        resp.baselines.saving_vs_shortest_fraction, rel=1e-9, abs=1e-12
    )


@pytest.mark.slow
def test_saving_splits_into_routing_and_fleet_choice():
    body = {
        "depot": {"id": "hub", "x_m": 0, "y_m": 0},
        "deliveries": [
            {"id": f"p{i}", "x_m": 2500 * math.cos(i), "y_m": 2500 * math.sin(i),
             "payload_kg": 0.3 + 0.2 * i}
            for i in range(6)
        ],
        "fleet": [{"drone": "octo-16"}, {"drone": "m100"}],
        "conditions": {"wind": {"speed_mps": 4, "from_deg": 45}},
        "solver": {"method": "exact", "time_limit_s": 8},
    }
    resp = plan(PlanRequest.model_validate(body))
    b = resp.baselines
    assert sum(b.baseline_fleet.values()) >= 1
    assert set(b.baseline_fleet) <= {"octo-16", "m100"}
    total = 1 - (1 - b.routing_saving_fraction) * (1 - b.fleet_choice_saving_fraction)
    assert total == pytest.approx(b.saving_vs_shortest_fraction, rel=1e-9, abs=1e-12)
    assert b.fleet_choice_saving_fraction >= -1e-12  # the cheapest type per sortie


def test_a_capped_fleet_builds_its_problem_once(monkeypatch):
    """The payload cap is applied before the problem is built: one ProblemData, with the
    capped fleet, and the ceiling the cap comes from is the cost model's own."""
    import routing
    from app.services import problem as problem_module

    built = []
    original = routing.ProblemData.__post_init__

    def counting(self):
        built.append(self)
        original(self)

    monkeypatch.setattr(routing.ProblemData, "__post_init__", counting)
    asked = []

    def low_ceiling(vt, conditions, hovers):  # a fleet whose rotors give out at 0.3 kg
        asked.append(hovers)
        return 0.3

    monkeypatch.setattr(problem_module, "payload_ceiling_kg", low_ceiling)
    body = {
        "depot": {"id": "hub", "x_m": 0, "y_m": 0},
        "deliveries": [{"id": "a", "x_m": 900, "y_m": 100, "payload_kg": 0.5, "hover_s": 30}],
        "fleet": [{"drone": "octo-16"}],
        "conditions": {"cruise_altitude_m": 50},
    }
    data, _, types, *_ = build_problem(PlanRequest.model_validate(body))
    assert built == [data]
    assert asked == [True]
    assert data.vehicle_types[0].max_payload_kg == types[0].max_payload_kg == 0.3
    # The function the planner asks is the cost model's rule for the uncapped type.
    from routing.model.cost_model import payload_ceiling_kg

    monkeypatch.undo()
    uncapped, *_ = build_problem(PlanRequest.model_validate(body))
    vt = uncapped.vehicle_types[0]
    assert payload_ceiling_kg(vt, uncapped.conditions, True) == pytest.approx(
        uncapped.cost.payload_ceiling_kg(0), rel=1e-12
    )


def test_still_air_arc_series_are_one_shared_view_with_the_same_numbers() -> None:
    # In still air every arc's mass series is the same: the cost model holds read-only
    # views (no (n+1)² × K arrays), its sub-problems slice them as views too, and every
    # leg prices as the series evaluated arc by arc would.
    from numpy.polynomial import chebyshev

    req = PlanRequest.model_validate({
        "depot": {"id": "hub", "x_m": 0, "y_m": 0},
        "deliveries": [{"id": f"p{i}", "x_m": 400.0 * i - 900, "y_m": 250.0 * (i % 3),
                        "payload_kg": 0.5 + 0.3 * i} for i in range(6)],
        "fleet": [{"drone": "octo-16", "count": 2}],
    })
    data, *_ = build_problem(req)
    series = data.cost._types[0].series
    epm, gs = data.cost._arc_coefs(0)
    assert epm.strides[:2] == (0, 0) and not epm.flags.writeable
    assert np.array_equal(epm[2, 5], series.coef[0][:, 0])
    assert np.array_equal(gs[4, 1], series.coef[1][:, 0])
    sub = data.subset([0, 2, 3, 5])
    sub_epm, _ = sub.cost._arc_coefs(0)
    assert sub_epm.shape == (4, 4, epm.shape[-1]) and sub_epm.strides[:2] == (0, 0)
    for i, j in ((0, 2), (3, 1), (2, 0)):
        x = series.x(data.vehicle_types[0].empty_mass_kg + 1.1)
        want = chebyshev.chebval(x, series.coef[0][:, 0]) * sub.distance_m[i, j]
        got = sub.cost.leg_energy_j(0, i, j, 1.1)
        assert got == pytest.approx(want, rel=1e-12)


def test_still_air_series_serve_problems_beyond_the_arc_budget(monkeypatch) -> None:
    # The per-arc budget bounds memory in wind; a still-air view costs none, so a problem
    # of any size keeps its series (2,000 deliveries fell back to the table: 9 s of legs).
    from routing.model import cost_model

    monkeypatch.setattr(cost_model, "_ARC_COEF_BUDGET", 1)
    body = {
        "depot": {"id": "hub", "x_m": 0, "y_m": 0},
        "deliveries": [{"id": f"p{i}", "x_m": 300.0 * i, "y_m": -200.0 * i,
                        "payload_kg": 1.0} for i in range(1, 5)],
        "fleet": [{"drone": "octo-16"}],
    }
    data, *_ = build_problem(PlanRequest.model_validate(body))
    assert data.cost._arc_coefs(0) is not None
    body["conditions"] = {"wind": {"speed_mps": 6.0, "from_deg": 250}}
    windy, *_ = build_problem(PlanRequest.model_validate(body))
    assert windy.cost._arc_coefs(0) is None  # in wind the budget still rules

"""Every lower bound against the brute-force optimum of small problems (issue 17).

Paper mode and the real presets (avionics power, cruise altitude, wind, hover), one type
and a mixed fleet: the optimum is found by trying every order of every delivery set with
every type (the cost model's search-grade price, battery and payload checked by
``ProblemData.can_fly``), then the best partition by a DP over subsets. No solver under
test is involved in it. Each bound must stay at or below it.
"""

from __future__ import annotations

import itertools
import math
import time

import numpy as np
import pytest

from energy import get_drone
from energy.conditions import FlightConditions, Wind
from routing import ProblemData, solve
from routing.bounds import sector as sector_bound
from routing.bounds.capacity import capacity_bound
from routing.bounds.colgen import column_generation_bound, pricing_tables
from routing.bounds.spanning import lower_bound
from routing.model.cost_model import track_deg_planar
from routing.search.pool import SortiePool
from tests.routing.factories import paper_drone, vehicle

# Relative slack of a bound over the optimum: search grade against itself (rounding only).
TOL = 1e-7


def brute_force_optimum(data: ProblemData) -> float:
    """The least objective of any plan serving every delivery (unlimited sorties)."""
    n = data.num_deliveries
    best_set = np.full(1 << n, math.inf)
    for size in range(1, n + 1):
        for subset in itertools.combinations(range(1, n + 1), size):
            mask = sum(1 << (i - 1) for i in subset)
            for t in range(len(data.vehicle_types)):
                for order in itertools.permutations(subset):
                    if data.can_fly(t, list(order)):
                        best_set[mask] = min(best_set[mask], data.sortie_cost(t, list(order)))
    best = np.full(1 << n, math.inf)
    best[0] = 0.0
    for mask in range(1, 1 << n):
        low = mask & -mask  # the sortie holding the lowest delivery left
        sub = mask
        while sub:
            if sub & low and math.isfinite(best_set[sub]):
                best[mask] = min(best[mask], best_set[sub] + best[mask ^ sub])
            sub = (sub - 1) & mask
    return float(best[-1])


def planar(n: int, seed: int, fleet, conditions=None, hover_s: float = 0.0,
           spread_m: float = 2500.0, q=(0.2, 2.5)) -> ProblemData:
    rng = np.random.default_rng(seed)
    xy = np.vstack([[0.0, 0.0], rng.uniform(-spread_m, spread_m, size=(n, 2))])
    d = np.hypot(xy[:, None, 0] - xy[None, :, 0], xy[:, None, 1] - xy[None, :, 1])
    payloads = np.concatenate([[0.0], rng.uniform(*q, n)])
    hover = np.concatenate([[0.0], np.full(n, hover_s)])
    return ProblemData(d, payloads, tuple(fleet), conditions=conditions or FlightConditions(),
                       track_deg=track_deg_planar(xy[:, 0], xy[:, 1]), hover_s=hover)


def octo(**kw):
    return vehicle(get_drone("octo-16"), **kw)


def m100(**kw):
    return vehicle(get_drone("m100"), **kw)


CASES = {
    "paper": lambda: planar(7, 1, [vehicle(paper_drone())]),
    "paper-mixed": lambda: planar(7, 2, [vehicle(paper_drone()), m100()], q=(0.1, 1.5)),
    "octo-16": lambda: planar(7, 3, [octo()]),
    "octo-16+m100": lambda: planar(7, 4, [octo(), m100()], q=(0.1, 1.5)),
    "m100 battery binds": lambda: planar(6, 5, [m100()], spread_m=3000.0, q=(0.1, 0.6)),
    "altitude+hover": lambda: planar(6, 6, [octo(), m100()], FlightConditions(
        cruise_altitude_m=60.0), hover_s=20.0, q=(0.1, 1.5)),
    "wind": lambda: planar(6, 7, [octo()], FlightConditions(wind=Wind(7.0, 250.0))),
}


@pytest.fixture(scope="module", params=sorted(CASES))
def case(request):
    data = CASES[request.param]()
    return request.param, data, brute_force_optimum(data)


def solo_pool(data: ProblemData) -> SortiePool:
    pool = SortiePool(data)
    pool.add_many([(i,) for i in range(1, data.num_deliveries + 1)])
    return pool


def test_column_generation_bound_is_at_most_the_optimum(case):
    name, data, opt = case
    assert math.isfinite(opt)
    out = column_generation_bound(data, solo_pool(data), time.perf_counter() + 5.0)
    assert out is not None, name
    assert out.converged
    assert 0.0 < out.bound <= opt * (1 + TOL), name
    # Tight enough to be worth it: well above the capacity bound on these.
    assert out.bound >= capacity_bound(data) * (1 - TOL), name


@pytest.mark.parametrize("rounds", [1, 2, 4])
def test_column_generation_stopped_early_is_at_most_the_optimum(case, rounds):
    _, data, opt = case
    out = column_generation_bound(data, solo_pool(data), time.perf_counter() + 5.0,
                                  max_iterations=rounds)
    assert out is not None and math.isfinite(out.bound)
    assert out.bound <= opt * (1 + TOL)


def test_capacity_and_spanning_bounds_are_at_most_the_optimum(case):
    _, data, opt = case
    assert 0.0 < lower_bound(data) <= capacity_bound(data) <= opt * (1 + TOL)


def test_sector_lagrangian_is_at_most_the_optimum_for_any_duals(case):
    _, data, opt = case
    tables = pricing_tables(data, 400)
    assert tables is not None
    rng = np.random.default_rng(0)
    solo = np.array([min(data.sortie_cost(t, [i]) for t in range(len(data.vehicle_types))
                         if data.can_fly(t, [i])) for i in range(1, data.num_deliveries + 1)])
    groups = [list(range(1, 4)), list(range(4, data.num_deliveries + 1))]
    for scale in (0.3, 1.0, 2.5):
        pi = scale * rng.uniform(0.5, 1.5, data.num_deliveries) * solo
        for g in (None, groups):
            value, _ = sector_bound.lagrangian(data, tables, 400, pi, 1, g)
            assert math.isfinite(value)
            assert value <= opt * (1 + TOL)


def test_solver_reports_a_bound_at_most_the_optimum(case):
    name, data, opt = case
    r = solve(data, "heuristic", 3.0)
    assert r.lower_bound is not None, name
    assert r.lower_bound <= opt * (1 + TOL)
    # Column generation now runs off paper mode too (it used to fall back to capacity).
    assert "column generation" in (r.bound_kind or ""), name


def test_lower_line_is_below_every_leg_at_every_load():
    # The staircase line (cost model) against the leg prices at a fine grid of loads.
    data = planar(8, 9, [octo(), m100()], FlightConditions(wind=Wind(6.0, 300.0)))
    cost = data.cost
    ii, jj = np.indices(data.distance_m.shape)
    for t, vt in enumerate(data.vehicle_types):
        fixed, per_kg = cost._leg_lower_line(t)
        assert np.all(per_kg >= 0.0)
        for q in np.linspace(0.0, vt.max_payload_kg, 97):
            leg = cost.leg_energy_j(t, ii, jj, q)
            assert np.all(fixed + per_kg * q <= leg * (1 + 1e-12) + 1e-9)
        # And close to it: within a few per cent at half load.
        half = cost.leg_energy_j(t, ii, jj, vt.max_payload_kg / 2)
        arc = data.distance_m > 0
        assert np.all(fixed[arc] + per_kg[arc] * vt.max_payload_kg / 2 >= 0.9 * half[arc])

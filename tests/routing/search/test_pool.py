"""The sortie pool, its partition and the pool search, checked against brute force.

The brute force here flies each order leg by leg with its own arithmetic (paper Eq. 35)
and enumerates set partitions itself; it shares no code with ``routing``.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from routing import ProblemData, evaluate, solve
from routing.exact.partition import partition_pool
from routing.search.neighbourhood import enumerate_all, feasible_subsets, improve_by_unions
from routing.search.pool import SortiePool
from tests.routing.factories import C, M, instance, partitions
from tests.routing.factories import fly as fly_eq35


def fly(data, order) -> float:
    return fly_eq35(data.distance_m, data.payloads_kg, C, M, order)


def best_by_brute_force(data: ProblemData, stops) -> float:
    e_max = data.vehicle_types[0].usable_energy_j
    energies = [fly(data, p) for p in itertools.permutations(stops)]
    ok = [e for e in energies if e <= e_max * (1 + 1e-12)]
    return min(ok) if ok else math.inf


@pytest.mark.parametrize("k", [1, 2, 3, 5, 8])
def test_pool_order_is_the_cheapest_order(k):
    data = instance(10, seed=k)
    stops = tuple(range(1, k + 1))
    pool = SortiePool(data)
    pool.add(stops)
    want = best_by_brute_force(data, stops) if k <= 7 else None
    cost = pool.cost(0, stops)
    if sum(data.payloads_kg[list(stops)]) > 5.0:
        assert cost is None
        return
    assert cost == pytest.approx(fly(data, pool.order(0, stops)), rel=1e-9)
    if want is not None:
        assert cost == pytest.approx(want, rel=1e-9)


@pytest.mark.parametrize("objective", ["energy", "distance"])
def test_pool_orders_eight_stops_by_the_one_held_karp(objective):
    # Light parcels, so that eight fit: the pool orders them by routing.exact's Held-Karp.
    data = instance(9, seed=4, q=(0.2, 0.6), objective=objective)
    stops = (3, 1, 8, 5, 2, 7, 4, 6)
    pool = SortiePool(data)
    pool.add(stops)
    order = list(pool.order(0, stops))
    if objective == "energy":
        assert pool.cost(0, stops) == pytest.approx(best_by_brute_force(data, stops), rel=1e-9)
        return

    def length(p) -> float:
        path = [0, *p, 0]
        return sum(data.distance_m[a, b] for a, b in itertools.pairwise(path))

    shortest = min(length(p) for p in itertools.permutations(stops))
    assert length(order) == pytest.approx(shortest, rel=1e-9)


def test_pool_drops_sorties_over_the_battery():
    data = instance(6, seed=3, battery_j=5e5)
    pool = SortiePool(data)
    carries = data.vehicle_types[0].carries
    pool.add_many(feasible_subsets(data.payloads_kg, list(range(1, 7)), carries, 6))
    for _t, order, cost in pool.columns():
        assert fly(data, order) <= 5e5 * (1 + 1e-9)
        assert cost == pytest.approx(best_by_brute_force(data, order), rel=1e-9)


@pytest.mark.slow
def test_partition_over_all_subsets_matches_brute_force():
    data = instance(7, seed=11, battery_j=9e5)
    pool = SortiePool(data)
    carries = data.vehicle_types[0].carries
    pool.add_many(feasible_subsets(data.payloads_kg, list(range(1, 8)), carries, 7))
    _, out = partition_pool(data, pool.columns(), 30.0)
    best = math.inf
    for part in partitions(list(range(1, 8))):
        total = 0.0
        for block in part:
            if sum(data.payloads_kg[block]) > 5.0 + 1e-12:
                total = math.inf
                break
            total += best_by_brute_force(data, block)
        best = min(best, total)
    assert out is not None and out.optimal
    assert out.objective == pytest.approx(best, rel=1e-9)
    assert out.bound is not None and out.bound <= out.objective * (1 + 1e-9)


def test_enumerate_all_finds_every_feasible_short_sortie():
    data = instance(9, seed=5, battery_j=8e5, q=(1.3, 2.4))
    sets = enumerate_all(data, 10_000, math.inf)
    assert sets is not None
    # Every payload- and battery-feasible set of up to 3 (payloads > 5/4 kg) is listed.
    listed = {tuple(sorted(s)) for s in sets}
    for r in (1, 2, 3):
        for block in itertools.combinations(range(1, 10), r):
            if sum(data.payloads_kg[list(block)]) <= 5.0 and math.isfinite(
                best_by_brute_force(data, block)
            ):
                assert block in listed


def test_improve_by_unions_never_worsens_and_stays_feasible():
    data = instance(20, seed=8, battery_j=1.2e6)
    pool = SortiePool(data)
    plan = [(0, (i,)) for i in range(1, 21)]
    pool.add_many([s for _, s in plan])
    new = improve_by_unions(pool, plan, 3, 12, 0)
    ev = evaluate(data, _sorties(new))
    assert ev.feasible, ev.violations
    assert ev.objective < sum(fly(data, s) for _, s in plan)


def _sorties(routes):
    from routing import Sortie

    return [Sortie(t, tuple(s)) for t, s in routes]


def test_heuristic_reports_progress_stop_reason_and_bound_kind():
    data = instance(30, seed=2, battery_j=1.5e6, q=(0.2, 2.0))
    seen: list[dict] = []
    res = solve(data, "heuristic", 3.0, progress=seen.append)
    ev = evaluate(data, res.sorties)
    assert ev.feasible, ev.violations
    assert res.status == "feasible"
    assert res.stop_reason in ("work limit", "time limit")
    assert res.bound_kind is not None
    assert res.bound_kind.startswith(("capacity", "column generation"))
    assert res.bound_kind in res.method_reason  # a gap never comes without its bound's kind
    assert res.lower_bound is not None and res.lower_bound <= res.objective
    need = {"best_objective", "elapsed_s", "phase"}
    assert seen and all(need <= set(p) <= need | {"lower_bound"} for p in seen)
    assert seen[-1]["best_objective"] == pytest.approx(res.objective, rel=1e-9)
    assert seen[-1]["lower_bound"] == pytest.approx(res.lower_bound, rel=1e-9)
    # At most about once a second, plus the forced ones: the incumbent, the bound, the end.
    assert len(seen) <= 3.0 / 1.0 + 4


@pytest.mark.slow
def test_heuristic_matches_exact_on_short_sorties():
    data = instance(24, seed=4, battery_j=1.5e6, q=(1.3, 3.0))
    ex = solve(data, "exact", 30.0)
    assert ex.status == "optimal" and ex.stop_reason == "proven optimal"
    he = solve(data, "heuristic", 4.0)
    assert he.objective >= ex.objective * (1 - 1e-9)
    assert he.objective <= ex.objective * 1.02


@pytest.mark.slow
def test_auto_proves_short_sorties_beyond_the_subset_dp():
    data = instance(40, seed=6, battery_j=1.5e6, q=(1.3, 3.0))
    res = solve(data, "auto", 20.0)
    assert res.status == "optimal" and res.method == "exact"
    assert res.gap == pytest.approx(0.0, abs=1e-6)


def test_unserved_delivery_makes_the_status_infeasible():
    data = instance(5, seed=1)
    q = np.array(data.payloads_kg)
    q[2] = 9.0  # over the 5 kg limit
    data = ProblemData(data.distance_m, q, data.vehicle_types)
    for method in ("exact", "heuristic"):
        res = solve(data, method, 2.0)
        assert res.status == "infeasible"
        assert [i for i, _ in res.unserved] == [2]


def test_sortie_limits_leave_deliveries_unserved_and_infeasible():
    data = instance(12, seed=9, q=(2.6, 3.0), max_sorties=3)
    res = solve(data, "heuristic", 3.0)
    ev = evaluate(data, res.sorties, served=set(range(1, 13)) - {i for i, _ in res.unserved})
    assert ev.feasible, ev.violations
    assert len(res.sorties) <= 3
    assert res.unserved and res.status == "infeasible"


@pytest.mark.slow
def test_repartition_reaches_the_optimum_from_its_columns():
    """The restricted master over the optimum's sorties finds it from a worse plan."""
    import dataclasses
    import time

    from routing.model.result import Sortie
    from routing.search.pool_search import pool_search, repartition

    data = instance(12, 5, battery_j=1.2e6)
    best = solve(data, "exact", 30.0)
    assert best.status == "optimal"
    found = pool_search(data, time.perf_counter() + 5.0, 5.0)
    solo = [Sortie(0, (i,)) for i in range(1, 13)]
    start = dataclasses.replace(found, sorties=solo,
                                objective=sum(found.pool.cost(0, (i,)) for i in range(1, 13)))
    columns = [(s.vehicle_type, s.stops) for s in best.sorties]
    out = repartition(start, columns, time.perf_counter() + 10.0)
    assert out is not None
    assert out.objective == pytest.approx(best.objective, rel=1e-9)
    assert evaluate(data, out.sorties).feasible
    assert evaluate(data, out.sorties).objective == pytest.approx(out.objective, rel=1e-9)
    # Nothing cheaper than the plan among its own sorties: no new plan.
    again = repartition(out, [(s.vehicle_type, s.stops) for s in out.sorties],
                        time.perf_counter() + 10.0)
    assert again is None

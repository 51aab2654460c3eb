"""The column-generation bound: never above the proven optimum, and tighter than capacity."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest

from routing import ProblemData, solve
from routing.bounds.capacity import capacity_bound
from routing.bounds.colgen import column_generation_bound
from routing.search.pool import SortiePool
from tests.routing.factories import instance, optimum_and_solo_pool


@pytest.mark.parametrize(
    ("n", "seed", "battery_j", "q", "objective"),
    [
        (12, 1, 1e9, (0.2, 3.0), "energy"),
        (14, 2, 1.2e6, (0.2, 2.0), "energy"),
        (20, 3, 1.5e6, (1.3, 3.0), "energy"),
        (12, 4, 1e9, (0.2, 3.0), "distance"),
    ],
)
@pytest.mark.slow
def test_bound_is_valid_and_beats_the_capacity_bound(n, seed, battery_j, q, objective):
    data = instance(n, seed, battery_j, q, objective=objective)
    opt = solve(data, "exact", 60.0)
    assert opt.status == "optimal"
    pool = SortiePool(data)
    pool.add_many([(i,) for i in range(1, n + 1)])
    out = column_generation_bound(data, pool, time.perf_counter() + 30.0)
    assert out is not None and out.converged
    assert math.isfinite(out.bound)
    assert out.bound <= opt.objective * (1 + 1e-9)
    assert out.bound >= capacity_bound(data)


def test_no_certified_bound_with_zero_payloads():
    data = instance(6, 5, 1e9)
    q = np.array(data.payloads_kg)
    q[3] = 0.0
    zero = ProblemData(data.distance_m, q, data.vehicle_types)
    pool = SortiePool(zero)
    pool.add_many([(i,) for i in range(1, 7)])
    assert column_generation_bound(zero, pool, time.perf_counter() + 5.0) is None


@pytest.mark.parametrize("iterations", [1, 2, 3, 5])
@pytest.mark.slow
def test_lagrangian_bound_before_convergence_stays_below_the_optimum(iterations):
    # Stopped early, the bound comes from the Lagrangian terms (n·r_min or ρ·Σq), which
    # must hold for any duals, however far from optimal.
    data = instance(12, 6, 1.3e6)
    opt = solve(data, "exact", 60.0)
    assert opt.status == "optimal"
    pool = SortiePool(data)
    pool.add_many([(i,) for i in range(1, 13)])
    out = column_generation_bound(data, pool, time.perf_counter() + 30.0, iterations)
    assert out is not None and math.isfinite(out.bound)
    assert out.bound <= opt.objective * (1 + 1e-9)


@pytest.mark.slow
def test_early_bound_is_positive_and_below_the_converged_one():
    # Started from singletons only, the first rounds' duals are far off: the per-kg term
    # (ρ·Σq) must beat n·r_min there, or the early bound would be no better than before.
    data = instance(14, 7, 1e9, (0.2, 2.0))
    pool = SortiePool(data)
    pool.add_many([(i,) for i in range(1, 15)])
    full = column_generation_bound(data, pool, time.perf_counter() + 30.0)
    early = column_generation_bound(data, pool, time.perf_counter() + 30.0, 2)
    assert full is not None and early is not None and full.converged
    assert early.bound <= full.bound * (1 + 1e-9)
    assert early.bound > 0.0


def test_ng_memory_forbids_revisiting_a_remembered_neighbour():
    from routing.bounds.colgen import NgTables
    from routing.search.pool import linear_costs

    data = instance(8, 8, 1e9)
    tables = NgTables(linear_costs(data, 0).cost_fixed, 4)
    j = 1
    near = int(tables.ng[j, 1])  # j's nearest other delivery: remembered from j
    assert tables.feasible([near, j])
    assert not tables.feasible([j, near, j])
    assert tables.feasible(list(range(1, 9)))


def least_elementary_rc(data, pi, flyable_only: bool) -> float:
    """Brute force: the least reduced cost of an elementary sortie of up to 3 stops within Q
    (and, if ``flyable_only``, within the battery) at duals ``pi``."""
    import itertools

    from routing.search.pool import linear_costs, path_costs

    lin = linear_costs(data, 0)
    q = np.asarray(data.payloads_kg, dtype=float)
    least = math.inf
    for k in (1, 2, 3):
        for order in itertools.permutations(range(1, data.num_deliveries + 1), k):
            if q[list(order)].sum() > 5.0 or (flyable_only and not data.can_fly(0, list(order))):
                continue
            c = float(path_costs(lin.cost_fixed, lin.cost_per_kg, q, np.array(order)))
            least = min(least, c - float(pi[np.array(order) - 1].sum()))
    return least


def priced_least(data, pi, ng_size: int, battery=None) -> float:
    """The least reduced cost the relaxed pricing reports (``ng_size`` 1: 2-cycle-free)."""
    from routing.bounds.colgen import GRID, NgTables, _price, _price_ng
    from routing.search.pool import linear_costs

    lin = linear_costs(data, 0)
    step = 5.0 / GRID
    q_units = np.floor(np.asarray(data.payloads_kg) / step).astype(np.int64)
    if ng_size == 1:
        found, _, _ = _price(lin.cost_fixed, lin.cost_per_kg, q_units, step, GRID, pi,
                             battery=battery)
    else:
        tables = NgTables(lin.cost_fixed, ng_size)
        found, _, _ = _price_ng(lin.cost_fixed, lin.cost_per_kg, q_units, step, GRID, pi,
                                tables, battery=battery)
        assert all(tables.feasible(path) for _, path in found)
    return min(rc for rc, _ in found)


def random_duals(data, rng, low: float, high: float) -> np.ndarray:
    d = np.asarray(data.distance_m)
    n = data.num_deliveries
    return rng.uniform(low, high, n) * 7.0 * 10.0 * (d[0, 1:] + d[1:, 0])


@pytest.mark.parametrize("ng_size", [1, 4])
def test_pricing_never_misses_a_cheaper_elementary_sortie(ng_size):
    # Over every elementary sortie of up to 3 stops within Q, the least reduced cost at
    # random duals must not be below what the relaxed pricing reports.
    data = instance(7, 9, 1e9, (0.5, 2.5))
    rng = np.random.default_rng(3)
    for _ in range(5):
        pi = random_duals(data, rng, 0.2, 1.2)
        least = least_elementary_rc(data, pi, flyable_only=False)
        assert priced_least(data, pi, ng_size) <= least + 1e-6 * abs(least)


@pytest.mark.parametrize("ng_size", [1, 4])
def test_battery_pricing_never_misses_a_cheaper_flyable_sortie(ng_size):
    # The battery here forbids many 3-stop sorties; over every elementary sortie the drone
    # can fly, the least reduced cost at random duals must not be below the pricing's.
    from routing.bounds.colgen import BatteryTables
    from routing.search.pool import linear_costs

    data = instance(7, 11, 5.0e5, (0.5, 2.0))
    bat = BatteryTables(linear_costs(data, 0), 5.0e5 * (1 + 1e-9))
    rng = np.random.default_rng(5)
    pruned_any = False
    for _ in range(6):
        pi = random_duals(data, rng, 0.5, 1.5)
        least = least_elementary_rc(data, pi, flyable_only=True)
        assert math.isfinite(least)
        with_battery = priced_least(data, pi, ng_size, bat)
        assert with_battery <= least + 1e-6 * abs(least)
        without = priced_least(data, pi, ng_size)
        pruned_any |= with_battery > without + 1e-6 * abs(without)
    # The check must bite somewhere, or this test would not test it.
    assert pruned_any


@pytest.mark.slow
def test_ng_stage_tightens_and_stays_valid():
    data = instance(14, 2, 1.2e6, (0.2, 2.0))
    opt, pool = optimum_and_solo_pool(data)
    plain = column_generation_bound(data, pool, time.perf_counter() + 30.0, ng_size=1)
    ng = column_generation_bound(data, pool, time.perf_counter() + 30.0, ng_size=4)
    assert plain is not None and ng is not None and ng.converged
    assert plain.bound <= ng.bound * (1 + 1e-9) <= opt.objective * (1 + 2e-9)


@pytest.mark.slow
def test_compile_kernels_bounds_its_instance():
    """The warm-up the job workers run gives a converged bound at most the proven optimum."""
    from routing.bounds.colgen import compile_kernels, warm_up_instance

    out = compile_kernels()
    opt = solve(warm_up_instance(), "exact", 30.0)
    assert opt.status == "optimal"
    assert out is not None and out.converged
    assert 0.0 < out.bound <= opt.objective * (1 + 1e-9)

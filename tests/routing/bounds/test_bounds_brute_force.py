"""Every lower bound against the brute-force optimum of small problems (issue 17).

Paper mode and the real presets (avionics power, cruise altitude, wind, hover), one type
and a mixed fleet: the optimum is found by trying every order of every delivery set with
every type (the cost model's search-grade price, battery and payload checked by
``ProblemData.can_fly``), then the best partition by a DP over subsets. No solver under
test is involved in it. Each bound must stay at or below it.
"""

from __future__ import annotations

import dataclasses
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
from routing.bounds.colgen import (
    GRID,
    CGOptions,
    ColumnGeneration,
    NgTables,
    _smoothing_weight,
    adjacency,
    column_generation_bound,
    compile_kernels,
    full_adjacency,
    price_columns,
    pricing_tables,
)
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
    # The kernels' first compile (seconds under load) is no part of any bound's deadline.
    compile_kernels()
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


# Column generation's variants (issue 17): Wentges smoothing with mispricing, the covering
# master, the allocation duals as first centre, partial pricing on nearest legs, and the
# pool as warm start. Partial pricing is forced on (2 neighbours) on these small problems.
VARIANTS = {
    "plain": CGOptions(smoothing=0.0, covering=False, allocate=False, partial=None),
    "smoothed": CGOptions(smoothing=0.5, covering=False, allocate=False, partial=None),
    "strong smoothing": CGOptions(smoothing=0.9, partial=None),
    "covering+allocation": CGOptions(smoothing=0.0, partial=None),
    "partial": CGOptions(partial=2, partial_rounds=50),
    "default": CGOptions(),
}


def variant_run(data, variant: str, rounds: int, pool_columns=None):
    tables = pricing_tables(data, GRID)
    opt = dataclasses.replace(VARIANTS[variant], max_iterations=rounds)
    cols = pool_columns if pool_columns is not None else solo_pool(data).columns()
    cg = ColumnGeneration(data, cols, tables, GRID, opt)
    return cg, cg.run(time.perf_counter() + 30.0)


@pytest.mark.parametrize("variant", sorted(VARIANTS))
def test_every_variant_bound_is_at_most_the_optimum_at_every_round(case, variant):
    name, data, opt = case
    cg, out = variant_run(data, variant, 200)
    assert out.converged, (name, variant)
    assert math.isfinite(out.bound) and 0.0 < out.bound <= opt * (1 + TOL), (name, variant)
    # Every round's best so far is a bound too, never falls, and the reported one is the
    # best of them (the Lagrangian of the best duals, not the last round's).
    best = [b for _, b, _ in cg.trace]
    assert all(b <= opt * (1 + TOL) for b in best if math.isfinite(b))
    assert all(b1 >= b0 for b0, b1 in itertools.pairwise(best))
    assert out.bound == max(best)
    # Stopped early at any round count, still a bound.
    for rounds in (1, 2, 3, 5):
        _, early = variant_run(data, variant, rounds)
        assert early.bound <= opt * (1 + TOL), (name, variant, rounds)


def test_more_rounds_never_lower_the_bound(case):
    # Rounds are deterministic, so a run of k + 1 rounds repeats the first k.
    _, data, _ = case
    bounds = [variant_run(data, "default", k)[1].bound for k in range(1, 8)]
    finite = [b for b in bounds if math.isfinite(b)]
    assert finite and all(b1 >= b0 for b0, b1 in itertools.pairwise(finite))


def test_warm_start_from_a_pool_and_given_centre_stay_below_the_optimum(case):
    # The search's pool as the master's start, and arbitrary (even poor) duals as the
    # first stability centre: the bound holds for any duals.
    name, data, opt = case
    pool = solo_pool(data)
    n = data.num_deliveries
    pairs = [(i, j) for i in range(1, n + 1) for j in range(i + 1, n + 1)]
    pool.add_many(pairs)
    tables = pricing_tables(data, GRID)
    rng = np.random.default_rng(3)
    for centre in (None, rng.uniform(0.0, 3.0, n) * opt / n, np.zeros(n)):
        for rounds in (1, 3, 200):
            cg = ColumnGeneration(data, pool.columns(), tables, GRID,
                                  CGOptions(max_iterations=rounds, partial=2))
            out = cg.run(time.perf_counter() + 30.0, start_duals=centre)
            assert out.bound <= opt * (1 + TOL), (name, rounds)
            if rounds == 200:
                assert out.converged and out.bound > 0.0


def test_smoothing_weight_reaches_the_lp_duals():
    # Mispricings lower the centre's weight to exactly 0 in finitely many steps, so that
    # a round at the LP's own duals comes and can prove convergence.
    for alpha in (0.0, 0.5, 0.8, 0.95):
        weights = [_smoothing_weight(alpha, k) for k in range(-1, 40)]
        assert weights[0] == 1.0
        assert weights[1] == pytest.approx(alpha)
        assert all(w1 <= w0 for w0, w1 in itertools.pairwise(weights))
        assert weights[-1] == 0.0


def test_partial_pricing_uses_only_near_legs_and_full_adjacency_is_every_leg():
    data = planar(12, 11, [octo()])
    table = pricing_tables(data, GRID)[0]
    fixed = table.lin.cost_fixed
    ptr, idx = adjacency(fixed, 3)
    n1 = fixed.shape[0]
    legs = {(i, int(j)) for i in range(1, n1) for j in idx[ptr[i]:ptr[i + 1]]}
    assert all((j, i) in legs for i, j in legs)  # both ways
    assert all(i != j and j >= 1 for i, j in legs)
    assert all(sum(1 for a, _ in legs if a == i) >= 3 for i in range(1, n1))
    full_ptr, full_idx = full_adjacency(n1)
    assert {(i, int(j)) for i in range(1, n1)
            for j in full_idx[full_ptr[i]:full_ptr[i + 1]]} == {
        (i, j) for i in range(1, n1) for j in range(1, n1)}
    rng = np.random.default_rng(5)
    pi = rng.uniform(0.5, 2.0, 12) * float(np.median(fixed[0, 1:]))
    for ng in (None, NgTables(fixed, 4)):
        found, _, _ = price_columns(table, GRID, pi, 12, ng=ng, adj=(ptr, idx))
        assert found
        for _, path in found:
            assert all((a, b) in legs for a, b in itertools.pairwise(path))
        # Fewer legs: never a lower least reduced cost than the exact pricing.
        exact, _, _ = price_columns(table, GRID, pi, 12, ng=ng)
        assert min(r for r, _ in found) >= min(r for r, _ in exact) - 1e-9 * abs(
            min(r for r, _ in exact))


def test_partial_pricing_converges_to_the_same_lp():
    # Without cuts the converged bound is the LP over every relaxed sortie: the same
    # whichever rounds got there (partial ones only add columns).
    data = planar(18, 12, [octo(), m100()], q=(0.1, 1.5))
    tables = pricing_tables(data, GRID)
    out = []
    for partial in (None, 3):
        opt = CGOptions(cuts=False, partial=partial, partial_rounds=50)
        out.append(ColumnGeneration(data, solo_pool(data).columns(), tables, GRID, opt).run(
            time.perf_counter() + 60.0))
    assert all(o.converged for o in out)
    assert out[1].bound == pytest.approx(out[0].bound, rel=1e-6)


def test_rounds_do_not_depend_on_the_clock_far_from_the_deadline(monkeypatch):
    # Exact and partial rounds alternate by count, so a deterministic run's columns and
    # bound are the same whatever the load: here a clock that jumps irregularly.
    data = planar(14, 13, [octo(), m100()], q=(0.1, 1.5))
    tables = pricing_tables(data, GRID)
    opt = CGOptions(partial=3, max_iterations=12)

    def run():
        cg = ColumnGeneration(data, solo_pool(data).columns(), tables, GRID, opt)
        out = cg.run(1e12)
        return out.bound, out.iterations, tuple(out.priced)

    steady = run()
    rng = np.random.default_rng(1)
    now = [0.0]

    def jumpy() -> float:
        now[0] += float(rng.exponential(5.0))
        return now[0]

    monkeypatch.setattr("routing.bounds.colgen.time.perf_counter", jumpy)
    assert run() == steady

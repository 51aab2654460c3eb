"""Rounded capacity cuts: valid for every feasible plan, and they tighten the bound."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest

from routing import solve
from routing.bounds import colgen
from routing.bounds.cuts import crossings, edge_flows, rhs, separate
from routing.search.pool import SortiePool
from tests.routing import factories
from tests.routing.factories import optimum_and_solo_pool


def instance(n: int, seed: int, battery_j: float = 1e9, q=(0.5, 3.0)):
    return factories.instance(n, seed, battery_j, q)


def random_plan(rng, q, cap):
    """A random capacity-feasible plan: deliveries in random order, split when full."""
    order = rng.permutation(np.arange(1, len(q)))
    plan, cur, load = [], [], 0.0
    for i in order:
        if load + q[i] > cap:
            plan.append(cur)
            cur, load = [], 0.0
        cur.append(int(i))
        load += q[i]
    plan.append(cur)
    return plan


def recorded_cuts(data, pool, monkeypatch):
    """Run the bound, recording every cut set it adds to the master."""
    sets = []
    real = colgen._add_cuts

    def record(part, paths, member, cut_rhs, new, q_kg, cap_kg):
        sets.extend(m for m, _ in new)
        return real(part, paths, member, cut_rhs, new, q_kg, cap_kg)

    monkeypatch.setattr(colgen, "_add_cuts", record)
    out = colgen.column_generation_bound(data, pool, time.perf_counter() + 30.0)
    return out, sets


@pytest.mark.slow
def test_every_separated_cut_holds_for_feasible_plans(monkeypatch):
    data = instance(14, 1)
    q = np.asarray(data.payloads_kg)
    pool = SortiePool(data)
    pool.add_many([(i,) for i in range(1, 15)])
    _, sets = recorded_cuts(data, pool, monkeypatch)
    assert sets, "no cut separated: the test would check nothing"
    opt = solve(data, "exact", 60.0)
    assert opt.status == "optimal"
    rng = np.random.default_rng(0)
    plans = [[list(s.stops) for s in opt.sorties]] + [random_plan(rng, q, 5.0)
                                                      for _ in range(200)]
    for members in sets:
        member = np.zeros((1, 15), dtype=bool)
        member[0, list(members)] = True
        need = rhs(q, members, 5.0)
        for plan in plans:
            assert sum(int(crossings(member, path)[0]) for path in plan) >= need


def test_separation_finds_a_set_short_of_its_crossings():
    # Three deliveries of 2 kg (Q = 5 kg) served by one and a half sorties' flow: the LP
    # solution x = 1/2 on each pair route crosses {1, 2, 3} 3 times, and it needs 2·2 = 4.
    q = np.array([0.0, 2.0, 2.0, 2.0])
    paths = [[1, 2], [2, 3], [3, 1]]
    flow = edge_flows(4, paths, np.full(3, 0.5))
    cuts = separate(flow, q, 5.0)
    assert cuts and cuts[0][0] == (1, 2, 3)
    assert cuts[0][1] == pytest.approx(1.0, rel=1e-9)


@pytest.mark.slow
def test_cuts_tighten_and_stay_below_the_optimum():
    data = instance(16, 3, 1.5e6, (0.5, 2.5))
    opt, pool = optimum_and_solo_pool(data)
    plain = colgen.column_generation_bound(data, pool, time.perf_counter() + 30.0, cuts=False)
    cut = colgen.column_generation_bound(data, pool, time.perf_counter() + 30.0)
    assert plain is not None and cut is not None and cut.converged
    # Here the ng-route LP leaves about 0.5 % to the optimum, and the cuts most of that.
    assert plain.bound * 1.002 < cut.bound <= opt.objective * (1 + 2e-9)


@pytest.mark.parametrize("iterations", [4, 6, 8, 10, 14])
@pytest.mark.slow
def test_lagrangian_bound_with_cuts_before_convergence_stays_valid(iterations):
    data = instance(16, 3, 1.5e6, (0.5, 2.5))
    opt = solve(data, "exact", 60.0)
    pool = SortiePool(data)
    pool.add_many([(i,) for i in range(1, 17)])
    out = colgen.column_generation_bound(data, pool, time.perf_counter() + 30.0, iterations)
    assert out is not None and math.isfinite(out.bound)
    assert out.bound <= opt.objective * (1 + 1e-9)

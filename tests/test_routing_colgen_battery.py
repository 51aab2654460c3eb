"""The battery in the column-generation pricing: it never prunes a sortie the drone can fly."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from routing import ProblemData, VehicleType
from routing.colgen import GRID, BatteryTables, NgTables, _price, _price_ng
from routing.pool import linear_costs, path_costs


def instance(n: int, seed: int, battery_j: float):
    rng = np.random.default_rng(seed)
    pts = rng.uniform(0, 4000, size=(n + 1, 2))
    pts[0] = 2000
    d = np.sqrt(((pts[:, None] - pts[None]) ** 2).sum(axis=2))
    payload = np.concatenate([[0.0], rng.uniform(0.5, 2.0, n)])
    return ProblemData(d, payload, (VehicleType("t", 7.0, 10.0, 5.0, battery_j),))


@pytest.mark.parametrize("ng_size", [1, 4])
def test_battery_pricing_never_misses_a_cheaper_flyable_sortie(ng_size):
    # The battery here forbids many 3-stop sorties; over every elementary sortie the drone
    # can fly, the least reduced cost at random duals must not be below the pricing's.
    data = instance(7, 11, 5.0e5)
    lin = linear_costs(data, 0)
    q = np.asarray(data.payloads_kg, dtype=float)
    step = 5.0 / GRID
    q_units = np.floor(q / step).astype(np.int64)
    bat = BatteryTables(lin, 5.0e5 * (1 + 1e-9))
    rng = np.random.default_rng(5)
    pruned_any = False
    for _ in range(6):
        pi = rng.uniform(0.5, 1.5, 7) * (lin.cost_fixed[0, 1:] + lin.cost_fixed[1:, 0])
        least = math.inf
        for k in (1, 2, 3):
            for order in itertools.permutations(range(1, 8), k):
                if q[list(order)].sum() > 5.0:
                    continue
                c = float(path_costs(lin.cost_fixed, lin.cost_per_kg, q, np.array(order)))
                if data.can_fly(0, list(order)):
                    least = min(least, c - float(pi[np.array(order) - 1].sum()))
        assert math.isfinite(least)
        got = {}
        for limit in (bat, None):
            if ng_size == 1:
                found, _, _ = _price(lin.cost_fixed, lin.cost_per_kg, q_units, step, GRID, pi,
                                     battery=limit)
            else:
                found, _, _ = _price_ng(lin.cost_fixed, lin.cost_per_kg, q_units, step, GRID,
                                        pi, NgTables(lin.cost_fixed, ng_size), battery=limit)
            got[limit is None] = min(rc for rc, _ in found)
        assert got[False] <= least + 1e-6 * abs(least)
        pruned_any |= got[False] > got[True] + 1e-6 * abs(got[True])
    # The check must bite somewhere, or this test would not test it.
    assert pruned_any

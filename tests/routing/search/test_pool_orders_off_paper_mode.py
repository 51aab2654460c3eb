"""The sortie pool orders through the cost model in every mode: off paper mode (climbs,
wind, avionics) every order of a short sortie is priced by ``data.cost`` itself, so the
pool keeps each set's cheapest battery-feasible order and drops no feasible set."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from energy.conditions import FlightConditions
from routing import ProblemData
from routing.model.cost_model import track_deg_planar
from routing.search.pool import SortiePool
from tests.routing.factories import MODES, WIND, paper_drone, problem, scatter, vehicle


def points(n: int, seed: int, spread_m: float) -> tuple[np.ndarray, np.ndarray]:
    return scatter(n, seed, spread_m, (0.3, 2.5))


@pytest.mark.parametrize("mode", sorted(MODES))
def test_paths_energy_is_the_sortie_energy(mode):
    make, conditions = MODES[mode]
    xy, q = points(7, 2, 3000.0)
    data = problem(xy, q, make(), conditions)
    rows = np.array([[1, 2, 3], [3, 2, 1], [4, 7, 5], [6, 1, 2]])
    got = data.cost.paths_energy_j(0, rows)
    assert got.shape == (4,)
    for row, e in zip(rows, got, strict=True):
        assert e == pytest.approx(data.cost.sortie_energy_j(0, row.tolist()), rel=1e-12)


# Instances (spread so that the battery rules out some orders and some sets) where ordering
# by the load-linear secants lost a set or kept a dearer order, one for each mode.
@pytest.mark.parametrize(("mode", "seed"), [
    ("avionics", 2), ("avionics+climb", 1), ("climb", 0), ("wind", 3)
])
def test_pool_keeps_the_cheapest_feasible_order_off_paper_mode(mode, seed):
    make, conditions = MODES[mode]
    xy, q = points(7, seed, 6000.0)
    data = problem(xy, q, make(), conditions)
    sets = [s for r in (2, 3, 4, 5) for s in itertools.combinations(range(1, 8), r)]
    pool = SortiePool(data)
    pool.add_many(sets)
    flyable = 0
    for s in sets:
        prices = [
            data.sortie_cost(0, list(p)) for p in itertools.permutations(s)
            if data.can_fly(0, list(p))
        ]
        got = pool.cost(0, s)
        if not prices:
            assert got is None
            continue
        flyable += 1
        assert got is not None, f"{s} can be flown but is not pooled"
        assert got == pytest.approx(min(prices), rel=1e-9)
    assert 0 < flyable < len(sets)


def test_wind_distance_objective_keeps_battery_feasible_orders():
    # The distance objective flies the shortest order the battery allows, priced by the
    # cost model (wind makes the two directions of a loop cost differently).
    xy, q = points(6, 4, 8000.0)
    d = np.hypot(xy[:, None, 0] - xy[None, :, 0], xy[:, None, 1] - xy[None, :, 1])
    data = ProblemData(
        d, q, (vehicle(paper_drone()),), objective="distance",
        conditions=FlightConditions(wind=WIND), track_deg=track_deg_planar(xy[:, 0], xy[:, 1]),
    )
    pool = SortiePool(data)
    sets = list(itertools.combinations(range(1, 7), 3))
    pool.add_many(sets)
    for s in sets:
        ok = [p for p in itertools.permutations(s) if data.can_fly(0, list(p))]
        got = pool.cost(0, s)
        if not ok:
            assert got is None
            continue
        assert got == pytest.approx(min(data.sortie_cost(0, list(p)) for p in ok), rel=1e-9)
        assert data.can_fly(0, list(pool.order(0, s)))


"""The shortest-distance baseline of a small exact plan: the fast paths give HiGHS's answer.

``app.services.baselines`` partitions a small plan's candidate sorties by distance with a
subset DP (one column per delivery set, no sortie limits) instead of the MILP, and computes
every permutation's length with a loop over the legs instead of one (sets, orders, legs)
array. Both must give what the slower ways give: the same floats, the same partition.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from app.services import baselines
from routing.exact.partition import partition_pool
from tests.routing.factories import instance


@pytest.mark.parametrize("k", range(2, baselines.BASELINE_PERM_MAX + 1))
def test_path_lengths_are_the_floats_of_the_summed_legs(k: int) -> None:
    # The argmin over orders must break float ties the way the sum over legs did.
    rng = np.random.default_rng(k)
    pts = np.round(rng.uniform(0, 50, size=(13, 2)))  # a grid: many equal lengths
    d = np.sqrt(((pts[:, None] - pts[None]) ** 2).sum(axis=2)) * 37.1
    perms = np.array(list(itertools.permutations(range(k))), dtype=np.int64)
    sets = np.array([rng.choice(np.arange(1, 13), k, replace=False) for _ in range(40)])
    nodes = sets[:, perms]
    zero = np.zeros((*nodes.shape[:2], 1), dtype=np.int64)
    path = np.concatenate([zero, nodes, zero], axis=-1)
    summed = d[path[..., :-1], path[..., 1:]].sum(axis=-1)
    assert np.array_equal(baselines._path_lengths_m(d, nodes), summed)


@pytest.mark.parametrize("seed", range(4))
def test_the_dp_partition_is_the_milp_partition(seed: int) -> None:
    data = instance(9, seed, battery_j=4e6, cap_kg=5.0, objective="distance")
    d = data.distance_m
    columns = []
    for size in (1, 2, 3):
        for stops in itertools.combinations(range(1, 10), size):
            if data.vehicle_types[0].carries(float(data.payloads_kg[list(stops)].sum())):
                path = (0, *stops, 0)
                columns.append((0, stops, float(d[path[:-1], path[1:]].sum())))
    chosen, length_m = baselines._partition_by_dp(data, columns)
    _, out = partition_pool(data, columns, 5.0)
    assert out is not None and out.optimal
    assert length_m == pytest.approx(out.objective, rel=1e-9)
    assert sorted(chosen) == sorted(out.chosen)


def test_the_dp_leaves_competing_types_to_the_milp() -> None:
    # Two types offering the same set: the DP would pick one by index, not as HiGHS does.
    data = instance(4, 0)
    columns = [(0, (1,), 1.0), (1, (1,), 1.0), (0, (2, 3, 4), 2.0)]
    assert baselines._partition_by_dp(data, columns) is None


def test_candidate_lengths_are_the_floats_of_each_path_summed() -> None:
    rng = np.random.default_rng(5)
    pts = rng.uniform(0, 9000, size=(15, 2))
    d = np.sqrt(((pts[:, None] - pts[None]) ** 2).sum(axis=2))
    orders = [tuple(rng.permutation(np.arange(1, 15))[:k].tolist())
              for k in (1, 2, 3, 5, 6, 7, 9, 14, 4, 2)]  # fmt: skip
    want = []
    for order in orders:
        path = (0, *order, 0)
        want.append(float(d[path[:-1], path[1:]].sum()))
    assert baselines._lengths_m(d, orders) == want

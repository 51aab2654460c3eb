"""The pool search's lead (routing.search.lead): never worse than the reference run.

The lead runs the reference's own PyVRP model first (peer-E's for energy, PyVRP alone's
for distance), so with the same seed and the same PyVRP iterations the search's plan must
cost at most the reference's. Deterministic searches (work limits, a far deadline), so
the outcome is the same under any load.
"""

from __future__ import annotations

import time

import numpy as np
import pytest

from routing import ProblemData, Sortie, VehicleType, evaluate
from routing.search.lead import (
    peer_e_model,
    polish,
    routes_of,
    solve_model,
    split_sortie,
)
from routing.search.pool import SortiePool
from routing.search.pool_search import deterministic_lead_iterations, pool_search
from tests.routing.factories import instance, mixed_fleet_instance

# Far enough that the clock never cuts a deterministic step, however loaded the machine.
FAR_S = 600.0
# The search's work is sized for this many seconds of an unloaded core (its lead gets
# SHARES["search_lead"] of it); small, so the tests stay short.
WORK_S = 0.8


def _peer_e(data: ProblemData, iterations: int, seed: int) -> float:
    """peer-E (bench/peers.py's recipe) by PyVRP iterations: its plan's priced energy."""
    res = solve_model(peer_e_model(data), seed, iterations, None)
    plan, _ = polish(SortiePool(data), routes_of(res.best))
    ev = evaluate(data, plan)
    assert ev.feasible
    return ev.objective


@pytest.mark.parametrize(
    "data",
    [instance(40, 3, battery_j=1.2e6), mixed_fleet_instance(36, 5)],
    ids=["single", "mixed"],
)
def test_energy_plan_never_worse_than_peer_e(data: ProblemData) -> None:
    seed = 4
    its = deterministic_lead_iterations(data, WORK_S)
    peer = _peer_e(data, its, seed)
    out = pool_search(data, time.perf_counter() + FAR_S, WORK_S, seed, deterministic=True)
    assert out.stop_reason == "work limit" and not out.unserved
    ours = evaluate(data, out.sorties)
    assert ours.feasible
    assert ours.objective <= peer * (1 + 1e-9)
    # The lead's iterations are the ones the peer ran (the comparison is like for like).
    assert f"lead PyVRP run of {its} iterations on peer-E's model" in out.detail


def _cvrp_like(n: int, seed: int) -> ProblemData:
    """A CVRPLIB-like instance: integer coordinates and distances, integer demands."""
    rng = np.random.default_rng(seed)
    xy = rng.integers(0, 1000, size=(n + 1, 2)).astype(float)
    xy[0] = 500.0
    d = np.round(np.sqrt(((xy[:, None] - xy[None]) ** 2).sum(axis=2)))
    q = np.concatenate([[0.0], rng.integers(1, 30, n).astype(float)])
    vt = VehicleType("truck", 1.0, 1.0, 100.0, 1e15)
    return ProblemData(d, q, (vt,), objective="distance")


def _pyvrp_alone(data: ProblemData, iterations: int, seed: int) -> float:
    """PyVRP on its own (the bench's model, written out here): the best plan's distance."""
    import pyvrp
    from pyvrp.stop import MaxIterations

    n = data.num_deliveries
    di = np.rint(data.distance_m).astype(np.int64)
    qi = np.rint(data.payloads_kg).astype(np.int64)
    model = pyvrp.ProblemData(
        [pyvrp.Location(0.0, 0.0) for _ in range(n + 1)],
        [pyvrp.Client(location=i, delivery=[int(qi[i])]) for i in range(1, n + 1)],
        [pyvrp.Depot(location=0)],
        [pyvrp.VehicleType(num_available=n, capacity=[100], max_distance=2**62)],
        [di],
        [np.zeros_like(di)],
    )
    res = pyvrp.solve(model, MaxIterations(iterations), seed=seed, display=False,
                      collect_stats=False)
    assert res.best.is_feasible()
    return float(res.cost())


# Slow: a distance round is a long PyVRP segment (20,000 iterations at this size).
@pytest.mark.slow
def test_distance_plan_never_worse_than_pyvrp_alone() -> None:
    data = _cvrp_like(40, 11)
    seed = 2
    its = deterministic_lead_iterations(data, WORK_S)
    alone = _pyvrp_alone(data, its, seed)
    out = pool_search(data, time.perf_counter() + FAR_S, WORK_S, seed, deterministic=True)
    assert out.stop_reason == "work limit" and not out.unserved
    ours = evaluate(data, out.sorties)
    assert ours.feasible
    assert ours.objective <= alone + 1e-6


def test_split_sortie_covers_a_route_too_long_for_one_sortie_with_feasible_ones() -> None:
    # Eight parcels of 0.2-3 kg: over the 5 kg payload and the battery as one sortie.
    data = instance(8, 1, battery_j=6e5)
    whole = Sortie(0, tuple(range(1, 9)))
    assert not evaluate(data, [whole]).feasible
    parts = split_sortie(data, whole)
    assert sorted(i for s in parts for i in s.stops) == list(whole.stops)
    assert evaluate(data, parts).feasible
    assert len(parts) > 1

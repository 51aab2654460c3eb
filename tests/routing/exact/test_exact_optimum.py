"""The exact method against brute force (all partitions × all orders), independent of it.

The brute force below shares no code with ``routing``: it enumerates set partitions and
permutations and flies each sortie leg by leg with its own arithmetic.
"""

from __future__ import annotations

import itertools
import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from routing import ProblemData, VehicleType, evaluate, solve
from tests.routing.factories import fly, partitions

DATA = Path(__file__).resolve().parent.parent / "bench" / "data" / "cvrplib"


def brute_force(d, q, types, objective="energy", limits=None) -> float:
    """Least objective over all partitions, orders and type choices (inf if none)."""
    n = len(q) - 1
    best_block: dict[tuple[int, ...], list[float]] = {}
    for r in range(1, n + 1):
        for block in itertools.combinations(range(1, n + 1), r):
            per_type = []
            for c, m, cap, e_max in types:
                best = math.inf
                if sum(q[i] for i in block) <= cap + 1e-12:
                    for order in itertools.permutations(block):
                        e = fly(d, q, c, m, order)
                        if e > e_max * (1 + 1e-12):
                            continue
                        if objective == "energy":
                            cost = e
                        else:
                            path = [0, *order, 0]
                            cost = sum(d[a][b] for a, b in itertools.pairwise(path))
                        best = min(best, cost)
                per_type.append(best)
            best_block[block] = per_type
    best = math.inf
    for part in partitions(list(range(1, n + 1))):
        blocks = [tuple(sorted(b)) for b in part]
        if limits is None:
            best = min(best, sum(min(best_block[b]) for b in blocks))
        else:
            for assign in itertools.product(range(len(types)), repeat=len(blocks)):
                if any(assign.count(t) > limits[t] for t in range(len(types))):
                    continue
                best = min(best, sum(best_block[b][t] for b, t in zip(blocks, assign, strict=True)))
    return best


def random_instance(seed: int, n: int, side_m: float = 5000.0, q_hi: float = 4.0):
    rng = np.random.default_rng(seed)
    pts = rng.uniform(-side_m / 2, side_m / 2, size=(n + 1, 2))
    pts[0] = 0.0
    d = np.sqrt(((pts[:, None] - pts[None]) ** 2).sum(axis=2))
    q = np.concatenate([[0.0], rng.uniform(0.2, q_hi, n)])
    return d, q


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    seed=st.integers(0, 10_000),
    n=st.integers(1, 6),
    cap=st.sampled_from([3.0, 6.0, 100.0]),
    battery_j=st.sampled_from([4e5, 1.5e6, 1e9]),
)
def test_exact_matches_brute_force_one_type(seed, n, cap, battery_j):
    d, q = random_instance(seed, n)
    vt = VehicleType("t", 6.9, 10.0, cap, battery_j)
    data = ProblemData(d, q, (vt,))
    res = solve(data, "exact", 20.0)
    served = [i for i in range(1, n + 1) if i not in {u for u, _ in res.unserved}]
    sub_best = brute_force(
        d[np.ix_([0, *served], [0, *served])].tolist(),
        [0.0, *(q[i] for i in served)],
        [(6.9, 10.0, cap, battery_j)],
    )
    ev = evaluate(data, res.sorties, served=set(served))
    assert ev.feasible, ev.violations
    if served:
        # Status rule (TEAM.md): any unserved delivery makes the status infeasible.
        assert res.status == ("infeasible" if res.unserved else "optimal")
        assert ev.objective == pytest.approx(sub_best, rel=1e-9)
        assert res.lower_bound == pytest.approx(sub_best, rel=1e-9)


@settings(max_examples=12, deadline=None)
@given(seed=st.integers(0, 10_000), n=st.integers(2, 6), limited=st.booleans())
def test_exact_two_types_and_sortie_limits(seed, n, limited):
    d, q = random_instance(seed, n, q_hi=3.0)
    types = [(6.9, 10.0, 5.0, 3e6), (3.7, 3.7, 1.0 + 2.0 * (seed % 2), 3.7e5)]
    limits = [1, 1] if limited else None
    vts = tuple(
        VehicleType(f"t{k}", c, m, cap, e, count=1, max_sorties=(1 if limited else None))
        for k, (c, m, cap, e) in enumerate(types)
    )
    data = ProblemData(d, q, vts)
    res = solve(data, "exact", 3.0)
    best = brute_force(d.tolist(), q.tolist(), types, limits=limits)
    if math.isinf(best):
        assert res.status != "optimal" or res.unserved
        return
    assert not res.unserved
    ev = evaluate(data, res.sorties)
    assert ev.feasible, ev.violations
    assert res.status == "optimal"
    assert ev.objective == pytest.approx(best, rel=1e-6)


@settings(max_examples=10, deadline=None)
@given(seed=st.integers(0, 10_000), n=st.integers(2, 6))
@pytest.mark.slow
def test_exact_distance_objective_matches_brute_force(seed, n):
    d, q = random_instance(seed, n)
    vt = VehicleType("t", 6.9, 10.0, 6.0, 1e9)
    data = ProblemData(d, q, (vt,), objective="distance")
    res = solve(data, "exact", 20.0)
    best = brute_force(d.tolist(), q.tolist(), [(6.9, 10.0, 6.0, 1e9)], objective="distance")
    assert res.objective == pytest.approx(best, rel=1e-9)
    assert evaluate(data, res.sorties).total_distance_m == pytest.approx(best, rel=1e-9)


@pytest.mark.slow
def test_splitting_beats_the_best_single_tour():
    """With ample capacity the optimum may still split: the formulation leaves it open."""
    wins = 0
    for seed in range(8):
        d, q = random_instance(seed, 7, q_hi=1.0)
        vt = VehicleType("t", 6.9, 10.0, 100.0, 1e12)
        res = solve(ProblemData(d, q, (vt,)), "exact", 20.0)
        single = min(fly(d, q, 6.9, 10.0, p) for p in itertools.permutations(range(1, 8)))
        assert res.objective <= single * (1 + 1e-12)
        wins += res.objective < single * (1 - 1e-6)
    assert wins >= 1


@pytest.mark.slow
def test_tsp_on_a_circle_reaches_the_perimeter():
    """Points on a circle: the shortest tour is the polygon, a known optimum."""
    k = 10
    ang = np.linspace(0, 2 * np.pi, k + 1)[:-1]
    perm = np.random.default_rng(3).permutation(k)
    pts = np.c_[np.cos(ang[perm]), np.sin(ang[perm])] * 1000.0
    d = np.sqrt(((pts[:, None] - pts[None]) ** 2).sum(axis=2))
    q = np.r_[0.0, np.full(k - 1, 0.1)]
    vt = VehicleType("t", 1.0, 1.0, 100.0, 1e12)
    res = solve(ProblemData(d, q, (vt,), objective="distance"), "exact", 20.0)
    perimeter = k * 2 * 1000.0 * math.sin(math.pi / k)
    assert res.status == "optimal"
    assert res.objective == pytest.approx(perimeter, rel=1e-9)


def _cvrp(name: str) -> tuple[ProblemData, float]:
    vrplib = pytest.importorskip("vrplib")
    inst = vrplib.read_instance(str(DATA / f"{name}.vrp"))
    sol = vrplib.read_solution(str(DATA / f"{name}.sol"))
    d = np.asarray(inst["edge_weight"], dtype=float)
    if inst.get("edge_weight_type") == "EUC_2D":
        d = np.round(d)  # TSPLIB convention: nearest integer, as the BKS uses
    demand = np.asarray(inst["demand"], dtype=float)
    vt = VehicleType("truck", 1.0, 1.0, float(inst["capacity"]), 1e15)
    return ProblemData(d, demand, (vt,), objective="distance"), float(sol["cost"])


@pytest.mark.parametrize("name", ["E-n13-k4", "P-n16-k8"])
@pytest.mark.slow
def test_cvrp_exact_reaches_known_optimum(name):
    data, bks = _cvrp(name)
    res = solve(data, "exact", 30.0)
    assert res.status == "optimal"
    assert res.objective == pytest.approx(bks, abs=1e-6)
    assert evaluate(data, res.sorties).feasible

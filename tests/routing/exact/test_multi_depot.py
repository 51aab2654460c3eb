"""Several depots (issue 20): the exact plan over two hubs against a brute force.

The brute force tries every way to split the deliveries into sorties, every type for each
sortie (so every hub) and every visiting order, pricing each sortie from its type's hub by
the paper's Eq. 35 written out here (``fly``), within payload, battery and sortie limits.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from routing import ProblemData, Sortie, VehicleType
from routing.multi_depot import Hubs, evaluate_hubs, solve_hubs_exact
from tests.routing.factories import fly, partitions

C, M = 7.0, 10.0


def _hubs(seed: int, n: int, battery_j: float, limits=(None, None)) -> tuple[Hubs, list]:
    rng = np.random.default_rng(seed)
    hubs_xy = np.array([[-2500.0, 0.0], [2500.0, 300.0]])
    xy = rng.uniform(-4000, 4000, (n, 2))
    q = np.concatenate([[0.0], rng.uniform(0.3, 2.5, n)])
    types = (VehicleType("west", C, M, 4.0, battery_j, count=1, max_sorties=limits[0]),
             VehicleType("east", C * 0.8, M, 3.0, battery_j, count=1, max_sorties=limits[1]))
    problems, mats = [], []
    for h in hubs_xy:
        pts = np.vstack([h, xy])
        d = np.hypot(*(pts[:, None, :] - pts[None, :, :]).transpose(2, 0, 1))
        mats.append(d)
        problems.append(ProblemData(d, q, types))
    return Hubs(tuple(problems), (0, 1)), mats


def _brute(hubs: Hubs, mats) -> float:
    data = hubs.problems[0]
    q = data.payloads_kg
    types = data.vehicle_types
    best = np.inf
    for part in partitions(list(range(1, data.num_deliveries + 1))):
        # Each block's cheapest (type, order) under the limits: try every type per block.
        options = []
        for block in part:
            opts = []
            for t, vt in enumerate(types):
                if sum(q[i] for i in block) > vt.max_payload_kg + 1e-9:
                    continue
                d = mats[hubs.home[t]]
                e = min(fly(d, q, vt.c_j_per_m_per_kg, vt.empty_mass_kg, o)
                        for o in itertools.permutations(block))
                if e <= vt.usable_energy_j * (1 + 1e-9):
                    opts.append((t, e))
            options.append(opts)
        if any(not o for o in options):
            continue
        for pick in itertools.product(*options):
            used = [sum(1 for t, _ in pick if t == k) for k in range(len(types))]
            if any(vt.sortie_limit is not None and used[k] > vt.sortie_limit
                   for k, vt in enumerate(types)):
                continue
            best = min(best, sum(e for _, e in pick))
    return best


@pytest.mark.parametrize(("seed", "n", "battery_j", "limits"), [
    (1, 5, 2.0e6, (None, None)),
    (2, 6, 1.5e6, (None, None)),
    (3, 6, 3.0e6, (2, 1)),
])  # fmt: skip
def test_exact_over_two_hubs_matches_a_brute_force(seed, n, battery_j, limits) -> None:
    hubs, mats = _hubs(seed, n, battery_j, limits)
    plan = solve_hubs_exact(hubs, 4.0)
    want = _brute(hubs, mats)
    assert np.isfinite(want) and not plan.unserved
    assert plan.proven
    assert plan.objective == pytest.approx(want, rel=1e-9)
    ev = evaluate_hubs(hubs, plan.sorties)
    assert ev.violations == ()
    assert ev.total_energy_j == pytest.approx(want, rel=1e-9)
    # Both hubs fly: the split between them is the solver's decision, not one hub's.
    assert {hubs.home[s.vehicle_type] for s in plan.sorties} == {0, 1}


def test_evaluate_prices_each_sortie_from_its_own_hub() -> None:
    hubs, mats = _hubs(4, 4, 1e9)
    data = hubs.problems[0]
    q, vt_w, vt_e = data.payloads_kg, *data.vehicle_types
    sorties = [Sortie(0, (1,)), Sortie(0, (2,)), Sortie(1, (3,)), Sortie(1, (4,))]
    ev = evaluate_hubs(hubs, sorties)
    want = sum(fly(mats[0], q, vt_w.c_j_per_m_per_kg, M, (i,)) for i in (1, 2)) + sum(
        fly(mats[1], q, vt_e.c_j_per_m_per_kg, M, (i,)) for i in (3, 4))
    assert ev.violations == () and ev.total_energy_j == pytest.approx(want, rel=1e-12)
    twice = evaluate_hubs(hubs, [*sorties, Sortie(1, (1,))])
    assert any("delivery 1 served 2 times" in v for v in twice.violations)


def test_heuristic_over_hubs_is_feasible_and_no_worse_than_the_nearest_hubs() -> None:
    from routing.multi_depot import solve_hubs_heuristic

    hubs, _ = _hubs(5, 40, 3.0e6)
    plan = solve_hubs_heuristic(hubs, 3.0, seed=1)
    assert not plan.unserved and not plan.proven
    ev = evaluate_hubs(hubs, plan.sorties)
    assert ev.violations == ()
    assert ev.total_energy_j == pytest.approx(plan.objective, rel=1e-9)
    # The partition starts from each delivery flown from its nearest hub: never dearer.
    assert plan.nearest_hub_objective is not None
    assert plan.objective <= plan.nearest_hub_objective * (1 + 1e-9)
    assert {hubs.home[s.vehicle_type] for s in plan.sorties} == {0, 1}


def test_heuristic_over_hubs_is_near_the_exact_plan_on_a_small_case() -> None:
    from routing.multi_depot import solve_hubs_heuristic

    hubs, _ = _hubs(2, 6, 1.5e6)
    exact_plan = solve_hubs_exact(hubs, 4.0)
    heuristic = solve_hubs_heuristic(hubs, 2.0, seed=0)
    assert heuristic.objective >= exact_plan.objective * (1 - 1e-9)
    assert heuristic.objective <= exact_plan.objective * 1.05


def test_each_hubs_local_problem_and_its_cost_model_are_made_once() -> None:
    # Every solver, bound and check asks for a hub's local problem: a new one each time
    # rebuilt its cost model (seconds of per-arc series in wind around zones).
    hubs, _ = _hubs(0, 5, 5e6)
    first, types = hubs.local(0)
    again, types_again = hubs.local(0)
    assert again is first and again.cost is first.cost
    assert types_again == types
    types_again.append(99)  # the caller's list is its own
    assert hubs.local(0)[1] == types

"""The greedy construction: feasible, complete, deterministic, and a floor under the search."""

from __future__ import annotations

import time

import pytest

from routing import evaluate, solve
from routing.search.construct import greedy_sorties
from tests.routing.factories import mixed_fleet_instance as instance


@pytest.mark.parametrize("seed", range(4))
def test_greedy_plan_is_feasible_and_serves_everyone(seed):
    data = instance(120, seed)
    sorties = greedy_sorties(data)
    check = evaluate(data, tuple(sorties))
    assert check.feasible, check.violations[:3]
    served = sorted(i for s in sorties for i in s.stops)
    assert served == list(range(1, 121))


def test_greedy_plan_is_deterministic():
    data = instance(80, 7)
    assert greedy_sorties(data) == greedy_sorties(data)


def test_greedy_respects_a_tight_battery_by_splitting_sorties():
    # 1.4 MJ still lets the octocopter fly every delivery alone, but few together.
    roomy, tight = instance(60, 3, battery_j=6.0e6), instance(60, 3, battery_j=1.4e6)
    assert len(greedy_sorties(tight)) > len(greedy_sorties(roomy))
    assert evaluate(tight, tuple(greedy_sorties(tight))).feasible


def test_greedy_leaves_out_what_no_drone_can_fly_alone():
    data = instance(10, 1, battery_j=1.0e5)  # too small a battery for the far deliveries
    sorties = greedy_sorties(data)
    for s in sorties:
        vt = data.vehicle_types[s.vehicle_type]
        assert data.cost.sortie_energy_j(s.vehicle_type, list(s.stops)) <= vt.usable_energy_j
    served = {i for s in sorties for i in s.stops}

    def can_fly_alone(i: int) -> bool:
        return any(
            data.payloads_kg[i] <= vt.max_payload_kg
            and data.cost.sortie_energy_j(t, [i]) <= vt.usable_energy_j
            for t, vt in enumerate(data.vehicle_types)
        )

    assert served == {i for i in range(1, 11) if can_fly_alone(i)}
    assert len(served) < 10  # the instance does leave some out


@pytest.mark.slow
def test_large_instance_with_a_short_limit_still_gets_a_complete_plan():
    """Before the greedy start, 1,000 deliveries in 10 s came back with nothing planned."""
    data = instance(700, 11)
    t0 = time.perf_counter()
    result = solve(data, "heuristic", 4.0)
    elapsed = time.perf_counter() - t0
    assert result.status == "feasible"
    assert result.unserved == ()
    assert evaluate(data, result.sorties).feasible
    assert elapsed < 4.0 * 1.5
    greedy = evaluate(data, tuple(greedy_sorties(data))).objective
    assert result.objective <= greedy * (1 + 1e-9)

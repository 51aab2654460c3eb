"""CP-SAT's exact multi-trip schedules against the brute force and the exact labelling.

``method: exact`` runs CP-SAT above the labelling's size (``EXACT_MAX``); here
``EXACT_MAX`` is lowered so CP-SAT plans the small cases the brute force of
``test_timed_exact`` (no code shared with ``routing``) can check: several sorties per
drone, battery swaps, shifts, windows, two types and priorities.
"""

from __future__ import annotations

import pytest

from routing.check.evaluate import evaluate
from routing.check.schedule import evaluate_schedule
from routing.time import timed
from routing.time.timed import solve_timed
from tests.routing.time.test_timed_bound import eight_deliveries
from tests.routing.time.test_timed_exact import Brute, instance, vehicle


@pytest.fixture
def cpsat(monkeypatch):
    monkeypatch.setattr(timed, "EXACT_MAX", 0)


def check_against(data, res, energy_j: float, served: set[int]) -> None:
    assert "CP-SAT" in res.method_reason
    got = {i for s in res.sorties for i in s.stops}
    assert len(got) == len(served)
    assert res.objective == pytest.approx(energy_j, rel=1e-7)
    assert evaluate_schedule(data, res.schedule).violations == ()
    assert evaluate(data, res.sorties, served=got).feasible
    if not res.unserved:
        assert res.status == "optimal" and res.stop_reason == "proven optimal"
        assert res.lower_bound == pytest.approx(res.objective, rel=1e-9)


@pytest.mark.slow
@pytest.mark.parametrize("seed", range(3))
def test_two_drones_windows_swaps_shift_match_brute_force(cpsat, seed):
    types = [vehicle("octo-16", 4.0, 2, swap_s=300.0, shift_s=2400.0)]
    data = instance(5, seed, types, windows=3)
    served, energy = Brute(data).best(data)
    res = solve_timed(data, "exact", 20.0)
    check_against(data, res, energy, set(served))


@pytest.mark.slow
@pytest.mark.parametrize("seed", range(2))
def test_one_drone_many_sorties_matches_brute_force(cpsat, seed):
    """One drone, small payload: every plan is several sorties in a row with swaps."""
    types = [vehicle("octo-16", 2.5, 1, swap_s=150.0)]
    data = instance(5, seed, types, windows=3, side_m=3000.0)
    served, energy = Brute(data).best(data)
    res = solve_timed(data, "exact", 20.0)
    assert len(res.sorties) >= 2
    check_against(data, res, energy, set(served))


@pytest.mark.slow
@pytest.mark.parametrize("seed", range(2))
def test_two_types_with_priorities_match_brute_force(cpsat, seed):
    types = [vehicle("octo-16", 3.0, 1, swap_s=200.0, shift_s=1800.0),
             vehicle("alta8", 3.0, 1, swap_s=100.0, shift_s=1500.0)]
    data = instance(5, seed, types, windows=2, priorities=True)
    served, energy = Brute(data).best(data)
    res = solve_timed(data, "exact", 20.0)
    got = {i for s in res.sorties for i in s.stops}
    assert sorted(data.priority[list(got)]) == sorted(data.priority[list(served)])
    check_against(data, res, energy, set(served))


@pytest.mark.slow
@pytest.mark.parametrize("seed", range(2))
def test_eight_deliveries_match_the_labelling(seed):
    """At 8 deliveries (above EXACT_MAX) exact runs CP-SAT; the labelling agrees."""
    data, best = eight_deliveries(seed, 2000.0)
    res = solve_timed(data, "exact", 30.0)
    served = {i for s in best.sorties for i in s.sortie.stops}
    check_against(data, res, best.energy_j, served)


@pytest.mark.slow
def test_auto_with_ten_seconds_proves_eight_deliveries_by_cpsat():
    """auto tries CP-SAT above the labelling's size when the limit allows."""
    data, best = eight_deliveries(0, 2000.0)
    res = solve_timed(data, "auto", 10.0)
    assert "CP-SAT first" in res.method_reason
    served = {i for s in best.sorties for i in s.sortie.stops}
    if res.status == "optimal":
        check_against(data, res, best.energy_j, served)
    else:  # CP-SAT stopped before its proof on a loaded machine: still bounded
        assert res.lower_bound <= best.energy_j * (1 + 1e-9)


@pytest.mark.slow
@pytest.mark.parametrize("seed", range(2))
def test_short_shift_leaves_the_same_out_as_the_labelling(seed):
    """Not everything fits: CP-SAT leaves out what the labelling does, at its energy, and
    its proof stands (the schedule lists the rest as unserved)."""
    from routing.time.schedule import build_schedule
    from routing.time.timed import exact_timed

    types = [vehicle("octo-16", 4.0, 2, swap_s=120.0, shift_s=700.0)]
    data = instance(8, seed, types, windows=4, side_m=3000.0, priorities=True)
    sorties, drones = exact_timed(data, list(range(1, 9)))
    best = build_schedule(data, sorties, drones)
    res = solve_timed(data, "exact", 20.0)
    served = {i for s in sorties for i in s.stops}
    assert res.unserved and len(res.unserved) == 8 - len(served)
    assert sorted(data.priority[[i for s in res.sorties for i in s.stops]]) == sorted(
        data.priority[list(served)])
    assert res.objective == pytest.approx(best.energy_j, rel=1e-7)
    assert res.stop_reason == "proven optimal" and res.status == "infeasible"
    assert evaluate_schedule(data, res.schedule).violations == ()

"""Every timed plan reports a lower bound, and the bound is below the true optimum.

The optimum comes from the brute force of ``test_timed_exact`` (no code shared with
``routing``) on small cases, and from the exact labelling at 8 deliveries; the bound is the
heuristic's (the untimed relaxation of the deliveries it serves, ``routing.time.bound``).
"""

from __future__ import annotations

import pytest

from routing.bounds.capacity import capacity_bound
from routing.check.schedule import evaluate_schedule
from routing.time.bound import PREFIX, timed_bound, untimed
from routing.time.schedule import build_schedule
from routing.time.tighten import KIND as TIMED_KIND
from routing.time.timed import exact_timed, solve_timed
from tests.routing.time.test_timed_exact import Brute, instance, vehicle

REL = 1e-9


def assert_bounded(res, optimum_j: float) -> None:
    assert res.lower_bound is not None
    assert res.bound_kind is not None and res.bound_kind
    assert res.lower_bound <= optimum_j * (1 + REL)
    assert res.lower_bound <= res.objective * (1 + REL)
    assert res.lower_bound > 0
    if res.status == "optimal":
        assert res.objective == pytest.approx(optimum_j, rel=1e-7)


@pytest.mark.parametrize("seed", range(3))
@pytest.mark.parametrize("method", ["heuristic", "exact"])
def test_bound_below_brute_force_two_drones_shift(seed, method):
    types = [vehicle("octo-16", 4.0, 2, swap_s=300.0, shift_s=2400.0)]
    data = instance(5, seed, types, windows=3)
    served, optimum = Brute(data).best(data)
    res = solve_timed(data, method, 3.0)
    assert not res.unserved and len(served) == data.num_deliveries
    assert_bounded(res, optimum)
    assert evaluate_schedule(data, res.schedule).violations == ()
    if method == "heuristic":
        assert res.bound_kind.startswith((PREFIX, TIMED_KIND))


@pytest.mark.parametrize("seed", range(2))
def test_bound_below_brute_force_two_types(seed):
    types = [vehicle("octo-16", 3.0, 1, swap_s=200.0), vehicle("alta8", 3.0, 1, swap_s=100.0)]
    data = instance(5, seed, types, windows=4)
    served, optimum = Brute(data).best(data)
    res = solve_timed(data, "heuristic", 3.0)
    if len(served) == data.num_deliveries and not res.unserved:
        assert_bounded(res, optimum)


def eight_deliveries(seed: int, side_m: float):
    """Eight deliveries, two drones with swaps and a shift, and the labelling's optimum."""
    types = [vehicle("octo-16", 4.0, 2, swap_s=120.0, shift_s=4000.0)]
    data = instance(8, seed, types, windows=4, side_m=side_m)
    sorties, drones = exact_timed(data, list(range(1, 9)))
    return data, build_schedule(data, sorties, drones)


@pytest.mark.slow
@pytest.mark.parametrize("seed", range(2))
def test_bound_below_exact_optimum_at_eight(seed):
    data, best = eight_deliveries(seed, 3000.0)
    if best.unserved:
        pytest.skip("not every delivery fits this seed's fleet day")
    res = solve_timed(data, "heuristic", 3.0)
    assert_bounded(res, best.energy_j)


def test_bound_covers_only_the_served_deliveries():
    """A bound on a subset is below the bound on the whole (fewer deliveries, less energy)."""
    types = [vehicle("octo-16", 4.0, 2, swap_s=120.0)]
    data = instance(6, 0, types, windows=2)
    whole, _ = timed_bound(data, range(1, 7), float("inf"))
    part, kind = timed_bound(data, range(1, 4), float("inf"))
    assert 0 < part < whole
    assert kind.startswith((PREFIX, TIMED_KIND))
    assert timed_bound(data, [], float("inf"))[0] == 0.0


def test_larger_timed_plan_has_the_column_generation_bound():
    """Above the untimed solve's size, in paper mode, column generation from the plan's
    own sorties bounds it, at least as high as the capacity bound."""
    types = [vehicle("octo-16", 4.0, 6, swap_s=120.0)]
    data = instance(70, 1, types, windows=35, side_m=3000.0)
    res = solve_timed(data, "heuristic", 5.0)
    assert res.lower_bound is not None and 0 < res.lower_bound <= res.objective
    assert res.bound_kind.startswith(PREFIX)
    sub = untimed(data).subset([0, *sorted(i for s in res.sorties for i in s.stops)])
    assert res.lower_bound >= capacity_bound(sub) * (1 - 1e-9)
    assert "column generation" in res.bound_kind or "capacity" in res.bound_kind


def test_exact_above_its_limit_returns_a_plan_with_a_certified_gap(monkeypatch):
    """Above EXACT_LIMIT deliveries exact runs the heuristic and still reports a bound."""
    from routing.time import timed

    monkeypatch.setattr(timed, "EXACT_LIMIT", 5)
    types = [vehicle("octo-16", 4.0, 2, swap_s=120.0)]
    data = instance(6, 3, types, windows=3)
    res = solve_timed(data, "exact", 3.0)
    assert res.method == "heuristic" and "more than 5 deliveries" in res.method_reason
    assert res.lower_bound is not None and res.lower_bound <= res.objective * (1 + REL)
    assert res.bound_kind.startswith((PREFIX, TIMED_KIND))

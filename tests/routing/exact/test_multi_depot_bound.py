"""The lower bound over several depots (issue 20) against brute force and the exact plan.

The untimed reference is ``test_multi_depot``'s brute force (every split into sorties, every
type, so every hub, every order); the timed one is ``test_multi_depot_timed``'s (every
assignment to the two hubs, each hub's share planned by the exact timed solver). A bound
summed over one plan's assignment would be no bound: these references range over every
assignment.
"""

from __future__ import annotations

import time

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from routing.bounds.capacity import capacity_bound
from routing.bounds.colgen import compile_kernels
from routing.multi_depot import Hubs, evaluate_hubs, solve_hubs_exact, solve_hubs_heuristic
from routing.multi_depot_bound import (
    CAPACITY_KIND,
    CG_KIND,
    EXACT_KIND,
    hub_capacity_bound,
    hub_colgen_bound,
    hubs_bound,
    restricted,
)
from routing.time.bound import PREFIX
from tests.routing.exact import test_multi_depot as untimed_case
from tests.routing.exact import test_multi_depot_timed as timed_case

# Generous: the bound's rounds stop when the LP converges (a few rounds on these sizes);
# the deadline is only there so that a loaded machine never cuts it to the weak bound.
DEADLINE_S = 30.0


@pytest.fixture(scope="module", autouse=True)
def _compiled() -> None:
    compile_kernels()  # the pricing kernels' first compile is no part of any bound's time


def _all(hubs: Hubs) -> range:
    return range(1, hubs.num_deliveries + 1)


@pytest.mark.parametrize(("seed", "n", "battery_j"), [
    (1, 5, 2.0e6), (2, 6, 1.5e6), (6, 6, 3.0e6), (8, 4, 1.2e6),
])  # fmt: skip
def test_the_column_generation_bound_is_below_the_brute_force_and_close(seed, n,
                                                                        battery_j) -> None:
    hubs, mats = untimed_case._hubs(seed, n, battery_j)
    want = untimed_case._brute(hubs, mats)
    assert np.isfinite(want)
    cg = hub_colgen_bound(hubs, time.perf_counter() + DEADLINE_S)
    assert cg is not None and cg <= want * (1 + 1e-9)
    # The LP over both hubs' sorties, far above the merged capacity bound.
    capacity = hub_capacity_bound(hubs)
    assert 0.9 * want <= cg and 0.0 < capacity < cg
    # Small enough for the exact optimum: the bound is the brute force's optimum itself.
    bound, kind = hubs_bound(hubs, _all(hubs), time.perf_counter() + DEADLINE_S)
    assert kind == EXACT_KIND and bound == pytest.approx(want, rel=1e-9)


def test_with_sortie_limits_no_column_generation_but_the_exact_optimum() -> None:
    hubs, mats = untimed_case._hubs(3, 6, 3.0e6, (2, 1))
    want = untimed_case._brute(hubs, mats)
    assert hub_colgen_bound(hubs, time.perf_counter() + DEADLINE_S) is None
    assert 0.0 < hub_capacity_bound(hubs) <= want * (1 + 1e-9)
    bound, kind = hubs_bound(hubs, _all(hubs), time.perf_counter() + DEADLINE_S)
    assert kind == EXACT_KIND and bound == pytest.approx(want, rel=1e-9)
    # Without the time for the exact plan, the capacity bound stands in.
    assert hubs_bound(hubs, _all(hubs), time.perf_counter())[1] == CAPACITY_KIND


def test_above_the_exact_size_the_column_generation_bounds_the_heuristic_plan() -> None:
    hubs, _ = untimed_case._hubs(5, 30, 3.0e6)
    plan = solve_hubs_heuristic(hubs, 2.0, seed=0)
    assert not plan.unserved and evaluate_hubs(hubs, plan.sorties).violations == ()
    bound, kind = hubs_bound(hubs, _all(hubs), time.perf_counter() + DEADLINE_S,
                             [(s.vehicle_type, s.stops) for s in plan.sorties])
    assert kind == CG_KIND
    assert 0.9 * plan.objective <= bound <= plan.objective * (1 + 1e-9)


def test_one_hub_gives_the_one_depot_capacity_bound() -> None:
    hubs, _ = untimed_case._hubs(4, 6, 1e9)
    one = Hubs(hubs.problems, (0, 0))  # both types from the west hub: one depot
    assert hub_capacity_bound(one) == pytest.approx(capacity_bound(one.problems[0]),
                                                    rel=1e-9)  # fmt: skip


def test_the_bound_over_served_deliveries_only_counts_those() -> None:
    hubs, _ = untimed_case._hubs(2, 6, 1.5e6)
    whole, _ = hubs_bound(hubs, _all(hubs), time.perf_counter() + DEADLINE_S)
    part, _ = hubs_bound(hubs, [1, 2, 3], time.perf_counter() + DEADLINE_S)
    assert 0.0 < part < whole
    assert hubs_bound(hubs, [], time.perf_counter())[0] == 0.0


@pytest.mark.parametrize(("seed", "n"), [(1, 4), (2, 5)])
def test_the_timed_bound_is_below_the_timed_brute_force(seed, n) -> None:
    hubs = timed_case._hubs(seed, n)
    most, least = timed_case._brute(hubs)
    assert most == n  # every delivery served: the bound over all of them applies
    bound, kind = hubs_bound(hubs, _all(hubs), time.perf_counter() + DEADLINE_S, timed=True)
    assert kind.startswith(PREFIX)
    assert 0.0 < bound <= least * (1 + 1e-9)


@settings(max_examples=12, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow])  # fmt: skip
@given(seed=st.integers(0, 10_000), n=st.integers(2, 5),
       battery_j=st.sampled_from([1.2e6, 2.0e6, 1e9]))  # fmt: skip
def test_no_bound_ever_exceeds_the_exact_plan(seed, n, battery_j) -> None:
    hubs, _ = untimed_case._hubs(seed, n, battery_j)
    plan = solve_hubs_exact(hubs, 10.0)
    assert plan.proven
    served = sorted({i for s in plan.sorties for i in s.stops})
    if not served:
        return
    # Every delivery no hub flies is left out by any plan: the bounds are over the rest.
    sub = restricted(hubs, served)
    cg = hub_colgen_bound(sub, time.perf_counter() + DEADLINE_S)
    for bound in (hub_capacity_bound(sub), cg):
        assert bound is not None and np.isfinite(bound)
        assert 0.0 <= bound <= plan.objective * (1 + 1e-9)

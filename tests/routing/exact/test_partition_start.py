"""The set partitioning from a start plan (routing.exact.partition): never worse than it.

The pool search hands HiGHS its best plan, the lead's post-processed PyVRP plan at first,
as the MIP start; however early a node limit or a time limit stops the solve, the plan it
returns must cost at most the start's (work limits only, so the test holds under any load).
"""

from __future__ import annotations

import pytest

from routing import evaluate
from routing.exact.partition import partition_pool
from routing.search.construct import greedy_sorties
from routing.search.lead import peer_e_model, polish, routes_of, solve_model
from routing.search.pool import SortiePool
from tests.routing.factories import instance, mixed_fleet_instance

# A cap only, far enough that the clock never stops the solve: its node limit does.
FAR_S = 600.0


@pytest.mark.parametrize(
    "data", [instance(30, 4, battery_j=1.2e6), mixed_fleet_instance(28, 6)],
    ids=["single", "mixed"],
)
@pytest.mark.parametrize("max_nodes", [1, 50])
def test_partition_from_the_leads_plan_never_returns_a_worse_one(data, max_nodes) -> None:
    pool = SortiePool(data)
    n = data.num_deliveries
    pool.add_many([(i,) for i in range(1, n + 1)])
    pool.add_many([g.stops for g in greedy_sorties(data)])
    res = solve_model(peer_e_model(data), 0, 200, None)
    lead, _ = polish(pool, routes_of(res.best))
    lead_obj = evaluate(data, lead).objective
    plan = [(s.vehicle_type, tuple(s.stops)) for s in lead]
    others = [(t, pool.order(t, s), c) for t, s, c in pool.log
              if (t, tuple(s)) not in set(plan)]
    columns = [(t, s, pool.cost(t, s)) for t, s in plan] + others
    # The lead's sorties come first among the columns: they are the start.
    part, out = partition_pool(data, columns, FAR_S, start=list(range(len(plan))),
                               rel_gap=1e-5, max_nodes=max_nodes)
    assert out is not None and not out.unserved
    assert out.objective <= lead_obj * (1 + 1e-9)
    chosen = [(part.types[c], tuple(part.stops[c])) for c in out.chosen]
    assert sorted(i for _, s in chosen for i in s) == list(range(1, n + 1))

"""Lower bounds on plans over several depots (issue 20): the assignment is free.

A sum of each hub's own bound over *a plan's* assignment of deliveries to hubs is no bound:
another assignment may be cheaper. Two bounds hold for every assignment:

- **Column generation over every hub's sorties** (paper mode and the distance objective):
  the LP of set partitioning whose columns are sorties from *any* hub, each type's priced
  on its own hub's legs (``routing.bounds.colgen``'s relaxed sorties and its Lagrangian
  bound; ``ColumnGeneration`` runs on one table per type, so each type's table is taken
  from its hub's problem). Every plan over the hubs is a set of such sorties, so the LP
  is at most its objective. The rounded capacity cuts stay valid: every depot lies outside
  each cut's set, so every sortie serving part of it crosses its border twice.
- **The exact optimum** of small problems (up to ``EXACT_MAX`` deliveries, any mode):
  ``solve_hubs_exact``'s proven plan over every hub's feasible sorties, when it is proven
  within the bound's time (for timed plans: the untimed relaxation's optimum).
- **The capacity (radial) bound with the hubs merged** (any mode, instant): the one-depot
  bound of ``routing.bounds.capacity`` on one node standing for every hub, its legs to and
  from each delivery the least over the hubs. A sortie from any hub is a closed walk
  through that node, so every term of the one-depot bound (spanning tree, farthest
  delivery, radial length, each parcel's ride, each stop, each take-off) still holds, with
  each price the least over the hubs' cost models.

With windows or shifts, the bound is that of the untimed relaxation of the deliveries the
plan serves (``routing.time.bound``'s argument: time only adds constraints and waits).
"""

from __future__ import annotations

import math
import time
from collections.abc import Iterable

import numpy as np
from scipy.sparse.csgraph import dijkstra, minimum_spanning_tree

from routing.bounds.colgen import CGOptions, ColumnGeneration, grid_for, pricing_tables
from routing.exact.columns import TooLarge
from routing.multi_depot import Hubs, solve_hubs_exact
from routing.time.bound import PREFIX as UNTIMED_PREFIX
from routing.time.bound import untimed

CG_KIND = ("column generation LP over every hub's sorties (one set partitioning, each "
           "sortie priced from its own hub; relaxed sorties and rounded capacity cuts as "
           "the one-depot bound)")
CAPACITY_KIND = ("capacity (radial bound with the hubs merged: each delivery at its nearest "
                 "hub; weak, the true gap is usually much smaller)")
EXACT_KIND = "exact optimum over every hub's feasible sorties (set partitioning, proven)"
# Deliveries up to which the exact optimum is sought for the bound (the DP's size), and its
# share of the time left.
EXACT_MAX = 12
EXACT_SHARE = 0.5
# Deliveries up to which the column generation runs (as the one-depot bound's CG_MAX).
HUB_CG_MAX = 400
# Below this many seconds left, the capacity bound only.
MIN_CG_S = 0.05


def restricted(hubs: Hubs, served: Iterable[int], drop_time: bool = False) -> Hubs:
    """``hubs`` restricted to the deliveries ``served`` (renumbered 1..k in their order);
    ``drop_time``: their untimed relaxation (windows and shifts dropped)."""
    keep = [0, *sorted(int(i) for i in served)]
    problems = tuple((untimed(p) if drop_time else p).subset(keep) for p in hubs.problems)
    return Hubs(problems, hubs.home)


def hub_capacity_bound(hubs: Hubs) -> float:
    """The capacity bound with the hubs merged into one node (module doc): at most the
    objective of any plan over ``hubs`` that serves every delivery."""
    n = hubs.num_deliveries
    active = sorted(set(hubs.home))
    if n == 0 or not active:
        return 0.0
    probs = [hubs.problems[h] for h in active]
    merged = np.min([p.distance_m for p in probs], axis=0)
    # Node 0 stands for every hub: its legs the least over the hubs (the rest are the
    # deliveries' own legs, the least over the hubs' tables).
    graph = np.where(merged > 0, merged, 1e-12)
    out = dijkstra(graph, indices=0)
    back = dijkstra(graph.T, indices=0)
    sym = np.minimum(merged, merged.T)
    sym = np.where(sym > 0, sym, 1e-12)
    np.fill_diagonal(sym, 0.0)
    q = np.asarray(probs[0].payloads_kg, dtype=float)
    types = probs[0].vehicle_types
    q_max = max(vt.max_payload_kg for vt in types)
    length = max(float(minimum_spanning_tree(sym).sum()), float(np.max(out[1:] + back[1:])),
                 float(np.dot(q[1:], (out + back)[1:]) / q_max) if q_max > 0 else 0.0)
    # Each type's prices are its own hub's; the least over types and hubs bounds them all.
    own = [(hubs.problems[h], t) for t, h in enumerate(hubs.home)]
    data0 = probs[0]
    if data0.length_objective:
        return length
    cm = min(p.cost.least_energy_per_m(t) for p, t in own)
    cm = cm if math.isfinite(cm) else 0.0
    if all(p.linear_objective for p in probs):
        c = min(p.cost.least_energy_per_m_per_kg(t) for p, t in own)
        return max(0.0, cm * length + c * float(np.dot(q[1:], out[1:])))
    deliveries = np.arange(1, n + 1)
    stops = np.min([p.cost.stop_energy_j(t, deliveries, q[1:]) for p, t in own], axis=0)
    sorties = max(1, math.ceil(float(q.sum()) / q_max - 1e-9)) if q_max > 0 else 1
    ends = min(float(p.cost.takeoff_energy_j(t, 0.0)) + p.cost.landing_energy_j(t)
               for p, t in own)  # fmt: skip
    return max(0.0, max(0.0, cm) * length + float(np.sum(stops)) + sorties * ends)


def hub_colgen_bound(hubs: Hubs, deadline: float, routes=()) -> float | None:
    """The column-generation bound over every hub's sorties (module doc), or None where
    it does not apply (off paper mode, sortie limits, a payload below the load grid) or
    no time is left.

    Parameters
    ----------
    hubs
        The problem; every delivery must be flyable alone by some type from its hub.
    deadline
        ``time.perf_counter()`` value by which the last pricing round ends.
    routes
        ``(global type, stops)`` of a plan's sorties: the master's first columns beside
        each delivery flown alone by every type that can.
    """
    n = hubs.num_deliveries
    if n == 0:
        return 0.0
    if n > HUB_CG_MAX or deadline - time.perf_counter() < MIN_CG_S:
        return None
    if not all(p.linear_objective and not p.sortie_limited for p in hubs.problems):
        return None
    grid = grid_for(n, max(MIN_CG_S, deadline - time.perf_counter()))
    if grid is None:
        return None
    tables, cache = [], {}
    for t, h in enumerate(hubs.home):
        p = hubs.problems[h]
        if h not in cache:
            cache[h] = pricing_tables(p, grid, p.cost.is_linear)
        if cache[h] is None:
            return None
        tables.append(cache[h][t])
    cols = _first_columns(hubs, routes)
    if {i for _, order, _ in cols for i in order} != set(range(1, n + 1)):
        return None  # some delivery no hub flies: the master would have no solution
    run = ColumnGeneration(hubs.problems[0], cols, tables, grid, CGOptions()).run(deadline)
    return float(run.bound) if math.isfinite(run.bound) else None


def _first_columns(hubs: Hubs, routes) -> list[tuple[int, tuple[int, ...], float]]:
    """The master's first columns: ``routes`` and every delivery alone by every type that
    flies it, each priced from its type's hub, as (global type, order, cost)."""
    out: dict[tuple[int, tuple[int, ...]], float] = {}
    for t, stops in routes:
        p = hubs.problems[hubs.home[t]]
        if p.can_fly(t, list(stops)):
            out[(int(t), tuple(int(i) for i in stops))] = float(p.sortie_cost(t, list(stops)))
    for t, h in enumerate(hubs.home):
        p = hubs.problems[h]
        for i in range(1, hubs.num_deliveries + 1):
            if p.can_fly(t, [i]):
                out.setdefault((t, (i,)), float(p.sortie_cost(t, [i])))
    return [(t, order, c) for (t, order), c in out.items()]


def hubs_bound(hubs: Hubs, served: Iterable[int], deadline: float, routes=(),
               timed: bool = False) -> tuple[float, str]:
    """(lower bound, bound kind) on any plan over ``hubs`` serving exactly ``served``.

    Parameters
    ----------
    hubs
        The problem over several hubs.
    served
        The deliveries (1-based) the plan flies.
    deadline
        ``time.perf_counter()`` value by which the bound must be known; with too little
        time left only the capacity bound is computed.
    routes
        ``(global type, stops)`` of the plan's sorties (1-based): the column generation's
        first columns.
    timed
        Whether windows or shifts bind: then the bound is the untimed relaxation's.
    """
    keep = sorted(int(i) for i in served)
    prefix = UNTIMED_PREFIX if timed else ""
    if not keep:
        return 0.0, prefix + "nothing served"
    sub = restricted(hubs, keep, drop_time=timed)
    local = {g: k + 1 for k, g in enumerate(keep)}
    mine = [(t, tuple(local[i] for i in stops)) for t, stops in routes
            if all(i in local for i in stops)]  # fmt: skip
    bound, kind = hub_capacity_bound(sub), CAPACITY_KIND
    best = _exact_optimum(sub, deadline)
    if best is not None and best >= bound:
        return best, prefix + EXACT_KIND
    cg = hub_colgen_bound(sub, deadline, mine)
    if cg is not None and cg > bound:
        bound, kind = cg, CG_KIND
    return bound, prefix + kind


def _exact_optimum(hubs: Hubs, deadline: float) -> float | None:
    """The least objective of any plan serving every delivery of a small ``hubs``, when
    proven by ``EXACT_SHARE`` of the time left (else None)."""
    left = deadline - time.perf_counter()
    if hubs.num_deliveries > EXACT_MAX or left < 2 * MIN_CG_S:
        return None
    try:
        plan = solve_hubs_exact(hubs, EXACT_SHARE * left)
    except (TooLarge, TimeoutError):
        return None
    # Left out (no hub flies it, or the sortie limits): that optimum serves fewer.
    return plan.objective if plan.proven and not plan.unserved else None


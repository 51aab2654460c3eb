"""Columns around a plan: every feasible sortie within the union of nearby sorties.

For each sortie of the current plan, it and its nearest sorties (by the distance between
their closest deliveries) form a small union U of whole sorties. Every payload-feasible
subset of U (up to ``UNION_SUBSET_MAX`` stops), re-ordered exactly, goes to the pool, and
the cheapest exact cover of U by them (a DP over the reachable subsets) replaces the
union's sorties when it is cheaper: a large-neighbourhood step with an exact sub-solver.
The set partitioning later recombines the pooled subsets across the whole plan at once.
Deterministic for the same input. ``enumerate_all`` lists every feasible sortie of a
short-sortie instance for the exact method.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable

import numpy as np

from routing.search.pool import PERM_MAX, SortiePool

# Subsets of a union re-planned exactly have at most this many stops (all orders of 5 stops
# are 120; of 7, 5,040): longer sorties come from PyVRP and are ordered one by one.
UNION_SUBSET_MAX = 5


def fleet_carries(data) -> Callable[[float], bool]:
    """Whether some type carries a payload: the largest carrier's ``VehicleType.carries``
    (the one payload tolerance of every solver)."""
    return max(data.vehicle_types, key=lambda vt: vt.max_payload_kg).carries


def feasible_subsets(
    q: np.ndarray, union: list[int], carries: Callable[[float], bool], max_size: int
) -> list:
    """Every subset of ``union`` whose payload ``carries`` accepts (e.g.
    ``VehicleType.carries``, :func:`fleet_carries`), of at most ``max_size`` stops."""
    out: list[tuple[int, ...]] = []
    items = sorted(union, key=lambda i: (-q[i], i))

    def grow(start: int, cur: list[int], load: float) -> None:
        for k in range(start, len(items)):
            i = items[k]
            w = load + float(q[i])
            if not carries(w):
                continue
            cur.append(i)
            out.append(tuple(cur))
            if len(cur) < max_size:
                grow(k + 1, cur, w)
            cur.pop()

    grow(0, [], 0.0)
    return out


def radial_bound_rates(data) -> tuple[float, float]:
    """(per metre, per metre and kg) shares of the battery in the radial bound, least over types.

    A sortie of type t reaching ``far`` metres from the depot and moving ``Σ q_j·d0j`` kg·m
    spends at least ``e_t·2·far + c_t·Σ q_j·d0j`` on its legs (``data.cost``'s
    ``least_energy_per_m`` and ``least_energy_per_m_per_kg``) out of the battery less its
    take-off and landing: both over that spare energy, C·M/E and C/E in paper mode.
    """
    cost = data.cost
    cm, c = math.inf, math.inf
    for t, vt in enumerate(data.vehicle_types):
        spare = vt.usable_energy_j - cost.fixed_sortie_energy_j(t)
        if spare <= 0:
            continue  # this type flies nothing: it does not widen the filter
        cm = min(cm, cost.least_energy_per_m(t) / spare)
        c = min(c, cost.least_energy_per_m_per_kg(t) / spare)
    if not math.isfinite(cm):
        return math.inf, math.inf
    return cm, c


def enumerate_all(data, max_sets: int, deadline: float) -> list[tuple[int, ...]] | None:
    """Every payload-feasible delivery set that might fit a battery, or None if too many.

    A set is pruned with all its supersets when even its radial energy bound
    ``e·2·max_j d0j + c·Σ_j q_j·d0j`` exceeds every type's battery less its take-off and
    landing, with ``e`` and ``c`` the cost model's least energy per metre and per metre and
    kg (``C·M`` and ``C`` in paper mode; ``c`` is 0 off it): the bound only grows as
    deliveries join (metric distances). None when there are more than
    ``max_sets`` sets, when some set may need more than ``PERM_MAX`` stops (the pool orders
    those heuristically, so it would not be a proof) or when ``deadline`` passes.
    """
    import time

    n = data.num_deliveries
    q = np.asarray(data.payloads_kg, dtype=float)
    d0 = np.minimum(data.distance_m[0], data.distance_m[:, 0])
    carries = fleet_carries(data)
    if n > PERM_MAX and carries(float(np.sort(q[1:])[: PERM_MAX + 1].sum())):
        return None
    cm, c = radial_bound_rates(data)
    out: list[tuple[int, ...]] = []
    items = list(range(1, n + 1))
    stack: list[tuple[int, tuple[int, ...], float, float, float]] = [(0, (), 0.0, 0.0, 0.0)]
    pops = 0
    while stack:
        pops += 1
        if pops % 2048 == 0 and time.perf_counter() > deadline:
            return None
        start, cur, load, far, moved = stack.pop()
        for k in range(start, n):
            i = items[k]
            w = load + q[i]
            if not carries(w):
                continue
            f = max(far, d0[i])
            mv = moved + q[i] * d0[i]
            if cm * 2 * f + c * mv > 1 + 1e-9:
                continue
            s = (*cur, i)
            out.append(s)
            if len(out) > max_sets:
                return None
            stack.append((k + 1, s, w, f, mv))
    return out


def _best_partition(union: list[int], subsets: list[tuple[int, ...]], price) -> tuple:
    """Cheapest exact cover of ``union`` by ``subsets`` (memoised DP on reachable states)."""
    pos = {v: k for k, v in enumerate(union)}
    by_low: dict[int, list[tuple[int, float, tuple[int, ...]]]] = {}
    for s in subsets:
        c = price(s)
        if c is None:
            continue
        mask = 0
        for v in s:
            mask |= 1 << pos[v]
        by_low.setdefault((mask & -mask).bit_length() - 1, []).append((mask, c, s))
    memo: dict[int, tuple[float, int]] = {0: (0.0, -1)}
    choice: dict[int, tuple[int, ...]] = {}

    def f(state: int) -> float:
        hit = memo.get(state)
        if hit is not None:
            return hit[0]
        low = (state & -state).bit_length() - 1
        best, arg, arg_s = math.inf, -1, ()
        for mask, c, s in by_low.get(low, ()):
            if mask & state == mask and c < best:
                v = c + f(state ^ mask)
                if v < best:
                    best, arg, arg_s = v, mask, s
        memo[state] = (best, arg)
        choice[state] = arg_s
        return best

    full = (1 << len(union)) - 1
    total = f(full)
    parts, state = [], full
    while state and math.isfinite(total):
        s = choice[state]
        parts.append(s)
        state ^= memo[state][1]
    return total, parts


def _nearest_routes(d: np.ndarray, routes, a: int, k: int) -> list[tuple[float, int]]:
    """The ``k`` routes nearest to route ``a`` by their closest pair of deliveries."""
    reach = d[list(routes[a][1])].min(axis=0)
    flat = np.fromiter((i for _, r in routes for i in r), dtype=np.int64)
    starts = np.cumsum([0] + [len(r) for _, r in routes[:-1]])
    dist = np.minimum.reduceat(reach[flat], starts)
    dist[a] = np.inf
    order = np.lexsort((np.arange(dist.size), dist))[:k]
    return [(float(dist[b]), int(b)) for b in order if np.isfinite(dist[b])]


def improve_by_unions(
    pool: SortiePool,
    plan: list[tuple[int, tuple[int, ...]]],
    neighbours: int = 3,
    max_union: int = 12,
    rotate: int = 0,
    deadline: float = math.inf,
) -> list[tuple[int, tuple[int, ...]]]:
    """Re-plan the union of each sortie and its nearest sorties exactly; keep improvements.

    Unions are whole sorties (at most ``max_union`` deliveries), so a better partition of a
    union replaces its sorties. Every feasible subset of each union joins the pool on the
    way. Deterministic for the same input unless ``deadline`` (``time.perf_counter()``)
    cuts it short.
    """
    import time

    data = pool.data
    d = data.distance_m
    q = pool.q
    carries = fleet_carries(data)
    types = range(len(data.vehicle_types))
    routes = [(t, tuple(r)) for t, r in plan if r]

    def price(s):
        costs = [c for c in (pool.cost(t, s) for t in types) if c is not None]
        return min(costs) if costs else None

    def best_type(s):
        return min((c, t) for t in types if (c := pool.cost(t, s)) is not None)[1]

    a = 0
    while a < len(routes) and time.perf_counter() < deadline:
        ra = list(routes[a][1])
        near = _nearest_routes(d, routes, a, neighbours + rotate + 4)
        group, size = [a], len(ra)
        for _, b in near[rotate:]:
            if len(group) > neighbours:
                break
            if size + len(routes[b][1]) <= max_union:
                group.append(b)
                size += len(routes[b][1])
        a += 1
        if len(group) < 2:
            continue
        union = sorted(i for g in group for i in routes[g][1])
        subsets = feasible_subsets(q, union, carries, UNION_SUBSET_MAX)
        pool.add_many(subsets)
        # The group's own sorties keep the cover at least as good as the plan.
        subsets += [tuple(routes[g][1]) for g in group if len(routes[g][1]) > UNION_SUBSET_MAX]
        before = sum(pool.cost(routes[g][0], routes[g][1]) or math.inf for g in group)
        total, parts = _best_partition(union, subsets, price)
        if total < before * (1 - 1e-9):
            keep = [r for k, r in enumerate(routes) if k not in set(group)]
            new = [(best_type(s), pool.order(best_type(s), s)) for s in parts]
            routes = keep + new
            a = max(0, a - 1)
    return routes


def nearest_subsets(data, k: int = 7, max_size: int = 4) -> list[tuple[int, ...]]:
    """For each delivery, every payload-feasible set of it and its ``k`` nearest others.

    Sets hold the delivery itself and up to ``max_size - 1`` of its neighbours: the short
    sorties an optimal plan is mostly made of, independent of any plan.
    """
    d = data.distance_m
    q = np.asarray(data.payloads_kg, dtype=float)
    n = data.num_deliveries
    carries = fleet_carries(data)
    out: set[tuple[int, ...]] = set()
    for i in range(1, n + 1):
        row = d[i, 1:] + d[1:, i]
        near = [int(j) + 1 for j in np.argsort(row, kind="stable") if int(j) + 1 != i][:k]
        for r in range(0, max_size):
            for combo in itertools.combinations(near, r):
                s = (i, *combo)
                if carries(float(q[list(s)].sum())):
                    out.add(tuple(sorted(s)))
    return sorted(out)

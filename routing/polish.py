"""Deterministic float polish of a plan: exact sortie orders and relocations between sorties.

The routing solver works on integer-scaled (and, off paper mode, linearised) costs and its
local search can stall on a sortie's order (a reversed tour is a different Eq. 35 energy).
This pass works on the cost model's float energies: each sortie of up to
``EXACT_ORDER_MAX`` stops gets its optimal order by the exact method's Held-Karp, longer
ones 2-opt; then single deliveries are moved between sorties (or
out to a sortie of their own) while that lowers the total and keeps every limit.
"""

from __future__ import annotations

import itertools
import time

import numpy as np

from routing.exact.columns import best_order as exact_order
from routing.model.problem_data import ProblemData
from routing.model.result import Sortie

EXACT_ORDER_MAX = 10
_REL = 1e-12


def _cost(data: ProblemData, t: int, stops: list[int]) -> float:
    return data.sortie_cost(t, stops)


def _ok(data: ProblemData, t: int, stops: list[int]) -> bool:
    return data.can_fly(t, stops)


def best_order(data: ProblemData, t: int, stops: list[int]) -> list[int]:
    """Cheapest battery-feasible order of ``stops`` for type ``t`` (exact up to
    EXACT_ORDER_MAX stops, by the exact method's Held-Karp)."""
    k = len(stops)
    if k <= 2:
        cands = [list(stops), list(reversed(stops))]
        feas = [c for c in cands if _ok(data, t, c)] or [list(stops)]
        return min(feas, key=lambda c: (_cost(data, t, c), c))
    if k <= EXACT_ORDER_MAX:
        order = exact_order(data, t, list(stops))
        if _ok(data, t, order):
            return order
        return list(stops) if _ok(data, t, list(stops)) else order
    return _two_opt(data, t, list(stops))


def _two_opt(data: ProblemData, t: int, stops: list[int]) -> list[int]:
    best = _cost(data, t, stops)
    improved = True
    while improved:
        improved = False
        for i, j in itertools.combinations(range(len(stops)), 2):
            cand = stops[:i] + stops[i : j + 1][::-1] + stops[j + 1 :]
            c = _cost(data, t, cand)
            if c < best * (1 - _REL) and _ok(data, t, cand):
                stops, best, improved = cand, c, True
    return stops


def polish(data: ProblemData, sorties: list[Sortie], deadline: float) -> list[Sortie]:
    """Improve ``sorties`` in float arithmetic until no move helps or ``deadline`` passes."""
    routes = [[s.vehicle_type, best_order(data, s.vehicle_type, list(s.stops))] for s in sorties]
    limits = [vt.sortie_limit for vt in data.vehicle_types]
    n = data.num_deliveries
    if n > 400:
        return [Sortie(t, tuple(r)) for t, r in routes]
    costs = [_cost(data, t, r) for t, r in routes]
    improved = True
    while improved and time.perf_counter() < deadline:
        improved = False
        for a in range(len(routes)):
            ta, ra = routes[a]
            for pos in range(len(ra)):
                if time.perf_counter() > deadline:
                    break
                if pos >= len(ra):
                    break
                node = ra[pos]
                rest = ra[:pos] + ra[pos + 1 :]
                rest_cost = _cost(data, ta, rest)
                gain0 = costs[a] - rest_cost
                best = None
                # Insert into another sortie at its best position.
                for b in range(len(routes)):
                    if b == a:
                        continue
                    tb, rb = routes[b]
                    for p in range(len(rb) + 1):
                        cand = [*rb[:p], node, *rb[p:]]
                        delta = _cost(data, tb, cand) - costs[b]
                        if delta < gain0 * (1 - 1e-9) and (best is None or delta < best[0]):
                            if _ok(data, tb, cand):
                                best = (delta, b, cand)
                # Or fly it alone (if the sortie limit allows one more).
                used_a = sum(1 for t, r in routes if t == ta and r)
                if not _ok(data, ta, rest):
                    continue  # a non-metric matrix can make the shorter sortie worse
                if rest and (limits[ta] is None or used_a < limits[ta]):
                    solo = _cost(data, ta, [node])
                    if solo < gain0 * (1 - 1e-9) and (best is None or solo < best[0]):
                        best = (solo, -1, [node])
                if best is None:
                    continue
                _, b, cand = best
                routes[a][1] = rest
                costs[a] = rest_cost
                if b >= 0:
                    routes[b][1] = best_order(data, routes[b][0], cand)
                    costs[b] = _cost(data, routes[b][0], routes[b][1])
                else:
                    routes.append([ta, cand])
                    costs.append(_cost(data, ta, cand))
                if rest:
                    routes[a][1] = best_order(data, ta, rest)
                    costs[a] = _cost(data, ta, routes[a][1])
                ra = routes[a][1]
                improved = True
        keep = [i for i, (_, r) in enumerate(routes) if r]
        routes = [routes[i] for i in keep]
        costs = [costs[i] for i in keep]
    return [Sortie(t, tuple(r)) for t, r in routes if r]


# Unions of sorties up to this many deliveries are re-planned exactly (subset DP, ~50 ms).
RECOMBINE_MAX = 10
RECOMBINE_NEIGHBOURS = 6


def recombine(data: ProblemData, sorties: list[Sortie], deadline: float) -> list[Sortie]:
    """Re-plan the union of each pair of nearby sorties exactly; keep what improves.

    A large-neighbourhood step with an exact sub-solver: deterministic for the same input
    as long as ``deadline`` does not cut it short. Skipped with sortie limits (the subset
    DP ignores them).
    """
    from routing.exact.columns import enumerate_columns, partition_dp

    if data.sortie_limited:
        return sorties
    routes = [list(s.stops) for s in sorties]
    types = [s.vehicle_type for s in sorties]
    d0 = data.distance_m[0]
    tried: set[tuple[tuple[int, ...], ...]] = set()
    improved = True
    while improved and time.perf_counter() < deadline:
        improved = False
        # Sorties described by their deliveries' mean distance row, for nearest pairs.
        order = sorted(
            range(len(routes)),
            key=lambda i: (float(d0[routes[i]].mean()) if routes[i] else np.inf, routes[i]),
        )
        for a in order:
            if time.perf_counter() > deadline or not routes[a]:
                continue
            near = sorted(
                (b for b in range(len(routes)) if b != a and routes[b]),
                key=lambda b: (float(data.distance_m[np.ix_(routes[a], routes[b])].min()), b),
            )[:RECOMBINE_NEIGHBOURS]
            groups = [(a, b) for b in near]
            groups += [(a, b, c) for b, c in itertools.combinations(near[:4], 2)]
            for group in groups:
                if any(not routes[g] for g in group):
                    continue
                union = sorted(x for g in group for x in routes[g])
                key = tuple(sorted(tuple(sorted(routes[g])) for g in group))
                if len(union) > RECOMBINE_MAX or key in tried:
                    continue
                tried.add(key)
                if time.perf_counter() > deadline:
                    break
                idx = [0, *union]
                sub = data.subset(idx)
                before = sum(data.sortie_cost(types[g], routes[g]) for g in group)
                try:
                    cols = enumerate_columns(sub, deadline)
                    res = partition_dp(sub, cols, deadline)
                except TimeoutError:
                    return [Sortie(t, tuple(r)) for t, r in zip(types, routes, strict=True) if r]
                if res is None or res.objective >= before * (1 - 1e-9):
                    continue
                new = [(s.vehicle_type, [idx[i] for i in s.stops]) for s in res.sorties]
                for k, g in enumerate(group):
                    if k < len(new):
                        types[g], routes[g] = new[k][0], new[k][1]
                    else:
                        routes[g] = []
                for t, r in new[len(group) :]:
                    routes.append(r)
                    types.append(t)
                improved = True
    return [Sortie(t, tuple(r)) for t, r in zip(types, routes, strict=True) if r]

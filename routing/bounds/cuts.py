"""Rounded capacity cuts (RCC) for the column-generation master (``routing.bounds.colgen``).

For a set S of deliveries (the depot outside), every plan flies at least
k(S) = ⌈q(S)/Q⌉ sorties that visit S, and each of them enters and leaves S, so

    Σ_r (arcs of r crossing δ(S))·λ_r ≥ 2·k(S)

holds for every feasible plan whatever its visiting orders (Laporte & Nobert 1983;
Augerat et al. 1998). In the master a cut is one more row; its dual μ_S ≥ 0 lowers the
cost of every leg crossing δ(S) by μ_S in pricing (``arc_adjustment``), so the pricing's
dynamic programme is unchanged. Separation is greedy from the LP's edge flows: grow a set
from each seed by the delivery most connected to it, and keep the sets whose flow across
their boundary falls short of 2·k(S).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numba import njit

# Largest set the greedy growth tries (sets beyond it are rarely violated at short sorties).
MAX_SET = 40
# Every connected set of the LP's support up to this size is checked (``_connected_sets``).
EXHAUSTIVE_SET = 6
# At most this many violated sets a round come from the exhaustive check, and it stops
# after this many sets (a dense support would have billions; an LP's has a few thousand).
EXHAUSTIVE_KEEP = 2000
EXHAUSTIVE_WORK = 2_000_000
VIOLATION_TOL = 1e-4


def rhs(q_kg: np.ndarray, members: Sequence[int], cap_kg: float) -> float:
    """2·⌈q(S)/Q⌉ for the deliveries ``members`` (payloads ``q_kg`` indexed by node)."""
    load = float(np.sum(q_kg[list(members)]))
    # A set whose payload is a whole number of loads (up to rounding) needs exactly that many.
    return 2.0 * math.ceil(load / cap_kg - 1e-9)


def crossings(member: np.ndarray, path: Sequence[int]) -> np.ndarray:
    """Arcs of depot → path → depot crossing each set's boundary: one count per row of
    ``member`` (cuts × nodes, boolean, depot column False)."""
    nodes = np.fromiter((0, *path, 0), dtype=np.int64)
    inside = member[:, nodes]
    return np.count_nonzero(inside[:, 1:] != inside[:, :-1], axis=1)


def arc_adjustment(member: np.ndarray, mu: np.ndarray) -> np.ndarray:
    """Σ_S μ_S·[leg i→j crosses δ(S)] as a nodes × nodes matrix (subtract it from costs)."""
    active = mu > 0.0
    m = member[active].astype(float)
    mu = mu[active]
    side = mu @ m  # Σ_S μ_S·[i ∈ S]
    both = (m.T * mu) @ m  # Σ_S μ_S·[i ∈ S]·[j ∈ S]
    return side[:, None] + side[None, :] - 2.0 * both


def edge_flows(num_nodes: int, paths: Sequence[Sequence[int]], x: np.ndarray) -> np.ndarray:
    """Symmetric flow on each edge {u, v} of the LP solution (columns ``paths``, values x)."""
    flow = np.zeros((num_nodes, num_nodes))
    for path, val in zip(paths, x, strict=True):
        if val <= 1e-9:
            continue
        nodes = np.fromiter((0, *path, 0), dtype=np.int64)
        np.add.at(flow, (nodes[:-1], nodes[1:]), val)
    return flow + flow.T


def separate(
    flow: np.ndarray, q_kg: np.ndarray, cap_kg: float, max_cuts: int = 40
) -> list[tuple[tuple[int, ...], float]]:
    """Violated rounded capacity cuts: up to ``max_cuts`` (set, violation), most violated first.

    ``flow`` is ``edge_flows``'s matrix (node 0 the depot); each delivery's edges carry 2 in
    a set-partitioning LP solution, so x(δ(S)) = 2·|S| − 2·x(E(S)).
    """
    n1 = flow.shape[0]
    cust = np.ascontiguousarray(flow[1:, 1:])
    deg = flow[1:].sum(axis=1)
    q = np.ascontiguousarray(q_kg[1:], dtype=float)
    found: dict[tuple[int, ...], float] = {}
    sets, short = _greedy_sets(cust, deg, q, float(cap_kg), min(MAX_SET, n1 - 1),
                               VIOLATION_TOL)
    for row, gap in zip(sets, short, strict=True):
        key = tuple(sorted(int(i) + 1 for i in row if i >= 0))
        found[key] = max(found.get(key, 0.0), float(gap))
    # Small sets exhaustively: the greedy growth passes by many of them.
    nbr = [np.flatnonzero(cust[v] > 1e-6) for v in range(n1 - 1)]
    ptr = np.zeros(n1, dtype=np.int64)
    ptr[1:] = np.cumsum([len(a) for a in nbr])
    idx = np.concatenate(nbr).astype(np.int64) if ptr[-1] else np.zeros(0, dtype=np.int64)
    sets, short = _connected_sets(ptr, idx, cust, deg, q, float(cap_kg), EXHAUSTIVE_SET,
                                  VIOLATION_TOL, EXHAUSTIVE_KEEP, EXHAUSTIVE_WORK)
    for row, gap in zip(sets, short, strict=True):
        key = tuple(sorted(int(i) + 1 for i in row if i >= 0))
        found[key] = max(found.get(key, 0.0), float(gap))
    ranked = sorted(found.items(), key=lambda kv: (-kv[1], kv[0]))
    return ranked[:max_cuts]


@njit(cache=True)
def _greedy_sets(cust, deg, q, cap_kg, max_set, tol):  # pragma: no cover
    """From each delivery, grow a set by the delivery most connected to it; every violated
    set on the way (rows padded with −1, deliveries 0-based) and by how much it falls short."""
    n = deg.shape[0]
    out = np.full((n * max_set, max_set), -1, dtype=np.int64)
    short = np.zeros(n * max_set)
    found = 0
    for seed in range(n):
        inside = np.zeros(n, dtype=np.bool_)
        members = np.full(max_set, -1, dtype=np.int64)
        inside[seed] = True
        members[0] = seed
        link = cust[seed].copy()
        boundary = deg[seed]
        load = q[seed]
        for size in range(2, max_set + 1):
            v = -1
            top = 1e-9
            for u in range(n):
                if not inside[u] and link[u] > top:
                    v, top = u, link[u]
            if v < 0:
                break
            inside[v] = True
            members[size - 1] = v
            boundary += deg[v] - 2.0 * top
            load += q[v]
            for u in range(n):
                link[u] += cust[v, u]
            need = 2.0 * np.ceil(load / cap_kg - 1e-9)
            if boundary < need - tol:
                out[found] = members
                short[found] = need - boundary
                found += 1
    return out[:found], short[:found]


@njit(cache=True)
def _connected_sets(ptr, idx, cust, deg, q, cap_kg, kmax, tol, keep, work):  # pragma: no cover
    """Every connected set of up to ``kmax`` deliveries in the support graph (ESU order,
    Wernicke 2006: each set once; at most ``work`` sets), returning the violated ones (rows
    padded with −1) and by how much each falls short (deliveries 0-based; ``ptr``/``idx``
    the adjacency)."""
    n = deg.shape[0]
    out = np.full((keep, kmax), -1, dtype=np.int64)
    short = np.zeros(keep)
    found = 0
    sub = np.zeros(kmax, dtype=np.int64)
    ext = np.zeros((kmax, n), dtype=np.int64)
    ext_len = np.zeros(kmax, dtype=np.int64)
    bnd = np.zeros(kmax)
    load = np.zeros(kmax)
    near = np.zeros(n, dtype=np.int64)  # members of the set equal or adjacent to each node
    seen = 0
    for v in range(n):
        if seen >= work:
            break
        d = 0
        sub[0] = v
        bnd[0] = deg[v]
        load[0] = q[v]
        near[v] += 1
        for a in range(ptr[v], ptr[v + 1]):
            near[idx[a]] += 1
        ext_len[0] = 0
        for a in range(ptr[v], ptr[v + 1]):
            if idx[a] > v:
                ext[0, ext_len[0]] = idx[a]
                ext_len[0] += 1
        fresh = True
        while d >= 0:
            if fresh:
                seen += 1
                need = 2.0 * np.ceil(load[d] / cap_kg - 1e-9)
                if bnd[d] < need - tol and found < keep:
                    out[found, : d + 1] = sub[: d + 1]
                    short[found] = need - bnd[d]
                    found += 1
                fresh = False
            if ext_len[d] == 0 or d + 1 == kmax or seen >= work:
                # Back up: the last member leaves the set.
                w = sub[d]
                near[w] -= 1
                for a in range(ptr[w], ptr[w + 1]):
                    near[idx[a]] -= 1
                d -= 1
                continue
            ext_len[d] -= 1
            w = ext[d, ext_len[d]]
            # The new extension: what is left, and w's neighbours beyond v that are neither
            # in the set nor next to it.
            nl = ext_len[d]
            ext[d + 1, :nl] = ext[d, :nl]
            for a in range(ptr[w], ptr[w + 1]):
                u = idx[a]
                if u > v and near[u] == 0:
                    ext[d + 1, nl] = u
                    nl += 1
            link = 0.0
            for k in range(d + 1):
                link += cust[w, sub[k]]
            sub[d + 1] = w
            bnd[d + 1] = bnd[d] + deg[w] - 2.0 * link
            load[d + 1] = load[d] + q[w]
            ext_len[d + 1] = nl
            near[w] += 1
            for a in range(ptr[w], ptr[w + 1]):
                near[idx[a]] += 1
            d += 1
            fresh = True
    return out[:found], short[:found]

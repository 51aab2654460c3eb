"""Rounded capacity cuts (RCC) for the column-generation master (``routing.colgen``).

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

# Largest set the greedy growth tries (sets beyond it are rarely violated at short sorties).
MAX_SET = 40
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
    m = member.astype(float)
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
    cust = flow[1:, 1:]
    found: dict[tuple[int, ...], float] = {}
    for seed in range(n1 - 1):
        inside = np.zeros(n1 - 1, dtype=bool)
        inside[seed] = True
        link = cust[seed].copy()  # flow between each delivery and S
        boundary = float(flow[seed + 1].sum())
        load = float(q_kg[seed + 1])
        for _ in range(min(MAX_SET, n1 - 2)):
            cand = np.where(inside, -1.0, link)
            v = int(np.argmax(cand))
            if cand[v] <= 1e-9:
                break
            inside[v] = True
            boundary += float(flow[v + 1].sum()) - 2.0 * cand[v]
            load += float(q_kg[v + 1])
            link += cust[v]
            need = 2.0 * math.ceil(load / cap_kg - 1e-9)
            if boundary < need - VIOLATION_TOL:
                key = tuple(int(i) + 1 for i in np.flatnonzero(inside))
                found[key] = max(found.get(key, 0.0), need - boundary)
    ranked = sorted(found.items(), key=lambda kv: (-kv[1], kv[0]))
    return ranked[:max_cuts]

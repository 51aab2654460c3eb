"""A pool of good sorties, each re-ordered and priced exactly, for set partitioning.

Sorties come from anywhere (PyVRP's distance plans, the OR-Tools Eq. 35 model, local
search, splits of other sorties); the pool keeps, for each (vehicle type, delivery set),
its cheapest battery-feasible visiting order and that order's exact cost.

Search-grade costs are load-linear: leg i→j carrying w kg costs ``fixed[i, j] +
per_kg[i, j]·w`` (exact for paper Eq. 35, where fixed = C·M·d and per_kg = C·d, and for
the distance objective, per_kg = 0). Up to ``PERM_MAX`` stops every permutation is
priced, for a whole batch of sets at once (about 20 µs a set, against about 2 ms for one
Held-Karp on its own sub-problem): by these costs in paper mode, by the cost model itself
(``data.cost.paths_energy_j``) off it. Up to ``HELD_KARP_MAX`` the exact method's Held-Karp
(``routing.exact.columns.best_order``, the one Held-Karp of routing) orders each set on the cost
model's prices; beyond, 2-opt/or-opt on the load-linear costs. The price stored for the
partition is the cost model's (``data.sortie_cost``, ``data.can_fly``).
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np

from routing.exact.columns import best_order
from routing.model.problem_data import ProblemData

PERM_MAX = 7
# Held-Karp up to here: 12 stops take about 7 ms, 16 about 0.1 s (2-opt/or-opt beyond, which
# was 1-10 % above the optimal order at 12-16 stops).
HELD_KARP_MAX = 12
_PERMS = {k: np.array(list(itertools.permutations(range(k))), dtype=np.int64) for k in
          range(1, PERM_MAX + 1)}
# A batch of sorties times permutations evaluated at once (memory ~ 8 bytes × this × k).
_BATCH_CELLS = 400_000


@dataclass(frozen=True)
class LinearCosts:
    """Load-linear leg costs and energies of one vehicle type (J or m, and J)."""

    cost_fixed: np.ndarray
    cost_per_kg: np.ndarray
    energy_fixed: np.ndarray
    energy_per_kg: np.ndarray
    usable_energy_j: float
    max_payload_kg: float


def linear_costs(data: ProblemData, t: int) -> LinearCosts:
    """Search-grade load-linear leg costs of vehicle type ``t`` (paper Eq. 35: exact)."""
    vt = data.vehicle_types[t]
    e_fixed, e_kg = data.cost.linearised(t)
    c_fixed, c_kg = data.objective_arc_costs(t)
    return LinearCosts(c_fixed, c_kg, e_fixed, e_kg, vt.usable_energy_j, vt.max_payload_kg)


def path_costs(
    fixed: np.ndarray, per_kg: np.ndarray, q: np.ndarray, nodes: np.ndarray
) -> np.ndarray:
    """Load-linear cost of depot → nodes[..., :] → depot for every row of ``nodes``."""
    shape = nodes.shape[:-1]
    zero = np.zeros((*shape, 1), dtype=np.int64)
    path = np.concatenate([zero, nodes, zero], axis=-1)
    qs = q[nodes]
    load = qs.sum(axis=-1, keepdims=True) - np.concatenate(
        [np.zeros((*shape, 1)), np.cumsum(qs, axis=-1)], axis=-1
    )
    a, b = path[..., :-1], path[..., 1:]
    return (fixed[a, b] + per_kg[a, b] * load).sum(axis=-1)


def _improve(lin: LinearCosts, q: np.ndarray, stops: list[int]) -> list[int]:
    """2-opt and or-opt on load-linear costs until no move lowers the cost."""
    best = list(stops)
    best_c = float(path_costs(lin.cost_fixed, lin.cost_per_kg, q, np.array([best]))[0])
    improved = True
    while improved:
        improved = False
        k = len(best)
        cands = []
        for i, j in itertools.combinations(range(k), 2):
            cands.append(best[:i] + best[i : j + 1][::-1] + best[j + 1 :])
        for i in range(k):
            rest = best[:i] + best[i + 1 :]
            for p in range(k):
                if p != i:
                    cands.append([*rest[:p], best[i], *rest[p:]])
        arr = np.array(cands, dtype=np.int64)
        c = path_costs(lin.cost_fixed, lin.cost_per_kg, q, arr)
        i = int(np.argmin(c))
        if c[i] < best_c * (1 - 1e-12):
            best, best_c, improved = cands[i], float(c[i]), True
    return best


class SortiePool:
    """Feasible sorties keyed by (type, delivery set), each with its best order and price.

    Parameters
    ----------
    data
        The problem (deliveries that cannot be flown solo must be removed beforehand).
    """

    def __init__(self, data: ProblemData) -> None:
        self.data = data
        self.q = np.asarray(data.payloads_kg, dtype=float)
        self.lin = [linear_costs(data, t) for t in range(len(data.vehicle_types))]
        self._cols: dict[tuple[int, tuple[int, ...]], tuple[float, tuple[int, ...]]] = {}
        self._seen: set[tuple[int, tuple[int, ...]]] = set()
        # Every store (new set or cheaper order) in sequence, so a model can take the tail.
        self.log: list[tuple[int, tuple[int, ...], float]] = []

    def __len__(self) -> int:
        return len(self._cols)

    def columns(self) -> list[tuple[int, tuple[int, ...], float]]:
        """(type, order, exact cost) of every sortie, in a deterministic order."""
        return [(t, order, c) for (t, _), (c, order) in sorted(self._cols.items())]

    def cost(self, t: int, stops) -> float | None:
        """Pool price of a delivery set flown by type ``t``, or None if not pooled."""
        hit = self._cols.get((t, tuple(sorted(stops))))
        return None if hit is None else hit[0]

    def order(self, t: int, stops) -> tuple[int, ...] | None:
        """Pooled best order of a delivery set for type ``t``."""
        hit = self._cols.get((t, tuple(sorted(stops))))
        return None if hit is None else hit[1]

    def add(self, stops, types: list[int] | None = None) -> int:
        """Add one delivery set (any order) for the given types (default: all); new count."""
        return self.add_many([tuple(stops)], types)

    def add_many(self, routes, types: list[int] | None = None) -> int:
        """Add delivery sets (sequences of delivery indices); returns how many were new."""
        types = list(range(len(self.lin))) if types is None else types
        by_len: dict[int, list[tuple[int, ...]]] = {}
        for t in types:
            for r in routes:
                if not r:
                    continue
                key = (t, tuple(sorted(r)))
                if key in self._seen:
                    continue
                self._seen.add(key)
                by_len.setdefault(len(r), []).append((t, *r))
        new = 0
        for k, items in sorted(by_len.items()):
            new += self._add_len(k, items)
        return new

    def _add_len(self, k: int, items: list[tuple[int, ...]]) -> int:
        new = 0
        for t in sorted({it[0] for it in items}):
            rows = [list(it[1:]) for it in items if it[0] == t]
            loads = np.array([self.q[r].sum() for r in rows])
            vt = self.data.vehicle_types[t]
            rows = [r for r, ld in zip(rows, loads, strict=True) if vt.carries(float(ld))]
            if not rows:
                continue
            orders = self._orders(t, k, rows)
            for order in orders:
                if order is None:
                    continue
                new += self._store(t, order)
        return new

    def _orders(self, t: int, k: int, rows: list[list[int]]) -> list[list[int] | None]:
        """Least-cost order of each row for type ``t`` (None if no order fits the battery;
        beyond ``PERM_MAX`` stops the battery is checked on the order by :meth:`_store`)."""
        q = self.q
        lin = self.lin[t]
        cm = self.data.cost
        priced = not cm.is_linear
        if k <= PERM_MAX:
            perms = _PERMS[k]
            per = max(1, _BATCH_CELLS // (perms.shape[0] * (k + 2)))
            out: list[list[int] | None] = []
            for s in range(0, len(rows), per):
                s_arr = np.array(rows[s : s + per], dtype=np.int64)
                nodes = s_arr[:, perms]  # (batch, perms, k)
                if priced:
                    # Off paper mode the secants miss stops, climbs and curvature: the cost
                    # model prices every order itself.
                    energy = cm.paths_energy_j(t, nodes)
                    cost = self.data.objective_of(
                        energy, path_costs(lin.cost_fixed, lin.cost_per_kg, q, nodes)
                    )
                else:
                    cost = path_costs(lin.cost_fixed, lin.cost_per_kg, q, nodes)
                    energy = cost if lin.cost_fixed is lin.energy_fixed else path_costs(
                        lin.energy_fixed, lin.energy_per_kg, q, nodes
                    )
                cost = np.where(cm.within_battery(t, energy), cost, np.inf)
                best = np.argmin(cost, axis=1)
                for r in range(s_arr.shape[0]):
                    if math.isfinite(cost[r, best[r]]):
                        out.append(nodes[r, best[r]].tolist())
                    else:
                        out.append(None)
            return out
        if k <= HELD_KARP_MAX:
            return [best_order(self.data, t, r) for r in rows]
        return [_improve(lin, q, r) for r in rows]

    def _store(self, t: int, order: list[int]) -> int:
        if not self.data.can_fly(t, order):
            return 0
        # The one price every solver's plan gets (the cost model's).
        c = self.data.sortie_cost(t, order)
        key = (t, tuple(sorted(order)))
        old = self._cols.get(key)
        if old is None or c < old[0] * (1 - 1e-12):
            self._cols[key] = (c, tuple(order))
            self.log.append((t, tuple(order), c))
            return int(old is None)
        return 0

    def add_with_segments(self, routes, max_len: int = 6) -> int:
        """Add each route and every contiguous segment of it up to ``max_len`` stops.

        Segments let the partition split a long sortie where the energy favours it.
        """
        segs = []
        for r in routes:
            r = list(r)
            segs.append(tuple(r))
            k = len(r)
            for i in range(k):
                for j in range(i + 1, min(k, i + max_len) + 1):
                    if j - i < k:
                        segs.append(tuple(r[i:j]))
        return self.add_many(segs)

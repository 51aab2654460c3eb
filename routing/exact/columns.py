"""Exact method: every feasible sortie by Held-Karp, then the best partition into sorties.

1. Columns. Payload feasibility is monotone (a subset of a feasible sortie is feasible), so
   the feasible delivery sets are enumerated level by level. For each set T and first stop
   j a Held-Karp recursion (:func:`held_karp`) gives the least energy of visiting T
   starting at j, every leg and stop priced by the cost model (``data.cost``): the leg
   leaving j carries everything of T but j. In paper mode this is Eq. 35,
   ``g(T, j) = min_k (M + q(T∖j))·d(j, k) + g(T∖j, k)``, ``g({j}, j) = M·d(j, 0)``, and a
   sortie on T costs ``C·min_j (M + q(T))·d(0, j) + g(T, j)``; sets over the battery are
   dropped as columns (their suffixes stay in the recursion). In paper mode on metric
   distances a subset never needs more energy than its set (:func:`battery_closed`), so
   only sets within the battery are extended: with long sorties and a binding battery
   that is a few thousand sets instead of millions.
2. Partition. With unlimited sorties a DP over subsets finds the cheapest exact cover
   (float arithmetic, so the optimum is exact). With sortie limits, or too many deliveries
   for 2^n states, CP-SAT solves the set-partitioning model over the columns, which also
   gives a lower bound when the time limit stops it (``routing.solve`` uses HiGHS, and
   ``routing.exact.pricing`` when the columns are too many for one MILP).
"""

from __future__ import annotations

import math
import time
from collections.abc import Iterator, Sequence
from dataclasses import dataclass

import numpy as np
from numba import njit

from routing.model.problem_data import ProblemData
from routing.model.result import Sortie

# Above this many deliveries the subset DP's 2^n table is too big; CP-SAT partitions.
DP_MAX_DELIVERIES = 16
# Beyond this many feasible delivery sets the enumeration would not fit the time budget.
MAX_COLUMNS = 400_000
# With the LP and reduced-cost fixing (routing.exact.pricing) more fit: the Held-Karp
# tables take about 10 bytes per set and delivery, so this many (set, delivery) pairs.
LARGE_MAX_SET_STOPS = 50_000_000
# Exact covers use bit masks in int64.
MAX_DELIVERIES = 60
# A distance matrix counts as metric when no detour is shorter by more than this fraction.
TRIANGLE_REL_TOL = 1e-12
# The enumeration keeps sets up to this fraction over the battery for their supersets.
PRUNE_REL_SLACK = 1e-9


def max_sets_priced(n: int) -> int:
    """Delivery sets the enumeration may price when the columns need not fit one MILP."""
    return max(MAX_COLUMNS, LARGE_MAX_SET_STOPS // max(1, n))


class TooLarge(Exception):
    """The instance has too many feasible sorties to enumerate within the limits."""


@dataclass(frozen=True)
class Columns:
    """Feasible sorties: for each, its type, delivery mask, cost and visiting order."""

    masks: np.ndarray  # int64 bit masks over deliveries 1..n (bit i-1)
    types: np.ndarray  # vehicle type index
    costs: np.ndarray  # objective value (J or m)
    orders: Sequence[tuple[int, ...]]  # read lazily from the enumeration (see _Orders)


def _deadline_check(deadline: float) -> None:
    if time.perf_counter() > deadline:
        raise TimeoutError("time limit reached while enumerating sorties")


class _Pace:
    """Predicts a Held-Karp level's time from the last one, to stop before it, not after.

    The work of a level is sets × stops × n (each set minus each of its stops, over n
    successors); its rate is taken from a previous level big enough that numpy's per-call
    cost does not dominate it.
    """

    MIN_WORK = 2_000_000

    def __init__(self, deadline: float):
        self.deadline = deadline
        self.rate_s: float | None = None

    def check(self, work: int) -> float:
        """Raise TimeoutError if ``work`` at the last rate would pass the deadline; the time.

        Raises
        ------
        TimeoutError
            If the level is predicted to end after the deadline.
        """
        now = time.perf_counter()
        if self.rate_s is not None and now + self.rate_s * work > self.deadline:
            raise TimeoutError("the next level of sorties would pass the time limit")
        return now

    def record(self, work: int, start: float) -> None:
        """Note that ``work`` took from ``start`` (a ``check`` value) until now."""
        if work >= self.MIN_WORK:
            self.rate_s = (time.perf_counter() - start) / work


def payload_levels(
    q: np.ndarray, q_max: float, deadline: float, max_sets: int = MAX_COLUMNS
) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """Payload-feasible delivery sets level by level (sorted bit masks) and their loads.

    Raises
    ------
    TooLarge
        If more than ``max_sets`` sets are payload-feasible.
    """
    levels: list[np.ndarray] = []
    loads: list[np.ndarray] = []
    cur, cur_load = _singletons(q, q_max)
    total = 0
    while cur.size:
        levels.append(cur)
        loads.append(cur_load)
        total += cur.size
        if total > max_sets:
            raise TooLarge(f"more than {max_sets} payload-feasible delivery sets")
        _deadline_check(deadline)
        cur, cur_load = _extend(cur, cur_load, q, q_max, max_sets - total)
    return levels, loads


def _singletons(q: np.ndarray, q_max: float) -> tuple[np.ndarray, np.ndarray]:
    """The first level: each delivery within ``q_max`` alone (sorted masks, loads)."""
    bits = np.left_shift(np.int64(1), np.arange(q.size, dtype=np.int64))
    single = np.flatnonzero(q <= q_max + 1e-9 * max(1.0, q_max))
    return bits[single].copy(), q[single].copy()


def _extend(
    cur: np.ndarray, cur_load: np.ndarray, q: np.ndarray, q_max: float, limit: float = math.inf
) -> tuple[np.ndarray, np.ndarray]:
    """The next level: each set of ``cur`` plus one delivery within ``q_max`` (sorted).

    Raises
    ------
    TooLarge
        If the next level would have more than ``limit`` sets (counted before it is built).
    """
    n = q.size
    bits = np.left_shift(np.int64(1), np.arange(n, dtype=np.int64))
    tol = 1e-9 * max(1.0, q_max)
    # Extend each set by a larger index only, so each superset arises once.
    top = np.floor(np.log2(cur.astype(np.float64))).astype(np.int64)
    sels = [(top < j) & (cur_load + q[j] <= q_max + tol) for j in range(n)]
    if sum(int(np.count_nonzero(sel)) for sel in sels) > limit:
        raise TooLarge(f"more than {limit:.0f} delivery sets in the next level")
    nxt, nxt_load = [], []
    for j, sel in enumerate(sels):
        if np.any(sel):
            nxt.append(cur[sel] | bits[j])
            nxt_load.append(cur_load[sel] + q[j])
    if not nxt:
        return np.zeros(0, dtype=np.int64), np.zeros(0)
    out, out_load = np.concatenate(nxt), np.concatenate(nxt_load)
    order = np.argsort(out, kind="stable")
    return out[order], out_load[order]


def enumerate_columns(
    data: ProblemData, deadline: float, max_sets: int = MAX_COLUMNS
) -> Columns:
    """All payload- and battery-feasible sorties with their best visiting order.

    The orders are reconstructed when read (``Columns.orders`` is lazy): a caller that
    reads a few of a million columns pays for those.

    Raises
    ------
    TooLarge
        If more than ``max_sets`` delivery sets must be priced.
    TimeoutError
        If ``deadline`` (a ``time.perf_counter`` value) passes.
    """
    n = data.num_deliveries
    if n > MAX_DELIVERIES:
        raise TooLarge(f"{n} deliveries exceed the exact method's {MAX_DELIVERIES}")
    cost = data.cost
    q_max = max(vt.max_payload_kg for vt in data.vehicle_types)
    # Held-Karp once per group of types that share it: in paper mode the recursion in
    # mass·metres serves every type of one empty mass (energy = C × it); otherwise each
    # type has its own prices. The distance recursion serves every type.
    groups: dict[tuple, list[int]] = {}
    for t, vt in enumerate(data.vehicle_types):
        key = ("mass", vt.empty_mass_kg) if cost.is_linear else ("type", t)
        groups.setdefault(key, []).append(t)
    if battery_closed(data):
        levels, loads, hk = _levels_within_battery(data, q_max, groups, deadline, max_sets)
    else:
        levels, loads = payload_levels(data.payloads_kg[1:], q_max, deadline, max_sets)
        keys = [None] if data.length_objective else list(groups)
        hk = {key: held_karp(data, levels, loads, key, deadline) for key in keys}

    masks_all, types_all, costs_all = [], [], []
    blocks: list[tuple[list[np.ndarray], int, np.ndarray, np.ndarray]] = []
    if data.length_objective:
        gd_levels, pd_levels = hk[None]
    for key, type_ids in groups.items():
        if not data.length_objective:
            g_levels, p_levels = hk[key]
        for s, (mk, ld) in enumerate(zip(levels, loads, strict=True)):
            if not data.length_objective:
                best_e, first_e = _best_first(data, key, ld, g_levels[s])
            else:
                best_d, first_d = _best_first(data, None, ld, gd_levels[s])
            for t in type_ids:
                vt = data.vehicle_types[t]
                ok = vt.carries(ld)
                if not data.length_objective:
                    energy = vt.c_j_per_m_per_kg * best_e if key[0] == "mass" else best_e
                    ok &= cost.within_battery(t, energy)
                    col_cost, first, plev = energy, first_e, p_levels
                else:
                    # The shortest order of a set need not be its least-energy order: the
                    # battery is checked on the order actually flown.
                    idx = np.flatnonzero(ok)
                    energy = np.full(mk.size, np.inf)
                    orders = _reconstruct_many(levels, pd_levels, s, idx, first_d[idx])
                    for i, order in zip(idx, orders, strict=True):
                        energy[i] = cost.sortie_energy_j(t, list(order))
                    ok &= cost.within_battery(t, energy)
                    col_cost, first, plev = best_d, first_d, pd_levels
                rows = np.flatnonzero(ok)
                masks_all.append(mk[rows])
                types_all.append(np.full(rows.size, t, dtype=np.int64))
                costs_all.append(np.asarray(col_cost[rows], dtype=float))
                blocks.append((plev, s, rows, first[rows]))
            _deadline_check(deadline)
    return Columns(
        masks=np.concatenate([np.zeros(0, dtype=np.int64), *masks_all]),
        types=np.concatenate([np.zeros(0, dtype=np.int64), *types_all]),
        costs=np.concatenate([np.zeros(0), *costs_all]),
        orders=_Orders(levels, blocks),
    )


class _Orders(Sequence):
    """The columns' visiting orders, reconstructed from the Held-Karp successors on read.

    ``blocks`` are (successor levels, level, rows, first stops), one per run of columns.
    """

    def __init__(self, levels: list[np.ndarray], blocks: list) -> None:
        self._levels = levels
        self._blocks = blocks
        self._starts = np.cumsum([0, *(b[2].size for b in blocks)])

    def __len__(self) -> int:
        return int(self._starts[-1])

    def __getitem__(self, c):
        if isinstance(c, slice):
            return [self[i] for i in range(*c.indices(len(self)))]
        c = int(c) + (len(self) if c < 0 else 0)
        if not 0 <= c < len(self):
            raise IndexError(f"column {c} of {len(self)}")
        b = int(np.searchsorted(self._starts, c, side="right")) - 1
        plev, s, rows, first = self._blocks[b]
        k = c - int(self._starts[b])
        return _reconstruct(self._levels, plev, s, int(rows[k]), int(first[k]))

    def __iter__(self) -> Iterator[tuple[int, ...]]:
        for plev, s, rows, first in self._blocks:
            yield from _reconstruct_many(self._levels, plev, s, rows, first)

    def take(self, columns: Sequence[int] | np.ndarray) -> list[tuple[int, ...]]:
        """The orders of ``columns`` (indices, in that order), one walk per block.

        The same orders as ``[self[c] for c in columns]``; reading a thousand columns one by
        one walks the levels a thousand times (most of a small exact plan's candidates).
        """
        cols = np.asarray(columns, dtype=np.int64).reshape(-1)
        if cols.size and (cols.min() < 0 or cols.max() >= len(self)):
            raise IndexError(f"columns outside 0..{len(self) - 1}")
        out: list[tuple[int, ...]] = [()] * cols.size
        block = np.searchsorted(self._starts, cols, side="right") - 1
        for b in np.unique(block).tolist():
            plev, s, rows, first = self._blocks[b]
            where = np.flatnonzero(block == b)
            k = cols[where] - int(self._starts[b])
            orders = _reconstruct_many(self._levels, plev, s, rows[k], first[k])
            for w, order in zip(where.tolist(), orders, strict=True):
                out[w] = order
        return out


def battery_closed(data: ProblemData) -> bool:
    """Whether dropping a delivery from a sortie never raises its least energy.

    True in paper mode (energy C·Σ (M + load)·d over the legs) on a distance matrix with
    the triangle inequality (up to ``TRIANGLE_REL_TOL``): skipping stop j replaces legs
    a→j→b by a→b, flown with the load of j→b, and every earlier leg carries q_j less. Then
    the battery-feasible sets are closed under subsets, and the enumeration extends only
    those (:func:`_levels_within_battery`).
    """
    if not data.cost.is_linear:
        return False
    d = data.distance_m
    if np.any(d < 0):
        return False
    for j in range(d.shape[0]):
        if np.any(d > (d[:, j : j + 1] + d[j : j + 1, :]) * (1.0 + TRIANGLE_REL_TOL)):
            return False
    return True


def _levels_within_battery(
    data: ProblemData,
    q_max: float,
    groups: dict[tuple, list[int]],
    deadline: float,
    max_sets: int = MAX_COLUMNS,
) -> tuple[list[np.ndarray], list[np.ndarray], dict]:
    """Levels of the sets some type carries within its battery, with their Held-Karp.

    Only for :func:`battery_closed` data: a set is priced only when each of its subsets
    one delivery smaller was kept, and kept when some type carries it with a least energy
    within its battery. Every battery-feasible set is kept (its subsets are feasible too),
    so the columns are the same as from every payload-feasible set, at a fraction of the
    work when the battery binds. The battery test here is looser by ``PRUNE_REL_SLACK``
    than the columns' (which are filtered again), so rounding never drops a feasible set.

    Returns
    -------
    levels, loads, hk
        Sorted masks and loads by level, and for each Held-Karp key (the energy keys of
        ``groups``, and ``None`` for the distance objective) its (g, successor) levels.

    Raises
    ------
    TooLarge
        If more than ``max_sets`` sets must be priced.
    """
    q = data.payloads_kg[1:]
    n = q.size
    bits = np.left_shift(np.int64(1), np.arange(n, dtype=np.int64))
    keys = list(groups) + ([None] if data.length_objective else [])
    levels: list[np.ndarray] = []
    loads: list[np.ndarray] = []
    hk: dict = {key: ([], []) for key in keys}
    cur, cur_load = _singletons(q, q_max)
    total = 0
    pace = _Pace(deadline)
    while cur.size:
        if levels:
            prev = levels[-1]
            whole = np.ones(cur.size, dtype=bool)
            for j in range(n):
                sel = np.flatnonzero(cur & bits[j])
                rest = cur[sel] ^ bits[j]
                idx = np.minimum(np.searchsorted(prev, rest), prev.size - 1)
                whole[sel] &= prev[idx] == rest
            cur, cur_load = cur[whole], cur_load[whole]
        total += cur.size
        if total > max_sets:
            raise TooLarge(f"more than {max_sets} delivery sets within payload and battery")
        work = cur.size * (len(levels) + 1) * n * len(keys)
        start = pace.check(work)
        level = {
            key: _held_karp_level(
                data, key, cur, cur_load, (levels[-1], hk[key][0][-1]) if levels else None
            )
            for key in keys
        }
        pace.record(work, start)
        keep = np.zeros(cur.size, dtype=bool)
        for key, type_ids in groups.items():
            best, _ = _best_first(data, key, cur_load, level[key][0])
            for t in type_ids:
                vt = data.vehicle_types[t]
                energy = vt.c_j_per_m_per_kg * best * (1.0 - PRUNE_REL_SLACK)
                keep |= vt.carries(cur_load) & data.cost.within_battery(t, energy)
        rows = np.flatnonzero(keep)
        if rows.size == 0:
            break
        levels.append(cur[rows])
        loads.append(cur_load[rows])
        for key in keys:
            hk[key][0].append(level[key][0][rows])
            hk[key][1].append(level[key][1][rows])
        _deadline_check(deadline)
        # Candidates beyond the cap are dropped by the subset test; their arrays stay small.
        cur, cur_load = _extend(levels[-1], loads[-1], q, q_max, 4 * (max_sets - total))
    return levels, loads, hk


def _best_first(
    data: ProblemData, key: tuple | None, ld: np.ndarray, g: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Cheapest sortie of each set (take-off and first leg added to g) and its first stop."""
    n = data.num_deliveries
    d0 = data.distance_m[0, 1:]
    if key is None:
        start = d0[None, :] + g
    elif key[0] == "mass":
        start = (key[1] + ld)[:, None] * d0[None, :] + g
    else:
        t = key[1]
        cols = np.arange(1, n + 1)
        start = np.full(g.shape, np.inf)
        rows = np.flatnonzero(data.vehicle_types[t].carries(ld))
        start[rows] = (
            data.cost.leg_energy_j(t, 0, cols[None, :], ld[rows, None])
            + np.asarray(data.cost.takeoff_energy_j(t, ld[rows]))[:, None]
            + g[rows]
        )
    first = np.argmin(start, axis=1)
    return start[np.arange(ld.size), first], first


def held_karp(
    data: ProblemData,
    levels: list[np.ndarray],
    loads: list[np.ndarray],
    key: tuple | None,
    deadline: float,
) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """g(T, j) and its argmin successor for every set T of every level.

    g(T, j) is the cost from arriving over j with T on board, through the stop at j and
    the rest of T, to the landing. ``key`` chooses the price: ``None`` distance (m),
    ``("mass", m_v)`` paper mode in kg·m (energy = C × g), ``("type", t)`` type t's energy
    from the cost model (J, stops and landing included). The one Held-Karp of routing: the
    exact method and the sortie pool's orders (`best_order`) both use it. Every set of level
    s > 0 minus any of its deliveries must be in level s - 1.
    """
    g_levels: list[np.ndarray] = []
    p_levels: list[np.ndarray] = []
    pace = _Pace(deadline)
    for s, (mk, ld) in enumerate(zip(levels, loads, strict=True)):
        prev = (levels[s - 1], g_levels[s - 1]) if s else None
        work = mk.size * (s + 1) * data.num_deliveries
        start = pace.check(work)
        g, par = _held_karp_level(data, key, mk, ld, prev)
        pace.record(work, start)
        _deadline_check(deadline)
        g_levels.append(g)
        p_levels.append(par)
    return g_levels, p_levels


def _held_karp_level(
    data: ProblemData,
    key: tuple | None,
    mk: np.ndarray,
    ld: np.ndarray,
    prev: tuple[np.ndarray, np.ndarray] | None,
) -> tuple[np.ndarray, np.ndarray]:
    """One level of :func:`held_karp`: (g, successor) of the sets ``mk`` (loads ``ld``).

    ``prev`` is the level below (its sorted masks and g), None for the singletons.
    """
    n = data.num_deliveries
    d = data.distance_m[1:, 1:]
    back = data.distance_m[1:, 0]
    q = data.payloads_kg[1:]
    cols = np.arange(1, n + 1)
    bits = np.left_shift(np.int64(1), np.arange(n, dtype=np.int64))
    t = key[1] if key is not None and key[0] == "type" else None
    cost = data.cost
    g = np.full((mk.size, n), np.inf)
    par = np.full((mk.size, n), -1, dtype=np.int16)
    # A type's own prices exist only for the loads it carries (sets over its payload
    # limit stay at inf; their subsets, which it carries, are still priced).
    carried = np.ones(mk.size, dtype=bool) if t is None else data.vehicle_types[t].carries(ld)
    if prev is None:
        rows = np.flatnonzero(carried)
        j = np.log2(mk[rows].astype(np.float64)).round().astype(np.int64)
        if key is None:
            g[rows, j] = back[j]
        elif t is None:
            g[rows, j] = key[1] * back[j]
        else:
            g[rows, j] = (
                cost.stop_energy_j(t, j + 1, q[j])
                + cost.leg_energy_j(t, j + 1, 0, 0.0)
                + cost.landing_energy_j(t)
            )
        return g, par
    prev_mk, gp = prev
    for j in range(n):
        sel = np.flatnonzero((mk & bits[j]).astype(bool) & carried)
        if sel.size == 0:
            continue
        rest = mk[sel] ^ bits[j]
        idx = np.searchsorted(prev_mk, rest)
        if key is None:
            cand = gp[idx] + d[j][None, :]
        elif t is None:
            w = key[1] + ld[sel] - q[j]
            cand = gp[idx] + w[:, None] * d[j][None, :]
        else:
            after = (ld[sel] - q[j])[:, None]
            cand = gp[idx] + cost.leg_energy_j(t, j + 1, cols[None, :], after)
        k = np.argmin(cand, axis=1)
        g[sel, j] = cand[np.arange(sel.size), k]
        if t is not None and not cost.stops_free:
            g[sel, j] += cost.stop_energy_j(t, j + 1, ld[sel])
        par[sel, j] = k
    return g, par


def best_order(data: ProblemData, t: int, stops: list[int]) -> list[int]:
    """Cheapest order of one sortie's ``stops`` for type ``t`` by Held-Karp (objective).

    Raises
    ------
    TooLarge
        If ``stops`` has more than 16 deliveries (2^k sets).
    """
    k = len(stops)
    if k > 16:
        raise TooLarge(f"{k} stops are too many for an exact order")
    if k <= 1:
        return list(stops)
    sub = data.subset([0, *stops])
    levels, loads = payload_levels(sub.payloads_kg[1:], math.inf, math.inf, 1 << k)
    if data.length_objective:
        key = None
    elif sub.cost.is_linear:
        key = ("mass", data.vehicle_types[t].empty_mass_kg)
    else:
        key = ("type", t)
    g_levels, p_levels = held_karp(sub, levels, loads, key, math.inf)
    s = len(levels) - 1
    _, first = _best_first(sub, key, loads[s], g_levels[s])
    order = _reconstruct(levels, p_levels, s, 0, int(first[0]))
    return [stops[i - 1] for i in order]


def _reconstruct(
    levels: list[np.ndarray], p_levels: list[np.ndarray], s: int, i: int, first: int
) -> tuple[int, ...]:
    """Visiting order (delivery indices 1..n) of set ``levels[s][i]`` starting at ``first``."""
    return _reconstruct_many(levels, p_levels, s, np.array([i]), np.array([first]))[0]


def _reconstruct_many(
    levels: list[np.ndarray],
    p_levels: list[np.ndarray],
    s: int,
    rows: np.ndarray,
    first: np.ndarray,
) -> list[tuple[int, ...]]:
    """Visiting orders of the sets ``levels[s][rows]``, each from its ``first`` stop.

    One walk down the levels for all of them (a Python walk per set would dominate the
    enumeration at 10^5 columns).
    """
    rows = np.asarray(rows, dtype=np.int64)
    order = np.empty((rows.size, s + 1), dtype=np.int64)
    j = np.asarray(first, dtype=np.int64)
    order[:, 0] = j
    mask = levels[s][rows]
    i = rows
    for step in range(s, 0, -1):
        k = p_levels[step][i, j].astype(np.int64)
        mask = mask ^ np.left_shift(np.int64(1), j)
        i = np.searchsorted(levels[step - 1], mask)
        order[:, s - step + 1] = k
        j = k
    return [tuple(o) for o in (order + 1).tolist()]


@dataclass(frozen=True)
class ExactOutcome:
    """Best partition found, whether it is proven optimal, and a lower bound."""

    sorties: tuple[Sortie, ...]
    objective: float
    proven: bool
    lower_bound: float | None
    detail: str


# States of the subset DP between two looks at the deadline.
DP_CHUNK_STATES = 4096


@njit(cache=True)
def _subset_dp(first, end, full, starts, masks, costs, ids, f, choice):  # pragma: no cover
    """States ``first`` .. ``end - 1`` of the subset DP, in place (compiled).

    From each reached state ``u`` only the columns holding its lowest free delivery are
    tried (``masks[starts[b]:starts[b + 1]]``), in column order, each kept when strictly
    cheaper: every partition is built once, and ties keep the earliest column.
    """
    for u in range(first, end):
        fu = f[u]
        if fu == np.inf:
            continue
        free = ~u & full
        b = 0
        while not (free >> b) & 1:
            b += 1
        for k in range(starts[b], starts[b + 1]):
            m = masks[k]
            if m & u == 0:
                tgt = u | m
                new = fu + costs[k]
                if new < f[tgt]:
                    f[tgt] = new
                    choice[tgt] = ids[k]


def _subset_dp_numpy(first, end, full, starts, masks, costs, ids, f, choice) -> None:
    """:func:`_subset_dp` state by state with numpy over each state's columns: the same
    partitions, ties included (a state's targets are distinct, so its updates are
    independent). A process that has not loaded numba yet runs this instead: loading numba
    costs a one-plan command 0.3 s, more than a 10-delivery DP takes this way."""
    for u in range(first, end):
        fu = f[u]
        if fu == np.inf:
            continue
        free = ~u & full
        b = (free & -free).bit_length() - 1
        mk = masks[starts[b]:starts[b + 1]]
        ok = (mk & u) == 0
        if not ok.any():
            continue
        tgt = u | mk[ok]
        new = fu + costs[starts[b]:starts[b + 1]][ok]
        better = new < f[tgt]
        f[tgt[better]] = new[better]
        choice[tgt[better]] = ids[starts[b]:starts[b + 1]][ok][better]


def _dp_kernel():
    """The compiled DP once numba has it in this process (workers warm it up), else numpy."""
    return _subset_dp if _subset_dp.signatures else _subset_dp_numpy


def compile_kernels() -> None:
    """Compile (or load from numba's on-disk cache) the subset DP, so no plan pays for it."""
    one = np.ones(1, dtype=np.int64)
    f, choice = np.array([0.0, np.inf]), np.full(2, -1, dtype=np.int64)
    _subset_dp(0, 1, 1, np.array([0, 1], dtype=np.int64), one, np.ones(1), one * 0, f,
               choice)


def partition_dp(data: ProblemData, cols: Columns, deadline: float) -> ExactOutcome | None:
    """Cheapest exact cover by subset DP (unlimited sorties); None if a delivery is uncovered.

    Raises
    ------
    TimeoutError
        If ``deadline`` passes.
    """
    n = data.num_deliveries
    full = (1 << n) - 1
    # The cheapest type for each delivery set: with unlimited sorties types never compete.
    best: dict[int, int] = {}
    for c in range(cols.masks.size):
        m = int(cols.masks[c])
        if m not in best or cols.costs[c] < cols.costs[best[m]]:
            best[m] = c
    cand = np.array(sorted(best.values()), dtype=np.int64)
    masks = np.asarray(cols.masks[cand], dtype=np.int64)
    costs = np.asarray(cols.costs[cand], dtype=float)
    low = np.floor(np.log2((masks & -masks).astype(np.float64))).astype(np.int64)
    # The columns grouped by their lowest delivery, each group in column order.
    by_low = np.argsort(low, kind="stable")
    starts = np.searchsorted(low[by_low], np.arange(n + 1)).astype(np.int64)
    f = np.full(full + 1, np.inf)
    choice = np.full(full + 1, -1, dtype=np.int64)
    f[0] = 0.0
    kernel = _dp_kernel()
    for first in range(0, full, DP_CHUNK_STATES):
        _deadline_check(deadline)
        kernel(first, min(first + DP_CHUNK_STATES, full), full, starts, masks[by_low],
                   costs[by_low], cand[by_low], f, choice)
    if f[full] == np.inf:
        return None
    sorties = []
    u = full
    while u:
        c = int(choice[u])
        sorties.append(Sortie(int(cols.types[c]), cols.orders[c]))
        u ^= int(cols.masks[c])
    sorties.sort(key=lambda s: s.stops)
    obj = float(f[full])
    return ExactOutcome(tuple(sorties), obj, True, obj, "subset DP over all partitions")

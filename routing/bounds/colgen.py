"""A lower bound by column generation: the LP of set partitioning over relaxed sorties.

Master: the LP relaxation of set partitioning (``routing.exact.partition``), started from the
sortie pool's columns. Pricing: a backward dynamic programme over (first stop j, payload
still on board ℓ), the labelling of load-dependent costs in its simplest form,

    F[ℓ + q_i, i] = min_j F[ℓ, j] + fixed[i, j] + per_kg[i, j]·ℓ − π_i,
    F[q_j, j] = fixed[j, 0] − π_j,     reduced cost = min F[ℓ, j] + fixed[0, j] + per_kg[0, j]·ℓ,

where a backward label knows the payload it still carries (the leg i → j carries the
parcels of every stop from j on). Loads are rounded down to a grid of ``GRID`` steps of
the payload limit, paths may revisit a delivery except straight back (2-cycles are
excluded by keeping each state's best two successors), and the battery is checked only
through lower bounds on the energy of any sortie through a state and a leg
(``BatteryTables``, paper mode): each of these relaxes the problem, so every true sortie
has a relaxed column at most as expensive and the LP over relaxed columns is at most the
optimum. Whatever the number of
iterations, ``Σ π_i + max(n·r_min, ρ·Σ_i q_i, Σ_j r_j)`` is a valid (Lagrangian) bound
(``lagrangian_term``), with r_min ≤ 0 the least reduced cost, ρ ≤ 0 the least reduced cost
per kg of (rounded-down) payload, and r_j ≤ 0 the least reduced cost of a sortie starting
at j, over every relaxed sortie: an LP solution has at most n columns, Σ_s q(s)·x_s =
Σ_i q_i, and the columns starting at j sum to at most 1. Before convergence the last two
are several times tighter than the first; at convergence all vanish and the bound is the
LP value.

The pricing runs over ng-routes (Baldacci, Mingozzi, Roberti 2011: each label remembers
which of its stop's ``NG_SIZE`` − 1 nearest deliveries its path visits, ``NgTables``), or
2-cycle-free paths when ``ng_size`` is 1; both DPs are compiled (numba), the ng one with
exact dominance (``_dp_ng``).

Rounded capacity cuts (``routing.bounds.cuts``). When the pricing finds no negative column, cuts
Σ_s cross_S(s)·x_s ≥ 2·⌈q(S)/Q⌉ are separated from the LP's edge flows and added as rows;
their duals μ_S ≥ 0 lower the cost of every leg crossing δ(S) (``cuts.arc_adjustment``),
and the same DP prices the adjusted costs. The cuts hold for every plan, so the LP with
them still bounds the optimum, and for any π and any μ ≥ 0 the Lagrangian bound becomes
``Σ π_i + Σ_S 2·k(S)·μ_S + term``, term the reduced-cost bound above with reduced costs
c_s − Σ_i a_is·π_i − Σ_S cross_S(s)·μ_S (exactly what the DP over adjusted costs
minimises; a column's payload, column count and first stop are as before). It is valid at
every iteration, cut rounds included.

What the relaxation gives away (100 deliveries, ``bench/routing.py``'s issue-11 instance,
against the 10 s plan, seed 0): 2-cycle-free LP at grids of 400 / 1,600 / 3,200 steps
96.0 / 97.4 / 97.5 %; ng-routes of size 4 at 1,600 97.6 % (sizes 6 and 8 the same); with
rounded capacity cuts 98.04 %; with the exhaustive small sets in the separation 98.1 %;
with the battery through each state's least energy 99.25 % (seeds 1 and 2: 98.3 → 98.75
and 98.7 %), converged in 1-2 s on a loaded 2-core machine. (A battery bound per (level,
stop) only, the least energy over heavier levels so that dominance stays exact, gave
0.06 %; a MILP over the pool and every priced column finds a plan only 0.03 % below the
search's.) On small instances with a binding battery the bound is 99.98 % of the optimum.

Fewer rounds (issue 17). The master is a covering LP (Σ x ≥ 1: duals π ≥ 0, far less
degenerate than partitioning; only its duals are used, and the Lagrangian holds for any).
The duals priced are Wentges-smoothed, α·centre + (1 − α)·LP, the centre being the duals of
the best Lagrangian so far (at first, the first LP's cost shared out among its deliveries by
their solo sorties' costs); a round none of whose columns is negative at the LP's own duals
(a mispricing) prices closer to them next, on the same LP, down to the LP's duals
themselves (Pessoa, Sadykov, Uchoa, Vanderbeck 2018), so convergence is only declared at
the LP's duals. Between exact rounds, partial ones price the smoothed duals on each
delivery's ``PARTIAL_NEIGHBOURS`` nearest legs only: their columns are true relaxed columns,
their minima no bound, so only exact rounds update the bound, and the last round before the
deadline is exact. The bound reported is the best over the exact rounds (``CGRun.bound``),
valid at every round. Smoke runs (not measurements, loaded 2-core machine, mixed fleet,
uniform family): 100 deliveries reach 96.4 % of the pool search's plan in about 3 s against
about 4.5 s before, and the first bounds are positive instead of far below zero; at 250 the
LP left the pool's value within 10 s, where it stalled at it before.

Every mode. The pricing's arc costs are LOWER bounds on the objective and the energy
(``ProblemData.objective_lower_arc_costs``, ``CostModel.lower_linear``): exact in paper
mode; off it (avionics power, motor efficiency, wind, altitude, hover) a line below each
leg's energy at every load (EPM is nondecreasing in mass: a staircase of its prices on a
grid of loads), plus the least stop at each drop-off and the empty take-off and landing on
each arc from the depot. So every true sortie still has a relaxed column at most as
expensive, and the search's linearised secants (not bounds) are never priced here. Before
this, off-paper-mode problems had only the capacity bound: 0.15-0.42 of the plan on the
real presets. Mixed fleets price one DP per type, each over the parcels it can carry.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import NamedTuple

import highspy
import numpy as np
from numba import njit

from routing.bounds.cuts import arc_adjustment, crossings, edge_flows, rhs, separate
from routing.exact.partition import Partition
from routing.model.problem_data import ProblemData
from routing.search.pool import LinearCosts, SortiePool

GRID = 1600
COLUMNS_PER_PRICING = 30
# Size of each delivery's ng set (itself and its nearest), 1 for no ng stage.
NG_SIZE = 4
# Above this many deliveries the whole-problem bound prices 2-cycle-free paths: about half
# the time of ng-routes a round (250 deliveries), for about 0.2 % of the LP (100), so more
# rounds fit (smoke, 250 mixed, 8 s from the same pool: 0.79-0.84 of the plan, 0.20-0.51
# with ng-routes).
NG_MAX_DELIVERIES = 150
# Pool columns kept in the master after its first LP, per delivery (least reduced cost).
KEEP_PER_DELIVERY = 40
# Rounded capacity cuts kept in the master at most (``routing.bounds.cuts``).
MAX_CUTS = 300
# Seconds per delivery² for about five pricing rounds, by grid (compiled pricing with cuts,
# loaded 2-core machine: 250 deliveries 14 rounds in 2.5 s, 300 7 rounds in 2.3 s). Five
# rounds from the pool's columns already give a Lagrangian bound far above the capacity
# bound (300 deliveries in 3 s: 96.7 % of the plan at 1,600 steps, 93.4 % at 400, the
# capacity bound 85.9 %), and the finer grid is the better one at equal time.
S_PER_DELIVERY_SQ = {1600: 2e-5}
# Partial pricing (``CGOptions.partial``): legs to each delivery's nearest, and partial
# rounds between exact ones per this many deliveries (of the largest type), 1 to 8: about
# as long as an exact round together (250 deliveries: 0.13 s against 0.45 s). A count, not
# a time, so that a deterministic run's rounds do not depend on the load.
PARTIAL_NEIGHBOURS = 24
DELIVERIES_PER_PARTIAL_ROUND = 60
# Wentges smoothing: the priced duals are α·(duals of the best bound) + (1 − α)·(LP's).
SMOOTHING = 0.5
KIND = (
    "column generation LP with rounded capacity cuts (relaxed sorties: ng-routes of size 4 "
    "up to 150 deliveries, 2-cycle-free paths above, "
    "loads rounded down, battery through lower bounds on each sortie's energy)"
)


@dataclass(frozen=True)
class BoundOutcome:
    """The bound, whether the LP converged, and how many pricing rounds ran.

    ``sorties``: the final master's elementary columns as (type, sorted stops), the pool's
    and the priced ones, for a plan by the restricted master (``pool_search.repartition``).
    """

    bound: float
    converged: bool
    iterations: int
    columns: int
    sorties: tuple[tuple[int, tuple[int, ...]], ...] = ()


class BatteryTables:
    """What the pricing needs to keep the battery: leg energies and prefix bounds.

    Each DP state carries, beside its least reduced cost, the least energy E of any path
    merged into it (from its stop to the depot, loads rounded down): a virtual label
    (min F, min E) below every path of the state in both. A sortie that prepends i to a
    state (ℓ, j) flies a prefix from the depot to i carrying at least ℓ + q_i units on
    every leg, at least ``pre_fixed[i] + pre_per_kg[i]·load`` (shortest paths of each
    matrix from the depot), then the leg i → j carrying ℓ, then at least E. The leg
    energies are lower bounds linear in the load with per_kg ≥ 0 (``lower_costs``) and the
    loads are rounded down, so when that sum
    exceeds the battery no path of the state extends to a feasible sortie through i → j,
    and the extension is left out; a state closes at the depot only if its direct first
    leg plus E fits.
    """

    def __init__(self, lin: LinearCosts, limit_j: float) -> None:
        e_fixed = np.ascontiguousarray(lin.energy_fixed, dtype=float)
        e_per_kg = np.ascontiguousarray(lin.energy_per_kg, dtype=float)
        self.kernel_args = (e_fixed, e_per_kg, _from_depot(e_fixed), _from_depot(e_per_kg),
                            float(limit_j))

    @classmethod
    def unlimited(cls, n1: int) -> BatteryTables:
        """No battery check (an infinite limit; the kernels skip it)."""
        out = cls.__new__(cls)
        zero = np.zeros((n1, n1))
        out.kernel_args = (zero, zero, np.zeros(n1), np.zeros(n1), math.inf)
        return out


def _from_depot(w: np.ndarray) -> np.ndarray:
    """Least total weight of any path from the depot (node 0) to each node (w ≥ 0)."""
    dist = w[0].copy()
    dist[0] = 0.0
    for _ in range(w.shape[0]):
        nxt = np.minimum(dist, (dist[:, None] + w).min(axis=0))
        if np.array_equal(nxt, dist):
            break
        dist = nxt
    return dist


def _price(fixed, per_kg, q_units, step_kg, cap_units, pi, columns=COLUMNS_PER_PRICING,
           battery: BatteryTables | None = None, adjacency=None):
    """Least reduced-cost relaxed sorties and the Lagrangian terms of their prices.

    Returns ``(found, per_unit, by_first)``: up to ``columns`` pairs (reduced cost, path as
    delivery indices), the least reduced cost per payload unit (≤ 0), and per first stop
    j, ``min(0, least reduced cost of a sortie whose first stop is j)``. With ``battery``
    (``BatteryTables`` of the vehicle type) no extension that no sortie within the battery
    can fly is priced. Compiled (``_dp_two_best``); arc-cost adjustments such as cut duals
    go into ``fixed``. ``adjacency`` (:func:`adjacency`): the legs between deliveries the
    DP may use, all when None; with fewer it is a heuristic (its columns are true relaxed
    columns, but its least reduced costs are no bound).
    """
    n1 = fixed.shape[0]
    n = n1 - 1
    levels = cap_units + 1
    # Best and second-best (with another successor) value at each (level, node).
    f1 = np.full((levels, n1), math.inf)
    f2 = np.full((levels, n1), math.inf)
    s1 = np.full((levels, n1), -1, dtype=np.int64)
    s2 = np.full((levels, n1), -1, dtype=np.int64)
    args = _kernel_args(fixed, per_kg, q_units, step_kg, pi)
    bat = (battery or BatteryTables.unlimited(n1)).kernel_args
    energy = np.full((levels, n1), math.inf)
    _dp_two_best(*args, *bat, *(adjacency or full_adjacency(n1)), f1, f2, s1, s2, energy)
    # The most negative closing of each first stop: up to ``columns`` columns.
    best_val, best_lev, per_unit = _closing(f1.reshape(levels, n1, 1), args[0], args[1],
                                            args[3], bat[0], bat[1], bat[4],
                                            energy.reshape(levels, n1, 1))
    out, by_first = _best_columns(
        best_val, columns, lambda j: _walk(s1, s2, q_units, int(best_lev[j]), j + 1, n))
    return out, per_unit, by_first


def _best_columns(best_val: np.ndarray, columns: int, path_of) -> tuple[list, np.ndarray]:
    """The ``columns`` most negative first stops' (reduced cost, path), and min(0, r_j) of
    every first stop j (0 where none closes).

    ``best_val[j]``: least reduced cost of a sortie whose first stop is delivery j + 1;
    ``path_of(j)`` walks that sortie's path back from the DP's successors.
    """
    out = []
    for j in np.argsort(best_val, kind="stable")[:columns]:
        rc = float(best_val[j])
        if math.isfinite(rc):
            out.append((rc, path_of(int(j))))
    return out, np.minimum(np.where(np.isfinite(best_val), best_val, 0.0), 0.0)


@njit(cache=True)
def _closing(f, fixed, per_kg, step_kg, e_fixed, e_per_kg, limit_j, energy):  # pragma: no cover
    """Close every label at the depot: per first stop its least value and where it lies
    (level · memories + memory), and min(0, least value per payload unit) over levels ≥ 1;
    states whose first leg and least energy exceed ``limit_j`` are not closed."""
    levels, n1, nm = f.shape
    best_val = np.full(n1 - 1, np.inf)
    best_at = np.zeros(n1 - 1, dtype=np.int64)
    per_unit = 0.0
    for lev in range(levels):
        load = lev * step_kg
        for j in range(1, n1):
            leg = fixed[0, j] + per_kg[0, j] * load
            first_j = e_fixed[0, j] + e_per_kg[0, j] * load
            for m in range(nm):
                v = f[lev, j, m]
                if v == np.inf or first_j + energy[lev, j, m] > limit_j:
                    continue
                v += leg
                if v < best_val[j - 1]:
                    best_val[j - 1] = v
                    best_at[j - 1] = lev * nm + m
                if lev > 0 and v / lev < per_unit:
                    per_unit = v / lev
    return best_val, best_at, per_unit


def _kernel_args(fixed, per_kg, q_units, step_kg, pi):
    """The pricing inputs in the dtypes the compiled kernels take (one signature each)."""
    return (np.ascontiguousarray(fixed, dtype=float), np.ascontiguousarray(per_kg, dtype=float),
            np.ascontiguousarray(q_units, dtype=np.int64), float(step_kg),
            np.ascontiguousarray(pi, dtype=float))


@njit(cache=True)
def _dp_two_best(fixed, per_kg, q_units, step_kg, pi, e_fixed, e_per_kg, pre_fixed,
                 pre_per_kg, limit_j, adj_ptr, adj_idx, f1, f2, s1, s2,
                 energy):  # pragma: no cover
    """The 2-cycle-free backward DP in place (compiled): best two labels per (level, node).

    F[ℓ + q_i, i] = min_j F[ℓ, j] + fixed[i, j] + per_kg[i, j]·ℓ·step − π_i, using j's
    best label unless its successor is i (then its second best), so no i → j → i; each
    state keeps its best two labels with different successors, and ``energy`` the least
    energy of its paths; extensions the battery rules out are left out (``BatteryTables``).
    """
    n1 = fixed.shape[0]
    levels = f1.shape[0]
    inf = np.inf
    check = limit_j < inf
    for j in range(1, n1):
        if q_units[j] < levels:
            f1[q_units[j], j] = fixed[j, 0] - pi[j - 1]
            s1[q_units[j], j] = 0
            energy[q_units[j], j] = e_fixed[j, 0]
    for lev in range(levels):
        load = lev * step_kg
        for i in range(1, n1):
            tgt = lev + q_units[i]
            if tgt >= levels:
                continue
            pre = pre_fixed[i] + pre_per_kg[i] * tgt * step_kg
            b1 = inf
            b2 = inf
            j1 = -1
            j2 = -1
            for a in range(adj_ptr[i], adj_ptr[i + 1]):
                j = adj_idx[a]
                if j == i:
                    continue
                v = f2[lev, j] if s1[lev, j] == i else f1[lev, j]
                if v == inf:
                    continue
                if check:
                    e = energy[lev, j] + e_fixed[i, j] + e_per_kg[i, j] * load
                    if pre + e > limit_j:
                        continue
                    if e < energy[tgt, i]:
                        energy[tgt, i] = e
                v += fixed[i, j] + per_kg[i, j] * load - pi[i - 1]
                if v < b1:
                    b2, j2 = b1, j1
                    b1, j1 = v, j
                elif v < b2:
                    b2, j2 = v, j
            if j1 < 0:
                continue
            # Merge (b1, j1), (b2, j2) into the state's two labels, successors distinct.
            o1, p1, o2, p2 = f1[tgt, i], s1[tgt, i], f2[tgt, i], s2[tgt, i]
            for v, sj in ((b1, j1), (b2, j2)):
                if sj < 0 or v == inf:
                    continue
                if v < o1:
                    if sj != p1:
                        o2, p2 = o1, p1
                    o1, p1 = v, sj
                elif sj != p1 and v < o2:
                    o2, p2 = v, sj
            f1[tgt, i], s1[tgt, i], f2[tgt, i], s2[tgt, i] = o1, p1, o2, p2


def _walk(s1, s2, q_units, lev: int, first: int, n: int) -> list[int]:
    """The path of the best label at (lev, first), following successors to the depot."""
    path, node, lvl, which = [], first, lev, 1
    while node != 0 and len(path) <= 4 * n:
        path.append(node)
        nxt = int(s1[lvl, node]) if which == 1 else int(s2[lvl, node])
        lvl -= int(q_units[node])
        # The successor's label used was its best unless that one led straight back here.
        which = 2 if nxt != 0 and s1[lvl, nxt] == node else 1
        node = nxt
    return path


def ng_neighbours(fixed: np.ndarray, size: int) -> np.ndarray:
    """Each delivery's ng set: itself, then its ``size − 1`` nearest deliveries (rows 1..n)."""
    n1 = fixed.shape[0]
    near = fixed[1:, 1:] + fixed[1:, 1:].T
    np.fill_diagonal(near, -math.inf)  # itself first
    order = np.argsort(near, axis=1, kind="stable")[:, :size] + 1
    return np.vstack([np.zeros((1, order.shape[1]), dtype=np.int64), order]) if n1 else order


class NgTables:
    """Memory transitions of the ng-route relaxation (Baldacci, Mingozzi, Roberti 2011).

    A backward label at delivery j remembers which of j's ng neighbours its path visits
    (bit p−1 for ``ng[j, p]``; j itself always). Prepending i is forbidden when i is
    remembered; the new label remembers i and what it remembered among i's neighbours.
    Every elementary path passes, so the relaxation keeps every true sortie.
    """

    def __init__(self, fixed: np.ndarray, size: int) -> None:
        n1 = fixed.shape[0]
        n = n1 - 1
        size = max(1, min(size, n))
        self.ng = ng_neighbours(fixed, size)
        self.masks = 1 << (size - 1)
        pos = np.full((n1, n1), -1, dtype=np.int64)
        for p in range(size):
            pos[np.arange(1, n1), self.ng[1:, p]] = p
        self.pos = pos
        m = np.arange(self.masks)[None, None, :]
        ii = np.arange(1, n1)[:, None]
        jj = np.arange(1, n1)[None, :]
        p_ij = pos[jj, ii]  # where i sits in j's set (n × n)
        bit = np.where((p_ij >= 1)[:, :, None], (m >> np.maximum(p_ij - 1, 0)[:, :, None]) & 1, 0)
        self.blocked = (bit == 1) | (ii == jj)[:, :, None]
        trans = np.zeros((n, n, self.masks), dtype=np.int64)
        for r in range(1, size):
            v = self.ng[1:, r][:, None]  # i's r-th neighbour, per i
            p_jv = pos[jj, v]  # where v sits in j's set
            seen = (v == jj)[:, :, None] | (
                (p_jv >= 1)[:, :, None] & (((m >> np.maximum(p_jv - 1, 0)[:, :, None]) & 1) == 1)
            )
            trans |= seen.astype(np.int64) << (r - 1)
        self.trans = trans
        # The same tables indexed [j − 1, memory, i − 1]: the compiled DP's inner loop runs
        # over i for a fixed label (j, memory).
        self.by_label = (np.ascontiguousarray(self.blocked.transpose(1, 2, 0)),
                         np.ascontiguousarray(trans.transpose(1, 2, 0)))

    def feasible(self, path: list[int]) -> bool:
        """Whether a path (first stop first) is ng-feasible, checked from its last stop."""
        mem: set[int] = set()
        for node in reversed(path):
            if node in mem:
                return False
            keep = set(int(v) for v in self.ng[node])
            mem = (mem & keep) | {node}
        return True


# Energy classes of the ng DP's dominance with the battery (a label dominates only labels
# of a higher class: lower energy as well as lower cost).
ENERGY_CLASSES = 32


@njit(cache=True)
def _dp_ng(fixed, per_kg, q_units, step_kg, pi, e_fixed, e_per_kg, pre_fixed, pre_per_kg,
           limit_j, adj_ptr, adj_idx, blocked, trans, f, succ, energy):  # pragma: no cover
    """The ng-route backward DP in place (compiled): labels (level, node, memory).

    ``blocked`` and ``trans`` are indexed [j − 1, memory, i − 1] (``NgTables.by_label``);
    ``energy`` is each state's least path energy (``BatteryTables``). With per_kg ≥ 0 a
    label is not extended when one at a lower level and the same node, with a memory it
    includes, no higher value and (with the battery) a lower energy class exists: each of
    its extensions is then matched by one at no lower cost, level, memory or energy (exact
    dominance: the least reduced cost of every first stop and per unit are unchanged).
    """
    n1 = fixed.shape[0]
    levels = f.shape[0]
    nm = f.shape[2]
    inf = np.inf
    check = limit_j < inf
    prune = per_kg.min() >= 0.0 and e_per_kg.min() >= 0.0
    classes = ENERGY_CLASSES if check else 1
    # Least value at each (node, memory, energy class) over the levels done.
    best = np.full((n1, nm, classes), inf)
    for j in range(1, n1):
        if q_units[j] < levels:
            f[q_units[j], j, 0] = fixed[j, 0] - pi[j - 1]
            energy[q_units[j], j, 0] = e_fixed[j, 0]
    for lev in range(levels):
        load = lev * step_kg
        for j in range(1, n1):
            for m in range(nm):
                v0 = f[lev, j, m]
                if v0 == inf:
                    continue
                e0 = energy[lev, j, m]
                # Without the battery one class, and a label dominates its own class.
                top = 1
                if check:
                    top = min(classes, int(e0 / limit_j * classes))
                if prune:
                    sub = m
                    dominated = False
                    while True:
                        for c in range(top):
                            if best[j, sub, c] <= v0:
                                dominated = True
                                break
                        if dominated or sub == 0:
                            break
                        sub = (sub - 1) & m
                    if dominated:
                        continue
                for a in range(adj_ptr[j], adj_ptr[j + 1]):
                    i = adj_idx[a]
                    tgt = lev + q_units[i]
                    if tgt >= levels or blocked[j - 1, m, i - 1]:
                        continue
                    tm = trans[j - 1, m, i - 1]
                    if check:
                        e = e0 + e_fixed[i, j] + e_per_kg[i, j] * load
                        if pre_fixed[i] + pre_per_kg[i] * tgt * step_kg + e > limit_j:
                            continue
                        if e < energy[tgt, i, tm]:
                            energy[tgt, i, tm] = e
                    v = v0 + fixed[i, j] + per_kg[i, j] * load - pi[i - 1]
                    if v < f[tgt, i, tm]:
                        f[tgt, i, tm] = v
                        succ[tgt, i, tm] = j * nm + m
        for j in range(1, n1):
            for m in range(nm):
                v0 = f[lev, j, m]
                if v0 == inf:
                    continue
                c = 0
                if check:
                    c = int(energy[lev, j, m] / limit_j * classes)
                    if c >= classes:
                        continue  # beyond the battery: it extends to nothing
                if v0 < best[j, m, c]:
                    best[j, m, c] = v0


def _price_ng(fixed, per_kg, q_units, step_kg, cap_units, pi, tables: NgTables,
              columns=COLUMNS_PER_PRICING, battery: BatteryTables | None = None,
              adjacency=None):
    """As ``_price`` over ng-routes: labels (payload level, node, memory); same returns."""
    n1 = fixed.shape[0]
    n = n1 - 1
    levels = cap_units + 1
    nm = tables.masks
    f = np.full((levels, n1, nm), math.inf)
    succ = np.zeros((levels, n1, nm), dtype=np.int64)  # successor · nm + its memory
    args = _kernel_args(fixed, per_kg, q_units, step_kg, pi)
    bat = (battery or BatteryTables.unlimited(n1)).kernel_args
    energy = np.full((levels, n1, nm), math.inf)
    _dp_ng(*args, *bat, *(adjacency or full_adjacency(n1)), *tables.by_label, f, succ, energy)
    best_val, best_at, per_unit = _closing(f, args[0], args[1], args[3], bat[0], bat[1],
                                           bat[4], energy)

    def path_of(j: int) -> list[int]:
        lev, mem = divmod(int(best_at[j]), nm)
        path, node = [], j + 1
        while node != 0 and len(path) <= 4 * n:
            path.append(node)
            code = int(succ[lev, node, mem])
            lev -= int(q_units[node])
            node, mem = divmod(code, nm)
        return path

    out, by_first = _best_columns(best_val, columns, path_of)
    return out, per_unit, by_first


def full_adjacency(n1: int) -> tuple[np.ndarray, np.ndarray]:
    """Every leg between deliveries 1..n1−1, as the DPs' (row pointers, neighbours)."""
    ptr = np.maximum(np.arange(n1 + 1, dtype=np.int64) - 1, 0) * (n1 - 1)
    idx = np.tile(np.arange(1, n1, dtype=np.int64), max(n1 - 1, 0))
    return ptr, idx


def adjacency(fixed: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray]:
    """The legs between each delivery and its ``k`` nearest (by ``fixed`` both ways), in
    both directions, as (row pointers, neighbours): a partial pricing's graph."""
    n1 = fixed.shape[0]
    if k >= n1 - 2:
        return full_adjacency(n1)
    near = fixed[1:, 1:] + fixed[1:, 1:].T
    np.fill_diagonal(near, math.inf)
    pick = np.argpartition(near, k, axis=1)[:, :k]
    keep = np.zeros((n1 - 1, n1 - 1), dtype=bool)
    keep[np.arange(n1 - 1)[:, None], pick] = True
    keep |= keep.T
    np.fill_diagonal(keep, False)
    counts = keep.sum(axis=1)
    ptr = np.zeros(n1 + 1, dtype=np.int64)
    ptr[2:] = np.cumsum(counts)
    idx = (np.nonzero(keep)[1] + 1).astype(np.int64)
    return ptr, idx


def grid_for(n: int, seconds: float, load: float = 1.0) -> int | None:
    """The finest load grid of which a few pricing rounds are expected within ``seconds``;
    ``load``: the fleet's pricing work against one type's over every delivery
    (:func:`pricing_load`)."""
    for grid in sorted(S_PER_DELIVERY_SQ, reverse=True):
        if S_PER_DELIVERY_SQ[grid] * n * n * load <= seconds:
            return grid
    return None


def pricing_load(data: ProblemData) -> float:
    """Σ over types of (deliveries it can carry / deliveries)²: a pricing round's work
    against one type's over every delivery (each type prices its own parcels only)."""
    n = data.num_deliveries
    if n == 0:
        return 1.0
    q = np.asarray(data.payloads_kg, dtype=float)[1:]
    return float(sum((sum(vt.carries(float(x)) for x in q) / n) ** 2
                     for vt in data.vehicle_types))


def lagrangian_term(
    n: int, rc_min: float, rho_per_kg: float, q_total_kg: float, first_sum: float
) -> float:
    """The best of three lower bounds on Σ_s (reduced cost of s)·x_s over every LP solution.

    At most n columns (each costs at least ``rc_min``); each column's reduced cost is at
    least its payload times ``rho_per_kg`` and Σ_s q(s)·x_s = Σ_i q_i; and the columns with
    first stop j have Σ x_s ≤ 1 (they all cover j), so their share is at least
    min(0, their least reduced cost), summed in ``first_sum``. All terms are ≤ 0.
    """
    return max(n * min(rc_min, 0.0), rho_per_kg * q_total_kg, first_sum)


def bound_applies(data: ProblemData) -> bool:
    """Whether the relaxation is a valid one: no sortie limits (the LP has no fleet rows).

    Off paper mode too: the pricing's arc costs are lower bounds on every sortie's
    objective and energy (``ProblemData.objective_lower_arc_costs``), exact in paper mode.
    """
    return not data.sortie_limited


class PricingTable(NamedTuple):
    """One vehicle type's pricing inputs, on the locations it can carry (``nodes``).

    ``lin``: lower-bound load-linear costs and energies on ``nodes`` (rows and columns in
    that order, the depot first); ``q_units``: payloads rounded down to units of ``step``
    kg; ``battery``: :class:`BatteryTables` or None; ``nodes``: the problem's location of
    each row. A parcel heavier than the type's limit is no stop of its sorties, so its
    row would only cost pricing time (a light quad's pricing runs on its parcels alone).
    """

    lin: LinearCosts
    q_units: np.ndarray
    step: float
    battery: BatteryTables | None
    nodes: np.ndarray


def lower_costs(data: ProblemData, t: int, nodes: np.ndarray | None = None) -> LinearCosts:
    """Type ``t``'s lower-bound arc costs (objective and energy) on ``nodes`` (all: None)."""
    vt = data.vehicle_types[t]
    c_fixed, c_kg = data.objective_lower_arc_costs(t)
    e_fixed, e_kg = data.cost.lower_linear(t)
    if nodes is not None:
        ix = np.ix_(nodes, nodes)
        c_fixed, c_kg, e_fixed, e_kg = c_fixed[ix], c_kg[ix], e_fixed[ix], e_kg[ix]
    return LinearCosts(c_fixed, c_kg, e_fixed, e_kg, vt.usable_energy_j, vt.max_payload_kg)


def pricing_tables(data: ProblemData, grid: int, battery: bool = True):
    """Per vehicle type, its :class:`PricingTable`.

    ``battery`` prices with the battery (as :class:`BatteryTables`, a relaxation: it only
    leaves out legs no feasible sortie flies); None when loads cannot be gridded (a zero
    payload would let a path revisit at no load cost).
    """
    q = np.asarray(data.payloads_kg, dtype=float)
    out = []
    for t, vt in enumerate(data.vehicle_types):
        nodes = np.array([0, *(i for i in range(1, q.size) if vt.carries(float(q[i])))],
                         dtype=np.int64)
        lin = lower_costs(data, t, nodes)
        step = vt.max_payload_kg / grid if vt.max_payload_kg > 0 else 1.0
        # Rounded down, never up: every true payload sum is at least its units.
        q_units = np.floor(q[nodes] / step).astype(np.int64)
        if np.any(q_units[1:] < 1):
            return None
        bat = BatteryTables(lin, vt.usable_energy_j * (1 + 1e-9)) if battery else None
        out.append(PricingTable(lin, q_units, step, bat, nodes))
    return out


def price_columns(table: PricingTable, grid: int, pi: np.ndarray, columns: int, adjust=0.0,
                  ng: NgTables | None = None, adj=None):
    """One type's pricing for duals ``pi`` (and arc adjustments of the cuts' duals).

    ``table`` is one entry of :func:`pricing_tables`; ``ng`` the type's ng tables, None for
    2-cycle-free paths; ``adjust`` a scalar or a matrix over every location. Returns
    (columns as (reduced cost, path in the problem's deliveries), least reduced cost per
    load unit, per delivery j the least negative reduced cost of a sortie first stopping
    at j, 0 where there is none or the type cannot carry j). ``adj``: a partial pricing's
    legs on the table's nodes (:func:`adjacency`); its minima are then no bound.
    """
    lin, q_units, step, bat, nodes = table
    by_first = np.zeros(len(pi))
    if nodes.size <= 1:
        return [], 0.0, by_first
    if np.ndim(adjust):
        adjust = adjust[np.ix_(nodes, nodes)]
    fixed = lin.cost_fixed - adjust
    sub_pi = np.asarray(pi, dtype=float)[nodes[1:] - 1]
    if ng is None:
        found, per_unit, first = _price(fixed, lin.cost_per_kg, q_units, step, grid, sub_pi,
                                        columns, battery=bat, adjacency=adj)
    else:
        found, per_unit, first = _price_ng(fixed, lin.cost_per_kg, q_units, step, grid, sub_pi,
                                           ng, columns, battery=bat, adjacency=adj)
    by_first[nodes[1:] - 1] = first
    return [(rc, [int(nodes[i]) for i in path]) for rc, path in found], per_unit, by_first


@dataclass(frozen=True)
class CGOptions:
    """Column generation's options: the relaxation, the cuts and the stop rule.

    Attributes
    ----------
    ng_size
        Size of each delivery's ng set; 1 for 2-cycle-free paths.
    cuts, max_cuts
        Whether rounded capacity cuts are separated when nothing prices below zero, and
        how many at most.
    columns
        Columns each pricing round adds at most (per type).
    max_iterations
        Pricing rounds at most (cut rounds and the pool's trimming included).
    stop_gap
        Stop once the bound is within this share of the master's LP; None: only when no
        column prices below zero (and no cut is violated).
    smoothing
        Wentges' weight α of the stability centre in the priced duals (0: the LP's own).
    covering
        Whether the master covers (Σ x ≥ 1, duals π ≥ 0) rather than partitions: far less
        degenerate, so its duals settle in fewer rounds. The bound stays valid: the
        Lagrangian holds for any duals, and only they come from the master.
    allocate
        Whether the first stability centre shares the first LP's cost among its
        deliveries (``ColumnGeneration._allocation_duals``) and is priced first.
    partial, partial_rounds
        Partial pricing: between exact rounds, up to ``partial_rounds`` rounds (None:
        one per ``DELIVERIES_PER_PARTIAL_ROUND`` deliveries, 1 to 8) price only the legs
        between each delivery and its ``partial`` nearest (much quicker on large
        problems; their columns are true relaxed ones, their minima no bound). ``partial``
        None: off; also off when no type has more than twice that many deliveries.
    trim_pool
        After the first LP, keep only ``KEEP_PER_DELIVERY`` columns a delivery of a large
        starting pool (least reduced cost, and those the LP uses).
    """

    ng_size: int = NG_SIZE
    cuts: bool = True
    max_cuts: int = MAX_CUTS
    columns: int = COLUMNS_PER_PRICING
    max_iterations: int = 200
    stop_gap: float | None = None
    trim_pool: bool = True
    smoothing: float = SMOOTHING
    covering: bool = True
    allocate: bool = True
    partial: int | None = PARTIAL_NEIGHBOURS
    partial_rounds: int | None = None


@dataclass
class CGRun:
    """A run's best Lagrangian bound and its duals, rounds, convergence and columns."""

    bound: float
    duals: np.ndarray | None
    iterations: int
    converged: bool
    # (type, path) of every master column (the starting ones first) and of the priced ones.
    paths: list
    priced: list
    columns: int


def _smoothing_weight(alpha: float, misprices: int) -> float:
    """The stability centre's weight after ``misprices`` mispricings in a row: α, then
    lower by 1 − α each time down to 0 (Pessoa, Sadykov, Uchoa, Vanderbeck 2018), so
    that a round at the LP's own duals always comes and convergence can be proven."""
    return max(0.0, 1.0 - (misprices + 1) * (1.0 - alpha))


def _separation(centre, pi_lp: np.ndarray, mu_lp: np.ndarray, weight: float):
    """Wentges' smoothed duals ``weight``·centre + (1 − weight)·LP (π, and μ ≥ 0 of the
    cuts; cuts newer than the centre had μ = 0 there). Any such π, μ price validly."""
    if centre is None or weight <= 0.0:
        return pi_lp, mu_lp
    c_pi, c_mu = centre
    mu_c = np.zeros_like(mu_lp)
    k = min(len(c_mu), len(mu_lp))
    mu_c[:k] = c_mu[:k]
    return weight * c_pi + (1 - weight) * pi_lp, weight * mu_c + (1 - weight) * mu_lp


class ColumnGeneration:
    """The one column-generation loop: LP master, pricing, Lagrangian bound, cuts.

    Used by :func:`column_generation_bound` (the whole problem, from the search's pool)
    and by ``routing.bounds.sector`` (each sector, and seam windows).
    """

    def __init__(self, data: ProblemData, cols, tables, grid: int, options: CGOptions):
        self.data, self.cols, self.tables, self.grid, self.opt = data, cols, tables, grid, options
        self.n = data.num_deliveries
        self.ng = ([NgTables(tb.lin.cost_fixed, options.ng_size) for tb in tables]
                   if options.ng_size > 1 else None)
        self.scale = float(np.median([c for _, _, c in cols])) if cols else 1.0
        self.part, self.paths = self._master(cols)
        self.member = np.zeros((0, self.n + 1), dtype=bool)  # the cuts' sets, one row each
        self.cut_rhs = np.zeros(0)
        self.priced: list = []
        # Partial pricing's legs per type (None: every round exact).
        k = options.partial
        self.adj = ([adjacency(tb.lin.cost_fixed, k) for tb in tables]
                    if k and any(tb.nodes.size - 1 > 2 * k for tb in tables) else None)
        largest = max((tb.nodes.size - 1 for tb in tables), default=0)
        self.partial_rounds = options.partial_rounds or min(8, max(
            1, round(largest / DELIVERIES_PER_PARTIAL_ROUND)))
        # (seconds, best bound so far, restricted LP) after each exact pricing round.
        self.trace: list[tuple[float, float, float]] = []

    def _master(self, cols) -> tuple[Partition, list]:
        """The LP master over ``cols`` ((type, order, cost)), and each column's (type, path)."""
        part = Partition(self.data, self.scale, allow_unserved=False)
        if self.opt.covering:
            part.h.changeRowsBounds(self.n, np.arange(self.n, dtype=np.int32),
                                    np.ones(self.n), np.full(self.n, highspy.kHighsInf))
        paths: list[tuple[int, list[int]]] = []
        for t, order, c in cols:
            self._unbounded(part.add(t, order, c), part)
            paths.append((t, list(order)))
        return part, paths

    def _unbounded(self, col: int, part: Partition) -> None:
        """Covering: no upper bound on the column (x ≤ 1 would hold duals of its own)."""
        if self.opt.covering:
            part.h.changeColBounds(part.num_slack + col, 0.0, highspy.kHighsInf)

    def _trim(self, pi: np.ndarray) -> None:
        """Keep the columns of least reduced cost and those the LP uses (so the master stays
        feasible); a large pool slows every LP, and pricing brings back any it needs."""
        cols = self.cols
        rc = np.array([c - sum(pi[i - 1] for i in o) for _, o, c in cols])
        keep = set(np.argsort(rc, kind="stable")[: KEEP_PER_DELIVERY * self.n].tolist())
        keep.update(np.flatnonzero(self.part.lp_values() > 1e-9).tolist())
        self.part, self.paths = self._master([cols[k] for k in sorted(keep)])

    def run(self, deadline: float, start_duals: np.ndarray | None = None) -> CGRun:
        """Rounds until the stop rule, or until a round as long as the last of its kind
        would not end by ``deadline``; ``start_duals`` (if given): the first centre.

        Each exact round prices the smoothed duals (``_separation``): any duals give a
        valid Lagrangian bound, and the best over rounds is kept with its duals as the
        centre. A round whose columns are none of them negative at the LP's own duals (a
        mispricing) prices closer to the LP's duals next, on the same LP; only a round
        priced at the LP's duals themselves that finds nothing ends the column generation
        (or separates cuts). Partial rounds (``CGOptions.partial``) price the LP's duals
        on each delivery's nearest legs only: columns, no bound (``_exact_next``).
        """
        opt = self.opt
        best, centre = -math.inf, None
        it, converged, misprices, partial_run = 0, False, 0, 0
        if start_duals is not None:
            # Priced as given first (weight 1, see _smoothing_weight).
            centre, misprices = (np.asarray(start_duals, dtype=float), np.zeros(0)), -1
        trimmed = not opt.trim_pool or len(self.cols) <= KEEP_PER_DELIVERY * self.n
        need_lp, lp_value, took = True, math.inf, {True: 0.0, False: 0.0}
        t0 = time.perf_counter()
        while it < opt.max_iterations:
            exact = self._exact_next(partial_run, took, deadline)
            # Stop before a round that would not end by the deadline (as long as the last).
            if time.perf_counter() + took[exact] > deadline:
                break
            t_it = time.perf_counter()
            if need_lp:
                lp = self.part.solve_lp(max(0.05, deadline - time.perf_counter()))
                if lp is None:
                    break
                lp_value, pi_lp, mu_lp = lp
                # Any μ ≥ 0 gives a valid bound when pricing uses the same μ (module doc).
                mu_lp = np.maximum(mu_lp[: len(self.cut_rhs)], 0.0)
            it += 1
            if not trimmed:
                trimmed = True
                self._trim(pi_lp)
                continue
            if opt.allocate and centre is None:
                # The first centre (not yet priced): the LP's cost shared out among its
                # deliveries. Smoothing towards it moves the degenerate first LP.
                centre = (self._allocation_duals(), np.zeros(0))
            if not exact:
                # At the smoothed duals too: deeper columns than the LP's own duals give.
                w = opt.smoothing if centre is not None else 0.0
                improving = self._price_round(*_separation(centre, pi_lp, mu_lp, w), pi_lp,
                                              mu_lp, partial=True)[1]
                took[False] = time.perf_counter() - t_it
                # Nothing on the nearest legs: the next round is an exact one.
                partial_run, need_lp = (partial_run + 1, True) if improving else (-1, False)
                continue
            partial_run = 0
            weight = _smoothing_weight(opt.smoothing, misprices) if centre is not None else 0.0
            pi, mu = _separation(centre, pi_lp, mu_lp, weight)
            value, improving = self._price_round(pi, mu, pi_lp, mu_lp)
            if value > best:
                best, centre = value, (pi, mu)
            self.trace.append((time.perf_counter() - t0, best, lp_value))
            took[True] = time.perf_counter() - t_it
            # The restricted LP is no higher than a valid bound: it is the LP's optimum.
            done = best >= lp_value - 1e-9 * abs(lp_value)
            if improving == 0 and weight > 0.0 and not done:
                misprices, need_lp = misprices + 1, False
                continue
            misprices, need_lp = 0, True
            if improving == 0 or done:
                if self._cut():
                    continue
                converged = True
                break
            # The LP is at most stop_gap above the bound already held.
            if opt.stop_gap is not None and best >= lp_value - opt.stop_gap * abs(lp_value):
                converged = True
                break
        return CGRun(best, None if centre is None else centre[0], it, converged, self.paths,
                     self.priced, len(self.part.costs))

    def _exact_next(self, partial_run: int, took: dict, deadline: float) -> bool:
        """Whether the next round prices exactly (a bound) rather than partially.

        ``partial_run``: partial rounds since the last exact one (−1: the last found
        nothing); ``took``: the last exact (True) and partial round's seconds. Exact:
        without partial pricing, first (a bound early, and its duration), after
        ``self.partial_rounds`` partial ones, after a fruitless one, and once a partial
        round would leave no time for an exact one (the bound ends on an exact round;
        only near the deadline does the clock decide).
        """
        if self.adj is None or partial_run < 0:
            return True
        if took[True] == 0.0:
            return True  # the first priced round: a bound early, and its duration
        if partial_run >= self.partial_rounds:
            return True
        return time.perf_counter() + took[False] + 1.2 * took[True] > deadline

    def _allocation_duals(self) -> np.ndarray:
        """Duals that share each LP column's cost among its stops by their solo sorties'
        costs (Σ π = the LP's value): near the LP's optimal duals, unlike the restricted
        master's first ones (its columns are the search's plan, a degenerate vertex)."""
        solo = np.full(self.n, math.inf)
        q = np.asarray(self.data.payloads_kg, dtype=float)
        for tb in self.tables:
            nodes, f, k = tb.nodes, tb.lin.cost_fixed, tb.lin.cost_per_kg
            if nodes.size > 1:
                c = f[0, 1:] + k[0, 1:] * q[nodes[1:]] + f[1:, 0]
                solo[nodes[1:] - 1] = np.minimum(solo[nodes[1:] - 1], c)
        solo = np.where(np.isfinite(solo), np.maximum(solo, 0.0), 0.0) + 1e-12
        pi = np.zeros(self.n)
        x = self.part.lp_values()
        for c in np.flatnonzero(x > 1e-9):
            ix = np.asarray(self.part.stops[c]) - 1
            pi[ix] += x[c] * self.part.costs[c] * solo[ix] / solo[ix].sum()
        return pi

    def _price_round(self, pi: np.ndarray, mu: np.ndarray, pi_lp: np.ndarray | None = None,
                     mu_lp: np.ndarray | None = None, partial: bool = False
                     ) -> tuple[float, int]:
        """Price every type at duals (``pi``, ``mu``); add the columns below zero there or
        at the LP's duals (``pi_lp``, ``mu_lp``; the same when None); return (Lagrangian
        bound at ``pi``, ``mu``; columns of negative reduced cost at the LP's duals).
        ``partial``: on the nearest legs only (``self.adj``); the value is then no bound
        (−inf)."""
        n, member = self.n, self.member
        pi_lp = pi if pi_lp is None else pi_lp
        mu_lp = mu if mu_lp is None else mu_lp
        adjust = arc_adjustment(member, mu) if len(self.cut_rhs) else 0.0
        rc_min = 0.0
        rho = 0.0  # least reduced cost per kg of payload over every relaxed sortie
        # Per first stop the least negative reduced cost over every type: the columns of
        # all types first stopping at j still sum to at most 1.
        first = np.zeros(n)
        improving = 0
        tol = 1e-9 * self.scale
        for t, table in enumerate(self.tables):
            found, per_unit, by_first = price_columns(
                table, self.grid, pi, self.opt.columns, adjust,
                None if self.ng is None else self.ng[t], self.adj[t] if partial else None)
            rho = min(rho, per_unit / table.step)
            first = np.minimum(first, by_first)
            for rc, path in found:
                rc_min = min(rc_min, rc)
                if not path:
                    continue
                counts: dict[int, int] = {}
                for i in path:
                    counts[i] = counts.get(i, 0) + 1
                cross = crossings(member, path)
                # The priced (rounded-down) cost is what the relaxation allows.
                cost = rc + float(sum(pi[i - 1] * k for i, k in counts.items())) + float(
                    cross @ mu)
                rc_lp = cost - float(sum(pi_lp[i - 1] * k for i, k in counts.items())) - float(
                    cross @ mu_lp)
                if rc >= -tol and rc_lp >= -tol:
                    continue
                improving += rc_lp < -tol
                self._add_column(t, path, counts, cost, cross)
        if partial:
            return -math.inf, improving
        q_total_kg = float(np.sum(self.data.payloads_kg[1:]))
        # Lagrangian (module doc): valid for these duals whatever the iteration.
        value = float(np.sum(pi)) + float(self.cut_rhs @ mu) + lagrangian_term(
            n, rc_min, rho, q_total_kg, float(first.sum()))
        return value, improving

    def _add_column(self, t: int, path: list[int], counts: dict[int, int], cost: float,
                    cross: np.ndarray) -> None:
        """A priced relaxed column (type ``t``) in the master, with its cut crossings."""
        part, n = self.part, self.n
        stops = tuple(sorted(counts))
        col = part.add(t, stops, cost, coef=[counts[i] for i in stops])
        self._unbounded(col, part)
        for r in np.flatnonzero(cross):
            part.h.changeCoeff(n + int(r), part.num_slack + col, float(cross[r]))
        self.paths.append((t, path))
        self.priced.append((t, tuple(path)))

    def _cut(self) -> bool:
        """Separate rounded capacity cuts on the LP's flows; True when some were added."""
        opt = self.opt
        if not opt.cuts or len(self.cut_rhs) >= opt.max_cuts:
            return False
        q = np.asarray(self.data.payloads_kg, dtype=float)
        cap_kg = max(vt.max_payload_kg for vt in self.data.vehicle_types)
        x = self.part.lp_values()
        flow = edge_flows(self.n + 1, [p for _, p in self.paths], x)
        new = separate(flow, q, cap_kg, opt.max_cuts - len(self.cut_rhs))
        if not new:
            return False
        self.member, self.cut_rhs = _add_cuts(self.part, self.paths, self.member,
                                              self.cut_rhs, new, q, cap_kg)
        return True


def _add_cuts(part: Partition, paths, member, cut_rhs, new, q_kg, cap_kg):
    """Rows of the sets ``new`` in the master, with every column's crossing counts."""
    import highspy

    rows = np.zeros((len(new), member.shape[1]), dtype=bool)
    for k, (members, _) in enumerate(new):
        rows[k, list(members)] = True
    # Every column as depot → path → depot, padded with the depot (0 → 0 crosses nothing).
    width = max(len(p) for _, p in paths) + 2
    nodes = np.zeros((len(paths), width), dtype=np.int64)
    for c, (_, p) in enumerate(paths):
        nodes[c, 1 : len(p) + 1] = p
    inside = rows[:, nodes]
    counts = np.count_nonzero(inside[:, :, 1:] != inside[:, :, :-1], axis=2)
    need = np.array([rhs(q_kg, m, cap_kg) for m, _ in new])
    for k in range(len(new)):
        idx = np.flatnonzero(counts[k])
        part.h.addRow(float(need[k]), highspy.kHighsInf, idx.size,
                      (part.num_slack + idx).astype(np.int32), counts[k, idx].astype(float))
    return np.vstack([member, rows]), np.concatenate([cut_rhs, need])


def column_generation_bound(
    data: ProblemData,
    pool: SortiePool,
    deadline: float,
    max_iterations: int = 200,
    ng_size: int | None = None,
    grid: int = GRID,
    cuts: bool = True,
    max_cuts: int = MAX_CUTS,
    battery: bool = True,
    columns: int | None = None,
) -> BoundOutcome | None:
    """Lower bound on the objective from the LP over relaxed sorties (see module doc).

    Parameters
    ----------
    data, pool
        The problem and the sortie pool whose columns start the master.
    deadline
        ``time.perf_counter()`` value by which the last pricing round ends.
    max_iterations, ng_size, cuts, max_cuts, columns
        As :class:`CGOptions`; ``ng_size`` None: ``NG_SIZE`` up to ``NG_MAX_DELIVERIES``
        deliveries, else 1; ``columns`` None: ``COLUMNS_PER_PRICING``, or one for
        every other delivery on larger problems (each first stop's best column is priced
        anyway, and fewer rounds converge).
    grid
        Load levels per payload limit (loads are rounded down to them).
    battery
        Whether the pricing checks the battery.

    Returns None with sortie limits, or when loads cannot be gridded
    (a zero payload would let a path revisit at no load cost).
    """
    if not bound_applies(data):
        return None
    # The energies priced are lower bounds, so the battery check is a relaxation.
    tables = pricing_tables(data, grid, battery)
    if tables is None:
        return None
    if columns is None:
        columns = max(COLUMNS_PER_PRICING, data.num_deliveries // 2)
    if ng_size is None:
        ng_size = NG_SIZE if data.num_deliveries <= NG_MAX_DELIVERIES else 1
    options = CGOptions(ng_size=ng_size, cuts=cuts, max_cuts=max_cuts, columns=columns,
                        max_iterations=max_iterations)
    out = ColumnGeneration(data, pool.columns(), tables, grid, options).run(deadline)
    if not math.isfinite(out.bound):
        return None
    # Relaxed columns that revisit a delivery are no sortie; the rest may be (their true
    # price and the battery are checked by whoever flies them).
    elementary = {(t, tuple(sorted(p))) for t, p in out.paths if p and len(set(p)) == len(p)}
    return BoundOutcome(out.bound, out.converged, out.iterations, out.columns,
                        tuple(sorted(elementary)))


def warm_up_instance() -> ProblemData:
    """The five-delivery instance ``compile_kernels`` bounds (paper mode, 3 kg limit)."""
    from routing.model.problem_data import VehicleType

    rng = np.random.default_rng(0)
    pts = rng.uniform(0.0, 2000.0, size=(6, 2))
    d = np.sqrt(((pts[:, None] - pts[None]) ** 2).sum(axis=2))
    q = np.concatenate([[0.0], rng.uniform(0.5, 2.0, 5)])
    return ProblemData(d, q, (VehicleType("warm-up", 7.0, 10.0, 3.0, 1e6),))


def compile_kernels() -> BoundOutcome | None:
    """Compile (or load from numba's on-disk cache) every kernel of the bound, now.

    A first compile takes seconds; a process that plans calls this at start (the job
    workers, the Docker build), so that no timed solve pays for it. Runs both pricing DPs
    and the cut separation on a five-delivery instance and returns its ng-route bound.
    """
    data = warm_up_instance()
    pool = SortiePool(data)
    pool.add_many([(i,) for i in range(1, 6)])
    column_generation_bound(data, pool, time.perf_counter() + 60.0, ng_size=1)
    return column_generation_bound(data, pool, time.perf_counter() + 60.0)

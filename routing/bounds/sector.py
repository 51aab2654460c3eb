"""A lower bound for decomposed plans: sector duals, made valid by pricing the whole problem.

Above ``DECOMPOSE_MIN`` deliveries the plan is built sector by sector
(``routing.search.decompose``). The column-generation bound of ``routing.bounds.colgen``
does not fit the budget on the whole problem (pricing is a DP over (load level, node), n²
work a level, and convergence takes tens of rounds), but it does on each sector. So
(``SectorBound``):

1. Each sector's search returns its pool; after the sector searches, column generation
   runs on each sector's sub-problem from its pool's most efficient columns, then on each
   seam's window (``SEAM_SIDE`` deliveries on either side of the cut). A sub-problem's
   duals are distorted near its edges (deliveries there cannot share a sortie across the
   cut), so each delivery takes its dual from the sub-problem in which it lies far from an
   edge: the middle of its sector, or the middle of a seam's window.
2. The blended duals π of the whole problem price the WHOLE problem once (``price``,
   ``lagrangian``): that gives the Lagrangian terms of ``colgen.lagrangian_term`` over every
   relaxed sortie of the whole problem, so ``Σ π + max(...)`` is a valid bound. Sorties
   inside one sub-problem have reduced cost ≥ about 0 (it converged); what the seams still
   give away shows up as negative least reduced costs r_j of deliveries near them. The
   reduced-cost share is also bounded sector by sector (``lagrangian``'s ``groups``), so a
   sector whose column generation was cut by the deadline costs only its own share.

Measured (1,000 deliveries, ``issue11_instance``, sector pools of a 4.4 s search each, load
average 3-4): the sectors' LPs sum to 96.3 % of the plan; sector duals alone priced over
the whole problem give 94.6 % (1,600 levels); blended with seam windows 95.4 % (400 levels
for all pricings: 1,600 gives 95.5 %, at four times the pricing cost). The ten
sub-problems take 8-16 s on that machine under load, about 10-13 s unloaded. ``fits``
enables the bound when its estimate is at most ``SHARES["sector_bound_max"]`` of the budget (1,000
deliveries: 30 s and more), and the sector searches leave it that time: the plan pays up to
0.7 % for a bound of 95-96.5 % at 30 s (``BOUND_IN_PRICINGS``).

Validity. The relaxation is ``routing.bounds.colgen``'s 2-cycle-free one: paths from the depot
back to it whose consecutive stops differ and never go straight back (i → j → i), loads
rounded DOWN to a grid of the payload limit, legs filtered by colgen's battery relaxation.
Every true sortie (elementary, payload ≤ Q, battery feasible) is such a path; its
rounded-down load on each leg is at most the true one, and leg costs are
``fixed + per_kg·load`` with per_kg ≥ 0, so its relaxed cost is at most its true cost
(paper mode and distance: the linear costs are exact, ``linear_costs``).
For ANY dual vector π, Lagrangian duality over the set partitioning LP gives
``LP ≥ Σ π + Σ_s rc_s·x_s`` and ``colgen.lagrangian_term`` bounds the last sum from below
by quantities the pricing computes exactly over every relaxed sortie of the whole problem;
the optimum is ≥ LP. So the bound holds for the duals used, however far from converged
(sub-problems stopped by their deadline, the blend, the seams). Which duals are used
affects only how tight it is. The sub-problems' own bounds are never reported.

Pricing is ``colgen.price_columns`` (compiled), with its battery relaxation (``BatteryTables``:
legs no battery-feasible sortie can fly at their load are left out, a relaxation of the
true sorties as well). Per first stop j, r_j is read off its best column (every first
stop's is returned). At 1,000 deliveries a pricing takes 0.5-1.7 s at 400 levels.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from routing.bounds.colgen import (
    CGOptions,
    ColumnGeneration,
    bound_applies,
    lagrangian_term,
    price_columns,
    pricing_load,
    pricing_tables,
)
from routing.model.budget import SHARES
from routing.model.problem_data import ProblemData

# Load grid of the sector LPs and of the whole-problem pricing (steps of the payload limit).
GRID = 400
# Column generation on a sub-problem stops with its bound this close to its master's LP.
STOP_GAP = 1e-3
KIND = (
    "Lagrangian of column generation per sector and seam window, valid for the whole problem "
    "by pricing it with their duals (relaxed sorties: 2-cycle-free paths, loads rounded down, "
    "battery as a leg filter)"
)


@dataclass(frozen=True)
class SectorDuals:
    """A sector's LP duals (one per delivery of its sub-problem) and the columns priced."""

    duals: np.ndarray
    bound: float
    converged: bool
    iterations: int
    # (type, path) of each priced column, deliveries numbered as in the sub-problem.
    paths: tuple[tuple[int, tuple[int, ...]], ...]


def lagrangian(
    data: ProblemData, tables, grid: int, pi: np.ndarray, columns: int,
    groups: list[list[int]] | None = None,
):
    """The Lagrangian bound for duals ``pi`` over every relaxed sortie, and priced columns.

    Returns ``(bound, found)`` with ``found`` a list of (type, reduced cost, path).
    With ``groups`` (a partition of the deliveries, e.g. the sectors) the reduced-cost
    share is also bounded group by group, so duals that are poor in one group cost only
    that group: the columns whose first stop lies in G number at most |G| (each covers its
    first stop) and carry at most min(Q·|G|, Σq) kg, so their share is at least
    max(Σ_{j∈G} r_j, ρ·min(Q·|G|, Σq)) with ρ the least reduced cost per kg (of any
    column, so also of those starting in G), r_j and ρ the least over every type and Q
    the largest payload limit (the columns of all types starting in G are still at most
    |G|).
    """
    n = data.num_deliveries
    q_total_kg = float(np.sum(data.payloads_kg[1:]))
    rc_min, rho = 0.0, 0.0
    # r_j: per first stop the least (negative) reduced cost over every type.
    r_first = np.zeros(n)
    found = []
    for t, table in enumerate(tables):
        # With groups, every first stop's best column: its reduced cost is r_j.
        cols, per_unit, by_first = price_columns(table, grid, pi, n if groups else columns)
        rho = min(rho, per_unit / table.step)
        r_first = np.minimum(r_first, by_first)
        rc_min = min([rc_min, *(rc for rc, _ in cols)])
        found += [(t, rc, path) for rc, path in cols[:columns]]
    term = lagrangian_term(n, rc_min, rho, q_total_kg, float(r_first.sum()))
    cap_kg = max(vt.max_payload_kg for vt in data.vehicle_types)
    by_group = 0.0
    for g in groups or []:
        ix = np.asarray(g) - 1
        by_group += max(float(r_first[ix].sum()), rho * min(cap_kg * len(g), q_total_kg))
    if groups:
        term = max(term, by_group)
    return float(np.sum(pi)) + term, found


def sector_duals(
    data: ProblemData, columns, deadline: float, grid: int = GRID,
    start_duals: np.ndarray | None = None,
) -> SectorDuals | None:
    """Column generation on one sector's sub-problem from its pool's ``columns``.

    The one engine (``colgen.ColumnGeneration``) with this bound's options: 2-cycle-free
    paths, no cuts, the pool as given, and a stop once the bound is within ``STOP_GAP``
    of the master's LP; ``start_duals``: its first stability centre (a seam window's
    from its sectors'). Returns its best duals (None when the relaxation does not apply
    or no round ran).
    """
    tables = pricing_tables(data, grid) if bound_applies(data) else None
    if tables is None or not columns:
        return None
    options = CGOptions(ng_size=1, cuts=False, columns=COLUMNS_PER_ROUND, stop_gap=STOP_GAP,
                        trim_pool=False)
    out = ColumnGeneration(data, columns, tables, grid, options).run(deadline, start_duals)
    if out.duals is None:
        return None
    return SectorDuals(out.duals, out.bound, out.converged, out.iterations, tuple(out.priced))


# Deliveries on each side of a seam in its window; each delivery's dual comes from the
# sub-problem in which it lies at least half of this from an edge.
SEAM_SIDE = 70
# A seam window's share of the time against a sector of its size (it starts warm; smoke at
# 1,000 deliveries: windows converged in 0.8 s of their 1.1-1.4 s, sectors stopped early).
WINDOW_WEIGHT = 0.5
# Columns a pricing round adds at most (the best of each first stop, best first).
COLUMNS_PER_ROUND = 100
# Pool columns a sub-problem's master starts from.
MASTER_COLUMNS = 3000
# Seconds of one pricing per level per (deliveries)² (compiled DP; loaded 2-core machine:
# 3 s at 1,000 deliveries and 1,600 levels), for the whole-problem pass's estimate.
PRICE_S_PER_UNIT = 2e-9


# The time left to the bound (ten sub-problems' column generation and the whole-problem
# pricing), in whole-problem pricings. Measured at 1,000 deliveries, 30 s, unloaded: with
# 12 (9.6 s) 7 of 10 sub-problems converge and the bound is 94.2 / 95.3 % of the plan
# (seeds 0 / 1); with 16 (12.8 s) all but one converge: 95.5 / 96.5 %.
BOUND_IN_PRICINGS = 16.0


def estimate_pricing_s(n: int, grid: int = GRID) -> float:
    """Expected seconds of one pricing of ``n`` deliveries on ``grid`` load levels."""
    return PRICE_S_PER_UNIT * (grid + 1) * n * n


def estimate_bound_s(n: int, grid: int = GRID) -> float:
    """Expected seconds of the whole bound (sub-problems and the final pricing)."""
    return BOUND_IN_PRICINGS * estimate_pricing_s(n, grid)


def fits(data: ProblemData, time_limit_s: float) -> bool:
    """Whether the bound applies and fits ``SHARES["sector_bound_max"]`` of the budget.

    (5,000 deliveries would take minutes: they keep the capacity bound.)
    """
    n = data.num_deliveries
    return bound_applies(data) and (estimate_bound_s(n) * pricing_load(data)
                                    <= SHARES["sector_bound_max"] * time_limit_s)


@dataclass(frozen=True)
class DecomposedBound:
    """The whole problem's Lagrangian bound from the blended sector and seam duals."""

    bound: float
    sub_problems: int
    converged: int
    iterations: int


class SectorBound:
    """Sector and seam-window column generation, then one pricing of the whole problem.

    ``add`` is called with each sector's pool as the plan's sectors arrive; ``compute``
    then runs column generation on each sector and on each seam's window (the
    ``SEAM_SIDE`` deliveries on either side of it), blends their duals (each delivery's
    from the sub-problem in which it lies far from an edge) and prices the whole problem
    with them, if that pricing's estimate still ends by the deadline. (A background thread
    beside the searches was tried: on a loaded 2-core machine it slowed the plan's search
    by about 1 % of its energy and did not finish.)

    Parameters
    ----------
    data
        The whole problem.
    grid
        Load levels (steps of the payload limit) of every pricing.
    """

    def __init__(self, data: ProblemData, grid: int = GRID) -> None:
        self.data = data
        self.grid = grid
        self.tables = pricing_tables(data, grid) if bound_applies(data) else None
        n = data.num_deliveries
        self.pi = np.zeros(n)
        self.load = pricing_load(data)
        self.global_s = estimate_pricing_s(n, grid) * self.load
        self._cols: dict[int, list] = {}
        self._parts: list[list[int]] = []
        self._stats: list[SectorDuals] = []
        self._value: float | None = None

    def reserve_s(self) -> float:
        """Seconds the sector searches should leave for ``compute`` (0 if it cannot run)."""
        if not self.tables:
            return 0.0
        return estimate_bound_s(self.data.num_deliveries, self.grid) * self.load

    def add(self, k: int, parts: list[list[int]], columns) -> None:
        """Sector ``k`` of ``parts`` (angular order) arrived with its pool's ``columns``.

        ``columns``: (type, order, cost) with the whole problem's delivery numbers.
        """
        self._parts = parts
        self._cols[k] = columns

    def compute(self, deadline: float) -> None:
        """Run the sub-problems and the whole-problem pricing, all ending by ``deadline``."""
        big = len(self._parts)
        if self.tables is None or big == 0 or len(self._cols) < big:
            return
        # Sectors first (a window only helps beside converged sectors); each job gets its
        # share of what is left, less the whole-problem pricing, by its size squared.
        jobs = [(self._sector, k, len(self._parts[k]) ** 2) for k in range(big)]
        if big > 1:
            # A window starts from its sectors' duals and converges in a few rounds: the
            # sectors, which run first, keep more of the time.
            jobs += [(self._window, w, WINDOW_WEIGHT * (2 * SEAM_SIDE) ** 2)
                     for w in range(big)]
        weight = float(sum(j[2] for j in jobs))
        for fn, k, size in jobs:
            now = time.perf_counter()
            fn(k, now + (deadline - now - 1.5 * self.global_s) * size / weight)
            weight -= size
        if time.perf_counter() + 1.5 * self.global_s > deadline:
            return
        value, _ = lagrangian(self.data, self.tables, self.grid, self.pi, 1, self._parts)
        self._value = value if math.isfinite(value) else None

    def _sector(self, k: int, end: float) -> None:
        ids = self._parts[k]
        out = self._solve(ids, self._cols[k], end)
        if out is not None:
            self.pi[np.asarray(ids) - 1] = out.duals

    def _window(self, w: int, end: float) -> None:
        big = len(self._parts)
        a, b = self._parts[w], self._parts[(w + 1) % big]
        side = min(SEAM_SIDE, len(a) // 2, len(b) // 2)
        ids = a[len(a) - side:] + b[:side]
        # Its sectors' duals as the first centre: right away from the seam already.
        out = self._solve(ids, self._cols[w] + self._cols[(w + 1) % big], end,
                          self.pi[np.asarray(ids) - 1].copy())
        # A window stopped early has duals far from its LP's: its sectors' are better.
        if out is not None and out.converged:
            half = side // 2
            keep = np.asarray(ids[half:2 * side - half])
            self.pi[keep - 1] = out.duals[half:2 * side - half]

    def _solve(self, ids: list[int], columns, deadline: float,
               start_duals: np.ndarray | None = None) -> SectorDuals | None:
        """Column generation on the deliveries ``ids`` from the columns inside them
        (``start_duals``: the first stability centre, as ``sector_duals``)."""
        local = {g: i + 1 for i, g in enumerate(ids)}
        cols = [(t, tuple(local[g] for g in order), c) for t, order, c in columns
                if all(g in local for g in order)]
        sub = self.data.subset([0, *ids])
        if len(cols) > MASTER_COLUMNS:
            # The master starts from the pool's most efficient columns (cost against the
            # deliveries' solo sorties); pricing brings any other it needs.
            fixed, per_kg = self.data.objective_lower_arc_costs(0)
            q = np.asarray(sub.payloads_kg, dtype=float)
            ix = np.asarray([0, *ids])
            solo = fixed[0, ix] + per_kg[0, ix] * q + fixed[ix, 0]
            # Solo sorties always (the master must cover every delivery).
            ratio = [c / sum(solo[i] for i in order) if len(order) > 1 else -1.0
                     for _, order, c in cols]
            keep = np.argsort(ratio, kind="stable")[:MASTER_COLUMNS + len(ids)]
            cols = [cols[k] for k in sorted(keep)]
        out = sector_duals(sub, cols, deadline, self.grid, start_duals)
        if out is not None:
            self._stats.append(out)
        return out

    def result(self) -> DecomposedBound | None:
        """The bound, or None if it was not computed (no time, or it does not apply)."""
        if self._value is None:
            return None
        st = self._stats
        return DecomposedBound(self._value, len(st), sum(s.converged for s in st),
                               sum(s.iterations for s in st))

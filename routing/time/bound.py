"""A lower bound for every timed plan: timed sortie costs, or the untimed relaxation.

Up to ``UNTIMED_SOLVE_MAX`` served deliveries the bound first tried is the timed
partitioning bound of ``routing.time.tighten`` (every flyable set at its least energy with
windows, hovering, battery and shift; only the drones' days relaxed), which is at least the
untimed LP and at 50 windowed deliveries about 1 % below the plan where the untimed optimum
is 13 % below. Where it does not finish (or does worse), the untimed relaxation below.

Windows and shifts only add constraints (a sortie must meet its windows, a drone its shift)
and hovering (a forced wait costs energy, never saves any), so every timed plan of a set of
deliveries is also an untimed plan of the same set, at an energy no lower. Any lower bound on
the untimed problem restricted to the served deliveries is therefore a lower bound on the
timed plan's objective: the untimed solver's bound (small sets: its optimum), column
generation started from the timed plan's own sorties (paper mode, up to ``CG_MAX``
deliveries), above that the sector bound of ``routing.bounds.sector`` (paper mode, where
it fits the budget) started from every sortie the timed search priced, or at the least
the capacity bound (any size, instant).

The sector bound's validity does not depend on its starting columns (it is a Lagrangian
bound for whatever duals its sub-problems reach), only its tightness does: the timed
search's priced sorties (window-aware construction, relocations, ruin-and-recreate) are
thousands of multi-stop sets around the plan, where the plan's own sorties and one-stop
sorties alone left every sector's column generation short of convergence at 1,000.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Iterable

import numpy as np

from routing.bounds.capacity import CAPACITY, capacity_bound
from routing.bounds.colgen import KIND as CG_KIND
from routing.bounds.colgen import bound_applies, column_generation_bound, grid_for
from routing.bounds.sector import KIND as SECTOR_KIND
from routing.bounds.sector import SectorBound, estimate_bound_s
from routing.model.budget import SHARES, Budget
from routing.model.problem_data import ProblemData
from routing.search.decompose import sectors
from routing.search.pool import SortiePool
from routing.time.tighten import KIND as TIMED_KIND
from routing.time.tighten import timed_partition_bound
from routing.untimed import CG_MAX, solve_untimed

# Up to this many served deliveries the untimed solver runs for its bound (exact on small
# sets, column generation in paper mode); above, the capacity bound only (instant), since
# that solve would take the heuristic's time for a bound the capacity bound nearly matches.
UNTIMED_SOLVE_MAX = 60
# Below this many seconds left no untimed solve is started.
MIN_SOLVE_S = 0.1
PREFIX = "untimed relaxation (windows and shifts dropped, no hovering): "


def untimed(data: ProblemData, distance_m: np.ndarray | None = None) -> ProblemData:
    """The problem without windows and shifts (optionally with other leg lengths)."""
    types = tuple(dataclasses.replace(vt, shift_s=None) for vt in data.vehicle_types)
    return dataclasses.replace(
        data,
        distance_m=data.distance_m if distance_m is None else distance_m,
        vehicle_types=types,
        earliest_s=np.zeros_like(data.earliest_s),
        latest_s=None,
    )


def needs_time(data: ProblemData, served: int) -> bool:
    """Whether :func:`timed_bound` of ``served`` deliveries spends time (its budget share)."""
    return served <= UNTIMED_SOLVE_MAX or (served <= CG_MAX and data.linear_objective)


# Above this many served deliveries (CP-SAT's exact limit) the timed partitioning bound
# (routing.time.tighten) gets this share of the limit: it enumerates every untimed sortie
# (50 windowed deliveries: 95,000 in 2 s on seed 0, 610,000 in 20 s on seed 2, loaded
# machine), then prices sets in time one by one (12-25 ms a set, a few thousand needed).
TIMED_LP_MIN = 25
TIMED_LP_SHARE = 0.5
# The timed partitioning bound's share of the bound's time (the untimed solve has the rest
# when it does not converge).
TIGHT_SHARE = 0.8
# The sector bound may take at most this share of the timed plan's limit (its estimate,
# ``routing.bounds.sector.estimate_bound_s``, decides whether it runs at all).
SECTOR_SHARE_MAX = 0.45
# Priced sorties handed to the sector bound at most (its masters keep the most efficient
# ``routing.bounds.sector.MASTER_COLUMNS`` a sector; pooling costs a best-order search each).
SECTOR_SEED_MAX = 60_000


# The seeded sector bound's time over ``estimate_bound_s`` (which the untimed solve's sector
# pools meet): 1,000 city deliveries half windowed, load average about 3, from 12,000 priced
# sorties, every sector converged after 41-77 rounds in 48 s against an estimate of 12.8 s;
# cut at about 28 s none but one had, and the bound (48 % of the plan) fell below the
# capacity bound (78 %). So it only runs where it can converge.
SECTOR_SLOWDOWN = 4.0


def sector_applies(data: ProblemData, served: int, limit_s: float) -> bool:
    """Whether the sector bound runs for ``served`` deliveries in a limit of ``limit_s``."""
    return (served > CG_MAX and bound_applies(data)
            and _sector_s(served) <= SECTOR_SHARE_MAX * limit_s)


def _sector_s(served: int) -> float:
    """Expected seconds of the seeded sector bound of ``served`` deliveries."""
    return SECTOR_SLOWDOWN * estimate_bound_s(served)


def reserve_s(data: ProblemData, served: int, limit_s: float) -> float:
    """Seconds the timed search should leave :func:`timed_bound` of ``served`` deliveries
    (``SHARES["timed_bound"]`` of the limit where it solves, the sector bound's estimate
    where that runs, else nothing: the capacity bound is instant)."""
    if sector_applies(data, served, limit_s):
        return _sector_s(served)
    if TIMED_LP_MIN < served <= UNTIMED_SOLVE_MAX:
        return TIMED_LP_SHARE * limit_s
    return SHARES["timed_bound"] * limit_s if needs_time(data, served) else 0.0


def timed_bound(
    data: ProblemData,
    served: Iterable[int],
    deadline: float,
    routes: Iterable[tuple[int, ...]] | None = None,
    priced: Iterable[tuple[int, ...]] = (),
    limit_s: float | None = None,
) -> tuple[float, str]:
    """(lower bound, bound kind) on any timed plan serving exactly ``served``.

    Parameters
    ----------
    data
        The timed problem.
    served
        The deliveries (1-based) the plan flies.
    deadline
        ``time.perf_counter()`` value by which the bound must be known; with too little
        time left only the capacity bound is computed.
    routes
        The plan's sorties' stops (1-based): the column generation's first columns.
    priced
        Further delivery sets (1-based) the search priced: with ``routes``, the sector
        bound's first columns (those with a delivery outside ``served`` are left out).
    limit_s
        The plan's limit: above ``CG_MAX`` deliveries the sector bound runs when its
        estimate fits ``SECTOR_SHARE_MAX`` of it (:func:`sector_applies`).
    """
    keep = sorted(int(i) for i in served)
    if not keep:
        return 0.0, PREFIX + "nothing served"
    sub = untimed(data).subset([0, *keep])
    bound, kind = capacity_bound(sub), CAPACITY
    left = deadline - time.perf_counter()
    # Timed sortie costs first; cut short, its Lagrangian may stay below the untimed
    # optimum, which the rest of the time then tries (the better of the two is kept).
    tight = timed_partition_bound(data, sub, keep, time.perf_counter() + TIGHT_SHARE * left) if (
        len(keep) <= UNTIMED_SOLVE_MAX and left > MIN_SOLVE_S) else None
    if tight is not None and tight.bound > bound:
        bound, kind = tight.bound, TIMED_KIND if tight.converged else (
            TIMED_KIND + ", Lagrangian before convergence")
        if tight.converged:
            return float(bound), kind
    left = deadline - time.perf_counter()
    if len(keep) <= UNTIMED_SOLVE_MAX and left > MIN_SOLVE_S:
        # "exact", not "auto": auto's estimate refuses the proof where it would take more
        # than half of a short budget, though only its bound is wanted here (50 windowed
        # deliveries, 9 s: auto gave the capacity bound, 26 % of the optimum; exact proves
        # the optimum in a few seconds). Should it not finish, its fallback's bound is used.
        res = solve_untimed(sub, "exact", Budget.start(left))
        # A plan leaving some of them out bounds a smaller problem: not this one's bound.
        if res.lower_bound is not None and not res.unserved and res.lower_bound > bound:
            bound, kind = res.lower_bound, res.bound_kind or kind
    elif routes is not None and len(keep) <= CG_MAX and bound_applies(sub) and (
        grid := grid_for(len(keep), left)
    ):
        pos = {j: k + 1 for k, j in enumerate(keep)}
        pool = SortiePool(sub)
        pool.add_many([*(tuple(pos[j] for j in r) for r in routes),
                       *((k,) for k in range(1, len(keep) + 1))])
        lp = column_generation_bound(sub, pool, deadline, grid=grid)
        if lp is not None and lp.bound > bound:
            bound = lp.bound
            kind = CG_KIND if lp.converged else CG_KIND + ", Lagrangian before convergence"
    elif routes is not None and limit_s is not None and sector_applies(sub, len(keep), limit_s):
        got = seeded_sector_bound(sub, keep, [*routes, *priced], deadline)
        if got is not None and got > bound:
            bound, kind = got, SECTOR_KIND
    return float(bound), kind if kind.startswith(TIMED_KIND) else PREFIX + kind


def seeded_sector_bound(sub: ProblemData, keep: list[int], sets: Iterable[tuple[int, ...]],
                        deadline: float, size: int | None = None) -> float | None:
    """The sector bound of an untimed problem from given starting columns.

    Parameters
    ----------
    sub
        The untimed problem of the served deliveries (``keep`` renumbered 1..n).
    keep
        The served deliveries, as numbered in the timed problem.
    sets
        Delivery sets (timed problem's numbering) to start from; every one-stop sortie
        is added, sets with a delivery outside ``keep`` are left out.
    deadline
        ``time.perf_counter()`` value by which it must be known.
    size
        Deliveries a sector (default ``routing.search.decompose.SECTOR_SIZE``).

    Returns
    -------
    float or None
        The bound (valid for any starting columns), or None when it could not finish.
    """
    pos = {j: k + 1 for k, j in enumerate(keep)}
    local = {tuple(sorted(pos[j] for j in s)) for s in sets if s and all(j in pos for j in s)}
    local.update((k,) for k in range(1, len(keep) + 1))
    # Shortest sets first: a cap then drops the longest, whose pooling costs most.
    picked = sorted(local, key=lambda s: (len(s), s))[:SECTOR_SEED_MAX]
    pool = SortiePool(sub)
    pool.add_many(picked)
    parts = sectors(sub, size)
    where = {i: k for k, p in enumerate(parts) for i in p}
    by_sector: list[list] = [[] for _ in parts]
    # Each column goes to the sector of its first stop: a seam's window (two sectors'
    # columns) then also gets the columns crossing it.
    for col in pool.columns():
        by_sector[where[col[1][0]]].append(col)
    lp = SectorBound(sub)
    for k, cols in enumerate(by_sector):
        lp.add(k, parts, cols)
    lp.compute(deadline)
    got = lp.result()
    return None if got is None else got.bound


__all__ = ["PREFIX", "needs_time", "reserve_s", "sector_applies", "seeded_sector_bound",
           "timed_bound", "untimed"]

"""Large instances: sectors around the depot, each planned on its own, then stitched.

Sorties leave the depot and come back, so deliveries in one wedge around the depot rarely
share a sortie with deliveries in another. The deliveries are sorted by bearing from the
depot (``track_deg[0, j]`` when the problem has coordinates, else the bearing in a
two-dimensional classical scaling of the distance matrix) and cut into wedges of about
``SECTOR_SIZE`` deliveries. Each wedge is a sub-problem (``ProblemData.subset``) solved by
``routing.search.pool_search`` through ``map_fn`` (default: the built-in ``map``, in process; the
service can pass an executor's map to run them elsewhere, e.g. Dask). A final pass
re-plans unions of nearby sorties across the seams.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from routing.model.budget import Budget
from routing.model.problem_data import ProblemData
from routing.model.result import Sortie

if TYPE_CHECKING:
    from routing.bounds.sector import SectorBound

SECTOR_SIZE = 200
# Seconds the seams' re-planning keeps after a bound's computation.
SEAM_MIN_S = 0.5
# The seams' pool over the whole problem needs its load-linear leg costs: off paper mode
# two Eq. 35 energies per arc, about 30 s and several GB at 5,000 deliveries (smoke run,
# loaded 2-core machine), seconds per delivery². The seams are skipped when that does not
# fit before the deadline (the wedges' plans are kept as they are, each sortie in its
# wedge's best order).
SEAM_POOL_S_PER_DELIVERY2 = 1.2e-6
# Above this many deliveries solve() decomposes (energy objective; see whole_distance).
DECOMPOSE_MIN = 400
# The distance objective is planned whole up to this many deliveries: its reference is
# PyVRP alone on the whole problem, which the pool search's lead then is (sectors cut
# capacity-bound routes that PyVRP would join across wedges).
WHOLE_DISTANCE_MAX = 1000


def whole_distance(data: ProblemData) -> bool:
    """Whether a distance plan is searched whole even above ``DECOMPOSE_MIN`` deliveries."""
    return data.length_objective and data.num_deliveries <= WHOLE_DISTANCE_MAX


def bearings_deg(data: ProblemData) -> np.ndarray:
    """Bearing of each delivery from the depot (degrees), length n."""
    if data.track_deg is not None:
        return np.asarray(data.track_deg[0, 1:], dtype=float)
    from scipy.sparse.linalg import eigsh

    d2 = np.asarray(data.distance_m, dtype=float)
    d2 = 0.5 * (d2 + d2.T) ** 2
    n1 = d2.shape[0]
    # Double centring (classical scaling), then the two leading eigenvectors.
    row = d2.mean(axis=1, keepdims=True)
    b = -0.5 * (d2 - row - row.T + d2.mean())
    vals, vecs = eigsh(b, k=2, which="LA") if n1 > 3 else np.linalg.eigh(b)
    order = np.argsort(vals)[::-1][:2]
    xy = vecs[:, order] * np.sqrt(np.maximum(vals[order], 0.0))
    rel = xy[1:] - xy[0]
    return np.degrees(np.arctan2(rel[:, 0], rel[:, 1])) % 360.0


def sectors(data: ProblemData, size: int | None = None) -> list[list[int]]:
    """Deliveries (1..n) cut into wedges of about ``size`` (default ``SECTOR_SIZE``)."""
    n = data.num_deliveries
    size = SECTOR_SIZE if size is None else size
    k = max(1, round(n / size))
    ang = bearings_deg(data)
    order = np.lexsort((np.arange(n), ang)) + 1
    # Start the cut at the widest angular gap, so no wedge straddles a dense direction.
    gaps = np.diff(np.append(np.sort(ang), np.sort(ang)[0] + 360.0))
    shift = (int(np.argmax(gaps)) + 1) % n
    order = np.roll(order, -shift)
    return [list(map(int, part)) for part in np.array_split(order, k)]


@dataclass(frozen=True)
class SectorTask:
    """One wedge to plan: the sub-problem, its wall-clock budget, whether to return its pool."""

    data: ProblemData
    time_limit_s: float
    seed: int
    columns: bool = False
    deterministic: bool = False


@dataclass(frozen=True)
class SectorPlan:
    """A wedge's plan, its unserved deliveries and (if asked) its pool's columns.

    Delivery numbers are the wedge's sub-problem's; columns are (type, order, cost).
    """

    routes: list[tuple[int, tuple[int, ...]]]
    unserved: tuple[int, ...]
    columns: list[tuple[int, tuple[int, ...], float]]
    # What ended the wedge's search ("time limit" when its clock cut it).
    stop_reason: str = "work limit"


def plan_sector(task: SectorTask) -> SectorPlan:
    """Plan one wedge (module-level so an executor can pickle it)."""
    from routing.search.pool_search import pool_search

    # The wedge's share is its hard cap; a deterministic wedge's work is sized for a part
    # of it (Budget.work_s).
    budget = Budget.start(task.time_limit_s, task.deterministic)
    out = pool_search(task.data, budget.deadline, budget.work_s(), task.seed,
                      deterministic=task.deterministic)
    routes = [(s.vehicle_type, s.stops) for s in out.sorties]
    return SectorPlan(routes, out.unserved, out.pool.columns() if task.columns else [],
                      out.stop_reason)


# A deterministic run's seam passes: at most this many cycles of the union neighbourhoods
# (a work limit; the other runs stop by the clock or when a cycle no longer improves).
SEAM_CYCLES_DETERMINISTIC = 2


def _seams(pool, routes, deadline: float, deterministic: bool = False):
    """Seams, then the whole plan: one union neighbourhood after another while time is
    left and a full cycle of them still improves (a deterministic run: at most
    ``SEAM_CYCLES_DETERMINISTIC`` cycles); each sortie in its pooled order. Returns the
    routes and whether the clock ended the passes."""
    from routing.search.neighbourhood import improve_by_unions
    from routing.search.pool_search import UNIONS

    cost = _total(pool, routes)
    idle = 0
    k = 0
    passes = SEAM_CYCLES_DETERMINISTIC * len(UNIONS) if deterministic else math.inf
    while idle < len(UNIONS) and k < passes:
        if time.perf_counter() >= deadline - 0.2:
            return [(t, pool.order(t, s) or s) for t, s in routes], True
        nb, rot, size = UNIONS[k % len(UNIONS)]
        routes = improve_by_unions(pool, routes, nb, size, rot, deadline - 0.1)
        new = _total(pool, routes)
        idle = 0 if new < cost * (1 - 1e-9) else idle + 1
        cost = new
        k += 1
    return [(t, pool.order(t, s) or s) for t, s in routes], time.perf_counter() >= deadline - 0.1


def seam_pool_s(data: ProblemData) -> float:
    """Seconds the seams' whole-problem pool is estimated to take to build (its leg
    costs; ``SEAM_POOL_S_PER_DELIVERY2``), 0 when they are already known (paper mode)."""
    if data.cost.is_linear:
        return 0.0
    return SEAM_POOL_S_PER_DELIVERY2 * data.num_deliveries**2


def _total(pool, routes) -> float:
    return float(sum(pool.cost(t, s) or math.inf for t, s in routes))


@dataclass
class DecomposedOutcome:
    """The stitched plan, what ended it, and the sectors used."""

    sorties: list[Sortie]
    unserved: tuple[int, ...]
    stop_reason: str
    detail: str


def solve_by_sectors(
    data: ProblemData,
    deadline: float,
    time_limit_s: float,
    seed: int = 0,
    map_fn: Callable[[Callable, Iterable], Iterable] | None = None,
    parallel: int = 1,
    bound: SectorBound | None = None,
    deterministic: bool = False,
) -> DecomposedOutcome:
    """Plan ``data`` wedge by wedge, then re-plan across the seams until ``deadline``.

    Parameters
    ----------
    data
        The problem (sortie limits are not split between wedges: use the whole method).
    deadline
        ``time.perf_counter()`` value by which the plan must be complete.
    time_limit_s
        The caller's budget.
    seed
        Seed of every wedge's search.
    map_fn
        ``map``-like callable running ``plan_sector`` over the tasks; default in process.
    parallel
        How many wedges ``map_fn`` runs at once (sets each wedge's share of the budget).
    bound
        A lower bound to build from the wedges' pools (``routing.bounds.sector``): given
        each wedge's columns as it arrives, computed after the wedges (they leave it its
        ``reserve_s``), before the seams' re-planning, which gets what it leaves.
    deterministic
        Each wedge's share from ``time_limit_s``, not from the clock, and every wedge's
        search bounded by work (``pool_search``).
    """
    from routing.search.pool import SortiePool

    parts = sectors(data)
    waves = math.ceil(len(parts) / max(1, parallel))
    # Wedges get 80 % of what is left (less the bound's reserve); the bound and the seams
    # get the rest.
    reserve = bound.reserve_s() if bound is not None else 0.0
    left_s = time_limit_s if deterministic else deadline - time.perf_counter()
    # At least a construction's worth each; never a fixed half second, which past the
    # deadline would add half a second a wave.
    each = max(0.01, 0.8 * (left_s - reserve) / waves)
    tasks = [SectorTask(data.subset([0, *p]), each, seed, bound is not None, deterministic)
             for p in parts]
    runner = map_fn or map
    routes: list[tuple[int, tuple[int, ...]]] = []
    unserved: list[int] = []
    plans: list[SectorPlan] = []
    for k, (p, plan) in enumerate(zip(parts, runner(plan_sector, tasks), strict=True)):
        plans.append(plan)
        routes += [(t, tuple(p[i - 1] for i in stops)) for t, stops in plan.routes]
        unserved += [p[i - 1] for i in plan.unserved]
        if bound is not None:
            bound.add(k, parts, [(t, tuple(p[i - 1] for i in o), c) for t, o, c in plan.columns])
    if bound is not None:
        bound.compute(deadline - SEAM_MIN_S)
    cut = any(p.stop_reason == "time limit" for p in plans)
    if time.perf_counter() + seam_pool_s(data) + SEAM_MIN_S < deadline:
        pool = SortiePool(data)
        pool.add_many([s for _, s in routes])
        routes, late = _seams(pool, routes, deadline, deterministic)
    else:
        late = True  # no time for the seams' pool: the clock ended the plan
    stop = "time limit" if cut or late else "work limit"
    detail = (
        f"{len(parts)} sectors around the depot of about {len(data.payloads_kg) // len(parts)} "
        "deliveries, each by "
        f"the sortie pool and set partitioning ({each:.1f} s each), then exact re-planning "
        "of nearby sorties' unions across the seams"
    )
    return DecomposedOutcome(
        [Sortie(t, s) for t, s in routes], tuple(sorted(unserved)), stop, detail
    )

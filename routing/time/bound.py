"""A lower bound for every timed plan: the untimed relaxation of the deliveries it serves.

Windows and shifts only add constraints (a sortie must meet its windows, a drone its shift)
and hovering (a forced wait costs energy, never saves any), so every timed plan of a set of
deliveries is also an untimed plan of the same set, at an energy no lower. Any lower bound on
the untimed problem restricted to the served deliveries is therefore a lower bound on the
timed plan's objective: the untimed solver's bound (small sets: its optimum), column
generation started from the timed plan's own sorties (paper mode, up to ``CG_MAX``
deliveries), or at the least the capacity bound (any size, instant).
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Iterable

import numpy as np

from routing.bounds.capacity import CAPACITY, capacity_bound
from routing.bounds.colgen import KIND as CG_KIND
from routing.bounds.colgen import bound_applies, column_generation_bound, grid_for
from routing.model.budget import Budget
from routing.model.problem_data import ProblemData
from routing.search.pool import SortiePool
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


def timed_bound(
    data: ProblemData,
    served: Iterable[int],
    deadline: float,
    routes: Iterable[tuple[int, ...]] | None = None,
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
    """
    keep = sorted(int(i) for i in served)
    if not keep:
        return 0.0, PREFIX + "nothing served"
    sub = untimed(data).subset([0, *keep])
    bound, kind = capacity_bound(sub), CAPACITY
    left = deadline - time.perf_counter()
    if len(keep) <= UNTIMED_SOLVE_MAX and left > MIN_SOLVE_S:
        res = solve_untimed(sub, "auto", Budget.start(left))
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
    return float(bound), PREFIX + kind


__all__ = ["PREFIX", "needs_time", "timed_bound", "untimed"]

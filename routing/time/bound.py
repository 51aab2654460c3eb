"""A lower bound for every timed plan: the untimed relaxation of the deliveries it serves.

Windows and shifts only add constraints (a sortie must meet its windows, a drone its shift)
and hovering (a forced wait costs energy, never saves any), so every timed plan of a set of
deliveries is also an untimed plan of the same set, at an energy no lower. Any lower bound on
the untimed problem restricted to the served deliveries is therefore a lower bound on the
timed plan's objective: the untimed exact method's optimum (small sets), its column
generation or sector bounds, or at the least the capacity bound (any size, instant).
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Iterable

import numpy as np

from routing.bounds.capacity import CAPACITY, capacity_bound
from routing.model.budget import Budget
from routing.model.problem_data import ProblemData
from routing.untimed import solve_untimed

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


def timed_bound(data: ProblemData, served: Iterable[int], deadline: float) -> tuple[float, str]:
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
    return float(bound), PREFIX + kind


__all__ = ["PREFIX", "timed_bound", "untimed"]

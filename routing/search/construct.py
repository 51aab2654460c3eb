"""A fast constructive plan: a feasible start that never depends on the search finding one.

On large instances (hundreds of deliveries, many sortie slots) the routing solver's own
first-solution strategies can take longer than a short time limit allows. This greedy
construction needs only the distance matrix and is always feasible when every delivery's
solo sortie is: each sortie is seeded with the farthest delivery still unserved (it has to
be flown to anyway), then grows by the nearest unserved delivery while the payload and the
battery allow, each candidate order priced by the cost model (``data.cost``).
"""

from __future__ import annotations

import time

import numpy as np

from routing.model.problem_data import ProblemData
from routing.model.result import Sortie


def _cheapest_feasible(
    data: ProblemData, stops: list[int], types: list[int]
) -> tuple[int, list[int]] | None:
    """(type, order) of the cheapest vehicle type that can fly ``stops``, or None.

    Two orders are tried, as added and reversed: the mass weighting makes a tour's
    direction matter, and a cheaper direction may also be the one within battery.
    """
    best: tuple[float, int, list[int]] | None = None
    for t in types:
        for order in (stops, stops[::-1]):
            if not data.can_fly(t, order):
                continue
            cost = data.sortie_cost(t, order)
            if best is None or cost < best[0]:
                best = (cost, t, list(order))
    return None if best is None else (best[1], best[2])


def greedy_sorties(data: ProblemData, deadline: float | None = None) -> list[Sortie]:
    """Feasible sorties covering every delivery that some drone type can fly solo.

    Parameters
    ----------
    data
        The problem (sortie limits are not considered; the caller enforces them).
    deadline
        ``time.perf_counter()`` value after which the remaining deliveries are flown as
        solo sorties, so the call returns promptly whatever the size.

    Returns
    -------
    list of Sortie
        Deterministic for the same input. Deliveries no type can fly alone are left out.
    """
    d = data.distance_m
    n = data.num_deliveries
    types = list(range(len(data.vehicle_types)))
    unserved = np.ones(n + 1, dtype=bool)
    unserved[0] = False
    # Farthest first: ties broken by index, so the plan is the same for the same input.
    order = sorted(range(1, n + 1), key=lambda i: (-float(d[0, i]), i))
    sorties: list[Sortie] = []
    for seed in order:
        if not unserved[seed]:
            continue
        unserved[seed] = False
        start = _cheapest_feasible(data, [seed], types)
        if start is None:
            continue  # no drone can fly it alone: solve() reports it as unserved
        vtype, stops = start
        while deadline is None or time.perf_counter() < deadline:
            candidates = np.flatnonzero(unserved)
            if candidates.size == 0:
                break
            last = stops[-1]
            nearest = candidates[np.argsort(d[last, candidates], kind="stable")[:8]]
            grown = None
            for c in nearest:
                trial = _cheapest_feasible(data, [*stops, int(c)], types)
                if trial is not None:
                    grown, chosen = trial, int(c)
                    break
            if grown is None:
                break
            vtype, stops = grown
            unserved[chosen] = False
        sorties.append(Sortie(vtype, tuple(stops)))
    return sorties

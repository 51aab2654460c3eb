"""Window-aware construction: sorties whose stops can all be met in time, without hovering.

The timed heuristic (``routing.time.timed``) starts from a plan of the untimed search, which
groups deliveries by space alone. Handing such sorties to the scheduling repair splits every
one that misses a window into a singleton per stop it cannot keep, which at 1,000
deliveries with windows on half left almost one delivery per sortie. Here instead:

1. **Peel.** Each sortie keeps the largest part of its stops that one take-off time meets
   with no hovering: its stops in the given order or ordered by window, and while it cannot,
   the stop whose removal leaves the cheapest flyable rest is taken out (waiting then happens
   on the ground before take-off, where it costs nothing).
2. **Insert.** Each stop taken out (tightest window first) goes to the cheapest position,
   by the objective with its waits, of a sortie holding one of its nearest deliveries, where
   the sortie stays flyable (payload, battery with waits, windows, shift), or else alone in
   a new sortie that later stops may join.
3. **Merge.** Sorties of few stops are merged with a neighbouring sortie when the merged
   one (either order, or ordered by window) is flyable and costs less than the two.

Every step prices a sortie by :func:`routing.time.schedule.sortie_profile` (the one cost
model with the waits), so the sorties returned are each flyable; the fleet's day (drones,
swaps, shifts) is left to the scheduling repair, which rarely needs to split them.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from routing.model.problem_data import ProblemData
from routing.model.result import Sortie
from routing.time.schedule import (
    SortieProfile,
    profile_fits,
    sortie_objective,
    sortie_profile,
    window_orders,
)

# A stop taken out is offered to the sorties of this many of its nearest deliveries.
INSERT_NEIGHBOURS = 12
# Sorties of at most this many stops are offered for a merge.
MERGE_MAX_STOPS = 3


@dataclass
class TimedBuild:
    """What :func:`window_aware_sorties` did (for the plan's method note)."""

    peeled: int = 0
    inserted_alone: int = 0
    merged: int = 0
    stopped: bool = False
    notes: list[str] = field(default_factory=list)

    def detail(self) -> str:
        """One line for the method note."""
        out = (f"window-aware construction: {self.peeled} stops taken out of sorties that "
               f"missed a window or hovered, {self.inserted_alone} of them flown alone, "
               f"{self.merged} merges")
        return out + (" (stopped by the deadline)" if self.stopped else "")


class _Prices:
    """Sortie profiles by (type, stops), remembered (the caller's memo is shared)."""

    def __init__(self, data: ProblemData, memo: dict) -> None:
        self.data, self.memo = data, memo

    def profile(self, t: int, stops: tuple[int, ...]) -> SortieProfile:
        key = (t, stops)
        if key not in self.memo:
            self.memo[key] = sortie_profile(self.data, t, stops)
        return self.memo[key]

    def ok(self, t: int, stops: tuple[int, ...]) -> bool:
        """Flyable with no hovering for a window."""
        p = self.profile(t, stops)
        return p.wait_energy_j <= 0.0 and profile_fits(self.data, p)

    def objective(self, t: int, stops: tuple[int, ...]) -> float:
        return sortie_objective(self.data, self.profile(t, stops)) if stops else 0.0

    def carries(self, t: int, stops) -> bool:
        q = self.data.payloads_kg
        return self.data.vehicle_types[t].carries(float(sum(q[s] for s in stops)))


def _best_order(pr: _Prices, t: int, stops: tuple[int, ...]) -> tuple[int, ...] | None:
    """The cheapest of :func:`~routing.time.schedule.window_orders` that is flyable
    without hovering, or None."""
    ok = [o for o in window_orders(pr.data, stops) if pr.ok(t, o)]
    return min(ok, key=lambda o: (pr.objective(t, o), o)) if ok else None


def _peel(pr: _Prices, t: int, stops: tuple[int, ...]) -> tuple[tuple[int, ...], list[int]]:
    """(kept stops in a flyable order, stops taken out); see the module doc, step 1."""
    out: list[int] = []
    while stops:
        order = _best_order(pr, t, stops)
        if order is not None:
            return order, out
        if len(stops) == 1:
            return (), [*out, stops[0]]
        best = None  # (still not flyable, objective of the rest, stop removed)
        for s in stops:
            rest = tuple(x for x in stops if x != s)
            order = _best_order(pr, t, rest)
            key = (order is None, pr.objective(t, order if order else rest), s)
            if best is None or key < best:
                best = key
        stops = tuple(x for x in stops if x != best[2])
        out.append(best[2])
    return (), out


def _nearest(data: ProblemData, k: int) -> np.ndarray:
    """Row j: delivery j's ``k`` nearest other deliveries (1-based; row 0 unused)."""
    d = np.asarray(data.distance_m[1:, 1:], dtype=float).copy()
    np.fill_diagonal(d, np.inf)
    k = max(0, min(k, d.shape[0] - 1))
    near = np.argsort(d, axis=1, kind="stable")[:, :k] + 1
    return np.vstack([np.zeros((1, k), dtype=int), near])


def _solo_type(data: ProblemData, j: int) -> int:
    """The first type that carries ``j`` (0 if none: the repair then reports it)."""
    q = float(data.payloads_kg[j])
    return next((t for t, vt in enumerate(data.vehicle_types) if vt.carries(q)), 0)


def _insert(pr: _Prices, sorties: list[Sortie | None], where: dict[int, int],
            near: np.ndarray, j: int) -> bool:
    """Put ``j`` at its cheapest flyable position (step 2); True when it flies alone."""
    data = pr.data
    best = None  # (delta, sortie index or -1, Sortie)
    for t, vt in enumerate(data.vehicle_types):
        if vt.carries(float(data.payloads_kg[j])) and profile_fits(data, pr.profile(t, (j,))):
            cand = (pr.objective(t, (j,)), -1, Sortie(t, (j,)))
            best = cand if best is None or cand[0] < best[0] else best
    for k in dict.fromkeys(where[int(x)] for x in near[j] if int(x) in where):
        s = sorties[k]
        if s is None or not pr.carries(s.vehicle_type, (*s.stops, j)):
            continue
        old = pr.objective(s.vehicle_type, s.stops)
        for pos in range(len(s.stops) + 1):
            stops = (*s.stops[:pos], j, *s.stops[pos:])
            if pr.ok(s.vehicle_type, stops):
                delta = pr.objective(s.vehicle_type, stops) - old
                if best is None or delta < best[0]:
                    best = (delta, k, Sortie(s.vehicle_type, stops))
    if best is None:
        # Flyable only with hovering, or not at all: alone, for the repair to place or report.
        sorties.append(Sortie(_solo_type(data, j), (j,)))
        where[j] = len(sorties) - 1
        return True
    if best[1] < 0:
        sorties.append(best[2])
        where[j] = len(sorties) - 1
        return True
    sorties[best[1]] = best[2]
    where[j] = best[1]
    return False


def _small_near(pr: _Prices, sorties: list[Sortie | None], a: int) -> list[int]:
    """The other small sorties (at most ``MERGE_MAX_STOPS`` stops) nearest to sortie ``a``
    by their first stops: the stops flown alone are sparse, rarely each other's nearest
    deliveries, yet often the best partners (near in space and in time)."""
    d = pr.data.distance_m
    first = sorties[a].stops[0]
    small = [k for k, s in enumerate(sorties)
             if k != a and s is not None and len(s.stops) <= MERGE_MAX_STOPS]
    small.sort(key=lambda k: (float(d[first, sorties[k].stops[0]]), k))
    return small[:INSERT_NEIGHBOURS]


def _merge(pr: _Prices, sorties: list[Sortie | None], where: dict[int, int],
           near: np.ndarray, a: int) -> bool:
    """Merge sortie ``a`` into the neighbouring sortie where that saves most (step 3)."""
    sa = sorties[a]
    if sa is None or len(sa.stops) > MERGE_MAX_STOPS:
        return False
    t = sa.vehicle_type
    own = pr.objective(t, sa.stops)
    best = None  # (saving, other index, merged stops)
    others = dict.fromkeys([*(where[int(x)] for j in sa.stops for x in near[j]
                              if int(x) in where), *_small_near(pr, sorties, a)])
    for b in others:
        sb = sorties[b]
        if b == a or sb is None or sb.vehicle_type != t or not pr.carries(t, sa.stops + sb.stops):
            continue
        merged = window_orders(pr.data, sb.stops + sa.stops)
        for stops in dict.fromkeys([*merged, sa.stops + sb.stops]):
            if pr.ok(t, stops):
                saving = own + pr.objective(t, sb.stops) - pr.objective(t, stops)
                if saving > 0 and (best is None or (saving, -b) > best[:2]):
                    best = (saving, -b, stops)
    if best is None:
        return False
    b = -best[1]
    sorties[a], sorties[b] = None, Sortie(t, best[2])
    where.update({j: b for j in best[2]})
    return True


def window_aware_sorties(
    data: ProblemData, sorties: list[Sortie], deadline: float, memo: dict | None = None
) -> tuple[list[Sortie], TimedBuild]:
    """Re-shape ``sorties`` so that each meets its windows without hovering (module doc).

    Parameters
    ----------
    data
        The timed problem.
    sorties
        A plan's sorties (e.g. of the untimed search); every delivery in them is kept.
    deadline
        ``time.perf_counter()`` value: past it, the stops not yet inserted each fly alone
        (still a complete plan) and merging stops.
    memo
        Optional memo of profiles by (type, stops), shared with the caller's local search.

    Returns
    -------
    (sorties, what was done)
        The same deliveries, each exactly once.
    """
    pr = _Prices(data, {} if memo is None else memo)
    build = TimedBuild()
    work: list[Sortie | None] = []
    loose: list[int] = []
    for s in sorties:
        kept, out = _peel(pr, s.vehicle_type, tuple(int(x) for x in s.stops))
        if kept:
            work.append(Sortie(s.vehicle_type, kept))
        loose += out
    build.peeled = len(loose)
    where = {j: k for k, s in enumerate(work) if s is not None for j in s.stops}
    near = _nearest(data, INSERT_NEIGHBOURS)
    # Tightest windows first: they have the fewest places; then by delivery for determinism.
    for j in sorted(loose, key=lambda i: (-data.priority[i], data.latest_s[i] - data.earliest_s[i],
                                          i)):
        if time.perf_counter() > deadline:
            build.stopped = True
            work += [Sortie(_solo_type(data, i), (i,)) for i in loose if i not in where]
            break
        build.inserted_alone += _insert(pr, work, where, near, j)
    # Merging until nothing merges (each merge removes a sortie: at most as many passes).
    merged = True
    while merged and not build.stopped:
        merged = False
        for a in range(len(work)):
            if time.perf_counter() > deadline:
                build.stopped = True
                break
            if _merge(pr, work, where, near, a):
                build.merged += 1
                merged = True
    return [s for s in work if s is not None], build


__all__ = ["TimedBuild", "window_aware_sorties"]

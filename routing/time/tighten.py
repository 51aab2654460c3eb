"""A timed bound: set partitioning over every flyable sortie at its least timed energy.

Every sortie of a timed plan flies one delivery set in one order at one take-off; its
energy (with its waits) is at least the least energy of that set over every order and
take-off that meets the windows, the battery with its hovering and the shift
(``routing.time.timed.sortie_options`` gives the Pareto-best orders of a set, hence that
least energy). Relaxing how one drone's sorties follow each other (swaps, its day), a timed
plan serving the deliveries ``keep`` is a partition of ``keep`` into such sets, so the set
partitioning LP over every set, each at a cost no higher than its least timed energy, is a
lower bound on every timed plan serving exactly ``keep``.

The sets come from the untimed enumeration (``routing.untimed``'s, every sortie that payload
and battery allow: a timed sortie is one of them) with their untimed energies, which are
lower bounds of the timed ones (the same flight, no hovering, any order). Pricing every set
in time would take minutes at 50 deliveries, so costs are tightened lazily: the LP is
solved, the sets of least reduced cost still at their untimed cost are priced in time
(a set that no order can fly leaves the LP), and the LP is solved again. Every LP on the
way is a valid bound (each cost is a lower bound of its set's); when no set at its
untimed cost has a negative reduced cost, it is the LP over the timed costs themselves.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from routing.model.problem_data import ProblemData

KIND = (
    "set partitioning LP over every flyable sortie at its least energy with windows, "
    "hovering, battery and shift (drones' days relaxed), timed costs priced lazily"
)
# Sets priced in time per LP round at most (least reduced cost first).
PRICE_PER_ROUND = 200
# Above this many stops a set keeps its untimed cost (still a lower bound): the timed
# pricing of a set enumerates its orders.
PRICE_MAX_STOPS = 8
# A set at its untimed cost is priced in time while its reduced cost is at most this share
# of the typical sortie cost (the LP's own sets have 0: they are priced first).
RC_TOL = 1e-9


@dataclass(frozen=True)
class TimedLP:
    """The bound, whether the lazy pricing finished, its rounds and the sets priced in time."""

    bound: float
    converged: bool
    rounds: int
    priced: int


def timed_partition_bound(data: ProblemData, keep: list[int], deadline: float,
                          ) -> TimedLP | None:
    """The set partitioning LP bound over timed sortie costs (module doc).

    Parameters
    ----------
    data
        The timed problem.
    keep
        The served deliveries (1-based).
    deadline
        ``time.perf_counter()`` value by which the bound must be known; every LP on the
        way is a valid bound, the last one solved is returned.

    Returns
    -------
    TimedLP or None
        None when the enumeration or the first LP does not fit the time.
    """
    from routing.time.bound import untimed
    from routing.untimed import _enumerate

    sub = untimed(data).subset([0, *keep])
    cols = _enumerate(sub, deadline)
    n = len(keep)
    if cols is None or not cols.masks.size or cols.masks.dtype != np.int64:
        return None
    bits = ((cols.masks[:, None] >> np.arange(n, dtype=np.int64)) & 1).astype(bool)
    if not np.all(bits.any(axis=0)):
        return None
    lp = _LP(bits, np.asarray(cols.costs, dtype=float))
    types = np.asarray(cols.types, dtype=np.int64)
    timed = np.zeros(len(types), dtype=bool)
    cache: dict[tuple[int, tuple[int, ...]], float] = {}
    best, rounds, priced, converged = -math.inf, 0, 0, False
    last_s = 0.0
    while time.perf_counter() + last_s < deadline:
        t0 = time.perf_counter()
        got = lp.solve(deadline - t0)
        if got is None:
            break
        value, pi = got
        best, rounds = max(best, value), rounds + 1
        rc = lp.cost - bits @ pi
        open_ = np.flatnonzero(~timed & (rc <= RC_TOL * lp.scale) & lp.live)
        if open_.size == 0:
            converged = True
            break
        pick = open_[np.argsort(rc[open_], kind="stable")[:PRICE_PER_ROUND]]
        for c in pick:
            if time.perf_counter() > deadline:
                break
            stops = tuple(keep[i] for i in np.flatnonzero(bits[c]))
            cost = _timed_cost(data, int(types[c]), stops, cache)
            timed[c] = True
            priced += 1
            lp.set_cost(int(c), max(cost, float(lp.cost[c])))
        last_s = time.perf_counter() - t0
    if not math.isfinite(best):
        return None
    return TimedLP(float(best), converged, rounds, priced)


def _timed_cost(data: ProblemData, t: int, stops: tuple[int, ...],
                cache: dict[tuple[int, tuple[int, ...]], float]) -> float:
    """Least objective of the set ``stops`` flown by type ``t`` in time (inf: no order
    flies it), from its Pareto-best orders; every subset's is cached on the way."""
    key = (t, stops)
    if key in cache:
        return cache[key]
    if len(stops) > PRICE_MAX_STOPS:
        return -math.inf  # not priced: the caller keeps the untimed cost
    from routing.time.timed import sortie_options

    opts = sortie_options(data, t, list(stops))
    for mask, options in opts.items():
        sub = tuple(s for b, s in enumerate(stops) if mask >> b & 1)
        cache[(t, sub)] = min(obj for obj, _ in options)
    # Absent from the options: no order meets its windows, battery and shift.
    return cache.setdefault(key, math.inf)


class _LP:
    """The set partitioning LP (rows: deliveries, = 1; columns: the sets) in HiGHS."""

    def __init__(self, bits: np.ndarray, cost: np.ndarray) -> None:
        import highspy

        from routing.exact.partition import _highs

        self.hs = highspy
        m, n = bits.shape
        self.cost = cost.copy()
        self.live = np.ones(m, dtype=bool)
        self.scale = float(np.median(cost)) if m else 1.0
        h = _highs()
        h.setOptionValue("threads", 1)
        h.setOptionValue("random_seed", 0)
        h.addRows(n, np.ones(n), np.ones(n), 0, np.zeros(1, np.int32),
                  np.zeros(0, np.int32), np.zeros(0))
        # Column-wise (CSC): np.nonzero walks the sets in order, each set's rows ascending.
        col_of, row_of = np.nonzero(bits)
        starts = np.searchsorted(col_of, np.arange(m)).astype(np.int32)
        h.addCols(m, cost / self.scale, np.zeros(m), np.ones(m), len(row_of), starts,
                  row_of.astype(np.int32), np.ones(len(row_of)))
        self.h = h

    def solve(self, time_limit_s: float) -> tuple[float, np.ndarray] | None:
        """(LP value, delivery duals), or None when it does not solve in time."""
        h = self.h
        h.setOptionValue("time_limit", max(0.01, float(time_limit_s)))
        h.run()
        if h.getModelStatus() != self.hs.HighsModelStatus.kOptimal:
            return None
        sol = h.getSolution()
        value = h.getInfo().objective_function_value * self.scale
        return value, np.asarray(sol.row_dual, dtype=float) * self.scale

    def set_cost(self, c: int, cost: float) -> None:
        """Column ``c`` at its timed cost; one no order can fly leaves the LP."""
        if not math.isfinite(cost):
            self.live[c] = False
            self.h.changeColBounds(c, 0.0, 0.0)
            return
        self.cost[c] = cost
        self.h.changeColCost(c, cost / self.scale)


__all__ = ["KIND", "PRICE_MAX_STOPS", "TimedLP", "timed_partition_bound"]

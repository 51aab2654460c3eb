"""A timed bound: set partitioning over every flyable sortie at its least timed energy.

Every sortie of a timed plan flies one delivery set in one order at one take-off; its
energy (with its waits) is at least the least energy of that set over every order and
take-off that meets the windows, the battery with its hovering and the shift
(``routing.time.options.sortie_options`` gives the Pareto-best orders of a set, hence that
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
from routing.time.options import sortie_options

KIND = (
    "set partitioning LP over every flyable sortie at its least energy with windows, "
    "hovering, battery and shift (drones' days relaxed), timed costs priced lazily"
)
# Sets priced in time per LP round at most (least reduced cost first).
PRICE_PER_ROUND = 200
# The restricted master's first sets (cheapest per delivery) and the sets of most negative
# reduced cost entering it per round at most.
MASTER_START = 3000
ENTER_PER_ROUND = 500
# Above this many stops a set keeps its untimed cost (still a lower bound): the timed
# pricing of a set enumerates its orders.
PRICE_MAX_STOPS = 6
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


def timed_partition_bound(data: ProblemData, sub: ProblemData, keep: list[int],
                          deadline: float) -> TimedLP | None:
    """The set partitioning LP bound over timed sortie costs (module doc).

    Parameters
    ----------
    data
        The timed problem.
    sub
        Its untimed relaxation restricted to ``keep`` (``routing.time.bound.untimed``).
    keep
        The served deliveries (1-based).
    deadline
        ``time.perf_counter()`` value by which the bound must be known; every round's
        Lagrangian bound is valid, the best is returned.

    Returns
    -------
    TimedLP or None
        None when the enumeration or the first LP does not fit the time.
    """
    from routing.untimed import _enumerate

    cols = _enumerate(sub, deadline)
    n = len(keep)
    if cols is None or not cols.masks.size or cols.masks.dtype != np.int64:
        return None
    bits = ((cols.masks[:, None] >> np.arange(n, dtype=np.int64)) & 1).astype(bool)
    if not np.all(bits.any(axis=0)):
        return None
    run = _Lazy(data, keep, bits, np.asarray(cols.costs, dtype=float),
                np.asarray(cols.types, dtype=np.int64))
    best, rounds, converged, last_s = -math.inf, 0, False, 0.0
    while time.perf_counter() + last_s < deadline:
        t0 = time.perf_counter()
        got = run.round(deadline)
        if got is None:
            break
        value, converged = got
        best, rounds = max(best, value), rounds + 1
        if converged:
            break
        last_s = time.perf_counter() - t0
    if not math.isfinite(best):
        return None
    return TimedLP(float(best), converged, rounds, run.priced)


class _Lazy:
    """The lazy pricing's state: every set (its deliveries, type, cost so far: untimed,
    or timed once priced) and the restricted master LP over some of them.

    A round solves the master, prices every set against its duals π (numpy over all of
    them), takes the Lagrangian bound ``Σπ + Σ min(0, rc)`` (valid for any π: the LP's
    columns lie in [0, 1]; and its costs are lower bounds, so it bounds the timed LP),
    adds the sets of most negative reduced cost to the master or, once none is left (the
    master's LP is then the LP over every set), prices in time the sets still at their
    untimed cost of least reduced cost.
    """

    def __init__(self, data: ProblemData, keep: list[int], bits: np.ndarray,
                 cost: np.ndarray, types: np.ndarray) -> None:
        self.data, self.keep, self.bits, self.types = data, keep, bits, types
        self.cost = cost.copy()
        self.timed = np.zeros(len(cost), dtype=bool)
        self.live = np.ones(len(cost), dtype=bool)
        self.cache: dict[tuple[int, tuple[int, ...]], float] = {}
        self.priced = 0
        self.scale = float(np.median(cost))
        # The master starts from the sets cheapest per delivery (the one-stop sets among them).
        per = cost / bits.sum(axis=1)
        first = np.argsort(per, kind="stable")[:MASTER_START]
        solo = np.flatnonzero(bits.sum(axis=1) == 1)
        self.lp = _LP(bits.shape[1], self.scale)
        self.lp.add(np.union1d(first, solo), bits, self.cost)

    def round(self, deadline: float) -> tuple[float, bool] | None:
        """(Lagrangian bound, converged) of one round, or None when the master fails."""
        got = self.lp.solve(deadline - time.perf_counter())
        if got is None:
            return None
        pi = got
        rc = np.where(self.live, self.cost - self.bits @ pi, np.inf)
        value = float(np.sum(pi) + np.sum(np.minimum(rc, 0.0)))
        tol = RC_TOL * self.scale
        enter = np.flatnonzero((rc < -tol) & ~self.lp.member)
        enter = enter[np.argsort(rc[enter], kind="stable")[:ENTER_PER_ROUND]]
        if enter.size:
            # The master first reaches the LP over every set at the current costs (cheap
            # rounds); only its own sets are worth pricing in time.
            self.lp.add(enter, self.bits, self.cost)
            return value, False
        open_ = np.flatnonzero(~self.timed & (rc <= tol))
        if open_.size == 0:
            return value, True
        for c in open_[np.argsort(rc[open_], kind="stable")[:PRICE_PER_ROUND]]:
            if time.perf_counter() > deadline:
                break
            stops = tuple(self.keep[i] for i in np.flatnonzero(self.bits[c]))
            try:
                new = _timed_cost(self.data, int(self.types[c]), stops, self.cache, deadline)
            except TimeoutError:
                break
            self.timed[c] = True
            self.priced += 1
            if not math.isfinite(new):
                self.live[c] = False
            self.cost[c] = max(new, float(self.cost[c]))
            self.lp.set_cost(int(c), float(self.cost[c]))
        return value, False


def _timed_cost(data: ProblemData, t: int, stops: tuple[int, ...],
                cache: dict[tuple[int, tuple[int, ...]], float],
                deadline: float = math.inf) -> float:
    """Least objective of the set ``stops`` flown by type ``t`` in time (inf: no order
    flies it), from its Pareto-best orders; every subset's is cached on the way."""
    key = (t, stops)
    if key in cache:
        return cache[key]
    if len(stops) > PRICE_MAX_STOPS:
        return -math.inf  # not priced: the caller keeps the untimed cost
    opts = sortie_options(data, t, list(stops), deadline)
    for mask, options in opts.items():
        sub = tuple(s for b, s in enumerate(stops) if mask >> b & 1)
        cache[(t, sub)] = min(obj for obj, _ in options)
    # Absent from the options: no order meets its windows, battery and shift.
    return cache.setdefault(key, math.inf)


class _LP:
    """The restricted master: set partitioning LP (rows: deliveries, = 1) in HiGHS over
    some of the sets (``member``), columns added as they enter."""

    def __init__(self, n: int, scale: float) -> None:
        import highspy

        from routing.exact.partition import _highs

        self.hs = highspy
        self.scale = scale
        self.member = np.zeros(0, dtype=bool)
        self.col: dict[int, int] = {}
        h = _highs()
        h.setOptionValue("threads", 1)
        h.setOptionValue("random_seed", 0)
        h.addRows(n, np.ones(n), np.ones(n), 0, np.zeros(1, np.int32),
                  np.zeros(0, np.int32), np.zeros(0))
        self.h = h

    def add(self, sets: np.ndarray, bits: np.ndarray, cost: np.ndarray) -> None:
        """Add the sets ``sets`` (indices into ``bits``) at their ``cost``."""
        if self.member.size < bits.shape[0]:
            self.member = np.zeros(bits.shape[0], dtype=bool)
        sets = np.asarray([c for c in sets if not self.member[c]], dtype=np.int64)
        if not sets.size:
            return
        # Column-wise (CSC): np.nonzero walks the sets in order, each set's rows ascending.
        col_of, row_of = np.nonzero(bits[sets])
        starts = np.searchsorted(col_of, np.arange(sets.size)).astype(np.int32)
        base = len(self.col)
        ub = np.where(np.isfinite(cost[sets]), 1.0, 0.0)
        self.h.addCols(sets.size, np.where(ub > 0, cost[sets], 0.0) / self.scale,
                       np.zeros(sets.size), ub, len(row_of), starts,
                       row_of.astype(np.int32), np.ones(len(row_of)))
        for k, c in enumerate(sets):
            self.col[int(c)] = base + k
        self.member[sets] = True

    def solve(self, time_limit_s: float) -> np.ndarray | None:
        """The delivery duals of the master's LP, or None when it does not solve in time."""
        h = self.h
        h.setOptionValue("time_limit", max(0.01, float(time_limit_s)))
        h.run()
        if h.getModelStatus() != self.hs.HighsModelStatus.kOptimal:
            return None
        return np.asarray(h.getSolution().row_dual, dtype=float) * self.scale

    def set_cost(self, c: int, cost: float) -> None:
        """Set ``c`` at its timed cost (if in the master); one no order flies leaves it."""
        if c not in self.col:
            return
        if not math.isfinite(cost):
            self.h.changeColBounds(self.col[c], 0.0, 0.0)
            return
        self.h.changeColCost(self.col[c], cost / self.scale)


__all__ = ["KIND", "PRICE_MAX_STOPS", "TimedLP", "timed_partition_bound"]

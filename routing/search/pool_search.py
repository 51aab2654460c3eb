"""The heuristic: grow a sortie pool and re-solve the set partitioning over it, in rounds.

First the lead (``routing.search.lead``): one uninterrupted PyVRP run on the reference's
own model (peer-E's for energy, PyVRP alone's for distance) for its share of the time; its
plan, post-processed as peer-E's, is the incumbent the rounds start from, so the search
never ends worse than that reference run.

Then each round (a fixed amount of work, the same for every time limit):

1. a PyVRP segment on the distance proxy (``routing.search.pyvrp_search``): its routes and their
   contiguous segments join the pool;
2. union re-planning (``routing.search.neighbourhood.improve_by_unions``) of PyVRP's plan and
   of the best plan: each sortie with its nearest sorties, every feasible subset of the
   union into the pool (re-ordered and priced exactly), the cheapest cover kept if better;
3. HiGHS solves the set partitioning over the whole pool from the current plan
   (``routing.exact.partition``); the plan is replaced when cheaper.

For the distance objective (CVRPLIB) the rounds differ in two ways, both measured on
X-n200-k36 at 60 s (1.96 % above best-known before, 0.72 % after): PyVRP's segments are
four times longer, since each restarts its late-acceptance history and a distance plan is
what PyVRP itself optimises, and the union passes are left out: with capacity-bound
sorties of five or more stops their subsets cost several PyVRP segments a pass and, at
equal time, gave worse plans. Energy plans keep the short segments and the unions, which
is where the mass weighting is won.

The number of rounds is a deterministic work limit that grows with ``time_limit_s``; the
rounds do not depend on it, so for the same input and seed a longer limit replays the same
rounds and adds more, and its plan is never worse (as long as no partition solve reaches
its ``SP_CAP_S`` cap). The wall clock is a hard cap; when it ends the search first, the
result says so (a deterministic search also when it ends within ``CUT_MARGIN_S`` of its
deadline: every clock-bounded step stops at least that close to it). The search starts
from solo sorties and the greedy construction, and a pass over each delivery's nearest
neighbours seeds the pool once.
"""

from __future__ import annotations

import math
import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from routing.exact.partition import Partition, partition_pool
from routing.model.budget import CUT_MARGIN_S, SHARES
from routing.model.problem_data import ProblemData
from routing.model.result import Sortie
from routing.search.construct import greedy_sorties
from routing.search.lead import lead_iterations, lead_share, peer_e_model, polish, routes_of
from routing.search.lead import solve_model as solve_pyvrp_model
from routing.search.neighbourhood import improve_by_unions, nearest_subsets
from routing.search.pool import SortiePool

# Seconds per PyVRP iteration per delivery on one core of the bench machine (measured:
# about 0.3 ms an iteration at 100 deliveries); sets the work limit, not correctness.
_ITER_S_PER_DELIVERY = 4e-6
# A PyVRP segment is about this long on that machine, whatever the size (energy
# objective; distance segments are longer, ``_ROUNDS`` and the module docstring).
_SEGMENT_S = 1.5


@dataclass(frozen=True)
class _RoundShape:
    """How a round differs by objective (module docstring), chosen once by the objective."""

    # PyVRP segments this many times the energy objective's length.
    segment_factor: int
    # Measured seconds of a round besides PyVRP: union passes, the partition (unloaded).
    extra_s: float
    # Union re-planning passes of PyVRP's and the best plan.
    unions: bool
    # PyVRP restarts from the best plan between rounds.
    reseed: bool


_ROUNDS = {
    "energy": _RoundShape(segment_factor=1, extra_s=0.3, unions=True, reseed=False),
    "distance": _RoundShape(segment_factor=4, extra_s=0.1, unions=False, reseed=True),
}
# Seconds one partition solve may take (a MILP; its incumbent is kept whenever it stops).
# Fixed, not a share of the budget, so that a longer limit replays the same rounds.
SP_CAP_S = 2.0
# A deterministic search's partition solve stops by HiGHS branch-and-bound nodes, not by
# SP_CAP_S: the same nodes whatever the load (its incumbent is kept as for the cap).
SP_MAX_NODES = 500
# Seconds per delivery of the first round's nearest-neighbour seeding (sets and their
# exact orders; about 0.6 s for 1,200 deliveries on the development machine).
NEAREST_S_PER_DELIVERY = 5e-4
# The early incumbent (pool_search), before the lead: this share of a round's PyVRP
# iterations (at least the minimum).
EARLY_ITERATIONS_SHARE = 0.05
EARLY_MIN_ITERATIONS = 50
# A deterministic lead is at most this many PyVRP segments long.
LEAD_MAX_SEGMENTS = 8
# Union neighbourhoods, cycled by round: (neighbour sorties, skipped nearest, max deliveries).
UNIONS = ((3, 0, 12), (3, 1, 12), (4, 0, 14), (2, 2, 10), (5, 0, 16), (3, 3, 12), (4, 2, 14))


class ProgressReporter:
    """Calls ``callback`` with the best objective (and the lower bound once one is known)
    at most about once a second."""

    def __init__(self, callback: Callable[[dict], None] | None, t0: float) -> None:
        self.callback = callback
        self.t0 = t0
        self.last = -math.inf
        self.bound: float | None = None

    def __call__(self, best: float, phase: str, force: bool = False,
                 bound: float | None = None) -> None:
        if bound is not None and math.isfinite(bound):
            self.bound = float(bound)
        if self.callback is None or not math.isfinite(best):
            return
        now = time.perf_counter()
        if not force and now - self.last < 1.0:
            return
        self.last = now
        event = {"best_objective": float(best), "elapsed_s": now - self.t0, "phase": phase}
        if self.bound is not None:
            event["lower_bound"] = min(self.bound, float(best))
        self.callback(event)


@dataclass
class PoolSearchOutcome:
    """The best plan, the pool and model behind it, and what ended the search."""

    sorties: list[Sortie]
    objective: float
    unserved: tuple[int, ...]
    stop_reason: str
    rounds: int
    pool: SortiePool
    partition: Partition | None
    detail: str


def segment_iterations(n: int, objective: str = "energy") -> int:
    """PyVRP iterations of one segment (size and objective only, never the limit)."""
    k = _ROUNDS[objective].segment_factor
    return min(5000 * k, max(200, int(k * _SEGMENT_S / (_ITER_S_PER_DELIVERY * max(n, 20)))))


def round_s(n: int, objective: str = "energy") -> float:
    """Planned seconds of one round on an unloaded core (sets the work limit only)."""
    pyvrp_s = segment_iterations(n, objective) * _ITER_S_PER_DELIVERY * max(n, 20)
    # Union passes (energy only) and a partition solve besides (measured, unloaded).
    return pyvrp_s + _ROUNDS[objective].extra_s + 2e-3 * n


def deterministic_lead_iterations(data: ProblemData, time_limit_s: float) -> int:
    """A deterministic lead's PyVRP iterations (``routing.search.lead.lead_iterations``),
    at most ``LEAD_MAX_SEGMENTS`` segments' worth, so the lead's work scales with the
    segments' (a search told PyVRP is cheap, ``_SEGMENT_S``, gets a short lead too)."""
    its = lead_iterations(data, time_limit_s, _ITER_S_PER_DELIVERY)
    return min(its, LEAD_MAX_SEGMENTS * segment_iterations(data.num_deliveries, data.objective))


def work_rounds(n: int, time_limit_s: float, objective: str = "energy") -> int:
    """Deterministic round limit for ``time_limit_s`` (non-decreasing in the limit)."""
    return max(1, int(SHARES["search_rounds"] * time_limit_s / round_s(n, objective)))


def pool_search(
    data: ProblemData,
    deadline: float,
    time_limit_s: float,
    seed: int = 0,
    progress: ProgressReporter | None = None,
    pool: SortiePool | None = None,
    start: list[Sortie] | None = None,
    deterministic: bool = False,
) -> PoolSearchOutcome:
    """Plan ``data`` by pool growth and set partitioning; see the module docstring.

    Parameters
    ----------
    data
        The problem; every delivery must be flyable solo by some type (solve() filters).
    deadline
        ``time.perf_counter()`` value by which the search must end.
    time_limit_s
        The caller's budget, which sets the deterministic round limit.
    seed
        Seed of the PyVRP segments.
    progress
        Optional reporter of the best objective.
    pool
        An existing pool to extend (e.g. the exact method's columns).
    start
        Optional plan to begin from (it joins the pool).
    deterministic
        Bound every step by work only (PyVRP iterations, the partition's nodes, the whole
        greedy construction), never by a share of the clock: the same plan for the same
        input and seed whatever the load; ``deadline`` then only cuts a step when the
        machine is far slower than ``time_limit_s`` (the work's size) assumes, and
        ``stop_reason`` says so.
    """
    n = data.num_deliveries
    pool = pool or SortiePool(data)
    pool.add_many([(i,) for i in range(1, n + 1)])
    if start:
        pool.add_many([s.stops for s in start])
    # The lead (routing.search.lead) takes its share first; the rounds fill the rest.
    rounds = work_rounds(n, (1 - lead_share(data)) * time_limit_s, data.objective)
    run = _Search(data, pool, deadline, seed, deterministic)
    run.construct(time_limit_s, progress)
    # Every round is the same for every budget (segment size, seed, neighbourhood): the
    # budget only sets how many run, so a longer one replays a shorter one and goes on.
    stop = "work limit"
    done = 0
    for r in range(rounds):
        if not run.round(r, last=r + 1 >= rounds):
            stop = "time limit"
            break
        done = r + 1
        if progress is not None:
            progress(run.best_obj, "pool search")
    if deterministic and stop == "work limit" and time.perf_counter() >= deadline - CUT_MARGIN_S:
        stop = "time limit"  # a step may have been cut by the clock (module docstring)
    if run.best is None:
        raise RuntimeError("the set partitioning found no plan within the time limit")
    sorties = [Sortie(t, tuple(s)) for t, s in run.best]
    detail = (
        f"sortie pool ({len(pool)} sorties from a lead PyVRP run of {run.lead_iterations} "
        f"iterations on {'PyVRP alone' if data.length_objective else 'peer-E'}'s model "
        f"and {done} rounds: PyVRP distance segments of "
        f"{run.iters} iterations, their splits"
        + (", and every feasible subset of nearby sorties' unions" if run.unions else "")
        + ", each re-ordered exactly) and HiGHS set partitioning"
    )
    return PoolSearchOutcome(sorties, run.best_obj, run.best_unserved, stop, done, pool,
                             run.part, detail)


class _Search:
    """The pool search's state between rounds: the pool, its partition and the best plan."""

    def __init__(self, data: ProblemData, pool: SortiePool, deadline: float, seed: int,
                 deterministic: bool = False):
        from routing.search.pyvrp_search import PyVRPSearch

        self.data, self.pool, self.deadline, self.seed = data, pool, deadline, seed
        self.deterministic = deterministic
        self.n = data.num_deliveries
        self.iters = segment_iterations(self.n, data.objective)
        self.shape = _ROUNDS[data.objective]
        self.unions = self.shape.unions  # module docstring: distance rounds skip them
        self.search = PyVRPSearch(data, 1.0)
        self.part: Partition | None = None
        self.taken = 0
        self.column: dict[tuple[int, tuple[int, ...]], int] = {}
        self.best: list[tuple[int, tuple[int, ...]]] | None = None
        self.best_obj = math.inf
        self.best_unserved: tuple[int, ...] = ()
        self.lead_iterations = 0

    def consider(self, routes) -> None:
        """Keep ``routes`` ((type, stops) pairs) if it serves more, or as many for less."""
        pool = self.pool
        covered = {i for _, s in routes for i in s}
        unserved = tuple(i for i in range(1, self.n + 1) if i not in covered)
        prices = [pool.cost(t, s) for t, s in routes]
        if any(c is None for c in prices):
            return
        # Fly each set in the pool's order, the one its price belongs to.
        routes = [(t, pool.order(t, s)) for t, s in routes]
        obj = float(sum(prices))
        if (len(unserved), obj) < (len(self.best_unserved), self.best_obj) or self.best is None:
            if not _within_limits(self.data, routes):
                return
            self.best, self.best_obj, self.best_unserved = list(routes), obj, tuple(unserved)

    def construct(self, time_limit_s: float, progress: ProgressReporter | None) -> None:
        """A plan from the first moment: solo sorties (always flyable, solve() filters),
        the greedy construction and an early PyVRP incumbent, then the lead
        (``routing.search.lead``); the search only ever replaces them by cheaper ones."""
        data, pool, n = self.data, self.pool, self.n
        self.consider([(_solo_type(pool, i), (i,)) for i in range(1, n + 1)])
        greedy = greedy_sorties(
            data,
            deadline=self.deadline if self.deterministic
            else time.perf_counter() + SHARES["greedy"] * time_limit_s,
        )
        pool.add_many([g.stops for g in greedy])
        self.consider([(g.vehicle_type, pool.order(g.vehicle_type, g.stops) or g.stops)
                       for g in greedy])
        if progress is not None:
            progress(self.best_obj, "construction")
        # The early incumbent always: the lead that follows ends only at its share.
        self.early(time_limit_s)
        if progress is not None:
            progress(self.best_obj, "incumbent", force=True)
        self.lead(time_limit_s)
        if progress is not None:
            progress(self.best_obj, "lead", force=True)

    def lead(self, time_limit_s: float) -> None:
        """The reference's own PyVRP run (``routing.search.lead``): its routes and their
        segments join the pool, its plan post-processed as peer-E's is considered; a
        distance lead is also where the rounds' PyVRP segments continue from."""
        left = self.deadline - time.perf_counter()
        if left <= 0.05:
            return
        data = self.data
        model = self.search.model if data.length_objective else peer_e_model(data)
        if self.deterministic:
            its = deterministic_lead_iterations(data, time_limit_s)
            res = solve_pyvrp_model(model, self.seed, its, left - 0.05)
        else:
            cap = min(left - 0.05, lead_share(data) * time_limit_s)
            res = solve_pyvrp_model(model, self.seed, None, cap)
        self.lead_iterations = int(res.num_iterations)
        routes = routes_of(res.best)
        self.pool.add_with_segments([stops for _, stops in routes])
        plan, _ = polish(self.pool, routes, self.deadline - 0.05)
        self.pool.add_many([s.stops for s in plan])
        self.consider([(s.vehicle_type, s.stops) for s in plan])
        if (data.length_objective and res.best.is_feasible()
                and res.cost() <= self.search.best_cost):
            self.search.best, self.search.best_cost = res.best, res.cost()

    def early(self, time_limit_s: float) -> None:
        """A short PyVRP segment (``EARLY_ITERATIONS_SHARE`` of a round's) whose routes
        join the pool and are considered as a plan; work-bounded when deterministic."""
        left = self.deadline - time.perf_counter()
        if left <= 0.01:
            return
        its = max(EARLY_MIN_ITERATIONS, int(EARLY_ITERATIONS_SHARE * self.iters))
        # Deterministic: bounded by its iterations, the deadline a hard cap only.
        cap = left if self.deterministic else min(
            left, SHARES["early_incumbent"] * time_limit_s)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            # Its own seed, apart from every round's (seed·1,000,003 + r).
            routes = self.search.run(its, self.seed * 1_000_003 + 999_999, cap)
        self.pool.add_with_segments([stops for _, stops in routes])
        self.consider(routes)

    def round(self, r: int, last: bool) -> bool:
        """Round ``r``: a PyVRP segment, union passes, the partition; False when out of time."""
        deadline, pool = self.deadline, self.pool
        if time.perf_counter() >= deadline - 0.02:
            return False
        left = deadline - time.perf_counter()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            routes = self.search.run(self.iters, self.seed * 1_000_003 + r,
                                     left if self.deterministic else 0.6 * left)
        pool.add_with_segments([stops for _, stops in routes])
        # The one-off seeding by nearest neighbours, unless it would overrun the deadline
        # (a deterministic search always seeds: its work may not depend on the clock).
        if r == 0 and (self.deterministic or time.perf_counter()
                       + NEAREST_S_PER_DELIVERY * self.n < deadline):
            pool.add_many(nearest_subsets(self.data))
        if self.unions:
            nb0, rot0, size0 = UNIONS[0]
            # Cut only by the deadline, never by a share of it: a longer limit then
            # replays the same passes (the plan is kept whenever the cut comes).
            self.consider(improve_by_unions(pool, routes, nb0, size0, rot0, deadline - 0.05))
            if self.best is not None and time.perf_counter() < deadline - 0.05:
                nb, rot, size = UNIONS[r % len(UNIONS)]
                self.consider(improve_by_unions(pool, self.best, nb, size, rot, deadline - 0.05))
        else:
            self.consider(routes)
        return self.partition(last)

    def partition(self, last: bool) -> bool:
        """HiGHS over the whole pool from the best plan; False when out of time."""
        pool, data = self.pool, self.data
        if self.part is None:
            cols = [c for _, _, c in pool.log]
            self.part = Partition(data, float(np.median(cols)) if cols else 1.0)
        for t, order, c in pool.log[self.taken:]:
            self.column[(t, tuple(sorted(order)))] = self.part.add(t, order, c)
        self.taken = len(pool.log)
        left = self.deadline - time.perf_counter()
        if left <= 0.05:
            return False
        start = None
        if self.best is not None:
            start = [self.column[(t, tuple(sorted(s)))] for t, s in self.best]
        if self.deterministic:
            out = self.part.solve_mip(left - 0.05, start=start, rel_gap=1e-5,
                                      max_nodes=SP_MAX_NODES)
        else:
            out = self.part.solve_mip(min(0.9 * left, SP_CAP_S), start=start, rel_gap=1e-5)
        if out is not None:
            self.consider([(self.part.types[c], self.part.stops[c]) for c in out.chosen])
            if self.shape.reseed and not last and self.best is not None:
                self.search.seed_with(self.best)
        return True


def repartition(
    outcome: PoolSearchOutcome, sorties, deadline: float, max_nodes: int | None = None
) -> PoolSearchOutcome | None:
    """A cheaper plan from the set partitioning over ``sorties`` and the plan's own, or None.

    The restricted-master heuristic of column generation: ``sorties`` ((type, stops)
    pairs, e.g. the LP master's columns, ``colgen.BoundOutcome.sorties``) join the pool,
    which re-orders and re-prices each exactly and drops those over the battery; HiGHS then
    solves the partition over them and the plan's sorties, from the plan, until
    ``deadline`` (a ``time.perf_counter()`` value) or ``max_nodes`` branch-and-bound nodes
    (a deterministic run's work limit). The plan's own sorties keep it feasible.
    """
    pool = outcome.pool
    data = pool.data
    left = deadline - time.perf_counter()
    if left <= 0.1 or outcome.unserved or not sorties:
        return None
    for t in range(len(data.vehicle_types)):
        mine = [s for u, s in sorties if u == t]
        if mine:
            pool.add_many(mine, types=[t])
    plan = [(s.vehicle_type, tuple(sorted(s.stops))) for s in outcome.sorties]
    keys = list(dict.fromkeys([*plan, *((t, tuple(sorted(s))) for t, s in sorties)]))
    columns = [(t, pool.order(t, s), float(c)) for t, s in keys
               if (c := pool.cost(t, s)) is not None]
    left = deadline - time.perf_counter()
    if left <= 0.05:
        return None
    # The plan's sorties come first among the columns: they are the MILP's start.
    part, out = partition_pool(data, columns, left, start=list(range(len(plan))),
                               rel_gap=1e-5, max_nodes=max_nodes)
    if out is None or out.unserved or not out.objective < outcome.objective * (1 - 1e-9):
        return None
    new = [Sortie(part.types[c], tuple(part.stops[c])) for c in out.chosen]
    return PoolSearchOutcome(
        new, out.objective, (), outcome.stop_reason, outcome.rounds, pool, part,
        outcome.detail,
    )


def _solo_type(pool: SortiePool, i: int) -> int:
    """The cheapest type that flies delivery ``i`` alone."""
    costs = [(c, t) for t in range(len(pool.lin)) if (c := pool.cost(t, (i,))) is not None]
    return min(costs)[1]


def _within_limits(data: ProblemData, routes) -> bool:
    """Whether no type flies more sorties than count × max_sorties."""
    for t, vt in enumerate(data.vehicle_types):
        lim = vt.sortie_limit
        if lim is not None and sum(1 for s, _ in routes if s == t) > lim:
            return False
    return True

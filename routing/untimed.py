"""Plans without time: the exact methods, the sortie-pool heuristic and the bounds.

``routing.solve`` sends every problem without windows or shifts here; the timed planner
(``routing.time.timed``) uses it for the untimed search it starts from.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from routing.bounds import sector as sector_bound
from routing.bounds.capacity import CAPACITY, capacity_bound
from routing.bounds.colgen import KIND as CG_KIND
from routing.bounds.colgen import bound_applies, column_generation_bound, pricing_load
from routing.bounds.colgen import grid_for as cg_grid_for
from routing.check.evaluate import evaluate
from routing.exact import columns as exact
from routing.exact import pricing as exact_pricing
from routing.exact.partition import partition_pool
from routing.model.budget import SECTOR_CHECK_S, SHARES, Budget
from routing.model.problem_data import ProblemData
from routing.model.result import CANDIDATES_MAX, Result, Sortie
from routing.model.unserved import unserved_reasons
from routing.search.construct import greedy_sorties
from routing.search.decompose import DECOMPOSE_MIN, solve_by_sectors, whole_distance
from routing.search.neighbourhood import enumerate_all
from routing.search.pool import SortiePool
from routing.search.pool_search import (
    SP_MAX_NODES,
    ProgressReporter,
    pool_search,
    repartition,
)

_STOP_NOTE = {
    "time limit": "stopped by the wall-clock limit (plan may vary with machine load)",
    "work limit": "stopped by its deterministic work limit",
}
# Column generation prices in O(n²) per load level: up to this size it fits the budget
# (``colgen.grid_for`` decides by the time; 400 deliveries at 60 s: 97.1 % of the plan,
# the capacity bound 87.4 %).
CG_MAX = 400
EXACT_KIND = "set partitioning over every feasible sortie (MILP bound)"
# The exact method's candidates for another objective's plan (Result.candidates): its
# cheapest columns per delivery (reading every column's order would cost seconds).
EXACT_CANDIDATES = 1500
# The capacity bound's shortest paths and spanning tree, seconds per delivery² (about 12 s
# at 5,000 deliveries on the development machine; decides whether it fits, no more).
CAPACITY_S_PER_DELIVERY2 = 12.0 / 5000**2


def capacity_bound_s(n: int) -> float:
    """Seconds the capacity bound of ``n`` deliveries is estimated to take (its O(n²)
    shortest paths and spanning tree): whether it fits, or what to keep back for it."""
    return CAPACITY_S_PER_DELIVERY2 * n * n


# Beyond this many delivery sets the short-sortie enumeration gives up (memory, time).
ENUMERATE_MAX_SETS = 300_000
# A deterministic auto run's enumeration: delivery sets per second of its work share (about
# 250,000 were priced per second on the loaded 2-core development machine; fewer here, so
# the work limit, not the clock, ends it).
AUTO_SETS_PER_S = 100_000


@dataclass(frozen=True)
class _Planned:
    """What a method found, on the reduced problem's indices, before it is checked."""

    sorties: Sequence[Sortie]
    status: str
    bound: float | None
    method: str
    reason: str
    stop: str
    kind: str | None
    # Deliveries the method left out, with why (reduced indices).
    dropped: Sequence[tuple[int, str]] = ()
    # Feasible (type, stops) sets behind the plan (reduced indices): Result.candidates.
    candidates: Sequence[tuple[int, tuple[int, ...]]] = ()


@dataclass
class _Run:
    """One untimed solve: the problem, what is flyable at all, the budget and the reporter."""

    data: ProblemData
    budget: Budget
    unserved: list[tuple[int, str]]
    keep: list[int]
    sub: ProblemData
    report: ProgressReporter
    # A phase of a deterministic run was (or may have been) ended by the clock, not by its
    # work: the plan may then vary with the load (Budget.cut).
    cut: bool = False

    @classmethod
    def start(cls, data: ProblemData, budget: Budget, progress) -> _Run:
        unserved = unserved_reasons(data)
        dropped = {i for i, _ in unserved}
        keep = [i for i in range(1, data.num_deliveries + 1) if i not in dropped]
        return cls(data, budget, unserved, keep, data.subset([0, *keep]),
                   ProgressReporter(progress, budget.t0))

    def finish(self, p: _Planned) -> Result:
        """Map back to the problem's indices, check independently and build the result."""
        keep, data = self.keep, self.data
        mapped = tuple(
            Sortie(s.vehicle_type, tuple(keep[i - 1] for i in s.stops)) for s in p.sorties
        )
        extra = [(keep[i - 1], why) for i, why in p.dropped]
        served = set(keep) - {i for i, _ in extra}
        ev = evaluate(data, mapped, served=served)
        if not ev.feasible:
            raise AssertionError(f"internal error, plan fails its check: {ev.violations[:3]}")
        lost = tuple(sorted([*self.unserved, *extra]))
        stop = p.stop
        if self.budget.deterministic and stop == "work limit" and (
                self.cut or self.budget.cut()):
            stop = "time limit"  # the hard cap ended it: not deterministic after all
        # The status rule: any unserved delivery makes the plan infeasible.
        status = "infeasible" if lost else p.status
        # The bound covers the served deliveries; with some left out by the sortie limits
        # the plan serves fewer than the bound's problem, so no bound is given.
        lb = None if p.bound is None or extra else min(p.bound, ev.objective)
        self.report(ev.objective, "done", force=True, bound=lb)
        candidates = tuple(
            (t, tuple(keep[i - 1] for i in stops))
            for t, stops in p.candidates[:CANDIDATES_MAX]
        )
        return Result(
            sorties=mapped,
            status=status,
            objective=ev.objective,
            lower_bound=lb,
            method=p.method,
            # The gap is only as good as its bound: say which one it is.
            method_reason=p.reason if lb is None or p.kind == EXACT_KIND else f"{p.reason}; "
            f"gap against the {p.kind} bound",
            unserved=lost,
            runtime_s=self.budget.elapsed_s(),
            stop_reason=stop,
            bound_kind=None if lb is None else p.kind,
            candidates=candidates,
            # Over the deliveries the sorties serve: what a report evaluates them on.
            evaluation=ev if served == {i for s in mapped for i in s.stops} else None,
        )


def solve_untimed(
    data: ProblemData,
    method: str,
    budget: Budget,
    seed: int = 0,
    progress: Callable[[dict], None] | None = None,
    map_fn: Callable | None = None,
) -> Result:
    """Plan ``data``, which has no windows or shifts; the arguments are ``routing.solve``'s
    (checked there), the limit as a started :class:`Budget`."""
    run = _Run.start(data, budget, progress)
    n = run.sub.num_deliveries
    if n == 0:
        status = "infeasible" if run.unserved else "optimal"
        return run.finish(_Planned((), status, 0.0, "exact", "nothing to plan",
                                   "nothing to plan", EXACT_KIND))
    use, why = _choose(method, n)
    if use in ("exact", "auto"):
        planned = _try_exact(run, use, why)
        if planned is not None:
            return run.finish(planned)
        why += (
            "; the exact method could not finish, heuristic plan with a lower bound"
            if use == "exact"
            else "; too many sorties to prove in time, heuristic"
        )
    if n > DECOMPOSE_MIN and not run.sub.sortie_limited and not whole_distance(run.sub):
        return run.finish(_by_sectors(run, why, seed, map_fn))
    return run.finish(_by_pool(run, why, seed))


def _choose(method: str, n: int) -> tuple[str, str]:
    """The method to run first and why (``"auto"`` stays auto above the DP's size)."""
    if method != "auto":
        return method, f"{method} requested"
    if n <= exact.DP_MAX_DELIVERIES:
        return "exact", f"auto: {n} deliveries ≤ {exact.DP_MAX_DELIVERIES}, exact method"
    return "auto", (
        "auto: exact if every feasible sortie enumerates within a quarter of the "
        "budget and the proof fits in half of it, else the sortie-pool heuristic"
    )


def _try_exact(run: _Run, use: str, why: str) -> _Planned | None:
    """The exact method, or None when it cannot finish (``auto`` then needs the proof)."""
    budget = run.budget
    ends = budget.deadline if use == "exact" else budget.until("auto_enumerate")
    # A deterministic auto run: a count of delivery sets sized for its share's work ends
    # the enumeration, not the clock (the same under any load; the clock is the cap).
    work = (max(1, int(AUTO_SETS_PER_S * budget.work_s("auto_enumerate")))
            if budget.deterministic and use == "auto" else None)
    cols = _enumerate(run.sub, ends, work)
    # A deterministic run whose exact method the clock stopped: what follows is not the
    # same under every load.
    run.cut |= budget.deterministic and cols is None and budget.cut(ends)
    if cols is None:
        return None
    # auto leaves at least half the budget to the heuristic if the proof fails.
    ends = budget.deadline if use == "exact" else budget.until("auto_prove")
    out = _exact(run.sub, cols, ends)
    run.cut |= budget.deterministic and (out is None or not out[1]) and budget.cut(ends)
    if out is None or not (out[1] or use == "exact"):
        return None
    sorties, proven, bound, detail = out
    return _Planned(sorties, "optimal" if proven else "feasible", bound, "exact",
                    f"{why}; {detail}", "proven optimal" if proven else "time limit",
                    EXACT_KIND, candidates=_exact_candidates(cols, run.sub.num_deliveries))


def _exact_candidates(cols: exact.Columns, n: int) -> tuple:
    """The ``EXACT_CANDIDATES`` columns cheapest per delivery as (type, order), chosen by
    their masks: a large enumeration reconstructs its orders only when read, which for all
    of them would cost seconds."""
    if not cols.masks.size:
        return ()
    masks = cols.masks
    if masks.dtype != np.int64:
        return ()
    bits = ((masks[:, None] >> np.arange(n, dtype=np.int64)) & 1).astype(bool)
    per = np.asarray(cols.costs, dtype=float) / np.maximum(bits.sum(axis=1), 1)
    pick = np.argsort(per, kind="stable")[:EXACT_CANDIDATES]
    take = getattr(cols.orders, "take", None)  # Held-Karp's orders: all in one walk
    orders = take(pick) if take is not None else [cols.orders[int(k)] for k in pick]
    return tuple((int(cols.types[k]), tuple(o)) for k, o in zip(pick, orders, strict=True))



def _by_sectors(run: _Run, why: str, seed: int, map_fn) -> _Planned:
    """Above DECOMPOSE_MIN deliveries: the sectors' plan, the best bound that fits."""
    sub, budget = run.sub, run.budget
    # The bound first (its shortest paths and spanning tree take about 12 s at 5,000
    # deliveries), then the sectors in what is left, less time for the plan's check; left
    # out when it would take more than its share of the limit (the deadline holds).
    n = sub.num_deliveries
    fits = capacity_bound_s(n) <= SHARES["capacity_bound_max"] * budget.limit_s
    bound, kind = (capacity_bound(sub), CAPACITY) if fits else (None, None)
    # A bound from the sectors' column generation where it fits the budget's share.
    lp = sector_bound.SectorBound(sub) if sector_bound.fits(sub, budget.limit_s) else None
    # The whole problem's greedy plan, the floor the sectors' plan must not fall below: a
    # loaded machine can leave sectors at their first solo sorties (sortie limits are the
    # sectors' to keep, so only without them). It always runs to the end, past the deadline
    # if need be (0.1 s at 1,000 deliveries, 1.2 s at 2,000 on an idle core): cut short it
    # flies the rest alone, and a plan of solo sorties is no answer (issue 17).
    floor = None if sub.sortie_limited else greedy_sorties(sub)
    dec = solve_by_sectors(sub, budget.deadline - budget.stretched(SECTOR_CHECK_S) - budget.share(
        "sectors_check"), budget.limit_s, seed, map_fn, bound=lp,
        deterministic=budget.deterministic)
    notes = [dec.detail, _STOP_NOTE[dec.stop_reason]]
    lost = [(i, "no plan found for its sector") for i in dec.unserved]
    sorties = _not_below_greedy(sub, dec.sorties, floor, notes) if not lost else dec.sorties
    got = None if lp is None or lost else lp.result()
    if got is not None and (bound is None or got.bound > bound):
        bound, kind = got.bound, sector_bound.KIND
        notes.append(
            f"bound by column generation on {got.sub_problems} sectors and seam windows "
            f"({got.converged} converged, {got.iterations} pricing rounds), then one "
            "pricing of the whole problem with their duals"
        )
    return _Planned(sorties, "feasible", bound, "heuristic", f"{why}; " + "; ".join(notes),
                    dec.stop_reason, kind, lost)


def _not_below_greedy(sub: ProblemData, sorties: Sequence[Sortie], floor, notes: list[str]):
    """``sorties``, or the greedy ``floor`` when that serves the same deliveries for less."""
    if floor is None:
        return sorties
    served = {i for s in sorties for i in s.stops}
    if {i for s in floor for i in s.stops} != served:
        return sorties
    mine = evaluate(sub, tuple(sorties), served=served).objective
    greedy = evaluate(sub, tuple(floor), served=served).objective
    if greedy < mine:
        notes.append("the sectors' plan cost more than the greedy construction: kept that")
        return floor
    return sorties


def _by_pool(run: _Run, why: str, seed: int) -> _Planned:
    """The sortie-pool search, then the column-generation bound where a few rounds fit."""
    sub, budget = run.sub, run.budget
    n = sub.num_deliveries
    bound_share = 1 - SHARES["search_before_bound"]
    cg_grid = cg_grid_for(n, bound_share * budget.limit_s, pricing_load(sub))
    cg = n <= CG_MAX and cg_grid is not None and bound_applies(sub)
    # The bound's share is optional: a process getting less than a core gives the search
    # more of what is left (Budget.essential_end; a deterministic budget never adapts).
    search_end = budget.essential_end("search_before_bound") if cg else budget.deadline
    # The work limit comes from the limit itself (a deterministic budget's is a share of
    # it, so the work ends well before the deadline, its hard cap).
    search_s = budget.work_s("search_before_bound" if cg else None)
    try:
        h = pool_search(sub, min(search_end, budget.deadline - 0.05), search_s,
                        seed, run.report, deterministic=budget.deterministic)
    except RuntimeError as exc:
        lost = [(i, f"no plan found: {exc}") for i in range(1, n + 1)]
        return _Planned((), "infeasible", None, "heuristic", f"{why}; {exc}", "time limit",
                        None, lost)
    notes = [h.detail, _STOP_NOTE[h.stop_reason]]
    lost = [(i, LIMIT_REASON) for i in h.unserved]
    if lost:
        notes.append(f"{len(lost)} deliveries left unserved by the sortie limits")
    bound, kind = capacity_bound(sub), CAPACITY
    if cg and not lost:
        h, bound, kind = _bound_by_colgen(run, h, cg_grid, bound, kind, notes)
    sets = tuple((t, order) for t, order, _ in h.pool.log[:CANDIDATES_MAX])
    return _Planned(h.sorties, "feasible", bound, "heuristic", f"{why}; " + "; ".join(notes),
                    h.stop_reason, kind, lost, sets)


def _bound_by_colgen(run: _Run, h, grid, bound: float, kind: str, notes: list[str]):
    """Column generation in the rest of the budget: (plan, bound, kind), notes appended.

    What is left after the bound goes to the restricted master's plan (the LP's columns are
    where a cheaper plan is most likely), re-priced exactly.
    """
    budget = run.budget
    deadline = budget.deadline
    run.report(h.objective, "bound")
    # A deterministic run: pricing rounds and the partition's nodes by work, not time.
    rounds = (max(1, int(CG_ROUNDS_PER_S * budget.work_s("search_before_bound")))
              if budget.deterministic else 200)
    lp = column_generation_bound(run.sub, h.pool, deadline - 0.05, max_iterations=rounds,
                                 grid=grid)
    if lp is not None:
        run.report(h.objective, "bound", force=True, bound=lp.bound)
    better = None if lp is None else repartition(
        h, lp.sorties, deadline - 0.1, SP_MAX_NODES if budget.deterministic else None)
    # Both stop by the clock too (deadline - 0.05 and - 0.1): a deterministic run whose
    # bound or re-partition ran into it was cut.
    run.cut |= budget.deterministic and budget.cut(deadline - 0.1)
    if better is not None:
        notes.append(
            f"the set partitioning over the column generation's {len(lp.sorties)} "
            f"columns lowered the plan by {100 * (1 - better.objective / h.objective):.2f} %"
        )
        h = better
    if lp is not None and lp.bound > bound:
        bound = lp.bound
        kind = CG_KIND if lp.converged else CG_KIND + ", Lagrangian before convergence"
        notes.append(
            f"bound by column generation ({lp.iterations} pricing rounds, {lp.columns} "
            f"columns, {_cg_stop(lp, budget.deterministic and lp.iterations >= rounds)})"
        )
    return h, bound, kind


# A deterministic run's column generation: pricing rounds per second of its limit's
# search share (a work limit, about what an unloaded core prices at 100 deliveries).
CG_ROUNDS_PER_S = 5

def _cg_stop(lp, by_work: bool) -> str:
    """What ended the column generation."""
    if lp.converged:
        return "converged"
    return "stopped by its work limit" if by_work else "stopped by the time limit"


LIMIT_REASON = "cannot be placed within the fleet's sortie limits (count × max_sorties_per_drone)"


def _enumerate(data: ProblemData, deadline: float,
               max_sets: int | None = None) -> exact.Columns | None:
    """Every feasible sortie with its best order, or None if that does not fit the budget
    (nor in ``max_sets`` delivery sets, a deterministic run's work limit, if given).

    Up to ``exact.MAX_DELIVERIES`` deliveries the Held-Karp enumeration (any sortie
    length; with unlimited sorties as many sets as reduced-cost fixing can take, see
    ``_exact``); beyond, the pool's enumeration of short sorties (``enumerate_all``).
    """
    n = data.num_deliveries
    if n <= exact.MAX_DELIVERIES:
        limited = data.sortie_limited
        cap = exact.MAX_COLUMNS if limited else exact.max_sets_priced(n)
        cap = cap if max_sets is None else min(cap, max_sets)
        try:
            return exact.enumerate_columns(data, deadline, cap)
        except (exact.TooLarge, TimeoutError):
            return None
    sets = enumerate_all(data, ENUMERATE_MAX_SETS if max_sets is None else min(
        ENUMERATE_MAX_SETS, max_sets), deadline)
    if sets is None:
        return None
    pool = SortiePool(data)
    pool.add_many(sets)
    if time.perf_counter() > deadline:
        return None
    cols = pool.columns()
    masks = np.zeros(len(cols), dtype=object)
    for k, (_, order, _) in enumerate(cols):
        masks[k] = sum(1 << (i - 1) for i in order)
    return exact.Columns(
        masks=masks,
        types=np.array([t for t, _, _ in cols], dtype=np.int64),
        costs=np.array([c for _, _, c in cols], dtype=float),
        orders=tuple(order for _, order, _ in cols),
    )


def _exact(data: ProblemData, cols: exact.Columns, deadline: float):
    """(sorties, proven, bound, detail) over all feasible sorties, or None."""
    n = data.num_deliveries
    # From the masks: the orders of a large enumeration are only read where used.
    if not cols.masks.size or int(np.bitwise_or.reduce(cols.masks)) != (1 << n) - 1:
        return None
    limited = data.sortie_limited
    if not limited and n <= exact.DP_MAX_DELIVERIES:
        try:
            res = exact.partition_dp(data, cols, deadline)
        except TimeoutError:
            res = None
        if res is not None:
            return res.sorties, True, res.lower_bound, f"{res.detail}, {len(cols.orders)} sorties"
    if not limited and cols.masks.dtype == np.int64 and cols.masks.size > exact_pricing.MIN_COLUMNS:
        # Too many columns for one MILP: the LP over all of them, then reduced-cost fixing.
        res = exact_pricing.price_and_fix(data, cols, deadline - 0.05)
        return None if res is None else (res.sorties, res.proven, res.lower_bound, res.detail)
    remaining = deadline - time.perf_counter() - 0.05
    if remaining <= 0.05:
        return None
    columns = [
        (int(t), tuple(o), float(c))
        for t, o, c in zip(cols.types, cols.orders, cols.costs, strict=True)
    ]
    part, out = partition_pool(data, columns, remaining)
    if out is None or out.unserved:
        return None
    sorties = tuple(
        sorted((Sortie(part.types[c], part.stops[c]) for c in out.chosen), key=lambda s: s.stops)
    )
    detail = f"HiGHS set partitioning over all {len(columns)} feasible sorties"
    if not out.optimal:
        detail += ", time limit reached before the proof"
    return sorties, out.optimal, out.bound, detail

"""``solve(data, method, time_limit_s, seed) -> Result``: the one entry point of routing."""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np

from routing.bounds.capacity import CAPACITY, capacity_bound
from routing.bounds.colgen import KIND as CG_KIND
from routing.bounds.colgen import column_generation_bound
from routing.bounds.colgen import grid_for as cg_grid_for
from routing.check.evaluate import evaluate
from routing.exact import columns as exact
from routing.exact.partition import partition_pool
from routing.model.problem_data import ProblemData
from routing.model.result import Result, Sortie
from routing.search.decompose import DECOMPOSE_MIN, solve_by_sectors
from routing.search.neighbourhood import enumerate_all
from routing.search.pool import SortiePool
from routing.search.pool_search import ProgressReporter, pool_search, repartition
from routing.time.schedule import solo_battery_reason
from routing.time.timed import needs_time, solve_timed

METHODS = ("auto", "exact", "heuristic")
_STOP_NOTE = {
    "time limit": "stopped by the wall-clock limit (plan may vary with machine load)",
    "work limit": "stopped by its deterministic work limit",
}
# Column generation prices in O(n²) per load level: up to this size it fits the budget
# (``colgen.grid_for`` decides by the time; 400 deliveries at 60 s: 97.1 % of the plan,
# the capacity bound 87.4 %).
CG_MAX = 400
CG_SHARE_OF_BUDGET = 0.7
EXACT_KIND = "set partitioning over every feasible sortie (MILP bound)"
# Beyond this many delivery sets the short-sortie enumeration gives up (memory, time).
ENUMERATE_MAX_SETS = 300_000


def unserved_reasons(data: ProblemData) -> list[tuple[int, str]]:
    """Deliveries no drone type can fly, with the reason (payload or solo battery)."""
    out = []
    q = data.payloads_kg
    for i in range(1, data.num_deliveries + 1):
        carriers = [vt for vt in data.vehicle_types if vt.carries(q[i])]
        if not carriers:
            limit = max(vt.max_payload_kg for vt in data.vehicle_types)
            out.append(
                (i, f"payload {q[i]:.6g} kg exceeds max_payload_kg {limit:.6g} of every drone")
            )
            continue
        needs = [
            data.cost.sortie_energy_j(t, [i])
            for t, vt in enumerate(data.vehicle_types)
            if vt.carries(q[i])
        ]
        if not any(vt.within_battery(e) for e, vt in zip(needs, carriers, strict=True)):
            k = int(
                np.argmin([e / vt.usable_energy_j for e, vt in zip(needs, carriers, strict=True)])
            )
            # In planner's units (Wh, km beyond range), for the type that comes closest.
            types = [t for t, vt in enumerate(data.vehicle_types) if vt.carries(q[i])]
            out.append((i, solo_battery_reason(data, i, types[k])))
    return out


def _reduce(data: ProblemData, keep: list[int]) -> ProblemData:
    return data.subset([0, *keep])


def solve(
    data: ProblemData,
    method: str = "auto",
    time_limit_s: float = 10.0,
    seed: int = 0,
    progress: Callable[[dict], None] | None = None,
    map_fn: Callable | None = None,
) -> Result:
    """Plan ``data`` with ``method`` within ``time_limit_s`` seconds.

    Parameters
    ----------
    data
        The problem.
    method
        ``"auto"`` (exact whenever every feasible sortie enumerates within a quarter of the
        budget and the proof takes at most half, else the heuristic), ``"exact"`` (prove
        optimality or report a bound and gap) or ``"heuristic"`` (sortie pool and set partitioning).
    time_limit_s
        Wall-clock budget for the whole solve.
    seed
        Seed for randomised components (the methods are deterministic for a given seed).
    progress
        Optional callable, called at most about once a second with
        ``{"best_objective", "elapsed_s", "phase"}`` while the search runs.
    map_fn
        ``map``-like callable for the sectors of a large instance (more than
        ``DECOMPOSE_MIN`` deliveries): e.g. an executor's map to run them on Dask; default
        in process.

    Raises
    ------
    ValueError
        If ``method`` or ``time_limit_s`` is invalid.
    """
    if method not in METHODS:
        raise ValueError(f"method must be one of {', '.join(METHODS)}, got {method!r}")
    if not time_limit_s > 0:
        raise ValueError(f"time_limit_s must be positive, got {time_limit_s}")
    # Time windows or shifts: plan with time (routing/time/timed.py, issue 12).
    if needs_time(data):
        return solve_timed(data, method, time_limit_s, seed, progress)
    t0 = time.perf_counter()
    deadline = t0 + time_limit_s
    unserved = unserved_reasons(data)
    dropped = {i for i, _ in unserved}
    keep = [i for i in range(1, data.num_deliveries + 1) if i not in dropped]
    sub = _reduce(data, keep)
    n = sub.num_deliveries

    report = ProgressReporter(progress, t0)

    def finish(sorties, status, bound, used, reason, stop, kind, dropped=()) -> Result:
        mapped = tuple(Sortie(s.vehicle_type, tuple(keep[i - 1] for i in s.stops)) for s in sorties)
        extra = [(keep[i - 1], why) for i, why in dropped]
        served = set(keep) - {i for i, _ in extra}
        ev = evaluate(data, mapped, served=served)
        if not ev.feasible:
            raise AssertionError(f"internal error, plan fails its check: {ev.violations[:3]}")
        lost = tuple(sorted([*unserved, *extra]))
        if lost:
            # The status rule: any unserved delivery makes the plan infeasible.
            status = "infeasible"
        # The bound covers the served deliveries; with some left out by the sortie limits
        # the plan serves fewer than the bound's problem, so no bound is given.
        lb = None if bound is None or extra else min(bound, ev.objective)
        report(ev.objective, "done", force=True)
        return Result(
            sorties=mapped,
            status=status,
            objective=ev.objective,
            lower_bound=lb,
            method=used,
            # The gap is only as good as its bound: say which one it is.
            method_reason=reason if lb is None or kind == EXACT_KIND else f"{reason}; gap "
            f"against the {kind} bound",
            unserved=lost,
            runtime_s=time.perf_counter() - t0,
            stop_reason=stop,
            bound_kind=None if lb is None else kind,
        )

    if n == 0:
        status = "infeasible" if unserved else "optimal"
        return finish((), status, 0.0, "exact", "nothing to plan", "nothing to plan", EXACT_KIND)

    if method == "auto":
        use = "exact" if n <= exact.DP_MAX_DELIVERIES else "auto"
        why = (
            f"auto: {n} deliveries ≤ {exact.DP_MAX_DELIVERIES}, exact method"
            if use == "exact"
            else "auto: exact if every feasible sortie enumerates within a quarter of the "
            "budget and the proof fits in half of it, else the sortie-pool heuristic"
        )
    else:
        use, why = method, f"{method} requested"

    cols = None
    if use in ("exact", "auto"):
        share = 1.0 if use == "exact" else 0.25
        cols = _enumerate(sub, t0 + share * time_limit_s)
        if cols is not None:
            # auto leaves at least half the budget to the heuristic if the proof fails.
            out = _exact(sub, cols, deadline if use == "exact" else t0 + 0.5 * time_limit_s)
            if out is not None and (out[1] or use == "exact"):
                sorties, proven, bound, detail = out
                return finish(
                    sorties,
                    "optimal" if proven else "feasible",
                    bound,
                    "exact",
                    f"{why}; {detail}",
                    "proven optimal" if proven else "time limit",
                    EXACT_KIND,
                )
        why += (
            "; the exact method could not finish, heuristic plan with a lower bound"
            if use == "exact"
            else "; too many sorties to prove in time, heuristic"
        )

    limited = sub.sortie_limited
    if n > DECOMPOSE_MIN and not limited:
        # The bound first (its shortest paths and spanning tree take about 12 s at 5,000
        # deliveries), then the sectors in what is left, less time for the plan's check.
        from routing.bounds import sector as sector_bound
        bound, kind = capacity_bound(sub), CAPACITY
        # A bound from the sectors' column generation where it fits the budget's share.
        lp = sector_bound.SectorBound(sub) if sector_bound.fits(sub, time_limit_s) else None
        dec = solve_by_sectors(sub, deadline - 0.3 - 0.05 * time_limit_s, time_limit_s, seed,
                               map_fn, bound=lp)
        notes = [dec.detail, _STOP_NOTE[dec.stop_reason]]
        lost = [(i, "no plan found for its sector") for i in dec.unserved]
        got = None if lp is None or lost else lp.result()
        if got is not None and got.bound > bound:
            bound, kind = got.bound, sector_bound.KIND
            notes.append(
                f"bound by column generation on {got.sub_problems} sectors and seam windows "
                f"({got.converged} converged, {got.iterations} pricing rounds), then one "
                "pricing of the whole problem with their duals"
            )
        return finish(
            dec.sorties, "feasible", bound, "heuristic",
            f"{why}; " + "; ".join(notes), dec.stop_reason, kind, lost,
        )
    # 1 − CG_SHARE_OF_BUDGET of the budget goes to the column-generation bound when a few
    # pricing rounds fit in it (far from convergence its Lagrangian is weaker than capacity).
    cg_grid = cg_grid_for(n, (1 - CG_SHARE_OF_BUDGET) * time_limit_s)
    cg = n <= CG_MAX and cg_grid is not None and sub.cost.is_linear and not limited
    search_end = t0 + (CG_SHARE_OF_BUDGET if cg else 1.0) * time_limit_s
    try:
        h = pool_search(
            sub, min(search_end, deadline - 0.05), search_end - t0, seed, report
        )
    except RuntimeError as exc:
        lost = [(i, f"no plan found: {exc}") for i in range(1, n + 1)]
        return finish((), "infeasible", None, "heuristic", f"{why}; {exc}", "time limit", None,
                      lost)
    notes = [h.detail, _STOP_NOTE[h.stop_reason]]
    lost = [(i, LIMIT_REASON) for i in h.unserved]
    if lost:
        notes.append(f"{len(lost)} deliveries left unserved by the sortie limits")
    bound, kind = capacity_bound(sub), CAPACITY
    if cg and not lost:
        report(h.objective, "bound")
        lp = column_generation_bound(sub, h.pool, deadline - 0.05, grid=cg_grid)
        # What is left of the budget: the restricted master's plan (the LP's columns are
        # where a cheaper plan is most likely), re-priced exactly.
        better = None if lp is None else repartition(h, lp.sorties, deadline - 0.1)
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
                f"columns, {'converged' if lp.converged else 'stopped by the time limit'})"
            )
    return finish(
        h.sorties, "feasible", bound, "heuristic", f"{why}; " + "; ".join(notes),
        h.stop_reason, kind, lost,
    )


LIMIT_REASON = "cannot be placed within the fleet's sortie limits (count × max_sorties_per_drone)"


def _enforce_limits(
    data: ProblemData, sorties: list[Sortie], dropped: tuple[int, ...]
) -> tuple[list[Sortie], list[tuple[int, str]]]:
    """Drop the lightest sorties of any type over its limit; report their deliveries."""
    lost = [(i, LIMIT_REASON) for i in dropped]
    out = list(sorties)
    for t, vt in enumerate(data.vehicle_types):
        lim = vt.sortie_limit
        mine = [s for s in out if s.vehicle_type == t]
        if lim is None or len(mine) <= lim:
            continue
        mine.sort(key=lambda s: (-sum(data.payloads_kg[i] for i in s.stops), s.stops))
        for s in mine[lim:]:
            out.remove(s)
            lost.extend((i, LIMIT_REASON) for i in s.stops)
    return out, lost


def limits_broken(data: ProblemData, sorties) -> bool:
    """True when some type flies more sorties than count × max_sorties."""
    for t, vt in enumerate(data.vehicle_types):
        lim = vt.sortie_limit
        if lim is not None and sum(1 for s in sorties if s.vehicle_type == t) > lim:
            return True
    return False


def _enumerate(data: ProblemData, deadline: float) -> exact.Columns | None:
    """Every feasible sortie with its best order, or None if that does not fit the budget.

    Up to ``exact.MAX_DELIVERIES`` deliveries the Held-Karp enumeration (any sortie
    length; with unlimited sorties as many sets as reduced-cost fixing can take, see
    ``_exact``); beyond, the pool's enumeration of short sorties (``enumerate_all``).
    """
    n = data.num_deliveries
    if n <= exact.MAX_DELIVERIES:
        limited = data.sortie_limited
        cap = exact.MAX_COLUMNS if limited else exact.max_sets_priced(n)
        try:
            return exact.enumerate_columns(data, deadline, cap)
        except (exact.TooLarge, TimeoutError):
            return None
    sets = enumerate_all(data, ENUMERATE_MAX_SETS, deadline)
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
    from routing.exact import pricing as exact_pricing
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

"""Planning with time: delivery windows, shifts, swaps and priorities.

``routing.solve`` sends a problem here when any delivery has a time window or any drone type
a finite shift (:func:`needs_time`). Two methods:

* **exact** (up to :data:`EXACT_MAX` deliveries): every sortie (set × order) is priced and
  reduced by :func:`routing.time.schedule.sortie_profile` to (energy, earliest useful take-off,
  latest take-off, duration); per set only the Pareto-best orders are kept. A labelling over
  (delivered set, time the drone is free again, energy) builds each drone's best day, with
  dominance on time and energy; a DP over subsets then shares the deliveries among the
  drones. It is exact: a sortie's energy does not depend on when it flies (avoidable waits
  move to the ground) and a day that is free earlier at no more energy is never worse. When
  not everything fits, it serves the most deliveries of the highest priority, then of the
  next, and so on, then least energy.
* **heuristic** (larger instances): the sortie search without time (``routing.solve`` on
  the problem with its windows and shifts removed), with the arcs between deliveries whose
  windows clash made dearer (an arc that cannot meet the next window, or forces a wait, costs
  the energy of that wait or more), then :func:`routing.time.schedule.build_schedule` as the
  scheduling repair, sorties split where hovering for a window costs more than a second
  sortie, and single deliveries moved between sorties while that saves energy and the
  schedule still fits.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from routing.check.evaluate import evaluate
from routing.check.schedule import evaluate_schedule
from routing.model.budget import Budget
from routing.model.problem_data import ProblemData, route_length_m
from routing.model.result import Result, Sortie
from routing.model.unserved import unserved_reasons
from routing.time.bound import timed_bound, untimed
from routing.time.limits import (
    bound_reserve_s,
    finish_reserve_s,
    ruin_rounds,
    untimed_part,
)
from routing.time.options import sortie_options
from routing.time.schedule import (
    TIME_TOL_S,
    Schedule,
    SortieProfile,
    build_schedule,
    profile_fits,
    shift_of,
    sortie_objective,
    sortie_profile,
    unserved_reason,
)
from routing.untimed import solve_untimed

# auto runs the exact labelling up to this many deliveries.
EXACT_MAX = 7
# A heuristic plan within this share of its bound is reported proven optimal.
PROOF_TOL = 1e-9
# The exact method refuses more (its sortie enumeration grows as Σ_k C(n,k)·k!): the
# labelling up to EXACT_MAX, CP-SAT over the enumerated sorties above.
EXACT_LIMIT = 25
# auto tries CP-SAT (up to EXACT_LIMIT deliveries) with at least this limit (s).
AUTO_CP_MIN_S = 10.0
# The labelling (exact_timed) refuses more.
LABEL_LIMIT = 9


def needs_time(data: ProblemData) -> bool:
    """Whether time constrains the plan: any window on a delivery, or any finite shift."""
    return data.has_windows or any(vt.shift_s is not None for vt in data.vehicle_types)


def solve_timed(
    data: ProblemData,
    method: str = "auto",
    budget: Budget | float = 10.0,
    seed: int = 0,
    progress: Callable[[dict], None] | None = None,
) -> Result:
    """Plan ``data`` with its windows, shifts, swaps and priorities.

    Parameters
    ----------
    data
        The problem; times come from ``data.cost``.
    method
        ``"auto"`` (exact up to :data:`EXACT_MAX` deliveries), ``"exact"`` or
        ``"heuristic"``.
    budget
        The wall-clock budget, started (``routing.solve``'s) or in seconds from now.
    seed
        Seed of the untimed search the heuristic starts from.
    progress
        Optional callable given ``{"best_objective", "elapsed_s", "phase"}``.

    Returns
    -------
    Result
        With ``schedule`` set; ``unserved`` lists every delivery left out and why.
    """
    if not isinstance(budget, Budget):
        budget = Budget.start(budget)
    first = unserved_reasons(data)
    dropped = {i for i, _ in first}
    keep = [i for i in range(1, data.num_deliveries + 1) if i not in dropped]
    use, why = _choose(method, len(keep), budget.limit_s)
    run = _Attempt(use, why, auto=method == "auto")
    if use == "exact":
        _exact(data, keep, budget, seed, run)
    if run.use != "exact":
        _heuristic_run(data, keep, budget, seed, progress, run)
    schedule = run.schedule
    if progress is not None:
        progress({"best_objective": _objective(data, schedule), "elapsed_s":
                  budget.elapsed_s(), "phase": run.use})
    schedule = _with_unserved(data, _fly_missing(data, schedule, keep), keep, first)
    objective = _objective(data, schedule)
    status = "infeasible" if schedule.unserved else ("optimal" if run.proven else "feasible")
    bound, bound_note = objective, ""
    if not run.proven:
        bound, status, bound_note = _bound(data, schedule, keep, budget, run, status)
    return Result(
        sorties=tuple(ts.sortie for ts in schedule.sorties),
        status=status,
        objective=objective,
        lower_bound=bound,
        method=run.use,
        method_reason="; ".join(x for x in (run.why, run.detail, bound_note) if x),
        unserved=schedule.unserved,
        runtime_s=budget.elapsed_s(),
        stop_reason=run.stop,
        bound_kind=run.kind,
        schedule=schedule,
    )


@dataclass
class _Attempt:
    """What :func:`solve_timed` has so far: the method, why, its schedule and how it ended."""

    use: str
    why: str
    # Whether auto chose exact (CP-SAT then has a smaller share and the heuristic follows
    # whenever it stops before its proof).
    auto: bool = False
    schedule: Schedule | None = None
    proven: bool = False
    stop: str = ""
    kind: str | None = None
    detail: str = ""
    # CP-SAT's bound when it stopped before its proof, and its plan if it left some out.
    cp_bound: float = 0.0
    cp_plan: tuple[Schedule, str] | None = None
    # Every (type, stops) the heuristic priced (its profiles' memo): the bound's columns.
    priced: dict = dataclasses.field(default_factory=dict)


def _exact(data: ProblemData, keep: list[int], budget: Budget, seed: int,
           run: _Attempt) -> None:
    """The labelling (up to EXACT_MAX deliveries) or CP-SAT; ``run.use`` becomes
    "heuristic" when it must follow."""
    if len(keep) <= EXACT_MAX:
        try:
            # The heuristic keeps at least a third of the budget should this run out.
            sorties, drones = exact_timed(data, keep, budget.until("timed_exact"))
        except TimeoutError:
            run.use = "heuristic"
            run.why += "; the exact labelling ran out of time, heuristic instead"
            return
        run.schedule = build_schedule(data, sorties, drones)
        run.proven, run.stop, run.kind = True, "proven optimal", "exact labelling"
        run.detail = "labelling over time and energy per drone, DP over subsets across drones"
        return
    # Multi-trip schedules beyond the labelling: CP-SAT over every sortie (cpsat.py).
    got = _by_cpsat(data, keep, budget, seed, run.auto)
    if isinstance(got, str):
        run.use = "heuristic"
        run.why += f"; {got}, heuristic instead"
        return
    cp, run.schedule = got
    run.detail = cp.detail
    # A schedule that could not place what CP-SAT placed is no proof (rounding). (It lists
    # only what it was given: the deliveries CP-SAT left out are added later.)
    run.proven = cp.proven and not run.schedule.unserved
    if run.proven:
        run.stop, run.kind = "proven optimal", "CP-SAT over every sortie (proof)"
        return
    # Stopped before the proof: its bound holds (the gap is certified). A plan leaving
    # deliveries out is only kept if the heuristic, in the time left, does no better.
    run.cp_bound, run.stop = cp.bound, "time limit"
    if run.schedule.unserved or cp.served < len(keep) or run.auto:
        run.cp_plan = (run.schedule, cp.detail)
        run.use = "heuristic"
        run.why += "; CP-SAT stopped before its proof, heuristic too, the better plan kept"


def _heuristic_run(data: ProblemData, keep: list[int], budget: Budget, seed: int, progress,
                   run: _Attempt) -> None:
    """The heuristic in what is left of the budget (less the bound's share)."""
    def report(schedule: Schedule, phase: str) -> None:
        if progress is not None:
            progress({"best_objective": _objective(data, schedule),
                      "elapsed_s": budget.elapsed_s(), "phase": phase})

    # The bound's time is kept back from the search (routing.time.limits), decided after
    # the untimed search, when the CPU the process gets has been seen; every sortie profile
    # the search prices (run.priced) becomes a first column of the bound.
    schedule, detail, end, cut = _heuristic(data, keep, budget, seed, report, run.priced)
    run.proven, run.kind = False, None
    # The local search runs until it converges, its deterministic work limit or the clock.
    cut = cut or time.perf_counter() >= end - finish_reserve_s(len(keep))
    run.stop = "time limit" if cut else "work limit"
    if run.stop == "time limit":
        detail += "; stopped by the wall-clock limit (plan may vary with machine load)"
    run.schedule, run.detail = schedule, detail
    if run.cp_plan is not None and _better(data, run.cp_plan[0], schedule):
        run.use, run.stop = "exact", "time limit"
        run.schedule = run.cp_plan[0]
        run.detail = f"{run.cp_plan[1]} (better than the heuristic's {detail})"


def _bound(data: ProblemData, schedule: Schedule, keep: list[int], budget: Budget,
           run: _Attempt, status: str) -> tuple[float, str, str]:
    """(bound, status, note) of an unproven plan; sets ``run.kind`` (and ``run.stop`` when
    the bound proves the plan optimal)."""
    objective = _objective(data, schedule)
    # Every timed plan has a bound: the untimed one of the deliveries it serves.
    flown = {i for ts in schedule.sorties for i in ts.sortie.stops}
    # Known before the finishing work's reserve: the plan's checks and result come after.
    bound, run.kind = timed_bound(data, flown, budget.deadline - finish_reserve_s(len(keep)),
                                  [ts.sortie.stops for ts in schedule.sorties],
                                  priced=(stops for _, stops in run.priced),
                                  limit_s=budget.limit_s)
    if run.cp_bound > bound and flown == set(keep):
        bound, run.kind = run.cp_bound, CP_KIND
    bound = min(bound, objective)
    note = f"gap against the {run.kind} bound"
    if not schedule.unserved and bound >= objective * (1 - PROOF_TOL):
        # The relaxation's optimum is flown: nothing timed can do better.
        status, run.stop = "optimal", "proven optimal"
        note = f"proven optimal: the plan meets the {run.kind} bound"
    return bound, status, note


def _better(data: ProblemData, a: Schedule, b: Schedule) -> bool:
    """Whether ``a`` leaves fewer deliveries out than ``b``, or as many at less objective."""
    return (len(a.unserved), _objective(data, a)) < (len(b.unserved), _objective(data, b))


CP_KIND = "CP-SAT's bound over every sortie (Pareto-best orders of every flyable set)"


def _by_cpsat(data: ProblemData, keep: list[int], budget: Budget, seed: int, auto: bool):
    """(CP-SAT's outcome, its schedule), or why it gave none (a string)."""
    prefix = "auto_" if auto else ""
    try:
        options = {t: sortie_options(data, t, keep, budget.until(prefix + "timed_enumerate"))
                   for t in range(len(data.vehicle_types))}
    except TimeoutError:
        return "the sortie enumeration ran out of time"
    # Imported here: OR-Tools (and the pandas it loads) costs a process that plans without
    # time windows 0.4 s it would never use (issue 18's command-line start-up).
    from routing.time.cpsat import cp_schedule

    cp = cp_schedule(data, keep, options, budget.until(prefix + "timed_cp"), seed=seed)
    if cp is None:
        return "CP-SAT found no schedule in time (or the model is too large)"
    return cp, build_schedule(data, cp.sorties, cp.drones)


def _choose(method: str, n: int, limit_s: float) -> tuple[str, str]:
    """The timed method to run first and why."""
    if method == "auto" and EXACT_MAX < n <= EXACT_LIMIT and limit_s >= AUTO_CP_MIN_S:
        use = "exact"
        why = (f"time windows or shifts; auto: {n} deliveries ≤ {EXACT_LIMIT} and a limit of "
               f"at least {AUTO_CP_MIN_S:g} s, CP-SAT first, the heuristic if it cannot prove")
    elif method == "auto":
        use = "exact" if n <= EXACT_MAX else "heuristic"
        why = (
            f"time windows or shifts; auto: {n} deliveries ≤ {EXACT_MAX}, exact labelling"
            if use == "exact"
            else f"time windows or shifts; auto: {n} deliveries > {EXACT_MAX}, sortie search "
            "with window penalties and a scheduling repair"
        )
    else:
        use, why = method, f"time windows or shifts; {method} requested"
    if use == "exact" and n > EXACT_LIMIT:
        use = "heuristic"
        why += f"; more than {EXACT_LIMIT} deliveries, heuristic instead"
    return use, why


def _fly_missing(data: ProblemData, schedule: Schedule, keep: list[int]) -> Schedule:
    """Deliveries the search left out (it stopped early, or a move dropped them), each
    flown alone where a drone still has room, so nothing that fits is reported unserved."""
    flown = {i for ts in schedule.sorties for i in ts.sortie.stops}
    listed = {j for j, _ in schedule.unserved}
    missing = [i for i in keep if i not in flown and i not in listed]
    if not missing:
        return schedule
    q = data.payloads_kg
    solos = [
        Sortie(next(t for t, vt in enumerate(data.vehicle_types) if vt.carries(q[i])), (i,))
        for i in missing
    ]
    fuller = build_schedule(data, [*(ts.sortie for ts in schedule.sorties), *solos])
    if len(fuller.unserved) < len(schedule.unserved) + len(missing):
        return fuller
    return schedule


def _with_unserved(
    data: ProblemData, schedule: Schedule, keep: list[int], first: list[tuple[int, str]]
) -> Schedule:
    """The schedule with every delivery left out and why; both independent checks pass."""
    dropped = {i for i, _ in first}
    flown = {i for ts in schedule.sorties for i in ts.sortie.stops}
    late = [(i, r) for i, r in schedule.unserved if i not in dropped]
    listed = dropped | {i for i, _ in late}
    late += [(i, unserved_reason(data, i, schedule)) for i in keep
             if i not in flown and i not in listed]
    schedule = dataclasses.replace(schedule, unserved=tuple(sorted([*first, *late])))
    # Every timed plan passes both independent checks (energy and limits; every time).
    problems = [
        *evaluate(data, [ts.sortie for ts in schedule.sorties], served=flown).violations,
        *evaluate_schedule(data, schedule).violations,
    ]
    if problems:
        raise AssertionError(f"internal error, timed plan fails its check: {problems[:3]}")
    return schedule


def _objective(data: ProblemData, schedule: Schedule) -> float:
    length = float(sum(route_length_m(data.distance_m, list(ts.sortie.stops))
                       for ts in schedule.sorties))
    return data.objective_of(schedule.energy_j, length)


# -- exact -------------------------------------------------------------------------------------


def _drone_days(data: ProblemData, t: int, options) -> dict[int, tuple[float, list]]:
    """Least objective of one drone of type ``t`` flying exactly each set, and its day.

    Labels (free-again time, objective, sorties flown, back-pointer) per set, kept Pareto
    over the first three; a label is extended by any option of a disjoint set taking off
    at max(free + swap, release) when that meets the latest take-off and the shift.
    """
    vt = data.vehicle_types[t]
    swap = float(vt.battery_swap_s)
    shift = shift_of(vt)
    limit = vt.max_sorties
    items = sorted(options.items())
    labels: dict[int, list[tuple[float, float, int, object]]] = {0: [(-1.0, 0.0, 0, None)]}
    best: dict[int, tuple[float, list]] = {}
    # Masks in increasing order: every label of a set is final before the set is extended.
    pending = [0]
    seen = {0}
    while pending:
        mask = min(pending)
        pending.remove(mask)
        for label in labels[mask]:
            free, obj, count, _ = label
            if limit is not None and count >= limit:
                continue
            for sub, opts in items:
                if sub & mask:
                    continue
                for o_obj, p in opts:
                    ready = 0.0 if count == 0 else free + swap
                    take = p.takeoff_s(ready)
                    if take is None:
                        continue
                    end = take + p.duration_s
                    if end > shift + TIME_TOL_S:
                        continue
                    new = (end, obj + o_obj, count + 1, (label, p, take))
                    bucket = labels.setdefault(mask | sub, [])
                    if any(b[0] <= end + TIME_TOL_S and b[1] <= new[1] and b[2] <= new[2]
                           for b in bucket):
                        continue
                    bucket[:] = [b for b in bucket if not (
                        end <= b[0] + TIME_TOL_S and new[1] <= b[1] and new[2] <= b[2])]
                    bucket.append(new)
                    if mask | sub not in seen:
                        seen.add(mask | sub)
                        pending.append(mask | sub)
    for mask, bucket in labels.items():
        if mask == 0:
            continue
        lab = min(bucket, key=lambda b: (b[1], b[0]))
        day = []
        while lab[3] is not None:
            prev, p, take = lab[3]
            day.append(p)
            lab = prev
        best[mask] = (min(b[1] for b in bucket), day[::-1])
    return best


def exact_timed(
    data: ProblemData, keep: list[int], deadline: float = float("inf")
) -> tuple[list[Sortie], list[int]]:
    """The optimal sorties and their drones (0-based within type), in flying order per drone.

    Serves, among the sets some fleet day can fly, the one with the most deliveries of the
    highest priority, then of the next, ..., then the least objective.

    Raises
    ------
    TimeoutError
        When ``deadline`` passes while the sorties are enumerated.
    """
    n = len(keep)
    if n > LABEL_LIMIT:
        raise ValueError(f"the exact labelling takes at most {LABEL_LIMIT} deliveries, got {n}")
    days = []
    for t, vt in enumerate(data.vehicle_types):
        single = _drone_days(data, t, sortie_options(data, t, keep, deadline))
        days.extend([(t, single)] * min(vt.count, n))
    # f[mask] = (objective, back) over the drones so far; back = (previous f, sub, drone).
    f: dict[int, tuple[float, object]] = {0: (0.0, None)}
    for d, (_, single) in enumerate(days):
        g = dict(f)
        for mask, (val, _) in f.items():
            for sub, (s_obj, _) in single.items():
                if sub & mask:
                    continue
                new = mask | sub
                if new not in g or val + s_obj < g[new][0] - 1e-12 * abs(g[new][0]):
                    g[new] = (val + s_obj, (mask, sub, d, f))
        f = g
    levels = sorted({int(data.priority[i]) for i in keep}, reverse=True)

    def key(mask: int):
        served = [keep[b] for b in range(n) if mask >> b & 1]
        return (*(sum(1 for i in served if data.priority[i] == p) for p in levels),
                -f[mask][0], -mask)

    mask = max(f, key=key)
    plan: list[tuple[int, int, list]] = []
    val, back = f[mask]
    while back is not None:
        prev_mask, sub, d, prev_f = back
        t, single = days[d]
        plan.append((t, d, single[sub][1]))
        val, back = prev_f[prev_mask]
    sorties, drones = [], []
    numbers: dict[int, int] = {}
    for t, _, day in sorted(plan, key=lambda x: x[1]):
        k = numbers.get(t, 0)
        numbers[t] = k + 1
        for p in day:
            sorties.append(Sortie(t, p.stops))
            drones.append(k)
    return sorties, drones


# -- heuristic ---------------------------------------------------------------------------------


def window_penalties_m(data: ProblemData) -> np.ndarray:
    """Extra leg length (m) on arcs i → j between deliveries whose windows clash.

    With the leg time τ (empty ground speed of the first type, plus the stop at i): if even
    leaving i as early as its window allows arrives after j's window closes, the arc is
    made as long as a round trip to the farthest delivery (it never helps); if leaving i as
    late as allowed still arrives before j opens, the forced wait is charged at the hover
    power, converted to metres at the empty drone's energy per metre.
    """
    n1 = data.distance_m.shape[0]
    cost = data.cost
    i, j = np.indices((n1, n1))
    travel = np.asarray(cost.leg_time_s(0, i, j, 0.0), dtype=float)
    travel = travel + np.asarray(cost.stop_time_s(0, i), dtype=float)
    e, lat = data.earliest_s, data.latest_s
    pen = np.zeros((n1, n1))
    impossible = e[:, None] + travel > lat[None, :] + TIME_TOL_S
    wait = e[None, :] - (lat[:, None] + travel)
    pen[impossible] = 2.0 * float(np.max(data.distance_m))
    forced = (wait > 0) & ~impossible
    if np.any(forced):
        epm = float(cost.leg_energy_j(0, 0, 1, 0.0)) / max(float(data.distance_m[0, 1]), 1e-9)
        try:
            hover_w = float(cost.hover_power_w(0, 0.0))
        except ValueError:  # a drone-less paper type has no hover power: no charge
            hover_w = 0.0
        if epm > 0:
            pen[forced] = wait[forced] * hover_w / epm
    pen[0, :] = 0.0
    pen[:, 0] = 0.0
    np.fill_diagonal(pen, 0.0)
    return pen


def _heuristic(
    data: ProblemData, keep: list[int], budget: Budget, seed: int, report,
    memo: dict | None = None,
) -> tuple[Schedule, str, float, bool]:
    """(schedule, note, the search's end, whether the clock cut a deterministic phase);
    ``memo`` (filled) holds every sortie profile it priced, keyed by (type, stops)."""
    pen = window_penalties_m(data)
    relaxed = untimed(data, data.distance_m + pen)
    # Half the time to the untimed search, the rest to the repair and the local search
    # (which is what recovers the energy the repair's splits cost); routing.time.limits.
    n = len(keep)
    res = solve_untimed(relaxed, "auto", untimed_part(
        budget, budget.deadline - bound_reserve_s(data, budget, n), n), seed)
    cut = budget.deterministic and res.stop_reason == "time limit"
    deadline = budget.deadline - bound_reserve_s(data, budget, n)
    start = list(res.sorties)
    source = (
        f"untimed search ({res.method}) with window-clash penalties on "
        f"{int(np.count_nonzero(pen))} arcs"
    )
    if {i for s in start for i in s.stops} != set(keep):
        # The search planned less than every flyable delivery (e.g. out of time): start
        # from the greedy construction instead, which always covers them.
        from routing.search.construct import greedy_sorties

        start = greedy_sorties(untimed(data))
        source = f"greedy construction (the untimed search planned too little: {res.stop_reason})"
    memo = {} if memo is None else memo
    end = deadline - finish_reserve_s(n)
    schedule, splits, built, stopped = _repair(data, start, end, memo)
    cut = cut or (budget.deterministic and stopped)
    report(schedule, "timed: scheduling repair")
    schedule, added = _reserve(data, schedule, end, memo)
    schedule, moved = _relocate(data, schedule, end, memo)
    schedule, more = _reserve(data, schedule, end, memo)
    added += more
    schedule, rounds, kept = _ruin_recreate(data, schedule, end, memo, seed,
                                            ruin_rounds(budget, n))
    detail = f"{source}, {built}scheduling repair"
    if splits:
        detail += f", {splits} sorties split where hovering for a window cost more"
    if added:
        detail += f", {added} left-over deliveries fitted into sorties"
    if moved:
        detail += f", {moved} local-search moves (relocate, swap, merge)"
    if rounds:
        detail += f", {rounds} ruin-and-recreate rounds ({kept} kept)"
    return schedule, detail, deadline, cut


def _repair(data: ProblemData, start: list[Sortie], end: float,
            memo: dict) -> tuple[Schedule, int, str, bool]:
    """(schedule, sorties split, note, whether the deadline cut the construction): the
    better of the window-aware construction's plan and the untimed plan split where it
    hovers, each through the scheduling repair.

    The window-aware construction (``routing.search.construct_timed``) gets up to half the
    time left; the split repair alone is what remains when it is cut short or does worse
    (the fleet's day may be what binds, not the windows).
    """
    from routing.search.construct_timed import window_aware_sorties

    now = time.perf_counter()
    shaped, build = window_aware_sorties(data, start, now + 0.5 * max(0.0, end - now), memo)
    aware = build_schedule(data, shaped, profiles=memo)
    # The scheduling repair may re-order or split and so create new waits: alternate.
    sorties, splits = split_waits(data, start)
    schedule = build_schedule(data, sorties, profiles=memo)
    for _ in range(3):
        sorties, k = split_waits(data, [ts.sortie for ts in schedule.sorties])
        if not k:
            break
        splits += k
        schedule = build_schedule(data, sorties, profiles=memo)
    if not _better(data, schedule, aware):
        return aware, 0, build.detail() + ", ", build.stopped
    return schedule, splits, "", build.stopped


def split_waits(data: ProblemData, sorties: list[Sortie]) -> tuple[list[Sortie], int]:
    """Split sorties before a stop they must hover at, when two sorties cost less.

    A sortie's forced wait comes from windows of non-adjacent stops, which the arc
    penalties do not see. For each such sortie the best of: the stops re-ordered by window,
    or cut into two sorties just before a waiting stop (recursively), by objective.
    """
    out: list[Sortie] = []
    splits = 0
    work = list(sorties)
    while work:
        s = work.pop(0)
        p = sortie_profile(data, s.vehicle_type, s.stops)
        if p.wait_energy_j <= 0 or len(s.stops) < 2:
            out.append(s)
            continue
        best = (sortie_objective(data, p), [s])
        for k, w in enumerate(p.wait_s):
            if w <= 0 or k == 0:
                continue
            parts = [Sortie(s.vehicle_type, s.stops[:k]), Sortie(s.vehicle_type, s.stops[k:])]
            profs = [sortie_profile(data, x.vehicle_type, x.stops) for x in parts]
            if all(profile_fits(data, q) for q in profs):
                obj = sum(sortie_objective(data, q) for q in profs)
                if obj < best[0]:
                    best = (obj, parts)
        if len(best[1]) > 1:
            splits += 1
            work[:0] = best[1]
        else:
            out.append(s)
    return out, splits


def _reserve(data: ProblemData, schedule: Schedule, deadline: float, memo: dict):
    """Fit deliveries the repair left over into existing sorties, highest priority first.

    Each is tried at every position of every sortie that can carry it, cheapest first; a
    try is kept when the re-built schedule then leaves fewer deliveries over.
    """
    q = data.payloads_kg
    added = 0
    for j, _ in sorted(schedule.unserved, key=lambda u: (-data.priority[u[0]], u[0])):
        if time.perf_counter() > deadline:
            break
        sorties = [ts.sortie for ts in schedule.sorties]
        cands = []
        for ti, s in enumerate(sorties):
            if not data.vehicle_types[s.vehicle_type].carries(
                float(sum(q[x] for x in s.stops)) + float(q[j])
            ):
                continue
            for pos in range(len(s.stops) + 1):
                stops = (*s.stops[:pos], j, *s.stops[pos:])
                key = (s.vehicle_type, stops)
                if key not in memo:
                    memo[key] = sortie_profile(data, *key)
                if profile_fits(data, memo[key]):
                    cands.append((sortie_objective(data, memo[key]), ti, stops))
        for _, ti, stops in sorted(cands)[:5]:
            trial = [x for k, x in enumerate(sorties) if k != ti]
            trial.append(Sortie(sorties[ti].vehicle_type, stops))
            sched = build_schedule(data, trial, profiles=memo)
            if len(sched.unserved) < len(schedule.unserved):
                schedule = sched
                added += 1
                break
    return schedule, added


# Ruin and recreate removes a delivery and this many of its nearest neighbours.
RUIN_SIZE = 8


def _nearest(data: ProblemData, count: int) -> dict[int, list[int]]:
    """Each delivery's ``count`` nearest other deliveries."""
    n = data.num_deliveries
    order = np.argsort(data.distance_m[1:, 1:], axis=1, kind="stable")
    # Only the first count + 1 of each row are read (j itself is among them at most once):
    # reading whole rows was O(n²) Python work, 0.3 s and more at 1,000 deliveries.
    return {
        j: [int(k) + 1 for k in order[j - 1, :count + 1] if int(k) + 1 != j][:count]
        for j in range(1, n + 1)
    }


def _ruin_recreate(data: ProblemData, schedule: Schedule, deadline: float, memo: dict,
                   seed: int, max_rounds: int | None = None) -> tuple[Schedule, int, int]:
    """Use the time left: remove a cluster of deliveries, re-insert each at its cheapest
    feasible place (or alone), run the local search, keep the result if it is better.

    Seeded by ``seed``; how many rounds run depends on the time left (wall clock), or at
    most ``max_rounds`` (a deterministic run's work limit, routing.time.limits).
    """
    if time.perf_counter() >= deadline or max_rounds == 0:
        return schedule, 0, 0
    rng = np.random.default_rng(seed)
    near = _nearest(data, RUIN_SIZE - 1)
    # The local search's neighbours, once: an argsort over every delivery (O(n² log n)).
    local = _nearest(data, RELOCATE_NEIGHBOURS)
    q = data.payloads_kg
    best, best_obj = schedule, _objective(data, schedule)
    rounds = kept = 0

    def profile(t: int, stops: tuple[int, ...]) -> SortieProfile:
        if (t, stops) not in memo:
            memo[(t, stops)] = sortie_profile(data, t, stops)
        return memo[(t, stops)]

    while time.perf_counter() < deadline and (max_rounds is None or rounds < max_rounds):
        flown = sorted(i for ts in best.sorties for i in ts.sortie.stops)
        if len(flown) < 2:
            break
        rounds += 1
        j0 = int(rng.choice(flown))
        removed = [j0, *(k for k in near[j0] if k in set(flown))]
        rng.shuffle(removed)
        sorties = [Sortie(ts.sortie.vehicle_type,
                          tuple(x for x in ts.sortie.stops if x not in removed))
                   for ts in best.sorties]
        sorties = [x for x in sorties if x.stops]
        for j in sorted(removed, key=lambda i: -data.priority[i]):
            choice = None  # (delta, index or None for a new sortie, sortie)
            for t in range(len(data.vehicle_types)):
                if not data.vehicle_types[t].carries(float(q[j])):
                    continue  # a mixed fleet's light type: never priced with a parcel too heavy
                p = profile(t, (j,))
                if profile_fits(data, p):
                    cand = (sortie_objective(data, p), -1, Sortie(t, (j,)))
                    choice = cand if choice is None or cand[0] < choice[0] else choice
            for k, x in enumerate(sorties):
                t = x.vehicle_type
                if not set(near[j]) & set(x.stops) or not data.vehicle_types[t].carries(
                    float(sum(q[y] for y in x.stops)) + float(q[j])
                ):
                    continue
                old = sortie_objective(data, profile(t, x.stops))
                for pos in range(len(x.stops) + 1):
                    stops = (*x.stops[:pos], j, *x.stops[pos:])
                    p = profile(t, stops)
                    if profile_fits(data, p):
                        delta = sortie_objective(data, p) - old
                        if choice is None or delta < choice[0]:
                            choice = (delta, k, Sortie(t, stops))
            if choice is None:
                break  # j fits nowhere now: give up this round
            if choice[1] >= 0:
                sorties[choice[1]] = choice[2]
            else:
                sorties.append(choice[2])
        # The deadline before the O(n) re-build: a round begun just before it ends here.
        if sorted(i for x in sorties for i in x.stops) != flown or (
                time.perf_counter() > deadline):
            continue
        sched = build_schedule(data, sorties, profiles=memo)
        if len(sched.unserved) > len(best.unserved):
            continue
        sched, _ = _relocate(data, sched, deadline, memo, local)
        if len(sched.unserved) <= len(best.unserved) and (
            _objective(data, sched) < best_obj * (1 - 1e-9)
        ):
            best, best_obj = sched, _objective(data, sched)
            kept += 1
    return best, rounds, kept


# Relocation tries the sorties holding one of this many nearest deliveries.
RELOCATE_NEIGHBOURS = 12


def _relocate(data: ProblemData, schedule: Schedule, deadline: float, memo: dict,
              near: dict[int, list[int]] | None = None):
    """Local search over the sorties, every move checked by re-building the schedule.

    Passes over the deliveries; for delivery j the moves are: j to any position of a sortie
    holding one of its nearest neighbours, or of its own sortie; j swapped with such a
    neighbour k; j's sortie merged with k's (either order). Each move is priced on the
    sorties it changes (profiles, remembered); the best few are tried by re-building the
    whole schedule, and the first that places as much as before at a lower objective is
    kept. Stops when a pass finds nothing, or at the deadline. ``near``: each delivery's
    ``RELOCATE_NEIGHBOURS`` nearest (:func:`_nearest`), if the caller has them.
    """
    near = _nearest(data, RELOCATE_NEIGHBOURS) if near is None else near
    sorties = [ts.sortie for ts in schedule.sorties]
    base = _objective(data, schedule)
    moved = 0
    improved = True
    while improved and time.perf_counter() < deadline:
        improved = False
        for j in sorted(i for s in sorties for i in s.stops):
            if time.perf_counter() > deadline:
                break
            where = {i: k for k, s in enumerate(sorties) for i in s.stops}
            if j not in where:
                continue
            found = _moves(data, memo, sorties, near, j, where, base)
            for _, change in sorted(found, key=lambda m: m[0])[:3]:
                if time.perf_counter() > deadline:
                    break  # each try re-builds the whole schedule: none past the deadline
                trial = [x for k, x in enumerate(sorties) if k not in change]
                trial += [Sortie(sorties[k].vehicle_type, stops)
                          for k, stops in sorted(change.items()) if stops]
                sched = build_schedule(data, trial, profiles=memo)
                if len(sched.unserved) <= len(schedule.unserved) and (
                    _objective(data, sched) < base
                ):
                    sorties = [ts.sortie for ts in sched.sorties]
                    schedule, base = sched, _objective(data, sched)
                    moved += 1
                    improved = True
                    break
    return schedule, moved


def _moves(data: ProblemData, memo: dict, sorties: list[Sortie], near: dict[int, list[int]],
           j: int, where: dict[int, int], base: float):
    """(delta, {sortie index: new stops}) of every move of j that prices lower (see
    :func:`_relocate`); prices from the remembered profiles ``memo``."""
    q = data.payloads_kg

    def price(t: int, stops: tuple[int, ...]) -> tuple[float, bool]:
        if not stops:
            return 0.0, True
        key = (t, stops)
        if key not in memo:
            memo[key] = sortie_profile(data, t, stops)
        p = memo[key]
        return sortie_objective(data, p), profile_fits(data, p)

    def load(stops) -> float:
        return float(sum(q[x] for x in stops))

    si = where[j]
    src = sorties[si]
    t = src.vehicle_type
    rest = tuple(x for x in src.stops if x != j)
    out = []

    def consider(change: dict[int, tuple[int, ...]]) -> None:
        delta = 0.0
        for k, stops in change.items():
            tk = sorties[k].vehicle_type
            obj, ok = price(tk, stops)
            if not ok:
                return
            delta += obj - price(tk, sorties[k].stops)[0]
        if delta < -1e-9 * base:
            out.append((delta, change))

    for pos in range(len(rest) + 1):
        stops = (*rest[:pos], j, *rest[pos:])
        if stops != src.stops:
            consider({si: stops})
    seen = set()
    for k in near[j]:
        ti = where.get(k)
        if ti is None or ti == si:
            continue
        dst = sorties[ti]
        vt = data.vehicle_types[dst.vehicle_type]
        if ti not in seen:
            seen.add(ti)
            if vt.carries(load(dst.stops) + float(q[j])):
                for pos in range(len(dst.stops) + 1):
                    consider({si: rest, ti: (*dst.stops[:pos], j, *dst.stops[pos:])})
            if vt.carries(load(dst.stops) + load(src.stops)):
                consider({si: (), ti: (*dst.stops, *src.stops)})
                consider({si: (), ti: (*src.stops, *dst.stops)})
        swapped_src = tuple(k if x == j else x for x in src.stops)
        swapped_dst = tuple(j if x == k else x for x in dst.stops)
        if data.vehicle_types[t].carries(load(swapped_src)) and vt.carries(
            load(swapped_dst)
        ):
            consider({si: swapped_src, ti: swapped_dst})
    return out


__all__ = [
    "EXACT_MAX",
    "exact_timed",
    "needs_time",
    "solve_timed",
    "sortie_options",
    "unserved_reason",
    "window_penalties_m",
]

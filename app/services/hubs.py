"""Plans from several depots (issue 20): one problem per hub, planned exactly together.

Each hub's problem is the request with that hub as its depot (:func:`build_problem` on a
copy), so every leg, stop and path is priced and reported as for one depot; the exact
method, or the heuristic over every hub's own plan (:mod:`routing.multi_depot`), decides
which hub serves each delivery. With time windows or shifts, each delivery goes to its
nearest hub and each hub is planned in time (:func:`routing.multi_depot.solve_hubs_timed`):
heuristic only, so ``solver.method`` exact is then a 422 naming ``depots``.
"""

from __future__ import annotations

import time

from app.schemas.routes import BaselinesOut, PlanRequest, PlanResponse, UnservedOut
from app.services.airspace import AirspaceLegs, unserved_reason
from app.services.problem import build_problem
from app.services.report import (
    finite,
    report_sorties,
    reported,
    response_totals,
    unserved_out,
    with_payload_limit,
)
from energy import InfeasibleError
from routing.exact.columns import DP_MAX_DELIVERIES, MAX_DELIVERIES, TooLarge
from routing.multi_depot import (
    HubPlan,
    Hubs,
    evaluate_hubs,
    solve_hubs_exact,
    solve_hubs_heuristic,
    solve_hubs_timed,
)
from routing.multi_depot_bound import hubs_bound

# The share of the time limit the heuristic leaves to the lower bound (column generation
# over every hub's sorties), and the share of the limit by which the bound must be known
# (the rest is the report's).
BOUND_SHARE = 0.15
BOUND_UNTIL = 0.95
EXACT_KIND = "set partitioning over every hub's feasible sorties (MILP bound)"


def _refuse_unsupported(req: PlanRequest) -> None:
    """422 at ``depots`` for what several depots cannot be planned with yet."""
    n = len(req.deliveries)
    why = None
    if req.solver.method == "exact" and n > MAX_DELIVERIES:
        why = (f"the exact method plans several depots up to {MAX_DELIVERIES} deliveries "
               f"(this plan: {n}); use method auto or heuristic")  # fmt: skip
    elif req.solver.method == "exact" and _timed(req):
        why = ("several depots with time windows or shifts are planned by the heuristic "
               "only (each delivery's nearest hub, then each hub in time); use method auto "
               "or heuristic")  # fmt: skip
    if why is not None:
        raise InfeasibleError(f"{why}: plan each depot's deliveries on their own, or use one "
                              "depot", field="depots")  # fmt: skip


def _timed(req: PlanRequest) -> bool:
    """Whether time binds the plan: a window or a shift (swaps alone only space sorties)."""
    return any(d.time_window is not None for d in req.deliveries) or any(
        e.shift_s is not None for e in req.fleet)


def hub_problems(req: PlanRequest, *, share_legs: bool = True
                 ) -> tuple[Hubs, list[PlanRequest], list[list[str]], list[str]]:  # fmt: skip
    """(hubs, each hub's single-depot request, each hub's location ids, fleet labels).

    ``share_legs``: a planar request's hubs read their legs around the no-fly zones off one
    table over every hub and delivery (:func:`_shared_legs`), bit for bit the tables each
    hub would build on its own (False builds those, as lat/lon requests always do).
    """
    names = [h.id for h in req.depots]
    shared = _shared_legs(req) if share_legs else None
    n, at = len(req.deliveries), len(req.depots)
    requests, problems, ids = [], [], []
    labels: list[str] = []
    for h, hub in enumerate(req.depots):
        one = req.model_copy(update={"depot": hub, "depots": None})
        one._airspace_legs = None  # its own legs, projected about its own depot
        legs = None if shared is None else shared.restricted([h, *range(at, at + n)])
        data, _, _, labels, hub_ids = build_problem(one, legs)
        requests.append(one)
        problems.append(data)
        ids.append(hub_ids)
    home = tuple(names.index(e.depot) for e in req.fleet)
    return Hubs(tuple(problems), home), requests, ids, labels


def _shared_legs(req: PlanRequest) -> AirspaceLegs | None:
    """The legs around the zones between ``[*hubs, *deliveries]`` of a planar request with
    zones, else None. Each entry depends only on its own pair of places, so every hub's
    share is its own table; a lat/lon hub projects about itself, so there each hub builds
    its own (one common projection would move the answers, if slightly)."""
    if (req.airspace is None or not req.airspace.no_fly_zones or req.distance_matrix_m is not None
            or any(h.kind == "geo" for h in req.depots)):  # fmt: skip
        return None
    return AirspaceLegs.build([*req.depots, *req.deliveries], req.airspace)


def reported_hub_sorties(hubs: Hubs, requests, ids, labels, sorties, *, drones=None,
                         pins=None, repair: bool = True):
    """``sorties`` reported in their order, each on its hub's problem and schedule:
    ``(rows, days, makespan_s, wait_energy_j, unserved)``, the days' sortie numbers those of
    the rows; ``drones`` and ``pins`` (by index into ``sorties``) and ``repair`` as
    :func:`report_sorties`; ``unserved`` what the hubs' schedules could not place."""
    rows: list = [None] * len(sorties)
    days, lost = [], []
    makespan = wait_j = 0.0
    for h, data in enumerate(hubs.problems):
        at = [k for k, s in enumerate(sorties) if hubs.home[s.vehicle_type] == h]
        if not at:
            continue
        hub_rows, sched, hub_days = report_sorties(
            requests[h], data, labels, ids[h], [sorties[k] for k in at],
            drones=None if drones is None else [drones[k] for k in at], repair=repair,
            pins={n: pins[k] for n, k in enumerate(at) if k in pins} if pins else None,
            depot=ids[h][0])  # fmt: skip
        for n, row in enumerate(hub_rows):
            rows[at[n]] = row
        for day in hub_days:
            if not day.sorties:
                continue
            day.sorties = [at[k] for k in day.sorties]
            for st in day.stops:
                st.sortie = at[st.sortie]
            days.append(day)
        makespan = max(makespan, sched.makespan_s)
        wait_j += sched.wait_energy_j
        lost += [(i, why, h) for i, why in sched.unserved]
    return rows, days, makespan, wait_j, lost


def _solve(req: PlanRequest, hubs: Hubs, t0: float) -> tuple[HubPlan, str]:
    """The exact plan (exact, or auto up to the DP's size, falling back on the heuristic
    when it does not fit), else the heuristic; and which it was."""
    n = len(req.deliveries)
    method = req.solver.method
    left = max(0.1, req.solver.time_limit_s - (time.perf_counter() - t0))
    if method == "exact" or (method == "auto" and n <= DP_MAX_DELIVERIES):
        try:
            return solve_hubs_exact(hubs, left if method == "exact" else 0.5 * left), "exact"
        except (TooLarge, TimeoutError) as exc:
            if method == "exact":
                raise InfeasibleError(f"several depots: the exact plan did not fit the time "
                                      f"limit ({exc}); raise solver.time_limit_s",
                                      field="depots") from None  # fmt: skip
    left = max(0.1, req.solver.time_limit_s * (1 - BOUND_SHARE) - (time.perf_counter() - t0))
    return solve_hubs_heuristic(hubs, left, seed=req.solver.seed), "heuristic"


def bound_fields(req: PlanRequest, hubs: Hubs, sorties, unserved, objective: float,
                 t0: float, *, proven: bool = False, timed: bool = False) -> dict:
    """The response's ``lower_bound_j``, ``lower_bound``, ``gap`` and ``bound_kind`` of a
    plan over ``hubs`` flying ``sorties`` (global types) at ``objective``.

    The bound (:func:`routing.multi_depot_bound.hubs_bound`) covers the deliveries flown;
    untimed, a plan that leaves out some delivery a hub could fly (sortie limits) serves
    fewer than that bound's problem allows, so none is given (as with one depot).
    """
    served = {i for s in sorties for i in s.stops}
    if not timed and any(_flyable(hubs, i) for i in unserved):
        return {"lower_bound_j": None, "lower_bound": None, "gap": None, "bound_kind": None}
    if proven:
        bound, kind = objective, EXACT_KIND
    else:
        deadline = t0 + BOUND_UNTIL * req.solver.time_limit_s
        bound, kind = hubs_bound(hubs, served, deadline,
                                 [(s.vehicle_type, s.stops) for s in sorties], timed=timed)
    bound = min(bound, objective)  # never above the plan it bounds (rounding)
    gap = (objective - bound) / objective if objective > 0 else 0.0
    return {"lower_bound_j": None if hubs.problems[0].length_objective else finite(bound),
            "lower_bound": finite(bound), "gap": finite(max(0.0, gap)), "bound_kind": kind}


def _flyable(hubs: Hubs, i: int) -> bool:
    """Whether some type can fly delivery ``i`` alone from its hub."""
    return any(hubs.problems[h].can_fly(t, [i]) for t, h in enumerate(hubs.home))


def plan_hubs(req: PlanRequest, started_at: float | None = None) -> PlanResponse:
    """POST /v1/routes/plan with several ``depots``: the exact plan over all hubs.

    Raises
    ------
    InfeasibleError
        ``depots`` for a request several depots cannot be planned with yet; as
        :func:`app.services.plan.plan` otherwise.
    """
    t0 = time.perf_counter() if started_at is None else float(started_at)
    _refuse_unsupported(req)
    hubs, requests, ids, labels = hub_problems(req)
    if _timed(req):
        return _plan_timed(req, hubs, requests, ids, labels, t0)
    result, how = _solve(req, hubs, t0)
    ev = evaluate_hubs(hubs, result.sorties, served={i for s in result.sorties for i in s.stops})
    # Reported hub by hub (each hub's sorties in the plan's order), as before.
    mine = sorted(result.sorties, key=lambda s: hubs.home[s.vehicle_type])
    out, days, makespan, wait_j, _ = reported_hub_sorties(hubs, requests, ids, labels, mine)
    status = "infeasible" if not result.sorties and result.unserved else (
        "optimal" if result.proven else "feasible")
    data = hubs.problems[0]
    reason = "every hub's types fly no sortie that takes this delivery"
    return reported(PlanResponse(
        status=status,
        **response_totals(req, ev, out, days, makespan, wait_j),
        method="heuristic" if how == "heuristic" else "exact",
        method_reason=f"several depots ({len(hubs.problems)}): " + (
            "each hub's feasible sorties enumerated, one set partitioning over all of them"
            if how == "exact" else "every delivery planned from each hub, one set "
            "partitioning over those plans' sorties and candidates"),
        stop_reason="proven optimal" if result.proven else "time limit",
        **bound_fields(req, hubs, result.sorties, result.unserved, ev.objective, t0,
                       proven=result.proven),
        runtime_s=time.perf_counter() - t0,
        unserved=[UnservedOut(id=ids[0][i], reason=unserved_reason(
            requests[0], i, with_payload_limit(data, reason))) for i in result.unserved],
        baselines=BaselinesOut(),
    ), req.start_time)


def _plan_timed(req: PlanRequest, hubs: Hubs, requests, ids, labels, t0: float) -> PlanResponse:
    """A several-depot plan with windows or shifts (:func:`solve_hubs_timed`), each hub's
    sorties scheduled on its drones as the solver flew them and as evaluate checks them."""
    left = max(0.1, req.solver.time_limit_s - (time.perf_counter() - t0))
    method = "heuristic" if req.solver.method == "heuristic" else "auto"
    result = solve_hubs_timed(hubs, (0.9 - BOUND_SHARE) * left, seed=req.solver.seed,
                              method=method)
    sorties, drones, lost = list(result.sorties), list(result.drones), list(result.unserved)
    while True:  # pinned in take-off order, each sortie fits as the hub's solver placed it
        out, days, makespan, wait_j, late = reported_hub_sorties(
            hubs, requests, ids, labels, sorties, drones=drones, repair=False)
        if not late:
            break
        # A guard, never expected: a sortie its drone cannot fly is left out, not reported.
        bad = {i for i, _, _ in late}
        keep = [k for k, s in enumerate(sorties) if not bad & set(s.stops)]
        lost += [(i, why, h) for i, why, h in late]
        sorties, drones = [sorties[k] for k in keep], [drones[k] for k in keep]
    ev = evaluate_hubs(hubs, sorties, served={i for s in sorties for i in s.stops})
    unserved = [u for i, why, h in sorted(lost)
                for u in unserved_out(requests[h], hubs.problems[h], ids[h], [(i, why)])]
    return reported(PlanResponse(
        status="infeasible" if unserved else "feasible",
        **response_totals(req, ev, out, days, makespan, wait_j),
        method="heuristic",
        method_reason=f"several depots ({len(hubs.problems)}) in time: each delivery from its "
        "nearest hub that can fly it, each hub planned in time with its own drones and its "
        "share of the budget, what a hub leaves out offered to the next hub",
        stop_reason="time limit",
        **bound_fields(req, hubs, sorties, [i for i, _, _ in lost], ev.objective, t0,
                       timed=True),
        runtime_s=time.perf_counter() - t0,
        unserved=unserved,
        baselines=BaselinesOut(),
    ), req.start_time)


def plans_several_depots(req: PlanRequest) -> bool:
    """Whether ``req`` names more than one depot (then :func:`plan_hubs` plans it)."""
    return req.depots is not None and len(req.depots) > 1


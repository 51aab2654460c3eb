"""POST /v1/routes/plan as a plain function: request in, plan out.

Builds a :class:`routing.ProblemData` from the request (:mod:`app.services.problem`), solves
it, and reports every leg and stop as the routing cost model prices it
(:mod:`app.services.report`): the service computes no energy of its own. The baselines
(:mod:`app.services.baselines`) re-plan for shortest distance and fly that plan with the
same cost model, at optimal speeds and at one fixed airspeed.
"""

from __future__ import annotations

import time

import routing
from app.schemas.routes import (
    PlanRequest,
    PlanResponse,
)
from app.services import cache
from app.services.baselines import plan_baselines
from app.services.cache import answer_key
from app.services.hubs import plan_hubs, plans_several_depots
from app.services.problem import build_problem
from app.services.report import (
    finite,
    report_sorties,
    reported,
    response_totals,
    unserved_out,
)
from routing.model.budget import Budget


def plan(req: PlanRequest, progress=None, started_at: float | None = None) -> PlanResponse:
    """POST /v1/routes/plan.

    Parameters
    ----------
    req
        The plan request.
    progress
        Optional callable receiving ``{"best_objective", "elapsed_s", "phase"}`` during the
        solve (see ``routing.solve``).
    started_at
        ``time.perf_counter()`` value the request started at (default now): the budget
        ``solver.time_limit_s`` counts from it, so a caller's own start-up (or an HTTP
        request's body, parse and queue, ``app.jobs.runner``) is inside it.

    Raises
    ------
    InfeasibleError
        If a fleet entry's drone has no feasible optimum, or the conditions cannot be
        flown (``field`` names it).
    """
    t0 = time.perf_counter()
    if plans_several_depots(req):  # one problem per hub, planned together (issue 20)
        return plan_hubs(req, started_at)
    # Jobs pass a progress hook and want to see the solve; repeated sync plans hit the cache.
    key = answer_key(req) if progress is None else None
    if (hit := cache.cached(key)) is not None:
        return hit.model_copy(update={"runtime_s": time.perf_counter() - t0})
    # One budget (routing.model.budget), counted from the request's start: the solves get the
    # limit less the report's reserve, the main solve its share when a baseline follows.
    opts = req.solver
    start = t0 if started_at is None else float(started_at)
    budget = Budget(float(opts.time_limit_s), start, bool(opts.deterministic))
    data, drones, _, labels, ids = build_problem(req)
    solving = budget.shortened(
        max(0.05, budget.limit_s - budget.report_reserve_s(data.num_deliveries))
    )
    # An energy plan's baseline stays out of the plan's budget (issue 17): partitioned by
    # distance from the plan's own pool when the method keeps one; else a distance solve
    # in what the plan left unused, unless the caller asked for one with its own share.
    baseline = opts.baseline if not data.length_objective else "off"
    own_share = baseline == "solve" and not routing.keeps_candidates(data)
    main_limit = solving.share("plan_main") if own_share else solving.limit_s
    result = routing.solve(data, opts.method, main_limit, seed=opts.seed, progress=progress,
                           deterministic=opts.deterministic, started_at=budget.t0)
    main_eval = result.evaluation or routing.evaluate(  # the solve's own check, else one
        data, result.sorties, served={s for st in result.sorties for s in st.stops})
    # A deterministic request's baseline gets its share of the limit, not what the clock
    # leaves, so that it too is the same under any load.
    remaining = (max(0.05, solving.limit_s - main_limit) if budget.deterministic
                 else max(0.0, solving.remaining_s()))
    baselines, base_exact = plan_baselines(
        req, data, drones, labels, result, main_eval.total_energy_j, remaining,
        solve_allowed=own_share or (baseline == "auto" and not budget.deterministic),
    )
    sorties_out, sched, days = report_sorties(
        req, data, labels, ids, result.sorties, getattr(result, "schedule", None)
    )
    answer = reported(PlanResponse(
        status=result.status,
        **response_totals(req, main_eval, sorties_out, days, sched.makespan_s,
                          sched.wait_energy_j),
        lower_bound_j=None if data.length_objective else finite(result.lower_bound),
        lower_bound=finite(result.lower_bound),
        gap=finite(result.gap),
        method=result.method,
        method_reason=result.method_reason,
        stop_reason=result.stop_reason,
        # Asked for: deterministic unless the hard cap, not the work, ended the search.
        deterministic=(result.stop_reason != "time limit") if opts.deterministic else None,
        bound_kind=result.bound_kind,
        runtime_s=budget.elapsed_s(),
        unserved=unserved_out(req, data, ids, result.unserved),
        baselines=baselines,
    ), req.start_time)
    if result.status == "optimal" and base_exact:
        # Proven optimal, baselines included: the same request always gets this answer.
        cache.keep(key, answer)
    return answer

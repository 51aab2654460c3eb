"""POST /v1/routes/evaluate as a plain function: the request's own sorties, priced and checked."""

from __future__ import annotations

import time

import routing
from app.problems import DeadlineExceeded
from app.schemas.routes import (
    EvaluateRequest,
    PlanResponse,
    UnservedOut,
)
from app.services.admission import given_sorties
from app.services.airspace import unserved_reason
from app.services.given import flyable, given_answer, violations_of
from app.services.hubs import plans_several_depots
from app.services.problem import build_problem
from app.services.report import (
    report_sorties,
)
from routing.model.budget import Budget

# The report (paths, the drones' schedule) costs about this many times the pricing per
# sortie (measured: about as long, on 2,000 sorties in wind); sets whether it can finish.
REPORT_PER_PRICING = 1.0


def _in_time(budget: Budget | None, n: int, need_s: float = 0.0) -> None:
    """Raise ``DeadlineExceeded`` when ``need_s`` more seconds, and the answer's reserve, do
    not fit before the deadline: a 504 now, at the deadline, not one far past it."""
    if budget is None or budget.remaining_s() - budget.report_reserve_s(n) >= need_s:
        return
    raise DeadlineExceeded(
        f"evaluating {n} sorties cannot finish within the deadline of {budget.limit_s:g} s "
        "from the request's arrival (DRONEROUTE_SYNC_EVALUATE_TIMEOUT_S); submit it as a "
        'job (POST /v1/jobs with kind "evaluate")'
    )


def evaluate(
    req: EvaluateRequest, started_at: float | None = None, deadline_s: float | None = None
) -> PlanResponse:
    """POST /v1/routes/evaluate: price and check the request's own sorties.

    The same cost model as the planner prices every leg and stop; the answer has the plan's
    shape, with ``status`` ``feasible`` or ``infeasible`` and every broken limit in
    ``violations`` (unserved deliveries also in ``unserved``).

    Parameters
    ----------
    req
        The request.
    started_at
        ``time.perf_counter()`` value the request started at (default now).
    deadline_s
        Seconds from ``started_at`` the answer must be ready in (a synchronous evaluate);
        None: no deadline.

    Raises
    ------
    InfeasibleError
        For bad input: an unknown drone (``sorties.i.drone``), stop id
        (``sorties.i.stops.j``) or depot (``sorties.i.depot``), or a fleet or conditions
        that cannot be flown.
    DeadlineExceeded
        When the evaluation cannot finish within ``deadline_s`` (a 504).
    """
    t0 = time.perf_counter() if started_at is None else float(started_at)
    budget = None if deadline_s is None else Budget(float(deadline_s), t0)
    if plans_several_depots(req):  # each sortie priced from its own hub (issue 20)
        from app.services.hubs_evaluate import evaluate_hubs_request

        return evaluate_hubs_request(req, t0)
    data, _, _, labels, ids = build_problem(req)
    _in_time(budget, len(req.sorties))
    given, pinned = given_sorties(data, req, labels, ids)
    t_price = time.perf_counter()
    sorties, kept, unflyable = flyable(given, labels, lambda s: data.cost,
                                       between=lambda: _in_time(budget, len(given)))
    priced_s = time.perf_counter() - t_price
    lost = {i for k, s in enumerate(given) if k not in kept for i in s.stops}
    ev = routing.evaluate(
        data, sorties, served=set(range(1, data.num_deliveries + 1)) - lost
    )
    violations, unserved = violations_of(data, labels, ids, sorties, ev, kept, lost)
    violations = unflyable + violations
    # A stop no leg may reach (inside or behind a no-fly zone) is named with its zone.
    violations += [f"delivery {ids[i]}: {unserved_reason(req, i, '')}"
                   for i in sorted({i for st in sorties for i in st.stops})
                   if unserved_reason(req, i, "")]  # fmt: skip
    for i in sorted(lost):
        unserved.append(UnservedOut(id=ids[i], reason="its sortie cannot be flown"))
    _in_time(budget, len(given), REPORT_PER_PRICING * priced_s)
    sorties_out, sched, days = report_sorties(
        req, data, labels, ids, sorties, drones=[pinned[k] for k in kept], repair=False,
        pins={n: req.sorties[k].vehicle for n, k in enumerate(kept)},
    )
    violations += [f"delivery {ids[i]}: {why}" for i, why in sched.unserved]
    return given_answer(req, ev, sorties_out, days, sched.makespan_s, sched.wait_energy_j,
                        violations, unserved, "evaluate: the request's sorties, priced and "
                        "checked by the planner's cost model", t0)

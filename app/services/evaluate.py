"""POST /v1/routes/evaluate as a plain function: the request's own sorties, priced and checked."""

from __future__ import annotations

import contextlib
import time
from collections import Counter

import routing
from app.problems import DeadlineExceeded
from app.schemas.routes import (
    BaselinesOut,
    EvaluateRequest,
    PlanResponse,
    UnservedOut,
)
from app.services.admission import given_sorties
from app.services.airspace import unserved_reason
from app.services.hubs import plans_several_depots
from app.services.problem import build_problem
from app.services.report import (
    payload_limit,
    report_sorties,
    reported,
    response_totals,
)
from energy import (
    InfeasibleError,
)
from routing.model.budget import Budget

# Given sorties priced per batch, the deadline checked between batches.
PRICE_BATCH = 100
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


def _price(data: routing.ProblemData, given, budget: Budget | None) -> float:
    """Price every given sortie (vectorised, in batches, the deadline checked between them);
    the seconds it took. A sortie that cannot be flown is found sortie by sortie later."""
    t0 = time.perf_counter()
    for k in range(0, len(given), PRICE_BATCH):
        _in_time(budget, len(given))
        with contextlib.suppress(InfeasibleError):
            data.cost.price_sorties((s.vehicle_type, s.stops) for s in given[k:k + PRICE_BATCH])
    return time.perf_counter() - t0


def _violations(
    data: routing.ProblemData,
    labels: list[str],
    ids: list[str],
    sorties,
    ev,
    numbers: list[int],
    lost: set[int],
) -> tuple[list[str], list[UnservedOut]]:
    """Every broken limit in planner's units (kg, Wh), naming sorties (by their number in
    the request, ``numbers``) and delivery ids."""
    out: list[str] = []
    for k, s, chk in zip(numbers, sorties, ev.sorties, strict=True):
        vt = data.vehicle_types[s.vehicle_type]
        if not chk.payload_ok:
            out.append(
                f"sortie {k} ({labels[s.vehicle_type]}): payload {chk.payload_kg:.6g} kg "
                f"exceeds the payload capacity {vt.max_payload_kg:.6g} kg "
                f"({payload_limit(vt)})"
            )
        if not chk.battery_ok:
            out.append(
                f"sortie {k} ({labels[s.vehicle_type]}): needs {chk.energy_j / 3600:.6g} Wh, "
                f"more than the usable battery energy {vt.usable_energy_j / 3600:.6g} Wh"
            )
    seen = Counter(i for s in sorties for i in s.stops)
    unserved = []
    for i in range(1, data.num_deliveries + 1):
        if seen[i] == 0 and i not in lost:
            unserved.append(UnservedOut(id=ids[i], reason="not in any of the given sorties"))
            out.append(f"delivery {ids[i]} is not served")
        elif seen[i] > 1:
            out.append(f"delivery {ids[i]} is served {seen[i]} times, expected once")
    per_type = Counter(s.vehicle_type for s in sorties)
    for t, used in sorted(per_type.items()):
        limit = data.vehicle_types[t].sortie_limit
        if limit is not None and used > limit:
            out.append(
                f"{labels[t]}: {used} sorties, more than count × max_sorties_per_drone = {limit}"
            )
    return out, unserved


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
        For bad input: an unknown drone (``sorties.i.drone``) or stop id
        (``sorties.i.stops.j``), or a fleet or conditions that cannot be flown.
    DeadlineExceeded
        When the evaluation cannot finish within ``deadline_s`` (a 504).
    """
    t0 = time.perf_counter() if started_at is None else float(started_at)
    budget = None if deadline_s is None else Budget(float(deadline_s), t0)
    if plans_several_depots(req):  # routing.multi_depot.evaluate_hubs, not wired here yet
        raise InfeasibleError("evaluate does not take several depots yet: evaluate each "
                              "depot's sorties with it as the depot", field="depots")
    data, _, _, labels, ids = build_problem(req)
    _in_time(budget, len(req.sorties))
    given, pinned = given_sorties(data, req, labels, ids)
    # A sortie the energy core cannot fly at all (e.g. a payload beyond the rotors) is a
    # violation, not bad input: it is named and left out of the priced sorties.
    priced_s = _price(data, given, budget)
    sorties, kept, unflyable = [], [], []
    for k, s in enumerate(given):
        try:
            data.cost.price_sortie(s.vehicle_type, s.stops)
        except InfeasibleError as exc:
            unflyable.append(f"sortie {k} ({labels[s.vehicle_type]}) cannot be flown: {exc}")
            continue
        sorties.append(s)
        kept.append(k)
    lost = {i for k, s in enumerate(given) if k not in kept for i in s.stops}
    ev = routing.evaluate(
        data, sorties, served=set(range(1, data.num_deliveries + 1)) - lost
    )
    violations, unserved = _violations(data, labels, ids, sorties, ev, kept, lost)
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
    return reported(PlanResponse(
        status="infeasible" if violations else "feasible",
        **response_totals(req, ev, sorties_out, days, sched.makespan_s, sched.wait_energy_j),
        method="given",
        method_reason="evaluate: the request's sorties, priced and checked by the "
        "planner's cost model",
        runtime_s=time.perf_counter() - t0,
        unserved=unserved,
        baselines=BaselinesOut(note="no baselines for a given plan"),
        violations=violations,
    ), req.start_time)

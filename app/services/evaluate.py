"""POST /v1/routes/evaluate as a plain function: the request's own sorties, priced and checked."""

from __future__ import annotations

import contextlib
import time
from collections import Counter

import routing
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


def flyable(given, labels: list[str], cost_of) -> tuple[list, list[int], list[str]]:
    """The given sorties the energy core can fly, their indices, and a violation naming
    each one it cannot (e.g. a payload beyond the rotors): a violation, not bad input.
    ``cost_of(sortie)`` is the cost model that prices it (its hub's)."""
    groups: dict[int, tuple] = {}
    for s in given:
        groups.setdefault(id(cost_of(s)), (cost_of(s), []))[1].append(s)
    for cost, mine in groups.values():
        with contextlib.suppress(InfeasibleError):
            # Every given sortie priced in one vectorised pass (thousands of sorties in
            # wind); one that cannot be flown is found and named sortie by sortie below.
            cost.price_sorties((s.vehicle_type, s.stops) for s in mine)
    sorties, kept, unflyable = [], [], []
    for k, s in enumerate(given):
        try:
            cost_of(s).price_sortie(s.vehicle_type, s.stops)
        except InfeasibleError as exc:
            unflyable.append(f"sortie {k} ({labels[s.vehicle_type]}) cannot be flown: {exc}")
            continue
        sorties.append(s)
        kept.append(k)
    return sorties, kept, unflyable


def evaluate(req: EvaluateRequest) -> PlanResponse:
    """POST /v1/routes/evaluate: price and check the request's own sorties.

    The same cost model as the planner prices every leg and stop; the answer has the plan's
    shape, with ``status`` ``feasible`` or ``infeasible`` and every broken limit in
    ``violations`` (unserved deliveries also in ``unserved``).

    Raises
    ------
    InfeasibleError
        For bad input: an unknown drone (``sorties.i.drone``), stop id
        (``sorties.i.stops.j``) or depot (``sorties.i.depot``), or a fleet or conditions
        that cannot be flown.
    """
    t0 = time.perf_counter()
    if plans_several_depots(req):  # each sortie priced from its own hub (issue 20)
        from app.services.hubs_evaluate import evaluate_hubs_request

        return evaluate_hubs_request(req, t0)
    data, _, _, labels, ids = build_problem(req)
    given, pinned = given_sorties(data, req, labels, ids)
    sorties, kept, unflyable = flyable(given, labels, lambda s: data.cost)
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

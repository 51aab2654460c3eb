"""POST /v1/routes/evaluate with several depots (issue 20): each sortie from its own hub.

Each given sortie names its ``depot`` (as plan answers report it; it may be left out when
its drone flies from one hub only). The sorties are matched to the fleet entries of that
hub, priced and checked on that hub's problem (:func:`app.services.hubs.hub_problems`, the
same problems the several-depot planner prices with), and scheduled on that hub's drones;
the checks across hubs (every delivery once, sortie limits) are those of one depot.
"""

from __future__ import annotations

from app.schemas.routes import EvaluateRequest, PlanResponse, UnservedOut
from app.services.admission import given_sorties
from app.services.airspace import unserved_reason
from app.services.given import flyable, given_answer, violations_of
from app.services.hubs import hub_problems, reported_hub_sorties
from routing.multi_depot import evaluate_hubs


def evaluate_hubs_request(req: EvaluateRequest, t0: float) -> PlanResponse:
    """:func:`app.services.evaluate.evaluate` of a request with several ``depots``.

    Raises
    ------
    InfeasibleError
        As the one-depot evaluate, and ``sorties.k.depot`` for a depot not among
        ``depots``, one the sortie's drone does not fly from, or none when its drone flies
        from several.
    """
    hubs, requests, ids, labels = hub_problems(req)
    names = [h.id for h in req.depots]
    data = hubs.problems[0]  # the fleet and deliveries, the same in every hub's problem
    given, pinned = given_sorties(data, req, labels, ids[0], hubs.home, names)
    sorties, kept, unflyable = flyable(
        given, labels, lambda s: hubs.problems[hubs.home[s.vehicle_type]].cost)
    lost = {i for k, s in enumerate(given) if k not in kept for i in s.stops}
    ev = evaluate_hubs(hubs, sorties, served=set(range(1, data.num_deliveries + 1)) - lost)
    violations, unserved = violations_of(data, labels, ids[0], sorties, ev, kept, lost)
    violations = unflyable + violations
    # A stop no leg from its sortie's hub may reach (a no-fly zone) is named with its zone.
    for s in sorties:
        hub_req = requests[hubs.home[s.vehicle_type]]
        violations += [f"delivery {ids[0][i]}: {unserved_reason(hub_req, i, '')}"
                       for i in s.stops if unserved_reason(hub_req, i, "")]  # fmt: skip
    unserved += [UnservedOut(id=ids[0][i], reason="its sortie cannot be flown")
                 for i in sorted(lost)]  # fmt: skip
    rows, days, makespan, wait_j, late = reported_hub_sorties(
        hubs, requests, ids, labels, sorties, drones=[pinned[k] for k in kept],
        pins={n: req.sorties[k].vehicle for n, k in enumerate(kept)}, repair=False)
    violations += [f"delivery {ids[0][i]}: {why}" for i, why, _ in late]
    return given_answer(req, ev, rows, days, makespan, wait_j, violations, unserved,
                        f"evaluate, several depots ({len(names)}): the request's sorties, each "
                        "priced and checked from its own depot by the planner's cost model", t0)

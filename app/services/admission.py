"""What a plan or evaluate request must pass before any solve: the fleet and given sorties.

:func:`check_admissible` is what ``POST /v1/jobs`` checks before its 202; the given sorties
of an evaluate request are matched to the fleet and the delivery ids here.
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np

import routing
from app.schemas.routes import (
    EvaluateRequest,
    PlanRequest,
)
from app.services.problem import resolve_fleet
from energy import (
    InfeasibleError,
)


def check_admissible(req: PlanRequest) -> None:
    """Raise what :func:`plan` or :func:`evaluate` would about the fleet and given sorties.

    Every fleet entry is resolved (an unknown preset, no feasible optimum, rotors that
    cannot lift the empty drone: ``fleet.i.drone``) and an evaluate request's sorties are
    matched to the fleet and the delivery ids (``sorties.i.drone``, ``sorties.i.stops.j``),
    without building the problem: what ``POST /v1/jobs`` checks before its 202.

    Raises
    ------
    InfeasibleError
        Naming the field.
    """
    _, types, labels = resolve_fleet(req)
    if isinstance(req, EvaluateRequest):
        # The vehicle checks read only the fleet's types of the problem: no need to build it.
        fleet = SimpleNamespace(vehicle_types=tuple(types))
        given_sorties(fleet, req, labels, [req.depot.id, *(d.id for d in req.deliveries)])



def given_sorties(data: routing.ProblemData, req: EvaluateRequest, labels: list[str],
                   ids: list[str]):
    """The request's sorties as routing sorties, and each one's pinned drone number within
    its type (None: not pinned); unknown drones, stops or vehicles are a 422."""
    index = {name: i for i, name in enumerate(ids) if i > 0}
    fleet: dict[str, int] = {}
    for t, label in enumerate(labels):
        fleet.setdefault(label, t)
    out, drones = [], []
    for k, given in enumerate(req.sorties):
        if given.drone not in fleet:
            known = ", ".join(sorted(fleet))
            raise InfeasibleError(
                f"sortie {k}: drone {given.drone!r} is not in the fleet; use one of: {known}",
                field=f"sorties.{k}.drone",
            )
        stops = []
        for j, stop in enumerate(given.stops):
            if stop not in index:
                where = "the depot" if stop == ids[0] else "not a delivery id"
                raise InfeasibleError(
                    f"sortie {k}: stop {stop!r} is {where}; stops are delivery ids",
                    field=f"sorties.{k}.stops.{j}",
                )
            stops.append(index[stop])
        t, drone = _pin(data, labels, k, fleet[given.drone], given.vehicle)
        out.append(routing.Sortie(t, tuple(stops)))
        drones.append(drone)
    return out, drones



def _pin(data: routing.ProblemData, labels: list[str], k: int, t: int, vehicle):
    """(type, drone number within it) of given sortie ``k`` of fleet entry ``t`` pinned to
    ``vehicle`` ("<type>#<k>" or a fleet-wide index); (t, None) when not pinned.

    Raises
    ------
    InfeasibleError
        Naming ``sorties.k.vehicle`` when the fleet has no such drone of that entry: the
        index or ``#k`` beyond the entry's ``count``, or another drone's name.
    """
    from routing.time.schedule import label_offset

    if vehicle is None:
        return t, None
    types = data.vehicle_types
    offsets = np.cumsum([0, *(vt.count for vt in types)]).tolist()
    # Entries of the same drone (same label) share its numbering: any of them may fly it.
    same = [u for u in range(len(types)) if labels[u] == labels[t]]
    for u in same:
        if isinstance(vehicle, int) and offsets[u] <= vehicle < offsets[u + 1]:
            return u, vehicle - offsets[u]
        if isinstance(vehicle, str):
            name, _, tail = vehicle.rpartition("#")
            digits = tail.isascii() and tail.isdigit()
            number = int(tail) - label_offset(data, u) if digits else -1
            if name == types[u].name and 0 <= number < types[u].count:
                return u, number
    have = ", ".join(
        f"{types[u].name}#{label_offset(data, u)}..#{label_offset(data, u) + types[u].count - 1}"
        f" (vehicle {offsets[u]}..{offsets[u + 1] - 1})"
        for u in same
    )
    raise InfeasibleError(
        f"sortie {k}: vehicle {vehicle!r} is not a {labels[t]} of the fleet; its drones are "
        f"{have}",
        field=f"sorties.{k}.vehicle",
    )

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
        hubs = [h.id for h in (req.depots or [req.depot])]
        homes = tuple(hubs.index(e.depot) if e.depot is not None else 0 for e in req.fleet)
        given_sorties(fleet, req, labels, [req.depot.id, *(d.id for d in req.deliveries)],
                      homes, hubs)


def given_sorties(data: routing.ProblemData, req: EvaluateRequest, labels: list[str],
                   ids: list[str], homes: tuple[int, ...] | None = None,
                   hub_ids: list[str] | None = None):
    """The request's sorties as routing sorties, and each one's pinned drone number within
    its type (None: not pinned); unknown drones, stops, vehicles or depots are a 422.

    ``homes`` (each fleet entry's hub, an index into ``hub_ids``) for several depots: a
    sortie's ``depot`` then picks among the entries of its drone; default every entry
    flies from the one depot ``ids[0]``.
    """
    index = {name: i for i, name in enumerate(ids) if i > 0}
    if homes is None:
        homes, hub_ids = (0,) * len(labels), [ids[0]]
    out, drones = [], []
    for k, given in enumerate(req.sorties):
        t0 = _entry(labels, homes, hub_ids, k, given)
        stops = []
        for j, stop in enumerate(given.stops):
            if stop not in index:
                where = "a depot" if stop in hub_ids else "not a delivery id"
                raise InfeasibleError(
                    f"sortie {k}: stop {stop!r} is {where}; stops are delivery ids",
                    field=f"sorties.{k}.stops.{j}",
                )
            stops.append(index[stop])
        t, drone = _pin(data, labels, k, t0, given.vehicle, homes)
        out.append(routing.Sortie(t, tuple(stops)))
        drones.append(drone)
    return out, drones


def _entry(labels: list[str], homes, hub_ids: list[str], k: int, given) -> int:
    """The first fleet entry of given sortie ``k``'s drone at its depot (its ``depot``, or
    the only hub its drone flies from).

    Raises
    ------
    InfeasibleError
        ``sorties.k.drone`` for a drone not in the fleet; ``sorties.k.depot`` for an unknown
        depot, one its drone does not fly from, or none when its drone flies from several.
    """
    mine = [t for t, label in enumerate(labels) if label == given.drone]
    if not mine:
        known = ", ".join(sorted(set(labels)))
        raise InfeasibleError(
            f"sortie {k}: drone {given.drone!r} is not in the fleet; use one of: {known}",
            field=f"sorties.{k}.drone",
        )
    flies_from = sorted({hub_ids[homes[t]] for t in mine}, key=hub_ids.index)
    why = None
    if given.depot is not None and given.depot not in hub_ids:
        why = f"no depot {given.depot!r}; the depots are {hub_ids}"
    elif given.depot is not None and given.depot not in flies_from:
        why = (f"drone {given.drone!r} does not fly from depot {given.depot!r}, only from "
               f"{flies_from}")
    elif given.depot is None and len(flies_from) > 1:
        why = f"drone {given.drone!r} flies from several depots {flies_from}: name its depot"
    if why is not None:
        raise InfeasibleError(f"sortie {k}: {why}", field=f"sorties.{k}.depot")
    hub = flies_from[0] if given.depot is None else given.depot
    return next(t for t in mine if hub_ids[homes[t]] == hub)


def _pin(data: routing.ProblemData, labels: list[str], k: int, t: int, vehicle,
         homes: tuple[int, ...] | None = None):
    """(type, drone number within it) of given sortie ``k`` of fleet entry ``t`` pinned to
    ``vehicle`` ("<type>#<k>" or a fleet-wide index); (t, None) when not pinned. With
    ``homes`` (each entry's hub), only entries of ``t``'s hub may fly it.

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
    same = [u for u in range(len(types)) if labels[u] == labels[t]
            and (homes is None or homes[u] == homes[t])]  # fmt: skip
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

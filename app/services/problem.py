"""A plan request as a :class:`routing.ProblemData`: fleet, legs, conditions, windows.

Each fleet entry is resolved through the energy model (its optimum, its payload capacity
under the MTOW and the rotor margins); legs come from the given matrix or the coordinates
(around the no-fly zones, :mod:`app.services.airspace`).
"""

from __future__ import annotations

import dataclasses

import numpy as np

import routing
from app.schemas.routes import (
    PlanRequest,
)
from app.services.airspace import AirspaceLegs
from energy import (
    Drone,
    InfeasibleError,
    get_drone,
    solve_optimum,
)
from energy.conditions import FlightConditions
from energy.margins import (
    payload_capacity_kg,
    thrust_limited_takeoff_mass_kg,
)
from routing.model.cost_model import (
    great_circle_m,
    payload_ceiling_kg,
    track_deg_geo,
    track_deg_planar,
)


def distance_matrix_m(req: PlanRequest) -> np.ndarray:
    """Leg lengths (m): the given matrix, great-circle (haversine) or planar."""
    if req.distance_matrix_m is not None:
        return np.asarray(req.distance_matrix_m, dtype=float)
    places = [req.depot, *req.deliveries]
    if req.depot.kind == "geo":
        lat = np.array([p.lat for p in places], dtype=float)
        lon = np.array([p.lon for p in places], dtype=float)
        return great_circle_m(lat[:, None], lon[:, None], lat[None, :], lon[None, :])
    xy = np.array([[p.x_m, p.y_m] for p in places], dtype=float)
    return np.sqrt(((xy[:, None, :] - xy[None, :, :]) ** 2).sum(axis=2))


def track_matrix_deg(req: PlanRequest) -> np.ndarray | None:
    """Ground-track direction of every leg (deg from north), or None for matrix input.

    Great-circle initial bearing for lat/lon, ``atan2(dx, dy)`` for planar (x east, y north).
    """
    if req.distance_matrix_m is not None:
        return None
    places = [req.depot, *req.deliveries]
    if req.depot.kind == "geo":
        return track_deg_geo([p.lat for p in places], [p.lon for p in places])
    return track_deg_planar([p.x_m for p in places], [p.y_m for p in places])


def resolve_fleet(req: PlanRequest) -> tuple[list[Drone], list[routing.VehicleType], list[str]]:
    drones, types, labels = [], [], []
    for i, entry in enumerate(req.fleet):
        try:
            drone = get_drone(entry.drone)
        except KeyError as exc:  # the schema checks presets; this guards direct callers
            raise InfeasibleError(str(exc.args[0]), field=f"fleet.{i}.drone") from None
        try:
            opt = solve_optimum(drone)
        except InfeasibleError as exc:
            raise InfeasibleError(str(exc), field=f"fleet.{i}.drone.{exc.field}") from None
        top = thrust_limited_takeoff_mass_kg(drone)
        if top is not None and top < drone.empty_mass_kg:
            raise InfeasibleError(
                f"fleet[{i}]: the rotors cannot fly the empty drone within their margins "
                f"({drone.empty_mass_kg:.6g} kg > {top:.6g} kg: min_thrust_to_weight "
                "and max_cruise_rotor_speed_fraction)",
                field=f"fleet.{i}.drone",
            )
        # The MTOW and the thrust margins may cap the payload below max_payload_kg.
        payload = payload_capacity_kg(drone)
        drones.append(drone)
        labels.append(entry.drone if isinstance(entry.drone, str) else drone.name)
        types.append(
            routing.VehicleType(
                name=labels[-1],
                c_j_per_m_per_kg=opt.c_j_per_m_per_kg,
                empty_mass_kg=drone.empty_mass_kg,
                max_payload_kg=payload,
                usable_energy_j=drone.usable_energy_j,
                count=entry.count,
                max_sorties=req.max_sorties_per_drone,
                drone=drone,
                battery_swap_s=entry.battery_swap_s,
                shift_s=entry.shift_s,
            )
        )
    return drones, types, labels


def _capped(
    types: list[routing.VehicleType], conditions: FlightConditions, hovers: bool
) -> list[routing.VehicleType]:
    """Each type's payload capped where its rotors cannot hover, climb or descend with it
    (or cruise in the wind), so the problem is built once, with the capped fleet."""
    capped = []
    for vt in types:
        ceiling = payload_ceiling_kg(vt, conditions, hovers)
        if ceiling < vt.max_payload_kg:
            vt = dataclasses.replace(vt, max_payload_kg=max(0.0, ceiling))
        capped.append(vt)
    return capped


def build_problem(
    req: PlanRequest, legs: AirspaceLegs | None = None
) -> tuple[routing.ProblemData, list[Drone], list[routing.VehicleType], list[str], list[str]]:
    """(problem, drones, vehicle types, fleet labels, location ids) of a plan request.

    ``legs``: its legs around the no-fly zones already built (one hub's share of a table
    over several hubs, :meth:`AirspaceLegs.restricted`); None builds them from ``req``.

    Raises
    ------
    InfeasibleError
        A fleet entry cannot fly (``field`` names it), wind is given with a distance matrix
        (no leg directions: ``conditions.wind``), or the conditions cannot be flown.
    """
    drones, types, labels = resolve_fleet(req)
    ids = [req.depot.id, *(d.id for d in req.deliveries)]
    conditions = req.conditions.to_core() if req.conditions is not None else FlightConditions()
    track = track_matrix_deg(req)
    if track is None and not conditions.calm:
        raise InfeasibleError(
            "a wind needs the direction of every leg, which a distance_matrix_m does not "
            "give: use lat/lon or x_m/y_m coordinates, or drop conditions.wind",
            field="conditions.wind",
        )
    deliveries = req.deliveries
    windows = [d.time_window for d in deliveries]
    types = _capped(types, conditions, any(d.hover_s > 0 for d in deliveries))
    distance = distance_matrix_m(req)
    airspace = AirspaceLegs.of(req, conditions, built=legs)
    if airspace is not None:
        distance = airspace.distances(distance)
    try:
        data = routing.ProblemData(
            distance_m=distance,
            payloads_kg=np.array([0.0, *(d.payload_kg for d in deliveries)]),
            vehicle_types=tuple(types),
            objective=req.objective,
            names=tuple(ids),
            conditions=conditions,
            track_deg=track,
            hover_s=np.array([0.0, *(d.hover_s for d in deliveries)]),
            earliest_s=np.array([0.0, *(0.0 if w is None else w.earliest_s for w in windows)]),
            latest_s=np.array(
                [
                    routing.model.problem_data.NO_WINDOW_LATEST_S,
                    *(routing.model.problem_data.NO_WINDOW_LATEST_S if w is None else w.latest_s
                      for w in windows),
                ]
            ),
            priority=np.array([0, *(d.priority for d in deliveries)], dtype=float),
            leg_segments=None if airspace is None else airspace.segments(conditions),
        )
    except ValueError as exc:  # the schema checks the structure; this guards the rest
        raise InfeasibleError(str(exc), field="deliveries") from None
    _ = data.cost  # price tables now: unflyable conditions are a 422 here, not mid-solve
    return data, drones, types, labels, ids

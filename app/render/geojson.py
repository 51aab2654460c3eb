"""A plan as a GeoJSON FeatureCollection (RFC 7946).

A Point per depot and delivery, a LineString per sortie (depot -> stops -> depot) with the
sortie's fields as properties, unserved deliveries as Points with ``unserved: true`` and
their reason. Coordinates are ``[lon, lat]`` for lat/lon input; for planar input they are
the request's ``[x_m, y_m]`` (not WGS84, so only tools that accept a local frame read them,
which the collection's ``coordinate_system`` member says: RFC 7946 §7.1 forbids a
``coordinates`` member outside a geometry); a plan given only by a distance matrix
has no coordinates, so its features have ``"geometry": null`` (RFC 7946 §3.2).

``stroke`` and ``marker-color`` follow the simplestyle convention, so common viewers colour
each sortie as the PNG does. One convention with the plan JSON: ``sortie`` is the 0-based
index into the plan's ``sorties`` (the maps tag it ``S<k>``), ``vehicle`` the integer drone
number and ``vehicle_id`` its ``"<type>#<k>"`` name.
"""

from __future__ import annotations

from typing import Any

from app.render.layout import (
    UNSERVED_COLOUR,
    Layout,
    hub_colour,
    hubs,
    layout,
    sortie_colours,
    sortie_polyline,
    stop_times,
    vehicle_label,
    zone_rings,
)
from app.schemas.routes import PlanRequest, PlanResponse, SortieOut, clock_at
from energy.constants import J_PER_WH

MEDIA_TYPE = "application/geo+json"

# ~1 cm at the equator: RFC 7946 §11.2 advises against more precision than the data has.
_GEO_DIGITS = 7
_PLANAR_DIGITS = 3

_COORDINATE_NOTE = {
    "geo": "[lon, lat], WGS84 (RFC 7946)",
    "planar": "[x_m, y_m] of the request: a local planar frame in metres, not WGS84",
    "matrix": "none: the request gave only a distance matrix, so geometries are null",
}


def _point(xy: tuple[float, float] | None, digits: int) -> dict[str, Any] | None:
    if xy is None:
        return None
    return {"type": "Point", "coordinates": [round(xy[0], digits), round(xy[1], digits)]}


def _feature(geometry: dict[str, Any] | None, properties: dict[str, Any]) -> dict[str, Any]:
    return {"type": "Feature", "geometry": geometry, "properties": properties}


def _drop_none(d: dict[str, Any]) -> dict[str, Any]:
    """Omit fields the plan did not fill (times, breakdowns), rather than print nulls."""
    return {k: v for k, v in d.items() if v is not None}


def _delivery_features(
    req: PlanRequest, resp: PlanResponse, where: dict, digits: int, colours: list[str]
) -> list[dict[str, Any]]:
    """One Point per delivery: its payload, and its sortie and times or why it is unserved."""
    served_by: dict[str, int] = {k: i for i, s in enumerate(resp.sorties) for k in s.stops}
    reasons = {u.id: u.reason for u in resp.unserved}
    times = stop_times(resp)
    out = []
    for d in req.deliveries:
        props: dict[str, Any] = {
            "kind": "delivery",
            "id": d.id,
            "payload_kg": d.payload_kg,
            "unserved": d.id in reasons,
        }
        if d.id in reasons:
            props["reason"] = reasons[d.id]
            props["marker-color"] = UNSERVED_COLOUR
        elif d.id in served_by:
            k = served_by[d.id]
            s = resp.sorties[k]
            arrive, depart = times.get(d.id, (None, None))
            props |= _drop_none(
                {
                    "sortie": k,
                    "drone": s.drone,
                    "vehicle": s.vehicle,
                    "vehicle_id": vehicle_label(s, req),
                    "arrive_s": arrive,
                    "depart_s": depart,
                    "arrive_at": clock_at(req.start_time, arrive),
                    "depart_at": clock_at(req.start_time, depart),
                    "marker-color": colours[k],
                }
            )
        if d.time_window is not None:
            props["earliest_s"] = d.time_window.earliest_s
            props["latest_s"] = d.time_window.latest_s
        out.append(_feature(_point(where.get(d.id), digits), props))
    return out


def _sortie_feature(
    k: int, s: SortieOut, req: PlanRequest, lay: Layout, digits: int, colour: str
) -> dict[str, Any]:
    """Sortie ``k`` as a LineString (None for a matrix plan) with its legs and totals."""
    track = sortie_polyline(s, req, lay)
    geometry = None
    if track is not None:
        geometry = {
            "type": "LineString",
            "coordinates": [[round(x, digits), round(y, digits)] for x, y in track],
        }
    legs = [
        _drop_none(
            {
                "from": leg.from_,
                "to": leg.to,
                "distance_m": leg.distance_m,
                "payload_kg": leg.payload_kg,
                "energy_j": leg.energy_j,
                "time_s": leg.time_s,
                "speed_mps": leg.speed_mps,
                "ground_speed_mps": leg.ground_speed_mps,
                "airspeed_mps": leg.airspeed_mps,
                "heading_deg": leg.heading_deg,
                "depart_s": leg.depart_s,
                "arrive_s": leg.arrive_s,
                "depart_at": leg.depart_at,
                "arrive_at": leg.arrive_at,
                "path": leg.path,
            }
        )
        for leg in s.legs
    ]
    props = _drop_none(
        {
            "kind": "sortie",
            "sortie": k,
            "drone": s.drone,
            "fleet_index": s.fleet_index,
            "vehicle": s.vehicle,
            "vehicle_id": vehicle_label(s, req),
            "sortie_of_vehicle": s.sortie_of_vehicle,
            "stops": list(s.stops),
            "payload_kg": s.payload_kg,
            "energy_j": s.energy_j,
            "energy_wh": s.energy_j / J_PER_WH,
            "battery_fraction": s.battery_fraction,
            "distance_m": s.distance_m,
            "flight_time_s": s.flight_time_s,
            "start_s": s.start_s,
            "end_s": s.end_s,
            "start_at": s.start_at,
            "end_at": s.end_at,
            "energy_breakdown_j": s.energy_breakdown_j,
            "stroke": colour,
            "legs": legs,
        }
    )
    return _feature(geometry, props)


def plan_geojson(req: PlanRequest, resp: PlanResponse) -> dict[str, Any]:
    """The plan ``resp`` for request ``req`` as a GeoJSON FeatureCollection (a dict).

    Parameters
    ----------
    req
        The plan request: it holds the coordinates and payloads.
    resp
        The plan response for ``req``.

    Returns
    -------
    dict
        ``{"type": "FeatureCollection", "features": [...], ...}``, JSON-serialisable.
    """
    lay = layout(req)
    digits = _GEO_DIGITS if lay.kind == "geo" else _PLANAR_DIGITS
    where = lay.native or {}
    features = [
        _feature(
            _point(where.get(hub.id), digits),
            {"kind": "depot", "id": hub.id, "marker-color": hub_colour(req, hub.id)},
        )
        for hub in hubs(req)
    ]
    # The maps' colours (each hub a hue and its sorties shades of it, with several).
    colours = sortie_colours(req, resp)
    features += _delivery_features(req, resp, where, digits, colours)
    features += [_sortie_feature(k, s, req, lay, digits, colours[k])
                 for k, s in enumerate(resp.sorties)]  # fmt: skip

    for zid, rings in zone_rings(req):
        coords = [[[round(x, digits), round(y, digits)] for x, y in ring] for ring in rings]
        props = {"kind": "no_fly_zone", "id": zid, "fill": "#888888", "stroke": "#444444",
                 "buffer_m": req.airspace.buffer_m if req.airspace else 0.0}  # fmt: skip
        features.append(_feature({"type": "Polygon", "coordinates": coords}, props))

    out: dict[str, Any] = {"type": "FeatureCollection"}
    if lay.kind == "geo" and lay.native:
        lons = [p[0] for p in lay.native.values()]
        lats = [p[1] for p in lay.native.values()]
        out["bbox"] = [min(lons), min(lats), max(lons), max(lats)]
    out["features"] = features
    # Foreign members (RFC 7946 §6.1): the plan's totals and what the coordinates are.
    out["coordinate_system"] = _COORDINATE_NOTE[lay.kind]
    out["plan"] = _drop_none(
        {
            "status": resp.status,
            "objective": resp.objective,
            "method": resp.method,
            "total_energy_j": resp.total_energy_j,
            "total_distance_m": resp.total_distance_m,
            "total_flight_time_s": resp.total_flight_time_s,
            "makespan_s": resp.makespan_s,
            "start_time": resp.start_time,
            "sorties": len(resp.sorties),
            "unserved": len(resp.unserved),
        }
    )
    return out

"""A request's legs around its no-fly zones: the leg table, the zones' reasons, the paths."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from typing import Any

import numpy as np
import shapely

from app.schemas.energy import MissionRequest
from app.schemas.places import Airspace, Location
from app.schemas.routes import PlanRequest
from energy import (
    InfeasibleError,
)
from energy.conditions import FlightConditions
from energy.constants import EARTH_RADIUS_M
from routing.model.airspace import LegTable, leg_table
from routing.model.cost_model import great_circle_m, track_deg_geo, track_deg_planar
from routing.model.segments import LegSegments

# A leg that cannot be flown (into or out of a no-fly zone) is priced at this length: finite
# for the solvers, beyond any battery, so the delivery comes out unserved, and its reason is
# then replaced by the zone's (AirspaceLegs.reason).
BLOCKED_LEG_M = 1e9


@dataclasses.dataclass
class AirspaceLegs:
    """The request's legs around its no-fly zones: built once, read by pricing and output.

    Coordinates are projected to planar metres about the depot for lat/lon requests (the
    equirectangular projection the maps use, well under 1 % at city scale); paths are
    answered back in the request's coordinates.
    """

    table: LegTable
    reasons: dict[int, str]
    geo: bool
    origin: tuple[float, float]
    scale: tuple[float, float]

    @staticmethod
    def of(req: PlanRequest, conditions: FlightConditions,
           built: AirspaceLegs | None = None) -> AirspaceLegs | None:  # fmt: skip
        """The request's airspace legs (cached on the request), or None without zones.

        ``built``: the legs between the request's places already built (a hub's share of
        one table over several hubs, :meth:`restricted`); what cannot be flown is then named
        here as for legs built on the request's own places.

        Raises
        ------
        InfeasibleError
            Zones with a distance matrix (``airspace``), or the depot inside a zone
            (``airspace.no_fly_zones.k``).
        """
        if req.airspace is None or not req.airspace.no_fly_zones:
            return None
        cached = getattr(req, "_airspace_legs", None)
        if cached is not None:
            return cached
        if req.distance_matrix_m is not None:
            raise InfeasibleError("no-fly zones need coordinates (lat/lon or x_m/y_m), not a "
                                  "distance_matrix_m", field="airspace")  # fmt: skip
        places = [req.depot, *req.deliveries]
        legs = AirspaceLegs.build(places, req.airspace) if built is None else built
        if 0 in legs.table.inside:
            zid = legs.table.inside[0]
            raise InfeasibleError(
                f"the depot {req.depot.id!r} is inside no-fly zone {zid!r} (grown by buffer_m "
                f"{req.airspace.buffer_m:g} m); move the depot or the zone",
                field=legs.zone_field(req.airspace, zid),
            )
        d = legs.table.distance_m
        for j in range(1, len(places)):
            if j in legs.table.inside:
                legs.reasons[j] = (f"inside no-fly zone {legs.table.inside[j]!r} (grown by "
                                   f"buffer_m {req.airspace.buffer_m:g} m)")  # fmt: skip
            elif not (np.isfinite(d[0, j]) and np.isfinite(d[j, 0])):
                around = ", ".join(repr(z) for z in legs.table.blocking_zones(0, j))
                legs.reasons[j] = ("unreachable from the depot without crossing no-fly zone "
                                   f"{around}")
        req._airspace_legs = legs
        return legs

    @staticmethod
    def build(places: list[Location], airspace: Airspace) -> AirspaceLegs:
        """The legs between ``places`` (all of one kind, the first the projection's origin)
        around ``airspace``'s zones; no reasons yet (the caller names what cannot be flown)."""
        geo = places[0].kind == "geo"
        if geo:
            origin = (float(places[0].lon), float(places[0].lat))
            ky = EARTH_RADIUS_M * math.pi / 180.0
            scale = (ky * math.cos(math.radians(origin[1])), ky)
            raw = [(p.lon, p.lat) for p in places]
        else:
            origin, scale = (0.0, 0.0), (1.0, 1.0)
            raw = [(p.x_m, p.y_m) for p in places]
        legs = AirspaceLegs(None, {}, geo, origin, scale)  # type: ignore[arg-type]
        xy = legs.project(np.asarray(raw, dtype=float))
        zones = []
        for z in airspace.no_fly_zones:
            polys = [shapely.Polygon(legs.project(np.asarray(r[0], float)[:, :2]),
                                     [legs.project(np.asarray(h, float)[:, :2]) for h in r[1:]])
                     for r in z.rings()]  # fmt: skip
            zones.append((z.id, shapely.make_valid(shapely.MultiPolygon(polys))))
        legs.table = leg_table(xy, zones, airspace.buffer_m)
        return legs

    def restricted(self, idx) -> AirspaceLegs:
        """The legs between places ``idx`` (strictly increasing) of these, nothing named yet:
        bit for bit those :meth:`build` gives on those places in the same frame."""
        return AirspaceLegs(self.table.restricted(idx), {}, self.geo, self.origin, self.scale)

    def zone_field(self, airspace: Airspace, zone_id: str) -> str:
        """The request field of zone ``zone_id``: ``airspace.no_fly_zones.<k>``."""
        k = next(k for k, z in enumerate(airspace.no_fly_zones) if z.id == zone_id)
        return f"airspace.no_fly_zones.{k}"

    def project(self, lonlat_or_xy: np.ndarray) -> np.ndarray:
        """Request coordinates -> planar metres (identity for planar requests)."""
        a = np.asarray(lonlat_or_xy, dtype=float).reshape(-1, 2)
        if not self.geo:
            return a
        dlon = (a[:, 0] - self.origin[0] + 180.0) % 360.0 - 180.0
        return np.stack([dlon * self.scale[0], (a[:, 1] - self.origin[1]) * self.scale[1]], 1)

    def unproject(self, xy: list[tuple[float, float]]) -> list[list[float]]:
        """Planar metres -> request coordinates."""
        if not self.geo:
            return [[x, y] for x, y in xy]
        return [[self.origin[0] + x / self.scale[0], self.origin[1] + y / self.scale[1]]
                for x, y in xy]  # fmt: skip

    def distances(self, straight_m: np.ndarray) -> np.ndarray:
        """The leg table: ``straight_m`` where the straight leg is clear, else the path."""
        t = self.table
        out = np.where(t._straight, straight_m, t.distance_m)
        blocked = sorted(self.reasons)
        out[blocked, :] = BLOCKED_LEG_M
        out[:, blocked] = BLOCKED_LEG_M
        out[blocked, blocked] = 0.0
        return np.where(np.isfinite(out), out, BLOCKED_LEG_M)

    def segments(self, conditions: FlightConditions) -> LegSegments | None:
        """The bent legs' straight segments for the cost model, or None in calm air (where
        a leg's heading does not change its price, so its length is all it needs).

        Tracks are those of the planar frame (for lat/lon the projection about the depot,
        whose bearings are the true ones to well under a degree at city scale)."""
        if conditions.calm:
            return None
        return self.table.segments(skip=set(self.reasons))

    def path(self, i: int, j: int) -> list[list[float]]:
        """Leg ``i -> j`` as a polyline in the request's coordinates."""
        return self.unproject(self.table.path(i, j))


def leg_paths(req: PlanRequest) -> Callable[[int, int, float | None], tuple[Any, float | None]]:
    """``path(i, j, heading_deg) -> (path, heading_deg)`` of the leg from location ``i`` to
    ``j``: around the zones, else straight (no path for a matrix), and the heading it sets
    off on (around a zone, along its first segment)."""
    if req.distance_matrix_m is not None:
        return lambda i, j, heading: (None, heading)
    legs = getattr(req, "_airspace_legs", None)
    places = [req.depot, *req.deliveries]
    at = [[p.lon, p.lat] if p.kind == "geo" else [p.x_m, p.y_m] for p in places]
    geo = req.depot.kind == "geo"

    def path(i: int, j: int, heading: float | None) -> tuple[Any, float | None]:
        line = legs.path(i, j) if legs is not None else [at[i], at[j]]
        if len(line) > 2 and heading is not None:
            # Around a zone the leg sets off along its first segment, not straight.
            (x0, y0), (x1, y1) = line[0], line[1]
            track = track_deg_geo([y0, y1], [x0, x1]) if geo else track_deg_planar([x0, x1],
                                                                                  [y0, y1])
            heading = float(track[0, 1])
        return line, heading

    return path


def unserved_reason(req: PlanRequest, i: int, reason: str) -> str:
    """The reason delivery ``i`` is unserved: its no-fly zone's when it has one."""
    legs = getattr(req, "_airspace_legs", None)
    return legs.reasons.get(i, reason) if legs is not None else reason


def mission_route(req: MissionRequest) -> tuple[list[tuple[float, float]], list[list[float]]]:
    """The segments ``(length_m, track_deg)`` and the polyline of a mission flown from its
    ``origin`` to its ``destination``: straight (a great circle for lat/lon, as plan legs),
    or the shortest path around the request's no-fly zones.

    Raises
    ------
    InfeasibleError
        An end inside a zone (``airspace.no_fly_zones.<k>``), or no way around the zones
        (``airspace``).
    """
    a, b = req.origin, req.destination
    ends = [[a.lon, a.lat], [b.lon, b.lat]] if a.kind == "geo" else [[a.x_m, a.y_m],
                                                                      [b.x_m, b.y_m]]  # fmt: skip
    if a.kind == "geo":
        straight = [(float(great_circle_m(a.lat, a.lon, b.lat, b.lon)),
                     float(track_deg_geo([a.lat, b.lat], [a.lon, b.lon])[0, 1]))]  # fmt: skip
    else:
        straight = [(math.hypot(b.x_m - a.x_m, b.y_m - a.y_m),
                     float(track_deg_planar([a.x_m, b.x_m], [a.y_m, b.y_m])[0, 1]))]  # fmt: skip
    if req.airspace is None or not req.airspace.no_fly_zones:
        return straight, ends
    legs = AirspaceLegs.build([a, b], req.airspace)
    for k, end in ((0, "origin"), (1, "destination")):
        if k in legs.table.inside:
            zid = legs.table.inside[k]
            raise InfeasibleError(
                f"the mission's {end} is inside no-fly zone {zid!r} (grown by buffer_m "
                f"{req.airspace.buffer_m:g} m)", field=legs.zone_field(req.airspace, zid))
    if not np.isfinite(legs.table.distance_m[0, 1]):
        around = ", ".join(repr(z) for z in legs.table.blocking_zones(0, 1))
        raise InfeasibleError("no path from origin to destination keeps out of no-fly zone "
                              f"{around}", field="airspace")  # fmt: skip
    if legs.table._straight[0, 1]:
        return straight, ends
    lengths, tracks = legs.table.segments().of_leg(0, 1, 0.0, 0.0)
    return [(float(d), float(t)) for d, t in zip(lengths, tracks, strict=True)], legs.path(0, 1)


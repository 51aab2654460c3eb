"""Where each place of a plan is drawn, and what a plan's sorties are as plain records.

Shared by the PNG, the GeoJSON and the HTML map, so all three place, colour and describe a
sortie the same way.
"""

from __future__ import annotations

import colorsys
import math
from dataclasses import dataclass
from datetime import datetime
from typing import Literal

import numpy as np

from app.schemas.routes import PlanRequest, PlanResponse, SortieOut, clock_at
from energy.constants import EARTH_RADIUS_M, J_PER_WH

# Qualitative colours (matplotlib's tab10 then the light half of tab20) without the reds,
# which mark unserved deliveries: neighbouring sorties differ strongly; beyond 18 sorties the
# colours cycle.
PALETTE = (
    "#1f77b4", "#ff7f0e", "#2ca02c", "#9467bd", "#8c564b",
    "#e377c2", "#7f7f7f", "#bcbd22", "#17becf", "#aec7e8",
    "#ffbb78", "#98df8a", "#c5b0d5", "#c49c94", "#f7b6d2",
    "#c7c7c7", "#dbdb8d", "#9edae5",
)  # fmt: skip
UNSERVED_COLOUR = "#d62728"


# Above this many legs an arrowhead on every leg is clutter; each sortie's first leg then
# carries the only one, which still gives the loop's direction.
ARROWS_ALL_LEGS_MAX = 150


def arrows_on_every_leg(resp: PlanResponse) -> bool:
    """Whether every leg gets an arrowhead (else only each sortie's first leg)."""
    return sum(len(s.legs) for s in resp.sorties) <= ARROWS_ALL_LEGS_MAX


def sortie_colour(index: int) -> str:
    """Colour of sortie ``index`` (0-based) of a one-depot plan; cycles through
    :data:`PALETTE`. Several hubs: :func:`sortie_colours`."""
    return PALETTE[index % len(PALETTE)]


# Several hubs: each hub a hue (tab10's strong colours without red, so that no hub looks
# unserved), its sorties shades of it: lightness steps that alternate dark and light, so
# that a hub's neighbouring sorties still differ; beyond len(HUB_SHADES) they cycle.
HUB_HUES = PALETTE[:9]
HUB_SHADES = (0.42, 0.62, 0.30, 0.72, 0.52, 0.36, 0.80)


def _shade(colour: str, lightness: float) -> str:
    """``colour`` (``#rrggbb``) at HLS ``lightness``, its hue and saturation kept."""
    r, g, b = (int(colour[k:k + 2], 16) / 255.0 for k in (1, 3, 5))
    h, _, sat = colorsys.rgb_to_hls(r, g, b)
    rgb = colorsys.hls_to_rgb(h, lightness, max(sat, 0.35))
    return "#" + "".join(f"{round(255 * c):02x}" for c in rgb)


def several_hubs(req: PlanRequest) -> bool:
    """Whether ``req`` flies from more than one depot (then the maps colour by hub)."""
    return len(hubs(req)) > 1


def hub_colour(req: PlanRequest, hub_id: str) -> str:
    """Hub ``hub_id``'s hue on the maps: black with one depot (as always), else its own."""
    if not several_hubs(req):
        return "#000000"
    ids = [h.id for h in hubs(req)]
    return HUB_HUES[ids.index(hub_id) % len(HUB_HUES)]


def sortie_colours(req: PlanRequest, resp: PlanResponse) -> list[str]:
    """Each sortie's colour on every map (PNG, HTML, GeoJSON), in the order of
    ``resp.sorties``: :func:`sortie_colour` with one depot; with several, shades of its
    hub's hue (:func:`hub_colour`), numbered within the hub."""
    if not several_hubs(req):
        return [sortie_colour(k) for k in range(len(resp.sorties))]
    seen: dict[str, int] = {}
    out = []
    for s in resp.sorties:
        home = s.depot or req.depot.id
        k = seen.get(home, 0)
        seen[home] = k + 1
        out.append(_shade(hub_colour(req, home), HUB_SHADES[k % len(HUB_SHADES)]))
    return out


def colours_repeat(colours: list[str]) -> bool:
    """Whether two sorties share a colour (then the maps tag each sortie by name)."""
    return len(set(colours)) < len(colours)


def plural(count: int, word: str, many: str | None = None) -> str:
    """``"1 sortie"``, ``"2 sorties"``: the count with the right form of ``word``."""
    return f"{count} {word if count == 1 else (many or word + 's')}"


def clock(seconds: float, req: PlanRequest | None = None) -> str:
    """A plan's time for a planner: the clock time ``HH:MM`` when ``req`` has a start_time
    (in its offset), else ``h:mm`` from the plan's start (e.g. ``1:05``)."""
    if req is not None and req.start_time is not None:
        return datetime.fromisoformat(clock_at(req.start_time, seconds)).strftime("%H:%M")
    minutes = round(seconds / 60.0)
    return f"{minutes // 60}:{minutes % 60:02d}"


def duration(seconds: float) -> str:
    """A span of time for a planner: ``"34 min"``, ``"4 h 05 min"``."""
    minutes = round(seconds / 60.0)
    if minutes < 60:
        return f"{minutes} min"
    return f"{minutes // 60} h {minutes % 60:02d} min"


def vehicle_label(sortie: SortieOut, req: PlanRequest | None = None) -> str:
    """Which drone flies ``sortie``: its ``vehicle_id``, else ``"<type>#<k>"`` from the fleet.

    ``k`` is the 0-based drone number within its fleet entry, as the scheduler numbers them;
    without ``req`` the fleet-wide number stands in.
    """
    if sortie.vehicle_id:
        return sortie.vehicle_id
    first = 0
    if req is not None:
        first = sum(e.count for e in req.fleet[: sortie.fleet_index])
    return f"{sortie.drone}#{sortie.vehicle - first}"


def sortie_name(index: int) -> str:
    """A sortie's tag on the maps, ``"S<k>"`` with ``k`` its 0-based index in ``sorties``.

    The same number as the JSON's and the GeoJSON's ``sortie`` field, so a tag on the map
    finds its sortie in the response without an off-by-one.
    """
    return f"S{index}"


def sortie_label(
    index: int, sortie: SortieOut, req: PlanRequest | None = None, compact: bool = False
) -> str:
    """One line describing a sortie: number, drone, stops, energy, battery share, times.

    ``compact`` drops the word "battery" (for a legend whose title says it).
    """
    battery = f"{100 * sortie.battery_fraction:.0f} %" + ("" if compact else " battery")
    hub = (f" from {sortie.depot}" if req is not None and sortie.depot and several_hubs(req)
           else "")  # fmt: skip
    text = (
        f"{sortie_name(index)} {vehicle_label(sortie, req)}{hub}: "
        f"{plural(len(sortie.stops), 'stop')}, "
        f"{sortie.energy_j / J_PER_WH:.0f} Wh, {battery}"
    )
    if sortie.start_s is not None and sortie.end_s is not None:
        text += f", {clock(sortie.start_s, req)}-{clock(sortie.end_s, req)}"
    return text


@dataclass(frozen=True)
class Layout:
    """Drawing coordinates of every place of a plan.

    Attributes
    ----------
    kind
        ``"geo"`` (lat/lon input), ``"planar"`` (x_m/y_m) or ``"matrix"`` (only distances).
    xy_m
        Place id -> (east, north) in metres from the depot: an equirectangular projection
        about the depot for geo input (good to well under 1 % within tens of km), the
        given metres for planar input, a classical-MDS layout for matrix input (distances
        only approximately kept, orientation arbitrary).
    native
        Place id -> the input's own coordinates: ``(lon, lat)`` for geo, ``(x_m, y_m)`` for
        planar, None for matrix input.
    """

    kind: Literal["geo", "planar", "matrix"]
    xy_m: dict[str, tuple[float, float]]
    native: dict[str, tuple[float, float]] | None


def hubs(req: PlanRequest) -> list:
    """Every depot of ``req``: its ``depots``, else the one ``depot``."""
    return list(req.depots) if req.depots else [req.depot]


def layout(req: PlanRequest) -> Layout:
    """Place every location of ``req`` for drawing (see :class:`Layout`)."""
    places = [*hubs(req), *req.deliveries]
    if req.distance_matrix_m is None and req.depot.kind == "geo":
        lat0 = math.radians(req.depot.lat)
        kx = EARTH_RADIUS_M * math.cos(lat0) * math.pi / 180.0
        ky = EARTH_RADIUS_M * math.pi / 180.0
        native = {p.id: (float(p.lon), float(p.lat)) for p in places}
        lon0, lat0_deg = native[req.depot.id]
        xy = {
            k: (((lon - lon0 + 180.0) % 360.0 - 180.0) * kx, (lat - lat0_deg) * ky)
            for k, (lon, lat) in native.items()
        }
        return Layout("geo", xy, native)
    if req.distance_matrix_m is None and req.depot.kind == "planar":
        native = {p.id: (float(p.x_m), float(p.y_m)) for p in places}
        x0, y0 = native[req.depot.id]
        return Layout("planar", {k: (x - x0, y - y0) for k, (x, y) in native.items()}, native)
    d = np.asarray(req.distance_matrix_m, dtype=float)
    d = 0.5 * (d + d.T)
    n = len(d)
    centring = np.eye(n) - 1.0 / n
    gram = -0.5 * centring @ (d**2) @ centring
    w, v = np.linalg.eigh(gram)
    pts = v[:, -2:] * np.sqrt(np.maximum(w[-2:], 0.0))
    pts = pts[:, ::-1] - pts[0, ::-1]  # largest axis across, the depot at the origin
    xy = {p.id: (float(pts[i, 0]), float(pts[i, 1])) for i, p in enumerate(places)}
    return Layout("matrix", xy, None)


def sortie_polyline(
    s: SortieOut, req: PlanRequest, lay: Layout
) -> list[tuple[float, float]] | None:
    """The sortie's track in the input's own coordinates: its legs' paths joined (around
    no-fly zones), else straight through its places; None for matrix input."""
    if lay.native is None:
        return None
    if s.legs and all(leg.path for leg in s.legs):
        out = [tuple(s.legs[0].path[0])]
        for leg in s.legs:
            out += [tuple(p) for p in leg.path[1:]]
        return [(float(x), float(y)) for x, y in out]
    home = s.depot or req.depot.id
    return [lay.native[p] for p in [home, *s.stops, home]]


def zone_rings(req: PlanRequest) -> list[tuple[str, list[list[tuple[float, float]]]]]:
    """Each no-fly zone as (id, rings) in the input's coordinates, one entry per polygon.

    Rings are closed (first vertex repeated last), as GeoJSON wants them.
    """
    if req.airspace is None:
        return []
    out = []
    for z in req.airspace.no_fly_zones:
        for poly in z.rings():
            rings = []
            for ring in poly:
                pts = [(float(v[0]), float(v[1])) for v in ring]
                rings.append(pts if pts[0] == pts[-1] else [*pts, pts[0]])
            out.append((z.id, rings))
    return out


def to_xy_m(
    req: PlanRequest, lay: Layout, pts: list[tuple[float, float]]
) -> list[tuple[float, float]]:
    """Input coordinates -> the drawing's metres (see :class:`Layout`)."""
    if lay.kind == "planar":
        x0, y0 = lay.native[req.depot.id]  # type: ignore[index]
        return [(x - x0, y - y0) for x, y in pts]
    lon0, lat0 = lay.native[req.depot.id]  # type: ignore[index]
    ky = EARTH_RADIUS_M * math.pi / 180.0
    kx = ky * math.cos(math.radians(lat0))
    return [(((lon - lon0 + 180.0) % 360.0 - 180.0) * kx, (lat - lat0) * ky) for lon, lat in pts]


def stop_times(resp: PlanResponse) -> dict[str, tuple[float | None, float | None]]:
    """Delivery id -> (arrive_s, depart_s) from the legs, None where the plan has no times."""
    times: dict[str, tuple[float | None, float | None]] = {}
    for s in resp.sorties:
        for here, there in zip(s.legs, s.legs[1:], strict=False):
            times[here.to] = (here.arrive_s, there.depart_s)
    return times

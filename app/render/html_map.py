"""An HTML map of a lat/lon plan (folium / Leaflet) that also works offline.

folium links Leaflet, jQuery, Bootstrap and Font Awesome from CDNs; offline those fail and
the page stays blank. So the map uses only Leaflet's core (polylines, circle markers,
tooltips, div icons; no popups, which need jQuery), drops every CDN link and inlines the
bundled Leaflet 1.9.3 (``assets/leaflet-1.9.3``, see its SOURCE.md). There is no tile layer
by default (tiles need internet): sorties are drawn on a plain background with a scale bar,
a north arrow and a legend. ``tiles="OpenStreetMap"`` (or any folium tile name or URL) adds
a background for use online.
"""

from __future__ import annotations

import html
import math
import re
from functools import cache
from pathlib import Path

import folium
from branca.element import MacroElement
from jinja2 import Template

from app.render.layout import (
    UNSERVED_COLOUR,
    Layout,
    arrows_on_every_leg,
    clock,
    duration,
    hub_colour,
    hubs,
    layout,
    plural,
    several_hubs,
    sortie_colours,
    sortie_label,
    sortie_name,
    sortie_polyline,
    stop_times,
    vehicle_label,
    zone_rings,
)
from app.schemas.routes import PlanRequest, PlanResponse, SortieOut
from energy.constants import J_PER_WH

ASSETS = Path(__file__).with_name("assets") / "leaflet-1.9.3"
BACKGROUND = "#f2f1ec"

_CDN_TAG = re.compile(
    r'<script src="https?://[^"]*"></script>|<link rel="stylesheet" href="https?://[^"]*"/>'
)


@cache
def _leaflet_inline() -> str:
    js = (ASSETS / "leaflet.js").read_text(encoding="utf-8")
    css = (ASSETS / "leaflet.css").read_text(encoding="utf-8")
    return f"<style>{css}</style>\n<script>{js}</script>\n"


def _bearing_on_screen_deg(a: tuple[float, float], b: tuple[float, float]) -> float:
    """Direction from ``a`` to ``b`` ((lon, lat) pairs) on a Web-Mercator map, clockwise
    from up: the angle an arrowhead must be turned to point along the drawn line."""

    def merc_y(lat: float) -> float:
        return math.degrees(math.log(math.tan(math.pi / 4 + math.radians(lat) / 2)))

    dx = (b[0] - a[0] + 180.0) % 360.0 - 180.0
    dy = merc_y(b[1]) - merc_y(a[1])
    return math.degrees(math.atan2(dx, dy)) % 360.0


def _radius_px(payload_kg: float, many: bool) -> float:
    """Circle radius (px): area grows with the payload, as in the PNG."""
    base, per_kg = (2.5, 1.1) if many else (4.0, 1.6)
    return math.sqrt(base**2 + per_kg**2 * 4.0 * min(payload_kg, 10.0))


def _hubs_html(req: PlanRequest, resp: PlanResponse) -> str:
    """The legend's key of the depots: one with one depot; each hub in its hue, with how
    many sorties fly from it, with several."""
    if not several_hubs(req):
        return (f'<span class="dr-dot" style="background:#000;border-radius:0"></span>'
                f"depot {html.escape(req.depot.id)}")
    out = []
    for h in hubs(req):
        n = sum(1 for s in resp.sorties if (s.depot or req.depot.id) == h.id)
        out.append(f'<span class="dr-hub"><span class="dr-dot" style="background:'
                   f'{hub_colour(req, h.id)};border-radius:0"></span>hub '
                   f"{html.escape(h.id)} ({plural(n, 'sortie')})</span>")
    return " ".join(out) + "<br>"


def _legend_html(req: PlanRequest, resp: PlanResponse, arrows_all: bool,
                 colours: list[str]) -> str:
    served = sum(len(s.stops) for s in resp.sorties)
    rows = []
    for k, s in enumerate(resp.sorties):
        rows.append(
            f'<div class="dr-row"><span class="dr-swatch" style="background:{colours[k]}">'
            f"</span>{html.escape(sortie_label(k, s, req))}</div>"
        )
    unserved = ""
    if resp.unserved:
        items = "".join(
            f"<li><b>{html.escape(u.id)}</b>: {html.escape(u.reason)}</li>" for u in resp.unserved
        )
        unserved = (
            f'<div class="dr-head"><span class="dr-dot" style="background:{UNSERVED_COLOUR};'
            f'border:2px solid #000"></span>unserved '
            f"({len(resp.unserved)})</div><ul class=\"dr-reasons\">{items}</ul>"
        )
    title = (
        f"{plural(len(req.deliveries), 'delivery', 'deliveries')}, "
        f"{plural(len(resp.sorties), 'sortie')}: "
        f"{resp.total_energy_j / J_PER_WH:,.0f} Wh, {resp.total_distance_m / 1000:,.1f} km"
    )
    sub = f"{resp.status} ({resp.method}); {served} served, {len(resp.unserved)} unserved"
    if resp.makespan_s is not None:
        sub += f"; makespan {duration(resp.makespan_s)}"
    times = ", take-off-landing h:mm" if any(s.start_s is not None for s in resp.sorties) else ""
    arrows = "" if arrows_all else "<div class=\"dr-note\">arrows on each sortie's first leg</div>"
    return f"""
<div id="dr-legend" class="dr-box">
  <div class="dr-title">{html.escape(title)}</div>
  <div class="dr-note">{html.escape(sub)}</div>
  <div class="dr-head">{_hubs_html(req, resp)} &nbsp; <span class="dr-dot"></span>delivery
    (area &prop; payload)</div>
  {unserved}
  <div class="dr-head">{plural(len(resp.sorties), "sortie")}
    (drone: stops, energy, battery{times})</div>
  <div class="dr-rows">{"".join(rows)}</div>
  {arrows}
</div>
<div id="dr-north" class="dr-box" title="north is up">&#9650;<br>N</div>
"""


_CSS = f"""
<style>
  .leaflet-container {{ background: {BACKGROUND}; }}
  .dr-box {{ position: absolute; z-index: 1000; background: rgba(255,255,255,0.93);
    border: 1px solid #999; border-radius: 4px; font: 12px/1.35 sans-serif; }}
  #dr-legend {{ top: 10px; right: 10px; max-width: 360px; max-height: calc(100% - 40px);
    overflow-y: auto; padding: 6px 8px; }}
  #dr-north {{ top: 80px; left: 10px; padding: 4px 7px; text-align: center;
    font-weight: bold; font-size: 13px; }}
  .dr-title {{ font-weight: bold; font-size: 13px; }}
  .dr-note {{ color: #444; }}
  .dr-head {{ margin-top: 5px; font-weight: bold; }}
  .dr-row {{ white-space: nowrap; font-size: 11px; }}
  .dr-swatch {{ display: inline-block; width: 16px; height: 4px; margin: 0 5px 2px 0;
    vertical-align: middle; }}
  .dr-dot {{ display: inline-block; width: 9px; height: 9px; border-radius: 50%;
    border: 1px solid #333; margin-right: 4px; vertical-align: middle; }}
  .dr-reasons {{ margin: 2px 0 0 0; padding-left: 18px; font-size: 11px; }}
  .dr-arrow {{ font-size: 11px; line-height: 12px; text-align: center; }}
  /* The drone layers sit under the zoom buttons and the north arrow (top: 80px). */
  .leaflet-top.leaflet-left .leaflet-control-layers {{ margin-top: 60px; font-size: 12px; }}
  .dr-stops td, .dr-stops th {{ padding: 0 6px 0 0; font-size: 11px; text-align: left; }}
</style>
"""


def _sortie_tip(index: int, sortie: SortieOut, req: PlanRequest) -> str:
    """Hover text of a sortie line: its legend line, stops, and energy by phase if given."""
    tip = html.escape(sortie_label(index, sortie, req))
    tip += "<br>stops: " + html.escape(" → ".join(sortie.stops))
    if sortie.energy_breakdown_j:
        parts = ", ".join(
            f"{html.escape(k)} {v / J_PER_WH:.0f} Wh" for k, v in sortie.energy_breakdown_j.items()
        )
        tip += f"<br>energy by phase: {parts}"
    return tip


def _sortie_popup(
    index: int, sortie: SortieOut, req: PlanRequest, times: dict
) -> str:
    """Click text of a sortie line: its legend line and a table of its stops and times."""
    rows = []
    for n, stop in enumerate(sortie.stops):
        arrive, depart = times.get(stop, (None, None))
        cells = [str(n), html.escape(stop),
                 "" if arrive is None else clock(arrive, req),
                 "" if depart is None else clock(depart, req)]  # fmt: skip
        rows.append("<tr>" + "".join(f"<td>{c}</td>" for c in cells) + "</tr>")
    return (
        f"<b>{html.escape(sortie_label(index, sortie, req))}</b>"
        '<table class="dr-stops"><tr><th>#</th><th>stop</th><th>arrives</th><th>leaves</th>'
        "</tr>" + "".join(rows) + "</table>"
    )


class _Popup(MacroElement):
    """A click popup bound with Leaflet core's ``bindPopup`` (folium's Popup needs jQuery)."""

    _template = Template(
        "{% macro script(this, kwargs) %}"
        "{{ this._parent.get_name() }}.bindPopup({{ this.content|tojson }}, {maxWidth: 420});"
        "{% endmacro %}"
    )

    def __init__(self, content: str) -> None:
        super().__init__()
        self._name = "DrPopup"
        self.content = content


class _MetricScale(MacroElement):
    """Leaflet's scale bar in metres only (folium's ``control_scale`` adds feet too)."""

    _template = Template(
        "{% macro script(this, kwargs) %}"
        "L.control.scale({imperial: false, maxWidth: 200}).addTo({{ this._parent.get_name() }});"
        "{% endmacro %}"
    )


def _add_arrows(
    layer: folium.FeatureGroup, path: list[str], lay: Layout, colour: str, every_leg: bool
) -> None:
    """Direction arrows a little past the middle of the sortie's first leg (every leg when
    ``every_leg``), turned as the screen shows the leg."""
    for i in range(len(path) - 1) if every_leg else range(1):
        a, b = lay.native[path[i]], lay.native[path[i + 1]]
        if a == b:
            continue
        mid = (a[1] + 0.55 * (b[1] - a[1]), a[0] + 0.55 * (b[0] - a[0]))
        turn = _bearing_on_screen_deg(a, b)
        folium.Marker(
            mid,
            icon=folium.DivIcon(
                html=f'<div class="dr-arrow" style="color:{colour};'
                f'transform:rotate({turn:.1f}deg)">&#9650;</div>',
                icon_size=(12, 12),
                icon_anchor=(6, 6),
                class_name="dr-arrow-icon",
            ),
            interactive=False,
        ).add_to(layer)


def _add_zones(m: folium.Map, req: PlanRequest) -> None:
    """The no-fly zones, grey, in a layer of their own (none without zones)."""
    drawn_zones = zone_rings(req)
    zones = folium.FeatureGroup(name="no-fly zones")
    if drawn_zones:
        zones.add_to(m)
    for zid, rings in drawn_zones:
        folium.Polygon(
            [[(lat, lon) for lon, lat in ring] for ring in rings], color="#444", weight=1,
            fill=True, fill_color="#888", fill_opacity=0.35,
            tooltip=f"no-fly zone <b>{html.escape(zid)}</b>",
        ).add_to(zones)  # fmt: skip


def _add_deliveries(
    m: folium.Map, req: PlanRequest, resp: PlanResponse, ll: dict, colour_of: dict,
    times: dict, many: bool,
) -> None:
    """One circle per delivery in its sortie's colour (sized by payload), unserved ones
    marked with their reason."""
    reasons = {u.id: u.reason for u in resp.unserved}
    for d in req.deliveries:
        if d.id in reasons:
            tip = f"<b>{html.escape(d.id)}</b> unserved, {d.payload_kg:g} kg<br>" + html.escape(
                reasons[d.id]
            )
            folium.CircleMarker(
                ll[d.id], radius=7, color="#000", weight=2, fill=True,
                fill_color=UNSERVED_COLOUR, fill_opacity=1.0, tooltip=tip,
            ).add_to(m)  # fmt: skip
            continue
        k, colour = colour_of.get(d.id, (-1, "#ffffff"))
        tip = f"<b>{html.escape(d.id)}</b>, {d.payload_kg:g} kg"
        if k >= 0:
            tip += f", sortie {sortie_name(k)}"
        arrive, _ = times.get(d.id, (None, None))
        if arrive is not None:
            tip += f", arrives {clock(arrive, req)}"
        folium.CircleMarker(
            ll[d.id], radius=_radius_px(d.payload_kg, many), color="#222", weight=1,
            fill=True, fill_color=colour, fill_opacity=0.95, tooltip=tip,
        ).add_to(m)  # fmt: skip


def _add_hubs(m: folium.Map, req: PlanRequest, ll: dict) -> None:
    """A square per depot (hub): black with one, each hub's hue with several; its id as
    the tooltip."""
    for hub in hubs(req):
        folium.Marker(
            ll[hub.id],
            icon=folium.DivIcon(
                html='<div style="width:14px;height:14px;background:'
                f'{hub_colour(req, hub.id)};border:2px solid #000;outline:1px solid #fff">'
                "</div>",
                icon_size=(18, 18),
                icon_anchor=(9, 9),
            ),
            tooltip=f"depot {html.escape(hub.id)}",
        ).add_to(m)


def plan_map(req: PlanRequest, resp: PlanResponse, tiles: str | None = None) -> folium.Map:
    """The plan as a folium Map (Leaflet core only; see :func:`plan_map_html`).

    Raises
    ------
    ValueError
        If the request has no lat/lon coordinates (planar or distance-matrix input).
    """
    lay = layout(req)
    if lay.kind != "geo" or lay.native is None:
        raise ValueError("an HTML map needs lat/lon coordinates; use the PNG or GeoJSON")
    ll = {k: (lat, lon) for k, (lon, lat) in lay.native.items()}
    many = len(req.deliveries) > 60
    m = folium.Map(
        location=list(ll[req.depot.id]),
        tiles=tiles,
        control_scale=False,  # added below without the imperial half
        prefer_canvas=len(req.deliveries) > 60,
        zoom_start=13,
        zoom_snap=0.25,  # fractional zoom: the plan fills the window, not half of it
    )
    # Instance lists: folium's own are class-level and shared by every map.
    m.default_js = []
    m.default_css = []
    lats = [p[0] for p in ll.values()]
    lons = [p[1] for p in ll.values()]
    # The legend covers the right side; keep the plan clear of it.
    m.fit_bounds(
        [[min(lats), min(lons)], [max(lats), max(lons)]],
        padding_top_left=(60, 30),
        padding_bottom_right=(390, 40),
    )

    arrows_all = arrows_on_every_leg(resp)
    _add_zones(m, req)
    # One layer per drone, toggled in Leaflet's layer control (core Leaflet, no jQuery);
    # with several hubs each layer names its drone's hub.
    groups: dict[str, folium.FeatureGroup] = {}
    for s in resp.sorties:
        name = vehicle_label(s, req)
        if name not in groups:
            hub = f"hub {s.depot}: " if several_hubs(req) and s.depot else ""
            groups[name] = folium.FeatureGroup(
                name=html.escape(f"{hub}drone {name}")).add_to(m)
    times = stop_times(resp)
    colour_of: dict[str, tuple[int, str]] = {}
    colours = sortie_colours(req, resp)
    for k, s in enumerate(resp.sorties):
        colour = colours[k]
        sorties = groups[vehicle_label(s, req)]
        home = s.depot or req.depot.id
        path = [home, *s.stops, home]
        track = sortie_polyline(s, req, lay) or [lay.native[p] for p in path]
        line = folium.PolyLine(
            [(lat, lon) for lon, lat in track],
            color=colour,
            weight=3 if not many else 2,
            opacity=0.9,
            tooltip=_sortie_tip(k, s, req),
        )
        line.add_child(_Popup(_sortie_popup(k, s, req, times)))
        line.add_to(sorties)
        for stop in s.stops:
            colour_of[stop] = (k, colour)
        _add_arrows(sorties, path, lay, colour, arrows_all)

    _add_deliveries(m, req, resp, ll, colour_of, times, many)
    _add_hubs(m, req, ll)
    _MetricScale().add_to(m)
    # Top left, under the zoom buttons: the legend holds the top right.
    folium.LayerControl(position="topleft", collapsed=len(groups) > 12).add_to(m)
    root = m.get_root()
    root.header.add_child(folium.Element(_CSS), name="droneroute_css")
    root.html.add_child(folium.Element(_legend_html(req, resp, arrows_all, colours)), name="legend")
    return m


def plan_map_html(req: PlanRequest, resp: PlanResponse, tiles: str | None = None) -> str:
    """A self-contained HTML page of the plan: Leaflet inlined, no CDN links.

    Parameters
    ----------
    req, resp
        The plan request (coordinates, payloads) and its plan.
    tiles
        None (default) for a plain background that needs no internet; otherwise a folium
        tile name or URL template, fetched by the browser when the page opens.

    Raises
    ------
    ValueError
        If the request has no lat/lon coordinates.
    """
    page = plan_map(req, resp, tiles).get_root().render()
    page = _CDN_TAG.sub("", page)
    return page.replace("<head>", "<head>\n" + _leaflet_inline(), 1)

"""A planner's picture of a plan: one colour per sortie, direction, payloads, scale, north.

What the figure holds, and the rules that keep it readable at 200 deliveries:

- each sortie a line of its own colour, listed in a legend with its drone, stops, energy
  (Wh), battery share and times when the plan has them; when the colours cycle (more
  sorties than :data:`~app.render.layout.PALETTE` has) each sortie is also tagged
  ``S0``, ``S1``, … (its index in ``sorties``) at its farthest stop; with several hubs each
  hub has a hue (its square on the map, its line in the markers' key with its sorties'
  count) and its sorties shades of it (``layout.sortie_colours``), each labelled with its
  hub;
- an arrowhead on every leg, or only on each sortie's first leg above
  :data:`ARROWS_ALL_LEGS_MAX` legs (the first leg gives the loop's direction);
- drop-off markers whose area grows with the payload, with a size legend;
- unserved deliveries as red crosses, their reasons written under the map;
- labels placed greedily where they overlap no other label or marker (a label that fits
  nowhere is left out and counted), and none above :data:`LABEL_MAX_DELIVERIES` deliveries
  except for unserved ones; the figure says so;
- a scale bar and a north arrow for lat/lon and planar plans; a plan given only by a
  distance matrix is laid out from its distances (classical MDS), which the axes say, with
  neither.
"""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # files only: the service and CI have no display
import matplotlib.patheffects as path_effects
import matplotlib.pyplot as plt
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.ticker import FuncFormatter
from matplotlib.transforms import Bbox
from mpl_toolkits.axes_grid1.anchored_artists import AnchoredSizeBar

from app.render.layout import (
    ARROWS_ALL_LEGS_MAX,
    UNSERVED_COLOUR,
    Layout,
    arrows_on_every_leg,
    clock,
    colours_repeat,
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
    to_xy_m,
    vehicle_label,
    zone_rings,
)
from app.schemas.routes import PlanRequest, PlanResponse
from energy.constants import J_PER_WH

LABEL_MAX_DELIVERIES = 60
LEGEND_MAX_SORTIES = 60
_LEGEND_ONE_COLUMN_MAX = 30
UNSERVED_REASONS_SHOWN = 4

GID_SORTIE = "sortie"
GID_ZONE = "no-fly-zone"
GID_LABEL = "delivery-label"
GID_ARROW = "arrow"
GID_SORTIE_TAG = "sortie-tag"

_FIGSIZE_IN = (13.0, 7.6)  # width, height without the notes under the map
_AXES_LEFT, _AXES_WIDTH = 0.05, 0.55  # figure fraction
_TOP_MARGIN_IN, _BOTTOM_MARGIN_IN, _NOTE_LINE_IN = 0.75, 0.6, 0.155
_REASON_CHARS = 140
_LABEL_OFFSETS_PT = ((5, 4), (5, -4), (-5, 4), (-5, -4), (0, 8), (0, -8), (9, 0), (-9, 0))


def _marker_area_pt2(payload_kg: float, many: bool) -> float:
    """Scatter marker area (pt²): grows linearly with the payload, smaller for big plans."""
    base, per_kg = (8.0, 7.0) if many else (18.0, 16.0)
    return base + per_kg * min(payload_kg, 10.0)


def _nice_length_m(span_m: float) -> float:
    """A 1, 2 or 5 × 10^k length near a fifth of ``span_m``, for the scale bar."""
    target = max(span_m / 5.0, 1e-3)
    exp = math.floor(math.log10(target))
    for step in (5.0, 2.0, 1.0):
        if step * 10**exp <= target:
            return step * 10**exp
    return 10**exp


def _length_text(metres: float) -> str:
    return f"{metres / 1000:g} km" if metres >= 1000 else f"{metres:g} m"


def _shorten(text: str, chars: int) -> str:
    return text if len(text) <= chars else text[: chars - 1] + "…"


def _limits(lay: Layout, box_ratio: float) -> tuple[float, float, float, float]:
    """Axis limits around every place, widened so 1 m is as long across as up the box."""
    xs = [p[0] for p in lay.xy_m.values()]
    ys = [p[1] for p in lay.xy_m.values()]
    span = max(max(xs) - min(xs), max(ys) - min(ys), 1.0)
    pad = 0.06 * span
    x0, x1, y0, y1 = min(xs) - pad, max(xs) + pad, min(ys) - pad, max(ys) + pad
    w, h = x1 - x0, y1 - y0
    if h / w < box_ratio:
        grow = 0.5 * (w * box_ratio - h)
        y0, y1 = y0 - grow, y1 + grow
    else:
        grow = 0.5 * (h / box_ratio - w)
        x0, x1 = x0 - grow, x1 + grow
    return x0, x1, y0, y1


def _overlaps(box: Bbox, others: list[Bbox]) -> bool:
    return any(box.overlaps(o) for o in others)


def _place_labels(
    fig: Figure,
    ax,
    items: list[tuple[str, tuple[float, float], dict, str]],
    obstacles: list[Bbox],
) -> int:
    """Greedy label placement: the first candidate offset free of labels and markers wins.

    ``items`` are (text, anchor xy, text style, gid). Returns how many were left out
    because every candidate offset collided.
    """
    renderer = fig.canvas.get_renderer()
    inside = ax.get_window_extent(renderer)
    placed: list[Bbox] = []
    skipped = 0
    for label, xy, style, gid in items:
        for dx, dy in _LABEL_OFFSETS_PT:
            text = ax.annotate(
                label,
                xy,
                xytext=(dx, dy),
                textcoords="offset points",
                ha="left" if dx > 0 else ("right" if dx < 0 else "center"),
                va="bottom" if dy > 0 else ("top" if dy < 0 else "center"),
                zorder=6,
                gid=gid,
                path_effects=[path_effects.withStroke(linewidth=2.2, foreground="white")],
                **({"fontsize": 7} | style),
            )
            box = text.get_window_extent(renderer)
            fits = inside.containsx(box.x0) and inside.containsx(box.x1)
            fits = fits and inside.containsy(box.y0) and inside.containsy(box.y1)
            if fits and not _overlaps(box, placed) and not _overlaps(box, obstacles):
                placed.append(box)
                break
            text.remove()
        else:
            skipped += 1
    return skipped


def _marker_boxes(ax, points: list[tuple[tuple[float, float], float]]) -> list[Bbox]:
    """Display-space boxes of scatter markers given (xy, area pt²): labels must avoid them."""
    to_px = ax.figure.dpi / 72.0
    boxes = []
    for xy, area in points:
        cx, cy = ax.transData.transform(xy)
        r = 0.5 * math.sqrt(area) * to_px
        boxes.append(Bbox.from_extents(cx - r, cy - r, cx + r, cy + r))
    return boxes


def _north_arrow(ax, planar: bool) -> None:
    ax.annotate(
        "N" if not planar else "N (+y)",
        xy=(0.95, 0.97),
        xytext=(0.95, 0.86),
        xycoords="axes fraction",
        ha="center",
        va="top",
        fontsize=10,
        fontweight="bold",
        arrowprops={"arrowstyle": "-|>", "color": "black", "lw": 1.5},
        zorder=7,
    )


def _drone_summary(req: PlanRequest, resp: PlanResponse,
                   colours: list[str]) -> tuple[list[Line2D], list[str]]:
    """One legend line per drone (at most :data:`LEGEND_MAX_SORTIES`): its sorties, stops,
    energy and day (and its hub, with several), in the colour of its first sortie."""
    by_drone: dict[str, list[int]] = {}
    for k, s in enumerate(resp.sorties):
        by_drone.setdefault(vehicle_label(s, req), []).append(k)
    handles, labels = [], []
    for name, ks in list(by_drone.items())[:LEGEND_MAX_SORTIES]:
        mine = [resp.sorties[k] for k in ks]
        hub = (f" from {mine[0].depot}" if several_hubs(req) and mine[0].depot else "")
        text = (f"{name}{hub}: {plural(len(ks), 'sortie')} ({sortie_name(ks[0])}…), "
                f"{plural(sum(len(s.stops) for s in mine), 'stop')}, "
                f"{sum(s.energy_j for s in mine) / J_PER_WH:.0f} Wh")
        starts = [s.start_s for s in mine if s.start_s is not None]
        ends = [s.end_s for s in mine if s.end_s is not None]
        if starts and ends:
            text += f", {clock(min(starts), req)}-{clock(max(ends), req)}"
        handles.append(Line2D([], [], color=colours[ks[0]], lw=2))
        labels.append(text)
    if len(by_drone) > LEGEND_MAX_SORTIES:
        handles.append(Line2D([], [], color="none"))
        labels.append(f"… {len(by_drone) - LEGEND_MAX_SORTIES} more drones (see the JSON)")
    return handles, labels


def _notes(reasons: dict[str, str], many: bool, arrows_every_leg: bool,
           colours: list[str], by_hub: bool) -> list[str]:
    """The lines under the map: what was left out, repeated colours, the unserved reasons."""
    notes = []
    if many:
        notes.append(f"Labels left out above {LABEL_MAX_DELIVERIES} deliveries"
                     + (" (unserved ones keep theirs)." if len(reasons) <= LABEL_MAX_DELIVERIES
                        else "."))
    if not arrows_every_leg:
        notes.append(f"Arrows on each sortie's first leg only (more than "
                     f"{ARROWS_ALL_LEGS_MAX} legs).")
    if by_hub:
        notes.append("Each hub has its own hue, its sorties shades of it.")
    if colours_repeat(colours):
        notes.append(f"Colours repeat after {len(set(colours))} sorties: each sortie is "
                     "tagged S0, S1, … at its farthest stop, as in the legend.")
    if reasons:
        notes.append(f"Unserved (red ×), {plural(len(reasons), 'delivery', 'deliveries')}:")
        for k, v in list(reasons.items())[:UNSERVED_REASONS_SHOWN]:
            notes.append(f"    {k}: {_shorten(v, _REASON_CHARS)}")
        if len(reasons) > UNSERVED_REASONS_SHOWN:
            notes.append(f"    … and {len(reasons) - UNSERVED_REASONS_SHOWN} more "
                         "(see the plan's unserved list)")
    return notes


def _draw_zones(ax: Axes, req: PlanRequest, lay: Layout) -> None:
    """The no-fly zones, hatched grey, each named at its centre."""
    for zid, rings in zone_rings(req):
        outline = to_xy_m(req, lay, rings[0])
        ax.fill([x for x, _ in outline], [y for _, y in outline], facecolor="#bbbbbb",
                edgecolor="#555555", hatch="//", alpha=0.6, zorder=1, gid=GID_ZONE)
        cx = sum(x for x, _ in outline) / len(outline)
        cy = sum(y for _, y in outline) / len(outline)
        ax.text(cx, cy, zid, fontsize=7, ha="center", va="center", color="#333333", zorder=1)


def _draw_sorties(
    ax: Axes, req: PlanRequest, resp: PlanResponse, lay: Layout, width: float, many: bool,
    arrows_every_leg: bool, colours: list[str],
) -> tuple[list[Line2D], list[tuple[tuple[float, float], float]], dict[str, str]]:
    """Every sortie's line and arrows: (lines, arrow marker spots, colour of each stop)."""
    handles: list[Line2D] = []
    markers_arrow: list[tuple[tuple[float, float], float]] = []  # labels avoid arrowheads too
    colour_of: dict[str, str] = {}
    for k, s in enumerate(resp.sorties):
        colour = colours[k]
        home = s.depot or req.depot.id
        path = [home, *s.stops, home]
        track = sortie_polyline(s, req, lay)
        drawn = to_xy_m(req, lay, track) if track is not None else [lay.xy_m[p] for p in path]
        xs = [x for x, _ in drawn]
        ys = [y for _, y in drawn]
        (line,) = ax.plot(xs, ys, color=colour, lw=width, alpha=0.9, zorder=2, gid=GID_SORTIE)
        handles.append(line)
        for stop in s.stops:
            colour_of[stop] = colour
        for i in range(len(path) - 1) if arrows_every_leg else range(1):
            (ax_, ay_), (bx, by) = lay.xy_m[path[i]], lay.xy_m[path[i + 1]]
            if (ax_, ay_) == (bx, by):
                continue
            markers_arrow.append(((ax_ + 0.515 * (bx - ax_), ay_ + 0.515 * (by - ay_)), 60.0))
            ax.annotate(
                "",
                xy=(ax_ + 0.58 * (bx - ax_), ay_ + 0.58 * (by - ay_)),
                xytext=(ax_ + 0.45 * (bx - ax_), ay_ + 0.45 * (by - ay_)),
                arrowprops={
                    "arrowstyle": "-|>",
                    "color": colour,
                    "lw": width,
                    "mutation_scale": 11 if not many else 8,
                    "shrinkA": 0,
                    "shrinkB": 0,
                },
                zorder=3,
                gid=GID_ARROW,
            )
    return handles, markers_arrow, colour_of


def _draw_deliveries(
    ax: Axes, req: PlanRequest, lay: Layout, reasons: dict[str, str], colour_of: dict[str, str],
    many: bool,
) -> list[tuple[tuple[float, float], float]]:
    """Deliveries (area by payload; unserved a red ×) and the depots (each in its hub's hue
    when there are several): their marker spots."""
    markers: list[tuple[tuple[float, float], float]] = []
    for d in req.deliveries:
        xy = lay.xy_m[d.id]
        if d.id in reasons:
            area = 70.0
            ax.scatter(*xy, s=area, marker="X", color=UNSERVED_COLOUR, edgecolors="black",
                       linewidths=0.6, zorder=5)
        else:
            area = _marker_area_pt2(d.payload_kg, many)
            ax.scatter(*xy, s=area, color=colour_of.get(d.id, "white"), edgecolors="0.15",
                       linewidths=0.5, zorder=4)
        markers.append((xy, area))
    for hub in hubs(req):
        depot_xy = lay.xy_m[hub.id]
        ax.scatter(*depot_xy, s=110, marker="s", color=hub_colour(req, hub.id),
                   edgecolors="black", linewidths=0.8, zorder=5)
        markers.append((depot_xy, 110.0))
    return markers


def _label_axes(ax: Axes, req: PlanRequest, lay: Layout) -> None:
    """Axes in km from the depot (none for a matrix layout, which has no scale)."""
    if lay.kind == "matrix":
        ax.set_xticks([])
        ax.set_yticks([])
        ax.set_xlabel("layout from the distance matrix (classical MDS): not to scale, "
                      "orientation arbitrary")
    else:
        km = FuncFormatter(lambda v, _pos: f"{v / 1000:g}")
        ax.xaxis.set_major_formatter(km)
        ax.yaxis.set_major_formatter(km)
        hub = req.depot.id
        if lay.kind == "geo":
            ax.set_xlabel(f"km east of {hub}")
            ax.set_ylabel(f"km north of {hub}")
        else:
            ax.set_xlabel(f"x from {hub} (km)")
            ax.set_ylabel(f"y from {hub} (km)")
        ax.tick_params(labelsize=8)
        ax.grid(alpha=0.2, lw=0.5)


def _sortie_legend(
    fig: Figure, req: PlanRequest, resp: PlanResponse, handles: list[Line2D], top: float,
    colours: list[str],
) -> None:
    """The sorties' legend right of the map (per drone when there are too many), its font
    shrunk until it fits the figure."""
    timed = any(s.start_s is not None for s in resp.sorties)
    if len(handles) > LEGEND_MAX_SORTIES:
        # Too many sorties to list in readable type: a summary per drone instead.
        two_columns = False
        shown, labels = _drone_summary(req, resp, colours)
        title = (f"{plural(len(resp.sorties), 'sortie')} on {plural(len(shown), 'drone')}: "
                 "too many to list, per drone here, every sortie in the JSON")
    else:
        two_columns = len(handles) > _LEGEND_ONE_COLUMN_MAX
        shown = handles
        labels = [sortie_label(k, s, req, compact=two_columns)
                  for k, s in enumerate(resp.sorties)]  # fmt: skip
        title = (plural(len(resp.sorties), "sortie") + " (drone: stops, energy, battery"
                 + (", take-off-landing)" if timed else ")"))
    if shown:
        renderer = fig.canvas.get_renderer()
        # Shrink the font until the legend fits the figure's width.
        for size in (7.0, 6.5, 6.0, 5.5, 5.0) if not two_columns else (6.0, 5.5, 5.0, 4.5):
            legend = fig.legend(
                shown,
                labels,
                loc="upper left",
                bbox_to_anchor=(_AXES_LEFT + _AXES_WIDTH + 0.02, top),
                fontsize=size,
                ncol=2 if two_columns else 1,
                title=title,
                title_fontsize=8,
                frameon=False,
                handlelength=1.6,
                columnspacing=1.0,
            )
            right = legend.get_window_extent(renderer).x1 / fig.bbox.width
            if right <= 0.995 or size <= 5.0 - 0.5 * two_columns:
                break
            legend.remove()


def _hub_sorties(req: PlanRequest, resp: PlanResponse) -> list[tuple]:
    """(hub, how many sorties fly from it) for every depot of ``req``."""
    return [(h, sum(1 for s in resp.sorties if (s.depot or req.depot.id) == h.id))
            for h in hubs(req)]  # fmt: skip


def _marker_legend(
    fig: Figure, req: PlanRequest, resp: PlanResponse, reasons: dict[str, str], many: bool,
    bottom: float,
) -> None:
    """The markers' key: the depot (each hub in its hue, with its sorties' count), three
    delivery sizes, the unserved cross."""
    payloads = [d.payload_kg for d in req.deliveries if d.id not in reasons] or [1.0]
    top = max(payloads)
    sizes = sorted({round(v, 1) for v in (min(payloads), 0.5 * (min(payloads) + top), top)})
    key = [Line2D([], [], marker="s", ls="none", color=hub_colour(req, h.id),
                  markeredgecolor="black", markersize=8) for h in hubs(req)]
    key_labels = ([f"depot ({req.depot.id})"] if not several_hubs(req) else
                  [f"hub {h.id} ({plural(n, 'sortie')})" for h, n in _hub_sorties(req, resp)])
    for kg in sizes:
        key.append(Line2D([], [], marker="o", ls="none", markerfacecolor="white",
                          markeredgecolor="0.15",
                          markersize=math.sqrt(_marker_area_pt2(kg, many))))
        key_labels.append(f"delivery, {kg:g} kg")
    if reasons:
        key.append(Line2D([], [], marker="X", ls="none", color=UNSERVED_COLOUR,
                          markeredgecolor="black", markersize=8))
        key_labels.append(f"unserved ({len(reasons)}), reasons below the map")
    fig.legend(key, key_labels, loc="lower left",
               bbox_to_anchor=(_AXES_LEFT + _AXES_WIDTH + 0.02, bottom), fontsize=7,
               title="markers (area ∝ payload)", title_fontsize=8, frameon=False)


def _sortie_tags(req: PlanRequest, resp: PlanResponse, lay: Layout,
                 colours: list[str]) -> list[tuple]:
    """When colours repeat, each sortie's tag at its farthest stop from its hub (so that a
    line finds its legend entry), as label items; none otherwise."""
    if not colours_repeat(colours):
        return []
    items = []
    for k, s in enumerate(resp.sorties):
        hub = lay.xy_m[s.depot or req.depot.id]
        far = max(s.stops, key=lambda p, hub=hub: math.dist(lay.xy_m[p], hub))
        style = {"color": colours[k], "fontweight": "bold", "fontsize": 6.5}
        items.append((sortie_name(k), lay.xy_m[far], style, GID_SORTIE_TAG))
    return items


def plan_figure(req: PlanRequest, resp: PlanResponse) -> Figure:
    """Draw the plan ``resp`` of request ``req`` (see the module docstring for what it holds).

    Returns
    -------
    matplotlib.figure.Figure
        Sortie lines carry gid ``"sortie"``, placed labels ``"delivery-label"``; the first
        figure legend lists the sorties, the second the markers and their sizes.
    """
    lay = layout(req)
    n = len(req.deliveries)
    many = n > LABEL_MAX_DELIVERIES
    reasons = {u.id: u.reason for u in resp.unserved}
    arrows_every_leg = arrows_on_every_leg(resp)

    colours = sortie_colours(req, resp)
    notes = _notes(reasons, many, arrows_every_leg, colours, several_hubs(req))
    # Room under the map for every note line plus one for the skipped-labels count.
    notes_in = _NOTE_LINE_IN * (len(notes) + 1)
    width_in, map_in = _FIGSIZE_IN
    height_in = map_in + notes_in
    bottom = (_BOTTOM_MARGIN_IN + notes_in) / height_in
    top = 1.0 - _TOP_MARGIN_IN / height_in
    fig = plt.figure(figsize=(width_in, height_in), dpi=110)
    ax = fig.add_axes((_AXES_LEFT, bottom, _AXES_WIDTH, top - bottom))
    x0, x1, y0, y1 = _limits(lay, (top - bottom) * height_in / (_AXES_WIDTH * width_in))
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_aspect("equal", adjustable="box")

    width = 1.6 if not many else 0.9
    _draw_zones(ax, req, lay)
    handles, markers_arrow, colour_of = _draw_sorties(
        ax, req, resp, lay, width, many, arrows_every_leg, colours
    )
    markers = _draw_deliveries(ax, req, lay, reasons, colour_of, many)
    _label_axes(ax, req, lay)
    fig.canvas.draw()  # fixes the limits the equal aspect chose, so pixels are final

    if lay.kind != "matrix":
        bar = _nice_length_m(ax.get_xlim()[1] - ax.get_xlim()[0])
        ax.add_artist(
            AnchoredSizeBar(ax.transData, bar, _length_text(bar), "lower left", pad=0.5,
                            borderpad=0.6, sep=4, size_vertical=0, frameon=True,
                            fontproperties={"size": 8})
        )
        _north_arrow(ax, lay.kind == "planar")

    few_unserved = len(reasons) <= LABEL_MAX_DELIVERIES
    items = [(d.id, lay.xy_m[d.id], {}, GID_LABEL) for d in req.deliveries
             if not many or (few_unserved and d.id in reasons)]  # fmt: skip
    items += _sortie_tags(req, resp, lay, colours)
    skipped = _place_labels(fig, ax, items, _marker_boxes(ax, markers + markers_arrow))
    if skipped:
        notes.insert(0, f"{plural(skipped, 'label')} left out where "
                     f"{'it' if skipped == 1 else 'they'} would overlap another label or marker.")
    fig.text(_AXES_LEFT, bottom - _BOTTOM_MARGIN_IN / height_in, "\n".join(notes), fontsize=8,
             va="top", ha="left", linespacing=1.35)

    _sortie_legend(fig, req, resp, handles, top, colours)
    _marker_legend(fig, req, resp, reasons, many, bottom)

    served = sum(len(s.stops) for s in resp.sorties)
    drones = len({(s.fleet_index, s.vehicle) for s in resp.sorties})
    head = (f"{plural(n, 'delivery', 'deliveries')}, {plural(len(resp.sorties), 'sortie')} "
            f"by {plural(drones, 'drone')}"
            + (f" from {plural(len(hubs(req)), 'hub')}" if several_hubs(req) else "")
            + f": {resp.total_energy_j / J_PER_WH:,.0f} Wh, "
            f"{resp.total_distance_m / 1000:,.1f} km")
    sub = (f"{resp.status} ({resp.method}); {served} served, {len(reasons)} unserved")
    if resp.makespan_s is not None:
        sub += f"; makespan {duration(resp.makespan_s)}"
    fig.suptitle(head + "\n" + sub, x=_AXES_LEFT, y=1.0 - 0.15 / height_in, ha="left",
                 va="top", fontsize=11)
    return fig


def write_plan_png(req: PlanRequest, resp: PlanResponse, path: str | Path) -> Path:
    """Draw the plan (:func:`plan_figure`) to the PNG file ``path``; return the path."""
    fig = plan_figure(req, resp)
    try:
        fig.savefig(path)
    finally:
        plt.close(fig)
    return Path(path)

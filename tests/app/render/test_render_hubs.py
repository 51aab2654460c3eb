"""Maps of plans over several hubs (issue 20): each hub a hue, its sorties shades of it.

One colour rule (``layout.sortie_colours``) for the PNG, the HTML map and the GeoJSON; the
legends name each hub. One-depot plans keep their palette.
"""

from __future__ import annotations

import colorsys
import re
from pathlib import Path

import pytest
from render_cases import city, planned
from test_render_html import _TOGGLE, _js_error, _page, needs_chromium

from app.render.browser import rendered_dom
from app.render.geojson import plan_geojson
from app.render.html_map import plan_map_html
from app.render.layout import HUB_SHADES, PALETTE, hub_colour, sortie_colours
from app.render.png import plan_figure

HUBS = [{"id": "west", "x_m": -2500, "y_m": 0}, {"id": "east", "x_m": 2500, "y_m": 300}]
SPOTS = [(-3000, 800, 1.0), (-2000, -900, 0.5), (2800, 1000, 1.2), (2000, -700, 0.8),
         (-2600, 1900, 0.4), (-500, 1500, 0.9), (3100, -1500, 0.6), (1800, 2100, 0.7)]  # fmt: skip


def _geo(p: dict) -> dict:
    # Metres about Davis become degrees, for the HTML map.
    return {"id": p["id"], "lat": 38.54 + p["y_m"] / 111_000.0,
            "lon": -121.76 + p["x_m"] / 87_000.0}  # fmt: skip


def _hub_plan():
    body = {
        "depots": [_geo(h) for h in HUBS],
        "deliveries": [{**_geo({"id": f"d{k}", "x_m": x, "y_m": y}), "payload_kg": q}
                       for k, (x, y, q) in enumerate(SPOTS)],
        "fleet": [{"drone": "octo-16", "count": 2, "depot": "west"},
                  {"drone": "m100", "count": 1, "depot": "east"}],
        "solver": {"method": "exact", "time_limit_s": 5},
    }  # fmt: skip
    return planned(body)


def _hue(colour: str) -> float:
    r, g, b = (int(colour[k:k + 2], 16) / 255.0 for k in (1, 3, 5))
    return colorsys.rgb_to_hls(r, g, b)[0]


def test_each_hub_has_a_hue_and_its_sorties_shades_of_it() -> None:
    req, resp = _hub_plan()
    colours = sortie_colours(req, resp)
    homes = [s.depot for s in resp.sorties]
    assert set(homes) == {"west", "east"}  # the case is what it says: both hubs fly
    assert hub_colour(req, "west") != hub_colour(req, "east")
    for colour, home in zip(colours, homes, strict=True):
        assert _hue(colour) == pytest.approx(_hue(hub_colour(req, home)), abs=0.01)
    # Within a hub, every sortie its own shade (up to HUB_SHADES of them).
    for hub in ("west", "east"):
        mine = [c for c, h in zip(colours, homes, strict=True) if h == hub]
        assert len(set(mine)) == min(len(mine), len(HUB_SHADES))


def test_one_depot_keeps_its_palette() -> None:
    req, resp = planned(city(10))
    assert sortie_colours(req, resp) == [PALETTE[k % len(PALETTE)]
                                         for k in range(len(resp.sorties))]  # fmt: skip
    assert hub_colour(req, req.depot.id) == "#000000"


def test_the_png_colours_by_hub_and_names_the_hubs() -> None:
    req, resp = _hub_plan()
    fig = plan_figure(req, resp)
    colours = sortie_colours(req, resp)
    ax = fig.axes[0]
    drawn = [line.get_color() for line in ax.lines if line.get_gid() == "sortie"]
    assert drawn == colours
    texts = [t.get_text() for legend in fig.legends for t in legend.get_texts()]
    for hub in ("west", "east"):
        assert any(t.startswith(f"hub {hub} (") for t in texts)
    labelled = [t for t in texts if t.startswith("S")]
    assert len(labelled) == len(resp.sorties)
    assert all(f"from {s.depot}" in t for s, t in zip(resp.sorties, labelled, strict=True))
    # Each hub's square in its own hue.
    squares = [c for c in ax.collections if len(c.get_sizes()) and c.get_sizes()[0] == 110]
    faces = sorted(tuple(round(v, 3) for v in c.get_facecolor()[0][:3]) for c in squares)
    want = sorted(tuple(round(int(hub_colour(req, h["id"])[k:k + 2], 16) / 255, 3)
                        for k in (1, 3, 5)) for h in HUBS)  # fmt: skip
    assert faces == want


def test_the_html_map_and_geojson_colour_by_hub() -> None:
    req, resp = _hub_plan()
    colours = sortie_colours(req, resp)
    page = plan_map_html(req, resp)
    for s in resp.sorties:
        assert f'"hub {s.depot}: drone {s.vehicle_id}"' in page  # each drone's layer
    for hub in ("west", "east"):
        assert f"hub {hub} (" in page and hub_colour(req, hub) in page
    for c in colours:
        assert f'"color": "{c}"' in page
    doc = plan_geojson(req, resp)
    strokes = [f["properties"]["stroke"] for f in doc["features"]
               if f["properties"].get("kind") == "sortie"]  # fmt: skip
    assert strokes == colours
    depots = {f["properties"]["id"]: f["properties"]["marker-color"] for f in doc["features"]
              if f["properties"].get("kind") == "depot"}  # fmt: skip
    assert depots == {h["id"]: hub_colour(req, h["id"]) for h in HUBS}


@needs_chromium
def test_the_hub_map_loads_and_its_layer_toggles_work(tmp_path: Path) -> None:
    req, resp = _hub_plan()
    html = plan_map_html(req, resp).replace("</body>", _TOGGLE + "</body>", 1)
    dom = rendered_dom(_page(tmp_path, html))
    assert not _js_error(dom), _js_error(dom)
    found = re.search(r'data-toggle="(\d+),(\d+),(\d+)"', dom)
    assert found, "the toggle script did not run"
    before, after, back = map(int, found.groups())
    assert after < before and back == before

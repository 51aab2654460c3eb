"""The HTML map: self-contained (works offline), and it really draws in headless Chromium."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import pytest
from render_cases import city, planar_body, planned, synthetic

from app.render.browser import chromium_path, rendered_dom, screenshot
from app.render.html_map import plan_map_html

ROOT = Path(__file__).resolve().parents[3]
needs_chromium = pytest.mark.skipif(
    chromium_path() is None,
    reason="no chromium on PATH (Debian: apt-get install chromium; .ci/run installs it)",
)
# Put before the page's own scripts: any uncaught error lands in an attribute we can read.
_CATCH = (
    "<script>window.onerror = function (m) {"
    " document.documentElement.setAttribute('data-js-error', String(m)); };</script>"
)


def _js_error(dom: str) -> str | None:
    found = re.search(r'<html[^>]*data-js-error="([^"]*)"', dom)
    return found.group(1) if found else None


def _page(tmp_path: Path, html: str) -> Path:
    path = tmp_path / "map.html"
    path.write_text(html.replace("<head>", "<head>\n" + _CATCH, 1), encoding="utf-8")
    return path


def test_map_is_self_contained() -> None:
    req, resp = planned(city(8))
    html = plan_map_html(req, resp)
    assert not re.search(r'<script[^>]+src="https?:', html)
    assert not re.search(r'<link[^>]+href="https?:', html)
    assert "L.map(" in html and 'version="1.9.3"' in html  # Leaflet inlined
    assert "$(" not in html  # no jQuery calls: folium's jQuery is not bundled
    assert "L.tileLayer(" not in html  # no tiles by default (they need internet)
    for d in req.deliveries:
        assert d.id in html
    online = plan_map_html(req, resp, tiles="OpenStreetMap")
    assert "L.tileLayer(" in online


def test_map_refuses_planar_plans() -> None:
    req, resp = planned(planar_body(4))
    with pytest.raises(ValueError, match="lat/lon"):
        plan_map_html(req, resp)


def test_cli_html_on_planar_input_is_exit_2(tmp_path: Path) -> None:
    path = tmp_path / "req.json"
    path.write_text(json.dumps(planar_body(4)))
    run = subprocess.run(
        [sys.executable, "-m", "app.cli.main", "plan", str(path), "--html",
         str(tmp_path / "m.html")],
        capture_output=True, text=True, cwd=ROOT, timeout=120, check=False,
    )  # fmt: skip
    assert run.returncode == 2
    assert "lat/lon" in json.loads(run.stderr)["detail"]
    assert not (tmp_path / "m.html").exists()


@needs_chromium
def test_map_draws_in_headless_chromium(tmp_path: Path) -> None:
    req, resp = planned(city(15))
    page = _page(tmp_path, plan_map_html(req, resp))
    dom = rendered_dom(page)
    assert not _js_error(dom), _js_error(dom)
    assert "leaflet-control-scale-line" in dom  # Leaflet ran and built its controls
    # Arrowheads and the depot are div icons: one per leg, plus one.
    legs = sum(len(s.legs) for s in resp.sorties)
    assert dom.count('class="dr-arrow"') == legs
    # Vector layers: a path per sortie, per delivery circle (SVG renderer below 60).
    paths = len(re.findall(r'<path[^>]*class="leaflet-interactive"', dom))
    assert paths == len(resp.sorties) + len(req.deliveries)
    shot = screenshot(page, tmp_path / "map.png", (1000, 700))
    assert shot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert shot.stat().st_size > 20_000  # a drawn map, not a blank page


@needs_chromium
def test_big_map_draws_on_canvas_in_chromium(tmp_path: Path) -> None:
    req, resp = synthetic(city(200), per_sortie=5)
    page = _page(tmp_path, plan_map_html(req, resp))
    dom = rendered_dom(page)
    assert not _js_error(dom), _js_error(dom)
    assert "<canvas" in dom  # preferCanvas above 60 deliveries
    assert dom.count('class="dr-arrow"') == len(resp.sorties)
    assert f"S{len(resp.sorties) - 1} " in dom  # the legend lists every sortie (0-based)


def _zoned_plan():
    # Two drones, a no-fly zone between the hub and some deliveries.
    body = city(12)
    body["fleet"] = [{"drone": "octo-16", "count": 2}]
    lat, lon = body["depot"]["lat"], body["depot"]["lon"]
    body["airspace"] = {"buffer_m": 20, "no_fly_zones": [{"id": "airfield", "polygon": [
        [lon + 0.004, lat - 0.002], [lon + 0.008, lat - 0.002], [lon + 0.008, lat + 0.002],
        [lon + 0.004, lat + 0.002]]}]}  # fmt: skip
    return planned(body)


def test_map_has_a_layer_per_drone_popups_and_zones() -> None:
    req, resp = _zoned_plan()
    page = plan_map_html(req, resp)
    drones = {s.vehicle_id for s in resp.sorties}
    assert "L.control.layers(" in page
    for name in drones:
        assert f'"drone {name}"' in page
    assert page.count(", {maxWidth: 420});") == len(resp.sorties)  # one popup per sortie
    assert "no-fly zone <b>airfield</b>" in page
    assert "$(" not in page  # still no jQuery


# After load: count the drawn vector paths, untick the first drone's layer, count again.
_TOGGLE = (
    "<script>window.addEventListener('load', function () { setTimeout(function () {"
    " var n = function () { return document.querySelectorAll('path.leaflet-interactive').length; };"
    " var before = n(); var box = document.querySelector('.leaflet-control-layers-selector');"
    " box.click(); var after = n(); box.click(); var back = n();"
    " document.documentElement.setAttribute('data-toggle', before + ',' + after + ',' + back);"
    " }, 500); });</script>"
)


@needs_chromium
def test_map_with_zones_loads_and_its_layer_toggles_work(tmp_path: Path) -> None:
    req, resp = _zoned_plan()
    html = plan_map_html(req, resp).replace("</body>", _TOGGLE + "</body>", 1)
    dom = rendered_dom(_page(tmp_path, html))
    assert not _js_error(dom), _js_error(dom)
    found = re.search(r'data-toggle="(\d+),(\d+),(\d+)"', dom)
    assert found, "the toggle script did not run"
    before, after, back = map(int, found.groups())
    # The first layer control entry is the no-fly zones group (one polygon), then drones.
    assert after < before and back == before

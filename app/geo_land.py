"""Is a point on land? Natural Earth's 1:110m land polygons (``app/data``), for one check:
a depot far out at sea whose lat and lon, swapped, fall on land (issue 20).

The polygons are loaded on first use (about 100 KB, 127 polygons, one STRtree), so requests
with planar coordinates, and the command line's other commands, never pay for them.
"""

from __future__ import annotations

import functools
import json
from pathlib import Path

DATA = Path(__file__).with_name("data") / "ne_110m_land.json"
# At 1:110m coastlines are kilometres off and small islands are missing: a point counts as
# "at sea" only this far (degrees, about 110 km at the equator) from every polygon.
SEA_MARGIN_DEG = 1.0


@functools.cache
def _land():  # type: ignore[no-untyped-def]
    """The land polygons in one STRtree (shapely imported here: see the module docstring)."""
    import shapely

    polys = json.loads(DATA.read_text())["polygons"]
    return shapely.STRtree([shapely.Polygon(rings[0], rings[1:]) for rings in polys])


def on_land(lat: float, lon: float) -> bool:
    """Whether (``lat``, ``lon``) lies in one of the land polygons."""
    import shapely

    return len(_land().query(shapely.Point(lon, lat), predicate="intersects")) > 0


def far_at_sea(lat: float, lon: float, margin_deg: float = SEA_MARGIN_DEG) -> bool:
    """Whether (``lat``, ``lon``) is more than ``margin_deg`` from every land polygon."""
    import shapely

    return len(_land().query(shapely.Point(lon, lat), predicate="dwithin",
                          distance=margin_deg)) == 0


def looks_swapped(lat: float, lon: float) -> bool:
    """A place far out at sea that, with lat and lon swapped, is on land: almost surely a
    swapped pair (an offshore depot near a coast is not flagged)."""
    return abs(lon) <= 90.0 and far_at_sea(lat, lon) and on_land(lon, lat)

"""Legs around no-fly zones (routing.model.airspace) against an independent reference.

The reference builds its own visibility graph: a segment is clear when no sample point along
it lies strictly inside a grown zone (more than 1e-6 m from its boundary), and Dijkstra runs
in plain Python. Both use the same grown zones (the definition of "kept out by buffer_m").
"""

from __future__ import annotations

import heapq
import itertools
import math

import numpy as np
import pytest
import shapely

from routing.model.airspace import grown_zones, leg_table


def _star(rng: np.random.Generator, centre: tuple[float, float], radius: float, k: int):
    # A star-shaped (often concave) polygon: random radii at sorted angles.
    angles = np.sort(rng.uniform(0, 2 * math.pi, k))
    radii = radius * rng.uniform(0.4, 1.0, k)
    pts = [(centre[0] + r * math.cos(a), centre[1] + r * math.sin(a))
           for a, r in zip(angles, radii, strict=True)]  # fmt: skip
    return shapely.make_valid(shapely.Polygon(pts))


def _case(seed: int):
    rng = np.random.default_rng(seed)
    zones = [(f"z{k}", _star(rng, tuple(rng.uniform(-1500, 1500, 2)), rng.uniform(150, 400),
                             int(rng.integers(4, 9)))) for k in range(4)]  # fmt: skip
    points = rng.uniform(-2000, 2000, (7, 2))
    return points, zones, float(rng.choice([0.0, 25.0, 80.0]))


def _clear(a, b, grown) -> bool:
    # Samples every 2 m along the segment, tested all at once (shapely's vectorised
    # predicates): same rule as a point-by-point loop, a hundred times faster.
    n = max(2, int(math.dist(a, b) / 2.0))
    t = np.linspace(0, 1, n + 1)[1:-1]
    xs, ys = a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])
    for _, g in grown:
        inside = shapely.contains_xy(g, xs, ys)
        if inside.any():
            pts = shapely.points(xs[inside], ys[inside])
            if (shapely.distance(g.boundary, pts) > 1e-6).any():
                return False
    return True


def _reference(points, zones, buffer_m):
    grown = grown_zones(zones, buffer_m)
    union = shapely.union_all([g for _, g in grown])
    nodes = []
    for poly in getattr(union, "geoms", [union]):
        for ring in (poly.exterior, *poly.interiors):
            nodes += list(ring.coords)[:-1]
    seen: dict[tuple, bool] = {}

    def clear(a, b) -> bool:
        key = (a, b) if a <= b else (b, a)
        if key not in seen:
            seen[key] = _clear(a, b, grown)
        return seen[key]

    n = len(points)
    out = np.full((n, n), math.inf)
    for i in range(n):
        for j in range(n):
            if i == j:
                out[i, j] = 0.0
                continue
            allv = [tuple(points[i]), tuple(points[j]), *nodes]
            dist = {0: 0.0}
            heap = [(0.0, 0)]
            while heap:
                d, u = heapq.heappop(heap)
                if u == 1:
                    out[i, j] = d
                    break
                if d > dist.get(u, math.inf):
                    continue
                for v in range(1, len(allv)):
                    nd = d + math.dist(allv[u], allv[v])
                    if nd < dist.get(v, math.inf) - 1e-12 and clear(allv[u], allv[v]):
                        dist[v] = nd
                        heapq.heappush(heap, (nd, v))
    return out


@pytest.mark.parametrize("seed", range(3))
def test_paths_are_shortest_and_keep_the_buffer(seed: int) -> None:
    points, zones, buffer_m = _case(seed)
    table = leg_table(points, zones, buffer_m)
    ref = _reference(points, zones, buffer_m)
    for i in range(len(points)):
        for j in range(len(points)):
            if i in table.inside or j in table.inside:
                continue
            assert table.distance_m[i, j] == pytest.approx(ref[i, j], abs=1e-6)
            path = table.path(i, j)
            length = sum(math.dist(a, b) for a, b in itertools.pairwise(path))
            assert length == pytest.approx(table.distance_m[i, j], abs=1e-6)
            line = shapely.LineString(path)
            for _, z in zones:
                assert z.distance(line) >= buffer_m - 1e-6


def test_inside_and_unreachable_places() -> None:
    ring = shapely.Polygon([(-100, -100), (100, -100), (100, 100), (-100, 100)],
                           [[(-50, -50), (50, -50), (50, 50), (-50, 50)]])  # fmt: skip
    box = shapely.Polygon([(300, -20), (340, -20), (340, 20), (300, 20)])
    points = np.array([[-500.0, 0.0], [0.0, 0.0], [320.0, 0.0], [500.0, 0.0]])
    table = leg_table(points, [("ring", ring), ("box", box)], 5.0)
    assert table.inside == {2: "box"}
    assert math.isinf(table.distance_m[0, 1])  # inside the ring's hole: walled in
    assert table.blocking_zones(0, 1) == ["ring"]
    assert math.isfinite(table.distance_m[0, 3]) and table.distance_m[0, 3] > 1000.0
    assert table.path(0, 3)[0] == (-500.0, 0.0) and len(table.path(0, 3)) > 2

"""Legs around no-fly zones: shortest paths outside buffered polygons (issue 20).

The leg table is built once per request: every leg becomes the shortest polyline between
its two places that keeps out of the zones grown by ``buffer_m``, found on a visibility
graph over the grown zones' vertices. The solvers never see the zones, only the longer legs.

Geometry is planar metres (the caller projects lat/lon). A zone is grown with mitred
joins, so it stays a polygon whose every point is at least ``buffer_m`` from the zone; a
path may run along its boundary. The true shortest path outside a round buffer would hug
arcs; the mitred one is a polygonal, slightly longer and so conservative, stand-in.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import shapely
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import shortest_path

from routing.model.segments import LegSegments

# The paths run along zones grown a hair beyond buffer_m, and a segment is blocked when it
# meets the zones grown a hair short of it: a segment along the outer boundary then clears
# the inner one by ~2e-7 m, so a plain (fast, prepared) intersects test decides, and no path
# comes nearer than buffer_m - 1e-7, well within the 1e-6 m the contract promises.
_GROW_EPS_M = 1e-7
_MITRE_LIMIT = 10.0


@dataclass
class LegTable:
    """Path lengths between every pair of places, and the paths on demand.

    Attributes
    ----------
    distance_m
        ``(n, n)`` shortest lengths outside the zones; ``inf`` where no path exists.
    inside
        Place index -> id of the zone it lies in (grown by ``buffer_m``).
    """

    points: np.ndarray
    distance_m: np.ndarray
    inside: dict[int, str]
    _straight: np.ndarray = field(repr=False)
    _nodes: np.ndarray = field(repr=False)
    _to_node: np.ndarray = field(repr=False)  # (n, V): place -> visible node, else inf
    _via: np.ndarray = field(repr=False)  # (n, V): best first node from place to node v
    _reach: np.ndarray = field(repr=False)  # (n, V): shortest place -> node v
    _pred: np.ndarray = field(repr=False)
    _last: np.ndarray = field(repr=False)  # (n, n), i < j: the last vertex of bent leg i -> j
    _zones: list[tuple[str, object]] = field(repr=False)

    def path(self, i: int, j: int) -> list[tuple[float, float]]:
        """The polyline of leg ``i -> j``, both places included (planar metres).

        Leg ``j -> i`` is the same polyline reversed (the zones do not care which way)."""
        a, b = self.points[i], self.points[j]
        if self._straight[i, j] or not np.isfinite(self.distance_m[i, j]):
            return [(float(a[0]), float(a[1])), (float(b[0]), float(b[1]))]
        if i > j:
            return self.path(j, i)[::-1]
        nodes, _ = self._chains(np.array([i]), np.array([j]))
        mid = [(float(x), float(y)) for x, y in self._nodes[nodes]]
        return [(float(a[0]), float(a[1])), *mid, (float(b[0]), float(b[1]))]

    def _chains(self, i: np.ndarray, j: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The zone vertices each bent leg i[k] -> j[k] (i < j) bends at, in flying order.

        Returns the vertices of every leg one after the other, and how many each has: from
        the first vertex (the one the shortest route from i reaches v through) along the
        predecessors to the last, v, recorded by :func:`leg_table`.
        """
        if len(i) == 0:
            return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
        v = self._last[i, j].astype(np.int64)
        u = self._via[i, v]
        back = [v]  # from the last vertex back along the predecessors to the first, u
        while not np.all(back[-1] == u):
            back.append(np.where(back[-1] == u, u, self._pred[u, back[-1]]))
        chain = np.stack(back, axis=1)  # rows end in repeats of u
        count = 1 + np.sum(chain[:, :-1] != u[:, None], axis=1)
        order = np.clip(count[:, None] - 1 - np.arange(chain.shape[1]), 0, None)
        forward = np.take_along_axis(chain, order, axis=1)
        return forward[np.arange(chain.shape[1]) < count[:, None]], count

    def segments(self, skip: set[int] | frozenset[int] = frozenset()) -> LegSegments:
        """Every bent leg's straight segments (length, track), for pricing in wind.

        ``skip``: places whose legs are not flown (beyond the zones' reach), left straight.
        Leg ``j -> i`` flies leg ``i -> j``'s segments backwards, on the opposite tracks.
        """
        n = len(self.points)
        bent = ~self._straight & np.isfinite(self.distance_m)
        out = sorted(set(skip) | set(self.inside))
        bent[out, :] = False
        bent[:, out] = False
        i, j = np.nonzero(np.triu(bent, 1))
        nodes, count = self._chains(i, j)
        size = count + 2
        starts = np.cumsum(size) - size
        pts = np.empty((int(np.sum(size)), 2))
        pts[starts] = self.points[i]
        pts[starts + count + 1] = self.points[j]
        middle = np.ones(len(pts), dtype=bool)
        middle[starts] = middle[starts + count + 1] = False
        pts[middle] = self._nodes[nodes]
        tail = np.ones(len(pts), dtype=bool)
        tail[starts + count + 1] = False  # a segment starts at every point but a leg's last
        begin = np.flatnonzero(tail)
        step = pts[begin + 1] - pts[begin]
        length = np.hypot(step[:, 0], step[:, 1])
        track = np.mod(np.degrees(np.arctan2(step[:, 0], step[:, 1])), 360.0)
        # The way back: each leg's segments reversed (within the leg), tracks turned round.
        per = count + 1
        first = np.cumsum(per) - per
        owner = np.repeat(np.arange(len(i)), per)
        rank = np.arange(len(owner)) - first[owner]
        back = first[owner] + per[owner] - 1 - rank
        m = len(i)
        index = np.full((n, n), -1, dtype=np.int64)
        index[i, j] = np.arange(m)
        index[j, i] = m + np.arange(m)
        offsets = np.concatenate([[0], np.cumsum(np.concatenate([per, per]))])
        return LegSegments(index, offsets, np.concatenate([length, length[back]]),
                           np.concatenate([track, np.mod(track[back] + 180.0, 360.0)]))

    def blocking_zones(self, i: int, j: int) -> list[str]:
        """Ids of the zones the straight leg ``i -> j`` would cross."""
        seg = shapely.LineString([self.points[i], self.points[j]])
        return [zid for zid, g in self._zones if shapely.relate_pattern(seg, g, "T********")]


def grown_zones(zones: list[tuple[str, object]], buffer_m: float) -> list[tuple[str, object]]:
    """Each zone (id, planar shapely geometry) grown by ``buffer_m`` with mitred joins."""
    return [
        (zid, shapely.buffer(g, buffer_m + _GROW_EPS_M, join_style="mitre",
                             mitre_limit=_MITRE_LIMIT))
        for zid, g in zones
    ]  # fmt: skip


def _ring_vertices(geom) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Every ring vertex, and the vertices before and after it along its ring."""
    rings = []
    for poly in getattr(geom, "geoms", [geom]):
        for ring in (poly.exterior, *poly.interiors):
            rings.append(np.asarray(ring.coords)[:-1])
    if not rings:
        empty = np.zeros((0, 2))
        return empty, empty, empty
    prev = np.concatenate([np.roll(r, 1, axis=0) for r in rings])
    nxt = np.concatenate([np.roll(r, -1, axis=0) for r in rings])
    return np.concatenate(rings), prev, nxt


def _side(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """Sign of the turn a -> b -> c (2-D cross product), broadcast."""
    return (b[..., 0] - a[..., 0]) * (c[..., 1] - a[..., 1]) - (b[..., 1] - a[..., 1]) * (
        c[..., 0] - a[..., 0]
    )


def _tangent(p: np.ndarray, v: np.ndarray, prev: np.ndarray, nxt: np.ndarray) -> np.ndarray:
    """Whether the line p -> v touches the polygon at v without entering it: both ring
    neighbours of v on one side. A shortest path bends only at such vertices, so the
    others need no visibility test (the reduced visibility graph)."""
    return _side(p, v, prev) * _side(p, v, nxt) >= -1e-9


class _Blocker:
    """The blocking geometry, prepared, with a cheap numpy pre-test per polygon of it.

    A segment that comes nearer a polygon's largest inscribed circle's centre than its
    radius enters the polygon; one that stays farther from the centre than every vertex
    misses it. Only segments neither rule settles get the exact prepared-geometry test
    (about half of them on a city of zones: most legs either miss every zone by far or
    cut through one's core).
    """

    def __init__(self, geom) -> None:
        self.geom = geom
        shapely.prepare(geom)
        parts = [g for g in getattr(geom, "geoms", [geom]) if not g.is_empty]
        rows = []
        for poly in parts:
            circle = shapely.maximum_inscribed_circle(poly, tolerance=1e-3)
            centre = np.asarray(circle.coords[0])
            inner = float(circle.length)  # from the centre to the nearest boundary point
            outer = float(np.max(np.hypot(*(np.asarray(poly.exterior.coords) - centre).T)))
            # Squared radii with margins far above float32 rounding at these scales (the
            # pre-test runs in float32): the rules must never decide a segment wrongly.
            rows.append((*centre, max(0.0, inner * (1 - 1e-4) - 0.1) ** 2,
                         (outer * (1 + 1e-4) + 0.1) ** 2))  # fmt: skip
        self.circles = np.asarray(rows, dtype=float).reshape(-1, 4)

    def clear(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """Whether each segment a[k] -> b[k] misses the blocking geometry."""
        # Relative to a reference point, so float32 keeps centimetres on a city's scale.
        ref = a.mean(axis=0) if len(a) else np.zeros(2)
        ax, ay = (np.ascontiguousarray(a[:, k] - ref[k], dtype=np.float32) for k in (0, 1))
        abx, aby = (np.ascontiguousarray(b[:, k] - a[:, k], dtype=np.float32) for k in (0, 1))
        inv = (1.0 / np.maximum(abx * abx + aby * aby, np.float32(1e-30))).astype(np.float32)
        hit = np.zeros(len(a), dtype=bool)
        near = np.zeros(len(a), dtype=bool)
        for cx, cy, inner2, outer2 in self.circles:
            dx = np.float32(cx - ref[0]) - ax
            dy = np.float32(cy - ref[1]) - ay
            t = np.clip((dx * abx + dy * aby) * inv, 0, 1)
            dx -= t * abx
            dy -= t * aby
            d2 = dx * dx + dy * dy
            hit |= d2 < inner2
            near |= d2 <= outer2
        todo = np.flatnonzero(near & ~hit)
        if len(todo):
            lines = shapely.linestrings(np.stack([a[todo], b[todo]], axis=1))
            hit[todo] = shapely.intersects(self.geom, lines)
        return ~hit


def _clear(a: np.ndarray, b: np.ndarray, blocking: _Blocker | None) -> np.ndarray:
    """Whether each segment a[k] -> b[k] misses the blocking geometry (None: nothing)."""
    if len(a) == 0 or blocking is None:
        return np.ones(len(a), dtype=bool)
    return blocking.clear(np.asarray(a, dtype=float), np.asarray(b, dtype=float))


def _node_graph(nodes, prev, nxt, blocking) -> tuple[np.ndarray, np.ndarray]:
    """All-pairs shortest lengths and predecessors between the zones' vertices, over the
    bitangent segments that clear the zones."""
    nv = len(nodes)
    a, b = np.triu_indices(nv, 1)
    keep = _tangent(nodes[a], nodes[b], prev[b], nxt[b]) & _tangent(
        nodes[b], nodes[a], prev[a], nxt[a]
    )
    a, b = a[keep], b[keep]
    vis = _clear(nodes[a], nodes[b], blocking)
    a, b = a[vis], b[vis]
    w = np.hypot(*(nodes[a] - nodes[b]).T)
    graph = csr_matrix((w, (a, b)), shape=(nv, nv))
    return shortest_path(graph, directed=False, return_predecessors=True)


def _to_nodes(pts, nodes, prev, nxt, blocking) -> np.ndarray:
    """``(n, V)`` length from each place straight to each vertex it sees at a tangent."""
    n, nv = len(pts), len(nodes)
    pi, vi = np.repeat(np.arange(n), nv), np.tile(np.arange(nv), n)
    keep = _tangent(pts[pi], nodes[vi], prev[vi], nxt[vi])
    pi, vi = pi[keep], vi[keep]
    seen = np.zeros((n, nv), dtype=bool)
    seen[pi, vi] = _clear(pts[pi], nodes[vi], blocking)
    gap = np.hypot(pts[:, None, 0] - nodes[None, :, 0], pts[:, None, 1] - nodes[None, :, 1])
    return np.where(seen, gap, np.inf)


def _reach(to_node, node_d, skip) -> tuple[np.ndarray, np.ndarray]:
    """Shortest place -> vertex lengths through the graph, and each one's first vertex."""
    n, nv = to_node.shape
    via = np.zeros((n, nv), dtype=np.int64)
    reach = np.full((n, nv), np.inf)
    for i in range(n):
        first = np.flatnonzero(np.isfinite(to_node[i]))
        if i in skip or len(first) == 0:
            continue
        cand = to_node[i, first][:, None] + node_d[first, :]
        k = np.argmin(cand, axis=0)
        via[i] = first[k]
        reach[i] = cand[k, np.arange(nv)]
    return via, reach


def _inside(pts, grown) -> dict[int, str]:
    """Place index -> the first grown zone covering it."""
    inside: dict[int, str] = {}
    point_geoms = shapely.points(pts)
    for zid, g in grown:
        for k in np.flatnonzero(shapely.covers(g, point_geoms)):
            inside.setdefault(int(k), zid)
    return inside


def leg_table(points_xy: np.ndarray, zones: list[tuple[str, object]], buffer_m: float) -> LegTable:
    """Shortest paths outside the grown zones between every pair of ``points_xy``.

    Parameters
    ----------
    points_xy
        ``(n, 2)`` planar metres, depot first.
    zones
        ``(id, shapely Polygon or MultiPolygon)`` in the same frame.
    buffer_m
        Safety distance kept from every zone.

    Returns
    -------
    LegTable
    """
    pts = np.asarray(points_xy, dtype=float).reshape(-1, 2)
    n = len(pts)
    grown = grown_zones(zones, buffer_m)
    union = shapely.union_all([g for _, g in grown]) if grown else shapely.Polygon()
    inner = [shapely.buffer(g, buffer_m - _GROW_EPS_M, join_style="mitre",
                            mitre_limit=_MITRE_LIMIT) for _, g in zones]  # fmt: skip
    blocking = shapely.union_all(inner) if inner else shapely.Polygon()
    blocking = None if blocking.is_empty else _Blocker(blocking)
    nodes, prev, nxt = _ring_vertices(union) if not union.is_empty else (np.zeros((0, 2)),) * 3
    nv = len(nodes)
    inside = _inside(pts, grown)

    iu, ju = np.triu_indices(n, 1)
    straight = np.eye(n, dtype=bool)
    clear = _clear(pts[iu], pts[ju], blocking)
    straight[iu, ju] = clear
    straight[ju, iu] = clear
    dist = np.sqrt(((pts[:, None, :] - pts[None, :, :]) ** 2).sum(axis=2))
    out = np.where(straight, dist, np.inf)

    to_node = np.full((n, nv), np.inf)
    via = np.zeros((n, nv), dtype=np.int64)
    reach = np.full((n, nv), np.inf)
    pred = np.zeros((nv, nv), dtype=np.int64)
    last = np.zeros((n, n), dtype=np.int32)
    if nv and not straight.all():
        node_d, pred = _node_graph(nodes, prev, nxt, blocking)
        to_node = _to_nodes(pts, nodes, prev, nxt, blocking)
        via, reach = _reach(to_node, node_d, inside)
        for i in range(n):
            js = np.flatnonzero(~straight[i])
            js = js[js > i]
            if len(js):
                cand = reach[i][None, :] + to_node[js]
                k = np.argmin(cand, axis=1)
                last[i, js] = k  # where the path leaves the zones: its chain, on demand
                best = cand[np.arange(len(js)), k]
                out[i, js] = best
                out[js, i] = best
    for k in inside:  # a place inside a zone has no legs (its straight ones are not flown)
        out[k, :] = np.inf
        out[:, k] = np.inf
        out[k, k] = 0.0
    return LegTable(pts, out, inside, straight, nodes, to_node, via, reach, pred, last, grown)

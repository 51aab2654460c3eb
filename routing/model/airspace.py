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
from routing.model.visibility import (
    bent_lengths,
    clear_kernel,
    leg_chains,
    leg_steps,
    reach_through,
)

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

    def restricted(self, idx) -> LegTable:
        """The table of the places ``idx`` (strictly increasing) of this one.

        Every entry depends only on its own pair of places (or its own place), so the
        result is bit for bit the table :func:`leg_table` builds on ``points[idx]``: several
        hubs read their legs off one table over all of them (issue 20). Increasing order
        keeps ``i < j`` meaning the same in both tables (``_last`` holds only those).

        Raises
        ------
        ValueError
            ``idx`` is not strictly increasing or leaves the table.
        """
        idx = np.asarray(idx, dtype=np.int64).ravel()
        if len(idx) and (idx[0] < 0 or idx[-1] >= len(self.points) or np.any(np.diff(idx) <= 0)):
            raise ValueError("restricted: idx must be strictly increasing places of the table")
        ix = np.ix_(idx, idx)
        where = {int(k): n for n, k in enumerate(idx)}
        inside = {where[k]: zid for k, zid in self.inside.items() if k in where}
        return LegTable(self.points[idx], self.distance_m[ix], inside, self._straight[ix],
                        self._nodes, self._to_node[idx], self._via[idx], self._reach[idx],
                        self._pred, self._last[ix], self._zones)  # fmt: skip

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
        count = np.zeros(len(i), dtype=np.int64)
        nodes = leg_chains(np.ascontiguousarray(i, dtype=np.int64),
                           np.ascontiguousarray(j, dtype=np.int64), self._last, self._via,
                           self._pred, count)  # fmt: skip
        return nodes, count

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
        i, j = (np.ascontiguousarray(k, dtype=np.int64) for k in np.nonzero(np.triu(bent, 1)))
        nodes, count = self._chains(i, j)
        step, back = leg_steps(i, j, count, nodes, self.points, self._nodes)
        length = np.hypot(step[:, 0], step[:, 1])
        track = np.mod(np.degrees(np.arctan2(step[:, 0], step[:, 1])), 360.0)
        # The way back (leg j -> i): each leg's segments reversed, tracks turned round.
        per = count + 1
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
    """The blocking geometry as flat edge arrays, with two circle rules per polygon.

    A segment that comes nearer a polygon's largest inscribed circle's centre than its
    radius enters the polygon; one that stays farther from the centre than every vertex
    misses it. Only segments neither rule settles are tested against the polygon's edges,
    compiled (:func:`routing.model.visibility.clear_kernel`): the closed-set predicate of
    shapely's ``intersects``, at a fraction of its cost (no geometry is built per segment).
    """

    def __init__(self, geom) -> None:
        self.geom = geom
        shapely.prepare(geom)
        parts = [g for g in getattr(geom, "geoms", [geom]) if not g.is_empty]
        lo, hi = (np.asarray(geom.bounds[:2]), np.asarray(geom.bounds[2:])) if parts else (
            np.zeros(2), np.zeros(2))  # fmt: skip
        self.ref = (lo + hi) / 2.0  # small relative coordinates: rounding far below 1e-7 m
        rows, edges, starts = [], [], [0]
        for poly in parts:
            circle = shapely.maximum_inscribed_circle(poly, tolerance=1e-3)
            centre = np.asarray(circle.coords[0])
            inner = float(circle.length)  # from the centre to the nearest boundary point
            outer = float(np.max(np.hypot(*(np.asarray(poly.exterior.coords) - centre).T)))
            # Squared radii with margins far above rounding: the rules must never decide
            # a segment wrongly.
            far = outer * (1 + 1e-4) + 0.1
            rows.append((*(centre - self.ref), max(0.0, inner * (1 - 1e-4) - 0.1) ** 2,
                         far**2, far))  # fmt: skip
            for ring in (poly.exterior, *poly.interiors):
                xy = np.asarray(ring.coords) - self.ref
                edges.append(np.concatenate([xy[:-1], xy[1:]], axis=1))
            starts.append(sum(map(len, edges)))
        self.circles = np.asarray(rows, dtype=float).reshape(-1, 5)
        self.starts = np.asarray(starts, dtype=np.int64)
        self.edges = np.concatenate(edges) if edges else np.zeros((0, 4))

    def covers(self, pts: np.ndarray) -> np.ndarray:
        """Whether each point lies in the blocking geometry (boundary included)."""
        pts = np.asarray(pts, dtype=float).reshape(-1, 2)
        return shapely.intersects_xy(self.geom, pts[:, 0], pts[:, 1])

    def clear(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """Whether each segment a[k] -> b[k] misses the blocking geometry."""
        k = np.arange(len(a))
        return self.clear_pairs(a, k, b, k)

    def clear_pairs(self, a: np.ndarray, ia: np.ndarray, b: np.ndarray,
                    ib: np.ndarray) -> np.ndarray:  # fmt: skip
        """Whether each segment ``a[ia[k]] -> b[ib[k]]`` misses the blocking geometry: the
        endpoints are tested once per point of ``a`` and ``b``, not once per segment."""
        a = np.asarray(a, dtype=float).reshape(-1, 2)
        b = np.asarray(b, dtype=float).reshape(-1, 2)
        out = np.empty(len(ia), dtype=np.bool_)
        ia = np.ascontiguousarray(ia, dtype=np.int64)
        ib = np.ascontiguousarray(ib, dtype=np.int64)
        clear_kernel(np.ascontiguousarray(a - self.ref), ia, self.covers(a),
                     np.ascontiguousarray(b - self.ref), ib, self.covers(b), self.circles,
                     self.starts, self.edges, out)  # fmt: skip
        return out


def _clear(a: np.ndarray, ia: np.ndarray, b: np.ndarray, ib: np.ndarray,
           blocking: _Blocker | None) -> np.ndarray:  # fmt: skip
    """Whether each segment ``a[ia[k]] -> b[ib[k]]`` misses the blocking geometry (None:
    nothing blocks)."""
    if len(ia) == 0 or blocking is None:
        return np.ones(len(ia), dtype=bool)
    return blocking.clear_pairs(a, ia, b, ib)


def _node_graph(nodes, prev, nxt, blocking) -> tuple[np.ndarray, np.ndarray]:
    """All-pairs shortest lengths and predecessors between the zones' vertices, over the
    bitangent segments that clear the zones."""
    nv = len(nodes)
    # at[a, b]: the line a -> b touches the zones at b without entering them (broadcast, so
    # each coordinate is read once); a bitangent does so at both ends.
    at = _tangent(nodes[:, None, :], nodes[None, :, :], prev[None, :, :], nxt[None, :, :])
    a, b = np.nonzero(np.triu(at & at.T, 1))
    vis = _clear(nodes, a, nodes, b, blocking)
    a, b = a[vis], b[vis]
    w = np.hypot(*(nodes[a] - nodes[b]).T)
    graph = csr_matrix((w, (a, b)), shape=(nv, nv))
    return shortest_path(graph, directed=False, return_predecessors=True)


def _to_nodes(pts, nodes, prev, nxt, blocking) -> np.ndarray:
    """``(n, V)`` length from each place straight to each vertex it sees at a tangent."""
    # Broadcast (place, vertex) rather than gathered pairs: the tangent test on every pair
    # reads each coordinate once.
    p, v = pts[:, None, :], nodes[None, :, :]
    keep = _tangent(p, v, prev[None, :, :], nxt[None, :, :])
    pi, vi = np.nonzero(keep)
    seen = np.zeros(keep.shape, dtype=bool)
    seen[pi, vi] = _clear(pts, pi, nodes, vi, blocking)
    gap = np.hypot(pts[:, None, 0] - nodes[None, :, 0], pts[:, None, 1] - nodes[None, :, 1])
    return np.where(seen, gap, np.inf)


def _sparse_rows(to_node: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The finite entries of each row of ``to_node``: row pointers, columns (ascending),
    values; a place sees some tens of the zones' hundreds of vertices."""
    rows, cols = np.nonzero(np.isfinite(to_node))
    ptr = np.zeros(len(to_node) + 1, dtype=np.int64)
    np.cumsum(np.bincount(rows, minlength=len(to_node)), out=ptr[1:])
    return ptr, cols.astype(np.int64), np.ascontiguousarray(to_node[rows, cols])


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
    pts = np.ascontiguousarray(np.asarray(points_xy, dtype=float).reshape(-1, 2))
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
    clear = _clear(pts, iu, pts, ju, blocking)
    straight[iu, ju] = clear
    straight[ju, iu] = clear
    dx, dy = (pts[:, None, k] - pts[None, :, k] for k in (0, 1))
    dist = np.sqrt(dx * dx + dy * dy)  # not a sum over a length-2 axis: numpy's slow case
    out = np.where(straight, dist, np.inf)

    to_node = np.full((n, nv), np.inf)
    via = np.zeros((n, nv), dtype=np.int64)
    reach = np.full((n, nv), np.inf)
    pred = np.zeros((nv, nv), dtype=np.int32)  # as scipy's predecessors
    last = np.zeros((n, n), dtype=np.int32)
    if nv and not straight.all():
        node_d, pred = _node_graph(nodes, prev, nxt, blocking)
        pred = np.ascontiguousarray(pred, dtype=np.int32)  # one compiled signature
        to_node = _to_nodes(pts, nodes, prev, nxt, blocking)
        ptr, idx, val = _sparse_rows(to_node)
        skip = np.zeros(n, dtype=np.bool_)
        skip[list(inside)] = True
        reach_through(ptr, idx, val, np.ascontiguousarray(node_d), skip, via, reach)
        # Each blocked leg's length, and the vertex its path leaves the zones at (its chain
        # of vertices is read back from the predecessors on demand).
        bent_lengths(straight, reach, ptr, idx, val, out, last)
    for k in inside:  # a place inside a zone has no legs (its straight ones are not flown)
        out[k, :] = np.inf
        out[:, k] = np.inf
        out[k, k] = 0.0
    return LegTable(pts, out, inside, straight, nodes, to_node, via, reach, pred, last, grown)

"""The leg table's compiled kernels (routing.model.visibility) against plain references.

The segment test must decide exactly as shapely's ``intersects`` on the segments the leg
table asks about, the hardest being those along the grown zones' boundaries (they clear
the blocking geometry by ~2e-7 m). The sparse min-plus kernels must give the lengths of a
full visibility graph (every place and vertex joined when clear, no tangent rule, scipy's
Dijkstra), and the bent legs' segments must add up to those lengths both ways.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
import shapely
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from routing.model import visibility
from routing.model.airspace import _GROW_EPS_M, _Blocker, _ring_vertices, grown_zones, leg_table


def _star(rng: np.random.Generator, radius: float, k: int):
    centre = rng.uniform(-3000, 3000, 2)
    angles = np.sort(rng.uniform(0, 2 * math.pi, k))
    r = radius * rng.uniform(0.4, 1.0, k)
    ring = np.stack([centre[0] + r * np.cos(angles), centre[1] + r * np.sin(angles)], axis=1)
    return shapely.make_valid(shapely.Polygon(ring))


def _case(seed: int, zones_n: int, places_n: int):
    rng = np.random.default_rng(seed)
    zones = [(f"z{k}", _star(rng, rng.uniform(300, 900), int(rng.integers(5, 14))))
             for k in range(zones_n)]  # fmt: skip
    return rng.uniform(-4000, 4000, (places_n, 2)), zones


def _geometry(zones, buffer_m: float):
    """The outer (path) vertices and the inner (blocking) geometry, as leg_table builds them."""
    union = shapely.union_all([g for _, g in grown_zones(zones, buffer_m)])
    nodes, _, _ = _ring_vertices(union)
    inner = shapely.union_all([shapely.buffer(g, buffer_m - _GROW_EPS_M, join_style="mitre",
                                              mitre_limit=10.0) for _, g in zones])  # fmt: skip
    return nodes, inner


@pytest.mark.parametrize("seed", range(2))
def test_segment_kernel_decides_as_shapely_on_the_tables_segments(seed: int) -> None:
    points, zones = _case(seed, 8, 60)
    nodes, inner = _geometry(zones, 25.0)
    blocker = _Blocker(inner)
    allp = np.concatenate([points, nodes])
    a, b = np.triu_indices(len(allp), 1)
    exact = ~shapely.intersects(inner, shapely.linestrings(np.stack([allp[a], allp[b]], axis=1)))
    fast = blocker.clear_pairs(allp, a, allp, b)
    assert 0.05 < exact.mean() < 0.95
    np.testing.assert_array_equal(fast, exact)
    # Along the boundary: consecutive vertices of the grown rings, 2e-7 m off the blocking.
    k = np.arange(len(nodes) - 1)
    along = ~shapely.intersects(inner, shapely.linestrings(np.stack([nodes[k], nodes[k + 1]], 1)))
    assert along.mean() > 0.5  # most consecutive pairs share a ring (the rest jump rings)
    np.testing.assert_array_equal(blocker.clear_pairs(nodes, k, nodes, k + 1), along)


def _full_graph(points, zones, buffer_m: float) -> np.ndarray:
    nodes, inner = _geometry(zones, buffer_m)
    allp = np.concatenate([points, nodes])
    a, b = np.triu_indices(len(allp), 1)
    ok = ~shapely.intersects(inner, shapely.linestrings(np.stack([allp[a], allp[b]], axis=1)))
    a, b = a[ok], b[ok]
    w = np.hypot(*(allp[a] - allp[b]).T)
    graph = csr_matrix((w, (a, b)), shape=(len(allp), len(allp)))
    return dijkstra(graph, directed=False, indices=np.arange(len(points)))[:, : len(points)]


@pytest.mark.parametrize("seed", range(2))
def test_table_lengths_are_a_full_visibility_graphs(seed: int) -> None:
    points, zones = _case(10 + seed, 7, 45)
    table = leg_table(points, zones, 30.0)
    ref = _full_graph(points, zones, 30.0)
    keep = np.setdiff1d(np.arange(len(points)), list(table.inside))
    got, want = table.distance_m[np.ix_(keep, keep)], ref[np.ix_(keep, keep)]
    assert np.array_equal(np.isinf(got), np.isinf(want))
    fin = np.isfinite(got)
    assert np.sum(fin & ~table._straight[np.ix_(keep, keep)]) > 100  # many legs bend
    np.testing.assert_allclose(got[fin], want[fin], rtol=0, atol=1e-6)


def test_segments_add_up_to_each_leg_both_ways() -> None:
    points, zones = _case(3, 6, 40)
    table = leg_table(points, zones, 20.0)
    seg = table.segments()
    assert seg.count > 50
    for i, j in itertools.permutations(range(len(points)), 2):
        if int(seg.index[i, j]) < 0:
            continue
        fwd, back = seg.of_leg(i, j, 0.0, 0.0), seg.of_leg(j, i, 0.0, 0.0)
        assert float(np.sum(fwd[0])) == pytest.approx(table.distance_m[i, j], abs=1e-6)
        np.testing.assert_array_equal(back[0], fwd[0][::-1])
        np.testing.assert_allclose(np.mod(back[1] - fwd[1][::-1], 360.0), 180.0, atol=1e-9)
        path = table.path(i, j)
        assert len(path) == len(fwd[0]) + 1
        assert sum(math.dist(p, q) for p, q in itertools.pairwise(path)) == pytest.approx(
            table.distance_m[i, j], abs=1e-6)


def _expand_reference(seg, a, b, distance_m, track_deg):
    # The dense numpy formulation LegSegments.expand had before its kernel.
    bent = seg.index[a, b]
    first = np.where(bent >= 0, seg.offsets[np.maximum(bent, 0)], 0)
    count = np.where(bent >= 0, seg.offsets[np.maximum(bent, 0) + 1] - first, 1)
    owner = np.repeat(np.arange(len(a)), count)
    rank = np.arange(len(owner)) - np.repeat(np.cumsum(count) - count, count)
    at = first[owner] + rank
    is_bent = bent[owner] >= 0
    length = np.where(is_bent, seg.length_m[np.where(is_bent, at, 0)], distance_m[a, b][owner])
    track = np.where(is_bent, seg.track_deg[np.where(is_bent, at, 0)], track_deg[a, b][owner])
    return owner, length, track


def test_expand_gives_every_legs_segments_as_the_dense_formulation() -> None:
    points, zones = _case(4, 6, 35)
    table = leg_table(points, zones, 15.0)
    seg = table.segments(skip={2})
    n = len(points)
    straight = np.hypot(*(points[:, None, :] - points[None, :, :]).transpose(2, 0, 1))
    track = np.mod(np.degrees(np.arctan2(points[None, :, 0] - points[:, None, 0],
                                         points[None, :, 1] - points[:, None, 1])), 360.0)
    rng = np.random.default_rng(0)
    a, b = rng.integers(0, n, 3000), rng.integers(0, n, 3000)
    assert 0.2 < np.mean(seg.index[a, b] >= 0) < 0.95  # bent and straight legs both
    for x, y in ((a, b), (a[:1], b[:1]), (a[:0], b[:0])):
        got = seg.expand(x, y, straight, track)
        want = _expand_reference(seg, x, y, straight, track)
        for g, w in zip(got, want, strict=True):
            np.testing.assert_array_equal(g, w)


def test_a_warm_table_compiles_nothing_new() -> None:
    # One signature per kernel, loaded ahead of any plan (routing.kernels): a strided input
    # or scipy's int32 predecessors must not make a plan pay a compile.
    visibility.compile_kernels()
    kernels = [visibility.clear_kernel, visibility.reach_through, visibility.bent_lengths,
               visibility.leg_chains, visibility.leg_steps, visibility.expand_legs]  # fmt: skip
    before = [len(k.signatures) for k in kernels]
    points, zones = _case(5, 4, 30)
    strided = np.repeat(points, 2, axis=1)[:, ::2]  # a non-contiguous view of the places
    table = leg_table(strided, zones, 10.0)
    seg = table.segments(skip={1})
    table.path(0, 2)
    frozen = np.arange(5, dtype=np.int32)
    frozen.setflags(write=False)  # a read-only int32 leg list, as a caller may hold one
    d = np.ones((len(points), len(points)))
    seg.expand(frozen, frozen[::-1], d, d)
    seg.restricted([0, 2, 3]).expand([0, 1], [2, 0], d, d)
    assert [len(k.signatures) for k in kernels] == before

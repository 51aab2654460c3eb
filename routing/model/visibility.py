"""Compiled kernels of the leg table around no-fly zones (routing.model.airspace).

Loops that numpy can only run by materialising every (segment, edge) or (leg, vertex)
pair, or by building one shapely geometry per segment:

- whether segments miss the blocking polygons (:func:`clear_kernel`);
- the shortest route from each place to each zone vertex (:func:`reach_through`);
- each bent leg's length (:func:`bent_lengths`);
- the vertices each bent path bends at, and its segments (:func:`leg_chains`,
  :func:`leg_steps`), and the segments of any legs, for pricing (:func:`expand_legs`).

The min-plus loops run over the few tens of vertices a place sees (a sparse row), not
over all of them, and keep numpy's tie rule (the first of equal minima, in ascending
vertex order), so the paths are the very ones the dense formulation picks. The kernels
only add, subtract, multiply and compare, so they round as numpy does; lengths and
tracks are left to numpy. :func:`compile_kernels` loads them (numba's on-disk cache)
ahead of any plan (``routing.kernels``).
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def clear_kernel(a, ia, a_in, b, ib, b_in, circles, starts, edges, out) -> None:
    """``out[k]``: whether segment ``a[ia[k]] -> b[ib[k]]`` misses every polygon.

    A segment meets a closed polygon when an endpoint lies in it (``a_in``, ``b_in``) or it
    meets one of its edges (closed segments, orientation signs). Per polygon first the
    circle rules of ``routing.model.airspace._Blocker`` (row ``p`` of ``circles``: centre,
    inner and outer radius squared, outer radius), then its edges ``edges[starts[p]:starts[p + 1]]``
    (x0, y0, x1, y1), each behind a bounding-box test. Coordinates are relative to one
    reference point, so a shared vertex stays bit-identical and a touch there tests as an
    exact zero.
    """
    for k in range(len(ia)):
        if a_in[ia[k]] or b_in[ib[k]]:
            out[k] = False
            continue
        px, py, qx, qy = a[ia[k], 0], a[ia[k], 1], b[ib[k], 0], b[ib[k], 1]
        sx, sy = qx - px, qy - py
        ss = sx * sx + sy * sy
        lox, hix, loy, hiy = min(px, qx), max(px, qx), min(py, qy), max(py, qy)
        hit = False
        for p in range(circles.shape[0]):
            cx, cy, r = circles[p, 0], circles[p, 1], circles[p, 4]
            if cx + r < lox or cx - r > hix or cy + r < loy or cy - r > hiy:
                continue  # the outer rule's circle, by its box: cheaper, and never wrong
            dx, dy = cx - px, cy - py
            t = (dx * sx + dy * sy) / ss if ss > 0.0 else 0.0
            t = min(1.0, max(0.0, t))
            dx -= t * sx
            dy -= t * sy
            d2 = dx * dx + dy * dy
            if d2 < circles[p, 2]:
                hit = True
                break
            if d2 > circles[p, 3]:
                continue
            for e in range(starts[p], starts[p + 1]):
                ux, uy, wx, wy = edges[e, 0], edges[e, 1], edges[e, 2], edges[e, 3]
                if (max(ux, wx) < lox or min(ux, wx) > hix or max(uy, wy) < loy
                        or min(uy, wy) > hiy):  # fmt: skip
                    continue
                d1 = sx * (uy - py) - sy * (ux - px)
                d2 = sx * (wy - py) - sy * (wx - px)
                if d1 * d2 > 0.0:
                    continue
                ex, ey = wx - ux, wy - uy
                d3 = ex * (py - uy) - ey * (px - ux)
                d4 = ex * (qy - uy) - ey * (qx - ux)
                if d3 * d4 > 0.0:
                    continue
                hit = True
                break
            if hit:
                break
        out[k] = not hit


@njit(cache=True)
def reach_through(ptr, idx, val, node_d, skip, via, reach) -> None:
    """``reach[i, v]``: the shortest route from place ``i`` to vertex ``v`` through the graph,
    ``via[i, v]`` the first vertex it goes to.

    Place ``i`` sees vertices ``idx[ptr[i]:ptr[i + 1]]`` (ascending) at lengths ``val``;
    ``node_d`` holds the vertices' all-pairs lengths. A place with ``skip[i]`` or that sees
    nothing keeps ``via`` 0 and ``reach`` inf. With no route, ``via`` is the first seen.
    """
    nv = node_d.shape[0]
    for i in range(len(ptr) - 1):
        lo, hi = ptr[i], ptr[i + 1]
        if skip[i] or lo == hi:
            continue
        for v in range(nv):
            via[i, v] = idx[lo]
        for t in range(lo, hi):
            u, d = idx[t], val[t]
            for v in range(nv):
                c = d + node_d[u, v]
                if c < reach[i, v]:  # strict: the first of equal minima, as argmin
                    reach[i, v] = c
                    via[i, v] = u


@njit(cache=True)
def bent_lengths(straight, reach, ptr, idx, val, out, last) -> None:
    """Each leg ``i -> j`` (``i < j``) whose straight segment is blocked: ``out[i, j]`` (and
    ``out[j, i]``) the shortest length, the minimum over the vertices ``v`` that ``j`` sees of
    ``reach[i, v]`` plus ``j``'s length to ``v``; ``last[i, j]`` that ``v`` (0 if none).
    """
    n = straight.shape[0]
    for i in range(n):
        for j in range(i + 1, n):
            if straight[i, j]:
                continue
            best, arg = np.inf, 0
            for t in range(ptr[j], ptr[j + 1]):
                c = reach[i, idx[t]] + val[t]
                if c < best:
                    best, arg = c, idx[t]
            last[i, j] = arg
            out[i, j] = best
            out[j, i] = best


@njit(cache=True)
def leg_chains(i, j, last, via, pred, count):
    """The zone vertices each bent leg ``i[k] -> j[k]`` bends at, in flying order, one leg
    after the other; ``count[k]`` how many leg ``k`` has.

    From the leg's last vertex ``v = last[i, j]`` back along the predecessors (the
    shortest paths from ``u = via[i, v]``, the first) to ``u``, then reversed.
    """
    total = 0
    for k in range(len(i)):
        v = last[i[k], j[k]]
        u = via[i[k], v]
        c = 1
        while v != u and v >= 0:
            v = pred[u, v]
            c += 1
        count[k] = c
        total += c
    out = np.empty(total, dtype=np.int64)
    pos = 0
    for k in range(len(i)):
        v = last[i[k], j[k]]
        u = via[i[k], v]
        c = count[k]
        for r in range(c - 1, -1, -1):  # the last vertex first, written from the back
            out[pos + r] = v
            if v != u:
                v = pred[u, v]
        pos += c
    return out


@njit(cache=True)
def leg_steps(i, j, count, chain, points, nodes):
    """Every straight segment of the bent legs ``i[k] -> j[k]`` as its step (dx, dy): from
    place ``i[k]`` through its ``count[k]`` chain vertices (:func:`leg_chains`) to ``j[k]``,
    one leg after the other; and ``back``, each segment's index in the legs flown the other
    way (the same segments, in reverse order within each leg).
    """
    total = 0
    for k in range(len(i)):
        total += count[k] + 1
    step = np.empty((total, 2))
    back = np.empty(total, dtype=np.int64)
    pos, c0 = 0, 0
    for k in range(len(i)):
        c = count[k]
        ax, ay = points[i[k], 0], points[i[k], 1]
        for r in range(c + 1):
            if r < c:
                bx, by = nodes[chain[c0 + r], 0], nodes[chain[c0 + r], 1]
            else:
                bx, by = points[j[k], 0], points[j[k], 1]
            step[pos + r, 0] = bx - ax
            step[pos + r, 1] = by - ay
            back[pos + r] = pos + c - r
            ax, ay = bx, by
        pos += c + 1
        c0 += c
    return step, back


@njit(cache=True)
def expand_legs(index, offsets, a, b):
    """Every segment of legs ``a[k] -> b[k]``: its leg ``owner`` (non-decreasing) and its
    row ``seg`` in the bent legs' segments, or -1 for a straight leg (its one segment).

    ``index`` and ``offsets`` are :class:`routing.model.segments.LegSegments`'s.
    """
    total = 0
    for k in range(len(a)):
        t = index[a[k], b[k]]
        total += offsets[t + 1] - offsets[t] if t >= 0 else 1
    owner = np.empty(total, dtype=np.int64)
    seg = np.empty(total, dtype=np.int64)
    pos = 0
    for k in range(len(a)):
        t = index[a[k], b[k]]
        if t < 0:
            owner[pos] = k
            seg[pos] = -1
            pos += 1
            continue
        for r in range(offsets[t], offsets[t + 1]):
            owner[pos] = k
            seg[pos] = r
            pos += 1
    return owner, seg


def compile_kernels() -> None:
    """Compile (or load from numba's on-disk cache) the kernels, on the dtypes the
    leg table passes, so that no plan pays for it."""
    zero = np.zeros(1, dtype=np.int64)
    pts, flag = np.zeros((1, 2)), np.zeros(1, dtype=np.bool_)
    clear_kernel(pts, zero, flag, pts, zero, flag, np.zeros((1, 5)), np.zeros(2, dtype=np.int64),
                 np.zeros((0, 4)), np.empty(1, dtype=np.bool_))  # fmt: skip
    ptr, d = np.array([0, 1], dtype=np.int64), np.zeros((1, 1))
    reach_through(ptr, zero, np.zeros(1), d, flag, np.zeros((1, 1), dtype=np.int64),
                  np.full((1, 1), np.inf))  # fmt: skip
    last = np.zeros((1, 1), dtype=np.int32)
    bent_lengths(np.ones((1, 1), dtype=np.bool_), d, ptr, zero, np.zeros(1), d.copy(), last)
    leg_chains(zero, zero, last, np.zeros((1, 1), dtype=np.int64),
               np.zeros((1, 1), dtype=np.int32), np.zeros(1, dtype=np.int64))  # fmt: skip
    leg_steps(zero, zero, zero, zero, pts, pts)
    frozen_index, frozen_offsets = np.full((1, 1), -1, dtype=np.int64), np.zeros(1, dtype=np.int64)
    frozen_index.setflags(write=False)
    frozen_offsets.setflags(write=False)  # as LegSegments holds them
    expand_legs(frozen_index, frozen_offsets, zero.copy(), zero.copy())

"""Compiled kernels of the leg table around no-fly zones (routing.model.airspace).

Three loops that numpy can only run by materialising every (segment, edge) or (leg,
vertex) pair: whether segments miss the blocking polygons, the shortest route from each
place to each zone vertex, and each bent leg's length. Each runs over the few vertices a
place sees (a sparse row), not over all of them, and keeps numpy's tie rule (the first of
equal minima, in ascending vertex order), so the paths are the very ones the dense
formulation picks. :func:`compile_kernels` loads them (numba's on-disk cache) ahead of
any plan (``routing.kernels``).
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
    inner and outer radius squared), then its edges ``edges[starts[p]:starts[p + 1]]``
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
            dx, dy = circles[p, 0] - px, circles[p, 1] - py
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


def compile_kernels() -> None:
    """Compile (or load from numba's on-disk cache) the three kernels, on the dtypes the
    leg table passes, so that no plan pays for it."""
    zero = np.zeros(1, dtype=np.int64)
    pts, flag = np.zeros((1, 2)), np.zeros(1, dtype=np.bool_)
    clear_kernel(pts, zero, flag, pts, zero, flag, np.zeros((1, 4)), np.zeros(2, dtype=np.int64),
                 np.zeros((0, 4)), np.empty(1, dtype=np.bool_))  # fmt: skip
    ptr, d = np.array([0, 1], dtype=np.int64), np.zeros((1, 1))
    reach_through(ptr, zero, np.zeros(1), d, flag, np.zeros((1, 1), dtype=np.int64),
                  np.full((1, 1), np.inf))  # fmt: skip
    bent_lengths(np.ones((1, 1), dtype=np.bool_), d, ptr, zero, np.zeros(1), d.copy(),
                 np.zeros((1, 1), dtype=np.int32))  # fmt: skip

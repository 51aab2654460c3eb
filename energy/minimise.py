"""A vectorised, bracketed minimiser over pitch for many independent problems at once.

The energy core minimises a smooth objective of pitch (energy per metre of air or of ground)
for many masses and wind directions together. A coarse scan brackets each minimum; the root
of the complex-step derivative then fixes it to rounding (function values alone cannot place
a smooth minimum closer than ~√ε relative). Where the minimum lies on the edge of the
feasible set (pitch or rotor-speed limit), the edge is found by bisection on feasibility.
"""

from __future__ import annotations

from collections.abc import Callable
from enum import IntEnum

import numpy as np

COMPLEX_STEP = 1e-30
_BISECTIONS = 52  # halves a bracket of < 1.6 rad to below 1e-15 rad

Objective = Callable[..., tuple[np.ndarray, np.ndarray]]
"""``objective(theta, *args) -> (value, ok)``: elementwise, complex ``theta`` allowed (its
imaginary part then carries the derivative); ``ok`` marks feasible points (real part)."""


class Where(IntEnum):
    """Where each problem's minimum was found."""

    INTERIOR = 0  # a root of the derivative strictly inside the feasible set
    UPPER = 1  # on the upper edge of the feasible set (pitch or rotor-speed limit)
    LOWER = 2  # on the lower edge of the feasible set
    NONE = 3  # no feasible point at all


def _slope(objective: Objective, theta: np.ndarray, *args: np.ndarray) -> np.ndarray:
    value, _ = objective(theta + 1j * COMPLEX_STEP, *args)
    return np.imag(value) / COMPLEX_STEP


def _feasible(objective: Objective, theta: np.ndarray, *args: np.ndarray) -> np.ndarray:
    value, ok = objective(theta, *args)
    return ok & np.isfinite(np.real(value))


def _edge(
    objective: Objective, good: np.ndarray, bad: np.ndarray, args: tuple[np.ndarray, ...]
) -> np.ndarray:
    """Bisect between a feasible ``good`` and an infeasible ``bad`` pitch; return the
    feasible end (within ~1e-15 rad of the edge)."""
    good, bad = good.copy(), bad.copy()
    for _ in range(_BISECTIONS):
        mid = 0.5 * (good + bad)
        ok = _feasible(objective, mid, *args)
        good = np.where(ok, mid, good)
        bad = np.where(ok, bad, mid)
    return good


def minimise(
    objective: Objective,
    lower_rad: np.ndarray,
    upper_rad: np.ndarray,
    args: tuple[np.ndarray, ...] = (),
    scan_points: int = 48,
) -> tuple[np.ndarray, np.ndarray]:
    """Minimise ``objective`` over pitch in (``lower_rad``, ``upper_rad``], elementwise.

    Parameters
    ----------
    objective
        ``objective(theta, *args) -> (value, ok)``, see :data:`Objective`.
    lower_rad, upper_rad
        The search interval of each problem (broadcast with ``args``); the lower end itself
        is never evaluated (the objective may be singular there).
    args
        Per-problem arrays passed to ``objective``.
    scan_points
        Points of the bracketing scan; the minimum must be the only one on the scan's
        resolution (the objectives here are unimodal in pitch).

    Returns
    -------
    theta_rad, where
        The minimising pitch and a :class:`Where` code per problem, both of the broadcast
        shape; ``theta_rad`` is NaN where ``where == Where.NONE`` (callers raise).
    """
    lo, hi, *rest = np.broadcast_arrays(
        np.asarray(lower_rad, float), np.asarray(upper_rad, float), *args
    )
    shape = lo.shape
    lo, hi = lo.ravel(), hi.ravel()
    rest = [np.ravel(a) for a in rest]
    n = lo.size
    theta = np.full(n, np.nan)
    where = np.full(n, Where.NONE, dtype=np.int8)

    u = np.arange(1, scan_points + 1) / scan_points
    grid = lo[:, None] + (hi - lo)[:, None] * u[None, :]
    value, ok = objective(grid, *(a[:, None] for a in rest))
    value = np.real(value)
    ok = ok & np.isfinite(value)
    has = ok.any(axis=1)
    rows = np.flatnonzero(has)
    if rows.size == 0:
        return theta.reshape(shape), where.reshape(shape)

    j = np.argmin(np.where(ok[rows], value[rows], np.inf), axis=1)
    gj = grid[rows, j]
    sub = [a[rows] for a in rest]
    d = _slope(objective, gj, *sub)
    left = np.where(j > 0, grid[rows, np.maximum(j - 1, 0)], lo[rows])
    right = np.where(j < scan_points - 1, grid[rows, np.minimum(j + 1, scan_points - 1)], hi[rows])
    left_ok = np.where(j > 0, ok[rows, np.maximum(j - 1, 0)], False)
    right_ok = np.where(j < scan_points - 1, ok[rows, np.minimum(j + 1, scan_points - 1)], False)

    # Bracket [a, b] for the derivative's root, or an edge solution.
    a, b = gj.copy(), gj.copy()
    solved = d == 0
    edge_where = np.full(rows.size, Where.INTERIOR, dtype=np.int8)

    rising = d > 0  # minimum to the left of g_j
    a = np.where(rising & left_ok, left, a)
    # Left of g_j is infeasible (or the interval's open lower end): find the edge.
    need = rising & ~left_ok
    if need.any():
        idx = np.flatnonzero(need)
        at_lo = j[idx] == 0
        bad = np.where(at_lo, lo[rows[idx]], left[idx])
        args_i = [s[idx] for s in sub]
        edge = _edge(objective, gj[idx], bad, tuple(args_i))
        # An interval's open lower end (j = 0) is only approached: the edge is its limit.
        s_edge = _slope(objective, edge, *args_i)
        inside = s_edge < 0
        a[idx] = np.where(inside, edge, a[idx])
        fix = idx[~inside]
        theta_fix = edge[~inside]
        solved[fix] = True
        b[fix] = theta_fix
        a[fix] = theta_fix
        edge_where[fix] = Where.LOWER

    falling = d < 0  # minimum to the right of g_j
    b = np.where(falling & right_ok, right, b)
    need = falling & ~right_ok
    if need.any():
        idx = np.flatnonzero(need)
        at_hi = j[idx] == scan_points - 1
        args_i = [s[idx] for s in sub]
        edge = np.where(at_hi, gj[idx], 0.0)
        interior = ~at_hi
        if interior.any():
            edge[interior] = _edge(
                objective,
                gj[idx][interior],
                right[idx][interior],
                tuple(s[interior] for s in args_i),
            )
        s_edge = _slope(objective, edge, *args_i)
        inside = (s_edge > 0) & (edge > gj[idx])
        b[idx] = np.where(inside, edge, b[idx])
        fix = idx[~inside]
        solved[fix] = True
        a[fix] = edge[~inside]
        b[fix] = edge[~inside]
        edge_where[fix] = Where.UPPER

    out = np.where(solved, a, np.nan)
    todo = np.flatnonzero(~solved)
    if todo.size:
        # Imported here, where it solves: scipy.optimize costs seconds of imports that
        # the command line's light commands must not pay.
        from scipy.optimize import elementwise

        args_todo = tuple(s[todo] for s in sub)
        res = elementwise.find_root(
            lambda t, *ar: _slope(objective, t, *ar),
            (a[todo], b[todo]),
            args=args_todo,
            tolerances={"xatol": 1e-15, "xrtol": 1e-14},
        )
        out[todo] = np.where(res.success, res.x, np.nan)
        failed = ~res.success
        if failed.any():
            # The scan's neighbours did not bracket a sign change of the derivative (an
            # objective that is not unimodal at the scan's resolution): minimise the values
            # over the bracketing triple instead, to ~√ε.
            k = todo[failed]
            mid = gj[k]
            lo3 = np.where(left_ok[k], left[k], np.minimum(a[k], mid))
            hi3 = np.where(right_ok[k], right[k], np.maximum(b[k], mid))
            fin = elementwise.find_minimum(
                lambda t, *ar: np.real(objective(t, *ar)[0]),
                (lo3, mid, hi3),
                args=tuple(s[failed] for s in args_todo),
            )
            out[k] = np.where(fin.success, fin.x, np.nan)
            edge_where[k[~fin.success]] = Where.NONE
    theta[rows] = out
    where[rows] = edge_where
    return theta.reshape(shape), where.reshape(shape)

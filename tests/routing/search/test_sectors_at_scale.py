"""Sectors around the depot, the executor hook, and more time never giving a worse plan."""

from __future__ import annotations

import numpy as np
import pytest

from routing import ProblemData, VehicleType, evaluate, solve
from routing.search import decompose
from routing.search.decompose import bearings_deg, sectors, solve_by_sectors


def planar(n: int, seed: int, tracks: bool = False) -> tuple[ProblemData, np.ndarray]:
    rng = np.random.default_rng(seed)
    pts = rng.uniform(-3000, 3000, size=(n + 1, 2))
    pts[0] = 0.0
    d = np.sqrt(((pts[:, None] - pts[None]) ** 2).sum(axis=2))
    q = np.concatenate([[0.0], rng.uniform(0.3, 2.5, n)])
    track = None
    if tracks:
        dx = pts[None, :, 0] - pts[:, None, 0]
        dy = pts[None, :, 1] - pts[:, None, 1]
        track = np.degrees(np.arctan2(dx, dy)) % 360.0
    vt = VehicleType("t", 7.0, 10.0, 5.0, 1.5e6)
    return ProblemData(d, q, (vt,), track_deg=track), pts


def test_sectors_partition_the_deliveries_into_balanced_wedges():
    data, _ = planar(90, seed=1)
    parts = sectors(data, size=30)
    flat = sorted(i for p in parts for i in p)
    assert flat == list(range(1, 91))
    assert len(parts) == 3 and all(abs(len(p) - 30) <= 1 for p in parts)


def test_scaled_bearings_follow_the_true_bearings():
    data, pts = planar(60, seed=2)
    with_tracks, _ = planar(60, seed=2, tracks=True)
    true = bearings_deg(with_tracks)
    want = np.degrees(np.arctan2(pts[1:, 0], pts[1:, 1])) % 360.0
    np.testing.assert_allclose(true, want, atol=1e-9)
    # Classical scaling recovers the plane up to rotation and reflection: the cyclic order
    # of the deliveries around the depot is the same, read one way or the other.
    est = bearings_deg(data)
    a = np.argsort(want, kind="stable")
    b = list(np.argsort(est, kind="stable"))
    k = b.index(a[0])
    fwd = b[k:] + b[:k]
    rev = [b[k], *reversed(b[k + 1 :] + b[:k])]
    assert list(a) in (fwd, rev)


@pytest.mark.slow
def test_sectors_run_through_the_given_map_and_stitch_a_feasible_plan(monkeypatch):
    import time

    monkeypatch.setattr(decompose, "SECTOR_SIZE", 20)
    data, _ = planar(60, seed=3)
    calls = []

    def recording_map(fn, tasks):
        tasks = list(tasks)
        calls.append(len(tasks))
        return [fn(t) for t in tasks]

    t0 = time.perf_counter()
    out = solve_by_sectors(data, t0 + 6.0, 6.0, map_fn=recording_map)
    assert calls == [3]
    ev = evaluate(data, out.sorties)
    assert ev.feasible, ev.violations
    assert not out.unserved


@pytest.mark.slow
def test_more_time_never_gives_a_worse_plan(monkeypatch):
    # A fifth of the usual work per second of budget: the work limit ends both searches with
    # a factor of about 4 in hand against the wall clock, also on a loaded machine.
    from routing.model.budget import SHARES
    from routing.search import pool_search
    monkeypatch.setitem(SHARES, "search_rounds", 0.2)
    data, _ = planar(45, seed=4)
    short = solve(data, "heuristic", 10.0, seed=1)
    long = solve(data, "heuristic", 40.0, seed=1)
    assert pool_search.work_rounds(45, 40.0) > pool_search.work_rounds(45, 10.0)
    if "time limit" in (short.stop_reason, long.stop_reason):
        pytest.skip("the wall clock, not the work limit, ended a run (loaded machine)")
    assert long.objective <= short.objective * (1 + 1e-9)

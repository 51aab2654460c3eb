"""No collapse at scale: windowed plans keep multi-stop sorties (issue 21).

City-style cases in the manner of ``bench/timed_families.py``'s ``city_family``: deliveries in
a 10 km square, windows of 30-90 min within 3 h on half of them, a fleet of paper-mode
octo-16 with battery swaps. The window-aware construction (``routing.search.
construct_timed``) is checked on its own (deterministic: no clock in what it returns when
its deadline is far), then the whole timed heuristic on a small budget.
"""

from __future__ import annotations

import numpy as np
import pytest

from routing import ProblemData, solve
from routing.check.evaluate import evaluate
from routing.check.schedule import evaluate_schedule
from routing.search.construct import greedy_sorties
from routing.search.construct_timed import window_aware_sorties
from routing.time.bound import untimed
from routing.time.schedule import build_schedule, profile_fits, sortie_profile
from routing.time.timed import split_waits
from tests.routing.time.test_timed_exact import vehicle


def city(n: int, seed: int) -> ProblemData:
    """``n`` deliveries in a 10 km square, windows (30-90 min within 3 h) on half."""
    rng = np.random.default_rng(21_500 + seed)
    pts = rng.uniform(-5000.0, 5000.0, size=(n + 1, 2))
    pts[0] = 0.0
    d = np.sqrt(((pts[:, None] - pts[None]) ** 2).sum(axis=2))
    q = np.concatenate([[0.0], rng.uniform(0.2, 2.5, n)])
    e = np.zeros(n + 1)
    lat = np.full(n + 1, 1e9)
    picked = rng.choice(np.arange(1, n + 1), size=n // 2, replace=False)
    e[picked] = rng.uniform(0.0, 3 * 3600.0, picked.size)
    lat[picked] = e[picked] + rng.uniform(1800.0, 5400.0, picked.size)
    vt = vehicle("octo-16", 8.0, max(2, n // 10), swap_s=180.0)
    return ProblemData(d, q, (vt,), earliest_s=e, latest_s=lat)


def assert_checked(data: ProblemData, schedule) -> None:
    """Both independent checks pass with no violation."""
    flown = {i for ts in schedule.sorties for i in ts.sortie.stops}
    sorties = [ts.sortie for ts in schedule.sorties]
    assert evaluate(data, sorties, served=flown).violations == ()
    assert evaluate_schedule(data, schedule).violations == ()


@pytest.mark.parametrize("seed", range(2))
def test_window_aware_construction_keeps_multi_stop_sorties(seed):
    data = city(120, seed)
    start = greedy_sorties(untimed(data))
    shaped, build = window_aware_sorties(data, start, deadline=float("inf"))
    # Every delivery exactly once; every sortie flyable on its own without hovering.
    flat = sorted(i for s in shaped for i in s.stops)
    assert flat == list(range(1, data.num_deliveries + 1))
    for s in shaped:
        p = sortie_profile(data, s.vehicle_type, s.stops)
        assert profile_fits(data, p) and p.wait_energy_j == 0.0
    assert not build.stopped
    assert len(shaped) <= 1.3 * len(start)
    # Fewer sorties than the repair that splits the untimed sorties where they miss a window.
    split = build_schedule(data, split_waits(data, start)[0])
    aware = build_schedule(data, shaped)
    assert not aware.unserved
    assert len(aware.sorties) < len(split.sorties)
    assert_checked(data, aware)


def test_windowed_200_sorties_near_the_untimed_plan():
    data = city(200, 0)
    res = solve(data, "heuristic", 3.0)
    plain = solve(untimed(data), "heuristic", 3.0)
    assert not res.unserved
    assert len(res.sorties) <= 1.3 * len(plain.sorties)
    assert res.lower_bound is not None and res.bound_kind
    assert res.lower_bound <= res.objective * (1 + 1e-9)
    assert_checked(data, res.schedule)

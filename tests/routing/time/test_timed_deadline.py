"""The timed planner's deadline discipline (issue 17): every phase checks the one absolute
deadline and a plan still comes back feasible; a deterministic timed run is bounded by
work, so the same request gives the same sorties whatever the clock does.

No timing assertions: the clock is injected (a clock that jumps past the deadline when a
chosen phase starts, or one that runs faster than the work), and what is asserted is what
the phases did, not how long they took.
"""

from __future__ import annotations

import time

import pytest

import routing.time.timed as timed
from routing import solve
from routing.bounds.capacity import CAPACITY
from routing.search import construct_timed, pool_search
from routing.time.bound import timed_bound
from routing.time.limits import ruin_rounds
from routing.time.schedule import build_schedule
from routing.time.timed import exact_timed
from tests.routing.factories import SlowClock
from tests.routing.time.test_timed_scale import assert_checked, city


@pytest.fixture(autouse=True)
def _small_work(monkeypatch):
    # PyVRP segments of the 200-iteration minimum: one round is a fraction of a second.
    monkeypatch.setattr(pool_search, "_SEGMENT_S", 0.01)


class _JumpingClock:
    """``time.perf_counter`` that jumps an hour ahead once :meth:`jump` is called: to the
    solver, the deadline passed while the phase that called it ran."""

    def __init__(self) -> None:
        self.real = time.perf_counter
        self.offset = 0.0

    def __call__(self) -> float:
        return self.real() + self.offset

    def jump(self) -> None:
        self.offset += 3600.0


def _jump_when(monkeypatch, module, name: str, clock: _JumpingClock) -> dict:
    """Wrap ``module.name`` so the clock jumps as it starts; returns what it was given."""
    original = getattr(module, name)
    seen: dict = {}

    def wrapped(*args, **kwargs):
        clock.jump()
        seen["called"] = True
        return original(*args, **kwargs)

    monkeypatch.setattr(module, name, wrapped)
    return seen


def _served_all(data, res) -> None:
    assert not res.unserved
    assert sorted(i for s in res.sorties for i in s.stops) == list(
        range(1, data.num_deliveries + 1))
    assert_checked(data, res.schedule)


@pytest.mark.parametrize("phase", ["_repair", "_reserve", "_relocate", "_ruin_recreate"])
def test_each_timed_phase_stops_at_the_deadline_and_the_plan_is_feasible(monkeypatch, phase):
    data = city(60, 1)
    clock = _JumpingClock()
    monkeypatch.setattr(time, "perf_counter", clock)
    seen = _jump_when(monkeypatch, timed, phase, clock)
    res = solve(data, "heuristic", 5.0, seed=1)
    assert seen["called"]
    _served_all(data, res)
    assert res.stop_reason == "time limit"
    # Nothing after the jump did work: no relocation moves (unless they came before it),
    # no ruin-and-recreate rounds.
    assert "ruin-and-recreate rounds" not in res.method_reason
    if phase != "_ruin_recreate":
        assert "local-search moves" not in res.method_reason


def test_the_window_aware_construction_stops_at_its_deadline(monkeypatch):
    data = city(60, 2)
    start = [s for s in solve(data, "heuristic", 1.0, seed=0).sorties]
    shaped, build = construct_timed.window_aware_sorties(data, start, deadline=0.0)
    assert build.stopped and build.merged == 0
    assert sorted(i for s in shaped for i in s.stops) == list(range(1, 61))
    assert not build_schedule(data, shaped).unserved


def test_the_untimed_search_inside_the_timed_plan_ends_by_the_deadline(monkeypatch):
    # The clock jumps as the untimed search starts: it returns what it has, the timed
    # phases that follow stop at once, and every delivery is still flown.
    data = city(60, 3)
    clock = _JumpingClock()
    monkeypatch.setattr(time, "perf_counter", clock)
    _jump_when(monkeypatch, timed, "solve_untimed", clock)
    res = solve(data, "heuristic", 5.0, seed=0)
    _served_all(data, res)
    assert res.stop_reason == "time limit"


def test_a_past_deadline_leaves_the_capacity_bound_only():
    data = city(30, 0)
    bound, kind = timed_bound(data, range(1, 31), deadline=0.0)
    assert kind.endswith(CAPACITY) and bound > 0.0


def test_the_exact_labelling_and_cpsat_stop_at_a_past_deadline():
    from routing.time.cpsat import cp_schedule

    data = city(6, 0)
    keep = list(range(1, 7))
    with pytest.raises(TimeoutError):
        exact_timed(data, keep, deadline=0.0)
    options = {0: timed.sortie_options(data, 0, keep)}
    assert cp_schedule(data, keep, options, deadline=0.0) is None


def test_ruin_and_recreate_stops_at_its_round_limit():
    data = city(40, 0)
    schedule = build_schedule(data, [timed.Sortie(0, (i,)) for i in range(1, 41)])
    _, rounds, _ = timed._ruin_recreate(data, schedule, float("inf"), {}, 0, max_rounds=3)
    assert rounds == 3
    _, rounds, _ = timed._ruin_recreate(data, schedule, 0.0, {}, 0)
    assert rounds == 0


def test_only_a_deterministic_budget_limits_the_rounds():
    from routing.model.budget import Budget

    assert ruin_rounds(Budget(10.0, 0.0), 100) is None
    assert ruin_rounds(Budget(10.0, 0.0, deterministic=True), 100) >= 1
    # More deliveries, dearer rounds: fewer of them.
    det = Budget(10.0, 0.0, deterministic=True)
    assert ruin_rounds(det, 1000) < ruin_rounds(det, 100)


def _fast_clock(monkeypatch, factor: float) -> None:
    real = time.perf_counter
    t0 = real()
    monkeypatch.setattr(time, "perf_counter", lambda: t0 + factor * (real() - t0))


@pytest.mark.slow  # three 8 s plans, each ended by its work (about 6 s in all, unloaded)
def test_a_deterministic_timed_plan_is_the_same_whatever_the_clock(monkeypatch):
    # The work is sized for a quarter of the limit. The clocks run slower than the wall (a
    # tenth, then half), so that the machine's own load, which the test cannot control, never
    # brings the hard cap into play: only the clock's speed differs between the runs.
    data = city(30, 1)
    clock = SlowClock(0.1)
    monkeypatch.setattr(time, "perf_counter", clock)
    a = solve(data, "heuristic", 8.0, seed=3, deterministic=True)
    b = solve(data, "heuristic", 8.0, seed=3, deterministic=True)
    clock.set_speed(0.5)
    c = solve(data, "heuristic", 8.0, seed=3, deterministic=True)
    assert a.stop_reason == b.stop_reason == c.stop_reason == "work limit"
    stops = [[(s.vehicle_type, s.stops) for s in r.sorties] for r in (a, b, c)]
    assert stops[0] == stops[1] == stops[2]
    assert c.objective == pytest.approx(a.objective, rel=1e-12)
    _served_all(data, a)


def test_a_deterministic_timed_plan_cut_by_its_cap_says_time_limit(monkeypatch):
    data = city(40, 1)
    _fast_clock(monkeypatch, 500.0)
    res = solve(data, "heuristic", 2.0, seed=3, deterministic=True)
    assert res.stop_reason == "time limit"
    _served_all(data, res)

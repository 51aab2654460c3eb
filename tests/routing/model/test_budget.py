"""The one budget object: its deadline, its named shares and the report's reserve."""

from __future__ import annotations

import math

import pytest

from routing.model.budget import SHARES, Budget, kill_after_s


def test_shares_are_fractions_of_one_limit():
    assert all(0 < f < 1 for f in SHARES.values())
    # auto: the proof ends after the enumeration, both before the heuristic's rest.
    assert SHARES["auto_enumerate"] < SHARES["auto_prove"] < 1


def test_until_and_share_count_from_the_start():
    b = Budget(limit_s=20.0, t0=100.0)
    assert b.deadline == 120.0
    assert math.isclose(b.until("auto_prove"), 110.0)
    assert math.isclose(b.share("plan_main"), 15.0)
    short = b.shortened(10.0)
    assert short.t0 == b.t0 and short.deadline == 110.0


def test_a_started_budget_runs_down_and_expires():
    b = Budget.start(1e-9)
    assert b.remaining_s() == 0.0
    assert b.expired()
    assert b.elapsed_s() >= 0.0
    assert not Budget.start(3600.0).expired(margin_s=1.0)


def test_report_reserve_is_capped_by_its_share():
    assert math.isclose(Budget(1.0, 0.0).report_reserve_s(10_000), SHARES["report_max"])
    assert Budget(100.0, 0.0).report_reserve_s(100) == pytest.approx(0.05 + 0.1)


def test_kill_after_adds_grace_and_slack():
    assert kill_after_s(10.0, 2.0) == pytest.approx(13.0)


def _starved(cpu_s: float, wall_s: float, **kw) -> Budget:
    """A budget whose CPU mark was taken ``wall_s`` ago, with ``cpu_s`` of CPU used since
    (a fake CPU reader: no clock is measured)."""
    import time

    from routing.model.budget import CpuMark

    # Scaled up a hundredfold, so the real wall clock that passes while a test runs
    # (under any load) moves the share by far less than the tolerances.
    now = time.perf_counter()
    mark = CpuMark(now - 100.0 * wall_s, 0.0, lambda: 100.0 * cpu_s)
    return Budget(1e4, now - 100.0 * wall_s, cpu_mark=mark, **kw)


def test_the_cpu_share_is_read_from_the_injected_reader():
    assert _starved(2.0, 10.0).cpu_fraction() == pytest.approx(0.2, rel=1e-3)
    assert _starved(30.0, 10.0).cpu_fraction() == 1.0  # several threads: one core at most
    # Not judged: too little observed, or a deterministic budget (never adapts).
    assert _starved(0.0, 0.0001).cpu_fraction() == 1.0
    assert _starved(0.0, 10.0, deterministic=True).cpu_fraction() == 1.0


def test_an_optional_phase_shrinks_with_the_cpu_and_is_skipped_when_starved():
    from routing.model.budget import STARVED_CPU

    full, half = _starved(10.0, 10.0), _starved(5.0, 10.0)
    share = full.share("timed_bound")
    assert full.optional(share) == pytest.approx(share, rel=1e-3)
    assert half.optional(half.share("timed_bound")) == pytest.approx(
        0.5 * half.share("timed_bound"), rel=1e-3)
    assert _starved(10.0 * STARVED_CPU * 0.9, 10.0).optional(1.0) == 0.0


def test_the_essential_phase_gets_more_of_what_is_left_on_a_starved_process():
    full, starved = _starved(10.0, 10.0), _starved(1.0, 10.0)
    f = SHARES["search_before_bound"]
    # Ends as a share of the remaining wall: f of it on a full core, more on a tenth.
    left = full.deadline - full.essential_end("search_before_bound")
    assert left == pytest.approx((1 - f) * full.remaining_s(), rel=1e-3)
    left = starved.deadline - starved.essential_end("search_before_bound")
    assert left == pytest.approx(0.1 * (1 - f) * starved.remaining_s(), rel=1e-3)
    det = _starved(1.0, 10.0, deterministic=True)
    assert det.essential_end("search_before_bound") == det.until("search_before_bound")


def test_a_part_ends_within_its_budget_and_keeps_its_mark():
    b = _starved(2.0, 10.0, deterministic=True)
    p = b.part(1e6)
    assert p.deadline == b.deadline and p.deterministic and p.cpu_mark is b.cpu_mark
    assert p.work_s() == pytest.approx(0.25 * 1e6)  # sized for its limit, capped by b's end
    assert b.part(1.0, end=b.t0).deadline == b.t0
    assert b.shortened(5.0).cpu_mark is b.cpu_mark


def test_the_timed_bound_reserve_follows_the_cpu():
    from routing.time.bound import reserve_s
    from routing.time.limits import bound_reserve_s
    from routing.untimed import capacity_bound_s
    from tests.routing.time.test_timed_scale import city

    data = city(30, 0)
    full, starved = _starved(10.0, 10.0), _starved(1.0, 10.0)
    wants = reserve_s(data, 30, full.limit_s)  # the bound's own rule, on a full core
    assert wants > capacity_bound_s(30)
    assert bound_reserve_s(data, full, 30) == pytest.approx(wants, rel=1e-3)
    # Starved: the bound's share goes to the search; the capacity bound's own time stays.
    assert bound_reserve_s(data, starved, 30) == pytest.approx(capacity_bound_s(30))


def test_finishing_reserves_stretch_with_the_cpu_the_process_gets():
    from routing.model.budget import STARVED_CPU

    full, half, starved = _starved(10.0, 10.0), _starved(5.0, 10.0), _starved(0.5, 10.0)
    assert full.stretched(0.4) == pytest.approx(0.4, rel=1e-3)
    assert half.stretched(0.4) == pytest.approx(0.8, rel=1e-3)
    # Never more than the starved floor's stretch: a reserve stays a reserve.
    assert starved.stretched(0.4) == pytest.approx(0.4 / STARVED_CPU, rel=1e-6)
    assert half.report_reserve_s(1000) == pytest.approx(2 * full.report_reserve_s(1000),
                                                        rel=1e-3)
    # A deterministic budget never adapts: its reserve is the idle core's.
    det = _starved(5.0, 10.0, deterministic=True)
    assert det.report_reserve_s(1000) == pytest.approx(full.report_reserve_s(1000), rel=1e-3)

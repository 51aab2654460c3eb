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

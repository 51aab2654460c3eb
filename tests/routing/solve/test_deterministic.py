"""``deterministic=True``: every search step bounded by work, so the plan does not depend on
how fast the clock runs against the work (the machine's load); ``solver.seed`` and
``solver.deterministic`` on the request."""

from __future__ import annotations

import time

import pytest
from pydantic import ValidationError

from app.schemas.routes import MAX_DELIVERIES, PlanRequest, SolverOptions
from routing import solve
from routing.model.budget import DETERMINISTIC_WORK_SHARE, Budget, kill_after_s
from routing.search import pool_search
from tests.routing.factories import SlowClock, instance, mixed_fleet_instance


@pytest.fixture(autouse=True)
def _small_work(monkeypatch):
    # PyVRP segments of the 200-iteration minimum: one round is a fraction of a second.
    monkeypatch.setattr(pool_search, "_SEGMENT_S", 0.01)


def _stops(res):
    return sorted((s.vehicle_type, s.stops) for s in res.sorties)


def _fast_clock(monkeypatch, factor: float) -> None:
    """Make ``time.perf_counter`` run ``factor`` times faster: to the solver, a machine
    ``factor`` times slower (or as loaded)."""
    real = time.perf_counter
    t0 = real()
    monkeypatch.setattr(time, "perf_counter", lambda: t0 + factor * (real() - t0))


@pytest.mark.parametrize("make", [lambda: instance(24, seed=4),
                                  lambda: mixed_fleet_instance(18, seed=2)])
def test_deterministic_plan_does_not_depend_on_the_clock(monkeypatch, make):
    data = make()
    # A small limit: one round of the pool search; the work limit ends it in every run. The
    # clocks run slower than the wall (a tenth, then half), so no load on the test machine
    # can bring the hard cap into play: only the clock's speed differs between the runs.
    clock = SlowClock(0.1)
    monkeypatch.setattr(time, "perf_counter", clock)
    a = solve(data, "heuristic", 3.0, seed=2, deterministic=True)
    clock.set_speed(0.5)
    b = solve(data, "heuristic", 3.0, seed=2, deterministic=True)
    assert a.stop_reason == b.stop_reason == "work limit"
    assert _stops(a) == _stops(b)
    assert b.objective == pytest.approx(a.objective, rel=1e-12)


def test_seed_is_passed_to_the_search(monkeypatch):
    data = instance(24, seed=4)
    monkeypatch.setattr(time, "perf_counter", SlowClock(0.1))  # the work, not load, ends it
    runs = [solve(data, "heuristic", 3.0, seed=s, deterministic=True) for s in (1, 1)]
    assert _stops(runs[0]) == _stops(runs[1])
    assert all(r.stop_reason == "work limit" for r in runs)


def test_deterministic_budget_caps_at_the_limit_and_sizes_its_work_below_it():
    b = Budget(limit_s=2.0, t0=10.0, deterministic=True)
    assert b.limit_s == 2.0
    # The limit is the hard cap; the work is sized for a share of it.
    assert b.deadline == pytest.approx(12.0)
    assert b.work_s() == pytest.approx(DETERMINISTIC_WORK_SHARE * 2.0)
    assert b.work_s("plan_main") == pytest.approx(DETERMINISTIC_WORK_SHARE * b.share("plan_main"))
    assert 0 < DETERMINISTIC_WORK_SHARE <= 0.25
    assert b.shortened(1.0).deterministic
    assert Budget(2.0, 10.0).deadline == pytest.approx(12.0)
    assert Budget(2.0, 10.0).work_s() == 2.0


def test_request_solver_seed_and_deterministic():
    opts = SolverOptions.model_validate({"seed": 42, "deterministic": True})
    assert (opts.seed, opts.deterministic) == (42, True)
    assert (SolverOptions().seed, SolverOptions().deterministic) == (0, False)
    for bad in ({"seed": -1}, {"seed": 1.5}, {"seed": 2**31}, {"deterministic": "sometimes"}):
        with pytest.raises(ValidationError) as err:
            SolverOptions.model_validate(bad)
        assert err.value.errors()[0]["loc"][0] in bad


def test_schema_takes_a_job_of_ten_thousand_deliveries():
    assert MAX_DELIVERIES == 10_000
    assert PlanRequest.model_fields["deliveries"].metadata[-1].max_length == MAX_DELIVERIES


def test_deterministic_request_same_sorties(monkeypatch):
    from app.services.plan import plan
    from tests.routing.solve.test_plan import planar_request

    body = planar_request(16, seed=3, solver={"method": "heuristic", "time_limit_s": 3.0,
                                              "seed": 5, "deterministic": True})
    # Clocks slower than the wall (a tenth, then half): the machine's own load can then
    # never bring the hard cap into play, and only the clock's speed differs.
    clock = SlowClock(0.1)
    monkeypatch.setattr(time, "perf_counter", clock)
    a = plan(PlanRequest.model_validate(body))
    clock.set_speed(0.5)
    b = plan(PlanRequest.model_validate(body))
    assert a.stop_reason == b.stop_reason == "work limit"
    assert a.deterministic is b.deterministic is True
    assert [(s.drone, s.stops) for s in a.sorties] == [(s.drone, s.stops) for s in b.sorties]


def test_a_deterministic_plan_cut_by_its_cap_says_so(monkeypatch):
    """A clock far faster than the work (a machine 200 times slower than the work's sizing
    assumes): the hard cap at the limit ends the search, and the answer says the run was
    not deterministic after all; a plan is still answered."""
    from app.services.plan import plan
    from tests.routing.solve.test_plan import planar_request

    body = planar_request(16, seed=3, solver={"method": "heuristic", "time_limit_s": 0.5,
                                              "seed": 5, "deterministic": True})
    _fast_clock(monkeypatch, 200.0)
    resp = plan(PlanRequest.model_validate(body))
    assert resp.stop_reason == "time limit"
    assert resp.deterministic is False
    assert resp.sorties and not resp.unserved
    free = plan(PlanRequest.model_validate(
        {**body, "solver": {**body["solver"], "deterministic": False}}))
    assert free.deterministic is None


def test_the_largest_seed_is_accepted():
    data = instance(12, seed=4)
    res = solve(data, "heuristic", 0.5, seed=2**31 - 1, deterministic=True)
    assert res.status == "feasible" and not res.unserved


def test_a_short_budget_starts_from_a_pyvrp_incumbent_not_solo_sorties(monkeypatch):
    # A slowed clock (a tenth): the 0.2 s budget's cap (2 s of real time) never bites before
    # the incumbent, on any load; its work is sized for a quarter of the limit.
    _fast_clock(monkeypatch, 0.1)
    data = instance(40, seed=6)
    events: list[dict] = []
    res = solve(data, "heuristic", 0.2, seed=3, deterministic=True, progress=events.append)
    phases = [e["phase"] for e in events]
    assert "incumbent" in phases
    assert len(res.sorties) < data.num_deliveries / 2
    construction = next(e["best_objective"] for e in events if e["phase"] == "construction")
    incumbent = next(e["best_objective"] for e in events if e["phase"] == "incumbent")
    assert incumbent <= construction


def test_a_deterministic_job_is_killed_by_the_same_rule_as_any_plan():
    from app.jobs.executors import JobLimits, job_deadline

    limits = JobLimits(max_time_limit_s=30.0, energy_time_limit_s=7.0, grace_s=2.0)
    solver = {"time_limit_s": 4.0, "deterministic": True}
    _, deadline = job_deadline({"kind": "plan", "request": {"solver": solver}}, limits)
    # The limit is a deterministic plan's hard cap too: one kill rule for both.
    assert deadline == pytest.approx(4.0 + 2.0 + 0.4) == kill_after_s(4.0, 2.0)
    _, free = job_deadline({"kind": "plan", "request": {"solver": {"time_limit_s": 4.0}}},
                           limits)
    assert free == pytest.approx(deadline)


def test_a_deterministic_auto_enumeration_ends_by_its_set_count(monkeypatch):
    """auto's exact enumeration in a deterministic run: a count of delivery sets, not the
    clock, decides whether it is tried (the same under any load)."""
    from routing import untimed

    data = instance(24, seed=4)
    assert untimed._enumerate(data, float("inf"), max_sets=10) is None
    assert untimed._enumerate(data, float("inf")) is not None
    # So few sets allowed that the enumeration gives up by work: the heuristic plans, the
    # same with a doubled clock, and the run stays deterministic.
    monkeypatch.setattr(untimed, "AUTO_SETS_PER_S", 1)
    clock = SlowClock(0.1)
    monkeypatch.setattr(time, "perf_counter", clock)
    a = solve(data, "auto", 3.0, seed=2, deterministic=True)
    clock.set_speed(0.5)
    b = solve(data, "auto", 3.0, seed=2, deterministic=True)
    assert a.method == b.method == "heuristic"
    assert a.stop_reason == b.stop_reason == "work limit"
    assert _stops(a) == _stops(b)

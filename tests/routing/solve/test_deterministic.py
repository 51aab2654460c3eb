"""``deterministic=True``: every search step bounded by work, so the plan does not depend on
how fast the clock runs against the work (the machine's load); ``solver.seed`` and
``solver.deterministic`` on the request."""

from __future__ import annotations

import time

import pytest
from pydantic import ValidationError

from app.schemas.routes import MAX_DELIVERIES, PlanRequest, SolverOptions
from routing import solve
from routing.model.budget import DETERMINISTIC_SLACK, Budget
from routing.search import pool_search
from tests.routing.factories import instance, mixed_fleet_instance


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
    # A small limit: one round of the pool search; the work limit ends it in every run.
    a = solve(data, "heuristic", 0.5, seed=2, deterministic=True)
    _fast_clock(monkeypatch, 2.0)
    b = solve(data, "heuristic", 0.5, seed=2, deterministic=True)
    assert a.stop_reason == b.stop_reason == "work limit"
    assert _stops(a) == _stops(b)
    assert b.objective == pytest.approx(a.objective, rel=1e-12)


def test_seed_is_passed_to_the_search():
    data = instance(24, seed=4)
    runs = [solve(data, "heuristic", 0.5, seed=s, deterministic=True) for s in (1, 1)]
    assert _stops(runs[0]) == _stops(runs[1])
    assert all(r.stop_reason == "work limit" for r in runs)


def test_deterministic_budget_keeps_the_limit_and_moves_the_deadline():
    b = Budget(limit_s=2.0, t0=10.0, deterministic=True)
    assert b.limit_s == 2.0
    assert b.deadline == pytest.approx(10.0 + DETERMINISTIC_SLACK * 2.0)
    assert b.shortened(1.0).deterministic
    assert Budget(2.0, 10.0).deadline == pytest.approx(12.0)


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

    body = planar_request(16, seed=3, solver={"method": "heuristic", "time_limit_s": 0.5,
                                              "seed": 5, "deterministic": True})
    a = plan(PlanRequest.model_validate(body))
    _fast_clock(monkeypatch, 2.0)
    b = plan(PlanRequest.model_validate(body))
    assert a.stop_reason == b.stop_reason == "work limit"
    assert [(s.drone, s.stops) for s in a.sorties] == [(s.drone, s.stops) for s in b.sorties]


def test_the_largest_seed_is_accepted():
    data = instance(12, seed=4)
    res = solve(data, "heuristic", 0.5, seed=2**31 - 1, deterministic=True)
    assert res.status == "feasible" and not res.unserved


def test_a_short_budget_starts_from_a_pyvrp_incumbent_not_solo_sorties(monkeypatch):
    # A slowed clock (a tenth): the 0.05 s budget's safety net never bites, on any load.
    _fast_clock(monkeypatch, 0.1)
    data = instance(40, seed=6)
    events: list[dict] = []
    res = solve(data, "heuristic", 0.05, seed=3, deterministic=True, progress=events.append)
    phases = [e["phase"] for e in events]
    assert "incumbent" in phases
    assert len(res.sorties) < data.num_deliveries / 2
    construction = next(e["best_objective"] for e in events if e["phase"] == "construction")
    incumbent = next(e["best_objective"] for e in events if e["phase"] == "incumbent")
    assert incumbent <= construction


@pytest.mark.slow
def test_a_deterministic_job_is_not_killed_before_its_safety_net():
    from app.jobs.executors import JobLimits, job_deadline

    limits = JobLimits(max_time_limit_s=30.0, energy_time_limit_s=7.0, grace_s=2.0)
    solver = {"time_limit_s": 10.0, "deterministic": True}
    _, deadline = job_deadline({"kind": "plan", "request": {"solver": solver}}, limits)
    assert deadline == pytest.approx(DETERMINISTIC_SLACK * 10.0 + 2.0 + 1.0)
    _, free = job_deadline({"kind": "plan", "request": {"solver": {"time_limit_s": 10.0}}},
                           limits)
    assert free == pytest.approx(10.0 + 2.0 + 1.0)

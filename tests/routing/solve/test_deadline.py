"""The deadline of the whole request: a tiny or already spent budget still answers with a
feasible plan (the construction's at worst); progress reports best, bound and time."""

from __future__ import annotations

import io
import time

import pytest

from app.cli.plan import StderrProgress, process_start
from app.schemas.routes import EvaluateRequest, PlanRequest
from app.services.evaluate import evaluate
from app.services.plan import plan
from routing import solve
from tests.routing.factories import instance
from tests.routing.solve.test_plan import planar_request


def _check_feasible(body: dict, resp) -> None:
    assert resp.status in ("feasible", "optimal")
    served = sorted(s for so in resp.sorties for s in so.stops)
    assert served == sorted(d["id"] for d in body["deliveries"])
    given = [{"drone": s.drone, "stops": s.stops} for s in resp.sorties]
    ev = evaluate(EvaluateRequest.model_validate({**body, "sorties": given}))
    assert ev.status == "feasible", ev.violations
    assert ev.total_energy_j == pytest.approx(resp.total_energy_j, rel=1e-9)


@pytest.mark.parametrize("method", ["auto", "heuristic", "exact"])
def test_a_synchronous_plan_with_a_tiny_limit_is_feasible(method):
    body = planar_request(50, seed=1, solver={"method": method, "time_limit_s": 0.05})
    _check_feasible(body, plan(PlanRequest.model_validate(body)))


def test_a_budget_spent_before_the_solve_still_gives_a_plan():
    # The caller's start-up took longer than the whole limit (a slow CLI start).
    body = planar_request(30, seed=2, solver={"method": "auto", "time_limit_s": 0.05})
    resp = plan(PlanRequest.model_validate(body), started_at=time.perf_counter() - 1.0)
    _check_feasible(body, resp)
    assert resp.stop_reason == "time limit"
    assert resp.runtime_s >= 1.0  # counted from the caller's start


def test_progress_reports_the_bound():
    events: list[dict] = []
    res = solve(instance(20, seed=5), "heuristic", 1.0, progress=events.append)
    assert events and events[-1]["phase"] == "done"
    assert events[-1]["best_objective"] == pytest.approx(res.objective, rel=1e-12)
    if res.lower_bound is not None:
        assert events[-1]["lower_bound"] == pytest.approx(res.lower_bound, rel=1e-12)
    assert all(e["lower_bound"] <= e["best_objective"] for e in events if "lower_bound" in e)


def test_stderr_progress_line():
    out = io.StringIO()
    p = StderrProgress("energy", 10.0, out)
    p({"best_objective": 12.5e6, "elapsed_s": 3.21, "phase": "pool search"})
    p({"best_objective": 12.0e6, "lower_bound": 11.0e6, "elapsed_s": 4.0, "phase": "bound"})
    p.close()
    text = out.getvalue()
    assert text.startswith("\r") and text.endswith("\n")
    last = text.strip().split("\r")[-1]
    assert "best 12.0000 MJ" in last and "bound 11.0000 MJ" in last and "4.0 s of 10 s" in last
    assert "bound -" in text.split("\r")[1]


def test_process_start_is_in_the_past():
    assert process_start() <= time.perf_counter()


def test_a_sector_sized_plan_with_a_tiny_limit_serves_everyone():
    # Above DECOMPOSE_MIN: the O(n²) capacity bound is left out when it does not fit the
    # limit's share, and every wedge still gets the construction's plan.
    from routing import evaluate
    from routing.search.decompose import DECOMPOSE_MIN

    data = instance(DECOMPOSE_MIN + 50, seed=1, side_m=20000.0, battery_j=3e6)
    res = solve(data, "auto", 0.2)
    assert res.status == "feasible" and not res.unserved
    assert evaluate(data, res.sorties).feasible
    assert res.stop_reason == "time limit"

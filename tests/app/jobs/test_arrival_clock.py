"""Issue 17: a synchronous call's budget counts from the request's arrival at the edge, not
from its hand-over to the worker; an evaluate that cannot finish by its deadline answers a
504 itself, at the deadline.

The delay before the hand-over is arranged by an arrival time in the past (what a slow body,
its parse and the queue would leave), never by waiting for it.
"""

from __future__ import annotations

import time

import pytest

from app.jobs.parsed import ParsedJob
from app.jobs.runner import run_job
from app.problems import DeadlineExceeded
from app.schemas.routes import EvaluateRequest, PlanRequest
from app.services.evaluate import evaluate
from routing.model.budget import perf_start
from tests.app.factories import plan_body


def test_perf_start_converts_a_monotonic_arrival():
    before = time.perf_counter()
    start = perf_start(time.monotonic() - 3.0)
    after = time.perf_counter()
    assert before - 3.0 - 0.5 <= start <= after - 3.0 + 1e-6
    # An arrival "in the future" (another host's clock) never lengthens the budget.
    assert perf_start(time.monotonic() + 100.0) <= time.perf_counter()
    assert perf_start(None) is None


def test_a_plan_counts_its_budget_from_arrival_and_still_answers_a_plan():
    """Handed over 5 s after it arrived with a 1 s limit: the budget is spent, yet the worker
    answers its construction's plan (not a 504), and its runtime counts from arrival."""
    req = PlanRequest.model_validate(plan_body(6, 1.0, method="heuristic"))
    out = run_job(ParsedJob("plan", req, arrived_at=time.monotonic() - 5.0), ("body",))
    assert out["status"] == "succeeded", out
    plan = out["result"]
    assert plan["runtime_s"] >= 5.0
    assert plan["sorties"] and not plan["unserved"]
    assert plan["stop_reason"] == "time limit"


def test_a_job_without_arrival_counts_from_its_start():
    from app.jobs.runner import _clock

    req = PlanRequest.model_validate(plan_body(4, 1.0))
    assert _clock(ParsedJob("plan", req)) is None  # the budget starts in the worker
    clock = _clock(ParsedJob("evaluate", req, arrived_at=time.monotonic(), deadline_s=7.0))
    assert clock is not None and clock["deadline_s"] == 7.0
    assert clock["started_at"] <= time.perf_counter()


def _evaluate_request(n: int = 6) -> EvaluateRequest:
    body = plan_body(n, 1.0)
    body["sorties"] = [{"drone": "octo-16", "stops": [d["id"]]} for d in body["deliveries"]]
    return EvaluateRequest.model_validate(body)


def test_an_evaluate_past_its_deadline_is_a_504_of_its_own():
    req = _evaluate_request()
    with pytest.raises(DeadlineExceeded, match="DRONEROUTE_SYNC_EVALUATE_TIMEOUT_S"):
        evaluate(req, started_at=time.perf_counter() - 5.0, deadline_s=1.0)
    out = run_job(ParsedJob("evaluate", req, arrived_at=time.monotonic() - 5.0,
                            deadline_s=1.0), ("body",))
    assert out["status"] == "failed"
    assert out["error"]["status"] == 504
    assert "POST /v1/jobs" in out["error"]["detail"]


def test_an_evaluate_within_its_deadline_answers():
    req = _evaluate_request()
    out = run_job(ParsedJob("evaluate", req, arrived_at=time.monotonic(), deadline_s=600.0),
                  ("body",))
    assert out["status"] == "succeeded", out
    assert out["result"]["status"] == "feasible"
    # Without a deadline (a job, the command line) nothing is refused.
    assert evaluate(req).status == "feasible"


def test_an_evaluate_whose_report_cannot_fit_is_refused_before_it(monkeypatch):
    """The report is estimated from the pricing's own time: when that does not fit in what
    is left, the 504 comes before the report runs, not after it overran."""
    import app.services.evaluate as ev

    reported: list[int] = []
    monkeypatch.setattr(ev, "REPORT_PER_PRICING", 1e12)  # any report "takes forever"
    real = ev.report_sorties
    monkeypatch.setattr(ev, "report_sorties", lambda *a, **k: reported.append(1) or real(*a, **k))
    with pytest.raises(DeadlineExceeded):
        evaluate(_evaluate_request(), deadline_s=600.0)
    assert not reported

"""Issue 22: a repeated small plan with a proven-optimal answer is not solved again."""

from __future__ import annotations

import dataclasses

import pytest

from app.schemas.routes import PlanRequest
from app.services import cache
from app.services import plan as service
from tests.test_api_routes import plan_body


@pytest.fixture(autouse=True)
def empty_cache():
    cache.EXACT_ANSWERS.clear()
    yield
    cache.EXACT_ANSWERS.clear()


def test_an_exact_answer_is_reused_without_rebuilding(monkeypatch) -> None:
    req = PlanRequest.model_validate(plan_body(6, 2.0, "exact"))
    first = service.plan(req)
    assert first.status == "optimal"

    def no_rebuild(*args, **kwargs):  # type: ignore[no-untyped-def]
        raise AssertionError("the problem was built again")

    monkeypatch.setattr(service, "build_problem", no_rebuild)
    again = service.plan(PlanRequest.model_validate(plan_body(6, 2.0, "exact")))
    skip = {"runtime_s"}
    assert again.model_dump(exclude=skip) == first.model_dump(exclude=skip)
    # Another request is a miss; so is a job's solve, which reports progress.
    with pytest.raises(AssertionError, match="built again"):
        service.plan(PlanRequest.model_validate(plan_body(5, 2.0, "exact")))
    with pytest.raises(AssertionError, match="built again"):
        service.plan(req, progress=lambda update: None)


def test_answers_that_are_not_proven_optimal_are_not_kept(monkeypatch) -> None:
    real = service.routing.solve

    def unproven(*args, **kwargs):  # type: ignore[no-untyped-def]
        # The same plan, but as a heuristic would report it: feasible, not proven optimal.
        return dataclasses.replace(real(*args, **kwargs), status="feasible")

    monkeypatch.setattr(service.routing, "solve", unproven)
    answer = service.plan(PlanRequest.model_validate(plan_body(6, 2.0, "exact")))
    assert answer.status == "feasible"
    assert not cache.EXACT_ANSWERS

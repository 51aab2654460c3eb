"""A delivery the timed search leaves out is flown alone when a drone has room for it.

The search is made to drop one delivery on purpose (its result is patched), so the test does
not depend on the machine being slow enough for the search to stop early.
"""

from __future__ import annotations

import dataclasses

import pytest

import routing.time.timed as timed
from app.schemas.routes import PlanRequest
from app.services.problem import build_problem
from routing.check.schedule import evaluate_schedule
from routing.time.schedule import build_schedule
from tests.routing.factories import timed_request as request


@pytest.fixture
def data():
    body = request(8, seed=3, windows=3)
    body["fleet"] = [{"drone": "octo-16", "count": 2, "shift_s": 20_000.0}]
    problem, *_ = build_problem(PlanRequest.model_validate(body))
    return problem


def test_left_out_delivery_is_flown_alone(data, monkeypatch) -> None:
    real = timed._heuristic

    def dropping(data, keep, budget, seed, report, memo=None):
        schedule, detail, end, cut = real(data, keep, budget, seed, report, memo)
        victim = schedule.sorties[0].sortie.stops[0]
        kept = [
            dataclasses.replace(ts.sortie, stops=tuple(s for s in ts.sortie.stops if s != victim))
            for ts in schedule.sorties
        ]
        return build_schedule(data, [s for s in kept if s.stops]), detail, end, cut

    monkeypatch.setattr(timed, "_heuristic", dropping)
    result = timed.solve_timed(data, "heuristic", 1.0)
    flown = sorted(i for s in result.sorties for i in s.stops)
    assert flown == list(range(1, data.num_deliveries + 1)), result.unserved
    assert result.unserved == ()
    assert not evaluate_schedule(data, result.schedule).violations


def test_reason_never_claims_a_negative_overrun(data, monkeypatch) -> None:
    # With no room made for it (every drone's day full), the reason must name a real excess;
    # with room, the delivery is flown. Either way no "-123 s after" appears.
    def nothing(data, keep, budget, seed, report, memo=None):
        return build_schedule(data, []), "", budget.deadline, False

    monkeypatch.setattr(timed, "_heuristic", nothing)
    result = timed.solve_timed(data, "heuristic", 1.0)
    for _, reason in result.unserved:
        assert " -" not in reason, reason
    assert len(result.sorties) > 0

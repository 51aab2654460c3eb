"""The response is built once (issue 16): each sortie and leg is constructed with its path,
its schedule and its hover for windows, never patched afterwards.

Only the reported precision (``reported``: rounded masses and clock times, ``*_at`` twins)
is applied to the finished response; any other field set on a ``SortieOut`` or ``LegOut``
after it exists fails the test.
"""

from __future__ import annotations

import pytest

from app.schemas.routes import EvaluateRequest, LegOut, PlanRequest, SortieOut
from app.services.evaluate import evaluate
from app.services.plan import plan

# What ``reported`` rounds or fills in: the one pass over a finished response.
_ROUNDED = {"payload_kg", "mass_kg", "start_s", "end_s", "start_at", "end_at", "depart_s",
            "arrive_s", "depart_at", "arrive_at"}  # fmt: skip

BODY = {
    "depot": {"id": "hub", "x_m": 0, "y_m": 0},
    "deliveries": [
        {"id": "a", "x_m": 1500, "y_m": 200, "payload_kg": 0.5, "hover_s": 20,
         "time_window": {"earliest_s": 900, "latest_s": 4000}},
        {"id": "b", "x_m": -800, "y_m": 1200, "payload_kg": 1.0},
        {"id": "c", "x_m": 300, "y_m": -1700, "payload_kg": 2.0},
    ],
    "fleet": [{"drone": "octo-16", "count": 2}],
    "conditions": {"cruise_altitude_m": 40},
    "solver": {"method": "exact", "time_limit_s": 5},
}  # fmt: skip


@pytest.fixture
def patched(monkeypatch) -> list[tuple[str, str]]:
    """Every (model, field) set on a sortie or a leg after construction."""
    seen: list[tuple[str, str]] = []
    for model in (SortieOut, LegOut):
        original = model.__setattr__

        def record(self, name, value, _original=original, _model=model.__name__):
            seen.append((_model, name))
            _original(self, name, value)

        monkeypatch.setattr(model, "__setattr__", record)
    return seen


def test_a_plan_builds_each_sortie_once(patched) -> None:
    resp = plan(PlanRequest.model_validate(BODY))
    assert resp.sorties and resp.schedule
    assert {name for _, name in patched} <= _ROUNDED, patched
    for s in resp.sorties:
        assert s.vehicle_id is not None and s.start_s is not None
        for leg in s.legs:
            assert leg.path is not None and len(leg.path) == 2
            assert leg.depart_s is not None and leg.arrive_s >= leg.depart_s
    for s in resp.sorties:  # the parts add up to the whole, a wait's hover included
        assert s.energy_j == pytest.approx(sum(s.energy_breakdown_j.values()), rel=1e-9)


def test_an_evaluation_builds_each_sortie_once(patched) -> None:
    given = [{"drone": "octo-16", "stops": ["a", "b"], "vehicle": "octo-16#1"},
             {"drone": "octo-16", "stops": ["c"], "vehicle": 0}]  # fmt: skip
    resp = evaluate(EvaluateRequest.model_validate({**BODY, "sorties": given}))
    assert {name for _, name in patched} <= _ROUNDED, patched
    assert resp.sorties[0].vehicle_id == "octo-16#1"
    assert resp.sorties[1].vehicle == 0
    assert all(leg.path for s in resp.sorties for leg in s.legs)


def test_a_plan_and_its_evaluation_sum_up_by_one_rule() -> None:
    """Totals (response_totals): the sorties' energies (hover for windows included), times
    and distances, the same for a plan and for the evaluation of its sorties."""
    planned = plan(PlanRequest.model_validate(BODY))
    given = [{"drone": s.drone, "stops": s.stops} for s in planned.sorties]
    ev = evaluate(EvaluateRequest.model_validate({**BODY, "sorties": given}))
    for resp in (planned, ev):
        assert resp.total_energy_j == pytest.approx(sum(s.energy_j for s in resp.sorties),
                                                    rel=1e-9)  # fmt: skip
        assert resp.total_flight_time_s == pytest.approx(
            sum(s.flight_time_s for s in resp.sorties), rel=1e-12)
        assert resp.total_distance_m == pytest.approx(
            sum(s.distance_m for s in resp.sorties), rel=1e-12)
    assert ev.total_energy_j == pytest.approx(planned.total_energy_j, rel=1e-9)

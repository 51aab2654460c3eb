"""Smoke tests: the contract example plans, and bad input names its field."""

from __future__ import annotations

import pytest
from pydantic import ValidationError

from app.schemas.routes import EXAMPLE_REQUEST, PlanRequest
from app.services.plan import plan
from routing import evaluate


def test_contract_example_plans_and_checks():
    req = PlanRequest.model_validate(EXAMPLE_REQUEST)
    resp = plan(req)
    assert resp.status in ("optimal", "feasible")
    served = [s for so in resp.sorties for s in so.stops]
    assert sorted(served) == sorted(d.id for d in req.deliveries)
    assert resp.total_energy_j == pytest.approx(sum(s.energy_j for s in resp.sorties))
    for so in resp.sorties:
        assert so.energy_j == pytest.approx(sum(leg.energy_j for leg in so.legs))
        assert 0 < so.battery_fraction <= 1
    assert evaluate  # the evaluator module imports without app


def test_duplicate_id_is_located():
    body = dict(EXAMPLE_REQUEST)
    body["deliveries"] = [*EXAMPLE_REQUEST["deliveries"], dict(EXAMPLE_REQUEST["deliveries"][0])]
    with pytest.raises(ValidationError) as info:
        PlanRequest.model_validate(body)
    assert info.value.errors()[0]["loc"] == ("deliveries", 4, "id")

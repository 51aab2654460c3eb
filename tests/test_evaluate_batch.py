"""Issue 22: evaluate prices every given sortie in one vectorised pass, equal to one by one."""

from __future__ import annotations

import math

from app.schemas.routes import PlanRequest
from app.services.problem import build_problem
from tests.test_api_routes import plan_body


def _windy(n: int) -> PlanRequest:
    body = plan_body(n, 1.0)
    body["conditions"] = {"cruise_altitude_m": 60, "wind": {"speed_mps": 6, "from_deg": 250}}
    return PlanRequest.model_validate(body)


def test_batch_prices_equal_single_prices() -> None:
    sorties = [(0, (1,)), (0, (2, 3)), (0, (4, 5, 6)), (0, (6, 1)), (0, (2, 3))]
    batch, *_ = build_problem(_windy(6))
    single, *_ = build_problem(_windy(6))
    batch.cost.price_sorties(sorties)
    assert len(batch.cost._prices) == 4  # each distinct sortie once, all now cached
    for t, stops in sorties:
        got, want = batch.cost.price_sortie(t, stops), single.cost.price_sortie(t, stops)
        assert math.isclose(got.energy_j, want.energy_j, rel_tol=1e-9)
        assert math.isclose(got.time_s, want.time_s, rel_tol=1e-9)
        for a, b in zip(got.legs, want.legs, strict=True):
            assert math.isclose(a.energy_j, b.energy_j, rel_tol=1e-9)
            assert math.isclose(a.ground_speed_mps, b.ground_speed_mps, rel_tol=1e-9)
            assert math.isclose(a.heading_deg, b.heading_deg, rel_tol=1e-9, abs_tol=1e-9)

"""No plan leg breaks the drone's cruise margins (issue 19): a sweep of headwinds and
payloads, planned through the service, checks every leg's rotor_speed_fraction."""

from __future__ import annotations

import pytest

from app.schemas.routes import PlanRequest
from app.services import plan as services
from energy import PRESETS, InfeasibleError
from energy.margins import payload_capacity_kg


def _plan(wind_mps: float, payload_kg: float):
    deliveries = [
        {"id": f"d{k}", "x_m": x, "y_m": y, "payload_kg": payload_kg}
        for k, (x, y) in enumerate([(0, 1500), (300, 2500), (-400, 1800), (0, -1200)])
    ]
    body = {
        "depot": {"id": "hub", "x_m": 0, "y_m": 0},
        "deliveries": deliveries,
        "fleet": [{"drone": "m100", "count": 2}],
        # Wind from the north: the legs north are into a headwind.
        "conditions": {"wind": {"speed_mps": wind_mps, "from_deg": 0.0}},
        "solver": {"time_limit_s": 2},
    }
    return services.plan(PlanRequest(**body))


@pytest.mark.parametrize("wind_mps", [0.0, 6.0, 10.0, 13.0])
@pytest.mark.parametrize("share", [0.3, 1.0])
def test_no_leg_exceeds_the_cruise_rotor_speed_fraction(wind_mps: float, share: float):
    drone = PRESETS["m100"]
    payload = share * payload_capacity_kg(drone)
    try:
        out = _plan(wind_mps, payload)
    except InfeasibleError as exc:  # the empty drone cannot fly into this wind at all
        assert exc.field == "conditions.wind.speed_mps"
        return
    legs = [leg for s in out.sorties for leg in s.legs]
    for leg in legs:
        assert leg.rotor_speed_fraction is not None
        assert leg.rotor_speed_fraction <= drone.max_cruise_rotor_speed_fraction * (1 + 1e-9)
        assert leg.pitch_deg <= drone.max_pitch_deg + 1e-9
        assert leg.thrust_margin >= drone.min_thrust_to_weight * (1 - 1e-12)
    if wind_mps == 10.0:
        # Into a 10 m/s headwind the unconstrained optimum would exceed the margin: the
        # legs are flown at it, not beyond (the sweep does reach the limit).
        assert max(leg.rotor_speed_fraction for leg in legs) == pytest.approx(
            drone.max_cruise_rotor_speed_fraction, rel=1e-6
        )
    served = {s for so in out.sorties for s in so.stops}
    assert served | {u.id for u in out.unserved} == {"d0", "d1", "d2", "d3"}

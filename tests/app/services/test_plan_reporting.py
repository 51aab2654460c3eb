"""How a plan reports itself: speeds named without ambiguity, float noise rounded away,
coordinates that look swapped named as such (issue 20, the smaller things)."""

from __future__ import annotations

import pytest
from pydantic import ValidationError

from app.schemas.routes import PlanRequest
from app.services.plan import plan


def _plan(**extra) -> dict:
    # Three parcels of 2.6 kg: their sum in floating point is 7.800000000000001.
    assert 2.6 + 2.6 + 2.6 != 7.8
    return {
        "depot": {"id": "hub", "x_m": 0, "y_m": 0},
        "deliveries": [
            {"id": f"p{i}", "x_m": 300.0 * (i + 1), "y_m": 40.0 * i, "payload_kg": 2.6}
            for i in range(3)
        ],
        "fleet": [{"drone": "octo-16", "count": 1}],
        "solver": {"method": "exact", "time_limit_s": 5},
        **extra,
    }


def test_legs_name_ground_and_airspeed_and_payloads_carry_no_float_noise() -> None:
    wind = {"wind": {"speed_mps": 5.0, "from_deg": 270}}
    resp = plan(PlanRequest.model_validate(_plan(conditions=wind)))
    assert resp.sorties
    for s in resp.sorties:
        for leg in s.legs:
            assert leg.ground_speed_mps == leg.speed_mps
            assert leg.airspeed_mps is not None and leg.airspeed_mps > 0
        assert any(abs(leg.ground_speed_mps - leg.airspeed_mps) > 0.5 for leg in s.legs)
    loads = {round(s.payload_kg, 6) for s in resp.sorties}
    if 7.8 in loads:  # all three on one sortie: the reported sum is exactly 7.8
        s = next(s for s in resp.sorties if round(s.payload_kg, 6) == 7.8)
        assert s.payload_kg == 7.8 and s.legs[0].payload_kg == 7.8
    for s in resp.sorties:
        for leg in s.legs:
            assert len(repr(leg.payload_kg)) <= 12  # 9 decimals at most


def test_clock_times_are_rounded_to_nanoseconds() -> None:
    resp = plan(PlanRequest.model_validate(
        _plan(deliveries=[{"id": "a", "x_m": 700.0, "y_m": 1.0 / 3.0, "payload_kg": 1.1,
                           "time_window": {"earliest_s": 1800, "latest_s": 3600}}])
    ))  # fmt: skip
    stop = resp.schedule[0].stops[0]
    assert stop.arrive_s + stop.wait_s >= 1800 - 1e-6
    for t in (stop.arrive_s, stop.depart_s, resp.sorties[0].start_s, resp.makespan_s):
        assert t == round(t, 9) and t >= 0


def _geo(depot: tuple[float, float], points: list[tuple[float, float]]) -> dict:
    return {
        "depot": {"id": "hub", "lat": depot[0], "lon": depot[1]},
        "deliveries": [{"id": f"d{i}", "lat": la, "lon": lo, "payload_kg": 1.0}
                       for i, (la, lo) in enumerate(points)],
        "fleet": [{"drone": "octo-16"}],
    }


def _error(body: dict) -> dict:
    with pytest.raises(ValidationError) as exc:
        PlanRequest.model_validate(body)
    return exc.value.errors()[0]


def test_swapped_coordinates_are_named() -> None:
    berlin = (52.52, 13.40)
    near = [(52.53, 13.42), (52.50, 13.37)]
    PlanRequest.model_validate(_geo(berlin, near))  # the right way round is fine
    # The depot swapped: every delivery is thousands of km away.
    err = _error(_geo(berlin[::-1], near))
    assert err["loc"] == ("deliveries",) and "look swapped, for the depot" in err["msg"]
    # The deliveries swapped.
    err = _error(_geo(berlin, [p[::-1] for p in near]))
    assert "look swapped, for the depot or for the deliveries" in err["msg"]
    # Far for another reason (a lost sign): still named, without claiming a swap.
    err = _error(_geo(berlin, [(-la, lo) for la, lo in near]))
    assert "1,000 km" in err["msg"] and "or a sign is lost" in err["msg"]
    # A latitude beyond 90 whose longitude would be a latitude: named at the field.
    err = _error(_geo((38.54, -121.76), [(-121.74, 38.55)]))
    assert err["loc"] == ("deliveries", 0, "lat") and "swapped" in err["msg"]
    # One far delivery among near ones is not a swap (it ends up unserved, with its reason).
    PlanRequest.model_validate(_geo(berlin, [*near, (40.0, -3.7)]))


def test_a_depot_far_at_sea_whose_swap_is_on_land_is_named() -> None:
    # Everything swapped alike: the distances agree, only a land map can tell.
    paris, near = (48.86, 2.35), [(48.87, 2.36), (48.85, 2.33)]
    PlanRequest.model_validate(_geo(paris, near))
    err = _error(_geo(paris[::-1], [p[::-1] for p in near]))  # off Somalia, 2.35 N 48.86 E
    assert err["loc"] == ("depot",) and err["type"] == "at_sea_swapped"
    assert "look swapped" in err["msg"] and "lat 48.86, lon 2.35 is on land" in err["msg"]
    # Offshore within the map's margin of a coast (a platform, a ship near port): accepted,
    # and so is a depot at sea whose swap is at sea as well.
    north_sea = (54.0, 3.0)
    PlanRequest.model_validate(_geo(north_sea, [(54.01, 3.01)]))
    mid_atlantic = (30.0, -40.0)
    PlanRequest.model_validate(_geo(mid_atlantic, [(30.01, -40.01)]))


def test_the_land_map_answers_the_easy_cases() -> None:
    from app.geo_land import far_at_sea, on_land

    assert on_land(52.52, 13.40) and on_land(-1.29, 36.82) and on_land(38.54, -121.74)
    assert not on_land(0.0, -30.0) and far_at_sea(0.0, -30.0)  # the equatorial Atlantic
    assert not far_at_sea(51.0, 1.5)  # the Strait of Dover: near two coasts

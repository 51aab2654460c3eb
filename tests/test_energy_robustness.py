"""Any request the schema accepts gets finite answers or an InfeasibleError: nothing else.

Hypothesis draws drones anywhere inside the drone schema's bounds (physical or not),
payloads, flight conditions (wind, cruise altitude, climb and descent rates) and headings,
and runs every energy endpoint's service function on them. A succeeded answer must contain
no null and no non-finite number (issue 9); ``max_takeoff_mass_kg`` is null when the drone
has no MTOW, and the rotor margins (``thrust_limited_takeoff_mass_kg``,
``rotor_speed_fraction``, ``thrust_margin``) are null by contract when the rotor speed is
unlimited (issue 19); a mission's ``path`` is null when it is given by ``distance_m``, with
no origin and destination to draw (issue 20).
"""

from __future__ import annotations

import math
import warnings

import numpy as np
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st
from pydantic import BaseModel, ValidationError

from app.schemas.energy import (
    Conditions,
    CurveRequest,
    MissionRequest,
    OptimumRequest,
    RangeRequest,
)
from app.services import energy as services
from energy import (
    CruiseTable,
    Drone,
    InfeasibleError,
    Wind,
    epm_curve,
    max_range,
    mission_energy,
    optimal_cruise,
)

NULLABLE = {
    "max_takeoff_mass_kg",
    "thrust_limited_takeoff_mass_kg",
    "rotor_speed_fraction",
    "thrust_margin",
    "path",
}


def floats(lo: float, hi: float) -> st.SearchStrategy[float]:
    return st.floats(lo, hi, allow_nan=False, allow_infinity=False)


@st.composite
def any_valid_drone(draw: st.DrawFn) -> Drone:
    """Drones anywhere inside the schema's bounds, physical or not."""
    radius = draw(floats(1e-3, 20))
    cutout = draw(floats(0, 0.99)) * radius
    radii = sorted(set(draw(st.lists(floats(cutout, radius), min_size=2, max_size=6))))
    stations = [
        {"r_m": r, "chord_m": draw(floats(1e-4, 5)), "twist_deg": draw(floats(-89, 89))}
        for r in radii
    ]
    data = {
        "name": "fuzz",
        "empty_mass_kg": draw(floats(1e-3, 1e4)),
        "max_payload_kg": draw(floats(0, 1e4)),
        "rotor_count": draw(st.integers(1, 64)),
        "blades_per_rotor": draw(st.integers(1, 16)),
        "rotor_radius_m": radius,
        "root_cutout_m": cutout,
        "blade_stations": stations,
        "lift_slope_per_rad": draw(floats(0.1, 10)),
        "zero_lift_angle_deg": draw(floats(-20, 20)),
        "blade_drag_coefficient": draw(floats(0, 1)),
        "body_drag_coefficient_kg_per_m": draw(floats(1e-5, 100)),
        "air_density_kg_per_m3": draw(floats(1e-3, 5)),
        "tip_loss_factor": draw(floats(0.01, 1)),
        "drivetrain_efficiency": draw(floats(0.01, 1)),
        "avionics_power_w": draw(st.one_of(st.just(0.0), floats(0, 1e5))),
        "battery_energy_wh": draw(floats(1e-3, 1e6)),
        "battery_reserve_fraction": draw(floats(0, 0.99)),
        "max_pitch_deg": draw(floats(0.1, 89.9)),
        "max_rotor_speed_radps": draw(st.one_of(st.none(), floats(1, 1e5))),
    }
    try:
        return Drone.model_validate(data)
    except ValidationError:
        assume(False)
        raise


@st.composite
def any_conditions(draw: st.DrawFn) -> Conditions | None:
    if draw(st.booleans()):
        return None
    wind = draw(
        st.one_of(
            st.none(),
            st.builds(
                dict,
                speed_mps=floats(0, 40),
                from_deg=floats(0, 360),
            ),
        )
    )
    altitude = draw(st.one_of(st.none(), floats(0, 3000)))
    # The schema refuses a climb or descent longer than a day
    # (tests/app/api/test_hostile_inputs.py): draw only rates it accepts, so every drawn case
    # reaches the energy core.
    slowest = max(1e-3, 1.01 * (altitude or 0.0) / 86400.0)
    return Conditions.model_validate(
        {
            "wind": wind,
            "cruise_altitude_m": altitude,
            "climb_rate_mps": draw(floats(slowest, 20)),
            "descent_rate_mps": draw(floats(slowest, 20)),
        }
    )


def assert_finite(value: object, path: str = "") -> None:
    if isinstance(value, BaseModel):
        value = value.model_dump()
    if isinstance(value, dict):
        for k, v in value.items():
            if v is None:
                assert k in NULLABLE, f"{path}.{k} is null"
            else:
                assert_finite(v, f"{path}.{k}")
    elif isinstance(value, list):
        for i, v in enumerate(value):
            assert_finite(v, f"{path}.{i}")
    elif isinstance(value, float):
        assert math.isfinite(value), (path, value)


@settings(max_examples=300, deadline=None, suppress_health_check=list(HealthCheck))
@given(any_valid_drone(), floats(0, 1))
def test_answers_are_finite_or_the_request_is_infeasible(drone, share):
    payload = share * drone.max_payload_kg
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no numpy overflow noise either
        try:
            answers = [
                optimal_cruise(drone, payload),
                max_range(drone, payload),
                mission_energy(drone, payload, 1000.0),
                *epm_curve(drone, payload),
            ]
        except InfeasibleError as exc:
            assert exc.field and str(exc)
            return
    for answer in answers:
        for name in answer.__dataclass_fields__:
            value = getattr(answer, name)
            if isinstance(value, float):
                assert math.isfinite(value), (name, value)


@settings(max_examples=150, deadline=None, suppress_health_check=list(HealthCheck))
@given(
    any_valid_drone(),
    floats(0, 1),
    any_conditions(),
    st.one_of(st.none(), floats(0, 360)),
    floats(0, 1e8),
    floats(0, 86400),
)
def test_every_endpoint_answers_finitely_or_names_a_field(
    drone, share, conditions, heading, distance, hover
):
    common = {
        "drone": drone,
        "payload_kg": min(share * drone.max_payload_kg, 1e4),
        "conditions": conditions,
        "heading_deg": heading,
    }
    calls = [
        (services.optimum, OptimumRequest(**common)),
        (services.range_, RangeRequest(**common)),
        (services.mission, MissionRequest(**common, distance_m=distance, hover_s=hover)),
        (services.curve, CurveRequest(**common)),
    ]
    for service, request in calls:
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            try:
                answer = service(request)
            except InfeasibleError as exc:
                assert exc.field and str(exc)
                continue
        assert_finite(answer, service.__name__)


@settings(max_examples=25, deadline=None, suppress_health_check=list(HealthCheck))
@given(any_valid_drone(), floats(0, 40), floats(0, 360))
def test_cruise_table_answers_finitely_or_refuses(drone, wind_mps, from_deg):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        try:
            table = CruiseTable(drone, Wind(wind_mps, from_deg))
            mass = np.linspace(drone.empty_mass_kg, drone.max_total_mass_kg, 3)
            out = table.cruise(mass[:, None], np.array([0.0, 90.0, 180.0, 270.0])[None, :])
        except InfeasibleError as exc:
            assert exc.field and str(exc)
            return
    for name, values in out.items():
        assert np.all(np.isfinite(values)), name

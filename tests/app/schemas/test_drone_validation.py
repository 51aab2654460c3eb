"""Every rule of the drone description and the energy requests, each seen by its message."""

from __future__ import annotations

import json
import math

import pytest
from pydantic import ValidationError

from app.problems import problem_for_exception
from app.schemas.energy import CurveRequest, MissionRequest, OptimumRequest
from app.services import energy as services
from energy import PRESETS, Drone, InfeasibleError, get_drone


def base() -> dict:
    return PRESETS["m100"].model_dump(mode="json")


def with_(**changes) -> dict:
    d = base()
    d.update(changes)
    return d


def stations(*rows) -> list[dict]:
    return [{"r_m": r, "chord_m": c, "twist_deg": t} for r, c, t in rows]


INVALID = [
    ("rotor_count", with_(rotor_count=0), "greater than or equal to 1"),
    ("rotor_count", with_(rotor_count=2.5), "valid integer"),
    ("blades_per_rotor", with_(blades_per_rotor=0), "greater than or equal to 1"),
    ("empty_mass_kg", with_(empty_mass_kg=0), "greater than or equal to 0.001"),
    ("empty_mass_kg", with_(empty_mass_kg=1e5), "less than or equal to 10000"),
    ("max_payload_kg", with_(max_payload_kg=1e300), "less than or equal to 10000"),
    ("empty_mass_kg", with_(empty_mass_kg=float("nan")), "finite number"),
    ("max_payload_kg", with_(max_payload_kg=-1), "greater than or equal to 0"),
    ("rotor_radius_m", with_(rotor_radius_m=-0.1), "greater than or equal to 0.001"),
    ("root_cutout_m", with_(root_cutout_m=-0.01), "greater than or equal to 0"),
    (
        "body_drag_coefficient_kg_per_m",
        with_(body_drag_coefficient_kg_per_m=0),
        "greater than or equal to 0.00001",
    ),
    (
        "body_drag_coefficient_kg_per_m",
        with_(body_drag_coefficient_kg_per_m=1e300),
        "less than or equal to 100",
    ),
    (
        "body_drag_coefficient_kg_per_m",
        with_(body_drag_coefficient_kg_per_m=float("inf")),
        "finite number",
    ),
    ("battery_energy_wh", with_(battery_energy_wh=0), "greater than 0"),
    ("battery_energy_wh", with_(battery_energy_wh=1e308), "less than or equal to 1000000"),
    ("drivetrain_efficiency", with_(drivetrain_efficiency=0), "greater than or equal to 0.01"),
    ("drivetrain_efficiency", with_(drivetrain_efficiency=1.2), "less than or equal to 1"),
    ("battery_reserve_fraction", with_(battery_reserve_fraction=1), "less than 1"),
    ("max_pitch_deg", with_(max_pitch_deg=90), "less than 90"),
    ("tip_loss_factor", with_(tip_loss_factor=0), "greater than 0"),
    ("air_density_kg_per_m3", with_(air_density_kg_per_m3=0), "greater than or equal to 0.001"),
    ("lift_slope_per_rad", with_(lift_slope_per_rad=-5.7), "greater than or equal to 0.1"),
    ("max_rotor_speed_radps", with_(max_rotor_speed_radps=0), "greater than or equal to 1"),
    ("max_rotor_speed_radps", with_(max_rotor_speed_radps=1e9), "less than or equal to 100000"),
    ("avionics_power_w", with_(avionics_power_w=-1), "greater than or equal to 0"),
    ("avionics_power_w", with_(avionics_power_w=1e9), "less than or equal to 100000"),
    ("name", with_(name=""), "at least 1 character"),
    ("blade_stations", with_(blade_stations=stations((0.05, 0.02, 10))), "at least 2 items"),
    (
        "blade_stations",
        with_(blade_stations=stations((0.1, 0.02, 10), (0.05, 0.02, 8))),
        "strictly ascending",
    ),
    (
        "blade_stations",
        with_(blade_stations=stations((0.1, 0.02, 10), (0.1, 0.02, 8))),
        "strictly ascending",
    ),
    (
        "blade_stations.0.chord_m",
        with_(blade_stations=stations((0.05, 0.0, 10), (0.1, 0.02, 8))),
        "greater than 0",
    ),
    (
        "blade_stations.0.twist_deg",
        with_(blade_stations=stations((0.05, 0.02, 95), (0.1, 0.02, 8))),
        "less than 90",
    ),
    ("root_cutout_m", with_(root_cutout_m=0.2, rotor_radius_m=0.1651), "must be below"),
    (
        "blade_stations",
        with_(root_cutout_m=0.03, blade_stations=stations((0.01, 0.02, 10), (0.1, 0.02, 8))),
        "inside the root cut-out",
    ),
    (
        "blade_stations",
        with_(blade_stations=stations((0.05, 0.02, 10), (0.2, 0.02, 8))),
        "beyond the tip",
    ),
    ("unknown_field", with_(unknown_field=1), "Extra inputs are not permitted"),
    ("tip_loss_factor", with_(root_cutout_m=0.02, tip_loss_factor=0.1), "must exceed"),
]


@pytest.mark.parametrize(
    ("field", "data", "message"), INVALID, ids=[f"{i[0]}-{i[2]}" for i in INVALID]
)
def test_invalid_drone_is_rejected_with_a_message_naming_the_field(field, data, message):
    with pytest.raises(ValidationError) as info:
        Drone.model_validate(data)
    text = str(info.value)
    assert message in text
    # The problem body locates the first error at exactly the field to change.
    body = problem_for_exception(info.value)
    assert body["status"] == 422
    assert ".".join(map(str, body["errors"][0]["loc"])) == field


def test_nan_in_json_is_rejected_before_any_solve():
    data = json.loads(json.dumps(with_(rotor_radius_m=float("nan"))))
    assert math.isnan(data["rotor_radius_m"])
    with pytest.raises(ValidationError, match="finite number"):
        OptimumRequest.model_validate({"drone": data, "payload_kg": 0})


def test_inline_drone_errors_name_the_nested_field_without_union_noise():
    with pytest.raises(ValidationError) as info:
        OptimumRequest.model_validate({"drone": with_(rotor_count=0), "payload_kg": 0})
    body = problem_for_exception(info.value)
    assert body["errors"][0]["loc"] == ["drone", "rotor_count"]
    assert body["detail"].startswith("drone.rotor_count")


def test_payload_over_the_limit_names_max_payload():
    with pytest.raises(InfeasibleError) as info:
        services.optimum(OptimumRequest(drone="m100", payload_kg=1.5))
    assert info.value.field == "payload_kg"
    assert "max_payload_kg 1" in str(info.value)


def test_negative_payload_and_distance_are_rejected():
    with pytest.raises(ValidationError, match="greater than or equal to 0"):
        OptimumRequest.model_validate({"drone": "m100", "payload_kg": -0.1})
    with pytest.raises(ValidationError, match="greater than or equal to 0"):
        MissionRequest.model_validate({"drone": "m100", "payload_kg": 0, "distance_m": -5})


def test_unknown_preset_lists_the_known_ones():
    with pytest.raises(KeyError) as info:
        get_drone("m1000")
    assert "m100" in str(info.value) and "octo-16" in str(info.value)
    body = problem_for_exception(info.value)
    assert body["status"] == 422 and body["errors"][0]["loc"] == ["drone"]


def test_rotor_speed_limit_names_the_limit_and_the_largest_mass():
    # Enough thrust to hover (thrust-to-weight ≥ 1), but the optimal cruise at 1 kg needs
    # more than 85 % of 620 rad/s: the cruise margin refuses it, naming the largest mass.
    drone = PRESETS["m100"].model_copy(
        update={"max_rotor_speed_radps": 620.0, "min_thrust_to_weight": 1.0}
    )
    with pytest.raises(InfeasibleError) as info:
        services.optimum(OptimumRequest(drone=drone, payload_kg=1.0))
    assert info.value.field == "max_cruise_rotor_speed_fraction"
    assert "at most" in str(info.value)
    # Too little thrust for the margin: refused naming min_thrust_to_weight.
    weak = drone.model_copy(update={"min_thrust_to_weight": 1.6})
    with pytest.raises(InfeasibleError) as info:
        services.optimum(OptimumRequest(drone=weak, payload_kg=1.0))
    assert info.value.field == "min_thrust_to_weight"


def test_pitch_limit_below_the_optimum_is_infeasible():
    drone = PRESETS["m100"].model_copy(update={"max_pitch_deg": 5.0})
    with pytest.raises(InfeasibleError) as info:
        services.optimum(OptimumRequest(drone=drone, payload_kg=0))
    assert info.value.field == "max_pitch_deg"
    assert "exceeds max_pitch_deg 5" in str(info.value)


def test_blades_that_make_no_thrust_are_infeasible():
    flat = with_(
        zero_lift_angle_deg=20.0, blade_stations=stations((0.03, 0.02, 1), (0.16, 0.02, 1))
    )
    drone = Drone.model_validate(flat)
    with pytest.raises(InfeasibleError) as info:
        services.optimum(OptimumRequest(drone=drone, payload_kg=0))
    assert info.value.field == "blade_stations"


def test_curve_speed_beyond_the_pitch_limit_names_its_index():
    with pytest.raises(InfeasibleError) as info:
        services.curve(CurveRequest(drone="m100", payload_kg=0, speeds_mps=[10, 80]))
    assert info.value.field == "speeds_mps.1"
    assert "max_pitch_deg" in str(info.value)

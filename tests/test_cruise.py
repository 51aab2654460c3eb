"""Section V functions: consistent with each other and with the full model."""

from __future__ import annotations

import math

import numpy as np
import pytest

from energy import PRESETS, epm_curve, flight_state, max_range, mission_energy, optimal_cruise
from energy.constants import STANDARD_GRAVITY_MPS2


@pytest.mark.parametrize("preset", sorted(PRESETS))
def test_range_and_mission_agree(preset):
    drone = PRESETS[preset]
    payload = drone.max_payload_kg / 2
    reach = max_range(drone, payload)
    mission = mission_energy(drone, payload, reach.range_m)
    assert mission.battery_fraction == pytest.approx(1.0, rel=1e-12)
    assert mission.energy_j == pytest.approx(drone.usable_energy_j, rel=1e-12)
    assert mission.feasible
    assert not mission_energy(drone, payload, reach.range_m * 1.01).feasible
    assert reach.flight_time_s == pytest.approx(reach.range_m / reach.speed_mps)
    assert mission.energy_wh == pytest.approx(mission.energy_j / 3600)


@pytest.mark.parametrize("preset", sorted(PRESETS))
def test_optimum_is_the_minimum_of_a_fine_curve(preset):
    drone = PRESETS[preset]
    payload = drone.max_payload_kg
    opt = optimal_cruise(drone, payload)
    speeds = np.linspace(0.5 * opt.speed_mps, 1.5 * opt.speed_mps, 401)
    weight = opt.total_mass_kg * STANDARD_GRAVITY_MPS2
    pitch = np.arctan(drone.body_drag_coefficient_kg_per_m * speeds**2 / weight)
    omega = flight_state(drone, opt.total_mass_kg, pitch).rotor_speed_radps
    limit = drone.cruise_rotor_speed_limit_radps or math.inf
    speeds = speeds[(pitch < drone.max_pitch_rad) & (omega <= limit)]
    points = epm_curve(drone, payload, speeds)
    epm = np.array([p.epm_j_per_m for p in points])
    assert epm.min() >= opt.epm_j_per_m * (1 - 1e-12)
    best = speeds[np.argmin(epm)]
    assert abs(best - opt.speed_mps) <= speeds[1] - speeds[0]


def test_curve_pitch_gives_level_flight_at_the_requested_speed():
    drone = PRESETS["alta8"]
    points = epm_curve(drone, 3.0, [4.0, 9.0, 15.0])
    for p in points:
        state = flight_state(drone, drone.empty_mass_kg + 3.0, math.radians(p.pitch_deg))
        assert float(state.speed_mps) == pytest.approx(p.speed_mps, rel=1e-12)
        assert float(state.epm_j_per_m) == pytest.approx(p.epm_j_per_m, rel=1e-12)
        assert p.power_w == pytest.approx(p.epm_j_per_m * p.speed_mps, rel=1e-12)


def test_default_curve_stays_inside_the_limits_and_is_finite():
    drone = PRESETS["m100"]
    points = epm_curve(drone, 0.5)
    assert len(points) == 60
    assert max(p.pitch_deg for p in points) <= drone.max_pitch_deg + 1e-9
    assert all(math.isfinite(p.epm_j_per_m) and p.epm_j_per_m > 0 for p in points)


def test_heavier_payload_flies_faster_and_costs_more_per_metre():
    # Paper mode (no avionics power): the scaling laws V* ∝ √m, EPM* ∝ m hold exactly.
    drone = PRESETS["octo-16"].model_copy(update={"avionics_power_w": 0.0})
    light, heavy = optimal_cruise(drone, 0.0), optimal_cruise(drone, 8.0)
    assert heavy.speed_mps / light.speed_mps == pytest.approx(math.sqrt(18 / 10), rel=1e-12)
    assert heavy.epm_j_per_m / light.epm_j_per_m == pytest.approx(18 / 10, rel=1e-12)
    assert heavy.pitch_rad == light.pitch_rad


def test_a_vanishing_speed_is_refused_not_answered_with_infinity():
    from energy import InfeasibleError

    with pytest.raises(InfeasibleError) as info:
        epm_curve(PRESETS["m100"], 0.0, [5e-324, 3.0])
    assert info.value.field == "speeds_mps.0"

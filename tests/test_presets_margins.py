"""Presets a manufacturer would sign (issue 19): MTOW respected, thrust headroom kept."""

from __future__ import annotations

import math

import numpy as np
import pytest

from energy import PRESETS, InfeasibleError, mission_energy, optimal_cruise
from energy.flight_state import rotor_state
from energy.margins import (
    payload_capacity_kg,
    payload_limit_field,
    thrust_limited_takeoff_mass_kg,
    thrust_margin_mass_kg,
    thrust_to_weight,
)
from energy.vertical import hover_induced_velocity_mps


@pytest.mark.parametrize("preset", sorted(PRESETS))
def test_every_preset_keeps_empty_plus_payload_within_its_mtow(preset):
    drone = PRESETS[preset]
    assert drone.max_takeoff_mass_kg is not None
    assert drone.empty_mass_kg + drone.max_payload_kg <= drone.max_takeoff_mass_kg + 1e-12
    # The fully loaded drone keeps the thrust and cruise margins: the capacity is the
    # manufacturer's payload.
    assert payload_capacity_kg(drone) == drone.max_payload_kg
    full = drone.empty_mass_kg + drone.max_payload_kg
    assert thrust_to_weight(drone, full) >= drone.min_thrust_to_weight
    state = optimal_cruise(drone, drone.max_payload_kg)
    fraction = state.rotor_speed_radps / drone.max_rotor_speed_radps
    assert fraction <= drone.max_cruise_rotor_speed_fraction


def test_m100_is_djis_matrice_100():
    """DJI Matrice 100 specifications: 2.431 kg with the TB48D, 3.6 kg MTOW, 35° tilt,
    5 m/s ascent, 4 m/s descent (energy/presets/rodrigues2021_m100.py)."""
    d = PRESETS["m100"]
    assert (d.empty_mass_kg, d.max_takeoff_mass_kg, d.max_pitch_deg) == (2.431, 3.6, 35.0)
    assert (d.max_climb_rate_mps, d.max_descent_rate_mps) == (5.0, 4.0)


@pytest.mark.parametrize("preset", sorted(PRESETS))
def test_thrust_at_the_speed_limit_is_the_stated_ratio(preset):
    """T/W = (ω_max/ω_hover)²: the hover thrust the rotor makes at ω_max, solved directly
    by the blade-element rotor, is that ratio times the weight."""
    drone = PRESETS[preset]
    mass = drone.empty_mass_kg
    ratio = thrust_to_weight(drone, mass)
    thrust = ratio * mass * 9.80665 / drone.rotor_count
    vh = math.sqrt(thrust / (2 * drone.air_density_kg_per_m3 * math.pi * drone.rotor_radius_m**2))
    omega, *_ = rotor_state(drone, np.asarray(thrust), np.zeros(()), np.zeros(()),
                            np.asarray(vh))
    assert float(omega) == pytest.approx(drone.max_rotor_speed_radps, rel=1e-12)
    assert vh == pytest.approx(math.sqrt(ratio) * float(hover_induced_velocity_mps(drone, mass)))
    top = thrust_margin_mass_kg(drone)
    assert thrust_to_weight(drone, top) == pytest.approx(drone.min_thrust_to_weight, rel=1e-12)
    assert thrust_limited_takeoff_mass_kg(drone) <= top


def test_margins_are_refused_naming_the_field():
    m100 = PRESETS["m100"]
    roomy = m100.model_copy(update={"max_payload_kg": 3.0})
    with pytest.raises(InfeasibleError) as info:
        mission_energy(roomy, 1.5, 1000.0)  # 3.931 kg > 3.6 kg MTOW
    assert info.value.field == "max_takeoff_mass_kg"
    assert payload_limit_field(roomy) == "max_takeoff_mass_kg"
    no_mtow = roomy.model_copy(update={"max_takeoff_mass_kg": None})
    heavy = thrust_margin_mass_kg(no_mtow) - no_mtow.empty_mass_kg + 0.01
    with pytest.raises(InfeasibleError) as info:
        mission_energy(no_mtow, heavy, 1000.0)
    assert info.value.field == "min_thrust_to_weight"
    assert payload_limit_field(no_mtow) == "min_thrust_to_weight"
    # Within every margin: answered, with the margins reported.
    trip = mission_energy(m100, 1.0, 1000.0)
    assert 0 < trip.rotor_speed_fraction <= m100.max_cruise_rotor_speed_fraction
    assert trip.thrust_margin >= m100.min_thrust_to_weight

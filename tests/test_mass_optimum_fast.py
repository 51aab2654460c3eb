"""The fast avionics optimum (per-unit state series) against the model at the same pitch.

The reference is ``_exact_optimum_at_mass``: Θ*(m) from the checked pitch interpolant and
``flight_state`` of the drone evaluated there (the answer before the state series existed).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from drone_strategies import realistic_drones
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from energy import PRESETS, Drone, InfeasibleError, flight_state, optimum_at_mass
from energy.mass_optimum import STATE_RTOL, _exact_optimum_at_mass, mass_optimum
from energy.presets.blades import tmotor28_stations

RTOL = 1e-9
FIELDS = [f.name for f in dataclasses.fields(optimum_at_mass(PRESETS["octo-16"], 12.0))]


def _inline_drone(avionics_w: float, payload_kg: float, rotors: int = 6) -> Drone:
    """A hexacopter written out here (not a preset), with avionics power."""
    radius = 0.2
    hub, stations = tmotor28_stations(radius)
    return Drone(
        name="inline hexa",
        empty_mass_kg=5.0,
        max_payload_kg=payload_kg,
        rotor_count=rotors,
        blades_per_rotor=2,
        rotor_radius_m=radius,
        root_cutout_m=hub,
        blade_stations=stations,
        lift_slope_per_rad=5.7,
        zero_lift_angle_deg=-2.0,
        blade_drag_coefficient=0.02,
        body_drag_coefficient_kg_per_m=0.03 * 5.0 ** (2 / 3),
        battery_energy_wh=400.0,
        avionics_power_w=avionics_w,
        max_pitch_deg=80.0,
    )


DRONES = {
    **PRESETS,
    "octo-16, 300 W": PRESETS["octo-16"].model_copy(update={"avionics_power_w": 300.0}),
    "m100, 2 W": PRESETS["m100"].model_copy(update={"avionics_power_w": 2.0}),
    "inline hexa, 40 W": _inline_drone(40.0, 4.0),
    "inline hexa, 150 W, heavy": _inline_drone(150.0, 12.0),
    "inline quad, 15 W": _inline_drone(15.0, 2.5, rotors=4),
}


def _assert_same(fast, exact) -> None:
    for name in FIELDS:
        a, b = getattr(fast, name), getattr(exact, name)
        assert isinstance(a, float) and math.isfinite(a), name
        assert a == pytest.approx(b, rel=RTOL), name


def _masses(drone: Drone, count: int) -> np.ndarray:
    """Masses across the drone's range, its ends included, that the reference can fly
    (the heavy end of a preset may be beyond its rotor-speed limit)."""
    masses = np.linspace(drone.empty_mass_kg, drone.max_total_mass_kg, count)
    return np.array([m for m in masses if _exact_optimum_or_none(drone, float(m)) is not None])


def _exact_optimum_or_none(drone: Drone, mass: float):
    try:
        return _exact_optimum_at_mass(drone, mass)
    except InfeasibleError:
        return None


@pytest.mark.parametrize("name", list(DRONES))
def test_fast_answer_equals_the_model_at_the_interpolated_pitch(name: str) -> None:
    drone = DRONES[name]
    assert drone.avionics_power_w > 0
    series = mass_optimum(drone).series
    # The fast path must actually be taken, else this test compares the fallback to itself.
    assert series is not None
    assert series.max_relative_error <= STATE_RTOL
    masses = _masses(drone, 97)
    assert masses.size >= 20
    for m in masses:
        _assert_same(optimum_at_mass(drone, float(m)), _exact_optimum_at_mass(drone, float(m)))


@pytest.mark.parametrize("name", ["m100", "inline hexa, 40 W"])
def test_fast_answer_is_the_model_at_its_own_pitch(name: str) -> None:
    """Independently of the fallback: power, speed, rotor speed, induced velocity and thrust
    are those of ``flight_state`` at the answer's pitch, and EPM = P / V."""
    drone = DRONES[name]
    for m in np.linspace(drone.empty_mass_kg, drone.max_total_mass_kg, 13):
        fast = optimum_at_mass(drone, float(m))
        state = flight_state(drone, float(m), fast.pitch_rad)
        assert fast.power_w == pytest.approx(float(state.power_w), rel=RTOL)
        assert fast.speed_mps == pytest.approx(float(state.speed_mps), rel=RTOL)
        assert fast.rotor_speed_radps == pytest.approx(float(state.rotor_speed_radps), rel=RTOL)
        assert fast.induced_velocity_mps == pytest.approx(
            float(state.induced_velocity_mps), rel=RTOL
        )
        assert fast.thrust_per_rotor_n == pytest.approx(float(state.thrust_per_rotor_n), rel=RTOL)
        assert fast.epm_j_per_m == pytest.approx(fast.power_w / fast.speed_mps, rel=1e-12)
        assert fast.c_j_per_m_per_kg == pytest.approx(fast.epm_j_per_m / m, rel=1e-12)


@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(realistic_drones(), st.floats(1.0, 300.0))
def test_fast_answer_on_realistic_drones(drone: Drone, avionics_w: float) -> None:
    drone = drone.model_copy(update={"avionics_power_w": avionics_w})
    try:
        optimum_at_mass(drone, drone.empty_mass_kg)
    except InfeasibleError:
        return  # e.g. the light end's optimum beyond the 80° pitch limit: not this test
    assert mass_optimum(drone).series is not None
    for m in np.linspace(drone.empty_mass_kg, drone.max_total_mass_kg, 9):
        exact = _exact_optimum_or_none(drone, float(m))
        if exact is None:
            with pytest.raises(InfeasibleError):
                optimum_at_mass(drone, float(m))
            continue
        _assert_same(optimum_at_mass(drone, float(m)), exact)


def _raised(drone: Drone, mass: float, solve) -> InfeasibleError:
    with pytest.raises(InfeasibleError) as info:
        solve(drone, mass)
    return info.value


def _limited(field: str) -> tuple[Drone, float, float]:
    """A drone whose ``field`` limit lies between its light and heavy optima, with a mass
    over the limit and one within it."""
    if field == "max_pitch_deg":
        drone = DRONES["octo-16, 300 W"]
        light, heavy = optimum_at_mass(drone, 10.0), optimum_at_mass(drone, 18.0)
        limit = 0.5 * (light.pitch_deg + heavy.pitch_deg)  # the light optimum is steeper
        return drone.model_copy(update={field: limit}), 10.0, 18.0
    # The cruise rotor-speed margin: max_rotor_speed_radps set so that the margin's rotor
    # speed (fraction × maximum) lies between the light and heavy optima.
    drone = PRESETS["alta8"]
    light = optimum_at_mass(drone, drone.empty_mass_kg)
    heavy = optimum_at_mass(drone.model_copy(update={"max_rotor_speed_radps": None}), 15.0)
    limit = 0.5 * (light.rotor_speed_radps + heavy.rotor_speed_radps)
    top = limit / drone.max_cruise_rotor_speed_fraction
    return drone.model_copy(update={"max_rotor_speed_radps": top}), 15.0, drone.empty_mass_kg


@pytest.mark.parametrize("field", ["max_pitch_deg", "max_cruise_rotor_speed_fraction"])
def test_limits_raise_as_before(field: str) -> None:
    limited, over, within = _limited(field)
    assert mass_optimum(limited).series is not None
    fast, exact = (_raised(limited, over, f) for f in (optimum_at_mass, _exact_optimum_at_mass))
    assert fast.field == exact.field == field
    assert str(fast) == str(exact)
    _assert_same(optimum_at_mass(limited, within), _exact_optimum_at_mass(limited, within))


@pytest.mark.parametrize("mass", [0.0, -1.0, math.nan, math.inf])
def test_bad_mass_still_names_the_payload(mass: float) -> None:
    assert _raised(PRESETS["m100"], mass, optimum_at_mass).field == "payload_kg"


def test_outside_the_range_and_without_a_range_fall_back_to_the_exact_answer() -> None:
    drone = DRONES["octo-16, 300 W"]
    for m in (0.9 * drone.empty_mass_kg, 1.05 * drone.max_total_mass_kg):
        _assert_same(optimum_at_mass(drone, m), _exact_optimum_at_mass(drone, m))
    fixed = drone.model_copy(update={"max_payload_kg": 0.0})
    assert mass_optimum(fixed).series is None
    _assert_same(optimum_at_mass(fixed, 10.0), _exact_optimum_at_mass(fixed, 10.0))

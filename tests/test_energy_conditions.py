"""Avionics power, wind, climb, descent and hover against independent references.

The references here minimise by brute force (a dense grid, then scipy's bounded scalar
minimiser on airspeed or ground speed), written independently of the energy core's
pitch-space solvers; only the level-flight model itself (power at a pitch) is shared.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from drone_strategies import realistic_drones
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy.optimize import minimize_scalar

from app.schemas.energy import CurveRequest, MissionRequest, OptimumRequest, RangeRequest
from app.services import energy as services
from energy import (
    PRESETS,
    CruiseTable,
    FlightConditions,
    InfeasibleError,
    Wind,
    cruise_in_wind,
    flight_state,
    hover_power_w,
    max_range,
    mission_energy,
    optimum_at_mass,
    solve_optimum,
    vertical_power_w,
)
from energy.constants import STANDARD_GRAVITY_MPS2
from energy.mass_optimum import PITCH_ATOL_RAD, mass_optimum
from energy.vertical import hover_induced_velocity_mps

SETTINGS = settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])


def paper(drone):
    return drone.model_copy(update={"avionics_power_w": 0.0})


def level_power_w(drone, mass, airspeed):
    """Electrical power of level flight at ``airspeed`` (scalar or array), through the
    model's state at the pitch of level flight."""
    v = np.asarray(airspeed, float)
    pitch = np.arctan(drone.body_drag_coefficient_kg_per_m * v**2 / (mass * 9.80665))
    state = flight_state(drone, mass, pitch)
    assert np.all(state.feasible)
    return state.power_w if v.ndim else float(state.power_w)


def tilted_vertical_power_w(drone, mass, climb_mps, wind_mps):
    """Power of a vertical segment over a ground point in wind, written out independently:
    the disk tilted into the wind to balance the body drag at airspeed = wind speed, the
    momentum equation solved by Brent's method, then the blade-element rotor."""
    from scipy.optimize import brentq

    from energy.flight_state import rotor_state

    weight = mass * 9.80665
    drag = drone.body_drag_coefficient_kg_per_m * wind_mps**2
    tilt = math.atan2(drag, weight)
    thrust = math.hypot(weight, drag) / drone.rotor_count
    vx = wind_mps * math.cos(tilt) - climb_mps * math.sin(tilt)
    vz = wind_mps * math.sin(tilt) + climb_mps * math.cos(tilt)
    area = math.pi * drone.rotor_radius_m**2
    tn = thrust / (2 * drone.air_density_kg_per_m3 * area)
    vi = brentq(lambda v: v * math.hypot(vx, vz + v) - tn, 1e-9, 100.0, xtol=1e-14)
    _, _, shaft, ok = rotor_state(drone, np.asarray(thrust), np.asarray(vx), np.asarray(vz),
                                  np.asarray(vi))
    assert ok
    return max(float(shaft), 0.0) / drone.drivetrain_efficiency + drone.avionics_power_w


def brute_force_optimum(drone, mass):
    """(speed, epm, power, pitch) minimising P(V)/V: grid over airspeed, then Brent."""
    weight = mass * 9.80665
    top = math.sqrt(weight * math.tan(math.radians(80)) / drone.body_drag_coefficient_kg_per_m)
    grid = np.linspace(0.2, top, 4000)
    epm = level_power_w(drone, mass, grid) / grid
    i = int(np.argmin(epm))
    res = minimize_scalar(
        lambda v: level_power_w(drone, mass, v) / v,
        bounds=(grid[max(i - 1, 0)], grid[min(i + 1, grid.size - 1)]),
        method="bounded",
        options={"xatol": 1e-10},
    )
    v = float(res.x)
    pitch = math.atan(drone.body_drag_coefficient_kg_per_m * v**2 / (mass * 9.80665))
    return v, float(res.fun), level_power_w(drone, mass, v), pitch


def brute_force_wind(drone, mass, track_deg, wind):
    """(ground speed, epm per ground metre) minimising P(|V_g t − w|)/V_g over V_g."""
    east, north = wind.velocity_en_mps
    t = np.array([math.sin(math.radians(track_deg)), math.cos(math.radians(track_deg))])

    def epm(vg):
        air = np.multiply.outer(vg, t) - np.array([east, north])
        return level_power_w(drone, mass, np.hypot(air[..., 0], air[..., 1])) / vg

    grid = np.linspace(0.2, 40.0, 2000)
    values = epm(grid)
    i = int(np.argmin(values))
    res = minimize_scalar(
        epm, bounds=(grid[max(i - 1, 0)], grid[i + 1]), method="bounded", options={"xatol": 1e-10}
    )
    return float(res.x), float(res.fun)


# -- avionics power --------------------------------------------------------------------


@SETTINGS
@given(realistic_drones(), st.floats(5.0, 300.0), st.floats(0.0, 1.0))
def test_avionics_optimum_matches_brute_force_on_unseen_drones(drone, avionics_w, share):
    drone = drone.model_copy(update={"avionics_power_w": avionics_w})
    mass = drone.empty_mass_kg + share * drone.max_payload_kg
    state = optimum_at_mass(drone, mass)
    speed, epm, power, pitch = brute_force_optimum(drone, mass)
    assert state.epm_j_per_m == pytest.approx(epm, rel=1e-5)
    assert state.power_w == pytest.approx(power, rel=1e-5)
    assert state.speed_mps == pytest.approx(speed, rel=1e-3)
    assert state.pitch_rad == pytest.approx(pitch, rel=1e-3)
    assert state.c_j_per_m_per_kg == pytest.approx(state.epm_j_per_m / mass, rel=1e-12)


@SETTINGS
@given(realistic_drones(), st.floats(5.0, 300.0))
def test_avionics_interpolant_meets_its_stated_accuracy(drone, avionics_w):
    """Θ*(m) from the interpolant against a fresh exact solve at masses between the nodes."""
    from energy import optimal_pitch_rad

    drone = drone.model_copy(update={"avionics_power_w": avionics_w})
    table = mass_optimum(drone)
    assert table.coefficients is not None
    assert table.max_pitch_error_rad <= PITCH_ATOL_RAD
    for mass in np.linspace(drone.empty_mass_kg, drone.max_total_mass_kg, 7):
        exact = optimal_pitch_rad(drone, float(mass))  # Brent on dEPM/dΘ, to 1e-12 rad
        assert float(table.pitch_rad(mass)) == pytest.approx(exact, rel=1e-9, abs=2e-12)


def test_avionics_power_breaks_the_scaling_law():
    drone = PRESETS["octo-16"].model_copy(update={"avionics_power_w": 60.0})
    light, heavy = optimum_at_mass(drone, 10.0), optimum_at_mass(drone, 18.0)
    # The fixed draw weighs more on the lighter drone: it flies at a steeper pitch, and
    # its EPM per kilogram is higher.
    assert light.pitch_rad > heavy.pitch_rad + 1e-4
    assert light.c_j_per_m_per_kg > heavy.c_j_per_m_per_kg * (1 + 1e-4)
    # ... and still at the paper's pitch only as the mass grows without bound.
    assert heavy.pitch_rad > solve_optimum(paper(drone)).pitch_rad


# -- paper mode ------------------------------------------------------------------------


@pytest.mark.parametrize("preset", sorted(PRESETS))
def test_paper_mode_is_exactly_the_scaling_law_on_every_preset(preset):
    drone = paper(PRESETS[preset])
    opt = solve_optimum(drone)
    for payload in (0.0, 0.5 * drone.max_payload_kg, drone.max_payload_kg):
        mass = drone.empty_mass_kg + payload
        state = optimum_at_mass(drone, mass)
        assert state == opt.at_mass(mass)
        calm = cruise_in_wind(drone, mass, 123.0, Wind())
        assert float(calm.epm_j_per_m) == pytest.approx(opt.c_j_per_m_per_kg * mass, rel=1e-15)
        # The energy endpoints without conditions: Eqs. 32-34.
        body = {"drone": drone, "payload_kg": payload}
        out = services.optimum(OptimumRequest(**body))
        assert out.epm_j_per_m == pytest.approx(opt.c_j_per_m_per_kg * mass, rel=1e-15)
        assert out.speed_mps == pytest.approx(opt.speed_mps(mass), rel=1e-15)
        assert out.pitch_deg == pytest.approx(opt.pitch_deg, rel=1e-15)
        reach = services.range_(RangeRequest(**body))
        usable = drone.usable_energy_j
        assert reach.range_m == pytest.approx(usable / (opt.c_j_per_m_per_kg * mass), rel=1e-15)
        trip = services.mission(MissionRequest(**body, distance_m=7000.0))
        assert trip.energy_j == pytest.approx(opt.c_j_per_m_per_kg * mass * 7000.0, rel=1e-15)
        assert trip.flight_time_s == pytest.approx(7000.0 / opt.speed_mps(mass), rel=1e-15)
        assert trip.energy_breakdown_j.cruise == trip.energy_j
        assert trip.ground_speed_mps == trip.airspeed_mps == trip.speed_mps
        # A CruiseTable in calm air is the scaling law too.
        table = CruiseTable(drone, Wind())
        assert float(table.epm_j_per_m(mass, 45.0)) == pytest.approx(
            opt.c_j_per_m_per_kg * mass, rel=1e-15
        )


# -- wind ------------------------------------------------------------------------------


@pytest.mark.parametrize("preset", sorted(PRESETS))
@pytest.mark.parametrize("track_deg", [0.0, 60.0, 90.0, 150.0, 270.0])
def test_cruise_in_wind_matches_brute_force(preset, track_deg):
    drone = PRESETS[preset]
    wind = Wind(6.0, 250.0)
    mass = drone.empty_mass_kg + 0.5 * drone.max_payload_kg
    r = cruise_in_wind(drone, mass, track_deg, wind)
    vg, epm = brute_force_wind(drone, mass, track_deg, wind)
    assert float(r.epm_j_per_m) == pytest.approx(epm, rel=1e-7)
    assert float(r.ground_speed_mps) == pytest.approx(vg, rel=1e-4)
    # The wind triangle closes: air velocity = ground velocity − wind, at the heading.
    h = math.radians(float(r.heading_deg))
    t = math.radians(track_deg)
    east, north = wind.velocity_en_mps
    va, vg = float(r.airspeed_mps), float(r.ground_speed_mps)
    assert va * math.sin(h) == pytest.approx(vg * math.sin(t) - east, abs=1e-9)
    assert va * math.cos(h) == pytest.approx(vg * math.cos(t) - north, abs=1e-9)
    assert float(r.power_w) == pytest.approx(level_power_w(drone, mass, va), rel=1e-12)


@SETTINGS
@given(realistic_drones(), st.floats(5.0, 200.0), st.floats(0.5, 8.0), st.floats(0, 360))
def test_missions_in_wind_match_an_independent_reference(drone, avionics_w, wind_mps, track):
    drone = drone.model_copy(update={"avionics_power_w": avionics_w, "max_pitch_deg": 60.0})
    wind = Wind(wind_mps, 200.0)
    conditions = FlightConditions(wind=wind, cruise_altitude_m=50.0)
    payload = 0.3 * drone.max_payload_kg
    mass = drone.empty_mass_kg + payload
    trip = mission_energy(drone, payload, 4000.0, conditions, track)
    _, epm = brute_force_wind(drone, mass, track, wind)
    # Climb and descent in wind: the tilted rotor at airspeed = wind speed (issue 19).
    up = tilted_vertical_power_w(drone, mass, 3.0, wind_mps)
    down = tilted_vertical_power_w(drone, mass, -2.0, wind_mps)
    reference = epm * 4000.0 + up * 50.0 / 3.0 + down * 50.0 / 2.0
    assert trip.energy_j == pytest.approx(reference, rel=1e-5)
    assert sum(trip.energy_breakdown_j.values()) == pytest.approx(trip.energy_j, rel=1e-12)


@pytest.mark.parametrize("preset", ["m100", "octo-16"])
def test_hover_in_wind_is_level_flight_at_the_wind_speed(preset):
    from energy.vertical import segment_power_w

    drone = PRESETS[preset]
    mass = drone.empty_mass_kg + 0.5 * drone.max_payload_kg
    for w in (0.5, 4.0, 9.0):
        hover = float(segment_power_w(drone, mass, 0.0, w))
        assert hover == pytest.approx(level_power_w(drone, mass, w), rel=1e-12)
        assert hover == pytest.approx(tilted_vertical_power_w(drone, mass, 0.0, w), rel=1e-9)
        for rate in (2.0, -1.5):
            assert float(segment_power_w(drone, mass, rate, w)) == pytest.approx(
                tilted_vertical_power_w(drone, mass, rate, w), rel=1e-9
            )
    # Calm air: the axial model, bit for bit (paper mode and old answers unchanged).
    assert float(segment_power_w(drone, mass, -1.0, 0.0)) == float(
        vertical_power_w(drone, mass, -1.0)
    )


def test_vertical_limits_name_the_field():
    from energy.vertical import segment_power_w

    drone = PRESETS["m100"]
    mass = drone.empty_mass_kg
    vh = float(hover_induced_velocity_mps(drone, mass))
    cases = [
        (drone.max_climb_rate_mps * 1.01, 0.0, "max_climb_rate_mps"),
        (-drone.max_descent_rate_mps * 1.01, 0.0, "max_descent_rate_mps"),
        (-drone.max_descent_rate_mps * 1.01, 5.0, "max_descent_rate_mps"),
        (-0.5 * vh, 0.0, "conditions.descent_rate_mps"),  # the vortex ring's edge is refused
    ]
    for rate, wind, field in cases:
        with pytest.raises(InfeasibleError) as info:
            segment_power_w(drone, mass, rate, wind)
        assert info.value.field == field
    segment_power_w(drone, mass, -0.49 * vh, 0.0)  # just outside the band: answered
    segment_power_w(drone, mass, -0.5 * vh, 3.0)  # with forward airspeed: no vortex ring
    lifted = drone.model_copy(update={"max_descent_rate_mps": 100.0})
    segment_power_w(lifted, mass, -1.51 * vh, 0.0)  # the turbulent-wake state beyond it
    # Holding position in a wind that needs more tilt than max_pitch_deg is refused.
    tilt_limit_wind = math.sqrt(
        mass * 9.80665 * math.tan(drone.max_pitch_rad) / drone.body_drag_coefficient_kg_per_m
    )
    segment_power_w(drone.model_copy(update={"max_cruise_rotor_speed_fraction": 1.0,
                                             "max_rotor_speed_radps": 5000.0}),
                    mass, 0.0, 0.99 * tilt_limit_wind)
    with pytest.raises(InfeasibleError) as info:
        segment_power_w(drone, mass, 0.0, 1.01 * tilt_limit_wind)
    assert info.value.field == "max_pitch_deg"


@pytest.mark.parametrize("heading", [0.0, 360.0, 360.0 - 1e-13, 180.0])
@pytest.mark.parametrize("wind_from", [0.0, 1e-13, 360.0 - 1e-13, 90.0])
def test_air_heading_never_reads_360(heading, wind_from):
    """Issue 19: headings are normalised to [0, 360); a tiny negative angle mod 360 rounds to
    360.0, which the answer must never read."""
    from energy.wind import normalise_deg

    assert float(normalise_deg(-1e-15)) == 0.0 and float(normalise_deg(-1e-300)) == 0.0
    assert float(normalise_deg(359.5)) == 359.5 and float(normalise_deg(-90.0)) == 270.0
    body = {"drone": "octo-16", "payload_kg": 1.0, "heading_deg": heading}
    calm = services.optimum(OptimumRequest(**body))
    windy = services.optimum(
        OptimumRequest(**body, conditions={"wind": {"speed_mps": 3.0, "from_deg": wind_from}})
    )
    for out in (calm, windy):
        assert 0.0 <= out.air_heading_deg < 360.0


def test_calm_air_is_the_optimum_exactly():
    drone = PRESETS["alta8"]
    masses = np.array([6.2, 9.0, 15.3])
    r = cruise_in_wind(drone, masses, 33.0, Wind(0.0, 90.0))
    for i, m in enumerate(masses):
        s = optimum_at_mass(drone, float(m))
        assert r.epm_j_per_m[i] == s.epm_j_per_m and r.ground_speed_mps[i] == s.speed_mps
        assert r.airspeed_mps[i] == s.speed_mps and r.pitch_rad[i] == s.pitch_rad
        assert r.heading_deg[i] == 33.0


def test_wind_costs_are_asymmetric_and_mirror_symmetric():
    drone = PRESETS["octo-16"]
    wind = Wind(6.0, 0.0)  # from the north
    r = cruise_in_wind(drone, 14.0, np.array([0.0, 180.0, 45.0, 315.0, 90.0]), wind)
    head, tail, right, left, cross = r.epm_j_per_m
    calm = optimum_at_mass(drone, 14.0).epm_j_per_m
    assert head > cross > tail
    assert head > calm > tail
    assert right == pytest.approx(left, rel=1e-12)  # mirror image about the wind axis
    # Into the wind the drone flies faster through the air, downwind slower.
    assert r.airspeed_mps[0] > optimum_at_mass(drone, 14.0).speed_mps > r.airspeed_mps[1]


def test_a_wind_the_drone_cannot_beat_is_refused_naming_the_wind():
    drone = PRESETS["m100"]
    with pytest.raises(InfeasibleError) as info:
        cruise_in_wind(drone, 4.0, 0.0, Wind(40.0, 0.0))
    assert info.value.field == "conditions.wind.speed_mps"


def test_strong_headwind_is_flown_at_the_limit():
    drone = PRESETS["m100"].model_copy(update={"max_rotor_speed_radps": None})
    r = cruise_in_wind(drone, 4.0, 0.0, Wind(14.0, 0.0))
    assert bool(r.at_limit)
    assert float(r.pitch_rad) == pytest.approx(drone.max_pitch_rad, abs=1e-12)
    assert float(r.ground_speed_mps) > 0


def test_range_in_wind_spends_the_usable_energy():
    drone = PRESETS["octo-16"]
    conditions = FlightConditions(wind=Wind(5.0, 90.0), cruise_altitude_m=80.0)
    reach = max_range(drone, 2.0, conditions, track_deg=90.0)  # into the wind from the east
    trip = mission_energy(drone, 2.0, reach.range_m, conditions, track_deg=90.0)
    assert trip.energy_j == pytest.approx(drone.usable_energy_j, rel=1e-12)
    assert reach.range_m < max_range(drone, 2.0, conditions, track_deg=270.0).range_m


# -- table -----------------------------------------------------------------------------


@pytest.mark.parametrize("preset", sorted(PRESETS))
@pytest.mark.parametrize("avionics_w", [0.0, 50.0])
@pytest.mark.parametrize("wind_mps", [3.0, 6.0, 9.0])
def test_cruise_table_meets_its_stated_accuracy(preset, avionics_w, wind_mps):
    drone = PRESETS[preset].model_copy(update={"avionics_power_w": avionics_w})
    wind = Wind(wind_mps, 250.0)
    table = CruiseTable(drone, wind)
    rng = np.random.default_rng(7)
    mass = rng.uniform(drone.empty_mass_kg, drone.max_total_mass_kg, 200)
    track = rng.uniform(0.0, 360.0, 200)
    exact = cruise_in_wind(drone, mass, track, wind)
    got = table.cruise(mass, track)
    assert np.max(np.abs(got["epm_j_per_m"] / exact.epm_j_per_m - 1)) <= 1e-9
    assert np.max(np.abs(got["ground_speed_mps"] / exact.ground_speed_mps - 1)) <= 1e-9
    assert np.max(np.abs(got["airspeed_mps"] / exact.airspeed_mps - 1)) <= 1e-9
    diff = (got["heading_deg"] - exact.heading_deg + 180.0) % 360.0 - 180.0
    assert np.max(np.abs(diff)) <= 1e-7


# -- vertical flight -------------------------------------------------------------------


@pytest.mark.parametrize("preset", sorted(PRESETS))
def test_climb_costs_more_than_hover_which_costs_more_than_descent(preset):
    drone = PRESETS[preset]
    for mass in (drone.empty_mass_kg, drone.max_total_mass_kg):
        # The fast descent stays below the vortex-ring band (0.5 v_h), which is refused.
        fast_rate = min(
            0.45 * float(hover_induced_velocity_mps(drone, mass)), drone.max_descent_rate_mps
        )
        climb, hover, slow, fast = vertical_power_w(drone, mass, [3.0, 0.0, -1.0, -fast_rate])
        assert climb > hover > slow > fast > drone.avionics_power_w
        assert hover == float(hover_power_w(drone, mass))


@pytest.mark.parametrize("preset", sorted(PRESETS))
def test_hover_and_climb_follow_momentum_theory(preset):
    drone = PRESETS[preset]
    mass = drone.empty_mass_kg
    thrust = mass * STANDARD_GRAVITY_MPS2 / drone.rotor_count
    vh = float(hover_induced_velocity_mps(drone, mass))
    area = math.pi * drone.rotor_radius_m**2
    assert thrust == pytest.approx(2 * drone.air_density_kg_per_m3 * area * vh**2)
    eta, avionics = drone.drivetrain_efficiency, drone.avionics_power_w
    shaft = (float(hover_power_w(drone, mass)) - avionics) * eta
    ideal = thrust * vh * drone.rotor_count
    assert 0.4 < ideal / shaft < 1.0  # a figure of merit
    # Climb at V_c needs at least the ideal climb power T (V_c + v_i) more than hover's ideal.
    climb = (float(vertical_power_w(drone, mass, 4.0)) - avionics) * eta
    vi = -2.0 + math.sqrt(4.0 + vh**2)
    assert climb - shaft > thrust * drone.rotor_count * (4.0 + vi - vh) * 0.9


def test_descent_joins_hover_continuously():
    drone = PRESETS["octo-16"]
    hover = float(hover_power_w(drone, 14.0))
    near = float(vertical_power_w(drone, 14.0, -1e-7))
    assert near == pytest.approx(hover, rel=1e-6)


def test_descent_beyond_the_model_is_refused():
    # The descent-rate limit lifted, so that the model's own validity is what refuses.
    drone = PRESETS["octo-16"].model_copy(update={"max_descent_rate_mps": 100.0})
    vh = float(hover_induced_velocity_mps(drone, drone.empty_mass_kg))
    vertical_power_w(drone, drone.empty_mass_kg, -1.99 * vh)  # inside: answered
    with pytest.raises(InfeasibleError) as info:
        vertical_power_w(drone, drone.empty_mass_kg, -2.01 * vh)
    assert info.value.field == "conditions.descent_rate_mps"
    assert "2 v_h" in str(info.value)
    request = MissionRequest(
        drone="octo-16",
        payload_kg=0.0,
        distance_m=1000,
        conditions={"cruise_altitude_m": 30, "descent_rate_mps": min(20.0, 2.5 * vh)},
    )
    with pytest.raises(InfeasibleError) as info:
        services.mission(request)
    assert info.value.field == "max_descent_rate_mps"  # the preset's 3 m/s limit


def test_negative_shaft_power_is_not_recovered():
    drone = PRESETS["m100"].model_copy(update={"max_descent_rate_mps": 100.0})
    vh = float(hover_induced_velocity_mps(drone, drone.empty_mass_kg))
    # Near the windmill brake state the air drives the rotor: only avionics power remains.
    power = float(vertical_power_w(drone, drone.empty_mass_kg, -1.999 * vh))
    assert drone.avionics_power_w <= power < float(hover_power_w(drone, drone.empty_mass_kg))


# -- service ---------------------------------------------------------------------------


def test_mission_with_altitude_climbs_and_descends_and_hovers():
    drone = PRESETS["octo-16"]
    body = {"drone": "octo-16", "payload_kg": 3.0, "distance_m": 5000.0}
    flat = services.mission(MissionRequest(**body))
    high = services.mission(
        MissionRequest(
            **body,
            hover_s=30.0,
            conditions={"cruise_altitude_m": 60.0, "climb_rate_mps": 3.0, "descent_rate_mps": 2.0},
        )
    )
    parts = high.energy_breakdown_j
    assert parts.cruise == pytest.approx(flat.energy_j, rel=1e-12)
    mass = drone.empty_mass_kg + 3.0
    up, hover, down = vertical_power_w(drone, mass, [3.0, 0.0, -2.0])
    assert parts.climb == pytest.approx(up * 20.0, rel=1e-12)
    assert parts.descent == pytest.approx(down * 30.0, rel=1e-12)
    assert parts.hover == pytest.approx(hover * 30.0, rel=1e-12)
    assert high.energy_j == pytest.approx(parts.cruise + parts.climb + parts.descent + parts.hover)
    assert high.flight_time_s == pytest.approx(flat.flight_time_s + 20.0 + 30.0 + 30.0)


def test_optimum_in_wind_reports_ground_and_air():
    out = services.optimum(
        OptimumRequest(
            drone="octo-16",
            payload_kg=2.0,
            heading_deg=90.0,
            conditions={"wind": {"speed_mps": 6.0, "from_deg": 270.0}},
        )
    )
    # A pure tailwind: along the track, 6 m/s faster over the ground than through the air.
    assert out.ground_speed_mps == pytest.approx(out.airspeed_mps + 6.0, rel=1e-12)
    assert out.air_heading_deg == pytest.approx(90.0, abs=1e-9)
    assert out.power_w == pytest.approx(out.epm_j_per_m * out.ground_speed_mps, rel=1e-12)


def test_curve_in_wind_has_its_minimum_at_the_wind_optimum():
    body = {
        "drone": "octo-16",
        "payload_kg": 2.0,
        "heading_deg": 30.0,
        "conditions": {"wind": {"speed_mps": 6.0, "from_deg": 0.0}},
    }
    out = services.curve(CurveRequest(**body, speeds_mps=list(np.linspace(7.0, 20.0, 521))))
    ground_epm = np.array([p.ground_epm_j_per_m for p in out.points])
    speeds = np.array([p.speed_mps for p in out.points])
    assert ground_epm.min() >= out.optimum.epm_j_per_m * (1 - 1e-12)
    assert abs(speeds[np.argmin(ground_epm)] - out.optimum.speed_mps) <= speeds[1] - speeds[0]
    for p in out.points:
        assert p.power_w == pytest.approx(p.ground_epm_j_per_m * p.ground_speed_mps, rel=1e-12)
    with pytest.raises(InfeasibleError) as info:
        services.curve(CurveRequest(**body, speeds_mps=[12.0, 4.0]))
    assert info.value.field == "speeds_mps.1"  # 4 m/s makes no headway into 6 m/s


def test_pitch_limit_with_avionics_is_checked_per_mass():
    drone = PRESETS["octo-16"].model_copy(update={"avionics_power_w": 300.0})
    light, heavy = optimum_at_mass(drone, 10.0), optimum_at_mass(drone, 18.0)
    limited = drone.model_copy(update={"max_pitch_deg": 0.5 * (light.pitch_deg + heavy.pitch_deg)})
    with pytest.raises(InfeasibleError) as info:
        optimum_at_mass(limited, 10.0)  # the light drone's optimum is steeper than allowed
    assert info.value.field == "max_pitch_deg"
    assert optimum_at_mass(limited, 18.0).pitch_rad == pytest.approx(heavy.pitch_rad, rel=1e-12)

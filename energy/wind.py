"""Level cruise along a ground track in a steady wind, and power at any airspeed.

For a straight leg along ground track τ with wind velocity w (east, north), the air velocity
is the ground velocity less the wind: a = V_g t̂ − w. Split w into its along-track part
w_t = w·t̂ (tailwind > 0) and cross-track part w_c; then V_a² = (V_g − w_t)² + w_c² and
V_g = w_t + √(V_a² − w_c²). The drone flies level at airspeed V_a exactly as in still air
(the body drag acts along the air velocity), so its electrical power is P(V_a, m) of the
level-flight model, and the energy per metre of ground is P / V_g. This module minimises
that over V_a — parametrised by the pitch Θ of level flight at V_a — elementwise over mass
and track, within the pitch and rotor-speed limits (a minimum beyond them is flown at the
limit). In calm air the answer is :func:`energy.optimum_at_mass` itself.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from energy.conditions import Wind
from energy.constants import STANDARD_GRAVITY_MPS2
from energy.drone import Drone
from energy.errors import InfeasibleError
from energy.flight_state import flight_state, pitch_for_speed
from energy.mass_optimum import optimum_at_mass
from energy.minimise import Objective, Where, minimise

WIND_FIELD = "conditions.wind.speed_mps"


@dataclass(frozen=True, slots=True)
class WindCruise:
    """The energy-minimising steady cruise along a ground track; arrays of the broadcast
    shape of (mass, track).

    ``epm_j_per_m`` is electrical energy per metre of ground track; ``heading_deg`` is where
    the air velocity (the drone's direction of flight through the air) points, degrees
    clockwise from north; ``at_limit`` marks cruises flown at the pitch or rotor-speed limit
    because the unconstrained optimum lies beyond it (strong headwinds).
    """

    total_mass_kg: np.ndarray
    track_deg: np.ndarray
    airspeed_mps: np.ndarray
    ground_speed_mps: np.ndarray
    heading_deg: np.ndarray
    pitch_rad: np.ndarray
    power_w: np.ndarray
    epm_j_per_m: np.ndarray
    rotor_speed_radps: np.ndarray
    induced_velocity_mps: np.ndarray
    thrust_per_rotor_n: np.ndarray
    at_limit: np.ndarray


def wind_components(track_deg: np.ndarray, wind: Wind) -> tuple[np.ndarray, np.ndarray]:
    """(along-track, cross-track) wind components (m/s); along > 0 is a tailwind, cross > 0
    blows from the track's left to its right."""
    east, north = wind.velocity_en_mps
    tau = np.radians(track_deg)
    s, c = np.sin(tau), np.cos(tau)
    return east * s + north * c, east * c - north * s


def normalise_deg(angle_deg: np.ndarray | float) -> np.ndarray | float:
    """An angle in [0, 360) deg: ``np.mod`` alone returns 360.0 for tiny negative angles
    (−1e-15 mod 360 rounds to 360), which a heading must never read.

    A Python number gives a float: the hot optimum endpoint normalises one heading per
    request, and numpy's array round trip costs several times Python's ``%`` (which floors
    like ``np.mod``, NaN and all)."""
    if isinstance(angle_deg, (float, int)):
        scalar = float(angle_deg) % 360.0
        return 0.0 if scalar >= 360.0 else scalar
    out = np.mod(angle_deg, 360.0)
    return np.where(out >= 360.0, 0.0, out)


def heading_from(
    track_deg: np.ndarray,
    ground_speed_mps: np.ndarray,
    along_mps: np.ndarray,
    cross_mps: np.ndarray,
) -> np.ndarray:
    """Direction of the air velocity V_g t̂ − w (deg from north, in [0, 360))."""
    offset = np.degrees(np.arctan2(-cross_mps, ground_speed_mps - along_mps))
    return normalise_deg(track_deg + offset)


def power_at_airspeed(
    drone: Drone, total_mass_kg: np.ndarray | float, airspeed_mps: np.ndarray | float
) -> np.ndarray:
    """Electrical power (W) of level flight at ``airspeed_mps`` and total mass (broadcast).

    Raises
    ------
    InfeasibleError
        Naming ``airspeed_mps`` where the airspeed needs more pitch than ``max_pitch_deg``
        or the blades cannot make the thrust.
    """
    mass = np.asarray(total_mass_kg, float)
    speed = np.asarray(airspeed_mps, float)
    pitch = pitch_for_speed(drone, mass, speed)
    state = flight_state(drone, mass, pitch)
    if np.any(pitch > drone.max_pitch_rad) or not np.all(state.feasible):
        raise InfeasibleError(
            f"an airspeed needs more than max_pitch_deg {drone.max_pitch_deg:.4g} or more "
            "thrust than the blades make",
            field="airspeed_mps",
        )
    return np.real(state.power_w)


def _ground_objective(drone: Drone) -> Objective:
    limit = drone.cruise_rotor_speed_limit_radps
    weight_per_kg = STANDARD_GRAVITY_MPS2 / drone.body_drag_coefficient_kg_per_m

    def objective(
        theta: np.ndarray, mass: np.ndarray, along: np.ndarray, cross2: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        state = flight_state(drone, mass, theta)
        va2 = mass * weight_per_kg * np.tan(theta)
        with np.errstate(invalid="ignore"):
            ground = along + np.sqrt(va2 - cross2)
        ok = state.feasible & (np.real(va2 - cross2) > 0) & (np.real(ground) > 0)
        if limit is not None:
            ok = ok & (np.real(state.rotor_speed_radps) <= limit)
        return np.where(ok, state.power_w / np.where(ok, ground, 1.0), np.inf), ok

    return objective


def _calm(drone: Drone, mass: np.ndarray, track: np.ndarray) -> WindCruise:
    states = [optimum_at_mass(drone, float(m)) for m in mass.ravel()]

    def field(name: str) -> np.ndarray:
        return np.array([getattr(s, name) for s in states]).reshape(mass.shape)

    speed = field("speed_mps")
    return WindCruise(
        total_mass_kg=mass,
        track_deg=track,
        airspeed_mps=speed,
        ground_speed_mps=speed,
        heading_deg=normalise_deg(track),
        pitch_rad=field("pitch_rad"),
        power_w=field("power_w"),
        epm_j_per_m=field("epm_j_per_m"),
        rotor_speed_radps=field("rotor_speed_radps"),
        induced_velocity_mps=field("induced_velocity_mps"),
        thrust_per_rotor_n=field("thrust_per_rotor_n"),
        at_limit=np.zeros(mass.shape, bool),
    )


def cruise_in_wind(
    drone: Drone,
    total_mass_kg: np.ndarray | float,
    track_deg: np.ndarray | float,
    wind: Wind,
) -> WindCruise:
    """The ground speed minimising energy per ground metre along ``track_deg`` in ``wind``.

    Parameters
    ----------
    drone
        The drone.
    total_mass_kg, track_deg
        Total mass (kg) and ground-track direction (deg clockwise from north), broadcast.
    wind
        The steady wind.

    Returns
    -------
    WindCruise
        Airspeed, ground speed, heading, pitch, power and EPM (per ground metre) at the
        optimum, each of the broadcast shape. In calm air, exactly :func:`optimum_at_mass`.

    Raises
    ------
    InfeasibleError
        ``conditions.wind.speed_mps`` when no airspeed within the pitch and rotor-speed
        limits makes headway along the track; in calm air, as :func:`optimum_at_mass`.
    """
    mass, track = np.broadcast_arrays(
        np.asarray(total_mass_kg, float), np.asarray(track_deg, float)
    )
    if np.any(~np.isfinite(mass) | (mass <= 0)):
        raise InfeasibleError("total mass must be a finite number > 0 kg", field="payload_kg")
    if wind.speed_mps == 0:
        return _calm(drone, mass, track)
    result, flyable = solve_in_wind(drone, mass, track, wind)
    if not np.all(flyable):
        i = np.flatnonzero(~np.ravel(flyable))[0]
        raise no_headway(wind, float(np.ravel(track)[i]), float(np.ravel(mass)[i]))
    return result


def no_headway(wind: Wind, track_deg: float, total_mass_kg: float) -> InfeasibleError:
    """The error for a track the drone cannot fly against ``wind``."""
    return InfeasibleError(
        f"a {wind.speed_mps:.4g} m/s wind from {wind.from_deg:.4g} deg is too strong: along "
        f"track {track_deg:.4g} deg at {total_mass_kg:.6g} kg no airspeed within max_pitch_deg "
        "and max_cruise_rotor_speed_fraction makes headway",
        field=WIND_FIELD,
    )


def solve_in_wind(
    drone: Drone, mass: np.ndarray, track: np.ndarray, wind: Wind
) -> tuple[WindCruise, np.ndarray]:
    """:func:`cruise_in_wind` for a non-calm wind without raising: also returns where the
    track is flyable (elsewhere the fields are placeholders, never to be reported)."""
    along, cross = wind_components(track, wind)
    cross2 = cross**2
    weight = mass * STANDARD_GRAVITY_MPS2
    # The slowest airspeed that makes headway: the crosswind alone in a tailwind, the whole
    # wind speed in a headwind.
    va_min2 = np.where(along >= 0, cross2, along**2 + cross2)
    lower = np.arctan(drone.body_drag_coefficient_kg_per_m * va_min2 / weight)
    with np.errstate(invalid="ignore", over="ignore", divide="ignore"):
        theta, where = minimise(
            _ground_objective(drone), lower, drone.max_pitch_rad, (mass, along, cross2)
        )
    flyable = where != Where.NONE
    theta = np.where(flyable, theta, drone.max_pitch_rad)
    state = flight_state(drone, mass, theta)
    airspeed = np.real(state.speed_mps)
    ground = along + np.sqrt(np.maximum(airspeed**2 - cross2, 0.0))
    power = np.real(state.power_w)
    # Re-evaluated at the solution, the state must still make headway with finite power.
    flyable &= (ground > 0) & np.isfinite(power) & np.isfinite(ground) & state.feasible
    ground = np.where(flyable, ground, 1.0)
    power = np.where(flyable, power, 0.0)
    result = WindCruise(
        total_mass_kg=mass,
        track_deg=track,
        airspeed_mps=airspeed,
        ground_speed_mps=ground,
        heading_deg=heading_from(track, ground, along, cross),
        pitch_rad=theta,
        power_w=power,
        epm_j_per_m=power / ground,
        rotor_speed_radps=np.real(state.rotor_speed_radps),
        induced_velocity_mps=np.real(state.induced_velocity_mps),
        thrust_per_rotor_n=np.real(state.thrust_per_rotor_n),
        at_limit=where == Where.UPPER,
    )
    return result, flyable

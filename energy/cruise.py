"""The paper's Section V: optimal speed, least mission energy, range, and the EPM curve.

Every function takes a payload, checks it against the drone's limits, and answers from the
drone's optimum at that mass (:func:`energy.optimum_at_mass`: the scaling law C·m in paper
mode); only the curve evaluates the full model, once per requested speed.

Range and mission also take :class:`~energy.conditions.FlightConditions` and the ground
track: in wind the cruise is :func:`energy.cruise_in_wind` (energy per metre of ground); with
a cruise altitude the flight climbs to it at the start and descends at the end, vertically at
the given rates (:func:`energy.vertical_power_w`). Without conditions every answer is exactly
what it was before conditions existed.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from energy.conditions import FlightConditions
from energy.constants import J_PER_WH, STANDARD_GRAVITY_MPS2
from energy.drone import Drone
from energy.errors import InfeasibleError
from energy.flight_state import flight_state, pitch_for_speed
from energy.margins import check_total_mass, rotor_speed_fraction, thrust_to_weight
from energy.mass_optimum import optimum_at_mass
from energy.optimum import CruiseState
from energy.vertical import segment_power_w
from energy.wind import WIND_FIELD, cruise_in_wind, normalise_deg, wind_components

MAX_CURVE_POINTS = 2000


@dataclass(frozen=True, slots=True)
class MaxRange:
    """Longest flight on the usable battery energy (Eq. 34), along a track in wind.

    ``speed_mps`` is the airspeed (as before conditions existed), ``ground_speed_mps`` the
    speed over the ground; ``flight_time_s`` includes the climb and descent.
    """

    range_m: float
    speed_mps: float
    flight_time_s: float
    usable_energy_j: float
    ground_speed_mps: float
    airspeed_mps: float
    heading_deg: float  # direction of the air velocity (deg from north)
    rotor_speed_fraction: float | None = None  # of max_rotor_speed_radps, in cruise
    thrust_margin: float | None = None  # thrust at max rotor speed / weight, in hover


@dataclass(frozen=True, slots=True)
class MissionEnergy:
    """Least energy to fly ``distance_m`` at the optimal speed (Eq. 33), in conditions.

    ``energy_breakdown_j`` splits ``energy_j`` into ``cruise``, ``climb``, ``descent`` and
    ``hover``; ``flight_time_s`` includes all four.
    """

    energy_j: float
    energy_wh: float
    speed_mps: float
    flight_time_s: float
    battery_fraction: float  # of the usable energy (battery less the reserve)
    feasible: bool
    ground_speed_mps: float
    airspeed_mps: float
    heading_deg: float
    energy_breakdown_j: dict[str, float]
    rotor_speed_fraction: float | None = None  # of max_rotor_speed_radps, in cruise
    thrust_margin: float | None = None  # thrust at max rotor speed / weight, in hover


@dataclass(frozen=True, slots=True)
class LevelCruise:
    """The energy-minimising level cruise for one mass and track (scalars)."""

    epm_j_per_m: float  # per metre of ground
    ground_speed_mps: float
    airspeed_mps: float
    heading_deg: float
    rotor_speed_radps: float


@dataclass(frozen=True, slots=True)
class VerticalLegs:
    """Climb to and descent from the cruise altitude at one mass: energies (J), times (s)."""

    climb_j: float
    climb_s: float
    descent_j: float
    descent_s: float


@dataclass(frozen=True, slots=True)
class CurvePoint:
    """One point of EPM against airspeed at a fixed mass (the data of Figs. 5-7).

    ``epm_j_per_m`` is per metre of air; in wind, ``ground_speed_mps`` and
    ``ground_epm_j_per_m`` are along the track (both equal the air values in calm air).
    """

    speed_mps: float
    pitch_deg: float
    power_w: float
    epm_j_per_m: float
    ground_speed_mps: float
    ground_epm_j_per_m: float


def check_payload(drone: Drone, payload_kg: float) -> float:
    """Validate ``payload_kg`` against the drone's limits and margins (``max_payload_kg``,
    ``max_takeoff_mass_kg``, ``min_thrust_to_weight``); return the total mass (kg)."""
    if not math.isfinite(payload_kg) or payload_kg < 0:
        raise InfeasibleError(
            f"payload_kg must be a finite number >= 0, got {payload_kg}", field="payload_kg"
        )
    if payload_kg > drone.max_payload_kg:
        raise InfeasibleError(
            f"payload {payload_kg:.6g} kg exceeds max_payload_kg {drone.max_payload_kg:.6g}",
            field="payload_kg",
        )
    mass = drone.empty_mass_kg + payload_kg
    check_total_mass(drone, mass)
    return mass


def optimal_cruise(drone: Drone, payload_kg: float) -> CruiseState:
    """State at the energy-optimal speed for ``payload_kg`` (Eqs. 12, 26-32).

    Raises
    ------
    InfeasibleError
        If the payload exceeds ``max_payload_kg``, the rotors cannot lift the total mass
        within ``max_rotor_speed_radps``, or the optimum breaks ``max_pitch_deg``.
    """
    mass = check_payload(drone, payload_kg)
    return optimum_at_mass(drone, mass)


def level_cruise(
    drone: Drone, total_mass_kg: float, conditions: FlightConditions, track_deg: float
) -> LevelCruise:
    """The energy-minimising cruise at ``total_mass_kg`` along ``track_deg``: the optimum in
    calm air, :func:`energy.cruise_in_wind` in wind."""
    if not math.isfinite(track_deg):
        raise InfeasibleError(f"heading_deg must be finite, got {track_deg}", field="heading_deg")
    if conditions.calm:
        state = optimum_at_mass(drone, total_mass_kg)
        return LevelCruise(
            state.epm_j_per_m,
            state.speed_mps,
            state.speed_mps,
            float(normalise_deg(track_deg)),
            state.rotor_speed_radps,
        )
    r = cruise_in_wind(drone, total_mass_kg, track_deg, conditions.wind)
    return LevelCruise(
        float(r.epm_j_per_m),
        float(r.ground_speed_mps),
        float(r.airspeed_mps),
        float(r.heading_deg),
        float(r.rotor_speed_radps),
    )


def vertical_legs(drone: Drone, total_mass_kg: float, conditions: FlightConditions) -> VerticalLegs:
    """Energy and time of the climb to and the descent from ``cruise_altitude_m``, vertical
    at the conditions' rates (zero without a cruise altitude), in the conditions' wind
    (:func:`energy.vertical.segment_power_w`)."""
    height = conditions.cruise_altitude_m
    if not height:
        return VerticalLegs(0.0, 0.0, 0.0, 0.0)
    up, down = conditions.climb_rate_mps, conditions.descent_rate_mps
    climb_w, descent_w = segment_power_w(
        drone, total_mass_kg, np.array([up, -down]), conditions.wind.speed_mps
    )
    climb_s, descent_s = height / up, height / down
    return VerticalLegs(
        float(climb_w) * climb_s, climb_s, float(descent_w) * descent_s, descent_s
    )


def max_range(
    drone: Drone,
    payload_kg: float,
    conditions: FlightConditions | None = None,
    track_deg: float = 0.0,
) -> MaxRange:
    """Maximum range on the usable battery energy E: L* = E / (C m) in paper mode (Eq. 34).

    In ``conditions``: along ``track_deg`` in the wind, after the climb to and before the
    descent from the cruise altitude, L* = (E − E_climb − E_descent) / EPM_ground.

    Raises
    ------
    InfeasibleError
        As :func:`optimal_cruise` and :func:`energy.cruise_in_wind`;
        ``conditions.cruise_altitude_m`` if the climb and descent alone use up the battery.
    """
    conditions = conditions or FlightConditions()
    mass = check_payload(drone, payload_kg)
    cruise = level_cruise(drone, mass, conditions, track_deg)
    energy = drone.usable_energy_j
    vertical = vertical_legs(drone, mass, conditions)
    left = energy - vertical.climb_j - vertical.descent_j
    if left < 0:
        raise InfeasibleError(
            f"climbing to and descending from {conditions.cruise_altitude_m:.6g} m takes "
            f"{(vertical.climb_j + vertical.descent_j) / J_PER_WH:.4g} Wh, more than the "
            f"usable {energy / J_PER_WH:.4g} Wh: lower cruise_altitude_m",
            field="conditions.cruise_altitude_m",
        )
    range_m = left / cruise.epm_j_per_m
    return MaxRange(
        range_m=range_m,
        speed_mps=cruise.airspeed_mps,
        flight_time_s=range_m / cruise.ground_speed_mps + vertical.climb_s + vertical.descent_s,
        usable_energy_j=energy,
        ground_speed_mps=cruise.ground_speed_mps,
        airspeed_mps=cruise.airspeed_mps,
        heading_deg=cruise.heading_deg,
        rotor_speed_fraction=rotor_speed_fraction(drone, cruise.rotor_speed_radps),
        thrust_margin=thrust_to_weight(drone, mass),
    )


def mission_energy(
    drone: Drone,
    payload_kg: float,
    distance_m: float,
    conditions: FlightConditions | None = None,
    track_deg: float = 0.0,
    hover_s: float = 0.0,
) -> MissionEnergy:
    """Least energy over ``distance_m``: E* = C m L in paper mode (Eq. 33).

    In ``conditions``: the climb to the cruise altitude, the cruise along ``track_deg`` in the
    wind at the energy-minimising ground speed, ``hover_s`` of hovering at the destination
    (at cruise altitude) and the descent, all at the same mass (the payload stays on board).

    ``feasible`` says whether the mission fits in the usable battery energy; an infeasible
    mission is still answered, so a planner sees by how much it is over.
    """
    return path_mission_energy(drone, payload_kg, [(distance_m, track_deg)], conditions, hover_s)


def path_mission_energy(
    drone: Drone,
    payload_kg: float,
    segments: Sequence[tuple[float, float]],
    conditions: FlightConditions | None = None,
    hover_s: float = 0.0,
) -> MissionEnergy:
    """:func:`mission_energy` along a polyline: ``segments`` of ``(length_m, track_deg)``.

    Each segment is cruised on its own track (in wind its own ground speed and energy per
    metre), then one descent at the end. With several segments the answer's ground speed is
    the cruise's length over its time, its airspeed the air distance over that time, its
    heading the first segment's and its rotor speed fraction the largest.
    """
    if not segments:
        raise InfeasibleError("a mission needs at least one segment", field="distance_m")
    for length, _ in segments:
        if not math.isfinite(length) or length < 0:
            raise InfeasibleError(
                f"distance_m must be a finite number >= 0, got {length}", field="distance_m"
            )
    if not math.isfinite(hover_s) or hover_s < 0:
        raise InfeasibleError(f"hover_s must be a finite number >= 0, got {hover_s}", "hover_s")
    conditions = conditions or FlightConditions()
    mass = check_payload(drone, payload_kg)
    cruises = [level_cruise(drone, mass, conditions, track) for _, track in segments]
    vertical = vertical_legs(drone, mass, conditions)
    hover_j = (
        float(segment_power_w(drone, mass, 0.0, conditions.wind.speed_mps)) * hover_s
        if hover_s > 0
        else 0.0
    )
    breakdown = {
        "cruise": sum(c.epm_j_per_m * d for c, (d, _) in zip(cruises, segments, strict=True)),
        "climb": vertical.climb_j,
        "descent": vertical.descent_j,
        "hover": hover_j,
    }
    energy = breakdown["cruise"] + breakdown["climb"] + breakdown["descent"] + breakdown["hover"]
    fraction = energy / drone.usable_energy_j
    times = [d / c.ground_speed_mps for c, (d, _) in zip(cruises, segments, strict=True)]
    time_s = sum(times)
    first = cruises[0]
    ground, air = first.ground_speed_mps, first.airspeed_mps
    if len(segments) > 1 and time_s > 0:
        ground = sum(d for d, _ in segments) / time_s
        air = sum(c.airspeed_mps * t for c, t in zip(cruises, times, strict=True)) / time_s
    if vertical.climb_s or vertical.descent_s or hover_s:
        time_s += vertical.climb_s + vertical.descent_s + hover_s
    fractions = [rotor_speed_fraction(drone, c.rotor_speed_radps) for c in cruises]
    return MissionEnergy(
        energy_j=energy,
        energy_wh=energy / J_PER_WH,
        speed_mps=air,
        flight_time_s=time_s,
        battery_fraction=fraction,
        feasible=fraction <= 1.0,
        ground_speed_mps=ground,
        airspeed_mps=air,
        heading_deg=first.heading_deg,
        energy_breakdown_j=breakdown,
        rotor_speed_fraction=None if fractions[0] is None else max(fractions),
        thrust_margin=thrust_to_weight(drone, mass),
    )


def default_curve_speeds_mps(
    drone: Drone, payload_kg: float, points: int = 60, above_mps: float = 0.0
) -> np.ndarray:
    """Evenly spaced speeds from about 1 m/s up to the fastest the drone may fly level.

    The top speed is the lowest of the pitch limit, the rotor-speed limit and the end of the
    thrust equation's solutions, so every default point can be answered. ``above_mps`` (the
    slowest airspeed that makes headway in a wind) raises the lowest speed above it.
    """
    mass = check_payload(drone, payload_kg)
    weight = mass * STANDARD_GRAVITY_MPS2
    v_pitch = math.sqrt(
        weight * math.tan(drone.max_pitch_rad) / drone.body_drag_coefficient_kg_per_m
    )
    low = min(1.0, 0.5 * v_pitch)
    if above_mps > 0:
        low = max(low, above_mps + 0.01 * (v_pitch - above_mps))
        if not low < v_pitch:
            raise InfeasibleError(
                f"no airspeed within max_pitch_deg makes headway against the wind "
                f"(needs more than {above_mps:.4g} m/s)",
                field=WIND_FIELD,
            )
    probe = np.linspace(low, v_pitch, 512)
    state = flight_state(drone, mass, pitch_for_speed(drone, mass, probe))
    ok = state.feasible.copy()
    if drone.cruise_rotor_speed_limit_radps is not None:
        ok &= np.real(state.rotor_speed_radps) <= drone.cruise_rotor_speed_limit_radps
    if not ok[0]:
        raise InfeasibleError(
            f"the drone cannot fly level at {low:.3g} m/s with payload {payload_kg:.6g} kg "
            "within max_cruise_rotor_speed_fraction",
            field="max_cruise_rotor_speed_fraction",
        )
    bad = np.flatnonzero(~ok)
    top = probe[bad[0] - 1] if bad.size else v_pitch
    return np.linspace(low, top, points)


def epm_curve(
    drone: Drone,
    payload_kg: float,
    speeds_mps: Sequence[float] | None = None,
    conditions: FlightConditions | None = None,
    track_deg: float = 0.0,
) -> list[CurvePoint]:
    """EPM against airspeed at a fixed mass; Θ solved from V(Θ) for each speed.

    Parameters
    ----------
    drone
        The drone.
    payload_kg
        Payload on board (kg).
    speeds_mps
        Airspeeds (m/s), each > 0; default: 60 speeds up to the pitch limit (in wind, from
        just above the slowest airspeed that makes headway along ``track_deg``).
    conditions, track_deg
        The wind (only the wind matters here) and the ground track: each point then also
        gives the ground speed and the energy per metre of ground.

    Raises
    ------
    InfeasibleError
        Naming ``speeds_mps[i]`` if a speed needs more pitch than ``max_pitch_deg``, more
        rotor speed than ``max_rotor_speed_radps``, or more thrust than the blades make, or
        (in wind) makes no headway along the track.
    """
    mass = check_payload(drone, payload_kg)
    conditions = conditions or FlightConditions()
    along, cross = wind_components(np.asarray(float(track_deg)), conditions.wind)
    along, cross = float(along), float(cross)
    headway = abs(cross) if along >= 0 else conditions.wind.speed_mps
    if speeds_mps is None:
        speeds = default_curve_speeds_mps(drone, payload_kg, above_mps=headway)
    else:
        speeds = np.asarray(speeds_mps, dtype=float)
        if speeds.ndim != 1 or not 1 <= speeds.size <= MAX_CURVE_POINTS:
            raise InfeasibleError(
                f"speeds_mps must list 1 to {MAX_CURVE_POINTS} speeds", field="speeds_mps"
            )
    for i, v in enumerate(speeds):
        if not (math.isfinite(v) and v > 0):
            raise InfeasibleError(
                f"speeds_mps[{i}] must be a finite speed > 0 m/s, got {v}", field=f"speeds_mps.{i}"
            )
    pitch = pitch_for_speed(drone, mass, speeds)
    state = flight_state(drone, mass, pitch)
    for i, v in enumerate(speeds):
        if not conditions.calm and not v > headway:
            raise InfeasibleError(
                f"speeds_mps[{i}] = {v:.6g} m/s makes no headway along heading_deg "
                f"{track_deg:.4g} in the wind: the slowest that does is {headway:.4g} m/s",
                field=f"speeds_mps.{i}",
            )
        if pitch[i] > drone.max_pitch_rad:
            raise InfeasibleError(
                f"speeds_mps[{i}] = {v:.6g} m/s needs pitch {math.degrees(pitch[i]):.4g} deg, "
                f"above max_pitch_deg {drone.max_pitch_deg:.4g}",
                field=f"speeds_mps.{i}",
            )
        if not state.feasible[i]:
            raise InfeasibleError(
                f"speeds_mps[{i}] = {v:.6g} m/s: the blades cannot make the thrust needed at "
                f"{mass:.6g} kg",
                field=f"speeds_mps.{i}",
            )
        limit = drone.cruise_rotor_speed_limit_radps
        if limit is not None and state.rotor_speed_radps[i] > limit:
            raise InfeasibleError(
                f"speeds_mps[{i}] = {v:.6g} m/s needs rotor speed "
                f"{state.rotor_speed_radps[i]:.6g} rad/s, above max_cruise_rotor_speed_fraction "
                f"{drone.max_cruise_rotor_speed_fraction:.4g} of max_rotor_speed_radps "
                f"{drone.max_rotor_speed_radps:.6g}",
                field=f"speeds_mps.{i}",
            )
    if not (np.all(np.isfinite(state.epm_j_per_m)) and np.all(np.isfinite(state.power_w))):
        i = int(np.flatnonzero(~np.isfinite(state.epm_j_per_m) | ~np.isfinite(state.power_w))[0])
        raise InfeasibleError(
            f"speeds_mps[{i}] = {speeds[i]:.6g} m/s gives no finite energy per metre; "
            "use speeds of at least a few cm/s",
            field=f"speeds_mps.{i}",
        )
    ground = speeds if conditions.calm else along + np.sqrt(speeds**2 - cross**2)
    return [
        CurvePoint(
            speed_mps=float(v),
            pitch_deg=float(math.degrees(p)),
            power_w=float(pw),
            epm_j_per_m=float(e),
            ground_speed_mps=float(vg),
            ground_epm_j_per_m=float(e) if conditions.calm else float(pw / vg),
        )
        for v, p, pw, e, vg in zip(
            speeds, pitch, state.power_w, state.epm_j_per_m, ground, strict=True
        )
    ]

"""The drone's flying margins: take-off mass, thrust-to-weight and the payload a plan may carry.

A drone flies within more than its physics allows: the manufacturer's maximum take-off mass
(``max_takeoff_mass_kg``), a thrust-to-weight headroom to hold attitude in gusts
(``min_thrust_to_weight``, thrust at ``max_rotor_speed_radps`` in hover over the weight at
the mass flown) and a rotor-speed headroom in steady flight
(``max_cruise_rotor_speed_fraction``, applied where the cruise is solved:
:attr:`energy.drone.Drone.cruise_rotor_speed_limit_radps`). Vertical limits live with the
vertical model (:func:`energy.vertical.check_vertical_rates`).

Hover thrust scales as ω² exactly in this model (at V_c = 0 every velocity of the blade
element, ω r and v_h, scales as √T), so the thrust at the speed limit is
T_max = T_hover(m)·(ω_max / ω_hover(m))² and the thrust-to-weight ratio at mass m is
(ω_max / ω_hover(m))², which falls as 1/m.
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np

from energy.constants import STANDARD_GRAVITY_MPS2
from energy.drone import Drone
from energy.errors import InfeasibleError
from energy.flight_state import rotor_state
from energy.vertical import hover_induced_velocity_mps


@lru_cache(maxsize=256)
def _hover_omega_per_sqrt_kg(drone: Drone) -> float:
    """ω_hover / √m (rad/s per √kg): hover rotor speed scales as √m."""
    m = drone.empty_mass_kg
    thrust = np.asarray(m * STANDARD_GRAVITY_MPS2 / drone.rotor_count)
    vh = hover_induced_velocity_mps(drone, m)
    with np.errstate(over="ignore", invalid="ignore"):
        omega, _, _, feasible = rotor_state(drone, thrust, np.zeros(()), np.zeros(()), vh)
    if not bool(feasible):
        raise InfeasibleError(
            "the blades cannot make the hover thrust at any rotor speed: check the blade "
            "geometry",
            field="blade_stations",
        )
    return float(np.real(omega)) / math.sqrt(m)


def thrust_to_weight(drone: Drone, total_mass_kg: float) -> float | None:
    """Thrust at ``max_rotor_speed_radps`` in hover over the weight at ``total_mass_kg``;
    None when the rotor speed is unlimited."""
    limit = drone.max_rotor_speed_radps
    if limit is None:
        return None
    return (limit / _hover_omega_per_sqrt_kg(drone)) ** 2 / total_mass_kg


def thrust_margin_mass_kg(drone: Drone) -> float | None:
    """Largest total mass with thrust-to-weight at least ``min_thrust_to_weight`` (kg)."""
    limit = drone.max_rotor_speed_radps
    if limit is None:
        return None
    return (limit / _hover_omega_per_sqrt_kg(drone)) ** 2 / drone.min_thrust_to_weight


@lru_cache(maxsize=256)
def thrust_limited_takeoff_mass_kg(drone: Drone) -> float | None:
    """Largest total mass the rotors fly within their margins (kg): the thrust-to-weight
    margin in hover and the cruise rotor-speed margin at the optimal cruise, whichever is
    lower. Reported beside the manufacturer's ``max_takeoff_mass_kg``; None when the rotor
    speed is unlimited."""
    from energy.mass_optimum import max_takeoff_mass_kg as cruise_limited_mass_kg

    thrust = thrust_margin_mass_kg(drone)
    if thrust is None:
        return None
    try:
        cruise = cruise_limited_mass_kg(drone)
    except InfeasibleError:
        cruise = None
    return thrust if cruise is None else min(thrust, cruise)


def payload_capacity_kg(drone: Drone) -> float:
    """The payload a plan may carry (kg): the least of ``max_payload_kg``, MTOW − empty mass
    and the thrust-limited take-off mass − empty mass (never below 0)."""
    caps = [drone.max_payload_kg]
    if drone.max_takeoff_mass_kg is not None:
        caps.append(drone.max_takeoff_mass_kg - drone.empty_mass_kg)
    limited = thrust_limited_takeoff_mass_kg(drone)
    if limited is not None:
        caps.append(limited - drone.empty_mass_kg)
    return max(0.0, min(caps))


def payload_limit_field(drone: Drone) -> str:
    """The drone field whose limit sets :func:`payload_capacity_kg`: ``max_payload_kg``,
    ``max_takeoff_mass_kg``, ``min_thrust_to_weight`` or ``max_cruise_rotor_speed_fraction``."""
    caps = {"max_payload_kg": drone.max_payload_kg}
    if drone.max_takeoff_mass_kg is not None:
        caps["max_takeoff_mass_kg"] = drone.max_takeoff_mass_kg - drone.empty_mass_kg
    thrust = thrust_margin_mass_kg(drone)
    if thrust is not None:
        caps["min_thrust_to_weight"] = thrust - drone.empty_mass_kg
        limited = thrust_limited_takeoff_mass_kg(drone)
        if limited is not None and limited < thrust:
            caps["max_cruise_rotor_speed_fraction"] = limited - drone.empty_mass_kg
    return min(caps, key=caps.__getitem__)


def check_total_mass(drone: Drone, total_mass_kg: float) -> None:
    """Refuse a total mass above the MTOW or below the thrust-to-weight margin.

    Raises
    ------
    InfeasibleError
        ``max_takeoff_mass_kg`` or ``min_thrust_to_weight``, the message naming the margin.
    """
    mtow = drone.max_takeoff_mass_kg
    if mtow is not None and total_mass_kg > mtow * (1 + 1e-12):
        raise InfeasibleError(
            f"total mass {total_mass_kg:.6g} kg (empty {drone.empty_mass_kg:.6g} kg + payload) "
            f"exceeds max_takeoff_mass_kg {mtow:.6g}: carry at most "
            f"{max(0.0, mtow - drone.empty_mass_kg):.6g} kg",
            field="max_takeoff_mass_kg",
        )
    ratio = thrust_to_weight(drone, total_mass_kg)
    if ratio is not None and ratio < drone.min_thrust_to_weight * (1 - 1e-12):
        top = thrust_margin_mass_kg(drone)
        raise InfeasibleError(
            f"at {total_mass_kg:.6g} kg the thrust at max_rotor_speed_radps is {ratio:.4g} times "
            f"the weight, below min_thrust_to_weight {drone.min_thrust_to_weight:.4g}: fly at "
            f"most {top:.6g} kg",
            field="min_thrust_to_weight",
        )


def rotor_speed_fraction(drone: Drone, rotor_speed_radps: float) -> float | None:
    """``rotor_speed_radps`` as a fraction of ``max_rotor_speed_radps`` (None if unlimited)."""
    limit = drone.max_rotor_speed_radps
    return None if limit is None else float(rotor_speed_radps) / limit

"""Axial flight: climb, hover and descent, from the same rotor model as level flight.

The rotor disk is level, the flow through it is axial (v_x = 0, v_z = V_c, the vertical
speed, > 0 climbing) and the thrust of all rotors equals the weight. Vertical body drag is
neglected (an assumption: the level-flight C_BD describes the frontal, not the plan-view area;
at 3 m/s it would add C_BD·V_c² ≈ 0.2-0.7 N to weights of 40-180 N for the presets).

Induced velocity v_i, with v_h = √(T / (2ρA)) the hover value:

- climb and hover (V_c ≥ 0): momentum theory, T = 2ρA v_i (V_c + v_i), i.e.
  v_i = −V_c/2 + √((V_c/2)² + v_h²);
- descent, −2 ≤ V_c/v_h < 0 (vortex-ring and turbulent-wake states, where momentum theory
  has no valid solution): the empirical curve of Leishman, *Principles of Helicopter
  Aerodynamics*, 2nd ed., Cambridge University Press, 2006, §2.14, fitted to flight and
  wind-tunnel data: v_i/v_h = κ + k₁x + k₂x² + k₃x³ + k₄x⁴, x = V_c/v_h, with κ = 1.15,
  k₁ = −1.125, k₂ = −1.372, k₃ = −1.718, k₄ = −0.655. κ is the induced-power factor of the
  measured rotors relative to ideal momentum theory; the blade-element model carries its own
  losses, so droneroute uses the curve's shape relative to hover, v_i = v_h·f(x)/κ, which
  joins momentum theory continuously at hover (x = 0);
- faster descent (x < −2, windmill brake state) is refused with an ``InfeasibleError``
  naming ``conditions.descent_rate_mps``: the curve is not valid there.

Limits (issue 19): a climb faster than the drone's ``max_climb_rate_mps`` or a descent faster
than its ``max_descent_rate_mps`` is refused naming that field. Without forward airspeed a
descent with 0.5 v_h ≤ V_d ≤ 1.5 v_h (V_d = −V_c, v_h at the mass flown) is refused as the
vortex-ring state, naming ``conditions.descent_rate_mps``. The boundary is the band where the
measurements Leishman (2006, §2.14, Fig. 2.22) collects show the induced velocity rough and
unsteady (the onset near V_d/v_h ≈ 0.5, the turbulent-wake state from about 1.5); it is the
conventional band quoted for rotorcraft descent (e.g. Johnson, *Helicopter Theory*, §4.1).
Closed ends: a descent exactly at either edge is refused. With forward airspeed (hover and
vertical segments in wind) the wake is blown clear of the disk and the band does not apply.

Hover and vertical segments in wind (:func:`segment_power_w`): the drone holds its ground
position (or climbs or descends straight over it) with airspeed = the wind speed W, so it
flies the forward-flight rotor model at airspeed W: tilted by Θ = atan(C_BD W² / (m g)) into
the wind, thrust per rotor √((m g)² + (C_BD W²)²) / N, disk inflow v_x = W cos Θ − V_c sin Θ
(in-plane) and v_z = W sin Θ + V_c cos Θ (through the disk), induced velocity from
Glauert's momentum equation T = 2ρA v_i √(v_x² + (v_z + v_i)²) (paper Eq. 6), then the same
blade-element rotor. At V_c = 0 this is exactly level flight at airspeed W
(:func:`energy.flight_state`); with W = 0 the segment is the axial model above, unchanged.

The blade-element rotor (:func:`energy.flight_state.rotor_state`) then gives ω, torque and
shaft power for inflow u_pr = v_i + V_c. Shaft power below zero (the rotor would be driven by
the air) is not recovered: it is clamped at 0, and the avionics power is still drawn.
Electrical power = max(P_shaft, 0) / η + P_av.
"""

from __future__ import annotations

import math

import numpy as np

from energy.constants import STANDARD_GRAVITY_MPS2
from energy.drone import Drone
from energy.errors import InfeasibleError
from energy.flight_state import induced_velocity, rotor_state

DESCENT_FIELD = "conditions.descent_rate_mps"
CLIMB_FIELD = "conditions.climb_rate_mps"

VORTEX_RING_BAND = (0.5, 1.5)
"""Descent rates V_d / v_h (closed interval) refused as the vortex-ring state without
forward airspeed; see the module docstring for the source."""

VORTEX_RING_KAPPA = 1.15
VORTEX_RING_K = (-1.125, -1.372, -1.718, -0.655)
"""Leishman (2006) §2.14: coefficients k₁..k₄ of the empirical descent curve."""
DESCENT_MODEL_MIN_RATIO = -2.0
"""Lowest V_c / v_h the empirical descent curve covers."""


def hover_induced_velocity_mps(drone: Drone, total_mass_kg: np.ndarray | float) -> np.ndarray:
    """v_h = √(T / (2ρA)) per rotor with thrust = weight / N_p (m/s)."""
    thrust = np.asarray(total_mass_kg, float) * STANDARD_GRAVITY_MPS2 / drone.rotor_count
    area = math.pi * drone.rotor_radius_m**2
    return np.sqrt(thrust / (2.0 * drone.air_density_kg_per_m3 * area))


def axial_induced_velocity_mps(
    drone: Drone, total_mass_kg: np.ndarray | float, vertical_speed_mps: np.ndarray | float
) -> np.ndarray:
    """Induced velocity in axial flight (m/s): momentum theory in climb and hover, the
    empirical vortex-ring curve in descent.

    Raises
    ------
    InfeasibleError
        ``conditions.descent_rate_mps`` for a descent faster than 2 v_h.
    """
    vh = hover_induced_velocity_mps(drone, total_mass_kg)
    vc = np.asarray(vertical_speed_mps, float)
    vh, vc = np.broadcast_arrays(vh, vc)
    x = vc / vh
    if np.any(x < DESCENT_MODEL_MIN_RATIO):
        i = int(np.argmin(x))
        raise InfeasibleError(
            f"descent at {-float(np.ravel(vc)[i]):.4g} m/s is {-float(np.ravel(x)[i]):.4g} "
            "times the hover induced velocity; the descent model (Leishman 2006, §2.14) is "
            f"valid up to 2 v_h = {2 * float(np.ravel(vh)[i]):.4g} m/s: descend more slowly",
            field=DESCENT_FIELD,
        )
    climb = -0.5 * vc + np.sqrt(0.25 * vc**2 + vh**2)
    k1, k2, k3, k4 = VORTEX_RING_K
    curve = (VORTEX_RING_KAPPA + x * (k1 + x * (k2 + x * (k3 + x * k4)))) / VORTEX_RING_KAPPA
    return np.where(vc >= 0, climb, vh * curve)


def vertical_power_w(
    drone: Drone, total_mass_kg: np.ndarray | float, vertical_speed_mps: np.ndarray | float
) -> np.ndarray:
    """Electrical power (W) of steady axial flight: climb (> 0), hover (0), descent (< 0).

    Parameters
    ----------
    drone
        The drone.
    total_mass_kg, vertical_speed_mps
        Total mass (kg) and vertical speed (m/s), broadcast.

    Raises
    ------
    InfeasibleError
        ``conditions.descent_rate_mps`` outside the descent model's validity (faster than
        2 v_h); ``conditions.climb_rate_mps`` (climb) or ``max_rotor_speed_radps`` (hover,
        descent) where the rotors cannot make the thrust within their speed limit.
    """
    mass = np.asarray(total_mass_kg, float)
    vc = np.asarray(vertical_speed_mps, float)
    mass, vc = np.broadcast_arrays(mass, vc)
    check_vertical_rates(drone, mass, vc, forward_airspeed_mps=0.0)
    vi = axial_induced_velocity_mps(drone, mass, vc)
    thrust = mass * STANDARD_GRAVITY_MPS2 / drone.rotor_count
    with np.errstate(over="ignore", invalid="ignore"):
        omega, _, shaft, feasible = rotor_state(drone, thrust, np.zeros_like(vc), vc, vi)
    limit = drone.max_rotor_speed_radps
    ok = feasible & np.isfinite(shaft)
    if limit is not None:
        ok &= omega <= limit
    if not np.all(ok):
        i = int(np.flatnonzero(~np.ravel(ok))[0])
        rate = float(np.ravel(vc)[i])
        field = CLIMB_FIELD if rate > 0 else "max_rotor_speed_radps"
        raise InfeasibleError(
            f"at {float(np.ravel(mass)[i]):.6g} kg and vertical speed {rate:.4g} m/s the rotors "
            "cannot make the thrust within max_rotor_speed_radps",
            field=field,
        )
    return np.maximum(shaft, 0.0) / drone.drivetrain_efficiency + drone.avionics_power_w


def hover_power_w(drone: Drone, total_mass_kg: np.ndarray | float) -> np.ndarray:
    """Electrical power (W) of hovering at total mass ``total_mass_kg`` in still air."""
    return vertical_power_w(drone, total_mass_kg, 0.0)


def check_vertical_rates(
    drone: Drone,
    total_mass_kg: np.ndarray | float,
    vertical_speed_mps: np.ndarray | float,
    forward_airspeed_mps: float,
) -> None:
    """Refuse vertical speeds beyond the drone's limits or, without forward airspeed, in the
    vortex-ring band (:data:`VORTEX_RING_BAND`).

    Raises
    ------
    InfeasibleError
        ``max_climb_rate_mps``, ``max_descent_rate_mps`` or ``conditions.descent_rate_mps``
        (vortex ring), the message naming the limit.
    """
    vc = np.ravel(np.asarray(vertical_speed_mps, float))
    if vc.size == 0:
        return
    top, bottom = float(np.max(vc)), float(np.min(vc))
    if top > drone.max_climb_rate_mps:
        raise InfeasibleError(
            f"climb at {top:.4g} m/s is faster than max_climb_rate_mps "
            f"{drone.max_climb_rate_mps:.4g}: climb more slowly",
            field="max_climb_rate_mps",
        )
    if -bottom > drone.max_descent_rate_mps:
        raise InfeasibleError(
            f"descent at {-bottom:.4g} m/s is faster than max_descent_rate_mps "
            f"{drone.max_descent_rate_mps:.4g}: descend more slowly",
            field="max_descent_rate_mps",
        )
    if forward_airspeed_mps > 0 or bottom >= 0:
        return
    vh, rate = np.broadcast_arrays(
        hover_induced_velocity_mps(drone, total_mass_kg), -np.asarray(vertical_speed_mps, float)
    )
    vh, rate = np.ravel(vh), np.ravel(rate)
    lo, hi = VORTEX_RING_BAND
    ring = (rate >= lo * vh) & (rate <= hi * vh)
    if np.any(ring):
        i = int(np.flatnonzero(ring)[0])
        raise InfeasibleError(
            f"descent at {rate[i]:.4g} m/s without forward speed is {rate[i] / vh[i]:.3g} times "
            f"the hover induced velocity v_h = {vh[i]:.4g} m/s, inside the vortex-ring band "
            f"{lo:g}-{hi:g} v_h ({lo * vh[i]:.4g}-{hi * vh[i]:.4g} m/s): descend slower than "
            f"{lo * vh[i]:.4g} m/s",
            field=DESCENT_FIELD,
        )


def _glauert_induced_mps(
    tn: np.ndarray, vx: np.ndarray, vz: np.ndarray
) -> np.ndarray:
    """v_i > 0 with v_i √(v_x² + (v_z + v_i)²) = tn, by bisection (v_z may be negative in a
    descent, where Newton's start of :func:`energy.flight_state.induced_velocity` is not
    safe). The bracket [0, √tn + max(0, −v_z)] holds the root: h(0) = 0 and h at the top
    is at least tn."""
    lo = np.zeros_like(tn)
    hi = np.sqrt(tn) + np.maximum(0.0, -vz)
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        over = mid * np.sqrt(vx**2 + (vz + mid) ** 2) >= tn
        lo, hi = np.where(over, lo, mid), np.where(over, mid, hi)
        if np.all(hi - lo <= 1e-15 * hi):
            break
    return 0.5 * (lo + hi)


def segment_power_w(
    drone: Drone,
    total_mass_kg: np.ndarray | float,
    vertical_speed_mps: np.ndarray | float,
    wind_speed_mps: float = 0.0,
) -> np.ndarray:
    """Electrical power (W) of hover (``vertical_speed_mps`` 0), climb (> 0) or descent (< 0)
    over a fixed ground point in a steady wind of ``wind_speed_mps``.

    The one function the mission endpoint and the routing cost model both price hover and
    vertical segments with. Calm air: :func:`vertical_power_w`, unchanged. In wind: the
    tilted rotor at airspeed = wind speed (module docstring), the forward-flight model.

    Raises
    ------
    InfeasibleError
        As :func:`check_vertical_rates`; ``max_pitch_deg`` where holding position in the wind
        needs more tilt; ``max_cruise_rotor_speed_fraction`` (hover in wind, a
        steady forward-flight state) or ``max_rotor_speed_radps`` (climb, descent) where
        the rotors cannot make the thrust within the limit.
    """
    if not wind_speed_mps > 0:
        return vertical_power_w(drone, total_mass_kg, vertical_speed_mps)
    mass = np.asarray(total_mass_kg, float)
    vc = np.asarray(vertical_speed_mps, float)
    mass, vc = np.broadcast_arrays(mass, vc)
    check_vertical_rates(drone, mass, vc, forward_airspeed_mps=wind_speed_mps)
    weight = mass * STANDARD_GRAVITY_MPS2
    drag = drone.body_drag_coefficient_kg_per_m * wind_speed_mps**2
    theta = np.arctan(drag / weight)
    if np.any(theta > drone.max_pitch_rad):
        light = float(np.min(mass))
        raise InfeasibleError(
            f"holding position in a {wind_speed_mps:.4g} m/s wind at {light:.6g} kg needs a tilt "
            f"of {math.degrees(float(np.max(theta))):.4g} deg, above max_pitch_deg "
            f"{drone.max_pitch_deg:.4g}",
            field="max_pitch_deg",
        )
    # The same expressions as level flight (energy.flight_state) at V_c = 0, so hover in wind
    # is that model to rounding.
    thrust = weight / (drone.rotor_count * np.cos(theta))
    vx = wind_speed_mps * np.cos(theta) - vc * np.sin(theta)
    vz = wind_speed_mps * np.sin(theta) + vc * np.cos(theta)
    area = math.pi * drone.rotor_radius_m**2
    tn = thrust / (2.0 * drone.air_density_kg_per_m3 * area)
    if np.all(vz >= 0):
        vi = np.real(induced_velocity(thrust, vx, vz, area, drone.air_density_kg_per_m3))
    else:
        vi = _glauert_induced_mps(tn, vx, vz)
    with np.errstate(over="ignore", invalid="ignore"):
        omega, _, shaft, feasible = rotor_state(drone, thrust, vx, vz, vi)
    hovering = np.all(vc == 0)
    limit = drone.cruise_rotor_speed_limit_radps if hovering else drone.max_rotor_speed_radps
    ok = feasible & np.isfinite(shaft)
    if limit is not None:
        ok &= np.real(omega) <= limit
    if not np.all(ok):
        i = int(np.flatnonzero(~np.ravel(ok))[0])
        field = "max_cruise_rotor_speed_fraction" if hovering else "max_rotor_speed_radps"
        raise InfeasibleError(
            f"at {float(np.ravel(mass)[i]):.6g} kg, vertical speed {float(np.ravel(vc)[i]):.4g} "
            f"m/s in a {wind_speed_mps:.4g} m/s wind the rotors cannot make the thrust within "
            f"{field}",
            field=field,
        )
    return np.maximum(np.real(shaft), 0.0) / drone.drivetrain_efficiency + drone.avionics_power_w

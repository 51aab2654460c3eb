"""Our model against the literature's simpler ones (paper Eqs. 36-37, Fig. 6 argument).

For one preset and several masses: EPM, EPM/m and EPM/m^1.5 against airspeed for our
model, D'Andrea's (r(V) taken from our model at the empty mass, so both agree exactly at
that mass) and Dorling's (hover power, same rotors); how constant each normalised EPM is
across mass at fixed speeds; and where each model would fly and how far it would get.
"""

from __future__ import annotations

import math

import numpy as np

from energy import Drone, flight_state, get_drone, optimal_pitch_rad, pitch_for_speed
from energy.baselines import DAndreaModel, DorlingModel
from energy.constants import STANDARD_GRAVITY_MPS2

# The paper's Figs. 5-7 are for an octorotor; alta8 is the octocopter preset with the
# widest payload range (6.2 kg empty, up to 9.1 kg payload), so the mass effect is visible.
PRESET_ID = "alta8"
PAYLOAD_FRACTIONS = (0.0, 1 / 3, 2 / 3, 1.0)
FIXED_SPEEDS_MPS = (5.0, 10.0, 15.0)
CURVE_POINTS = 120


def epm_within_limits(
    drone: Drone, mass_kg: float, speeds_mps: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Our EPM (J/m) at each speed, NaN where infeasible or above the rotor-speed limit."""
    state = flight_state(drone, mass_kg, pitch_for_speed(drone, mass_kg, speeds_mps))
    ok = np.asarray(state.feasible) & (
        pitch_for_speed(drone, mass_kg, speeds_mps) <= drone.max_pitch_rad
    )
    if drone.max_rotor_speed_radps is not None:
        ok &= np.real(state.rotor_speed_radps) <= drone.max_rotor_speed_radps
    return np.where(ok, np.real(state.epm_j_per_m), np.nan), ok


def paper_mode(drone: Drone) -> Drone:
    """The drone without avionics power: the paper's model (with the preset's η), in which
    EPM* = C·m holds exactly. The literature's claims and the linear routing cost are about
    this model; constant avionics power makes C depend on mass (see ``energy.mass_optimum``)."""
    return drone.model_copy(update={"avionics_power_w": 0.0})


def fastest_speed_mps(drone: Drone, mass_kg: float) -> float:
    """Fastest level speed our model allows at ``mass_kg``: pitch and rotor-speed limits."""
    weight = mass_kg * STANDARD_GRAVITY_MPS2
    v_pitch = math.sqrt(
        weight * math.tan(drone.max_pitch_rad) / drone.body_drag_coefficient_kg_per_m
    )
    speeds = np.linspace(0.5, v_pitch, 2000)
    _, ok = epm_within_limits(drone, mass_kg, speeds)
    if not ok.any():
        raise ValueError(f"{drone.name}: no feasible speed at {mass_kg} kg")
    # Feasible speeds form one interval from the lowest: take its upper end.
    first_bad = np.flatnonzero(~ok)
    return float(speeds[first_bad[0] - 1] if first_bad.size and first_bad[0] > 0 else speeds[-1])


def _spread(values: np.ndarray) -> float:
    """max/min − 1 of positive values: 0 when constant."""
    return float(np.nanmax(values) / np.nanmin(values) - 1.0)


def compare_literature(preset_id: str = PRESET_ID, curve_points: int = CURVE_POINTS) -> dict:
    """Curves, mass-invariance spreads, optimal speeds and ranges: ours vs the baselines."""
    drone = paper_mode(get_drone(preset_id))
    masses = [drone.empty_mass_kg + f * drone.max_payload_kg for f in PAYLOAD_FRACTIONS]
    dandrea = DAndreaModel.from_drone(drone)
    dorling = DorlingModel.from_drone(drone)
    v_lo, v_hi = dandrea.speed_range_mps
    speeds = np.linspace(max(v_lo, 1.0), v_hi, curve_points)
    energy_j = drone.usable_energy_j

    curves = []
    for m in masses:
        ours, _ = epm_within_limits(drone, m, speeds)
        curves.append(
            {
                "total_mass_kg": m,
                "ours_epm_j_per_m": [None if math.isnan(x) else float(x) for x in ours],
                "dandrea_epm_j_per_m": dandrea.epm_j_per_m(m, speeds).tolist(),
                "dorling_epm_j_per_m": dorling.epm_j_per_m(m, speeds).tolist(),
            }
        )

    fixed = np.array(FIXED_SPEEDS_MPS)
    invariance = []
    for v in fixed:
        ours = np.array([epm_within_limits(drone, m, np.array([v]))[0][0] for m in masses])
        invariance.append(
            {
                "speed_mps": float(v),
                "ours_epm_per_kg_spread": _spread(ours / np.array(masses)),
                "ours_epm_per_kg_1_5_spread": _spread(ours / np.array(masses) ** 1.5),
                "dandrea_epm_per_kg_spread": _spread(
                    np.array([dandrea.epm_j_per_m(m, v) / m for m in masses])
                ),
                "dorling_epm_per_kg_1_5_spread": _spread(
                    np.array([dorling.epm_j_per_m(m, v) / m**1.5 for m in masses])
                ),
            }
        )

    # At the optimum, solved afresh at every mass (no scaling law used): EPM*/m constant.
    c_per_mass = []
    rows = []
    for m in masses:
        pitch = optimal_pitch_rad(drone, m)
        state = flight_state(drone, m, pitch)
        c = float(state.epm_j_per_m) / m
        v_star = float(state.speed_mps)
        c_per_mass.append(c)
        range_ours = energy_j / (c * m)

        v_d = dandrea.optimal_speed_mps(m)
        epm_d_true = float(epm_within_limits(drone, m, np.array([v_d]))[0][0])
        v_cap = fastest_speed_mps(drone, m)
        v_g = dorling.optimal_speed_mps(m, v_cap)
        epm_g_true = float(epm_within_limits(drone, m, np.array([v_g]))[0][0])
        rows.append(
            {
                "total_mass_kg": m,
                "ours_optimal_speed_mps": v_star,
                "ours_optimal_pitch_deg": math.degrees(pitch),
                "ours_c_j_per_m_per_kg": c,
                "ours_range_m": range_ours,
                "dandrea_optimal_speed_mps": v_d,
                "dandrea_predicted_range_m": energy_j / float(dandrea.epm_j_per_m(m, v_d)),
                "dandrea_actual_range_m": energy_j / epm_d_true,
                "dandrea_range_loss_fraction": 1.0 - (energy_j / epm_d_true) / range_ours,
                "dorling_speed_mps": v_g,
                "dorling_predicted_range_m": energy_j / float(dorling.epm_j_per_m(m, v_g)),
                "dorling_actual_range_m": energy_j / epm_g_true,
                "dorling_range_loss_fraction": 1.0 - (energy_j / epm_g_true) / range_ours,
            }
        )
    return {
        "preset": preset_id,
        "paper_mode": True,
        "preset_avionics_power_w": get_drone(preset_id).avionics_power_w,
        "drone_name": drone.name,
        "empty_mass_kg": drone.empty_mass_kg,
        "max_payload_kg": drone.max_payload_kg,
        "max_pitch_deg": math.degrees(drone.max_pitch_rad),
        "usable_energy_j": energy_j,
        "dandrea": {
            "source": "D'Andrea 2014, IEEE T-ASE 11(3): EPM = m g / (η r(V)) (paper Eq. 36)",
            "drivetrain_efficiency": dandrea.drivetrain_efficiency,
            "lift_to_drag_from": "our model at the empty mass: r(V) = m_e g / (η EPM_ours(V, m_e))",
            "max_lift_to_drag": float(max(dandrea.lift_to_drag)),
            "speed_range_mps": list(dandrea.speed_range_mps),
            # D'Andrea's own constants (used as a planning model in the routing comparison).
            "constant_lift_to_drag": DAndreaModel.constant().lift_to_drag[0],
            "constant_drivetrain_efficiency": DAndreaModel.constant().drivetrain_efficiency,
        },
        "dorling": {
            "source": "Dorling et al. 2017, IEEE T-SMC 47(1): P = (g m)^1.5 / (η √(2 n ρ ς))",
            "rotor_count": dorling.rotor_count,
            "rotor_disk_area_m2": dorling.rotor_disk_area_m2,
            "air_density_kg_per_m3": dorling.air_density_kg_per_m3,
            "drivetrain_efficiency": dorling.drivetrain_efficiency,
            "speed_rule": "no optimum (EPM ∝ 1/V): flies at the fastest speed our model allows "
            "(pitch and rotor-speed limits)",
        },
        "masses_kg": masses,
        "speeds_mps": speeds.tolist(),
        "curves": curves,
        "fixed_speed_invariance": invariance,
        "ours_optimum_c_spread": _spread(np.array(c_per_mass)),
        "optimal_speeds_and_ranges": rows,
    }

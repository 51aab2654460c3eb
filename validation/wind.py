"""What wind does to a leg: EPM per ground metre against airspeed, and the best airspeed.

For one preset at its empty mass, along a track in a steady wind of ``WIND_SPEED_MPS``:

- head, tail and crosswind curves of electrical energy per metre of *ground track* against
  airspeed, from the model's level-flight power at that airspeed and the wind triangle
  (head: V_g = V_a − w; tail: V_a + w; cross: √(V_a² − w²));
- the energy-minimising airspeed and ground speed against headwind, from
  ``energy.cruise_in_wind`` (the energy core's one rule for it), when the core provides it.
"""

from __future__ import annotations

import math

import numpy as np

import energy
from energy import Drone, get_drone
from validation.literature import epm_within_limits

PRESET_ID = "m100"
WIND_SPEED_MPS = 5.0
HEADWINDS_MPS = tuple(float(w) for w in np.arange(0.0, 10.5, 1.0))
CURVE_POINTS = 80


def wind_curves(preset_id: str = PRESET_ID, curve_points: int = CURVE_POINTS) -> dict:
    """EPM per ground metre against airspeed in calm, head, tail and crosswind; V*(headwind).

    Returns a JSON-ready dict; ``optimum_against_headwind`` has ``status`` "ok" or
    "unavailable" (with the reason) when the energy core has no ``cruise_in_wind`` yet.
    """
    drone = get_drone(preset_id)
    mass = drone.empty_mass_kg
    w = WIND_SPEED_MPS
    airspeed = np.linspace(w + 0.5, 25.0, curve_points)
    # EPM in still air (NaN beyond the pitch and rotor-speed limits) times airspeed: power.
    power = epm_within_limits(drone, mass, airspeed)[0] * airspeed
    ground = {
        "calm": airspeed,
        "head": airspeed - w,
        "tail": airspeed + w,
        "cross": np.sqrt(airspeed**2 - w**2),
    }
    curves = {
        k: [float(e) if math.isfinite(e) else None for e in power / v] for k, v in ground.items()
    }
    return {
        "preset": preset_id,
        "total_mass_kg": mass,
        "wind_speed_mps": w,
        "airspeed_mps": airspeed.tolist(),
        "epm_j_per_m": curves,
        "optimum_against_headwind": _optimum_against_headwind(drone, mass),
    }


def _optimum_against_headwind(drone: Drone, mass_kg: float) -> dict:
    cruise_in_wind = getattr(energy, "cruise_in_wind", None)
    if cruise_in_wind is None:
        return {"status": "unavailable", "reason": "energy.cruise_in_wind not in this build"}
    from energy.conditions import Wind

    rows = []
    for head in HEADWINDS_MPS:
        try:
            c = cruise_in_wind(drone, mass_kg, 0.0, Wind(speed_mps=head, from_deg=0.0))
        except energy.InfeasibleError as exc:
            rows.append({"headwind_mps": head, "feasible": False, "reason": str(exc)})
            continue
        rows.append(
            {
                "headwind_mps": head,
                "feasible": True,
                "airspeed_mps": float(np.squeeze(c.airspeed_mps)),
                "ground_speed_mps": float(np.squeeze(c.ground_speed_mps)),
                "epm_j_per_m": float(np.squeeze(c.epm_j_per_m)),
            }
        )
    return {"status": "ok", "rows": rows}

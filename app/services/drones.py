"""The drones resource: presets with their solved optimum."""

from __future__ import annotations

from pydantic import BaseModel, Field

from app.schemas.energy import MaxTakeoffMass, ThrustLimitedTakeoffMass
from energy import PRESETS, Drone, optimum_at_mass
from energy.margins import payload_capacity_kg, thrust_limited_takeoff_mass_kg
from energy.presets import SOURCES


class DroneSummary(BaseModel):
    """A preset drone with its mass-invariant optimum."""

    id: str = Field(description="Preset id, usable wherever a request takes a drone.")
    source: str = Field(description="Preset module, named after the source it cites.")
    drone: Drone
    optimal_pitch_deg: float = Field(
        description="Θ* at the empty mass (deg); the same for every payload in paper mode, "
        "slightly lower with payload when the drone draws avionics power."
    )
    c_j_per_m_per_kg: float = Field(
        description="C = EPM*/m at the empty mass (J/(m·kg)); a constant in paper mode, "
        "falling slightly with payload when the drone draws avionics power."
    )
    max_takeoff_mass_kg: MaxTakeoffMass = None
    thrust_limited_takeoff_mass_kg: ThrustLimitedTakeoffMass = None
    payload_capacity_kg: float = Field(
        description="The payload plans may carry (kg): the least of max_payload_kg, "
        "MTOW − empty mass and the thrust-limited mass − empty mass."
    )


def summary(preset_id: str) -> DroneSummary:
    """Summary of one preset; KeyError if unknown."""
    drone = PRESETS[preset_id]
    opt = optimum_at_mass(drone, drone.empty_mass_kg)
    return DroneSummary(
        id=preset_id,
        source=SOURCES[preset_id],
        drone=drone,
        optimal_pitch_deg=opt.pitch_deg,
        c_j_per_m_per_kg=opt.c_j_per_m_per_kg,
        max_takeoff_mass_kg=drone.max_takeoff_mass_kg,
        thrust_limited_takeoff_mass_kg=thrust_limited_takeoff_mass_kg(drone),
        payload_capacity_kg=payload_capacity_kg(drone),
    )


def list_drones() -> list[DroneSummary]:
    """All presets, sorted by id."""
    return [summary(k) for k in sorted(PRESETS)]

"""A drone type of the fleet, reduced to what routing needs, and the solvers' limit checks."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from energy import Drone

# Tolerances of the solvers' limit checks (see VehicleType.carries).
PAYLOAD_REL_TOL = 1e-9
PAYLOAD_ABS_TOL_KG = 1e-12
BATTERY_REL_TOL = 1e-12


@dataclass(frozen=True, slots=True)
class VehicleType:
    """One drone type of the fleet, reduced to what routing needs (SI units).

    Parameters
    ----------
    name
        Label carried into the plan.
    c_j_per_m_per_kg
        The drone's constant C: energy per metre per kilogram of total mass at V*.
    empty_mass_kg
        Airframe plus battery, no payload.
    max_payload_kg
        Payload limit of one sortie.
    usable_energy_j
        Battery energy less the reserve: the energy budget of one sortie.
    count
        Number of drones of this type.
    max_sorties
        Sorties each drone may fly; ``None`` means unlimited.
    drone
        The energy core's drone, for pricing beyond the paper's C·m (wind, altitude,
        avionics) and for flight times; ``None`` is the paper's mode from ``C`` alone (no
        speeds, so no times; for tests).
    battery_swap_s
        Ground time between two sorties of one drone (s).
    shift_s
        Each drone's working time from the plan's start (s); ``None`` means unlimited.
    """

    name: str
    c_j_per_m_per_kg: float
    empty_mass_kg: float
    max_payload_kg: float
    usable_energy_j: float
    count: int = 1
    max_sorties: int | None = None
    drone: Drone | None = None
    battery_swap_s: float = 0.0
    shift_s: float | None = None

    def __post_init__(self) -> None:
        for attr in ("c_j_per_m_per_kg", "empty_mass_kg", "usable_energy_j"):
            value = getattr(self, attr)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"VehicleType.{attr} must be finite and positive, got {value}")
        if not (math.isfinite(self.max_payload_kg) and self.max_payload_kg >= 0):
            raise ValueError(
                f"VehicleType.max_payload_kg must be finite and >= 0, got {self.max_payload_kg}"
            )
        if self.count < 1:
            raise ValueError(f"VehicleType.count must be at least 1, got {self.count}")
        if self.max_sorties is not None and self.max_sorties < 1:
            raise ValueError(
                f"VehicleType.max_sorties must be >= 1 or None, got {self.max_sorties}"
            )
        if not (math.isfinite(self.battery_swap_s) and self.battery_swap_s >= 0):
            raise ValueError(
                f"VehicleType.battery_swap_s must be finite and >= 0, got {self.battery_swap_s}"
            )
        if self.shift_s is not None and not (math.isfinite(self.shift_s) and self.shift_s > 0):
            raise ValueError(f"VehicleType.shift_s must be finite and > 0, got {self.shift_s}")

    @property
    def sortie_limit(self) -> int | None:
        """Total sorties this type may fly (count × max_sorties), or None if unlimited."""
        return None if self.max_sorties is None else self.count * self.max_sorties

    def carries(self, load_kg):
        """Whether a payload (kg; scalar or array) is within ``max_payload_kg``.

        One tolerance for every solver, so rounding in a sum of payloads never makes one
        method reject what another accepts. (The evaluator, which checks the solvers, keeps
        its own looser tolerance on purpose.)
        """
        return load_kg <= self.max_payload_kg * (1 + PAYLOAD_REL_TOL) + PAYLOAD_ABS_TOL_KG

    def within_battery(self, energy_j):
        """Whether a sortie energy (J; scalar or array) fits the usable battery energy."""
        return energy_j <= self.usable_energy_j * (1 + BATTERY_REL_TOL)


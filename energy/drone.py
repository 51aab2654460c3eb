"""The drone description: the contract's drone object, immutable and validated.

Every field carries its SI unit in its name. Validation errors name the field and say what
to change, so that the HTTP layer and the command line can pass them on unchanged.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Annotated, Any

from pydantic import BaseModel, ConfigDict, Field, PrivateAttr, ValidationInfo, field_validator

_FROZEN = ConfigDict(frozen=True, extra="forbid", allow_inf_nan=False)


class BladeStation(BaseModel):
    """One radial station of the blade: chord and twist at radius ``r_m``."""

    model_config = _FROZEN

    r_m: float = Field(ge=0, le=20, description="Radius of the station from the rotor axis (m).")
    chord_m: float = Field(gt=0, le=5, description="Blade chord at the station (m).")
    twist_deg: float = Field(
        gt=-90, lt=90, description="Geometric blade angle from the rotor plane (deg)."
    )


class Drone(BaseModel):
    """A multirotor as the energy model sees it (contract: Drone).

    Instances are frozen and hashable, so solved optima can be cached per description.
    """

    model_config = _FROZEN

    name: str = Field(min_length=1, max_length=200, description="Label.")
    empty_mass_kg: float = Field(
        ge=1e-3, le=1e4, description="Airframe plus battery, no payload (kg)."
    )
    max_payload_kg: float = Field(ge=0, le=1e4, description="Payload limit (kg).")
    max_takeoff_mass_kg: Annotated[float, Field(gt=0, le=2e4)] | None = Field(
        None,
        description="Manufacturer's maximum take-off mass, MTOW (kg), above empty_mass_kg; "
        "none means no rated limit (the thrust margin still applies).",
    )
    rotor_count: int = Field(ge=1, le=64, description="Number of rotors N_p.")
    blades_per_rotor: int = Field(ge=1, le=16, description="Blades per rotor N_b.")
    rotor_radius_m: float = Field(ge=1e-3, le=20, description="Rotor tip radius R (m).")
    root_cutout_m: float = Field(ge=0, description="Root cut-out R0 (m), below R.")
    blade_stations: tuple[BladeStation, ...] = Field(
        min_length=2,
        max_length=200,
        description="Chord and twist against radius, r ascending, R0 <= r <= R.",
    )
    lift_slope_per_rad: float = Field(
        5.7, ge=0.1, le=10, description="Lift-curve slope a (1/rad)."
    )
    zero_lift_angle_deg: float = Field(
        0.0,
        ge=-20,
        le=20,
        description="Section zero-lift angle α0 (deg); θ = twist − α0. Cambered props: about −4.",
    )
    blade_drag_coefficient: float = Field(0.015, ge=0, le=1, description="Profile drag c_d.")
    body_drag_coefficient_kg_per_m: float = Field(
        ge=1e-5,
        le=100,
        description="C_BD: body drag force = C_BD·V² (kg/m, i.e. N·s²/m²).",
    )
    air_density_kg_per_m3: float = Field(
        1.225, ge=1e-3, le=5, description="Air density ρ (kg/m³)."
    )
    tip_loss_factor: float = Field(0.97, gt=0, le=1, description="k_tip: thrust to k_tip·R.")
    drivetrain_efficiency: float = Field(
        1.0, ge=0.01, le=1, description="η: shaft power / electrical power; 1 = mechanical."
    )
    avionics_power_w: float = Field(
        0.0,
        ge=0,
        le=1e5,
        description="Constant electrical power of flight controller, radios, sensors and payload "
        "electronics (W); 0 reproduces the paper. Above 0 the optimum depends on the mass.",
    )
    battery_energy_wh: float = Field(
        gt=0, le=1e6, description="Nominal battery energy (Wh)."
    )
    battery_reserve_fraction: float = Field(
        0.2, ge=0, lt=1, description="Fraction of battery energy kept in reserve, never planned."
    )
    max_pitch_deg: float = Field(45.0, gt=0, lt=90, description="Operational pitch limit (deg).")
    max_rotor_speed_radps: Annotated[float, Field(ge=1, le=1e5)] | None = Field(
        None, description="Motor speed limit (rad/s); none means unlimited."
    )
    min_thrust_to_weight: float = Field(
        1.6,
        ge=1,
        le=10,
        description="Least ratio of the thrust at max_rotor_speed_radps (in hover) to the "
        "weight at the mass flown: the headroom to hold attitude in gusts. Applies when "
        "max_rotor_speed_radps is given.",
    )
    max_cruise_rotor_speed_fraction: float = Field(
        0.85,
        gt=0,
        le=1,
        description="Largest rotor speed in steady flight (cruise, hover in wind), as a "
        "fraction of max_rotor_speed_radps. Applies when max_rotor_speed_radps is given.",
    )
    max_climb_rate_mps: float = Field(
        5.0, gt=0, le=100, description="Fastest vertical climb allowed (m/s)."
    )
    max_descent_rate_mps: float = Field(
        3.0, gt=0, le=100, description="Fastest vertical descent allowed (m/s)."
    )

    # Every number has finite, physically generous bounds (issue 9): values far outside any
    # multirotor (a 1e308 Wh battery, a 1e300 kg/m body drag) would overflow the model to
    # inf or NaN instead of being refused at the field.

    # Cross-field rules are field validators reading earlier fields (declared above them),
    # so every error is located at the field to change, not at the whole drone.

    @field_validator("max_takeoff_mass_kg")
    @classmethod
    def _mtow_above_empty(cls, mtow: float | None, info: ValidationInfo) -> float | None:
        empty = info.data.get("empty_mass_kg")
        if mtow is not None and empty is not None and mtow <= empty:
            raise ValueError(
                f"max_takeoff_mass_kg ({mtow}) must exceed empty_mass_kg ({empty})"
            )
        return mtow

    @field_validator("root_cutout_m")
    @classmethod
    def _cutout_below_tip(cls, cutout: float, info: ValidationInfo) -> float:
        radius = info.data.get("rotor_radius_m")
        if radius is not None and cutout >= radius:
            raise ValueError(f"root_cutout_m ({cutout}) must be below rotor_radius_m ({radius})")
        return cutout

    @field_validator("blade_stations")
    @classmethod
    def _stations_on_the_blade(
        cls, stations: tuple[BladeStation, ...], info: ValidationInfo
    ) -> tuple[BladeStation, ...]:
        for i in range(1, len(stations)):
            if stations[i].r_m <= stations[i - 1].r_m:
                raise ValueError(
                    f"station radii must be strictly ascending: station {i} has r_m="
                    f"{stations[i].r_m} after r_m={stations[i - 1].r_m}"
                )
        cutout, radius = info.data.get("root_cutout_m"), info.data.get("rotor_radius_m")
        first, last = stations[0].r_m, stations[-1].r_m
        if cutout is not None and first < cutout:
            raise ValueError(
                f"first r_m ({first}) lies inside the root cut-out; it must be at least "
                f"root_cutout_m ({cutout})"
            )
        # A relative slack absorbs rounding when stations are scaled from r/R tables.
        if radius is not None and last > radius * (1 + 1e-9):
            raise ValueError(
                f"last r_m ({last}) lies beyond the tip; it must be at most rotor_radius_m "
                f"({radius})"
            )
        return stations

    @field_validator("tip_loss_factor")
    @classmethod
    def _thrust_span_not_empty(cls, k_tip: float, info: ValidationInfo) -> float:
        cutout, radius = info.data.get("root_cutout_m"), info.data.get("rotor_radius_m")
        if cutout is not None and radius is not None and cutout >= k_tip * radius:
            raise ValueError(
                f"tip_loss_factor·rotor_radius_m ({k_tip * radius:.6g}) must exceed "
                f"root_cutout_m ({cutout}), or the blade makes no thrust"
            )
        return k_tip

    # Solved optima are cached per drone. Hashing and comparing nested pydantic models costs
    # tens of µs, more than a warm answer, so each drone keeps a flat tuple of its values,
    # built once (the model is frozen), and hashes and compares that.
    _key: tuple | None = PrivateAttr(default=None)
    _hash: int | None = PrivateAttr(default=None)

    def _cache_key(self) -> tuple:
        # Read the private store directly: pydantic's attribute hook costs microseconds.
        private = self.__pydantic_private__
        key = private.get("_key")
        if key is None:
            values = self.__dict__
            key = tuple(
                tuple((s.r_m, s.chord_m, s.twist_deg) for s in v) if k == "blade_stations" else v
                for k, v in values.items()
            )
            private["_key"] = key
        return key

    def __hash__(self) -> int:
        private = self.__pydantic_private__
        cached = private.get("_hash")
        if cached is None:
            cached = private["_hash"] = hash(self._cache_key())
        return cached

    def model_copy(self, *, update: Mapping[str, Any] | None = None, deep: bool = False) -> Drone:
        """Copy, with ``update`` applied unvalidated (pydantic semantics); the copy's cache
        key is rebuilt, as an updated copy is a different drone."""
        copy = super().model_copy(update=update, deep=deep)
        copy.__pydantic_private__.pop("_key", None)
        copy.__pydantic_private__.pop("_hash", None)
        return copy

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Drone):
            return NotImplemented
        return self is other or self._cache_key() == other._cache_key()

    # -- derived quantities -------------------------------------------------------------

    @property
    def usable_energy_j(self) -> float:
        """Battery energy less the reserve (J): what missions may plan to use."""
        return self.battery_energy_wh * 3600.0 * (1.0 - self.battery_reserve_fraction)

    @property
    def max_pitch_rad(self) -> float:
        return math.radians(self.max_pitch_deg)

    @property
    def max_total_mass_kg(self) -> float:
        """Empty mass plus the payload limit (kg)."""
        return self.empty_mass_kg + self.max_payload_kg

    @property
    def cruise_rotor_speed_limit_radps(self) -> float | None:
        """Largest rotor speed of steady flight (rad/s): max_cruise_rotor_speed_fraction of
        max_rotor_speed_radps; none when the rotor speed is unlimited."""
        limit = self.max_rotor_speed_radps
        return None if limit is None else limit * self.max_cruise_rotor_speed_fraction

"""Request and response bodies of the energy endpoints (contract: Energy).

Shared by the HTTP routes, the command line and the job runner, so they cannot drift.
"""

from __future__ import annotations

from typing import Annotated

from pydantic import (
    BaseModel,
    ConfigDict,
    Discriminator,
    Field,
    Tag,
    ValidationInfo,
    field_validator,
    model_validator,
)

from app.schemas.places import Airspace, Location, _located_error
from energy import Drone
from energy.conditions import FlightConditions, Wind

_REQ = ConfigDict(extra="forbid", allow_inf_nan=False)


def _drone_tag(value: object) -> str:
    return "preset" if isinstance(value, str) else "inline"


# A callable discriminator keeps errors to one branch: an inline drone's errors name its
# field (drone.rotor_count), not both union members. problems.py drops the tag from loc.
DroneRef = Annotated[
    Annotated[str, Tag("preset")] | Annotated[Drone, Tag("inline")],
    Discriminator(_drone_tag),
    Field(
        description="A preset id (see GET /v1/drones) or an inline drone description.",
        examples=["m100"],
    ),
]


class WindIn(BaseModel):
    """A steady horizontal wind (contract, second round)."""

    model_config = _REQ

    speed_mps: float = Field(0.0, ge=0, le=40, description="Wind speed (m/s).")
    from_deg: float = Field(
        0.0, ge=0, le=360, description="Where the wind blows from, degrees clockwise from north."
    )


# Longest climb or descent a request may ask for (s): a day, far beyond any battery.
MAX_VERTICAL_S = 86_400.0


class Conditions(BaseModel):
    """Flight conditions: wind, cruise altitude, climb and descent rates (second round).

    Absent means the paper's still air and level flight, so every answer is exactly C·m.
    """

    model_config = ConfigDict(
        extra="forbid",
        allow_inf_nan=False,
        json_schema_extra={
            "examples": [
                {
                    "wind": {"speed_mps": 6.0, "from_deg": 270},
                    "cruise_altitude_m": 60,
                    "climb_rate_mps": 3.0,
                    "descent_rate_mps": 2.0,
                }
            ]
        },
    )

    wind: WindIn | None = Field(None, description="Steady wind; absent means calm air.")
    cruise_altitude_m: float | None = Field(
        None,
        ge=0,
        le=3000,
        description="Height of level flight above take-off and drop-off points (m); with it, "
        "every flight climbs at the start and descends at the end.",
    )
    climb_rate_mps: float = Field(3.0, gt=0, le=20, description="Vertical climb speed (m/s).")
    descent_rate_mps: float = Field(
        2.0, gt=0, le=20, description="Vertical descent speed (m/s); bounded by the descent "
        "model's validity (see docs/physics.md)."
    )

    @field_validator("climb_rate_mps", "descent_rate_mps")
    @classmethod
    def _vertical_flight_ends(cls, rate: float, info: ValidationInfo) -> float:
        # A vanishing rate (1e-305 m/s) passes gt=0 but makes the climb or descent last
        # longer than any battery (or overflow to infinity): refuse it here, naming the
        # field, rather than answer infinite energies.
        altitude = info.data.get("cruise_altitude_m")
        if altitude and altitude / rate > MAX_VERTICAL_S:
            raise ValueError(
                f"{info.field_name} {rate:.6g} m/s takes {altitude / rate:.3g} s to cover "
                f"cruise_altitude_m {altitude:g} m, more than {MAX_VERTICAL_S:g} s (a day): "
                "no battery lasts that long"
            )
        return rate

    def to_core(self) -> FlightConditions:
        """The energy core's immutable conditions."""
        wind = Wind() if self.wind is None else Wind(self.wind.speed_mps, self.wind.from_deg)
        return FlightConditions(
            wind=wind,
            cruise_altitude_m=self.cruise_altitude_m,
            climb_rate_mps=self.climb_rate_mps,
            descent_rate_mps=self.descent_rate_mps,
        )


class PayloadRequest(BaseModel):
    """A drone and the payload it carries."""

    model_config = ConfigDict(
        extra="forbid",
        allow_inf_nan=False,
        json_schema_extra={"examples": [{"drone": "m100", "payload_kg": 0.5}]},
    )

    drone: DroneRef
    payload_kg: float = Field(ge=0, le=1e4, description="Payload on board (kg), ≤ max_payload_kg.")
    conditions: Conditions | None = Field(
        None, description="Wind and altitude (second round); absent: the paper's still air."
    )
    heading_deg: float | None = Field(
        None,
        ge=0,
        le=360,
        description="Direction of the ground track, degrees clockwise from north; needed "
        "only in wind (default 0, north).",
    )


class OptimumRequest(PayloadRequest):
    """Body of POST /v1/energy/optimum."""


class RangeRequest(PayloadRequest):
    """Body of POST /v1/energy/range."""


class MissionPlace(Location):
    """A mission's end: ``{lat, lon}`` or ``{x_m, y_m}``; the id is optional."""

    id: str | None = Field(None, min_length=1, max_length=200, description="Optional label.")

    @model_validator(mode="after")
    def _has_coordinates(self) -> MissionPlace:
        if self.kind is None:
            raise ValueError("give lat/lon or x_m/y_m")
        return self


class MissionRequest(PayloadRequest):
    """Body of POST /v1/energy/mission."""

    model_config = ConfigDict(
        extra="forbid",
        allow_inf_nan=False,
        json_schema_extra={
            "examples": [{"drone": "octo-16", "payload_kg": 2.0, "distance_m": 8000}]
        },
    )

    distance_m: float | None = Field(
        None, ge=0, le=1e8,
        description="Distance flown (m); or give origin and destination instead.",
    )
    origin: MissionPlace | None = Field(
        None,
        description="Where the mission sets off ({lat, lon} or {x_m, y_m}); with destination, "
        "in place of distance_m and heading_deg (issue 20).",
    )
    destination: MissionPlace | None = Field(
        None, description="Where it goes (the same kind of coordinates as origin)."
    )
    airspace: Airspace | None = Field(
        None,
        description="No-fly zones the flight from origin to destination keeps out of: it "
        "follows the shortest path around them, each segment on its own heading.",
    )
    hover_s: float = Field(
        0.0,
        ge=0,
        le=86400,
        description="Time hovering at the destination, at cruise altitude, before the descent "
        "(s); priced at hover power (second round).",
    )


    @model_validator(mode="after")
    def _route(self) -> MissionRequest:
        ends = (self.origin is not None, self.destination is not None)
        if ends[0] != ends[1]:
            missing = "destination" if ends[0] else "origin"
            raise _located_error((missing,), "mission_route",
                                 "give both origin and destination, or neither", None)  # fmt: skip
        if ends[0]:
            if self.distance_m is not None:
                raise _located_error(("distance_m",), "mission_route",
                                     "give distance_m or origin and destination, not both",
                                     self.distance_m)  # fmt: skip
            if self.heading_deg is not None:
                raise _located_error(("heading_deg",), "mission_route", "the heading follows "
                                     "from origin and destination: drop heading_deg",
                                     self.heading_deg)  # fmt: skip
            if self.origin.kind != self.destination.kind:
                raise _located_error(("destination",), "mission_route", "origin and "
                                     "destination need the same kind of coordinates "
                                     "(lat/lon or x_m/y_m)", None)  # fmt: skip
        else:
            if self.distance_m is None:
                raise _located_error(("distance_m",), "missing", "Field required: give "
                                     "distance_m, or origin and destination", None)  # fmt: skip
            if self.airspace is not None:
                raise _located_error(("airspace",), "mission_route", "no-fly zones need the "
                                     "mission's origin and destination", None)  # fmt: skip
        return self


class CurveRequest(PayloadRequest):
    """Body of POST /v1/energy/curve."""

    model_config = ConfigDict(
        extra="forbid",
        allow_inf_nan=False,
        json_schema_extra={
            "examples": [{"drone": "m100", "payload_kg": 0.5, "speeds_mps": [4, 6, 8, 10, 12]}]
        },
    )

    speeds_mps: list[Annotated[float, Field(ge=0.01, le=200)]] | None = Field(
        None,
        min_length=1,
        max_length=2000,
        description="Airspeeds (m/s), 0.01 to 200; default: 60 speeds from 1 m/s to the top speed "
        "the pitch, rotor-speed and thrust limits allow.",
    )


# The margin fields every answer reports, described once (issue 19).
MaxTakeoffMass = Annotated[
    float | None,
    Field(description="The drone's maximum take-off mass, the manufacturer's MTOW (kg)."),
]
ThrustLimitedTakeoffMass = Annotated[
    float | None,
    Field(
        description="Largest total mass the rotors fly within their margins (kg): "
        "min_thrust_to_weight in hover and max_cruise_rotor_speed_fraction at the optimal "
        "cruise; none when the rotor speed is unlimited."
    ),
]
RotorSpeedFraction = Annotated[
    float | None,
    Field(
        description="Cruise rotor speed over max_rotor_speed_radps (at most "
        "max_cruise_rotor_speed_fraction); none when the rotor speed is unlimited."
    ),
]
ThrustMargin = Annotated[
    float | None,
    Field(
        description="Thrust at max_rotor_speed_radps (hover) over the weight at the mass "
        "flown (at least min_thrust_to_weight); none when the rotor speed is unlimited."
    ),
]


class OptimumResponse(BaseModel):
    """Level flight at the energy-optimal speed (paper Eqs. 12, 26-32)."""

    total_mass_kg: float = Field(description="Vehicle plus payload (kg).")
    pitch_deg: float = Field(
        description="Energy-optimal pitch Θ* (deg); the same for every mass in paper mode "
        "(no avionics power, still air)."
    )
    speed_mps: float = Field(description="Energy-optimal airspeed V* (m/s).")
    power_w: float = Field(description="Power at V* (W; electrical when η < 1).")
    epm_j_per_m: float = Field(description="Energy per metre at V* (J/m), = C·m.")
    c_j_per_m_per_kg: float = Field(
        description="C = EPM*/m (J/(m·kg)): the drone's constant in paper mode; with avionics "
        "power or wind, EPM/m at this mass."
    )
    rotor_speed_radps: float = Field(description="Rotor speed ω (rad/s).")
    induced_velocity_mps: float = Field(description="Induced velocity v_i (m/s).")
    thrust_per_rotor_n: float = Field(description="Thrust of each rotor (N).")
    max_takeoff_mass_kg: MaxTakeoffMass = None
    thrust_limited_takeoff_mass_kg: ThrustLimitedTakeoffMass = None
    rotor_speed_fraction: RotorSpeedFraction = None
    thrust_margin: ThrustMargin = None
    ground_speed_mps: float = Field(
        description="Speed over the ground along heading_deg (m/s); equals speed_mps in calm air. "
        "In wind, speed_mps is the airspeed and epm_j_per_m is per metre of ground.",
    )
    airspeed_mps: float = Field(description="Airspeed (m/s), = speed_mps.")
    air_heading_deg: float = Field(
        description="Direction of the air velocity, where the drone flies through the air "
        "(deg clockwise from north); differs from the ground track heading_deg in a crosswind.",
    )


class RangeResponse(BaseModel):
    """Maximum range on the usable battery energy (Eq. 34)."""

    range_m: float = Field(description="Maximum range (m).")
    speed_mps: float = Field(description="Energy-optimal airspeed (m/s).")
    flight_time_s: float = Field(
        description="Flight time at that speed (s), including climb and descent."
    )
    usable_energy_j: float = Field(description="Battery energy less the reserve (J).")
    ground_speed_mps: float = Field(
        description="Speed over the ground along heading_deg (m/s); in wind the range is "
        "along heading_deg, after the climb to and before the descent from cruise_altitude_m."
    )
    airspeed_mps: float = Field(description="Airspeed (m/s), = speed_mps.")
    air_heading_deg: float = Field(
        description="Direction of the air velocity (deg clockwise from north)."
    )
    rotor_speed_fraction: RotorSpeedFraction = None
    thrust_margin: ThrustMargin = None


class EnergyBreakdown(BaseModel):
    """Where a flight's energy goes (J), summing to its energy_j."""

    cruise: float = Field(description="Level cruise (J).")
    climb: float = Field(description="Climb to cruise_altitude_m (J).")
    descent: float = Field(description="Descent from cruise_altitude_m (J).")
    hover: float = Field(description="Hovering, hover_s (J).")


class MissionResponse(BaseModel):
    """Least energy for the distance (Eq. 33)."""

    energy_j: float = Field(description="Energy (J).")
    energy_wh: float = Field(description="Energy (Wh).")
    speed_mps: float = Field(description="Energy-optimal airspeed (m/s).")
    flight_time_s: float = Field(
        description="Flight time (s), including climb, descent and hover."
    )
    battery_fraction: float = Field(description="Share of the usable energy used.")
    feasible: bool = Field(description="True when the usable battery energy suffices.")
    ground_speed_mps: float = Field(
        description="Steady ground speed along heading_deg that minimises the leg's energy "
        "(m/s); = speed_mps in calm air.",
    )
    airspeed_mps: float = Field(description="Airspeed that needs (m/s).")
    air_heading_deg: float = Field(
        description="Direction of the air velocity (deg clockwise from north)."
    )
    energy_breakdown_j: EnergyBreakdown = Field(
        description="energy_j split into cruise, climb, descent and hover (J)."
    )
    rotor_speed_fraction: RotorSpeedFraction = None
    thrust_margin: ThrustMargin = None
    distance_m: float | None = Field(
        None, description="Distance flown (m): the request's, or the path's from origin to "
        "destination."
    )
    path: list[list[float]] | None = Field(
        None, description="With origin and destination: the polyline flown, around the no-fly "
        "zones, in the request's coordinates ([lon, lat] or [x_m, y_m])."
    )


class CurvePointModel(BaseModel):
    speed_mps: float = Field(description="Airspeed (m/s).")
    pitch_deg: float = Field(description="Pitch of level flight at that speed (deg).")
    power_w: float = Field(description="Power (W).")
    epm_j_per_m: float = Field(description="Energy per metre of air (J/m).")
    ground_speed_mps: float = Field(
        description="Speed over the ground along heading_deg at that airspeed in the wind "
        "(m/s); = speed_mps in calm air."
    )
    ground_epm_j_per_m: float = Field(
        description="Energy per metre of ground track (J/m); = epm_j_per_m in calm air."
    )


class CurveResponse(BaseModel):
    """EPM against speed at a fixed mass (the data of the paper's Figs. 5-7)."""

    points: list[CurvePointModel]
    optimum: OptimumResponse | None = Field(
        None, description="The energy-optimal point for the same mass, for marking the curve."
    )

"""The energy endpoints as plain functions of their request bodies."""

from __future__ import annotations

import dataclasses
import math

from app.schemas.energy import (
    CurveRequest,
    CurveResponse,
    MissionRequest,
    MissionResponse,
    OptimumRequest,
    OptimumResponse,
    PayloadRequest,
    RangeRequest,
    RangeResponse,
)
from energy import (
    FlightConditions,
    cruise_in_wind,
    epm_curve,
    get_drone,
    max_range,
    optimal_cruise,
)
from energy.cruise import check_payload, path_mission_energy
from energy.margins import rotor_speed_fraction, thrust_limited_takeoff_mass_kg, thrust_to_weight
from energy.optimum import CruiseState
from energy.wind import normalise_deg

# Still air, built once: most requests carry no conditions, and the hot optimum path
# answers thousands of them a second.
_CALM = FlightConditions()
# CruiseState's fields that OptimumResponse reports as they are (pitch goes out in degrees).
_CRUISE_FIELDS = tuple(
    f.name for f in dataclasses.fields(CruiseState) if f.name != "pitch_rad"
)


def _conditions(req: PayloadRequest) -> FlightConditions:
    return _CALM if req.conditions is None else req.conditions.to_core()


def _track_deg(req: PayloadRequest) -> float:
    return 0.0 if req.heading_deg is None else req.heading_deg


def _margins(drone, mass: float, rotor_speed_radps: float) -> dict:
    """The take-off masses and margins every optimum reports beside its state."""
    return {
        "max_takeoff_mass_kg": drone.max_takeoff_mass_kg,
        "thrust_limited_takeoff_mass_kg": thrust_limited_takeoff_mass_kg(drone),
        "rotor_speed_fraction": rotor_speed_fraction(drone, rotor_speed_radps),
        "thrust_margin": thrust_to_weight(drone, mass),
    }


def optimum(req: OptimumRequest) -> OptimumResponse:
    """POST /v1/energy/optimum: the optimum at the payload's mass; in wind, the cruise along
    ``heading_deg`` that minimises energy per metre of ground."""
    drone = get_drone(req.drone)
    conditions = _conditions(req)
    if conditions.calm:
        state = optimal_cruise(drone, req.payload_kg)
        fields = {name: getattr(state, name) for name in _CRUISE_FIELDS}
        return OptimumResponse(
            **fields,
            pitch_deg=state.pitch_deg,
            **_margins(drone, state.total_mass_kg, state.rotor_speed_radps),
            ground_speed_mps=state.speed_mps,
            airspeed_mps=state.speed_mps,
            air_heading_deg=float(normalise_deg(_track_deg(req))),
        )
    mass = check_payload(drone, req.payload_kg)
    r = cruise_in_wind(drone, mass, _track_deg(req), conditions.wind)
    epm = float(r.epm_j_per_m)
    return OptimumResponse(
        total_mass_kg=mass,
        pitch_deg=math.degrees(float(r.pitch_rad)),
        speed_mps=float(r.airspeed_mps),
        power_w=float(r.power_w),
        epm_j_per_m=epm,
        c_j_per_m_per_kg=epm / mass,
        rotor_speed_radps=float(r.rotor_speed_radps),
        induced_velocity_mps=float(r.induced_velocity_mps),
        thrust_per_rotor_n=float(r.thrust_per_rotor_n),
        **_margins(drone, mass, float(r.rotor_speed_radps)),
        ground_speed_mps=float(r.ground_speed_mps),
        airspeed_mps=float(r.airspeed_mps),
        air_heading_deg=float(r.heading_deg),
    )


def range_(req: RangeRequest) -> RangeResponse:
    """POST /v1/energy/range."""
    result = max_range(get_drone(req.drone), req.payload_kg, _conditions(req), _track_deg(req))
    fields = dataclasses.asdict(result)
    fields["air_heading_deg"] = fields.pop("heading_deg")
    return RangeResponse(**fields)


def mission(req: MissionRequest) -> MissionResponse:
    """POST /v1/energy/mission: along ``distance_m``, or from origin to destination (around
    the airspace's zones, each segment on its own heading)."""
    path = None
    if req.origin is None:
        segments = [(req.distance_m, _track_deg(req))]
    else:
        from app.services.airspace import mission_route  # shapely only for a routed mission

        segments, path = mission_route(req)
    result = path_mission_energy(
        get_drone(req.drone), req.payload_kg, segments, _conditions(req), req.hover_s
    )
    fields = dataclasses.asdict(result)
    fields["air_heading_deg"] = fields.pop("heading_deg")
    fields["distance_m"] = float(sum(d for d, _ in segments))
    return MissionResponse(**fields, path=path)


def curve(req: CurveRequest) -> CurveResponse:
    """POST /v1/energy/curve: EPM against airspeed; in wind each point also gives the ground
    speed and energy per ground metre along ``heading_deg``, and the optimum marked is the
    one for the request's conditions."""
    drone = get_drone(req.drone)
    points = epm_curve(drone, req.payload_kg, req.speeds_mps, _conditions(req), _track_deg(req))
    return CurveResponse(
        points=[dataclasses.asdict(p) for p in points],
        optimum=optimum(
            OptimumRequest(
                drone=drone,
                payload_kg=req.payload_kg,
                conditions=req.conditions,
                heading_deg=req.heading_deg,
            )
        ),
    )

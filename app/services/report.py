"""Routing sorties as response objects: every leg as the cost model prices it, the
schedule, and the reported precision of masses and clock times."""

from __future__ import annotations

import contextlib
import math
from collections.abc import Callable
from dataclasses import dataclass
from datetime import datetime
from typing import Any

import numpy as np

import routing
from app.schemas.routes import (
    LegOut,
    PlanRequest,
    PlanResponse,
    ScheduleOut,
    ScheduleStopOut,
    SortieOut,
    UnservedOut,
    clock_at,
)
from app.services.airspace import leg_paths, unserved_reason
from energy import InfeasibleError
from energy.margins import (
    payload_capacity_kg,
    payload_limit_field,
    thrust_to_weight,
)


def finite(x: float | None) -> float | None:
    return None if x is None or not math.isfinite(x) else float(x)


def _sortie_out(
    data: routing.ProblemData,
    labels: list[str],
    ids: list[str],
    s: routing.Sortie,
    place: _Place,
    path_of: Callable[[int, int, float | None], tuple[Any, float | None]],
) -> SortieOut:
    """One sortie, built once: every leg as the cost model prices it exactly, with its
    path and (``place.timed``) its times, and the schedule's hover for windows added."""
    t = s.vehicle_type
    vt = data.vehicle_types[t]
    price = data.cost.price_sortie(t, s.stops)
    ts = place.timed
    departs = arrives = [None] * len(price.legs)
    energy_j, flight_s, breakdown = price.energy_j, price.time_s, price.energy_breakdown_j
    if ts is not None:
        # Each leg is the cruise between the climb after one stop and the next arrival.
        departs = [ts.start_s + data.cost.takeoff_time_s(t), *(st.depart_s for st in ts.stops)]
        arrives = [*(st.arrive_s for st in ts.stops), ts.end_s - data.cost.landing_time_s(t)]
        if ts.wait_energy_j > 0:
            energy_j += ts.wait_energy_j
            flight_s = ts.end_s - ts.start_s
            if breakdown is not None:
                breakdown = {**breakdown, "hover": breakdown["hover"] + ts.wait_energy_j}
    legs = []
    for leg, dep, arr in zip(price.legs, departs, arrives, strict=True):
        path, heading = path_of(leg.start, leg.end, leg.track_deg)
        legs.append(LegOut(
            from_=ids[leg.start],
            to=ids[leg.end],
            distance_m=leg.distance_m,
            mass_kg=leg.mass_kg,
            payload_kg=leg.payload_kg,
            speed_mps=leg.ground_speed_mps,
            ground_speed_mps=leg.ground_speed_mps,
            pitch_deg=leg.pitch_deg,
            energy_j=leg.energy_j,
            time_s=leg.time_s,
            airspeed_mps=leg.airspeed_mps,
            heading_deg=heading,
            rotor_speed_fraction=leg.rotor_speed_fraction,
            thrust_margin=None if vt.drone is None else thrust_to_weight(vt.drone, leg.mass_kg),
            depart_s=dep,
            arrive_s=arr,
            path=path,
        ))
    return SortieOut(
        drone=labels[t],
        fleet_index=t,
        depot=place.depot,
        vehicle=place.vehicle,
        sortie_of_vehicle=place.sortie_of_vehicle,
        stops=[ids[i] for i in s.stops],
        payload_kg=price.payload_kg,
        energy_j=energy_j,
        distance_m=price.distance_m,
        flight_time_s=flight_s,
        battery_fraction=energy_j / vt.usable_energy_j,
        energy_breakdown_j=breakdown,
        legs=legs,
        start_s=None if ts is None else ts.start_s,
        end_s=None if ts is None else ts.end_s,
        vehicle_id=place.vehicle_id,
    )


@dataclass(frozen=True)
class _Place:
    """Where a sortie sits: its drone, its number on that drone, its times (if timed)."""

    vehicle: int
    sortie_of_vehicle: int
    vehicle_id: str | None
    timed: Any
    depot: str | None


def report_sorties(
    req: PlanRequest,
    data: routing.ProblemData,
    labels: list[str],
    ids: list[str],
    sorties: list[routing.Sortie],
    schedule: Any = None,
    *,
    drones: list[int] | None = None,
    repair: bool = True,
    pins: dict[int, int | str] | None = None,
    depot: str | None = None,
) -> tuple[list[SortieOut], Any, list[ScheduleOut]]:
    """Every sortie reported once, with its legs' paths and its schedule, and the drones'
    days: ``(sorties, schedule, per-drone ScheduleOut list)``.

    ``schedule`` is the solve's own (timed plans); otherwise one is built here (evaluate:
    on the given ``drones`` when named, and without ``repair``, so the sorties are checked
    as given). Drone numbers are spread round-robin within each type unless the schedule
    (or, for a sortie it does not time, ``pins``: a sortie index's requested ``vehicle``)
    says otherwise; ``depot`` is every sortie's hub (several depots).
    """
    from routing.time.schedule import build_schedule

    # Every sortie's exact price in vectorised passes (a plan's thousand sorties in wind),
    # before each is reported from the cache; one that cannot be flown is named below.
    with contextlib.suppress(InfeasibleError):
        data.cost.price_sorties((s.vehicle_type, tuple(s.stops)) for s in sorties)
    if schedule is None:
        schedule = build_schedule(data, sorties, drones, repair=repair)
    offsets = np.cumsum([0, *(vt.count for vt in data.vehicle_types)]).tolist()
    where = {(s.vehicle_type, tuple(s.stops)): k for k, s in enumerate(sorties)}
    timed: dict[int, int] = {}  # the schedule's sortie -> the reported one
    for n, ts in enumerate(schedule.sorties):
        k = where.get((ts.sortie.vehicle_type, tuple(ts.sortie.stops)))
        if k is not None:  # repaired: the solve's own schedule always matches its sorties
            timed[n] = k
    nth = {timed[n]: i for day in schedule.drones
           for i, n in enumerate(n for n in day.sorties if n in timed)}  # fmt: skip
    times = {k: schedule.sorties[n] for n, k in timed.items()}
    path_of = leg_paths(req)
    per_type = [0] * len(data.vehicle_types)
    out = []
    for k, s in enumerate(sorties):
        t = s.vehicle_type
        j, count = per_type[t], data.vehicle_types[t].count
        per_type[t] += 1
        vehicle, vehicle_id = int(offsets[t] + j % count), None
        pin = (pins or {}).get(k)
        if isinstance(pin, int):
            vehicle = pin
        elif isinstance(pin, str):
            vehicle_id = pin
        if (ts := times.get(k)) is not None:
            vehicle_id, vehicle = ts.vehicle, int(offsets[t] + ts.drone)
        place = _Place(vehicle, nth.get(k, j // count), vehicle_id, ts, depot)
        out.append(_sortie_out(data, labels, ids, s, place, path_of))
    return out, schedule, _days(schedule, timed, offsets, ids)


def _days(schedule: Any, timed: dict[int, int], offsets: list[int], ids: list[str]):
    """Each drone's day of the schedule, its sorties numbered as reported."""
    days = []
    for day in schedule.drones:
        mine = [n for n in day.sorties if n in timed]
        days.append(
            ScheduleOut(
                vehicle_id=day.vehicle,
                vehicle=int(offsets[day.vehicle_type] + day.drone),
                fleet_index=day.vehicle_type,
                sorties=[timed[n] for n in mine],
                start_s=day.start_s,
                end_s=day.end_s,
                flight_time_s=day.flight_s,
                stops=[
                    ScheduleStopOut(id=ids[st.delivery], sortie=timed[n], arrive_s=st.arrive_s,
                                    wait_s=st.wait_s, hover_wait_s=st.wait_s,
                                    depart_s=st.depart_s)
                    for n in mine
                    for st in schedule.sorties[n].stops
                ],
            )
        )
    return days


def response_totals(
    req: PlanRequest,
    evaluation: routing.Evaluation,
    sorties: list[SortieOut],
    days: list[ScheduleOut],
    makespan_s: float | None,
    wait_energy_j: float,
) -> dict[str, Any]:
    """The fields of a :class:`PlanResponse` that sum up its sorties, one rule for a plan,
    an evaluation and a several-depot plan: the evaluated energy plus the schedule's hover
    for windows, the evaluated distance, the sorties' flight times, the drones' days."""
    return {
        "objective": req.objective,
        "total_energy_j": evaluation.total_energy_j + wait_energy_j,
        "makespan_s": makespan_s,
        "schedule": days,
        "total_distance_m": evaluation.total_distance_m,
        "total_flight_time_s": sum(s.flight_time_s for s in sorties),
        "sorties": sorties,
    }


# Reported precision: far below any physical meaning, far above float noise, so a payload of
# 7.8 kg reads 7.8, not 7.800000000000001, and an arrival at 1800 s reads 1800.0, not
# 1799.9999999999998 (the checks themselves compare with tolerances, routing.check).
MASS_DECIMALS = 9  # 1e-9 kg, a microgram
CLOCK_DECIMALS = 9  # nanoseconds: far above float noise (1e-13 s at 1800 s)


def reported(resp: PlanResponse, start: datetime | None = None) -> PlanResponse:
    """``resp`` as reported: masses and times rounded, ``*_at`` clock times filled.

    Only quantities that are sums or differences of inputs (payloads, masses, the clock
    times of the schedule) are rounded; energies, distances and durations keep every digit,
    so the totals still equal the sums of their parts exactly. With ``start`` (the
    request's ``start_time``) every ``*_s`` time also gets its ``*_at`` twin.
    """
    for s in resp.sorties:
        s.payload_kg = round(s.payload_kg, MASS_DECIMALS)
        s.start_s = _clock(s.start_s)
        s.end_s = _clock(s.end_s)
        s.start_at, s.end_at = clock_at(start, s.start_s), clock_at(start, s.end_s)
        for leg in s.legs:
            leg.payload_kg = round(leg.payload_kg, MASS_DECIMALS)
            leg.mass_kg = round(leg.mass_kg, MASS_DECIMALS)
            leg.depart_s = _clock(leg.depart_s)
            leg.arrive_s = _clock(leg.arrive_s)
            leg.depart_at = clock_at(start, leg.depart_s)
            leg.arrive_at = clock_at(start, leg.arrive_s)
    for day in resp.schedule or []:
        day.start_s, day.end_s = _clock(day.start_s), _clock(day.end_s)
        day.start_at, day.end_at = clock_at(start, day.start_s), clock_at(start, day.end_s)
        for st in day.stops:
            st.arrive_s, st.depart_s = _clock(st.arrive_s), _clock(st.depart_s)
            st.wait_s, st.hover_wait_s = _clock(st.wait_s), _clock(st.hover_wait_s)
            st.arrive_at = clock_at(start, st.arrive_s)
            st.depart_at = clock_at(start, st.depart_s)
    resp.makespan_s = _clock(resp.makespan_s)
    resp.makespan_at = clock_at(start, resp.makespan_s)
    resp.start_time = None if start is None else start.isoformat()
    return resp


def _clock(t: float | None) -> float | None:
    # round() keeps -0.0 and tiny negatives from sums; a clock time is never below 0.
    return None if t is None else max(0.0, round(t, CLOCK_DECIMALS))


def with_payload_limit(data: routing.ProblemData, reason: str) -> str:
    """A payload reason with the limit that sets each drone's payload capacity named (the
    planner's ``max_payload_kg`` is that capacity: the MTOW or a margin may set it)."""
    if not reason.startswith("payload "):
        return reason
    limits = sorted({payload_limit(vt) for vt in data.vehicle_types})
    return f"{reason} (set by {'; '.join(limits)})"


def payload_limit(vt: routing.VehicleType) -> str:
    """Which limit sets a type's payload capacity, named by its field."""
    if vt.drone is None:
        return "max_payload_kg"
    if vt.max_payload_kg < payload_capacity_kg(vt.drone) * (1 - 1e-9):
        return (
            "the rotors' margins in these conditions: hover, climb or descent within "
            "max_rotor_speed_radps, or a headwind cruise within max_pitch_deg and "
            "max_cruise_rotor_speed_fraction"
        )
    return payload_limit_field(vt.drone)


def unserved_out(
    req: PlanRequest, data: routing.ProblemData, ids: list[str], unserved: list[tuple[int, str]]
) -> list[UnservedOut]:
    """The solve's unserved deliveries as reported: each reason with its zone (inside or
    behind a no-fly zone) or the limit that sets the payload capacity named."""
    return [
        UnservedOut(id=ids[i], reason=unserved_reason(req, i, with_payload_limit(data, r)))
        for i, r in unserved
    ]

"""An independent check of a plan's times: windows, hover, swaps, shifts and every leg.

It shares nothing with :mod:`routing.time.schedule` or the cost model's time functions: each leg's
time is recomputed as distance / ground speed, the ground speed straight from the energy core
(V*(m) by the paper's scaling law in still air without avionics, else
``energy.cruise_in_wind`` for the leg's track); climb and descent times are altitude / rate
from the problem's conditions; waiting is priced with ``energy.vertical.segment_power_w``
(hover, in the wind). Tests run it on every plan.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

from routing.model.problem_data import ProblemData

# Tolerance of time comparisons: absolute (s) plus relative to the clock value.
ABS_TOL_S = 1e-6
REL_TOL = 1e-9
# Battery check tolerance (relative), as loose as the plan evaluator's.
ENERGY_REL_TOL = 1e-9


@dataclass(frozen=True)
class ScheduleCheck:
    """Every violation found, and the recomputed makespan and waiting energy."""

    violations: tuple[str, ...]
    makespan_s: float
    wait_energy_j: float

    @property
    def feasible(self) -> bool:
        return not self.violations


def _close(a: float, b: float) -> bool:
    return abs(a - b) <= ABS_TOL_S + REL_TOL * max(abs(a), abs(b))


def _leg_s(data: ProblemData, t: int, mass_kg: float, i: int, j: int) -> float:
    """Flight time of leg i -> j at ``mass_kg``: each segment of a bent leg at its own
    ground speed (recomputed by the energy core, not read from the cost model)."""
    leg = float(data.distance_m[i, j])
    if leg <= 0:
        return 0.0
    if data.leg_segments is None or data.leg_segments.index[i, j] < 0:
        return leg / _ground_speed_mps(data, t, mass_kg, i, j)
    lengths, tracks = data.leg_segments.of_leg(i, j, leg, 0.0)
    return float(sum(d / _ground_speed_mps(data, t, mass_kg, i, j, float(tr))
                     for d, tr in zip(lengths, tracks, strict=True) if d > 0))  # fmt: skip


def _ground_speed_mps(data: ProblemData, t: int, mass_kg: float, i: int, j: int,
                      track_deg: float | None = None) -> float:
    vt = data.vehicle_types[t]
    drone = vt.drone
    if drone is None:
        raise ValueError(f"vehicle type {vt.name!r} has no drone, so no speeds to check")
    wind = data.conditions.wind
    if wind.speed_mps == 0.0 and float(drone.avionics_power_w) == 0.0:
        from energy import solve_optimum

        return solve_optimum(drone).speed_mps(mass_kg)
    from energy import cruise_in_wind

    if track_deg is not None:
        track = track_deg
    else:
        track = 0.0 if data.track_deg is None else float(data.track_deg[i, j])
    return float(cruise_in_wind(drone, mass_kg, track, wind).ground_speed_mps)


def evaluate_schedule(data: ProblemData, schedule, served: set[int] | None = None) -> ScheduleCheck:
    """Recompute every time of ``schedule`` (a :class:`routing.time.schedule.Schedule`).

    Parameters
    ----------
    data
        The problem.
    schedule
        The plan in time: sorties with drone labels, take-off and landing, and at each stop
        arrival, wait and departure.
    served
        Deliveries that must each be flown exactly once (default: every delivery not listed
        in ``schedule.unserved``).

    Returns
    -------
    ScheduleCheck
        The violations (empty when every time is consistent and every limit is met).
    """
    out: list[str] = []
    cond = data.conditions
    alt = float(cond.cruise_altitude_m or 0.0)
    vertical_s = (alt / cond.climb_rate_mps, alt / cond.descent_rate_mps)
    wait_energy_total = 0.0
    seen: dict[int, int] = {}
    per_drone: dict[str, list] = {}
    labels: dict[str, tuple[int, int]] = {}
    for n, ts in enumerate(schedule.sorties):
        t = ts.sortie.vehicle_type
        vt = data.vehicle_types[t]
        tag = f"sortie {n} ({ts.vehicle})"
        if not (ts.vehicle.startswith(f"{vt.name}#") and 0 <= ts.drone < vt.count):
            out.append(f"{tag}: not a drone of type {vt.name} (count {vt.count})")
        if labels.setdefault(ts.vehicle, (t, ts.drone)) != (t, ts.drone):
            out.append(f"{tag}: label {ts.vehicle} names two different drones")
        per_drone.setdefault(ts.vehicle, []).append(ts)
        if [s.delivery for s in ts.stops] != list(ts.sortie.stops):
            out.append(f"{tag}: timed stops differ from the sortie's stops")
            continue
        wait_energy_total += _check_sortie(data, ts, tag, vertical_s, seen, out)
    _check_drones(data, per_drone, out)
    _check_served(data, schedule, served, seen, out)
    makespan = max((s.end_s for s in schedule.sorties), default=0.0)
    if not _close(makespan, schedule.makespan_s):
        out.append(f"makespan {schedule.makespan_s:.3f} s, recomputed {makespan:.3f} s")
    for value in (makespan, wait_energy_total):
        if not math.isfinite(value):
            out.append("a non-finite time or energy")
    return ScheduleCheck(tuple(out), makespan, wait_energy_total)


def _check_sortie(data: ProblemData, ts, tag: str, vertical_s: tuple[float, float],
                  seen: dict[int, int], out: list[str]) -> float:
    """Re-fly one timed sortie: every arrival, wait and departure, the landing, the waiting
    energy and the battery; violations appended to ``out``; returns its waiting energy."""
    climb_s, descent_s = vertical_s
    t = ts.sortie.vehicle_type
    vt = data.vehicle_types[t]
    q = data.payloads_kg
    if ts.start_s < -ABS_TOL_S:
        out.append(f"{tag}: takes off at {ts.start_s:.3f} s, before the plan starts")
    on_board = float(sum(q[s] for s in ts.sortie.stops))
    clock = ts.start_s + climb_s
    here = 0
    wait_energy = 0.0
    for st in ts.stops:
        j = st.delivery
        seen[j] = seen.get(j, 0) + 1
        mass = vt.empty_mass_kg + on_board
        leg = float(data.distance_m[here, j])
        clock += _leg_s(data, t, mass, here, j)
        if not _close(st.arrive_s, clock):
            out.append(
                f"{tag}: arrives at {data.names[j]} at {st.arrive_s:.3f} s, but the leg "
                f"of {leg:.1f} m at its ground speed arrives at {clock:.3f} s"
            )
        wait_energy += _check_visit(data, st, vt, mass, tag, vertical_s, out)
        clock = st.depart_s
        on_board -= float(q[j])
        here = j
    leg = float(data.distance_m[here, 0])
    if ts.stops:
        clock += _leg_s(data, t, vt.empty_mass_kg, here, 0)
    clock += descent_s
    if not _close(ts.end_s, clock):
        out.append(f"{tag}: lands at {ts.end_s:.3f} s, recomputed {clock:.3f} s")
    if not _close(ts.wait_energy_j, wait_energy) and abs(ts.wait_energy_j - wait_energy) > (
        1e-6 * max(1.0, wait_energy)
    ):
        out.append(
            f"{tag}: waiting energy {ts.wait_energy_j:.6g} J, recomputed {wait_energy:.6g} J"
        )
    flight = data.cost.price_sortie(t, ts.sortie.stops).energy_j
    if flight + wait_energy > vt.usable_energy_j * (1 + ENERGY_REL_TOL):
        out.append(
            f"{tag}: flight {flight:.6g} J plus waiting {wait_energy:.6g} J exceeds the "
            f"usable battery {vt.usable_energy_j:.6g} J"
        )
    return wait_energy


def _check_visit(data: ProblemData, st, vt, mass: float, tag: str,
                 vertical_s: tuple[float, float], out: list[str]) -> float:
    """One stop's wait, window and departure; returns the energy of its wait (J)."""
    climb_s, descent_s = vertical_s
    j = st.delivery
    wait_energy = 0.0
    if st.wait_s < -ABS_TOL_S:
        out.append(f"{tag}: negative wait {st.wait_s:.3f} s at {data.names[j]}")
    visit = st.arrive_s + st.wait_s
    if visit < float(data.earliest_s[j]) - ABS_TOL_S:
        out.append(
            f"{tag}: visits {data.names[j]} at {visit:.3f} s, "
            f"{data.earliest_s[j] - visit:.3f} s before earliest_s"
        )
    if visit > float(data.latest_s[j]) + ABS_TOL_S:
        out.append(
            f"{tag}: visits {data.names[j]} at {visit:.3f} s, "
            f"{visit - data.latest_s[j]:.3f} s after latest_s"
        )
    if st.wait_s > 0:
        from energy.vertical import segment_power_w

        wind = data.conditions.wind.speed_mps
        wait_energy += st.wait_s * float(segment_power_w(vt.drone, mass, 0.0, wind))
    expect = visit + descent_s + float(data.hover_s[j]) + climb_s
    if not _close(st.depart_s, expect):
        out.append(
            f"{tag}: leaves {data.names[j]} at {st.depart_s:.3f} s; descent, hover_s "
            f"and climb after the visit start give {expect:.3f} s"
        )
    return wait_energy


def _check_drones(data: ProblemData, per_drone: dict[str, list], out: list[str]) -> None:
    """Each drone's battery swaps between sorties and its shift."""
    for label, flights in sorted(per_drone.items()):
        vt = data.vehicle_types[flights[0].sortie.vehicle_type]
        flights = sorted(flights, key=lambda s: s.start_s)
        for a, b in itertools.pairwise(flights):
            gap = b.start_s - a.end_s
            if gap < float(vt.battery_swap_s) - ABS_TOL_S - REL_TOL * b.start_s:
                out.append(
                    f"{label}: {gap:.3f} s between landing at {a.end_s:.3f} s and the next "
                    f"take-off, less than battery_swap_s {vt.battery_swap_s:.3f} s"
                )
        if vt.shift_s is not None and flights[-1].end_s > vt.shift_s + ABS_TOL_S:
            out.append(
                f"{label}: lands at {flights[-1].end_s:.3f} s, after shift_s {vt.shift_s:.3f} s"
            )


def _check_served(data: ProblemData, schedule, served: set[int] | None,
                  seen: dict[int, int], out: list[str]) -> None:
    """Every delivery that must be flown is flown exactly once, the unserved never."""
    unserved = {i for i, _ in schedule.unserved}
    must = set(range(1, data.num_deliveries + 1)) - unserved if served is None else served
    for i in sorted(must | set(seen)):
        count = seen.get(i, 0)
        if i in must and count != 1:
            out.append(f"delivery {data.names[i]} flown {count} times, expected once")
        elif i not in must and count:
            out.append(f"delivery {data.names[i]} is unserved but flown {count} times")

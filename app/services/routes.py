"""POST /v1/routes/plan and /v1/routes/evaluate as plain functions: request in, plan out.

Resolves each fleet entry through the energy model, builds a :class:`routing.ProblemData`
with the request's conditions, windows and fleet times, solves it (or takes the given
sorties), and reports every leg and stop as the routing cost model prices it
(``data.cost.price_sortie``): the service computes no energy of its own. The baselines
re-plan for shortest distance and fly that plan with the same cost model, at optimal speeds
and at one fixed airspeed.
"""

from __future__ import annotations

import contextlib
import dataclasses
import hashlib
import math
import time
from collections import Counter, OrderedDict
from datetime import datetime
from types import SimpleNamespace

import numpy as np
import shapely

import routing
from app.schemas.routes import (
    BaselinesOut,
    EvaluateRequest,
    LegOut,
    PlanRequest,
    PlanResponse,
    ScheduleOut,
    ScheduleStopOut,
    SortieOut,
    UnservedOut,
    clock_at,
)
from energy import (
    Drone,
    InfeasibleError,
    get_drone,
    optimum_at_mass,
    solve_optimum,
)
from energy.conditions import FlightConditions
from energy.constants import EARTH_RADIUS_M
from energy.margins import (
    payload_capacity_kg,
    payload_limit_field,
    thrust_limited_takeoff_mass_kg,
    thrust_to_weight,
)
from routing.model.airspace import LegTable, leg_table
from routing.model.budget import Budget
from routing.model.cost_model import great_circle_m, track_deg_geo, track_deg_planar


def distance_matrix_m(req: PlanRequest) -> np.ndarray:
    """Leg lengths (m): the given matrix, great-circle (haversine) or planar."""
    if req.distance_matrix_m is not None:
        return np.asarray(req.distance_matrix_m, dtype=float)
    places = [req.depot, *req.deliveries]
    if req.depot.kind == "geo":
        lat = np.array([p.lat for p in places], dtype=float)
        lon = np.array([p.lon for p in places], dtype=float)
        return great_circle_m(lat[:, None], lon[:, None], lat[None, :], lon[None, :])
    xy = np.array([[p.x_m, p.y_m] for p in places], dtype=float)
    return np.sqrt(((xy[:, None, :] - xy[None, :, :]) ** 2).sum(axis=2))


def track_matrix_deg(req: PlanRequest) -> np.ndarray | None:
    """Ground-track direction of every leg (deg from north), or None for matrix input.

    Great-circle initial bearing for lat/lon, ``atan2(dx, dy)`` for planar (x east, y north).
    """
    if req.distance_matrix_m is not None:
        return None
    places = [req.depot, *req.deliveries]
    if req.depot.kind == "geo":
        return track_deg_geo([p.lat for p in places], [p.lon for p in places])
    return track_deg_planar([p.x_m for p in places], [p.y_m for p in places])


def _resolve_fleet(req: PlanRequest) -> tuple[list[Drone], list[routing.VehicleType], list[str]]:
    drones, types, labels = [], [], []
    for i, entry in enumerate(req.fleet):
        try:
            drone = get_drone(entry.drone)
        except KeyError as exc:  # the schema checks presets; this guards direct callers
            raise InfeasibleError(str(exc.args[0]), field=f"fleet.{i}.drone") from None
        try:
            opt = solve_optimum(drone)
        except InfeasibleError as exc:
            raise InfeasibleError(str(exc), field=f"fleet.{i}.drone.{exc.field}") from None
        top = thrust_limited_takeoff_mass_kg(drone)
        if top is not None and top < drone.empty_mass_kg:
            raise InfeasibleError(
                f"fleet[{i}]: the rotors cannot fly the empty drone within their margins "
                f"({drone.empty_mass_kg:.6g} kg > {top:.6g} kg: min_thrust_to_weight "
                "and max_cruise_rotor_speed_fraction)",
                field=f"fleet.{i}.drone",
            )
        # The MTOW and the thrust margins may cap the payload below max_payload_kg.
        payload = payload_capacity_kg(drone)
        drones.append(drone)
        labels.append(entry.drone if isinstance(entry.drone, str) else drone.name)
        types.append(
            routing.VehicleType(
                name=labels[-1],
                c_j_per_m_per_kg=opt.c_j_per_m_per_kg,
                empty_mass_kg=drone.empty_mass_kg,
                max_payload_kg=payload,
                usable_energy_j=drone.usable_energy_j,
                count=entry.count,
                max_sorties=req.max_sorties_per_drone,
                drone=drone,
                battery_swap_s=entry.battery_swap_s,
                shift_s=entry.shift_s,
            )
        )
    return drones, types, labels


def check_admissible(req: PlanRequest) -> None:
    """Raise what :func:`plan` or :func:`evaluate` would about the fleet and given sorties.

    Every fleet entry is resolved (an unknown preset, no feasible optimum, rotors that
    cannot lift the empty drone: ``fleet.i.drone``) and an evaluate request's sorties are
    matched to the fleet and the delivery ids (``sorties.i.drone``, ``sorties.i.stops.j``),
    without building the problem: what ``POST /v1/jobs`` checks before its 202.

    Raises
    ------
    InfeasibleError
        Naming the field.
    """
    _, types, labels = _resolve_fleet(req)
    if isinstance(req, EvaluateRequest):
        # The vehicle checks read only the fleet's types of the problem: no need to build it.
        fleet = SimpleNamespace(vehicle_types=tuple(types))
        _given_sorties(fleet, req, labels, [req.depot.id, *(d.id for d in req.deliveries)])


def _finite(x: float | None) -> float | None:
    return None if x is None or not math.isfinite(x) else float(x)


# A leg that cannot be flown (into or out of a no-fly zone) is priced at this length: finite
# for the solvers, beyond any battery, so the delivery comes out unserved, and its reason is
# then replaced by the zone's (AirspaceLegs.reason).
BLOCKED_LEG_M = 1e9


@dataclasses.dataclass
class AirspaceLegs:
    """The request's legs around its no-fly zones: built once, read by pricing and output.

    Coordinates are projected to planar metres about the depot for lat/lon requests (the
    equirectangular projection the maps use, well under 1 % at city scale); paths are
    answered back in the request's coordinates.
    """

    table: LegTable
    reasons: dict[int, str]
    geo: bool
    origin: tuple[float, float]
    scale: tuple[float, float]

    @staticmethod
    def of(req: PlanRequest, conditions: FlightConditions) -> AirspaceLegs | None:
        """The request's airspace legs (cached on the request), or None without zones.

        Raises
        ------
        InfeasibleError
            Zones with a distance matrix or in wind (``airspace``), or the depot inside a
            zone (``airspace.no_fly_zones.k``).
        """
        if req.airspace is None or not req.airspace.no_fly_zones:
            return None
        cached = getattr(req, "_airspace_legs", None)
        if cached is not None:
            return cached
        if req.distance_matrix_m is not None:
            raise InfeasibleError("no-fly zones need coordinates (lat/lon or x_m/y_m), not a "
                                  "distance_matrix_m", field="airspace")  # fmt: skip
        if not conditions.calm:
            raise InfeasibleError(
                "no-fly zones in wind are not priced yet (each path segment needs its own "
                "heading); drop conditions.wind or the airspace",
                field="airspace",
            )
        geo = req.depot.kind == "geo"
        places = [req.depot, *req.deliveries]
        if geo:
            origin = (float(req.depot.lon), float(req.depot.lat))
            ky = EARTH_RADIUS_M * math.pi / 180.0
            scale = (ky * math.cos(math.radians(origin[1])), ky)
            raw = [(p.lon, p.lat) for p in places]
        else:
            origin, scale = (0.0, 0.0), (1.0, 1.0)
            raw = [(p.x_m, p.y_m) for p in places]
        legs = AirspaceLegs(None, {}, geo, origin, scale)  # type: ignore[arg-type]
        xy = legs.project(np.asarray(raw, dtype=float))
        zones = []
        for z in req.airspace.no_fly_zones:
            polys = [shapely.Polygon(legs.project(np.asarray(r[0], float)[:, :2]),
                                     [legs.project(np.asarray(h, float)[:, :2]) for h in r[1:]])
                     for r in z.rings()]  # fmt: skip
            zones.append((z.id, shapely.make_valid(shapely.MultiPolygon(polys))))
        legs.table = leg_table(xy, zones, req.airspace.buffer_m)
        if 0 in legs.table.inside:
            zid = legs.table.inside[0]
            k = next(k for k, z in enumerate(req.airspace.no_fly_zones) if z.id == zid)
            raise InfeasibleError(
                f"the depot {req.depot.id!r} is inside no-fly zone {zid!r} (grown by buffer_m "
                f"{req.airspace.buffer_m:g} m); move the depot or the zone",
                field=f"airspace.no_fly_zones.{k}",
            )
        d = legs.table.distance_m
        for j in range(1, len(places)):
            if j in legs.table.inside:
                legs.reasons[j] = (f"inside no-fly zone {legs.table.inside[j]!r} (grown by "
                                   f"buffer_m {req.airspace.buffer_m:g} m)")  # fmt: skip
            elif not (np.isfinite(d[0, j]) and np.isfinite(d[j, 0])):
                around = ", ".join(repr(z) for z in legs.table.blocking_zones(0, j))
                legs.reasons[j] = ("unreachable from the depot without crossing no-fly zone "
                                   f"{around}")
        req._airspace_legs = legs
        return legs

    def project(self, lonlat_or_xy: np.ndarray) -> np.ndarray:
        """Request coordinates -> planar metres (identity for planar requests)."""
        a = np.asarray(lonlat_or_xy, dtype=float).reshape(-1, 2)
        if not self.geo:
            return a
        dlon = (a[:, 0] - self.origin[0] + 180.0) % 360.0 - 180.0
        return np.stack([dlon * self.scale[0], (a[:, 1] - self.origin[1]) * self.scale[1]], 1)

    def unproject(self, xy: list[tuple[float, float]]) -> list[list[float]]:
        """Planar metres -> request coordinates."""
        if not self.geo:
            return [[x, y] for x, y in xy]
        return [[self.origin[0] + x / self.scale[0], self.origin[1] + y / self.scale[1]]
                for x, y in xy]  # fmt: skip

    def distances(self, straight_m: np.ndarray) -> np.ndarray:
        """The leg table: ``straight_m`` where the straight leg is clear, else the path."""
        t = self.table
        out = np.where(t._straight, straight_m, t.distance_m)
        blocked = sorted(self.reasons)
        out[blocked, :] = BLOCKED_LEG_M
        out[:, blocked] = BLOCKED_LEG_M
        out[blocked, blocked] = 0.0
        return np.where(np.isfinite(out), out, BLOCKED_LEG_M)

    def path(self, i: int, j: int) -> list[list[float]]:
        """Leg ``i -> j`` as a polyline in the request's coordinates."""
        return self.unproject(self.table.path(i, j))


def fill_paths(req: PlanRequest, ids: list[str], sorties: list[SortieOut]) -> None:
    """Set every leg's ``path``: around the zones, else straight (none for a matrix)."""
    if req.distance_matrix_m is not None:
        return
    legs = getattr(req, "_airspace_legs", None)
    index = {k: n for n, k in enumerate(ids)}
    places = [req.depot, *req.deliveries]
    at = [[p.lon, p.lat] if p.kind == "geo" else [p.x_m, p.y_m] for p in places]
    for s in sorties:
        for leg in s.legs:
            i, j = index[leg.from_], index[leg.to]
            leg.path = legs.path(i, j) if legs is not None else [at[i], at[j]]
            if len(leg.path) > 2 and leg.heading_deg is not None:
                # Around a zone the leg sets off along its first segment, not straight.
                (x0, y0), (x1, y1) = leg.path[0], leg.path[1]
                if req.depot.kind == "geo":
                    leg.heading_deg = float(track_deg_geo([y0, y1], [x0, x1])[0, 1])
                else:
                    leg.heading_deg = float(track_deg_planar([x0, x1], [y0, y1])[0, 1])


def unserved_reason(req: PlanRequest, i: int, reason: str) -> str:
    """The reason delivery ``i`` is unserved: its no-fly zone's when it has one."""
    legs = getattr(req, "_airspace_legs", None)
    return legs.reasons.get(i, reason) if legs is not None else reason


def build_problem(
    req: PlanRequest,
) -> tuple[routing.ProblemData, list[Drone], list[routing.VehicleType], list[str], list[str]]:
    """(problem, drones, vehicle types, fleet labels, location ids) of a plan request.

    Raises
    ------
    InfeasibleError
        A fleet entry cannot fly (``field`` names it), wind is given with a distance matrix
        (no leg directions: ``conditions.wind``), or the conditions cannot be flown.
    """
    drones, types, labels = _resolve_fleet(req)
    ids = [req.depot.id, *(d.id for d in req.deliveries)]
    conditions = req.conditions.to_core() if req.conditions is not None else FlightConditions()
    track = track_matrix_deg(req)
    if track is None and not conditions.calm:
        raise InfeasibleError(
            "a wind needs the direction of every leg, which a distance_matrix_m does not "
            "give: use lat/lon or x_m/y_m coordinates, or drop conditions.wind",
            field="conditions.wind",
        )
    deliveries = req.deliveries
    windows = [d.time_window for d in deliveries]
    distance = distance_matrix_m(req)
    airspace = AirspaceLegs.of(req, conditions)
    if airspace is not None:
        distance = airspace.distances(distance)
    try:
        data = routing.ProblemData(
            distance_m=distance,
            payloads_kg=np.array([0.0, *(d.payload_kg for d in deliveries)]),
            vehicle_types=tuple(types),
            objective=req.objective,
            names=tuple(ids),
            conditions=conditions,
            track_deg=track,
            hover_s=np.array([0.0, *(d.hover_s for d in deliveries)]),
            earliest_s=np.array([0.0, *(0.0 if w is None else w.earliest_s for w in windows)]),
            latest_s=np.array(
                [
                    routing.model.problem_data.NO_WINDOW_LATEST_S,
                    *(routing.model.problem_data.NO_WINDOW_LATEST_S if w is None else w.latest_s
                      for w in windows),
                ]
            ),
            priority=np.array([0, *(d.priority for d in deliveries)], dtype=float),
        )
    except ValueError as exc:  # the schema checks the structure; this guards the rest
        raise InfeasibleError(str(exc), field="deliveries") from None
    # Build the price tables now, so unflyable conditions are a 422 here, not mid-solve;
    # and cap each payload where the rotors cannot hover, climb or descend with it.
    capped = [
        dataclasses.replace(vt, max_payload_kg=max(0.0, data.cost.payload_ceiling_kg(t)))
        if data.cost.payload_ceiling_kg(t) < vt.max_payload_kg
        else vt
        for t, vt in enumerate(types)
    ]
    if capped != types:
        types = capped
        data = dataclasses.replace(data, vehicle_types=tuple(types))
    return data, drones, types, labels, ids


def _fixed_speed_energy_j(
    data: routing.ProblemData, drones: list[Drone], sorties
) -> tuple[float | None, float | None, str]:
    """Energy of ``sorties`` flown at one fixed airspeed per drone: V* of a half-loaded drone.

    Priced by the cost model (stops, take-off and landing as in the plan).
    """
    speeds = []
    for t, drone in enumerate(drones):
        vt = data.vehicle_types[t]
        half = optimum_at_mass(drone, drone.empty_mass_kg + 0.5 * vt.max_payload_kg)
        speeds.append(half.speed_mps)
    total = 0.0
    for s in sorties:
        e = data.cost.fixed_airspeed_sortie_energy_j(
            s.vehicle_type, list(s.stops), speeds[s.vehicle_type]
        )
        if e is None or not math.isfinite(e):
            return None, None, "fixed airspeed infeasible for some leg's mass or wind"
        total += e
    uniq = sorted(set(round(x, 6) for x in speeds))
    note = "fixed airspeed = V* of each drone carrying half its max payload"
    return total, (uniq[0] if len(uniq) == 1 else None), note


def _cheapest_fleet_energy_j(data: routing.ProblemData, sorties) -> float | None:
    """Energy of ``sorties`` with each flown by its least-energy type (exactly priced).

    Sortie limits are kept: the sorties with most to gain choose first. None when some sortie
    fits no type.
    """
    limits = [vt.sortie_limit for vt in data.vehicle_types]
    options = []
    for s in sorties:
        load = float(sum(data.payloads_kg[i] for i in s.stops))
        prices = []
        for t, vt in enumerate(data.vehicle_types):
            if not vt.carries(load):
                continue
            e = data.cost.price_sortie(t, s.stops).energy_j
            if vt.within_battery(e):
                prices.append((e, t))
        if not prices:
            return None
        prices.sort()
        options.append(prices)
    order = sorted(
        range(len(options)),
        key=lambda k: -(options[k][-1][0] - options[k][0][0]) if len(options[k]) > 1 else 0.0,
    )
    used = [0] * len(limits)
    total = 0.0
    for k in order:
        for e, t in options[k]:
            if limits[t] is None or used[t] < limits[t]:
                used[t] += 1
                total += e
                break
        else:
            return None
    return total


# The baseline's partition by distance stops by nodes too (a work limit: the same baseline
# whatever the load, and bounded past a plan's deadline).
BASELINE_MAX_NODES = 200
# Candidates of up to this many stops are flown in their shortest order in the baseline
# (7! = 5,040 permutations, lengths only).
BASELINE_PERM_MAX = 6


def _baselines(
    req: PlanRequest,
    data: routing.ProblemData,
    drones: list[Drone],
    labels: list[str],
    result: routing.Result,
    main_energy_j: float,
    remaining_s: float,
) -> tuple[BaselinesOut, bool]:
    """The shortest-distance plan and the fixed-airspeed flight of it, priced like the plan.

    For an energy plan it is the set partitioning by distance of the plan's own candidate
    sorties (``Result.candidates``) when the method kept them, else a distance solve in
    ``remaining_s``; and whether that plan was proven optimal (so the baselines are
    exact and an exact plan's answer may be cached).
    """
    if req.objective != "energy":
        base = result
        source = f"by the {base.method} method"
    else:
        base = _distance_from_candidates(data, result, remaining_s)
        source = "partitioned by distance from the plan's own candidate sorties"
        if base is None:
            source = "by a distance solve of its own"
            base = routing.solve(data.with_objective("distance"), "auto", remaining_s,
                                 seed=req.solver.seed, deterministic=req.solver.deterministic)
            source += f" ({base.method} method)"
    served = {s for st in base.sorties for s in st.stops}
    base_eval = routing.evaluate(data, base.sorties, served=served)
    fixed_j, fixed_v, note = _fixed_speed_energy_j(data, drones, base.sorties)
    same_served = {i for i, _ in base.unserved} == {i for i, _ in result.unserved}
    base_j = base_eval.total_energy_j
    best_fleet_j = _cheapest_fleet_energy_j(data, base.sorties) if same_served else None
    fleet = Counter(labels[s.vehicle_type] for s in base.sorties)

    def saving(num: float | None, den: float | None) -> float | None:
        if not same_served or num is None or den is None or not den > 0:
            return None
        return _finite(1 - num / den)

    return BaselinesOut(
        shortest_distance_energy_j=_finite(base_j),
        shortest_distance_m=_finite(base_eval.total_distance_m),
        fixed_speed_energy_j=_finite(fixed_j),
        fixed_speed_mps=_finite(fixed_v),
        saving_vs_shortest_fraction=saving(main_energy_j, base_j),
        saving_vs_fixed_speed_fraction=saving(main_energy_j, fixed_j),
        routing_saving_fraction=saving(main_energy_j, best_fleet_j),
        fleet_choice_saving_fraction=saving(best_fleet_j, base_j),
        baseline_fleet=dict(sorted(fleet.items())),
        note=f"shortest-distance plan {source} ({base.status}), flown by "
        f"the drones in baseline_fleet; routing_saving_fraction compares it with each "
        f"sortie on its least-energy drone type; {note}",
    ), base.status == "optimal"


def _shorten(data: routing.ProblemData, best: dict) -> None:
    """Re-order each ``best`` entry ((type, set) → (length, order)) of at most
    ``BASELINE_PERM_MAX`` stops to its shortest order where that order fits the battery."""
    import itertools

    d = data.distance_m
    cm = data.cost
    groups: dict[tuple[int, int], list] = {}
    for key, (_, order) in best.items():
        if 2 <= len(order) <= BASELINE_PERM_MAX:
            groups.setdefault((key[0], len(order)), []).append(key)
    for (t, k), keys in groups.items():
        perms = np.array(list(itertools.permutations(range(k))), dtype=np.int64)
        sets = np.array([best[key][1] for key in keys], dtype=np.int64)
        nodes = sets[:, perms]  # (sets, perms, k)
        zero = np.zeros((*nodes.shape[:2], 1), dtype=np.int64)
        path = np.concatenate([zero, nodes, zero], axis=-1)
        length = d[path[..., :-1], path[..., 1:]].sum(axis=-1)
        pick = np.argmin(length, axis=1)
        rows = np.arange(len(keys))
        shortest = length[rows, pick]
        # Most sets are already in their shortest order: price only the others' batteries.
        own = np.array([best[key][0] for key in keys])
        better = np.flatnonzero(shortest < own * (1 - 1e-12))
        if not better.size:
            continue
        short = nodes[better, pick[better]]
        ok = cm.within_battery(t, cm.paths_energy_j(t, short[:, None, :])[:, 0])
        for r, row, fits in zip(better, short, ok, strict=True):
            order = [int(i) for i in row]
            if fits and data.can_fly(t, order):
                best[keys[r]] = (float(shortest[r]), tuple(order))


def _distance_from_candidates(
    data: routing.ProblemData, result: routing.Result, limit_s: float
) -> routing.Result | None:
    """The shortest-distance plan over ``result``'s candidate sorties and its own, serving
    what it serves (HiGHS, within ``limit_s`` or ``BASELINE_MAX_NODES`` nodes, from the
    plan's sorties), or None without candidates.

    Each candidate of up to ``BASELINE_PERM_MAX`` stops is flown in its shortest order
    (every permutation's length, then one battery check of that order, batched), else in
    the order its search found (feasible on the battery as flown): the baseline costs a
    partition solve, not a search past the plan's deadline. It is the shortest plan among
    those sorties, which may be a little longer than a distance solve's.
    """
    from routing.exact.partition import partition_pool

    if not result.candidates or not result.sorties:
        return None
    served = sorted({i for s in result.sorties for i in s.stops})
    local = {i: k + 1 for k, i in enumerate(served)}
    d = data.distance_m
    best: dict[tuple[int, tuple[int, ...]], tuple[float, tuple[int, ...]]] = {}
    plan = [(s.vehicle_type, tuple(s.stops)) for s in result.sorties]
    for t, order in (*plan, *result.candidates):
        if not all(i in local for i in order):
            continue
        path = (0, *order, 0)
        length = float(d[path[:-1], path[1:]].sum())
        key = (t, tuple(sorted(order)))
        if key not in best or length < best[key][0]:
            best[key] = (length, order)
    _shorten(data, best)
    keys = sorted(best)
    columns = [(t, tuple(local[i] for i in best[(t, s)][1]), best[(t, s)][0]) for t, s in keys]
    sub = data.with_objective("distance").subset([0, *served])
    where = {k: c for c, k in enumerate(keys)}
    start = [where[(t, tuple(sorted(o)))] for t, o in plan]
    _, out = partition_pool(sub, columns, max(0.05, limit_s), start=start,
                            max_nodes=BASELINE_MAX_NODES)
    if out is None or out.unserved:
        return None
    sorties = tuple(routing.Sortie(columns[c][0], tuple(served[i - 1] for i in columns[c][1]))
                    for c in out.chosen)
    return routing.Result(
        sorties=sorties, status="optimal" if out.optimal else "feasible",
        objective=out.objective, lower_bound=out.bound, method=result.method,
        method_reason="set partitioning by distance over the plan's candidate sorties",
        unserved=result.unserved,
    )


def _sortie_out(
    data: routing.ProblemData,
    labels: list[str],
    ids: list[str],
    s: routing.Sortie,
    vehicle: int,
    sortie_of_vehicle: int,
) -> SortieOut:
    """One sortie with every leg as the cost model prices it exactly."""
    t = s.vehicle_type
    vt = data.vehicle_types[t]
    price = data.cost.price_sortie(t, s.stops)
    legs = [
        LegOut(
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
            heading_deg=leg.track_deg,
            rotor_speed_fraction=leg.rotor_speed_fraction,
            thrust_margin=None if vt.drone is None else thrust_to_weight(vt.drone, leg.mass_kg),
        )
        for leg in price.legs
    ]
    return SortieOut(
        drone=labels[t],
        fleet_index=t,
        vehicle=vehicle,
        sortie_of_vehicle=sortie_of_vehicle,
        stops=[ids[i] for i in s.stops],
        payload_kg=price.payload_kg,
        energy_j=price.energy_j,
        distance_m=price.distance_m,
        flight_time_s=price.time_s,
        battery_fraction=price.energy_j / vt.usable_energy_j,
        energy_breakdown_j=price.energy_breakdown_j,
        legs=legs,
    )


def _sorties_out(
    data: routing.ProblemData, labels: list[str], ids: list[str], sorties
) -> list[SortieOut]:
    """Every sortie reported, with drone numbers spread round-robin within each type."""
    offsets = np.cumsum([0, *(vt.count for vt in data.vehicle_types)]).tolist()
    per_type = [0] * len(data.vehicle_types)
    out = []
    for s in sorties:
        t = s.vehicle_type
        k = per_type[t]
        per_type[t] += 1
        count = data.vehicle_types[t].count
        out.append(_sortie_out(data, labels, ids, s, int(offsets[t] + k % count), k // count))
    return out


def _fill_schedule(
    data: routing.ProblemData,
    ids: list[str],
    result_sorties,
    out: list[SortieOut],
    schedule=None,
    drones: list[int] | None = None,
    repair: bool = True,
):
    """Schedule hook (issue 12, H-time): fills start_s/end_s/vehicle/vehicle_id of each
    sortie, depart_s/arrive_s of each leg, and adds the hover for windows to the energies.

    ``schedule`` is the solve's own (timed plans); otherwise one is built here (evaluate:
    on the given ``drones`` when named, and without ``repair``, so the sorties are checked
    as given). Returns
    (schedule, per-drone ``ScheduleOut`` list).
    """
    from routing.time.schedule import build_schedule

    if schedule is None:
        schedule = build_schedule(data, result_sorties, drones, repair=repair)
    offsets = np.cumsum([0, *(vt.count for vt in data.vehicle_types)]).tolist()
    where = {(s.vehicle_type, tuple(s.stops)): k for k, s in enumerate(result_sorties)}
    timed = {}
    for n, ts in enumerate(schedule.sorties):
        k = where.get((ts.sortie.vehicle_type, tuple(ts.sortie.stops)))
        if k is None:  # repaired: the solve's own schedule always matches its sorties
            continue
        timed[n] = k
        so, t = out[k], ts.sortie.vehicle_type
        climb_s = data.cost.takeoff_time_s(t)
        descent_s = data.cost.landing_time_s(t)
        so.start_s, so.end_s = ts.start_s, ts.end_s
        so.vehicle_id, so.vehicle = ts.vehicle, int(offsets[t] + ts.drone)
        # Each leg is the cruise between the climb after one stop and the next arrival.
        departs = [ts.start_s + climb_s, *(st.depart_s for st in ts.stops)]
        arrives = [*(st.arrive_s for st in ts.stops), ts.end_s - descent_s]
        for leg, dep, arr in zip(so.legs, departs, arrives, strict=True):
            leg.depart_s, leg.arrive_s = dep, arr
        if ts.wait_energy_j > 0:
            so.energy_j += ts.wait_energy_j
            so.flight_time_s = ts.end_s - ts.start_s
            so.battery_fraction = so.energy_j / data.vehicle_types[t].usable_energy_j
            if so.energy_breakdown_j is not None:
                so.energy_breakdown_j["hover"] += ts.wait_energy_j
    days = []
    for day in schedule.drones:
        mine = [n for n in day.sorties if n in timed]
        for nth, n in enumerate(mine):
            out[timed[n]].sortie_of_vehicle = nth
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
    return schedule, days


# Exact answers of small plans, per worker process: a repeated request (a dashboard
# refreshing, a client retrying) is answered without building or solving the problem again.
# Only proven-optimal answers (baselines too) are kept: those depend on the request alone.
EXACT_CACHE_SIZE = 64
EXACT_CACHE_MAX_DELIVERIES = 50
_EXACT_ANSWERS: OrderedDict[str, PlanResponse] = OrderedDict()


def _answer_key(req: PlanRequest) -> str | None:
    """The exact-answer cache key of a small plan request (None: not cached)."""
    if len(req.deliveries) > EXACT_CACHE_MAX_DELIVERIES:
        return None
    blob = req.model_dump_json(by_alias=True)
    return hashlib.sha256(blob.encode()).hexdigest()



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


def _pin(data: routing.ProblemData, labels: list[str], k: int, t: int, vehicle):
    """(type, drone number within it) of given sortie ``k`` of fleet entry ``t`` pinned to
    ``vehicle`` ("<type>#<k>" or a fleet-wide index); (t, None) when not pinned.

    Raises
    ------
    InfeasibleError
        Naming ``sorties.k.vehicle`` when the fleet has no such drone of that entry: the
        index or ``#k`` beyond the entry's ``count``, or another drone's name.
    """
    from routing.time.schedule import label_offset

    if vehicle is None:
        return t, None
    types = data.vehicle_types
    offsets = np.cumsum([0, *(vt.count for vt in types)]).tolist()
    # Entries of the same drone (same label) share its numbering: any of them may fly it.
    same = [u for u in range(len(types)) if labels[u] == labels[t]]
    for u in same:
        if isinstance(vehicle, int) and offsets[u] <= vehicle < offsets[u + 1]:
            return u, vehicle - offsets[u]
        if isinstance(vehicle, str):
            name, _, tail = vehicle.rpartition("#")
            digits = tail.isascii() and tail.isdigit()
            number = int(tail) - label_offset(data, u) if digits else -1
            if name == types[u].name and 0 <= number < types[u].count:
                return u, number
    have = ", ".join(
        f"{types[u].name}#{label_offset(data, u)}..#{label_offset(data, u) + types[u].count - 1}"
        f" (vehicle {offsets[u]}..{offsets[u + 1] - 1})"
        for u in same
    )
    raise InfeasibleError(
        f"sortie {k}: vehicle {vehicle!r} is not a {labels[t]} of the fleet; its drones are "
        f"{have}",
        field=f"sorties.{k}.vehicle",
    )


def plan(req: PlanRequest, progress=None, started_at: float | None = None) -> PlanResponse:
    """POST /v1/routes/plan.

    Parameters
    ----------
    req
        The plan request.
    progress
        Optional callable receiving ``{"best_objective", "elapsed_s", "phase"}`` during the
        solve (see ``routing.solve``).
    started_at
        ``time.perf_counter()`` value the request started at (default now): the budget
        ``solver.time_limit_s`` counts from it, so a caller's own start-up is inside it.

    Raises
    ------
    InfeasibleError
        If a fleet entry's drone has no feasible optimum, or the conditions cannot be
        flown (``field`` names it).
    """
    t0 = time.perf_counter()
    # Jobs pass a progress hook and want to see the solve; repeated sync plans hit the cache.
    key = _answer_key(req) if progress is None else None
    if key is not None and (hit := _EXACT_ANSWERS.get(key)) is not None:
        _EXACT_ANSWERS.move_to_end(key)
        return hit.model_copy(update={"runtime_s": time.perf_counter() - t0})
    # The request's one budget (routing.model.budget): the solves get the limit less the
    # report's reserve, the main solve its share when a baseline solve follows, all counted
    # from the request's start.
    opts = req.solver
    budget = Budget.start(opts.time_limit_s, opts.deterministic)
    if started_at is not None:
        budget = Budget(budget.limit_s, float(started_at), budget.deterministic)
    data, drones, _, labels, ids = build_problem(req)
    solving = budget.shortened(
        max(0.05, budget.limit_s - budget.report_reserve_s(data.num_deliveries))
    )
    # An energy plan's baseline: partitioned by distance from the plan's own pool when the
    # method keeps one (then only the report's reserve is kept from the solve), else a
    # distance solve in the main solve's remainder.
    need_baseline = req.objective == "energy" and not routing.keeps_candidates(data)
    main_limit = solving.share("plan_main") if need_baseline else solving.limit_s
    result = routing.solve(data, opts.method, main_limit, seed=opts.seed, progress=progress,
                           deterministic=opts.deterministic, started_at=budget.t0)
    served = {s for st in result.sorties for s in st.stops}
    main_eval = routing.evaluate(data, result.sorties, served=served)
    # A deterministic request's baseline gets its share of the limit, not what the clock
    # leaves, so that it too is the same under any load.
    remaining = (max(0.05, solving.limit_s - main_limit) if budget.deterministic
                 else max(0.05, solving.remaining_s()))
    baselines, base_exact = _baselines(
        req, data, drones, labels, result, main_eval.total_energy_j, remaining
    )
    sorties_out = _sorties_out(data, labels, ids, result.sorties)
    fill_paths(req, ids, sorties_out)
    sched, days = _fill_schedule(
        data, ids, result.sorties, sorties_out, getattr(result, "schedule", None)
    )
    bound = _finite(result.lower_bound)
    answer = reported(PlanResponse(
        status=result.status,
        objective=req.objective,
        total_energy_j=main_eval.total_energy_j + sched.wait_energy_j,
        makespan_s=sched.makespan_s,
        schedule=days,
        total_distance_m=main_eval.total_distance_m,
        total_flight_time_s=sum(s.flight_time_s for s in sorties_out),
        lower_bound_j=bound if req.objective == "energy" else None,
        lower_bound=bound,
        gap=_finite(result.gap),
        method=result.method,
        method_reason=result.method_reason,
        stop_reason=result.stop_reason,
        bound_kind=result.bound_kind,
        runtime_s=budget.elapsed_s(),
        sorties=sorties_out,
        unserved=[
            UnservedOut(id=ids[i], reason=unserved_reason(req, i, _with_payload_limit(data, r)))
            for i, r in result.unserved
        ],
        baselines=baselines,
    ), req.start_time)
    if key is not None and result.status == "optimal" and base_exact:
        # Proven optimal, baselines included: the same request always gets this answer.
        _EXACT_ANSWERS[key] = answer
        while len(_EXACT_ANSWERS) > EXACT_CACHE_SIZE:
            _EXACT_ANSWERS.popitem(last=False)
    return answer


def _given_sorties(data: routing.ProblemData, req: EvaluateRequest, labels: list[str],
                   ids: list[str]):
    """The request's sorties as routing sorties, and each one's pinned drone number within
    its type (None: not pinned); unknown drones, stops or vehicles are a 422."""
    index = {name: i for i, name in enumerate(ids) if i > 0}
    fleet: dict[str, int] = {}
    for t, label in enumerate(labels):
        fleet.setdefault(label, t)
    out, drones = [], []
    for k, given in enumerate(req.sorties):
        if given.drone not in fleet:
            known = ", ".join(sorted(fleet))
            raise InfeasibleError(
                f"sortie {k}: drone {given.drone!r} is not in the fleet; use one of: {known}",
                field=f"sorties.{k}.drone",
            )
        stops = []
        for j, stop in enumerate(given.stops):
            if stop not in index:
                where = "the depot" if stop == ids[0] else "not a delivery id"
                raise InfeasibleError(
                    f"sortie {k}: stop {stop!r} is {where}; stops are delivery ids",
                    field=f"sorties.{k}.stops.{j}",
                )
            stops.append(index[stop])
        t, drone = _pin(data, labels, k, fleet[given.drone], given.vehicle)
        out.append(routing.Sortie(t, tuple(stops)))
        drones.append(drone)
    return out, drones


def _violations(
    data: routing.ProblemData,
    labels: list[str],
    ids: list[str],
    sorties,
    ev,
    numbers: list[int],
    lost: set[int],
) -> tuple[list[str], list[UnservedOut]]:
    """Every broken limit in planner's units (kg, Wh), naming sorties (by their number in
    the request, ``numbers``) and delivery ids."""
    out: list[str] = []
    for k, s, chk in zip(numbers, sorties, ev.sorties, strict=True):
        vt = data.vehicle_types[s.vehicle_type]
        if not chk.payload_ok:
            out.append(
                f"sortie {k} ({labels[s.vehicle_type]}): payload {chk.payload_kg:.6g} kg "
                f"exceeds the payload capacity {vt.max_payload_kg:.6g} kg "
                f"({_payload_limit(vt)})"
            )
        if not chk.battery_ok:
            out.append(
                f"sortie {k} ({labels[s.vehicle_type]}): needs {chk.energy_j / 3600:.6g} Wh, "
                f"more than the usable battery energy {vt.usable_energy_j / 3600:.6g} Wh"
            )
    seen = Counter(i for s in sorties for i in s.stops)
    unserved = []
    for i in range(1, data.num_deliveries + 1):
        if seen[i] == 0 and i not in lost:
            unserved.append(UnservedOut(id=ids[i], reason="not in any of the given sorties"))
            out.append(f"delivery {ids[i]} is not served")
        elif seen[i] > 1:
            out.append(f"delivery {ids[i]} is served {seen[i]} times, expected once")
    per_type = Counter(s.vehicle_type for s in sorties)
    for t, used in sorted(per_type.items()):
        limit = data.vehicle_types[t].sortie_limit
        if limit is not None and used > limit:
            out.append(
                f"{labels[t]}: {used} sorties, more than count × max_sorties_per_drone = {limit}"
            )
    return out, unserved


def _with_payload_limit(data: routing.ProblemData, reason: str) -> str:
    """A payload reason with the limit that sets each drone's payload capacity named (the
    planner's ``max_payload_kg`` is that capacity: the MTOW or a margin may set it)."""
    if not reason.startswith("payload "):
        return reason
    limits = sorted({_payload_limit(vt) for vt in data.vehicle_types})
    return f"{reason} (set by {'; '.join(limits)})"


def _payload_limit(vt: routing.VehicleType) -> str:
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


def evaluate(req: EvaluateRequest) -> PlanResponse:
    """POST /v1/routes/evaluate: price and check the request's own sorties.

    The same cost model as the planner prices every leg and stop; the answer has the plan's
    shape, with ``status`` ``feasible`` or ``infeasible`` and every broken limit in
    ``violations`` (unserved deliveries also in ``unserved``).

    Raises
    ------
    InfeasibleError
        For bad input: an unknown drone (``sorties.i.drone``) or stop id
        (``sorties.i.stops.j``), or a fleet or conditions that cannot be flown.
    """
    t0 = time.perf_counter()
    data, _, _, labels, ids = build_problem(req)
    given, pinned = _given_sorties(data, req, labels, ids)
    # A sortie the energy core cannot fly at all (e.g. a payload beyond the rotors) is a
    # violation, not bad input: it is named and left out of the priced sorties.
    with contextlib.suppress(InfeasibleError):
        # Every given sortie priced in one vectorised pass (thousands of sorties in wind);
        # one that cannot be flown is found and named sortie by sortie below.
        data.cost.price_sorties((s.vehicle_type, s.stops) for s in given)
    sorties, kept, unflyable = [], [], []
    for k, s in enumerate(given):
        try:
            data.cost.price_sortie(s.vehicle_type, s.stops)
        except InfeasibleError as exc:
            unflyable.append(f"sortie {k} ({labels[s.vehicle_type]}) cannot be flown: {exc}")
            continue
        sorties.append(s)
        kept.append(k)
    lost = {i for k, s in enumerate(given) if k not in kept for i in s.stops}
    ev = routing.evaluate(
        data, sorties, served=set(range(1, data.num_deliveries + 1)) - lost
    )
    violations, unserved = _violations(data, labels, ids, sorties, ev, kept, lost)
    violations = unflyable + violations
    # A stop no leg may reach (inside or behind a no-fly zone) is named with its zone.
    violations += [f"delivery {ids[i]}: {unserved_reason(req, i, '')}"
                   for i in sorted({i for st in sorties for i in st.stops})
                   if unserved_reason(req, i, "")]  # fmt: skip
    for i in sorted(lost):
        unserved.append(UnservedOut(id=ids[i], reason="its sortie cannot be flown"))
    sorties_out = _sorties_out(data, labels, ids, sorties)
    fill_paths(req, ids, sorties_out)
    for out, k in zip(sorties_out, kept, strict=True):
        vehicle = req.sorties[k].vehicle
        if isinstance(vehicle, int):
            out.vehicle = vehicle
        elif isinstance(vehicle, str):
            out.vehicle_id = vehicle
    sched, days = _fill_schedule(
        data, ids, sorties, sorties_out, None, [pinned[k] for k in kept], False
    )
    violations += [f"delivery {ids[i]}: {why}" for i, why in sched.unserved]
    return reported(PlanResponse(
        status="infeasible" if violations else "feasible",
        objective=req.objective,
        total_energy_j=ev.total_energy_j + sched.wait_energy_j,
        makespan_s=sched.makespan_s,
        schedule=days,
        total_distance_m=ev.total_distance_m,
        total_flight_time_s=sum(s.flight_time_s for s in sorties_out),
        method="given",
        method_reason="evaluate: the request's sorties, priced and checked by the "
        "planner's cost model",
        runtime_s=time.perf_counter() - t0,
        sorties=sorties_out,
        unserved=unserved,
        baselines=BaselinesOut(note="no baselines for a given plan"),
        violations=violations,
    ), req.start_time)

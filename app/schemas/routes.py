"""Request and response bodies of POST /v1/routes/plan (contract: Routes).

Shared by the HTTP route, ``droneroute plan`` and the job runner. Structural checks that a
field type cannot express (unique ids, one kind of location, the matrix size) are model
validators that raise errors located at the offending field, e.g.
``["deliveries", 3, "id"]``.
"""

from __future__ import annotations

from datetime import datetime, timedelta
from typing import Annotated, Any, Literal

from pydantic import (
    AwareDatetime,
    BaseModel,
    ConfigDict,
    Field,
    PrivateAttr,
    model_validator,
)

from app.schemas.energy import Conditions, DroneRef
from app.schemas.places import (  # noqa: F401  (re-exported: the plan's public names)
    _REQ,
    MAX_ZONE_VERTICES,
    MAX_ZONES,
    Airspace,
    Latitude,
    Location,
    Longitude,
    NoFlyZone,
    PlanarM,
    _located_error,
)
from energy import PRESETS

# The schema's absolute cap (a job's; the synchronous plan has its own, far lower, in
# app.settings: sync_plan_max_deliveries).
MAX_DELIVERIES = 10_000
MAX_FLEET_ENTRIES = 50
MAX_DEPOTS = 50
# Beyond this from the depot for every delivery, the coordinates are taken to be wrong.
SWAPPED_DISTANCE_M = 1_000_000.0

EXAMPLE_REQUEST: dict[str, Any] = {
    "depot": {"id": "hub", "lat": 38.54, "lon": -121.76},
    "deliveries": [
        {"id": "p1", "lat": 38.55, "lon": -121.74, "payload_kg": 1.2},
        {"id": "p2", "lat": 38.53, "lon": -121.73, "payload_kg": 2.5},
        {"id": "p3", "lat": 38.56, "lon": -121.78, "payload_kg": 0.8},
        {"id": "p4", "lat": 38.52, "lon": -121.79, "payload_kg": 3.0},
    ],
    "fleet": [{"drone": "octo-16", "count": 2}],
    "objective": "energy",
    "solver": {"method": "auto", "time_limit_s": 5},
}


class Depot(Location):
    """Where every sortie starts and ends."""


WINDOW_MAX_S = 1e7


class TimeWindow(BaseModel):
    """When a parcel may be released: seconds from the plan's start, or clock times.

    ``earliest``/``latest`` (ISO 8601 with an offset) need the plan's ``start_time``; the
    plan request turns them into ``earliest_s``/``latest_s``, so everything past the schema
    works in seconds.
    """

    model_config = _REQ

    earliest_s: float = Field(0.0, ge=0, le=WINDOW_MAX_S, description="Not before (s); the "
                              "drone may wait, hovering, for it.")
    latest_s: float = Field(WINDOW_MAX_S, ge=0, le=WINDOW_MAX_S, description="Not after (s).")
    earliest: AwareDatetime | None = Field(
        None, description="Not before, as a clock time (ISO 8601 with an offset); needs the "
        "plan's start_time. Instead of earliest_s.",
    )
    latest: AwareDatetime | None = Field(
        None, description="Not after, as a clock time (ISO 8601 with an offset); needs the "
        "plan's start_time. Instead of latest_s.",
    )

    def resolve(self, start: datetime | None, loc: tuple[str | int, ...]) -> None:
        """Turn ``earliest``/``latest`` into seconds from ``start`` (in place), or raise.

        ``loc`` is where this window sits in the request, so errors name the field.
        """
        for name in ("earliest", "latest"):
            at = getattr(self, name)
            if at is None:
                continue
            where = (*loc, name)
            if start is None:
                raise _located_error(where, "needs_start_time",
                                     f"{name} is a clock time: the plan needs a start_time "
                                     "(ISO 8601 with an offset) to measure it from",
                                     at.isoformat())  # fmt: skip
            seconds = (at - start).total_seconds()
            if not 0.0 <= seconds <= WINDOW_MAX_S:
                raise _located_error(where, "window_range",
                                     f"{name} {at.isoformat()} is {seconds:,.0f} s from the "
                                     f"start_time {start.isoformat()}; it must be 0 to "
                                     f"{WINDOW_MAX_S:,.0f} s after it", at.isoformat())  # fmt: skip
            given = getattr(self, f"{name}_s")
            # Both forms may come back together (a resolved request dumped and read again,
            # as jobs do); they must then agree.
            if f"{name}_s" in self.model_fields_set and abs(given - seconds) > 1e-3:
                raise _located_error(where, "window_twice",
                                     f"{name} ({seconds:,.3f} s after start_time) and "
                                     f"{name}_s ({given:,.3f} s) disagree; give one",
                                     at.isoformat())  # fmt: skip
            setattr(self, f"{name}_s", seconds)
        if self.latest_s < self.earliest_s:
            raise _located_error((*loc, "latest" if self.latest else "latest_s"),
                                 "window_order",
                                 f"latest ({self.latest_s:,.0f} s after start_time) must be at "
                                 f"least earliest ({self.earliest_s:,.0f} s)", self.latest_s)

    @model_validator(mode="after")
    def _ordered(self) -> TimeWindow:
        if self.latest_s < self.earliest_s:
            raise _located_error(
                ("latest_s",),
                "window_order",
                f"latest_s ({self.latest_s}) must be at least earliest_s ({self.earliest_s})",
                self.latest_s,
            )
        return self


class Delivery(Location):
    """A parcel and where it goes."""

    payload_kg: float = Field(ge=0, le=1e4, description="Mass of the parcel (kg).")
    hover_s: float = Field(
        0.0, ge=0, le=3600, description="Time hovering at the drop-off before release (s)."
    )
    time_window: TimeWindow | None = Field(
        None, description="When the parcel may be released (s from the plan's start)."
    )
    priority: int = Field(
        0,
        ge=0,
        le=100,
        description="When not everything fits, lower priorities are dropped first (0-100).",
    )


class FleetEntry(BaseModel):
    """One drone type of the fleet and how many of it."""

    model_config = _REQ

    drone: DroneRef
    count: int = Field(1, ge=1, le=10_000, description="Number of drones of this type.")
    battery_swap_s: float = Field(
        0.0, ge=0, le=86_400, description="Ground time between two sorties of one drone (s)."
    )
    shift_s: float | None = Field(
        None,
        gt=0,
        le=7 * 86_400,
        description="Each drone's working time from the plan's start (s); default unlimited.",
    )
    depot: str | None = Field(
        None,
        min_length=1,
        max_length=200,
        description="Id of the depot (in depots) its drones take off from and land at; "
        "needed with several depots, default the only one.",
    )


class SolverOptions(BaseModel):
    """Which method plans, and how long it may take."""

    model_config = _REQ

    method: Literal["auto", "exact", "heuristic"] = Field(
        "auto",
        description="auto: exact whenever its estimate says it proves optimality within the "
        "budget, heuristic otherwise; exact: prove optimality or report the gap to a lower "
        "bound; heuristic: a sortie pool (PyVRP segments, exact re-planning of nearby "
        "sorties) and set partitioning (HiGHS). Time windows or shifts: labelling (small) or "
        "sortie search with a scheduling repair.",
    )
    time_limit_s: float = Field(
        10.0,
        gt=0,
        le=3600,
        description="Wall-clock budget of the whole request (s): solves, baselines and "
        "the report.",
    )
    seed: int = Field(
        0,
        ge=0,
        le=2**31 - 1,
        description="Seed of the randomised search steps (PyVRP segments).",
    )
    deterministic: bool = Field(
        False,
        description="Bound every search step by work (iterations, nodes), never by the "
        "clock: the same request and seed then give the same sorties whatever the "
        "machine's load. The work is sized to end well inside time_limit_s, which stays "
        "the hard cap; stop_reason says which limit ended the search, and the answer's "
        "deterministic whether the run was deterministic after all.",
    )
    baseline: Literal["auto", "solve", "off"] = Field(
        "auto",
        description="The shortest-distance baseline of an energy plan (baselines). auto: "
        "partitioned by distance from the plan's own candidate sorties when the method keeps "
        "them; otherwise a distance solve in the time the plan left unused (none is taken "
        "from the plan), and none when it used it all or the run is deterministic. solve: "
        "always, a distance solve taking a quarter of the limit when there are no "
        "candidates. off: no baseline.",
    )


class PlanRequest(BaseModel):
    """Body of POST /v1/routes/plan: deliveries, a fleet and an objective."""

    model_config = ConfigDict(
        extra="forbid", allow_inf_nan=False, json_schema_extra={"examples": [EXAMPLE_REQUEST]}
    )
    # The legs around the airspace's zones, built once per request by the plan service.
    _airspace_legs: Any = PrivateAttr(None)

    depot: Depot | None = Field(
        None, description="Start and end of every sortie (or give depots)."
    )
    depots: list[Depot] | None = Field(
        None,
        min_length=1,
        max_length=MAX_DEPOTS,
        description="Several depots (hubs), in place of depot: each fleet entry names the "
        "one its drones fly from; one depot is the one-item list.",
    )
    deliveries: list[Delivery] = Field(
        min_length=1, max_length=MAX_DELIVERIES, description="Parcels to deliver."
    )
    fleet: list[FleetEntry] = Field(
        min_length=1, max_length=MAX_FLEET_ENTRIES, description="Drone types and counts."
    )
    objective: Literal["energy", "distance"] = Field(
        "energy",
        description="energy: total Eq. 35 energy (J); distance: total length (m), classic "
        "shortest routes for comparison.",
    )
    solver: SolverOptions = Field(default_factory=SolverOptions)
    start_time: AwareDatetime | None = Field(
        None,
        description="The plan's start as a clock time (ISO 8601 with an offset, e.g. "
        "2026-06-01T08:00:00+02:00): every *_s time is then also answered as a *_at clock "
        "time in this offset, and windows may be given as earliest/latest clock times.",
    )
    conditions: Conditions | None = Field(
        None, description="Wind and altitude (second round); absent: the paper's still air."
    )
    airspace: Airspace | None = Field(
        None,
        description="No-fly zones: every leg follows the shortest path that keeps buffer_m "
        "from them (reported as each leg's path); deliveries inside or behind them are "
        "unserved naming the zone. Needs coordinates.",
    )
    max_sorties_per_drone: int | None = Field(
        None, ge=1, le=10_000, description="Sorties each drone may fly; default unlimited."
    )
    distance_matrix_m: list[list[Annotated[float, Field(ge=0, le=1e8)]]] | None = Field(
        None,
        max_length=MAX_DELIVERIES + 1,
        description="Leg lengths (m), square, index 0 the depot then the deliveries in order; "
        "overrides coordinates.",
    )

    @model_validator(mode="after")
    def _structure(self) -> PlanRequest:
        # ``depots`` stands in for ``depot``: its first hub is the depot every single-depot
        # path reads (the projection's origin, the maps' centre).
        if self.depots is not None:
            # (The first hub as depot too is this request dumped and read again.)
            if self.depot is not None and self.depot != self.depots[0]:
                raise _located_error(("depots",), "depot_twice", "give depot or depots, not "
                                     "both (one depot is the one-item list)", None)  # fmt: skip
            self.depot = self.depots[0]
        if self.depot is None:
            raise _located_error(("depot",), "missing", "Field required: give depot, or "
                                 "depots", None)  # fmt: skip
        for i, d in enumerate(self.deliveries):
            if d.time_window is not None:
                d.time_window.resolve(self.start_time, ("deliveries", i, "time_window"))
        for i, entry in enumerate(self.fleet):
            if isinstance(entry.drone, str) and entry.drone not in PRESETS:
                known = ", ".join(sorted(PRESETS))
                raise _located_error(
                    ("fleet", i, "drone"),
                    "unknown_drone",
                    f"unknown drone preset {entry.drone!r}; known presets: {known}",
                    entry.drone,
                )
        seen = {self.depot.id: ("depot", "id")}
        self._check_hubs(seen)
        for i, d in enumerate(self.deliveries):
            if d.id in seen:
                where = ".".join(str(p) for p in seen[d.id])
                raise _located_error(
                    ("deliveries", i, "id"),
                    "duplicate_id",
                    f"id {d.id!r} is already used by {where}; ids must be unique",
                    d.id,
                )
            seen[d.id] = ("deliveries", i, "id")
        n1 = len(self.deliveries) + 1
        if self.distance_matrix_m is not None:
            m = self.distance_matrix_m
            if len(m) != n1:
                raise _located_error(
                    ("distance_matrix_m",),
                    "matrix_size",
                    f"distance_matrix_m has {len(m)} rows; it needs {n1} (depot + "
                    f"{n1 - 1} deliveries)",
                    len(m),
                )
            for r, row in enumerate(m):
                if len(row) != n1:
                    raise _located_error(
                        ("distance_matrix_m", r),
                        "matrix_size",
                        f"row {r} has {len(row)} entries; the matrix must be square, {n1}×{n1}",
                        len(row),
                    )
            return self
        hubs = list(enumerate(self.depots or [self.depot]))[1:]
        kinds = [("depot",), *(("depots", k) for k, _ in hubs),
                 *(("deliveries", i) for i in range(n1 - 1))]  # fmt: skip
        places = [self.depot, *(h for _, h in hubs), *self.deliveries]
        first = self.depot.kind
        for loc, place in zip(kinds, places, strict=True):
            if place.kind is None:
                raise _located_error(
                    loc,
                    "missing_location",
                    "no coordinates: give lat/lon or x_m/y_m, or a distance_matrix_m",
                    None,
                )
            if place.kind != first:
                raise _located_error(
                    loc,
                    "mixed_locations",
                    f"{place.kind} coordinates but the depot is {first}; use one kind for all",
                    None,
                )
        if first == "geo":
            self._check_reach()
            self._check_at_sea()
        return self

    def _check_hubs(self, seen: dict) -> None:
        """Depot ids unique (into ``seen``), every fleet entry's ``depot`` one of them, and
        named by each entry when there are several; several need coordinates."""
        hubs = self.depots or [self.depot]
        for k, hub in enumerate(hubs[1:], 1):
            if hub.id in seen:
                raise _located_error(("depots", k, "id"), "duplicate_id",
                                     f"id {hub.id!r} is already used by a depot; ids must "
                                     "be unique", hub.id)  # fmt: skip
            seen[hub.id] = ("depots", k, "id")
        ids = [h.id for h in hubs]
        for i, entry in enumerate(self.fleet):
            if entry.depot is None and len(ids) > 1:
                raise _located_error(("fleet", i, "depot"), "missing", "with several depots "
                                     f"each fleet entry names its depot: one of {ids}", None)
            if entry.depot is not None and entry.depot not in ids:
                raise _located_error(("fleet", i, "depot"), "unknown_depot",
                                     f"no depot {entry.depot!r}; the depots are {ids}",
                                     entry.depot)  # fmt: skip
        if len(ids) > 1 and self.distance_matrix_m is not None:
            raise _located_error(("depots",), "depots_need_coordinates", "several depots need "
                                 "coordinates (lat/lon or x_m/y_m), not a distance_matrix_m",
                                 None)  # fmt: skip

    def _check_at_sea(self) -> None:
        """Refuse a depot far out at sea whose lat and lon, swapped, fall on land.

        When every place is swapped alike the distances agree with each other and
        :meth:`_check_reach` cannot tell; the land map can (``app.geo_land``: Natural
        Earth's 1:110m land, with a margin of about 110 km, so depots near a coast, on an
        island or offshore near one are never refused).
        """
        from app.geo_land import SEA_MARGIN_DEG, looks_swapped

        named = [(("depots", k) if self.depots else ("depot",), d)
                 for k, d in enumerate(self.depots or [self.depot])]
        for loc, d in named:
            if looks_swapped(d.lat, d.lon):
                raise _located_error(
                    loc, "at_sea_swapped",
                    f"the depot at lat {d.lat:g}, lon {d.lon:g} is out at sea, more than "
                    f"{SEA_MARGIN_DEG:g}° from any coast, and lat {d.lon:g}, lon {d.lat:g} is "
                    "on land: lat and lon look swapped; lat is the north-south degree and "
                    "lon the east-west", None)

    def _check_reach(self) -> None:
        """Refuse a plan whose every delivery is beyond any drone's reach of the depot.

        No multirotor flies 1,000 km; when every delivery is that far, the coordinates are
        almost surely wrong (lat and lon swapped, or a sign lost), and a plan of nothing but
        unserved deliveries would hide it.
        """
        from routing.model.cost_model import great_circle_m

        lat = [d.lat for d in self.deliveries]
        lon = [d.lon for d in self.deliveries]
        dist = great_circle_m(self.depot.lat, self.depot.lon, lat, lon)
        nearest = float(dist.min())
        if nearest > SWAPPED_DISTANCE_M:
            hint = "lat and lon look swapped, or a sign is lost"
            # Swapping either side brings the two together when one side is swapped; which
            # side cannot be told from distances alone.
            depot_swapped = abs(self.depot.lon) <= 90 and float(
                great_circle_m(self.depot.lon, self.depot.lat, lat, lon).min()
            ) <= SWAPPED_DISTANCE_M
            if depot_swapped:
                hint = (
                    "lat and lon look swapped, for the depot or for the deliveries (swapping "
                    "one side brings them together)"
                )
            raise _located_error(
                ("deliveries",),
                "too_far_from_depot",
                f"every delivery is more than {SWAPPED_DISTANCE_M / 1000:,.0f} km from the "
                f"depot (the nearest {nearest / 1000:,.0f} km): {hint}; check that lat is "
                "the north-south degree and lon the east-west",
                None,
            )


def clock_at(start: datetime | None, seconds: float | None) -> str | None:
    """``seconds`` after ``start`` as ISO 8601 in ``start``'s offset, to the second.

    None when either is None (a plan without start_time has no clock). The one conversion
    from the plan's seconds to clock times: responses, maps and the schedule CSV use it.
    """
    if start is None or seconds is None:
        return None
    return (start + timedelta(seconds=round(seconds))).isoformat(timespec="seconds")


def clock_time_field(of: str) -> Any:
    """The ``*_at`` twin of a ``*_s`` time: the same instant as a clock time."""
    return Field(
        None,
        description=f"{of} as a clock time (ISO 8601 in the start_time's offset, to the "
        "second); only when the request gives start_time.",
    )


class LegOut(BaseModel):
    """One leg of a sortie, flown at V*(m) for the mass on board."""

    model_config = ConfigDict(populate_by_name=True)

    from_: str = Field(alias="from", description="Id of the leg's start.")
    to: str = Field(description="Id of the leg's end.")
    distance_m: float = Field(description="Leg length (m).")
    mass_kg: float = Field(description="Drone plus payload on board during the leg (kg).")
    payload_kg: float = Field(description="Payload on board during the leg (kg).")
    speed_mps: float = Field(description="Ground speed flown (m/s), = ground_speed_mps (the "
                             "contract's name; mission answers' speed_mps is the airspeed, so "
                             "read ground_speed_mps and airspeed_mps to be sure); in still air "
                             "the energy-optimal airspeed V*(m).")
    ground_speed_mps: float | None = Field(
        None, description="Ground speed flown (m/s), = speed_mps."
    )
    pitch_deg: float = Field(description="Pitch flown (deg); Θ* in the paper's model.")
    energy_j: float = Field(description="Cruise energy of the leg (J); C·m·distance in the "
                            "paper's model.")
    time_s: float = Field(description="distance / ground speed (s).")
    airspeed_mps: float | None = Field(None, description="Airspeed flown (m/s).")
    heading_deg: float | None = Field(
        None, description="Direction of the ground track, degrees clockwise from north."
    )
    depart_s: float | None = Field(None, description="Departure, s from the plan's start.")
    arrive_s: float | None = Field(None, description="Arrival, s from the plan's start.")
    depart_at: str | None = clock_time_field("depart_s")
    arrive_at: str | None = clock_time_field("arrive_s")
    path: list[list[float]] | None = Field(
        None,
        description="The leg's polyline in the request's coordinates ([lon, lat] or [x_m, "
        "y_m]), both ends included: straight, or around no-fly zones.",
    )
    rotor_speed_fraction: float | None = Field(
        None,
        description="Rotor speed flown over max_rotor_speed_radps; at most the drone's "
        "max_cruise_rotor_speed_fraction (none when the rotor speed is unlimited).",
    )
    thrust_margin: float | None = Field(
        None,
        description="Thrust at max_rotor_speed_radps (hover) over the weight on this leg; at "
        "least the drone's min_thrust_to_weight (none when the rotor speed is unlimited).",
    )


class SortieOut(BaseModel):
    """One flight: depot → stops → depot."""

    drone: str = Field(description="Preset id or inline drone name.")
    fleet_index: int = Field(description="Index of the drone's entry in the request's fleet.")
    depot: str | None = Field(
        None, description="Id of the depot it takes off from and lands at (plans with several "
        "depots)."
    )
    vehicle: int = Field(description="Drone number across the whole fleet (0-based).")
    sortie_of_vehicle: int = Field(description="This drone's sortie number (0-based).")
    stops: list[str] = Field(description="Delivery ids in visiting order.")
    payload_kg: float = Field(description="Payload at take-off (kg).")
    energy_j: float = Field(description="Energy of the sortie (J).")
    distance_m: float = Field(description="Length of the sortie (m).")
    flight_time_s: float = Field(description="Flight time (s).")
    battery_fraction: float = Field(description="Energy / usable battery energy.")
    start_s: float | None = Field(None, description="Take-off, s from the plan's start.")
    end_s: float | None = Field(None, description="Landing at the depot, s from the start.")
    start_at: str | None = clock_time_field("start_s")
    end_at: str | None = clock_time_field("end_s")
    vehicle_id: str | None = Field(None, description='Which drone flies it: "<type>#<k>".')
    energy_breakdown_j: dict[str, float] | None = Field(
        None, description="Energy by phase: cruise, climb, descent, hover (J)."
    )
    legs: list[LegOut]


class UnservedOut(BaseModel):
    id: str = Field(description="Delivery id.")
    reason: str = Field(description="Why no drone of the fleet can fly it.")


class ScheduleStopOut(BaseModel):
    """A drop-off in one drone's day."""

    id: str = Field(description="Delivery id.")
    sortie: int = Field(description="Index of its sortie in the response's sorties.")
    arrive_s: float = Field(description="Arrival over the drop-off, s from the plan's start.")
    wait_s: float = Field(description="Hovering for the window's earliest_s (s).")
    hover_wait_s: float = Field(
        description="Seconds hovering here for the window's earliest_s (same as wait_s): "
        "the take-off is chosen to move every avoidable wait to the ground at the hub, "
        "which is free, so this is only the wait no take-off time avoids; its energy is "
        "in the sortie's energy_j (hover)."
    )
    depart_s: float = Field(description="Departure after descent, hover_s and climb (s).")
    hover_wait_s: float | None = Field(
        None, description="The same wait, by its contract name: hovering for the window (s)."
    )
    arrive_at: str | None = clock_time_field("arrive_s")
    depart_at: str | None = clock_time_field("depart_s")


class ScheduleOut(BaseModel):
    """One drone's day: its sorties in order, with the times of every drop-off."""

    vehicle_id: str = Field(description='The drone, "<type>#<k>" (k 0-based within type).')
    vehicle: int = Field(description="Drone number across the whole fleet (0-based).")
    fleet_index: int = Field(description="Index of the drone's entry in the request's fleet.")
    sorties: list[int] = Field(description="Indices of its sorties in the response, in order.")
    start_s: float = Field(description="First take-off (s from the plan's start).")
    end_s: float = Field(description="Last landing (s from the plan's start).")
    start_at: str | None = clock_time_field("start_s")
    end_at: str | None = clock_time_field("end_s")
    flight_time_s: float = Field(description="Time in the air, waits included (s).")
    stops: list[ScheduleStopOut]


class BaselinesOut(BaseModel):
    """What the paper's method saves against simpler plans (energies in J)."""

    shortest_distance_energy_j: float | None = Field(
        None, description="Energy of the shortest-distance plan, flown at optimal speeds."
    )
    shortest_distance_m: float | None = Field(
        None, description="Length of the shortest-distance plan (m)."
    )
    fixed_speed_energy_j: float | None = Field(
        None,
        description="Energy of the shortest-distance plan flown at one fixed speed (the "
        "optimal speed of the loaded drone at take-off of the heaviest sortie).",
    )
    fixed_speed_mps: float | None = Field(None, description="That fixed speed (m/s).")
    saving_vs_shortest_fraction: float | None = Field(
        None, description="1 − total_energy_j / shortest_distance_energy_j."
    )
    saving_vs_fixed_speed_fraction: float | None = Field(
        None, description="1 − total_energy_j / fixed_speed_energy_j."
    )
    routing_saving_fraction: float | None = Field(
        None,
        description="The routing part of saving_vs_shortest_fraction: 1 − total_energy_j / "
        "the shortest-distance plan with each sortie flown by its least-energy drone type "
        "(same fleet choice rule, so only the routes differ).",
    )
    fleet_choice_saving_fraction: float | None = Field(
        None,
        description="The drone-type part: 1 − (shortest-distance plan, least-energy type per "
        "sortie) / shortest_distance_energy_j. (1 − routing)·(1 − fleet choice) = "
        "1 − saving_vs_shortest_fraction.",
    )
    baseline_fleet: dict[str, int] | None = Field(
        None, description="Sorties of the shortest-distance plan per drone (fleet label)."
    )
    note: str | None = Field(None, description="How the baselines were computed.")


class PlanResponse(BaseModel):
    """A plan: sorties with their legs, totals, status and bound."""

    model_config = ConfigDict(populate_by_name=True)

    status: Literal["optimal", "feasible", "infeasible"] = Field(
        description="optimal: proven; feasible: a valid plan without proof; infeasible: "
        "nothing could be planned within the limits."
    )
    objective: Literal["energy", "distance"]
    total_energy_j: float = Field(description="Sum of sortie energies (J).")
    total_distance_m: float = Field(description="Sum of sortie lengths (m).")
    total_flight_time_s: float = Field(description="Sum of sortie flight times (s).")
    lower_bound_j: float | None = Field(
        None, description="Proven lower bound on total energy (objective energy), J."
    )
    lower_bound: float | None = Field(
        None, description="Proven lower bound on the objective (J or m)."
    )
    gap: float | None = Field(None, description="(objective − lower bound) / objective.")
    method: Literal["exact", "heuristic", "given"] = Field(
        description="The method that ran (given: POST /v1/routes/evaluate priced the "
        "request's own sorties)."
    )
    method_reason: str = Field(description="Why that method, and how it ended.")
    stop_reason: str | None = Field(
        None,
        description="What ended the search: proven optimal, time limit, work limit, ...",
    )
    deterministic: bool | None = Field(
        None,
        description="With solver.deterministic: true when the search ended by its work "
        "limits (or a proof), so the same request and seed give the same sorties whatever "
        "the load; false when the wall clock, the hard cap at time_limit_s, ended it "
        "first (stop_reason \"time limit\"; the plan may then vary). Null otherwise.",
    )
    bound_kind: str | None = Field(
        None,
        description="Which relaxation gives lower_bound (e.g. column generation LP, "
        "capacity); read the gap in its light, a capacity bound is loose.",
    )
    runtime_s: float = Field(description="Solve wall time (s).")
    makespan_s: float | None = Field(
        None, description="Time from the plan's start until the last drone lands (s)."
    )
    start_time: str | None = Field(
        None, description="The request's start_time (ISO 8601), the origin of every *_s time."
    )
    makespan_at: str | None = clock_time_field("makespan_s (when the last drone lands)")
    sorties: list[SortieOut]
    unserved: list[UnservedOut]
    baselines: BaselinesOut
    schedule: list[ScheduleOut] | None = Field(
        None, description="Each drone's day: sorties in order, drop-off times (s)."
    )
    violations: list[str] | None = Field(
        None,
        description="Evaluate only: every limit the given sorties break (payload, battery, "
        "deliveries served other than once, sortie limits), each naming the sortie or id.",
    )


# A given sortie's drone: its fleet-wide index or "<type>#<k>"; bounded so that the number is
# always an ASCII integer small enough to read (a "#²" or a 5,000-digit k was a 500).
VehicleIndex = Annotated[int, Field(ge=0, le=1_000_000)]
VehicleLabel = Annotated[str, Field(max_length=220, pattern=r"^.+#[0-9]{1,7}$")]


class GivenSortie(BaseModel):
    """One sortie of a plan to evaluate: which drone type flies which stops, in order."""

    model_config = _REQ

    drone: str = Field(
        min_length=1,
        max_length=200,
        description="The fleet entry flying it: its preset id, or an inline drone's name.",
    )
    stops: list[str] = Field(min_length=1, max_length=MAX_DELIVERIES, description="Delivery ids.")
    vehicle: VehicleIndex | VehicleLabel | None = Field(
        None, description='Optional drone: "<type>#<k>" (k in ASCII digits) or index.'
    )
    depot: str | None = Field(
        None, max_length=200,
        description="The depot (an id of depots) it takes off from and lands at, as plans "
        "report it; needed with several depots when its drone flies from more than one.",
    )


class EvaluateRequest(PlanRequest):
    """Body of POST /v1/routes/evaluate: a plan request plus the sorties to price and check."""

    sorties: list[GivenSortie] = Field(
        min_length=1, max_length=MAX_DELIVERIES, description="The plan to price and check."
    )

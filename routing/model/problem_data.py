"""The immutable routing problem: a depot, deliveries, a distance matrix and vehicle types.

Index 0 of every array is the depot; deliveries are 1..n. ``routing`` knows nothing of the
HTTP contract: the service layer builds a :class:`ProblemData` from a request.
"""

from __future__ import annotations

import dataclasses
import functools
import itertools
from dataclasses import dataclass, field

import numpy as np

from energy.conditions import FlightConditions
from routing.model.cost_model import CostModel
from routing.model.fleet import (  # noqa: F401  (re-exported: the problem's public names)
    BATTERY_REL_TOL,
    PAYLOAD_ABS_TOL_KG,
    PAYLOAD_REL_TOL,
    VehicleType,
)
from routing.model.segments import LegSegments

# "No time window": the latest time of a location without one. Finite, so no inf ever
# reaches an output; far beyond any schema's latest_s (at most 1e7 s), so it is never a
# real window. The one spelling of "no window": stored here, read by ``has_windows``.
NO_WINDOW_LATEST_S = 1e9


@dataclass(frozen=True)
class ProblemData:
    """A mass-weighted delivery problem (paper Eq. 35).

    Parameters
    ----------
    distance_m
        Square (n+1)×(n+1) matrix of leg lengths in metres; row/column 0 is the depot.
    payloads_kg
        Length n+1; entry 0 (the depot) is 0.
    vehicle_types
        The fleet, one entry per drone type.
    objective
        ``"energy"`` (Eq. 35) or ``"distance"`` (total length).
    names
        Label of each location, depot first.
    conditions
        Wind, cruise altitude, climb and descent rates (default: the paper's still air).
    track_deg
        Direction of the ground track of each arc i → j, degrees clockwise from north, or
        ``None`` (matrix input: no directions, so no wind).
    hover_s
        Hover at each drop-off before release (s), length n+1, depot 0; default zeros.
    earliest_s, latest_s
        Time window of each location (s from the plan's start); default 0 and
        ``NO_WINDOW_LATEST_S`` (no window).
    priority
        Priority of each delivery (higher is kept first); default zeros.
    leg_segments
        The straight segments of legs that bend (around no-fly zones), so that wind prices
        each on its own track; ``None``: every leg is straight. Needs ``track_deg``.
    """

    distance_m: np.ndarray
    payloads_kg: np.ndarray
    vehicle_types: tuple[VehicleType, ...]
    objective: str = "energy"
    names: tuple[str, ...] = field(default=())
    conditions: FlightConditions = field(default_factory=FlightConditions)
    track_deg: np.ndarray | None = None
    hover_s: np.ndarray | None = None
    earliest_s: np.ndarray | None = None
    latest_s: np.ndarray | None = None
    priority: np.ndarray | None = None
    leg_segments: LegSegments | None = None

    def __post_init__(self) -> None:
        d = np.asarray(self.distance_m, dtype=float)
        q = np.asarray(self.payloads_kg, dtype=float)
        if d.ndim != 2 or d.shape[0] != d.shape[1]:
            raise ValueError(f"distance_m must be a square matrix, got shape {d.shape}")
        if d.shape[0] < 1:
            raise ValueError("distance_m must include the depot (at least 1×1)")
        if not np.all(np.isfinite(d)) or np.any(d < 0):
            raise ValueError("distance_m entries must be finite and non-negative")
        if q.shape != (d.shape[0],):
            raise ValueError(
                f"payloads_kg must have one entry per location ({d.shape[0]}), got {q.shape}"
            )
        if not np.all(np.isfinite(q)) or np.any(q < 0):
            raise ValueError("payloads_kg entries must be finite and non-negative")
        if q[0] != 0:
            raise ValueError("payloads_kg[0] is the depot and must be 0")
        if not self.vehicle_types:
            raise ValueError("vehicle_types must name at least one drone type")
        if self.objective not in ("energy", "distance"):
            raise ValueError(f"objective must be 'energy' or 'distance', got {self.objective!r}")
        d = d.copy()
        np.fill_diagonal(d, 0.0)
        d.setflags(write=False)
        q = q.copy()
        q.setflags(write=False)
        object.__setattr__(self, "distance_m", d)
        object.__setattr__(self, "payloads_kg", q)
        object.__setattr__(self, "vehicle_types", tuple(self.vehicle_types))
        if not self.names:
            object.__setattr__(self, "names", tuple(str(i) for i in range(d.shape[0])))
        elif len(self.names) != d.shape[0]:
            raise ValueError("names must have one entry per location, depot first")
        n1 = d.shape[0]
        if not isinstance(self.conditions, FlightConditions):
            raise ValueError("conditions must be an energy.conditions.FlightConditions")
        if self.track_deg is None:
            if not self.conditions.calm:
                raise ValueError(
                    "conditions.wind needs the direction of every leg: give coordinates "
                    "(track_deg), not only a distance matrix, or drop the wind"
                )
        else:
            tr = np.array(self.track_deg, dtype=float)
            if tr.shape != d.shape or not np.all(np.isfinite(tr)):
                raise ValueError(f"track_deg must be a finite {n1}×{n1} matrix of degrees")
            tr = np.mod(tr, 360.0)
            tr.setflags(write=False)
            object.__setattr__(self, "track_deg", tr)
        defaults = {"hover_s": 0.0, "earliest_s": 0.0, "latest_s": NO_WINDOW_LATEST_S,
                    "priority": 0.0}
        for name, default in defaults.items():
            value = getattr(self, name)
            arr = np.full(n1, default) if value is None else np.array(value, dtype=float)
            if arr.shape != (n1,) or not np.all(np.isfinite(arr)):
                raise ValueError(f"{name} must have one finite entry per location ({n1})")
            if name != "priority" and np.any(arr < 0):
                raise ValueError(f"{name} entries must be >= 0")
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)
        if self.hover_s[0] != 0:
            raise ValueError("hover_s[0] is the depot and must be 0")
        if np.any(self.latest_s < self.earliest_s):
            raise ValueError("latest_s must be at least earliest_s at every location")
        if self.leg_segments is not None:
            self._check_segments()

    def _check_segments(self) -> None:
        """A bent leg's segments must add up to its length in ``distance_m``."""
        seg = self.leg_segments
        if seg.index.shape != self.distance_m.shape:
            raise ValueError(f"leg_segments must index a {self.distance_m.shape} matrix")
        i, j = np.nonzero(seg.index >= 0)
        if not len(i):
            return
        if self.track_deg is None:
            raise ValueError("leg_segments need track_deg (coordinates)")
        if int(seg.index.max()) >= seg.count:
            raise ValueError("leg_segments: index names a bent leg beyond offsets")
        # Each bent row's total once (rows a sub-problem or another hub shares included):
        # a pass over the flat lengths, not a copy of every leg's segments.
        starts, length = seg.offsets[:-1], seg.length_m
        total = np.zeros(len(starts))
        if len(length):
            total = np.add.reduceat(length, np.minimum(starts, len(length) - 1))
            total[np.diff(seg.offsets) == 0] = 0.0
        if not np.allclose(total[seg.index[i, j]], self.distance_m[i, j], rtol=1e-9, atol=1e-6):
            raise ValueError("leg_segments: a bent leg's segments must sum to its distance_m")

    @functools.cached_property
    def cost(self) -> CostModel:
        """The one price list of this problem: every leg and stop, energy and time."""
        return CostModel(self)

    def subset(self, idx: list[int]) -> ProblemData:
        """The problem restricted to locations ``idx`` (``idx[0]`` must be the depot, 0).

        Every per-location field is carried, and the sub-problem shares this problem's
        cost tables, so re-solving a neighbourhood never re-builds them.
        """
        if not idx or idx[0] != 0:
            raise ValueError("subset indices must start with the depot, 0")
        ix = np.ix_(idx, idx)
        sub = ProblemData(
            distance_m=self.distance_m[ix],
            payloads_kg=self.payloads_kg[idx],
            vehicle_types=self.vehicle_types,
            objective=self.objective,
            names=tuple(self.names[i] for i in idx),
            conditions=self.conditions,
            track_deg=None if self.track_deg is None else self.track_deg[ix],
            hover_s=self.hover_s[idx],
            earliest_s=self.earliest_s[idx],
            latest_s=self.latest_s[idx],
            priority=self.priority[idx],
            leg_segments=None if self.leg_segments is None else self.leg_segments.restricted(idx),
        )
        sub.__dict__["cost"] = self.cost.restricted(sub, list(idx))
        return sub

    def with_objective(self, objective: str) -> ProblemData:
        """The same problem with another objective (the cost tables are shared)."""
        other = dataclasses.replace(self, objective=objective)
        other.__dict__["cost"] = self.cost.restricted(other)
        return other

    def type_index(self, vtype: VehicleType | int) -> int:
        """Index of ``vtype`` in ``vehicle_types`` (an int is returned as is)."""
        if isinstance(vtype, (int, np.integer)):
            return int(vtype)
        for t, vt in enumerate(self.vehicle_types):
            if vt is vtype:
                return t
        return self.vehicle_types.index(vtype)

    def can_fly(self, vtype: VehicleType | int, stops: list[int]) -> bool:
        """Whether type ``vtype`` can fly depot → ``stops`` → depot within both limits."""
        if not stops:
            return True
        t = self.type_index(vtype)
        vt = self.vehicle_types[t]
        return bool(
            vt.carries(float(sum(self.payloads_kg[s] for s in stops)))
            and self.cost.within_battery(t, self.cost.sortie_energy_j(t, stops))
        )

    @property
    def num_deliveries(self) -> int:
        return self.distance_m.shape[0] - 1

    # The objective's rules, in one place: solvers ask these (and ``objective_of``,
    # ``sortie_cost``) and never compare ``objective`` themselves
    # (tests/test_code_shape.py checks).

    @property
    def length_objective(self) -> bool:
        """Whether the objective is the plan's length: one price per metre for every type and
        load, so one distance recursion or matrix serves all types and the battery is no part
        of it (checked on the order flown). False for energy: each type its own prices."""
        return self.objective == "distance"

    @property
    def linear_objective(self) -> bool:
        """Whether every sortie's objective is exactly linear in the loads on its arcs: the
        distance always, the energy in paper mode only (where the linear bounds are valid)."""
        return self.length_objective or self.cost.is_linear

    def objective_arc_costs(self, t: int) -> tuple[np.ndarray, np.ndarray]:
        """(fixed, per_kg) load-linear objective weights of every arc for type ``t``: an
        arc's objective is about ``fixed + per_kg·payload on board`` (exact when
        ``linear_objective``): the length (m, per_kg 0) or the linearised energy (J)."""
        if self.length_objective:
            return self.distance_m, np.zeros_like(self.distance_m)
        return self.cost.linearised(t)

    def objective_lower_arc_costs(self, t: int) -> tuple[np.ndarray, np.ndarray]:
        """(fixed, per_kg) load-linear LOWER bounds on the objective, arc by arc, for type
        ``t``: every sortie costs at least Σ over its arcs of ``fixed + per_kg·payload on
        board`` (per_kg ≥ 0). The length (m, per_kg 0), or the cost model's
        ``lower_linear`` energy (legs, stops, take-off and landing; exact in paper mode).
        The bounds price with these (``routing.bounds``)."""
        if self.length_objective:
            return self.distance_m, np.zeros_like(self.distance_m)
        return self.cost.lower_linear(t)

    def least_objective_per_m(self) -> tuple[float, float]:
        """(per metre, per metre per kg on board): every leg of length L carrying q kg costs
        at least ``L·(first + second·q)`` of the objective, whatever the type.

        1 and 0 for the length; for energy the least over types of the cost model's
        ``least_line_per_m`` (C·m_v and C in paper mode; off it a line below each leg's
        energy at every load). Without any arc of positive length the first is 0.
        """
        if self.length_objective:
            return 1.0, 0.0
        lines = [self.cost.least_line_per_m(t) for t in range(len(self.vehicle_types))]
        if not np.any(self.distance_m > 0):
            return 0.0, min(b for _, b in lines)
        return min(a for a, _ in lines), min(b for _, b in lines)

    @property
    def has_windows(self) -> bool:
        """Whether some delivery has a time window (an earliest time, or a latest one)."""
        return bool(
            np.any(self.earliest_s[1:] > 0) or np.any(self.latest_s[1:] < NO_WINDOW_LATEST_S)
        )

    @property
    def sortie_limited(self) -> bool:
        """Whether some drone type has a sortie limit (count × max_sorties_per_drone)."""
        return any(vt.sortie_limit is not None for vt in self.vehicle_types)

    def objective_of(self, energy_j, distance_m):
        """The objective's value from both measures of a sortie or plan (scalars or arrays):
        its energy (J) for ``"energy"``, its length (m) for ``"distance"``."""
        return distance_m if self.length_objective else energy_j

    def sortie_cost(self, vtype: VehicleType | int, stops: list[int]) -> float:
        """Objective value of one sortie: energy (J, search grade) or distance (m)."""
        if self.length_objective:
            return route_length_m(self.distance_m, stops)
        return self.cost.sortie_energy_j(self.type_index(vtype), stops)


def route_length_m(distance_m: np.ndarray, stops: list[int]) -> float:
    """Length of depot → stops → depot (m)."""
    if not stops:
        return 0.0
    path = [0, *stops, 0]
    return float(sum(distance_m[a, b] for a, b in itertools.pairwise(path)))

"""Several depots (issue 20): each vehicle type flies from its own hub.

A :class:`Hubs` problem is one :class:`ProblemData` per hub: the hub as its depot (index
0), the same deliveries 1..n, and the whole fleet's types in one order, so a sortie's type
index means the same in every hub's problem. Type ``t`` takes off and lands at hub
``home[t]``: its sorties are priced, enumerated and evaluated on that hub's problem.

The exact method enumerates each hub's feasible sorties for its own types (the Held-Karp
enumeration of :mod:`routing.exact`) and one set partitioning over all of them decides
which hub serves each delivery. The heuristic plans each delivery from its nearest hub
(the start), and the cells' borders from both sides, then partitions the union of those
plans' sorties and candidates the same way.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass, field

import numpy as np

from routing.check.evaluate import Evaluation, evaluate
from routing.exact import columns as exact
from routing.exact.partition import partition_pool
from routing.model.problem_data import ProblemData
from routing.model.result import Sortie


@dataclass(frozen=True)
class Hubs:
    """Several depots sharing the deliveries and the fleet.

    Attributes
    ----------
    problems
        Hub ``h``'s problem: depot ``h`` at index 0, deliveries 1..n, every vehicle type.
    home
        The hub of each vehicle type (index into ``problems``).
    """

    problems: tuple[ProblemData, ...]
    home: tuple[int, ...]
    # Each hub's local problem, made once: its cost model (in wind with zones, seconds of
    # per-arc series) is then built once for every solver, bound and check that asks.
    _local: dict = field(default_factory=dict, init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if not self.problems:
            raise ValueError("Hubs need at least one hub's problem")
        first = self.problems[0]
        for h, p in enumerate(self.problems):
            if p.num_deliveries != first.num_deliveries or p.vehicle_types != first.vehicle_types:
                raise ValueError(f"hub {h}'s problem must have the same deliveries and fleet")
            if not np.array_equal(p.payloads_kg, first.payloads_kg):
                raise ValueError(f"hub {h}'s problem must carry the same payloads")
        if len(self.home) != len(first.vehicle_types) or not all(
            0 <= h < len(self.problems) for h in self.home
        ):
            raise ValueError("home must name a hub for every vehicle type")

    @property
    def num_deliveries(self) -> int:
        return self.problems[0].num_deliveries

    def local(self, h: int) -> tuple[ProblemData, list[int]]:
        """Hub ``h``'s problem flown by its own types only, and their global indices."""
        if h not in self._local:
            types = [t for t, home in enumerate(self.home) if home == h]
            p = self.problems[h]
            local = dataclasses.replace(p, vehicle_types=tuple(p.vehicle_types[t] for t in types))
            self._local[h] = (local, types)
        local, types = self._local[h]
        return local, list(types)


@dataclass(frozen=True)
class HubPlan:
    """Sorties (global type indices), the deliveries no hub can serve, the objective; for
    the heuristic, the objective of its start, each delivery from its nearest hub (None
    when that plan leaves some out)."""

    sorties: tuple[Sortie, ...]
    unserved: tuple[int, ...]
    objective: float
    proven: bool
    nearest_hub_objective: float | None = None


def hub_columns(hubs: Hubs, deadline: float) -> list[tuple[int, tuple[int, ...], float]]:
    """Every feasible sortie of every hub's types, ``(global type, order, cost)``, each in
    its best order from its own hub.

    Raises
    ------
    exact.TooLarge, TimeoutError
        As :func:`routing.exact.columns.enumerate_columns`.
    """
    out = []
    for h in range(len(hubs.problems)):
        data, types = hubs.local(h)
        if not types:
            continue
        cols = exact.enumerate_columns(data, deadline)
        for t, order, cost in zip(cols.types, cols.orders, cols.costs, strict=True):
            out.append((types[int(t)], tuple(int(i) for i in order), float(cost)))
    return out


def solve_hubs_exact(hubs: Hubs, time_limit_s: float = 10.0) -> HubPlan:
    """The least-objective plan over all hubs (set partitioning over all their sorties).

    Deliveries no hub's type can fly are left out (``unserved``). Up to
    ``routing.exact.columns.MAX_DELIVERIES`` deliveries.
    """
    deadline = time.perf_counter() + time_limit_s
    return _partition(hubs, hub_columns(hubs, deadline), deadline)


def solve_hubs_heuristic(hubs: Hubs, time_limit_s: float = 10.0, seed: int = 0) -> HubPlan:
    """A plan over all hubs: each delivery's nearest hub first, then the partition decides.

    1. Each hub plans the deliveries nearest to it (``routing.solve`` on its own types, its
       share of ``CELL_SHARE`` of the budget): together a plan, the partition's start.
    2. Each hub plans every delivery within ``BAND`` times its distance from the nearest
       hub (the cells' borders seen from both sides, ``BAND_SHARE`` of the budget).
    3. One set partitioning over all those plans' sorties and the pools' candidates, each
       priced from its own hub, picks each delivery's hub: never dearer than step 1.
    """
    deadline = time.perf_counter() + time_limit_s
    active = [h for h in range(len(hubs.problems)) if h in hubs.home]
    n = hubs.num_deliveries
    if not active or n == 0:
        return HubPlan((), tuple(range(1, n + 1)), 0.0, True)
    reach = np.stack([hubs.problems[h].distance_m[0, 1:] for h in active])
    nearest = reach.min(axis=0)
    cells = [[i + 1 for i in np.flatnonzero(np.argmin(reach, axis=0) == k)]
             for k in range(len(active))]  # fmt: skip
    bands = [[i + 1 for i in np.flatnonzero(reach[k] <= BAND * nearest + 1e-9)]
             for k in range(len(active))]  # fmt: skip
    columns: dict[tuple[int, tuple[int, ...]], float] = {}
    start: list[tuple[int, tuple[int, ...]]] = []
    cell_lost: set[int] = set()
    for phase, share in (("cell", CELL_SHARE), ("band", BAND_SHARE)):
        stop = time.perf_counter() + share * (deadline - time.perf_counter())
        for k, h in enumerate(active):
            left = (stop - time.perf_counter()) / (len(active) - k)
            # What a cell's hub cannot fly is offered to every other hub's band.
            group = cells[k] if phase == "cell" else sorted({*bands[k], *cell_lost})
            sorties, lost = _plan_from(hubs, h, group, max(0.1, left), seed, columns)
            if phase == "cell":
                start += sorties
                cell_lost |= lost
    cols = [(t, stops, c) for (t, stops), c in columns.items()]
    out = _partition(hubs, cols, deadline, start=start if not cell_lost else None)
    first = (None if cell_lost or out.unserved
             else float(sum(columns[s] for s in start)))  # fmt: skip
    # Optimal over the pool only: no proof over every sortie.
    return dataclasses.replace(out, proven=False, nearest_hub_objective=first)


# Heuristic budget shares: the nearest-hub cells' plans, the border bands' plans; the rest
# is the partition's. A band holds the deliveries within BAND x their nearest hub's distance.
CELL_SHARE = 0.45
BAND_SHARE = 0.3
BAND = 1.35


def _plan_from(hubs: Hubs, h: int, deliveries: list[int], limit_s: float, seed: int,
               columns: dict) -> tuple[list[tuple[int, tuple[int, ...]]], set[int]]:
    """Hub ``h``'s heuristic plan of ``deliveries``: its sorties ((global type, stops)) and
    the deliveries it left out; its sorties and candidates added to ``columns``, priced."""
    from routing.solve import solve

    if not deliveries:
        return [], set()
    data, types = hubs.local(h)
    sub = data.subset([0, *deliveries])
    res = solve(sub, "heuristic", limit_s, seed=seed)
    back = [0, *deliveries]
    for t, stops in [*((s.vehicle_type, s.stops) for s in res.sorties), *res.candidates]:
        key = (types[t], tuple(back[int(i)] for i in stops))
        if key not in columns and data.can_fly(t, list(key[1])):
            columns[key] = float(data.sortie_cost(t, list(key[1])))
    mine = [(types[s.vehicle_type], tuple(back[i] for i in s.stops)) for s in res.sorties]
    return mine, {back[i] for i, _ in res.unserved}


@dataclass(frozen=True)
class TimedHubPlan:
    """A plan over several hubs in time: sorties (global type indices) hub by hub, each
    hub's in take-off order, each one's drone within its type (None: any), and the
    deliveries left out as ``(delivery, reason, hub that last tried it)``."""

    sorties: tuple[Sortie, ...]
    drones: tuple[int | None, ...]
    unserved: tuple[tuple[int, str, int], ...]


def hub_preference(hubs: Hubs) -> dict[int, list[int]]:
    """Each delivery's hubs (among those some type flies from), nearest first; a hub none
    of whose types can fly the delivery on its own comes after every hub that can."""
    active = [h for h in range(len(hubs.problems)) if h in hubs.home]
    out = {}
    for i in range(1, hubs.num_deliveries + 1):
        def key(h: int, i: int = i) -> tuple[bool, float]:
            data, types = hubs.local(h)
            able = any(data.can_fly(t, [i]) for t in range(len(types)))
            return (not able, float(hubs.problems[h].distance_m[0, i]))

        out[i] = sorted(active, key=key)
    return out


def solve_hubs_timed(hubs: Hubs, time_limit_s: float = 10.0, seed: int = 0,
                     method: str = "heuristic") -> TimedHubPlan:
    """A plan over several hubs with windows, shifts and swaps: assign, then plan in time.

    1. Each delivery goes to its nearest hub that can fly it (:func:`hub_preference`).
    2. Each hub plans its share with its own types by ``routing.solve`` (the timed solver
       when windows or shifts bind), its share of the budget in proportion to its
       deliveries (``TIMED_FIRST_SHARE`` of the whole).
    3. What a hub leaves out is offered to each delivery's next hub, which plans its share
       again with them; the new plan is kept when it serves more.

    The hubs' drones never meet, so the hubs' schedules together are the plan's. No proof:
    the assignment is a heuristic's.
    """
    deadline = time.perf_counter() + time_limit_s
    prefer = hub_preference(hubs)
    groups: dict[int, list[int]] = {}
    for i, order in prefer.items():
        if order:
            groups.setdefault(order[0], []).append(i)
    plans: dict[int, tuple] = {}
    stop = time.perf_counter() + TIMED_FIRST_SHARE * time_limit_s
    todo = sum(len(g) for g in groups.values())
    for h, group in groups.items():
        left = (stop - time.perf_counter()) * len(group) / max(1, todo)
        plans[h] = _timed_from(hubs, h, group, max(0.1, left), seed, method)
        todo -= len(group)
    offers: dict[int, list[int]] = {}
    for h, plan in plans.items():
        for i, _ in plan[2]:
            nxt = prefer[i][prefer[i].index(h) + 1:]
            if nxt:
                offers.setdefault(nxt[0], []).append(i)
    for h, extra in offers.items():
        left = deadline - time.perf_counter()
        if left < 0.1:
            break
        again = _timed_from(hubs, h, sorted({*groups.get(h, []), *extra}), left / len(offers),
                            seed, method)  # fmt: skip
        if h not in plans or again[3] > plans[h][3]:
            plans[h] = again
            taken = {i for s in again[0] for i in s.stops}
            for g, plan in plans.items():
                if g != h:  # served by h now: no longer unserved at its first hub
                    plans[g] = (plan[0], plan[1], [(i, w) for i, w in plan[2] if i not in taken],
                                plan[3])  # fmt: skip
    sorties = tuple(s for h in sorted(plans) for s in plans[h][0])
    drones = tuple(d for h in sorted(plans) for d in plans[h][1])
    lost = tuple(sorted((i, why, h) for h in plans for i, why in plans[h][2]))
    return TimedHubPlan(sorties, drones, lost)


# The first round's share of the timed heuristic's budget; the rest re-plans the hubs that
# are offered what another hub left out.
TIMED_FIRST_SHARE = 0.6


def _timed_from(hubs: Hubs, h: int, deliveries: list[int], limit_s: float, seed: int,
                method: str) -> tuple[list[Sortie], list[int | None], list[tuple[int, str]], int]:
    """Hub ``h``'s plan of ``deliveries`` (``routing.solve`` on its own types, in time):
    its sorties (global types and indices) in take-off order, their drones, what it left
    out with the reasons, and how many it serves."""
    from routing.solve import solve

    if not deliveries:
        return [], [], [], 0
    data, types = hubs.local(h)
    back = [0, *deliveries]
    res = solve(data.subset(back), method, limit_s, seed=seed)
    sched = getattr(res, "schedule", None)
    timed = (list(sched.sorties) if sched is not None else [])
    flown = [ts.sortie for ts in timed] if sched is not None else list(res.sorties)
    sorties = [Sortie(types[s.vehicle_type], tuple(back[i] for i in s.stops)) for s in flown]
    drones = [ts.drone for ts in timed] if sched is not None else [None] * len(sorties)
    lost = [(back[i], why) for i, why in res.unserved]
    return sorties, drones, lost, sum(len(s.stops) for s in sorties)


def _partition(hubs: Hubs, columns, deadline: float, start=None) -> HubPlan:
    """Set partitioning over ``columns`` ((global type, order, cost)): which hub serves each
    delivery. ``start``: sorties ((type, order) pairs) to start the search from."""
    covered = {i for _, order, _ in columns for i in order}
    n = hubs.num_deliveries
    lost = tuple(i for i in range(1, n + 1) if i not in covered)
    keep = [i for i in range(1, n + 1) if i in covered]
    if not keep:
        return HubPlan((), lost, 0.0, True)
    # The partition of the coverable deliveries: renumbered 1..k for the model.
    local = {g: k + 1 for k, g in enumerate(keep)}
    sub = hubs.problems[0].subset([0, *keep])
    cols = [(t, tuple(local[i] for i in order), c) for t, order, c in columns]
    first = None
    if start:
        at = {(t, order): k for k, (t, order, _) in enumerate(columns)}
        first = [at[s] for s in start if s in at]
        if {i for s in start for i in s[1]} != set(keep) or len(first) != len(start):
            first = None  # a start must cover the model's every delivery
    part, res = partition_pool(sub, cols, max(0.05, deadline - time.perf_counter()), first)
    if res is None:
        raise TimeoutError("set partitioning over the hubs' sorties found no plan in time")
    sorties = tuple(sorted((Sortie(part.types[c], tuple(keep[i - 1] for i in part.stops[c]))
                            for c in res.chosen), key=lambda s: s.stops))  # fmt: skip
    # Sortie limits may leave some out (the partition's slack): those are unserved too.
    lost = tuple(sorted({*lost, *(keep[i - 1] for i in res.unserved)}))
    objective = float(sum(part.costs[c] for c in res.chosen))
    return HubPlan(sorties, lost, objective, res.optimal)


def evaluate_hubs(hubs: Hubs, sorties, served: set[int] | None = None) -> Evaluation:
    """:func:`routing.evaluate` of a plan over several hubs: each sortie priced and checked
    from its type's hub, every delivery of ``served`` (default all) flown once.

    The checks are in the order of ``sorties`` (those of an unknown type left out).
    """
    must = set(range(1, hubs.num_deliveries + 1)) if served is None else set(served)
    checks: dict[int, object] = {}
    violations = []
    seen: dict[int, int] = {}
    for s in sorties:
        for i in s.stops:
            seen[i] = seen.get(i, 0) + 1
    for h, data in enumerate(hubs.problems):
        at = [k for k, s in enumerate(sorties) if 0 <= s.vehicle_type < len(hubs.home)
              and hubs.home[s.vehicle_type] == h]  # fmt: skip
        mine = [sorties[k] for k in at]
        ev = evaluate(data, mine, served={i for s in mine for i in s.stops})
        checks.update(zip(at, ev.sorties, strict=True))
        violations += [f"hub {h}: {v}" for v in ev.violations]
    for s in sorties:
        if not 0 <= s.vehicle_type < len(hubs.home):
            violations.append(f"unknown vehicle type {s.vehicle_type}")
    for i in sorted(must | set(seen)):
        want = 1 if i in must else 0
        if seen.get(i, 0) != want:
            violations.append(f"delivery {i} served {seen.get(i, 0)} times, expected {want}")
    ordered = tuple(checks[k] for k in sorted(checks))
    energy = sum(c.energy_j for c in ordered)
    dist = sum(c.distance_m for c in ordered)
    return Evaluation(ordered, energy, dist,
                      hubs.problems[0].objective_of(energy, dist), tuple(violations))  # fmt: skip

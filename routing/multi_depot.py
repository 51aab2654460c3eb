"""Several depots (issue 20): each vehicle type flies from its own hub.

A :class:`Hubs` problem is one :class:`ProblemData` per hub: the hub as its depot (index
0), the same deliveries 1..n, and the whole fleet's types in one order, so a sortie's type
index means the same in every hub's problem. Type ``t`` takes off and lands at hub
``home[t]``: its sorties are priced, enumerated and evaluated on that hub's problem.

The exact method enumerates each hub's feasible sorties for its own types (the Held-Karp
enumeration of :mod:`routing.exact`) and one set partitioning over all of them decides
which hub serves each delivery. The heuristic plans every delivery from each hub, then
partitions the union of those plans' sorties and candidates the same way.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass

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
        types = [t for t, home in enumerate(self.home) if home == h]
        p = self.problems[h]
        return dataclasses.replace(p, vehicle_types=tuple(p.vehicle_types[t] for t in types)), types


@dataclass(frozen=True)
class HubPlan:
    """Sorties (global type indices), the deliveries no hub can serve, the objective; for
    the heuristic, the objective of the best plan flown from one hub alone (None when no
    hub alone serves what the mix does)."""

    sorties: tuple[Sortie, ...]
    unserved: tuple[int, ...]
    objective: float
    proven: bool
    single_hub_objective: float | None = None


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
    """A plan over all hubs from each hub's own heuristic plan of every delivery.

    Each hub's types plan all the deliveries from it (``routing.solve``, its share of
    ``PLAN_SHARE`` of the budget); their sorties and the pools' candidate sorties, each
    priced from its own hub, go into one set partitioning, started from the best single
    hub's plan, which picks the hub of each delivery. Never worse than that plan.
    """
    from routing.solve import solve

    t0 = time.perf_counter()
    deadline = t0 + time_limit_s
    active = [h for h in range(len(hubs.problems)) if h in hubs.home]
    columns: dict[tuple[int, tuple[int, ...]], float] = {}
    plans = []
    for k, h in enumerate(active):
        data, types = hubs.local(h)
        share = PLAN_SHARE * (deadline - time.perf_counter()) / (len(active) - k)
        res = solve(data, "heuristic", max(0.1, share), seed=seed)
        mine = [(types[s.vehicle_type], tuple(s.stops)) for s in res.sorties]
        plans.append((res.objective, len(res.unserved), mine))
        for t, stops in [*((s.vehicle_type, s.stops) for s in res.sorties), *res.candidates]:
            key = (types[t], tuple(int(i) for i in stops))
            if key not in columns and data.can_fly(t, list(key[1])):
                columns[key] = float(data.sortie_cost(t, list(key[1])))
    best = min(plans, key=lambda p: (p[1], p[0])) if plans else None
    cols = [(t, stops, c) for (t, stops), c in columns.items()]
    out = _partition(hubs, cols, deadline, start=best[2] if best else None)
    alone = best[0] if best is not None and best[1] == 0 and not out.unserved else None
    # Optimal over the pool only: no proof over every sortie.
    return dataclasses.replace(out, proven=False, single_hub_objective=alone)


# The share of a heuristic multi-hub budget the hubs' own plans get; the rest partitions.
PLAN_SHARE = 0.7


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
    from its type's hub, every delivery of ``served`` (default all) flown once."""
    must = set(range(1, hubs.num_deliveries + 1)) if served is None else set(served)
    checks, violations = [], []
    seen: dict[int, int] = {}
    for s in sorties:
        for i in s.stops:
            seen[i] = seen.get(i, 0) + 1
    for h, data in enumerate(hubs.problems):
        mine = [s for s in sorties if 0 <= s.vehicle_type < len(hubs.home)
                and hubs.home[s.vehicle_type] == h]  # fmt: skip
        ev = evaluate(data, mine, served={i for s in mine for i in s.stops})
        checks += ev.sorties
        violations += [f"hub {h}: {v}" for v in ev.violations]
    for s in sorties:
        if not 0 <= s.vehicle_type < len(hubs.home):
            violations.append(f"unknown vehicle type {s.vehicle_type}")
    for i in sorted(must | set(seen)):
        want = 1 if i in must else 0
        if seen.get(i, 0) != want:
            violations.append(f"delivery {i} served {seen.get(i, 0)} times, expected {want}")
    energy = sum(c.energy_j for c in checks)
    dist = sum(c.distance_m for c in checks)
    return Evaluation(tuple(checks), energy, dist,
                      hubs.problems[0].objective_of(energy, dist), tuple(violations))  # fmt: skip

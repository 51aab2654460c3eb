"""A plan's baselines: the shortest-distance plan and its fixed-airspeed flight.

Both are flown with the plan's own cost model, so the savings compare like with like.
"""

from __future__ import annotations

import math
from collections import Counter

import numpy as np

import routing
from app.schemas.routes import (
    BaselinesOut,
    PlanRequest,
)
from app.services.report import (
    finite,
)
from energy import (
    Drone,
    optimum_at_mass,
)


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


def plan_baselines(
    req: PlanRequest,
    data: routing.ProblemData,
    drones: list[Drone],
    labels: list[str],
    result: routing.Result,
    main_energy_j: float,
    remaining_s: float,
    solve_allowed: bool = True,
) -> tuple[BaselinesOut, bool]:
    """The shortest-distance plan and the fixed-airspeed flight of it, priced like the plan.

    For an energy plan it is the set partitioning by distance of the plan's own candidate
    sorties (``Result.candidates``) when the method kept them, else (``solve_allowed``) a
    distance solve in ``remaining_s``; and whether that plan was proven optimal (so the
    baselines are exact and an exact plan's answer may be cached). ``solver.baseline:
    "off"``, or no candidates with no solve allowed or under ``BASELINE_MIN_S`` left: no
    baseline, and a note that says why.
    """
    mode = req.solver.baseline
    if data.length_objective:
        base = result
        source = f"by the {base.method} method"
    else:
        base = None if mode == "off" else _distance_from_candidates(data, result, remaining_s)
        source = "partitioned by distance from the plan's own candidate sorties"
        if base is None and (mode == "off" or not solve_allowed
                             or remaining_s < BASELINE_MIN_S):
            note = _no_baseline_note(mode, remaining_s, held_back=not solve_allowed)
            return BaselinesOut(note=note), False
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
        return finite(1 - num / den)

    return BaselinesOut(
        shortest_distance_energy_j=finite(base_j),
        shortest_distance_m=finite(base_eval.total_distance_m),
        fixed_speed_energy_j=finite(fixed_j),
        fixed_speed_mps=finite(fixed_v),
        saving_vs_shortest_fraction=saving(main_energy_j, base_j),
        saving_vs_fixed_speed_fraction=saving(main_energy_j, fixed_j),
        routing_saving_fraction=saving(main_energy_j, best_fleet_j),
        fleet_choice_saving_fraction=saving(best_fleet_j, base_j),
        baseline_fleet=dict(sorted(fleet.items())),
        note=f"shortest-distance plan {source} ({base.status}), flown by "
        f"the drones in baseline_fleet; routing_saving_fraction compares it with each "
        f"sortie on its least-energy drone type; {note}",
    ), base.status == "optimal"


# Below this many seconds left, a baseline's distance solve is not started (solver.baseline
# "auto" or "solve" without candidates): it would only return its construction.
BASELINE_MIN_S = 0.2


def _no_baseline_note(mode: str, remaining_s: float, held_back: bool) -> str:
    """Why an energy plan carries no shortest-distance baseline (``held_back``: a
    deterministic run, which spends no leftover time on it)."""
    if mode == "off":
        return "no baselines: solver.baseline is off"
    why = ("a deterministic run does not spend what its plan left unused on it" if held_back
           else f"the plan used its whole time limit ({remaining_s:.2f} s left)")
    return ("no shortest-distance baseline: this method keeps no candidate sorties to "
            f"partition by distance, and {why}; solver.baseline: \"solve\" gives it a "
            "quarter of the limit")


def _path_lengths_m(d: np.ndarray, nodes: np.ndarray) -> np.ndarray:
    """Length (m) of depot -> ``nodes[..., 0]`` -> ... -> ``nodes[..., -1]`` -> depot.

    The legs are added left to right, which is what numpy's sum does over at most seven of
    them (``BASELINE_PERM_MAX`` + 1): the same floats as ``d[path[:-1], path[1:]].sum()``,
    so ties between orders fall the same way, without the (sets, orders, legs) array.
    """
    acc = d[0, nodes[..., 0]]
    for j in range(1, nodes.shape[-1]):
        acc = acc + d[nodes[..., j - 1], nodes[..., j]]
    return acc + d[nodes[..., -1], 0]


def _lengths_m(d: np.ndarray, orders: list[tuple[int, ...]]) -> list[float]:
    """Each order's length (m) from the depot and back: the floats of
    ``d[path[:-1], path[1:]].sum()``, computed for all orders of each short length at once."""
    out = [0.0] * len(orders)
    by_size: dict[int, list[int]] = {}
    for k, order in enumerate(orders):
        if 1 <= len(order) <= BASELINE_PERM_MAX:
            by_size.setdefault(len(order), []).append(k)
        else:  # longer (numpy sums 8 or more legs pairwise) or empty: as written
            path = (0, *order, 0)
            out[k] = float(d[path[:-1], path[1:]].sum())
    for where in by_size.values():
        nodes = np.array([orders[k] for k in where], dtype=np.int64)
        for k, length in zip(where, _path_lengths_m(d, nodes).tolist(), strict=True):
            out[k] = length
    return out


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
        length = _path_lengths_m(d, nodes)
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


# The baseline's partition is a subset DP (exact, no MILP) up to this many served
# deliveries, where its 2^n states cost less than building HiGHS's model of the columns.
BASELINE_DP_MAX = 12


def _partition_by_dp(sub: routing.ProblemData, columns: list) -> tuple | None:
    """The shortest partition of ``columns`` ((type, local order, length)) by subset DP:
    (chosen column indices, length), or None where the DP does not apply.

    Only with one column per delivery set and no sortie limits: then the partition is the
    unique shortest one up to exact ties of float sums, which HiGHS finds too; where two
    types offer the same set at the same length (a mixed fleet) the MILP's choice stands.
    """
    from routing.exact import columns as exact

    n = sub.num_deliveries
    if n > BASELINE_DP_MAX or sub.sortie_limited or not columns:
        return None
    masks = np.array([sum(1 << (i - 1) for i in o) for _, o, _ in columns], dtype=np.int64)
    if np.unique(masks).size != masks.size:
        return None
    cols = exact.Columns(
        masks=masks,
        types=np.array([t for t, _, _ in columns], dtype=np.int64),
        costs=np.array([c for _, _, c in columns], dtype=float),
        orders=tuple(o for _, o, _ in columns),
    )
    try:
        out = exact.partition_dp(sub, cols, math.inf)
    except TimeoutError:  # pragma: no cover - no deadline is given
        return None
    if out is None:
        return None
    column_of = {int(m): c for c, m in enumerate(masks.tolist())}
    chosen = sorted(column_of[sum(1 << (i - 1) for i in s.stops)] for s in out.sorties)
    return chosen, out.objective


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
    kept = [(t, tuple(order)) for t, order in (*plan, *result.candidates)
            if all(i in local for i in order)]  # fmt: skip
    for (t, order), length in zip(kept, _lengths_m(d, [o for _, o in kept]), strict=True):
        key = (t, tuple(sorted(order)))
        if key not in best or length < best[key][0]:
            best[key] = (length, order)
    _shorten(data, best)
    keys = sorted(best)
    columns = [(t, tuple(local[i] for i in best[(t, s)][1]), best[(t, s)][0]) for t, s in keys]
    sub = data.with_objective("distance").subset([0, *served])
    where = {k: c for c, k in enumerate(keys)}
    start = [where[(t, tuple(sorted(o)))] for t, o in plan]
    by_dp = _partition_by_dp(sub, columns)
    if by_dp is not None:
        chosen, length_m = by_dp
        optimal, bound = True, length_m
    else:
        _, out = partition_pool(sub, columns, max(0.05, limit_s), start=start,
                                max_nodes=BASELINE_MAX_NODES)
        if out is None or out.unserved:
            return None
        chosen, length_m, optimal, bound = out.chosen, out.objective, out.optimal, out.bound
    sorties = tuple(routing.Sortie(columns[c][0], tuple(served[i - 1] for i in columns[c][1]))
                    for c in chosen)
    return routing.Result(
        sorties=sorties, status="optimal" if optimal else "feasible",
        objective=length_m, lower_bound=bound, method=result.method,
        method_reason="set partitioning by distance over the plan's candidate sorties",
        unserved=result.unserved,
    )

"""Heuristic method: the OR-Tools routing solver, one vehicle per potential sortie.

Eq. 35 in the routing library: a payload dimension ``load`` whose cumul on arriving at a
node is the payload still on board (unary transit −q_i at node i, end cumul fixed to 0, so
the start cumul is the sortie's payload). Each arc's energy is linearised in payload by the
cost model (``data.cost.linearised``; exact in paper mode): a per-vehicle arc cost carries
the part at empty mass, and a ``slope`` dimension whose transit is the per-kg part makes
``SetPathEnergyCostOfVehicle("load", "slope", 1, v)`` add ``Σ load·slope``. Stops,
take-off and landing ride on the arcs into them. Costs are integers: the scale is chosen
per instance so the worst total stays far below 2^63. Plans are re-priced by the cost
model afterwards (polish, evaluator).

The battery cannot be a dimension (a leg's energy depends on the payload still on board),
so the model carries only its necessary condition: the arcs' energies at empty mass sum to
at most the usable energy. Every sortie the
solver returns is re-flown by the evaluator and any that breaks its battery (or, through
rounding, its payload) is split by the exact method on its own deliveries.

Determinism: the search stops on a solution count calibrated from the time limit, so for
the same input it returns the same plan; the wall-clock limit is a safety net whose use
the result reports.
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass

import numpy as np
from ortools.constraint_solver import pywrapcp, routing_enums_pb2

from routing.check.evaluate import check_sortie
from routing.model.problem_data import ProblemData, VehicleType
from routing.model.result import Sortie
from routing.search.construct import greedy_sorties

_INT_BUDGET = 2**62  # keep every cost sum well inside int64
# Above this many deliveries the search starts from the greedy construction (measured:
# better plans within 5-10 s from 50 deliveries up; below, the solver's own start is as good).
GREEDY_START_MIN = 40
# The construction aims at Eq. 35 energy; for the classic distance objective the solver's own
# savings/insertion starts do better on CVRPLIB, so the greedy start waits for sizes where a
# first solution may not come in time at all.
GREEDY_START_MIN_DISTANCE = 300


@dataclass(frozen=True)
class HeuristicOutcome:
    sorties: tuple[Sortie, ...]
    hit_time_limit: bool
    repaired: int
    detail: str
    dropped: tuple[int, ...] = ()


def _slots(data: ProblemData) -> list[int]:
    """Vehicle type of each routing vehicle (a potential sortie)."""
    n = data.num_deliveries
    q = data.payloads_kg[1:]
    slots: list[int] = []
    for t, vt in enumerate(data.vehicle_types):
        carry = vt.carries(q)
        need = int(carry.sum())
        if need == 0:
            continue
        if n <= 200:
            k = need  # every delivery could fly alone: leave the split fully open
        else:
            # Mass weighting favours short sorties, but beyond a few hundred vehicles the
            # routing model slows down; twice the bin-packing count plus slack suffices.
            cap = max(vt.max_payload_kg, 1e-9)
            k = min(need, 2 * math.ceil(float(q[carry].sum()) / cap) + n // 20 + 10)
        if vt.sortie_limit is not None:
            k = min(k, vt.sortie_limit)
        slots.extend([t] * k)
    return slots


def _solution_limit(n: int, time_limit_s: float) -> int:
    """Work limit standing in for the time limit (calibrated on this project's bench)."""
    # GLS reports about 140·(6/n)^0.55 solutions per second on one core of the bench
    # machine (137/s at n=6, 52/s at 12, 31/s at 30, 19/s at 100); aim well below the
    # limit so the work limit, not the clock, normally ends the search.
    # Rates vary about threefold between instances of one size, so the model is a
    # conservative fit and the target share is low; the float polish and the exact
    # recombination that follow recover most of what the shorter search leaves.
    rate = max(8.0, 100.0 * (6.0 / max(n, 6)) ** 0.7)
    return max(30, int(0.25 * rate * time_limit_s))


def solve_routing(
    data: ProblemData,
    time_limit_s: float,
    seed: int = 0,
    initial: list[Sortie] | None = None,
) -> HeuristicOutcome:
    """Plan with the OR-Tools routing solver; see the module docstring.

    Parameters
    ----------
    data
        The problem; every delivery must be carriable by some type (solve() filters).
    time_limit_s
        Wall-clock limit of the search.
    seed
        Unused by the single-threaded search but kept for a uniform interface.
    initial
        Optional sorties to start from.
    """
    t0 = time.perf_counter()
    n = data.num_deliveries
    if n == 0:
        return HeuristicOutcome((), False, 0, "no deliveries")
    slots = _slots(data)
    vts = data.vehicle_types
    d = data.distance_m
    q = data.payloads_kg

    d_max = float(d.max()) or 1.0
    q_max = max(float(q.max()), max(vt.max_payload_kg for vt in vts), 1e-9)
    energy = data.objective == "energy"
    used_types = sorted(set(slots))
    arcs = {t: data.cost.arc_linearised(t) for t in used_types}
    # Integer units: payload 1e-4 of the largest load; energy so that the largest fully
    # loaded arc is E_TARGET units (slopes then keep ~1e-9 of their value), distance 1e-6 of
    # the longest leg (at most 1 mm); then shrink if the worst objective could overflow.
    load_scale = 1e4 / q_max
    e_top = max(float((lb + sl * q_max).max()) for lb, _, sl in arcs.values()) or 1.0
    e_scale = min(1e13, _INT_BUDGET / 64 / (n + 1)) / e_top
    dist_scale = max(1.0, 1e6 / d_max) if d_max > 1e3 else 1e3
    worst = (n + 1) * (e_top * e_scale if energy else d_max * dist_scale)
    while worst > _INT_BUDGET / 64:
        e_scale /= 10
        dist_scale /= 10
        worst /= 10
    di = np.rint(d * dist_scale).astype(np.int64)
    qi = np.rint(q * load_scale).astype(np.int64)

    manager = pywrapcp.RoutingIndexManager(n + 1, len(slots), 0)
    model = pywrapcp.RoutingModel(manager)
    di_list = di.tolist()

    def matrix_callback(mat: list[list[int]]) -> int:
        def cb(a: int, b: int, mat=mat) -> int:
            return mat[manager.IndexToNode(a)][manager.IndexToNode(b)]

        return model.RegisterTransitCallback(cb)

    q_list = qi.tolist()

    def drop_cb(a: int) -> int:
        return -q_list[manager.IndexToNode(a)]

    drop_idx = model.RegisterUnaryTransitCallback(drop_cb)
    # The battery's necessary condition: every arc's energy at empty mass (plus the least
    # stop, take-off and landing), summed, within the usable energy.
    bound_cb = {
        t: matrix_callback(np.rint(arcs[t][0] * e_scale).astype(np.int64).tolist())
        for t in used_types
    }
    range_cap = [
        int(min(vts[t].usable_energy_j * e_scale, _INT_BUDGET / 4)) for t in slots
    ]
    model.AddDimensionWithVehicleTransitAndCapacity(
        [bound_cb[t] for t in slots], 0, range_cap, True, "battery"
    )
    load_cap = [math.floor(vts[t].max_payload_kg * load_scale + 0.5) for t in slots]
    model.AddDimensionWithVehicleCapacity(drop_idx, 0, load_cap, False, "load")
    load_dim = model.GetDimensionOrDie("load")
    for v in range(len(slots)):
        load_dim.CumulVar(model.End(v)).SetRange(0, 0)

    # Arc costs: the linearised arc energy's fixed part (energy) or d (distance); the
    # per-kg part rides on the "slope" dimension's transit, which the path-energy cost
    # weights by the payload on board.
    if energy:
        slope_cb = {}
        cost_cb = {}
        for t in used_types:
            _, fixed, per_kg = arcs[t]
            cost_cb[t] = matrix_callback(np.rint(fixed * e_scale).astype(np.int64).tolist())
            slope = np.rint(per_kg * e_scale / load_scale).astype(np.int64)
            slope_cb[t] = matrix_callback(slope.tolist())
        slope_cap = [int(_INT_BUDGET / 4)] * len(slots)
        model.AddDimensionWithVehicleTransitAndCapacity(
            [slope_cb[t] for t in slots], 0, slope_cap, True, "slope"
        )
    else:
        dist_cb = matrix_callback(di_list)
    for v, t in enumerate(slots):
        if energy:
            model.SetArcCostEvaluatorOfVehicle(cost_cb[t], v)
            model.SetPathEnergyCostOfVehicle("load", "slope", 1, v)
        else:
            model.SetArcCostEvaluatorOfVehicle(dist_cb, v)

    limited = any(vt.sortie_limit is not None for vt in vts)
    if limited:
        # With sortie limits some deliveries may not fit: let the solver drop them at a
        # penalty above any plan's cost, so it serves as many as it can.
        penalty = int(min(_INT_BUDGET / (4 * n), max(1.0, worst) * 10))
        for node in range(1, n + 1):
            model.AddDisjunction([manager.NodeToIndex(node)], penalty)

    params = pywrapcp.DefaultRoutingSearchParameters()
    params.first_solution_strategy = (
        routing_enums_pb2.FirstSolutionStrategy.PARALLEL_CHEAPEST_INSERTION
        if n <= 300
        else routing_enums_pb2.FirstSolutionStrategy.SAVINGS
    )
    params.local_search_metaheuristic = (
        routing_enums_pb2.LocalSearchMetaheuristic.GUIDED_LOCAL_SEARCH
    )
    # Leave room for reading the routes and the exact repair after the search.
    remaining = max(0.05, 0.7 * time_limit_s - (time.perf_counter() - t0) - 0.05)
    params.time_limit.FromMilliseconds(int(remaining * 1000))
    params.solution_limit = _solution_limit(n, time_limit_s)

    # Larger instances start from the greedy construction: a better start within short
    # limits, and on the largest ones the solver's own first solution may not come in time.
    fallback: list[Sortie] | None = None
    start_min = GREEDY_START_MIN if energy else GREEDY_START_MIN_DISTANCE
    if initial is None and not limited and n > start_min:
        initial = fallback = greedy_sorties(data, deadline=t0 + 0.25 * time_limit_s)

    assignment = None
    search_start = time.perf_counter()
    if initial:
        routes: list[list[int]] = [[] for _ in slots]
        free = {t: [v for v, s in enumerate(slots) if s == t] for t in set(slots)}
        for s in initial:
            if free.get(s.vehicle_type):
                routes[free[s.vehicle_type].pop(0)] = list(s.stops)
        model.CloseModelWithParameters(params)
        start = model.ReadAssignmentFromRoutes(routes, True)
        if start is not None:
            assignment = model.SolveFromAssignmentWithParameters(start, params)
    if assignment is None:
        assignment = model.SolveWithParameters(params)
    hit = time.perf_counter() - search_start >= 0.98 * remaining
    source = "OR-Tools routing"
    if assignment is None:
        if limited:
            raise RuntimeError("the routing solver found no plan within the time limit")
        # Never return nothing for want of time: the greedy plan is feasible by construction.
        sorties = fallback or greedy_sorties(data, deadline=t0 + 0.9 * time_limit_s)
        dropped: tuple[int, ...] = ()
        source = "greedy construction (the routing solver found no plan in time)"
        hit = True
    else:
        sorties, dropped = _read_routes(model, manager, assignment, slots, n)
    fixed, repaired = repair(data, sorties)
    from routing.polish import polish, recombine

    polish_deadline = t0 + 0.97 * time_limit_s
    fixed = polish(data, fixed, polish_deadline)
    fixed = recombine(data, fixed, polish_deadline)
    fixed = polish(data, fixed, polish_deadline)
    hit = hit or time.perf_counter() >= polish_deadline
    detail = (
        f"{source}, {len(slots)} sortie slots, GLS, then float polish and exact "
        "recombination of sortie pairs"
    )
    if fallback is not None and assignment is not None:
        detail = "greedy start, " + detail
    return HeuristicOutcome(tuple(fixed), hit, repaired, detail, dropped)


def _read_routes(
    model: pywrapcp.RoutingModel,
    manager: pywrapcp.RoutingIndexManager,
    assignment: pywrapcp.Assignment,
    slots: list[int],
    n: int,
) -> tuple[list[Sortie], tuple[int, ...]]:
    """The solver's routes as sorties, and the deliveries it dropped (disjunctions)."""
    dropped = tuple(
        node
        for node in range(1, n + 1)
        if assignment.Value(model.NextVar(manager.NodeToIndex(node))) == manager.NodeToIndex(node)
    )
    sorties: list[Sortie] = []
    for v, t in enumerate(slots):
        stops = []
        i = assignment.Value(model.NextVar(model.Start(v)))
        while not model.IsEnd(i):
            stops.append(manager.IndexToNode(i))
            i = assignment.Value(model.NextVar(i))
        if stops:
            sorties.append(Sortie(t, tuple(stops)))
    return sorties, dropped


def repair(data: ProblemData, sorties: list[Sortie]) -> tuple[list[Sortie], int]:
    """Split every sortie that breaks its battery or payload into feasible ones.

    Returns the plan and how many sorties were split.
    """
    out: list[Sortie] = []
    repaired = 0
    for s in sorties:
        c = check_sortie(data, s)
        if c.payload_ok and c.battery_ok:
            out.append(s)
            continue
        repaired += 1
        out.extend(_split(data, s))
    return out, repaired


def _split(data: ProblemData, s: Sortie) -> list[Sortie]:
    """Feasible sorties covering ``s``'s deliveries with its type (exact when small)."""
    from routing.exact.columns import enumerate_columns, partition_dp

    stops = list(s.stops)
    vt: VehicleType = data.vehicle_types[s.vehicle_type]
    if len(stops) <= 12:
        idx = [0, *stops]
        sub = dataclasses.replace(data.subset(idx), vehicle_types=(vt,))
        cols = enumerate_columns(sub, time.perf_counter() + 5.0)
        res = partition_dp(sub, cols, time.perf_counter() + 5.0)
        if res is not None:
            return [Sortie(s.vehicle_type, tuple(idx[i] for i in r.stops)) for r in res.sorties]
    # Greedy: cut the order into consecutive feasible pieces.
    out: list[Sortie] = []
    cur: list[int] = []
    for i in stops:
        trial = Sortie(s.vehicle_type, (*cur, i))
        c = check_sortie(data, trial)
        if c.payload_ok and c.battery_ok:
            cur.append(i)
        else:
            if cur:
                out.append(Sortie(s.vehicle_type, tuple(cur)))
            cur = [i]
    if cur:
        out.append(Sortie(s.vehicle_type, tuple(cur)))
    return out

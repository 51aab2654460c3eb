"""A cheap lower bound valid for any plan, used when no solver proves a better one.

Every sortie is a closed walk from the depot, so all sorties together contain a connected
spanning multigraph of the served locations: their total length is at least the minimum
spanning tree's, and at least twice the farthest delivery's shortest-path distance. Every
parcel rides from the depot to its delivery, at least its shortest-path distance. Hence

    E ≥ min_k(C_k·M_k)·L_lb + min_k(C_k)·Σ_j q_j·sp(0, j)

in paper mode. Off paper mode (wind, altitude, avionics) every price comes from the cost
model: a leg of length L carrying q kg costs at least ``L·(a + b·q)`` with (a, b) the least
over types of ``CostModel.least_line_per_m`` (a line below every arc's energy at every
load: EPM is nondecreasing in mass, checked on a grid of loads), so the legs cost at least
a·L_lb + b·Σ_j q_j·sp(0, j); every drop-off at least its stop at its own parcel's payload;
and every sortie at least one take-off and landing, with at least ⌈Σq / max payload⌉
sorties. (Paper mode has no stops, take-off or landing energies: the same formula.)
"""

from __future__ import annotations

import math

import numpy as np
from scipy.sparse.csgraph import dijkstra, minimum_spanning_tree

from routing.model.problem_data import ProblemData


def length_lower_bound_m(data: ProblemData) -> tuple[float, np.ndarray]:
    """(lower bound on total flown length, shortest-path distance depot → each location)."""
    n1 = data.distance_m.shape[0]
    if n1 <= 1:
        return 0.0, np.zeros(n1)
    sym = np.minimum(data.distance_m, data.distance_m.T)
    # csgraph reads 0 as "no edge"; a tiny weight keeps zero-length legs in the graph.
    graph = np.where(sym > 0, sym, 1e-12)
    np.fill_diagonal(graph, 0.0)
    mst = float(minimum_spanning_tree(graph).sum())
    sp = dijkstra(np.where(data.distance_m > 0, data.distance_m, 1e-12), indices=0)
    out_back = dijkstra(np.where(data.distance_m.T > 0, data.distance_m.T, 1e-12), indices=0)
    farthest = float(np.max(sp[1:] + out_back[1:]))
    return max(mst, farthest), np.asarray(sp)


def lower_bound(data: ProblemData, lengths: tuple[float, np.ndarray] | None = None) -> float:
    """A lower bound on the objective (J or m) of any plan serving every delivery.

    ``lengths``: (a lower bound on the total flown length, shortest paths from the depot)
    if already known (the capacity bound's radial length); by default
    :func:`length_lower_bound_m`.
    """
    if data.num_deliveries == 0:
        return 0.0
    length, sp = length_lower_bound_m(data) if lengths is None else lengths
    cm, c = data.least_objective_per_m()
    legs = max(0.0, cm) * length + max(0.0, c) * float(np.dot(data.payloads_kg[1:], sp[1:]))
    if data.length_objective or data.cost.is_linear:
        return legs
    cost = data.cost
    types = range(len(data.vehicle_types))
    q = data.payloads_kg
    deliveries = np.arange(1, data.num_deliveries + 1)
    stops = np.min([cost.stop_energy_j(t, deliveries, q[1:]) for t in types], axis=0)
    q_cap = max(v.max_payload_kg for v in data.vehicle_types)
    sorties = max(1, math.ceil(float(q.sum()) / q_cap - 1e-9)) if q_cap > 0 else 1
    ends = min(float(cost.takeoff_energy_j(t, 0.0)) + cost.landing_energy_j(t) for t in types)
    return legs + float(np.sum(stops)) + sorties * ends

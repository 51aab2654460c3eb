"""Lower bounds for plans no method proves: the capacity (radial) bound.

Every sortie s flies to its farthest delivery and back, so its length is at least
``max_{j∈s} r_j`` with ``r_j = sp(0, j) + sp(j, 0)`` (shortest paths), and since its payload
is at most Q, ``max_{j∈s} r_j ≥ Σ_{j∈s} (q_j / Q)·r_j``. Summed over sorties,

    L ≥ Σ_j q_j·r_j / Q_max,

the classic radial bound of capacitated routing. In paper mode every parcel also rides at
least sp(0, j), so ``E ≥ min(C·M)·max(L_radial, L_general) + min(C)·Σ_j q_j·sp(0, j)``;
off paper mode the general bound of ``routing.bounds.spanning`` with the same length (its
line below every leg's energy, stops, take-offs and landings). The bound is weak
(it ignores that sorties cannot all be full and radial); results say so through
``bound_kind``.
"""

from __future__ import annotations

import numpy as np
from scipy.sparse.csgraph import dijkstra

from routing.bounds.spanning import length_lower_bound_m, lower_bound
from routing.model.problem_data import ProblemData

CAPACITY = "capacity (radial bound; weak, the true gap is usually much smaller)"


def radial_length_m(data: ProblemData, out_m: np.ndarray | None = None) -> float:
    """Σ_j q_j·(sp(0, j) + sp(j, 0)) / max payload: a lower bound on the total length.

    ``out_m``: shortest-path distances depot → each location, if already computed.
    """
    d = data.distance_m
    q = np.asarray(data.payloads_kg, dtype=float)
    q_max = max(vt.max_payload_kg for vt in data.vehicle_types)
    if q_max <= 0 or data.num_deliveries == 0:
        return 0.0
    out = dijkstra(np.where(d > 0, d, 1e-12), indices=0) if out_m is None else out_m
    back = out if np.array_equal(d, d.T) else dijkstra(np.where(d.T > 0, d.T, 1e-12), indices=0)
    return float(np.dot(q[1:], (out + back)[1:]) / q_max)


def capacity_bound(data: ProblemData) -> float:
    """The capacity (radial) lower bound on any complete plan's objective (J or m)."""
    if data.num_deliveries == 0:
        return 0.0
    length, sp = length_lower_bound_m(data)
    return lower_bound(data, (max(length, radial_length_m(data, sp)), sp))

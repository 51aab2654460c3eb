"""PyVRP's iterated local search on a distance proxy, run in deterministic segments.

PyVRP optimises distance (integer-scaled) with capacity and, for the energy objective, the
battery's necessary condition ``L ≤ range`` as ``max_distance``, the range from the cost
model (``data.cost.range_m``: what take-off and landing leave of the battery over the least
energy per metre of any leg, ``E/(C·M)`` in paper mode, shorter with climbs, longer with a
tailwind leg). It knows nothing of the payload weighting: its routes feed the sortie pool,
which re-orders and re-prices every sortie exactly, and the set partitioning picks among
them.

Mixed fleets (energy objective, at most ``PROFILE_MAX`` deliveries) give every type its
own PyVRP profile, whose arc weight is the peer-E lower bound on the leg's energy,
``fixed_ij + q_j·max(per_kg_0j, per_kg_ij)`` from the cost model's load-linear leg
energies (``C_t·(M_t·d_ij + q_j·max(d_0j, d_ij))`` in paper mode: parcel j rides at least
the direct leg from the depot and the leg into j), with ``max_distance`` the usable
battery: PyVRP then chooses each route's type itself by what it costs that type. Every type
gets its own payload capacity (a type is never offered a parcel it cannot carry).

Each segment runs a fixed number of iterations from the best solution so far with its own
seed, so a longer budget replays the same segments and then adds more: for the same input
and seed, more time never gives a worse pool.
"""

from __future__ import annotations

import math

import numpy as np

from routing.model.problem_data import ProblemData

_INT_MAX = 2**62
# Mixed fleets up to this many deliveries get one arc-weight matrix per type (memory
# ``types × (n+1)²`` integers); beyond, one distance matrix with per-type unit costs.
PROFILE_MAX = 2000
# The profiles' integer energies: the largest arc weight becomes this many units.
_ENERGY_UNITS = 1e6
# Slack on the profiles' battery cut: off paper mode the load-linear leg energies are
# secants, not bounds, so the cut is kept loose (the pool re-checks every sortie).
_BATTERY_SLACK = 1.1


def energy_weights(data: ProblemData, t: int) -> np.ndarray:
    """Peer-E arc weights of type ``t`` (J): ``fixed_ij + q_j·max(per_kg_0j, per_kg_ij)``.

    A lower bound on what the leg i → j adds to a sortie's energy in paper mode (module
    docstring): the payload of ``j`` is carried at least over the longer of the direct
    leg from the depot and the leg into ``j``.
    """
    fixed, per_kg = data.cost.linearised(t)
    q = np.asarray(data.payloads_kg, dtype=float)
    carried = np.maximum(per_kg[0][None, :], per_kg)
    w = fixed + carried * q[None, :]
    np.fill_diagonal(w, 0.0)
    return w


def _scale(values: np.ndarray, target: float) -> float:
    """1 for integral data (CVRPLIB keeps its own rounding), else ``target / max``."""
    v = np.asarray(values, dtype=float)
    if np.all(np.abs(v - np.round(v)) < 1e-9) and v.max(initial=0.0) >= 10:
        return 1.0
    top = float(v.max(initial=0.0))
    return target / top if top > 0 else 1.0


class PyVRPSearch:
    """A PyVRP model of ``data`` with payload capacity ``capacity_factor × Q``.

    Parameters
    ----------
    data
        The problem; every delivery must be carriable (solve() filters).
    capacity_factor
        Fraction of each type's payload limit given to PyVRP: below 1 biases it towards the
        shorter, lighter sorties the mass weighting favours.
    """

    def __init__(self, data: ProblemData, capacity_factor: float = 1.0) -> None:
        import pyvrp

        self.data = data
        n = data.num_deliveries
        d = data.distance_m
        self.dist_scale = _scale(d, 1e5)
        di = np.rint(d * self.dist_scale).astype(np.int64)
        q = data.payloads_kg
        q_max = max(vt.max_payload_kg for vt in data.vehicle_types)
        self.load_scale = _scale(np.append(q, q_max), 1e3)
        qi = np.ceil(q * self.load_scale - 1e-9).astype(np.int64)
        cost = data.cost
        types = range(len(data.vehicle_types))
        if not data.length_objective:
            # Least energy per metre of each type: the empty drone's, C·M in paper mode.
            per_m = [cost.least_energy_per_m(t) for t in types]
            c_min = min(per_m)
        vtypes = []
        limited = False
        profiled = (not data.length_objective and len(data.vehicle_types) > 1
                    and n <= PROFILE_MAX)
        matrices = [di]
        if profiled:
            weights = [energy_weights(data, t) for t in types]
            top = max(float(w.max(initial=0.0)) for w in weights)
            self.energy_scale = _ENERGY_UNITS / top if top > 0 else 1.0
            matrices = [np.rint(w * self.energy_scale).astype(np.int64) for w in weights]
        for t, vt in enumerate(data.vehicle_types):
            cap = math.floor(vt.max_payload_kg * capacity_factor * self.load_scale + 1e-9)
            # Each type its own capacity, but never below the heaviest parcel it carries
            # (with a capacity factor below 1 that parcel must still fit).
            own = qi[1:][q[1:] <= vt.max_payload_kg * (1 + 1e-9)]
            cap = max(cap, int(own.max(initial=0)))
            if profiled:
                max_dist = int(min(_INT_MAX, math.floor(
                    _BATTERY_SLACK * vt.usable_energy_j * self.energy_scale)))
                unit = 1
            elif not data.length_objective:
                reach = cost.range_m(t)
                max_dist = int(min(_INT_MAX, math.floor(reach * self.dist_scale)))
                unit = max(1, round(100 * per_m[t] / c_min))
            else:
                max_dist, unit = _INT_MAX, 1
            num = n if vt.sortie_limit is None else min(n, vt.sortie_limit)
            limited |= vt.sortie_limit is not None
            vtypes.append(
                pyvrp.VehicleType(
                    num_available=max(1, num),
                    capacity=[cap],
                    max_distance=max_dist,
                    unit_distance_cost=unit,
                    profile=t if profiled else 0,
                )
            )
        # With sortie limits some deliveries may not fit: optional, at a prize above any plan.
        top_arc = max(int(m.max(initial=1)) for m in matrices)
        prize = int(min(_INT_MAX // (4 * max(n, 1)), 10 * (n + 1) * top_arc * 100))
        clients = [
            pyvrp.Client(
                location=i,
                delivery=[int(qi[i])],
                required=not limited,
                prize=prize if limited else 0,
            )
            for i in range(1, n + 1)
        ]
        locs = [pyvrp.Location(0.0, 0.0) for _ in range(n + 1)]
        self.model = pyvrp.ProblemData(
            locs, clients, [pyvrp.Depot(location=0)], vtypes, matrices,
            [np.zeros_like(m) for m in matrices]
        )
        self.best = None
        self.best_cost = math.inf
        self.iterations = 0

    def run(
        self, iterations: int, seed: int, max_runtime_s: float | None
    ) -> list[tuple[int, tuple]]:
        """One segment: ``iterations`` ILS steps (or ``max_runtime_s``; None: iterations
        only, a deterministic segment) from the best so far.

        Returns the best solution's sorties as (vehicle type, stops) pairs.
        """
        import pyvrp
        from pyvrp.stop import MaxIterations, MaxRuntime, MultipleCriteria

        stop = MaxIterations(iterations)
        if max_runtime_s is not None:
            stop = MultipleCriteria([stop, MaxRuntime(max(0.01, max_runtime_s))])
        # PyVRP's generator takes a 32-bit seed; the rounds' seeds (seed·1,000,003 + r) are
        # wider for large request seeds.
        res = pyvrp.solve(
            self.model, stop, seed=seed % 2**32, collect_stats=False, display=False,
            initial_solution=self.best,
        )
        self.iterations += iterations
        sol = res.best
        if sol.is_feasible() and res.cost() <= self.best_cost:
            self.best, self.best_cost = sol, res.cost()
        return self.routes(sol)

    def routes(self, sol=None) -> list[tuple[int, tuple[int, ...]]]:
        """(vehicle type, delivery indices 1..n) of each route of ``sol`` (default: best)."""
        sol = self.best if sol is None else sol
        if sol is None:
            return []
        out = []
        for rt in sol.routes():
            stops = tuple(int(a.idx) + 1 for a in rt if a.is_client())
            if stops:
                out.append((int(rt.vehicle_type()), stops))
        return out

    def seed_with(self, routes: list[tuple[int, tuple[int, ...]]]) -> None:
        """Use a plan (e.g. the partition's) as the next segment's start if PyVRP accepts it."""
        import pyvrp

        try:
            sol = pyvrp.Solution(self.model, [[i - 1 for i in r] for _, r in routes])
        except (ValueError, RuntimeError):
            return
        if sol.is_feasible():
            self.best, self.best_cost = sol, math.inf

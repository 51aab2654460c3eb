"""The pool search's lead: one long PyVRP run on the reference peer's own model, first.

Issue 17 measures droneroute against two references at equal wall time: ``peer-E`` for
the energy objective (PyVRP 0.14 with one profile per type, arc weight
``fixed_ij + q_j·max(per_kg_0j, per_kg_ij)`` — ``C_t·(M_t·d_ij + q_j·max(d_0j, d_ij))`` in
paper mode —, capacity per type, the usable battery as ``max_distance``; each route then
re-ordered exactly, flown by the cheapest type that carries it, and split optimally where
still over the battery) and PyVRP alone for the distance objective. The pool search runs
that very model first, one uninterrupted solve (PyVRP's population and late-acceptance
history are never restarted inside it), for ``SHARES["search_lead"]`` of its time (a
deterministic search: for the iterations an unloaded core does in that time;
``SHARES["search_lead_distance"]`` for the distance objective). Its plan,
post-processed exactly as peer-E's, becomes the incumbent and its routes and their
segments join the pool, so the rounds that follow (other PyVRP segments, union
re-planning, set partitioning from the incumbent) can only improve on the reference run
for the lead's share of the time.

``bench/peers.py`` builds peer-E from :func:`peer_e_model` and :func:`polish`: the bench's
peer and the search's lead are one model and one post-processing.
"""

from __future__ import annotations

import dataclasses
import time
import warnings

import numpy as np

from routing.model.problem_data import ProblemData
from routing.model.result import Sortie

# peer-E's integer energies: the largest arc weight becomes this many units; payloads in
# grams (its own rounding, kept so the lead is peer-E's model to the unit).
PEER_E_UNITS = 1e6
PEER_E_LOAD_SCALE = 1000
# Sorties up to this many stops are split optimally (an exact partition of their
# deliveries), longer ones greedily into consecutive feasible pieces.
SPLIT_EXACT_MAX = 12


def peer_e_model(data: ProblemData):
    """peer-E's PyVRP model of ``data`` (energy objective; module docstring)."""
    import pyvrp

    from routing.search.pyvrp_search import energy_weights

    n = data.num_deliveries
    types = data.vehicle_types
    weights = [energy_weights(data, t) for t in range(len(types))]
    top = max(float(w.max(initial=0.0)) for w in weights)
    scale = PEER_E_UNITS / top if top > 0 else 1.0
    mats = [np.rint(w * scale).astype(np.int64) for w in weights]
    qi = np.rint(data.payloads_kg * PEER_E_LOAD_SCALE).astype(np.int64)
    vtypes = [
        pyvrp.VehicleType(
            num_available=n,
            capacity=[int(np.floor(vt.max_payload_kg * PEER_E_LOAD_SCALE + 1e-9))],
            max_distance=int(vt.usable_energy_j * scale),
            profile=t,
        )
        for t, vt in enumerate(types)
    ]
    return pyvrp.ProblemData(
        [pyvrp.Location(0.0, 0.0) for _ in range(n + 1)],
        [pyvrp.Client(location=i, delivery=[int(qi[i])]) for i in range(1, n + 1)],
        [pyvrp.Depot(location=0)],
        vtypes,
        mats,
        [np.zeros_like(m) for m in mats],
    )


def solve_model(model, seed: int, iterations: int | None, runtime_s: float | None):
    """One PyVRP solve of ``model`` (one thread) by iterations, runtime or both; the result."""
    import pyvrp
    from pyvrp.stop import MaxIterations, MaxRuntime, MultipleCriteria

    stops = []
    if iterations is not None:
        stops.append(MaxIterations(max(1, int(iterations))))
    if runtime_s is not None:
        stops.append(MaxRuntime(max(0.01, runtime_s)))
    stop = stops[0] if len(stops) == 1 else MultipleCriteria(stops)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        # PyVRP's generator takes a 32-bit seed.
        return pyvrp.solve(model, stop, seed=seed % 2**32, display=False,
                           collect_stats=False)


def routes_of(solution) -> list[tuple[int, tuple[int, ...]]]:
    """(vehicle type, deliveries 1..n) of each non-empty route of a PyVRP solution."""
    out = []
    for rt in solution.routes():
        stops = tuple(int(a.idx) + 1 for a in rt if a.is_client())
        if stops:
            out.append((int(rt.vehicle_type()), stops))
    return out


def polish(pool, routes, deadline: float | None = None) -> tuple[list[Sortie], int]:
    """peer-E's post-processing of ``routes`` ((type, stops) pairs); (plan, splits).

    Each route joins ``pool`` (every type; the pool re-orders it exactly), is flown by the
    cheapest type that carries it within its battery, and is split by
    :func:`split_sortie` (with its PyVRP type) when no type can fly it.
    """
    data = pool.data
    out: list[Sortie] = []
    split = 0
    for t_pyvrp, r in routes:
        pool.add(r)
        priced = [(c, t) for t in range(len(data.vehicle_types))
                  if (c := pool.cost(t, r)) is not None]
        if priced:
            _, t = min(priced)
            out.append(Sortie(t, tuple(pool.order(t, r))))
            continue
        split += 1
        out.extend(split_sortie(data, Sortie(t_pyvrp, tuple(r)), deadline))
    return out, split


def split_sortie(data: ProblemData, s: Sortie, deadline: float | None = None) -> list[Sortie]:
    """Feasible sorties of ``s``'s type covering its deliveries: the optimal partition up
    to ``SPLIT_EXACT_MAX`` stops (when it fits before ``deadline``), else consecutive
    feasible pieces of its order."""
    from routing.check.evaluate import check_sortie
    from routing.exact.columns import enumerate_columns, partition_dp

    stops = list(s.stops)
    vt = data.vehicle_types[s.vehicle_type]
    end = time.perf_counter() + 5.0 if deadline is None else deadline
    if len(stops) <= SPLIT_EXACT_MAX and time.perf_counter() < end:
        idx = [0, *stops]
        sub = dataclasses.replace(data.subset(idx), vehicle_types=(vt,))
        try:
            res = partition_dp(sub, enumerate_columns(sub, end), end)
        except TimeoutError:
            res = None
        if res is not None:
            return [Sortie(s.vehicle_type, tuple(idx[i] for i in r.stops)) for r in res.sorties]
    out: list[Sortie] = []
    cur: list[int] = []
    for i in stops:
        c = check_sortie(data, Sortie(s.vehicle_type, (*cur, i)))
        if c.payload_ok and c.battery_ok:
            cur.append(i)
            continue
        if cur:
            out.append(Sortie(s.vehicle_type, tuple(cur)))
        cur = [i]
    if cur:
        out.append(Sortie(s.vehicle_type, tuple(cur)))
    return out


def lead_share(data: ProblemData) -> float:
    """The lead's share of a pool search's time on ``data`` (``SHARES``; module docstring)."""
    from routing.model.budget import SHARES

    return SHARES["search_lead_distance" if data.length_objective else "search_lead"]


def lead_iterations(data: ProblemData, time_limit_s: float, iter_s_per_delivery: float) -> int:
    """A deterministic lead's PyVRP iterations: what an unloaded core does in the lead's
    share of ``time_limit_s`` at ``iter_s_per_delivery`` (at least a hundred)."""
    per = iter_s_per_delivery * max(data.num_deliveries, 20)
    return max(100, int(lead_share(data) * time_limit_s / per))

"""droneroute beside PyVRP (and VROOM) in the same run, same instances, same wall time.

Run: ``.venv/bin/python bench/peers.py [--quick] [--only energy|cvrplib|hubs] [--limits 10,60]``.
Prints one JSON line ``{"name", "value", "unit", ...}`` per measurement.

Energy objective (issue 11): uniform deliveries in a 10 km square around a central depot,
payloads U(0.2, 3) kg, Q = 5 kg, m_v = 10 kg, C of the ``octo-16`` preset, usable battery
1.6 MJ (binding: the farthest solo sortie with 3 kg needs about 1.5 MJ). The reference is
PyVRP's distance plan (``MaxRuntime`` = the same limit, one thread) with each sortie then
re-ordered exactly for energy and priced by droneroute's evaluator; sorties over the battery
after that are split by droneroute's exact repair (counted in ``peer_repaired``).

CVRPLIB (distance objective): gap to the best-known solution for droneroute, PyVRP at the
same limit, and VROOM (exploration level 5, one thread; it has no time limit, so its time
is reported instead).

``peer-E`` (issue 17, :func:`peer_e_plan`): PyVRP 0.14 with one profile per drone type
whose arc weight is ``C_t·(M_t·d_ij + q_j·max(d_0j, d_ij))`` (a lower bound on the leg's
Eq. 35 energy, so the battery cut ``max_distance = E_t`` stays a necessary condition),
capacity per type, one thread, ``MaxRuntime`` the limit less its own build and
post-processing; then each route re-ordered exactly for energy, flown by the cheapest type
that carries it within its battery, and split optimally where still over the battery.
Its model and post-processing are ``routing.search.lead``'s, the same run droneroute's
pool search makes first (its lead), so the two cannot drift apart.

Runs alternate peer and droneroute on this shared machine; the load average is reported.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
import warnings
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from energy import get_drone, solve_optimum  # noqa: E402
from routing import ProblemData, Sortie, VehicleType, evaluate, solve  # noqa: E402
from routing.check.evaluate import check_sortie  # noqa: E402
from routing.search.pool import SortiePool  # noqa: E402

DATA = ROOT / "bench" / "data" / "cvrplib"
BATTERY_J = 1.6e6


def emit(name: str, value: float, unit: str, **extra) -> None:
    print(json.dumps({"name": name, "value": value, "unit": unit, **extra}), flush=True)


def energy_instance(n: int, seed: int) -> ProblemData:
    """The issue's energy instance: 10 km square, central depot, Q 5 kg, m_v 10 kg."""
    c = solve_optimum(get_drone("octo-16")).c_j_per_m_per_kg
    rng = np.random.default_rng(seed)
    pts = rng.uniform(0.0, 10_000.0, size=(n + 1, 2))
    pts[0] = 5_000.0
    d = np.sqrt(((pts[:, None] - pts[None]) ** 2).sum(axis=2))
    q = np.concatenate([[0.0], rng.uniform(0.2, 3.0, n)])
    return ProblemData(d, q, (VehicleType("octo-16 Q5", c, 10.0, 5.0, BATTERY_J, count=1),))


def pyvrp_plan(data: ProblemData, time_limit_s: float, seed: int = 0) -> list[tuple[int, ...]]:
    """PyVRP's distance plan (integer metres, capacity, battery range as max_distance)."""
    import pyvrp
    from pyvrp.stop import MaxRuntime

    n = data.num_deliveries
    d = data.distance_m
    integral = np.all(np.abs(d - np.round(d)) < 1e-9)
    di = np.rint(d if integral else d * 10).astype(np.int64)
    q = data.payloads_kg
    qi = np.rint(q if np.all(q == np.round(q)) else q * 1000).astype(np.int64)
    vt = data.vehicle_types[0]
    scale_q = 1 if np.all(q == np.round(q)) else 1000
    cap = round(vt.max_payload_kg * scale_q)
    if data.objective == "energy":
        reach = vt.usable_energy_j / (vt.c_j_per_m_per_kg * vt.empty_mass_kg)
        max_dist = int(reach * (1 if integral else 10))
    else:
        max_dist = 2**62
    model = pyvrp.ProblemData(
        [pyvrp.Location(0.0, 0.0) for _ in range(n + 1)],
        [pyvrp.Client(location=i, delivery=[int(qi[i])]) for i in range(1, n + 1)],
        [pyvrp.Depot(location=0)],
        [pyvrp.VehicleType(num_available=n, capacity=[cap], max_distance=max_dist)],
        [di],
        [np.zeros_like(di)],
    )
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res = pyvrp.solve(model, MaxRuntime(time_limit_s), seed=seed, display=False,
                          collect_stats=False)
    return [
        tuple(int(a.idx) + 1 for a in rt if a.is_client()) for rt in res.best.routes()
    ]


# peer-E keeps this much of its limit for its post-processing (re-ordering, type choice,
# splits), per delivery, besides what its build took.
PEER_E_POST_S_PER_DELIVERY = 2e-3


def _run_peer(model, t0: float, time_limit_s: float, n: int, seed: int):
    """PyVRP on ``model`` for what is left of ``time_limit_s`` since ``t0`` less peer-E's
    post-processing reserve: (result, build seconds, PyVRP's runtime)."""
    import pyvrp
    from pyvrp.stop import MaxRuntime

    build_s = time.perf_counter() - t0
    runtime_s = max(0.05, time_limit_s - build_s - PEER_E_POST_S_PER_DELIVERY * n)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res = pyvrp.solve(model, MaxRuntime(runtime_s), seed=seed, display=False,
                          collect_stats=False)
    return res, build_s, runtime_s


def peer_e_plan(data: ProblemData, time_limit_s: float, seed: int = 0,
                iterations: int | None = None) -> tuple[list[Sortie], dict]:
    """peer-E's plan (module docstring) within ``time_limit_s`` of wall time, and facts.

    The model and the post-processing are ``routing.search.lead``'s (``peer_e_model``,
    ``polish``): the same peer-E that droneroute's pool search runs first. ``iterations``
    replaces the wall time by PyVRP iterations (a deterministic peer, for tests).
    """
    from routing.search.lead import peer_e_model, polish, routes_of, solve_model

    t0 = time.perf_counter()
    n = data.num_deliveries
    model = peer_e_model(data)
    if iterations is None:
        res, build_s, runtime_s = _run_peer(model, t0, time_limit_s, n, seed)
    else:
        build_s = time.perf_counter() - t0
        res = solve_model(model, seed, iterations, None)
        runtime_s = res.runtime
    out, split = polish(SortiePool(data), routes_of(res.best))
    facts = {"peer_build_s": build_s, "peer_pyvrp_s": runtime_s, "peer_split": split,
             "peer_feasible_pyvrp": bool(res.best.is_feasible())}
    return out, facts


def hubs_instance(n: int, seed: int, hubs: int = 3):
    """Issue 20's several depots: ``n`` deliveries in a 12 km square, ``hubs`` hubs on a
    ring about its centre, one octo-16 type per hub (Q 5 kg, m_v 10 kg, usable 1.6 MJ)."""
    from routing.multi_depot import Hubs

    c = solve_optimum(get_drone("octo-16")).c_j_per_m_per_kg
    rng = np.random.default_rng(seed)
    xy = rng.uniform(0.0, 12_000.0, size=(n, 2))
    angle = 2 * np.pi * np.arange(hubs) / hubs
    at = 6_000.0 + 3_500.0 * np.stack([np.cos(angle), np.sin(angle)], axis=1)
    q = np.concatenate([[0.0], rng.uniform(0.2, 3.0, n)])
    types = tuple(VehicleType(f"octo-16 hub{h}", c, 10.0, 5.0, BATTERY_J, count=2)
                  for h in range(hubs))  # fmt: skip
    problems = []
    for h in range(hubs):
        pts = np.vstack([at[h], xy])
        d = np.sqrt(((pts[:, None] - pts[None]) ** 2).sum(axis=2))
        problems.append(ProblemData(d, q, types))
    return Hubs(tuple(problems), tuple(range(hubs)))


def peer_e_hubs_plan(hubs, time_limit_s: float, seed: int = 0) -> tuple[list[Sortie], dict]:
    """peer-E with start and end depots: PyVRP's multi-depot model, one vehicle type (and
    profile) per drone type starting and ending at its hub, peer-E's arc weights from that
    hub's problem; then each route re-ordered exactly from its hub, flown by the cheapest
    type of that hub, and split where still over the battery (as :func:`peer_e_plan`)."""
    import pyvrp

    from routing.search.pyvrp_search import energy_weights

    t0 = time.perf_counter()
    n, nh = hubs.num_deliveries, len(hubs.problems)
    types = hubs.problems[0].vehicle_types
    weights = [energy_weights(hubs.problems[hubs.home[t]], t) for t in range(len(types))]
    top = max(float(w.max(initial=0.0)) for w in weights)
    scale = 1e6 / top if top > 0 else 1.0
    far = int(4e6)  # between hubs: never flown
    mats = []
    for t, w in enumerate(weights):
        h = hubs.home[t]
        m = np.full((nh + n, nh + n), far, dtype=np.int64)
        wi = np.rint(w * scale).astype(np.int64)
        m[nh:, nh:] = wi[1:, 1:]
        m[h, nh:] = wi[0, 1:]
        m[nh:, h] = wi[1:, 0]
        np.fill_diagonal(m, 0)
        mats.append(m)
    qi = np.rint(hubs.problems[0].payloads_kg * 1000).astype(np.int64)
    vtypes = [pyvrp.VehicleType(num_available=n, capacity=[int(np.floor(vt.max_payload_kg * 1000
                                + 1e-9))], start_depot=hubs.home[t], end_depot=hubs.home[t],
                                max_distance=int(vt.usable_energy_j * scale), profile=t)
              for t, vt in enumerate(types)]  # fmt: skip
    model = pyvrp.ProblemData(
        [pyvrp.Location(0.0, 0.0) for _ in range(nh + n)],
        [pyvrp.Client(location=nh + i - 1, delivery=[int(qi[i])]) for i in range(1, n + 1)],
        [pyvrp.Depot(location=h) for h in range(nh)],
        vtypes, mats, [np.zeros_like(m) for m in mats],
    )
    res, build_s, runtime_s = _run_peer(model, t0, time_limit_s, n, seed)
    locals_ = [hubs.local(h) for h in range(nh)]
    pools = [SortiePool(data) for data, _ in locals_]
    out: list[Sortie] = []
    split = 0
    for rt in res.best.routes():
        t_g = int(rt.vehicle_type())
        h = hubs.home[t_g]
        data, glob = locals_[h]
        r = tuple(int(a.idx) + 1 for a in rt if a.is_client())  # client k is delivery k + 1
        pools[h].add(r)
        priced = [(c, t) for t in range(len(glob)) if (c := pools[h].cost(t, r)) is not None]
        if priced:
            _, t = min(priced)
            out.append(Sortie(glob[t], tuple(pools[h].order(t, r))))
            continue
        split += 1
        out.extend(Sortie(glob[s.vehicle_type], s.stops)
                   for s in _split(data, Sortie(glob.index(t_g), r)))  # fmt: skip
    facts = {"peer_build_s": build_s, "peer_pyvrp_s": runtime_s, "peer_split": split,
             "peer_feasible_pyvrp": bool(res.best.is_feasible())}
    return out, facts


def bench_hubs(sizes, limits, seed: int = 0) -> None:
    """Issue 20: droneroute's several-depot heuristic over peer-E with start and end depots
    at equal wall time, energy of each plan priced by ``evaluate_hubs``; target <= 0.995."""
    from routing.multi_depot import evaluate_hubs, solve_hubs_heuristic

    for n in sizes:
        hubs = hubs_instance(n, seed)
        for limit in limits:
            la = load()
            peer, facts = peer_e_hubs_plan(hubs, limit, seed)
            ev_peer = evaluate_hubs(hubs, peer)
            t0 = time.perf_counter()
            ours = solve_hubs_heuristic(hubs, limit, seed)
            ours_s = time.perf_counter() - t0
            ev = evaluate_hubs(hubs, ours.sorties, served={i for s in ours.sorties
                                                            for i in s.stops})  # fmt: skip
            # A ratio is only a like-for-like comparison when both plans fly every delivery
            # and pass the checks; otherwise it is printed but flagged.
            comparable = not ours.unserved and not ev.violations and not ev_peer.violations
            emit(f"hubs_{n}_{limit:g}s_ratio_to_peer_e", ev.objective / ev_peer.objective,
                 "ratio", target=0.995, comparable=comparable, hubs=len(hubs.problems),
                 peer_e_mj=ev_peer.objective / 1e6,
                 droneroute_mj=ev.objective / 1e6, droneroute_s=ours_s,
                 droneroute_unserved=len(ours.unserved), droneroute_feasible=not ev.violations,
                 peer_e_feasible=not ev_peer.violations, load_avg_1min=la, **facts)  # fmt: skip


def vroom_plan(data: ProblemData) -> tuple[list[tuple[int, ...]], float]:
    """VROOM's plan (exploration level 5, one thread) and its run time."""
    import vroom

    n = data.num_deliveries
    d = np.rint(data.distance_m).astype(np.uint32)
    vt = data.vehicle_types[0]
    inp = vroom.Input()
    inp.set_durations_matrix(profile="car", matrix_input=d)
    k = max(2, int(np.ceil(data.payloads_kg.sum() / vt.max_payload_kg)) * 2)
    cap = round(vt.max_payload_kg)
    inp.add_vehicle([vroom.Vehicle(v, start=0, end=0, capacity=[cap]) for v in range(k)])
    inp.add_job(
        [vroom.Job(i, location=i, delivery=[round(data.payloads_kg[i])]) for i in
         range(1, n + 1)]
    )
    t = time.perf_counter()
    sol = inp.solve(exploration_level=5, nb_threads=1)
    dt = time.perf_counter() - t
    routes: dict[int, list[int]] = {}
    df = sol.routes
    for _, row in df.iterrows():
        if row["type"] == "job":
            routes.setdefault(int(row["vehicle_id"]), []).append(int(row["id"]))
    return [tuple(r) for r in routes.values() if r], dt


# The benchmark's own repair of a peer's plan (it was routing/heuristic.py's, which no
# planner used any more): split sorties over the battery exactly where small.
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
    """Feasible sorties covering ``s``'s deliveries with its type (peer-E's split)."""
    from routing.search.lead import split_sortie

    return split_sortie(data, s)


def reorder_exactly(data: ProblemData, routes) -> tuple[list[Sortie], int]:
    """Each route re-ordered exactly for the objective; battery breakers split (repair)."""
    pool = SortiePool(data)
    out = []
    for r in routes:
        pool.add(r, [0])
        order = pool.order(0, r)
        out.append(Sortie(0, tuple(order) if order is not None else tuple(r)))
    fixed, repaired = repair(data, out)
    return fixed, repaired


def load() -> float:
    return float(os.getloadavg()[0])


def bench_energy(sizes, limits, seed: int = 0) -> None:
    for n in sizes:
        data = energy_instance(n, seed)
        for limit in limits:
            la = load()
            t = time.perf_counter()
            routes = pyvrp_plan(data, limit, seed)
            t_peer = time.perf_counter() - t
            plain = evaluate(data, [Sortie(0, r) for r in routes])
            ref, repaired = reorder_exactly(data, routes)
            ev_ref = evaluate(data, ref)
            t = time.perf_counter()
            r = solve(data, "auto", limit, seed=seed)
            t_dr = time.perf_counter() - t
            emit(
                f"energy_{n}_{int(limit)}s_ratio_to_pyvrp_reordered",
                r.objective / ev_ref.objective,
                "ratio",
                target=0.998,
                droneroute_mj=r.objective / 1e6,
                pyvrp_reordered_mj=ev_ref.objective / 1e6,
                pyvrp_as_returned_mj=plain.total_energy_j / 1e6,
                peer_repaired=repaired,
                droneroute_s=t_dr,
                pyvrp_s=t_peer,
                status=r.status,
                stop_reason=r.stop_reason,
                load_avg_1min=la,
            )
            peer_e, facts = peer_e_plan(data, limit, seed)
            ev_e = evaluate(data, peer_e)
            emit(f"energy_{n}_{int(limit)}s_ratio_to_peer_e", r.objective / ev_e.objective,
                 "ratio", target=0.995, peer_e_mj=ev_e.objective / 1e6,
                 peer_e_feasible=ev_e.feasible, load_avg_1min=la, **facts)
            if r.lower_bound is not None:
                emit(
                    f"energy_{n}_{int(limit)}s_bound_over_plan",
                    r.lower_bound / r.objective,
                    "ratio",
                    bound_kind=r.bound_kind,
                )


def cvrp_data(name: str) -> tuple[ProblemData, float]:
    import vrplib

    inst = vrplib.read_instance(str(DATA / f"{name}.vrp"))
    bks = float(vrplib.read_solution(str(DATA / f"{name}.sol"))["cost"])
    d = np.asarray(inst["edge_weight"], dtype=float)
    if inst.get("edge_weight_type") == "EUC_2D":
        d = np.round(d)
    vt = VehicleType("truck", 1.0, 1.0, float(inst["capacity"]), 1e15)
    q = np.asarray(inst["demand"], dtype=float)
    return ProblemData(d, q, (vt,), objective="distance"), bks


def bench_cvrplib(names, limits, vroom_too: bool) -> None:
    for name in names:
        data, bks = cvrp_data(name)
        for limit in limits:
            la = load()
            routes = pyvrp_plan(data, limit)
            peer = evaluate(data, [Sortie(0, r) for r in routes]).total_distance_m
            t = time.perf_counter()
            r = solve(data, "auto", limit)
            dt = time.perf_counter() - t
            emit(
                f"cvrplib_{name}_{int(limit)}s_gap_to_bks",
                100 * (r.objective / bks - 1),
                "%",
                pyvrp_gap_pct=100 * (peer / bks - 1),
                bks=bks,
                droneroute_cost=r.objective,
                droneroute_s=dt,
                method=r.method,
                load_avg_1min=la,
            )
        if vroom_too:
            vr, dt = vroom_plan(data)
            ev = evaluate(data, [Sortie(0, r) for r in vr])
            emit(f"cvrplib_{name}_vroom_gap_to_bks", 100 * (ev.total_distance_m / bks - 1), "%",
                 vroom_s=dt, feasible=ev.feasible)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--quick", action="store_true", help="one size, one CVRPLIB instance")
    parser.add_argument("--only", choices=["energy", "cvrplib", "hubs"], default=None)
    parser.add_argument("--limits", default=None, help="comma-separated seconds")
    parser.add_argument("--sizes", default=None, help="comma-separated delivery counts")
    parser.add_argument("--instances", default=None, help="comma-separated CVRPLIB names")
    args = parser.parse_args()
    limits = [float(x) for x in args.limits.split(",")] if args.limits else (
        [10.0] if args.quick else [10.0, 60.0]
    )
    sizes = [int(x) for x in args.sizes.split(",")] if args.sizes else (
        [100] if args.quick else [100, 250, 1000]
    )
    names = args.instances.split(",") if args.instances else (
        ["X-n101-k25"] if args.quick else
        ["X-n101-k25", "X-n157-k13", "X-n200-k36", "X-n256-k16", "X-n502-k39", "X-n1001-k43"]
    )
    if args.only in (None, "energy"):
        bench_energy(sizes, limits)
    if args.only in (None, "cvrplib"):
        bench_cvrplib(names, limits, vroom_too=not args.quick)
    if args.only in (None, "hubs"):
        hub_sizes = [int(x) for x in args.sizes.split(",")] if args.sizes else (
            [60] if args.quick else [200, 1000])
        bench_hubs(hub_sizes, limits)


if __name__ == "__main__":
    main()

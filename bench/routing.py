"""Routing benchmarks: prints one JSON line {"name", "value", "unit"} per measurement.

Run: ``.venv/bin/python bench/routing.py [--quick] [--only NAME,...]`` (full: about 20
minutes on 2 cores). Targets (issue 3): exact proves 12 deliveries in ≤ 2 s and 15 in
≤ 20 s; heuristic within 0.5 % of the optimum on 12 deliveries (20 seeds) in ≤ 2 s; 100
deliveries in 10 s within 2 % of a 10× longer run; 1,000 deliveries feasible within 120 s;
CVRPLIB gaps after 10 s; energy saved by the energy objective over the shortest-distance
plan. Issue 11 (``issue11_*``, on ``bench/peers.py``'s energy instances): exact proves
30-80 deliveries with short sorties and 25 with long sorties in ≤ 60 s; the heuristic at
10 s is within 0.5 % of those optima; 1,000 deliveries within 30 s with a bound; 5,000
complete within 120 s. Issue 21 (``issue21_*``, families of ``bench/timed_families.py``):
timed plans all bounded, exact proofs of 10-25 timed deliveries in ≤ 60 s, the gap at 50,
1,000 deliveries with windows on half in 30 s. Issue 20 (``airspace_*``, ``hubs_*``):
the leg table around 20 zones for 1,000 deliveries and 3 hubs in <= 2 s. Peers in the same
run: ``bench/peers.py``.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(1, str(ROOT / "bench"))

from energy import get_drone, solve_optimum  # noqa: E402
from routing import ProblemData, VehicleType, evaluate, solve  # noqa: E402


def emit(name: str, value: float, unit: str, **extra) -> None:
    print(json.dumps({"name": name, "value": value, "unit": unit, **extra}), flush=True)


def octo16() -> VehicleType:
    drone = get_drone("octo-16")
    opt = solve_optimum(drone)
    return VehicleType(
        "octo-16",
        opt.c_j_per_m_per_kg,
        drone.empty_mass_kg,
        drone.max_payload_kg,
        drone.usable_energy_j,
        count=2,
    )


def instance(n: int, seed: int, side_m: float = 6000.0, q=(0.5, 3.0)) -> ProblemData:
    """Uniform deliveries in a square around a central depot, octo-16 fleet."""
    rng = np.random.default_rng(seed)
    pts = rng.uniform(-side_m / 2, side_m / 2, size=(n + 1, 2))
    pts[0] = 0.0
    d = np.sqrt(((pts[:, None] - pts[None]) ** 2).sum(axis=2))
    payload = np.concatenate([[0.0], rng.uniform(q[0], q[1], n)])
    return ProblemData(d, payload, (octo16(),))


def bench_exact(quick: bool) -> None:
    for n, seeds in ((12, 3 if quick else 10), (15, 1 if quick else 5)):
        for label, q in (("parcels 0.5-3 kg", (0.5, 3.0)), ("parcels 0.1-0.5 kg", (0.1, 0.5))):
            times, proven = [], 0
            for seed in range(seeds):
                data = instance(n, seed, q=q)
                t = time.perf_counter()
                r = solve(data, "exact", 60.0)
                times.append(time.perf_counter() - t)
                proven += r.status == "optimal"
            tag = "light" if q[1] < 1 else "mixed"
            emit(f"exact_{n}_{tag}_max_time", max(times), "s", seeds=seeds, parcels=label)
            emit(f"exact_{n}_{tag}_proven", proven / seeds, "fraction", seeds=seeds)


def bench_heuristic_small(quick: bool) -> None:
    seeds = 5 if quick else 20
    gaps, times = [], []
    for seed in range(seeds):
        data = instance(12, 100 + seed)
        ex = solve(data, "exact", 60.0)
        t = time.perf_counter()
        he = solve(data, "heuristic", 2.0)
        times.append(time.perf_counter() - t)
        gaps.append(he.objective / ex.objective - 1)
    emit("heuristic_12_gap_to_optimum_max", 100 * max(gaps), "%", seeds=seeds)
    emit("heuristic_12_gap_to_optimum_mean", 100 * float(np.mean(gaps)), "%", seeds=seeds)
    emit("heuristic_12_time_max", max(times), "s", seeds=seeds, time_limit_s=2.0)


def bench_heuristic_100(quick: bool) -> None:
    seeds = 1 if quick else 5
    long_s = 30.0 if quick else 100.0
    for seed in range(seeds):
        data = instance(100, 200 + seed, side_m=12000.0)
        t = time.perf_counter()
        short = solve(data, "heuristic", 10.0)
        dt = time.perf_counter() - t
        long = solve(data, "heuristic", long_s)
        best = min(short.objective, long.objective)
        emit(f"heuristic_100_seed{seed}_time", dt, "s", time_limit_s=10.0)
        emit(
            f"heuristic_100_seed{seed}_gap_to_long_run",
            100 * (short.objective / best - 1),
            "%",
            long_run_s=long_s,
        )


def bench_heuristic_1000(quick: bool) -> None:
    n = 300 if quick else 1000
    limit = 40.0 if quick else 120.0
    data = instance(n, 7, side_m=20000.0)
    t = time.perf_counter()
    r = solve(data, "heuristic", limit)
    dt = time.perf_counter() - t
    best_j = r.objective
    ev = evaluate(data, r.sorties, served=set(range(1, n + 1)) - {i for i, _ in r.unserved})
    emit(f"heuristic_{n}_time", dt, "s", time_limit_s=limit, status=r.status)
    emit(f"heuristic_{n}_feasible", float(ev.feasible and not r.unserved), "bool")
    emit(f"heuristic_{n}_sorties", len(r.sorties), "count")
    if not quick:
        # A short limit on the same instance: the greedy start must still give a full plan.
        t = time.perf_counter()
        r = solve(data, "heuristic", 10.0)
        dt = time.perf_counter() - t
        complete = r.status == "feasible" and not r.unserved
        emit(f"heuristic_{n}_10s_time", dt, "s", time_limit_s=10.0, status=r.status)
        emit(f"heuristic_{n}_10s_complete", float(complete), "bool")
        emit(f"heuristic_{n}_10s_energy_over_120s", 100 * (r.objective / best_j - 1), "%")


def bench_cvrplib(quick: bool) -> None:
    from peers import cvrp_data

    names = ["E-n13-k4", "P-n16-k8", "A-n32-k5", "X-n101-k25"]
    if not quick:
        names += ["X-n157-k13", "X-n200-k36", "X-n256-k16"]
    for name in names:
        data, bks = cvrp_data(name)
        t = time.perf_counter()
        r = solve(data, "auto", 10.0)
        emit(
            f"cvrplib_{name}_gap_to_bks",
            100 * (r.objective / bks - 1),
            "%",
            bks=bks,
            cost=r.objective,
            method=r.method,
            time_s=time.perf_counter() - t,
        )


def bench_energy_saving(quick: bool) -> None:
    count = 10 if quick else 50
    savings = []
    for seed in range(count):
        data = instance(10, 1000 + seed)
        en = solve(data, "exact", 30.0)
        dist = ProblemData(data.distance_m, data.payloads_kg, data.vehicle_types, "distance")
        sd = solve(dist, "exact", 30.0)
        sd_energy = evaluate(data, sd.sorties).total_energy_j
        savings.append(1 - en.objective / sd_energy)
    emit(
        "energy_saving_vs_shortest_mean",
        100 * float(np.mean(savings)),
        "%",
        instances=count,
        deliveries=10,
    )
    emit("energy_saving_vs_shortest_max", 100 * float(np.max(savings)), "%", instances=count)


def bench_windows_100(quick: bool) -> None:
    """Issue 12: 100 deliveries, windows (30 min, within 3 h) on a third, 3 drones, 10 s.

    Reports the wall time, the independent schedule check, and the energy against the same
    deliveries planned without windows (also 10 s).
    """
    import dataclasses

    from routing.check.schedule import evaluate_schedule

    vt = dataclasses.replace(octo16(), count=3, drone=get_drone("octo-16"), battery_swap_s=300.0)
    for seed in range(1 if quick else 3):
        plain = dataclasses.replace(instance(100, seed), vehicle_types=(vt,))
        rng = np.random.default_rng(1000 + seed)
        early = np.zeros(101)
        late = np.full(101, 1e9)
        picked = rng.choice(np.arange(1, 101), size=33, replace=False)
        early[picked] = rng.uniform(0.0, 3 * 3600.0, picked.size)
        late[picked] = early[picked] + 1800.0
        timed = dataclasses.replace(plain, earliest_s=early, latest_s=late)
        t0 = time.perf_counter()
        res = solve(timed, "auto", 10.0)
        elapsed = time.perf_counter() - t0
        check = evaluate_schedule(timed, res.schedule)
        base = solve(plain, "auto", 10.0)
        emit("windows_100_time", elapsed, "s", seed=seed, limit_s=10.0,
             violations=len(check.violations), unserved=len(res.unserved),
             makespan_s=res.schedule.makespan_s)
        emit("windows_100_energy_vs_no_windows", 100 * (res.objective / base.objective - 1),
             "%", seed=seed, energy_j=res.objective, no_windows_energy_j=base.objective,
             wait_energy_j=res.schedule.wait_energy_j)


def bench_wind_saving(quick: bool) -> None:
    """Issue 10: the wind-aware plan against the calm plan flown in the same wind.

    20 instances of 10 deliveries in a 6 m/s wind from a random direction; both plans are
    exact and both are priced in the wind by the cost model (added by H-cost).
    """
    import dataclasses

    from energy.conditions import FlightConditions, Wind
    from routing.model.cost_model import track_deg_planar

    vt = dataclasses.replace(octo16(), drone=get_drone("octo-16"))
    savings = []
    for seed in range(5 if quick else 20):
        rng = np.random.default_rng(500 + seed)
        pts = rng.uniform(-3000, 3000, size=(11, 2))
        pts[0] = 0.0
        d = np.sqrt(((pts[:, None] - pts[None]) ** 2).sum(axis=2))
        q = np.concatenate([[0.0], rng.uniform(0.5, 3.0, 10)])
        track = track_deg_planar(pts[:, 0], pts[:, 1])
        wind = FlightConditions(wind=Wind(6.0, float(rng.uniform(0, 360))))
        windy = ProblemData(d, q, (vt,), conditions=wind, track_deg=track)
        calm = ProblemData(d, q, (vt,), track_deg=track)
        aware = solve(windy, "exact", 20.0)
        naive = evaluate(windy, solve(calm, "exact", 20.0).sorties)
        savings.append(1 - aware.objective / naive.objective)
    emit("wind_aware_saving_mean", 100 * float(np.mean(savings)), "%", instances=len(savings),
         wind_mps=6.0)
    emit("wind_aware_saving_max", 100 * float(np.max(savings)), "%", instances=len(savings))
    emit("wind_aware_saving_min", 100 * float(np.min(savings)), "%", instances=len(savings))


def issue11_instance(n: int, seed: int, q=(0.2, 3.0)) -> ProblemData:
    """``bench/peers.py``'s energy instance (10 km square, Q 5 kg) with other payloads."""
    from peers import BATTERY_J

    c = solve_optimum(get_drone("octo-16")).c_j_per_m_per_kg
    rng = np.random.default_rng(seed)
    pts = rng.uniform(0.0, 10_000.0, size=(n + 1, 2))
    pts[0] = 5_000.0
    d = np.sqrt(((pts[:, None] - pts[None]) ** 2).sum(axis=2))
    payload = np.concatenate([[0.0], rng.uniform(q[0], q[1], n)])
    return ProblemData(d, payload, (VehicleType("octo-16 Q5", c, 10.0, 5.0, BATTERY_J),))


def bench_issue11_exact(quick: bool) -> None:
    """Exact with short sorties (payloads > Q/4: ≤ 3 a sortie) and long ones (0.2-1 kg)."""
    cases = [(30, (1.3, 3.0)), (80, (1.3, 3.0))]
    if not quick:
        cases.insert(1, (50, (1.3, 3.0)))
    cases.append((25, (0.2, 1.0)))
    for n, q in cases:
        data = issue11_instance(n, 1, q)
        t = time.perf_counter()
        ex = solve(data, "exact", 60.0)
        dt = time.perf_counter() - t
        tag = "short" if q[0] > 1.25 else "long"
        emit(f"issue11_exact_{n}_{tag}_time", dt, "s", status=ex.status, target_s=60.0,
             stop_reason=ex.stop_reason, gap=ex.gap, bound_kind=ex.bound_kind,
             how=ex.method_reason)
        if ex.status != "optimal":
            continue
        t = time.perf_counter()
        he = solve(data, "heuristic", 10.0)
        emit(f"issue11_heuristic_{n}_{tag}_10s_gap_to_optimum",
             100 * (he.objective / ex.objective - 1), "%", target_pct=0.5,
             time_s=time.perf_counter() - t)


def bench_issue11_scale(quick: bool) -> None:
    """1,000 deliveries in 30 s with a bound; 5,000 complete within 120 s."""
    import os

    for n, limit in ((1000, 30.0),) if quick else ((1000, 30.0), (5000, 120.0)):
        data = issue11_instance(n, 0)
        t = time.perf_counter()
        r = solve(data, "auto", limit)
        dt = time.perf_counter() - t
        ev = evaluate(data, r.sorties)
        emit(f"issue11_scale_{n}_time", dt, "s", time_limit_s=limit, status=r.status,
             complete=bool(ev.feasible and not r.unserved), gap=r.gap, bound_kind=r.bound_kind,
             energy_mj=r.objective / 1e6,
             bound_over_plan=r.lower_bound / r.objective if r.lower_bound else 0.0,
             load_avg_1m=os.getloadavg()[0])


def bench_issue11_bound(quick: bool) -> None:
    """Lower bound / plan energy at 100 deliveries (10 s) and 1,000 (30 s), with its kind.

    Beyond ``--quick``, 100 deliveries also on seeds 1 and 2 and at 60 s (one instance is
    no evidence): those lines carry the limit and seed in their names.
    """
    import os

    cases = [(100, 10.0, 0)]
    if not quick:
        cases += [(100, 10.0, 1), (100, 10.0, 2), (100, 60.0, 0), (100, 60.0, 1),
                  (100, 60.0, 2), (1000, 30.0, 0)]
    for n, limit, seed in cases:
        data = issue11_instance(n, seed)
        t = time.perf_counter()
        r = solve(data, "auto", limit)
        dt = time.perf_counter() - t
        ratio = r.lower_bound / r.objective if r.lower_bound else 0.0
        usual = seed == 0 and limit == (10.0 if n <= 100 else 30.0)
        name = f"issue11_bound_{n}" + ("" if usual else f"_{limit:g}s_seed{seed}")
        emit(f"{name}_over_plan", ratio, "ratio", time_limit_s=limit, time_s=dt,
             bound_kind=r.bound_kind, target=0.98 if n <= 100 else 0.95,
             load_avg_1m=os.getloadavg()[0])


def _timed_row(name: str, data: ProblemData, method: str, limit: float, **extra):
    """One timed plan: wall time, status, bound and its kind, gap, both checks, sorties."""
    from routing.check.schedule import evaluate_schedule

    t0 = time.perf_counter()
    res = solve(data, method, limit)
    elapsed = time.perf_counter() - t0
    served = {i for s in res.sorties for i in s.stops}
    violations = len(evaluate_schedule(data, res.schedule).violations) + len(
        evaluate(data, res.sorties, served=served).violations)
    gap = None if res.gap is None else 100 * res.gap
    emit(name, elapsed, "s", limit_s=limit, method=method, status=res.status,
         energy_j=res.objective, lower_bound_j=res.lower_bound, bound_kind=res.bound_kind,
         bound_ok=res.lower_bound is not None and res.lower_bound <= res.objective * (1 + 1e-9),
         gap_pct=gap, violations=violations, unserved=len(res.unserved),
         sorties=len(res.sorties), **extra)
    return res


def bench_issue21_exact(quick: bool) -> None:
    """Issue 21: exact on 10-25 timed deliveries (1 km square, 2-8 drones, windows of
    15-60 min within 2 h, swaps, shift): proven optimal within 60 s; at 8 deliveries the
    same optimum as the exact labelling (the brute force's match is a test)."""
    from timed_families import small_family

    from routing.time.schedule import build_schedule
    from routing.time.timed import exact_timed

    for seed in range(1 if quick else 3):
        data = small_family(8, seed)
        sorties, drones = exact_timed(data, list(range(1, 9)))
        ref = build_schedule(data, sorties, drones).energy_j
        res = _timed_row(f"issue21_exact_8_seed{seed}_time", data, "exact", 60.0,
                         seed=seed, drones=data.vehicle_types[0].count)
        emit(f"issue21_exact_8_seed{seed}_vs_labelling", 100 * (res.objective / ref - 1), "%",
             energy_j=res.objective, labelling_j=ref)
    for n in (10,) if quick else (10, 15, 20, 25):
        for seed in range(1 if quick else 3):
            data = small_family(n, seed)
            _timed_row(f"issue21_exact_{n}_seed{seed}_time", data, "exact",
                       10.0 if quick else 60.0, seed=seed,
                       drones=data.vehicle_types[0].count, target_s=60.0)


def bench_issue21_bound(quick: bool) -> None:
    """Issue 21: every timed plan reports a bound ≤ its energy and its kind; the gap at 50
    deliveries in 60 s (target ≤ 2 %)."""
    from timed_families import city_family, small_family

    for n in (20,) if quick else (20, 35, 50):
        for seed in range(1 if quick else 3):
            limit = 5.0 if quick else 60.0
            _timed_row(f"issue21_bound_{n}_seed{seed}_{limit:g}s", small_family(n, seed),
                       "auto", limit, seed=seed, target_gap_pct=2.0 if n == 50 else None)
    for n in (100,) if quick else (100, 300):
        _timed_row(f"issue21_bound_city_{n}", city_family(n, 0), "auto",
                   5.0 if quick else 10.0, seed=0)


def bench_issue21_scale(quick: bool) -> None:
    """Issue 21: 1,000 city deliveries, windows on half, 30 s: sorties ≤ 1.3 × the same
    plan's without windows, energy ≤ 1.15 × its bound, within the time limit."""
    from timed_families import city_family

    n, limit = (200, 10.0) if quick else (1000, 30.0)
    for seed in range(1 if quick else 2):
        res = _timed_row(f"issue21_scale_{n}_seed{seed}_time", city_family(n, seed), "auto",
                         limit, seed=seed)
        plain = solve(city_family(n, seed, windows=False), "auto", limit)
        emit(f"issue21_scale_{n}_seed{seed}_sorties_vs_no_windows",
             len(res.sorties) / max(1, len(plain.sorties)), "ratio", target=1.3,
             sorties=len(res.sorties), no_windows_sorties=len(plain.sorties))
        if res.lower_bound:
            emit(f"issue21_scale_{n}_seed{seed}_energy_vs_bound",
                 res.objective / res.lower_bound, "ratio", target=1.15,
                 bound_kind=res.bound_kind)


def bench_airspace_leg_table(quick: bool) -> None:
    """Issue 20: the leg table around no-fly zones, 1,000 deliveries + 3 hubs, 20 zones of 25
    vertices (500 in all), 30 m buffer, in a 20 km square; target <= 2 s."""
    import shapely

    from routing.model.airspace import leg_table
    from routing.model.visibility import compile_kernels

    # The workers load the compiled kernels before taking a job (routing.kernels); so does
    # the bench, and it reports that one-off load beside the figure, not inside it.
    t0 = time.perf_counter()
    compile_kernels()
    emit("airspace_kernels_load_s", time.perf_counter() - t0, "s")
    n, zones_n, k = (200, 8, 25) if quick else (1000, 20, 25)
    rng = np.random.default_rng(20)
    zones = []
    for z in range(zones_n):
        c = rng.uniform(-8000, 8000, 2)
        a = np.sort(rng.uniform(0, 2 * np.pi, k))
        r = rng.uniform(300, 900) * rng.uniform(0.5, 1.0, k)
        ring = np.stack([c[0] + r * np.cos(a), c[1] + r * np.sin(a)], axis=1)
        zones.append((f"z{z}", shapely.make_valid(shapely.Polygon(ring))))
    pts = rng.uniform(-10_000, 10_000, (n + 3, 2))
    t0 = time.perf_counter()
    table = leg_table(pts, zones, 30.0)
    elapsed = time.perf_counter() - t0
    bent = int(np.sum(~table._straight & np.isfinite(table.distance_m)))
    emit("airspace_leg_table_s", elapsed, "s", deliveries=n, hubs=3, zones=zones_n,
         vertices=zones_n * k, bent_legs=bent, target_s=2.0)  # fmt: skip
    # In wind the cost model also needs every bent leg's straight segments (their headings).
    t0 = time.perf_counter()
    segments = table.segments()
    seg_s = time.perf_counter() - t0
    emit("airspace_leg_segments_s", seg_s, "s", deliveries=n, bent_legs=segments.count,
         segments=len(segments.length_m))  # fmt: skip
    emit("airspace_leg_table_wind_s", elapsed + seg_s, "s", deliveries=n, hubs=3,
         zones=zones_n, vertices=zones_n * k, target_s=2.0)  # fmt: skip


def hubs_request_body(n: int, zones_n: int, k: int, wind: bool, seed: int = 20) -> dict:
    """A planar several-hub request: ``n`` deliveries in a 20 km square, 3 hubs beyond its
    corners, ``zones_n`` star zones of ``k`` vertices, 30 m buffer (the leg-table case's)."""
    rng = np.random.default_rng(seed)
    zones = []
    for z in range(zones_n):
        c = rng.uniform(-8000, 8000, 2)
        a = np.sort(rng.uniform(0, 2 * np.pi, k))
        r = rng.uniform(300, 900) * rng.uniform(0.5, 1.0, k)
        ring = np.stack([c[0] + r * np.cos(a), c[1] + r * np.sin(a)], axis=1)
        zones.append({"id": f"z{z}", "polygon": ring.tolist()})
    hubs = [{"id": "h0", "x_m": -12000, "y_m": -12000}, {"id": "h1", "x_m": 12000, "y_m": -12000},
            {"id": "h2", "x_m": 0, "y_m": 12500}]  # fmt: skip
    pts = rng.uniform(-10_000, 10_000, (n, 2))
    body = {"depots": hubs,
            "deliveries": [{"id": f"d{i}", "x_m": float(x), "y_m": float(y), "payload_kg": 1.0}
                           for i, (x, y) in enumerate(pts)],
            "fleet": [{"drone": "octo-16", "count": 2, "depot": h["id"]} for h in hubs],
            "airspace": {"buffer_m": 30.0, "no_fly_zones": zones}}  # fmt: skip
    if wind:
        body["conditions"] = {"wind": {"speed_mps": 6.0, "from_deg": 250.0}}
    return body


def bench_hubs_problem_build(quick: bool) -> None:
    """Issue 20: the several-hub problems of 1,000 deliveries, 3 hubs, 20 zones (500
    vertices), calm and in wind: one leg table shared by the hubs (``shared``), and for
    reference a table per hub; each after a warm-up (kernels and cruise tables loaded)."""
    from app.schemas.routes import PlanRequest
    from app.services.hubs import hub_problems
    from routing.model.visibility import compile_kernels

    compile_kernels()
    n, zones_n, k = (200, 8, 25) if quick else (1000, 20, 25)
    for wind in (False, True):
        body = hubs_request_body(n, zones_n, k, wind)
        hub_problems(PlanRequest.model_validate(body))  # warm: cruise tables, kernels
        for share in (True, False):
            req = PlanRequest.model_validate(body)
            t0 = time.perf_counter()
            hub_problems(req, share_legs=share)
            emit(f"hubs_problem_build{'_wind' if wind else ''}{'' if share else '_per_hub'}_s",
                 time.perf_counter() - t0, "s", deliveries=n, hubs=3, zones=zones_n,
                 vertices=zones_n * k, shared=share, target_s=2.0)  # fmt: skip


BENCHES = {
    "exact": bench_exact,
    "heuristic_small": bench_heuristic_small,
    "energy_saving": bench_energy_saving,
    "cvrplib": bench_cvrplib,
    "heuristic_100": bench_heuristic_100,
    "heuristic_1000": bench_heuristic_1000,
    "wind_saving": bench_wind_saving,
    "windows_100": bench_windows_100,
    "issue11_exact": bench_issue11_exact,
    "issue11_scale": bench_issue11_scale,
    "issue11_bound": bench_issue11_bound,
    "issue21_exact": bench_issue21_exact,
    "issue21_bound": bench_issue21_bound,
    "issue21_scale": bench_issue21_scale,
    "airspace_leg_table": bench_airspace_leg_table,
    "hubs_problem_build": bench_hubs_problem_build,
}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--quick", action="store_true", help="fewer seeds, smaller sizes")
    parser.add_argument("--only", default=None, help=f"comma-separated: {', '.join(BENCHES)}")
    args = parser.parse_args()
    for name in args.only.split(",") if args.only else BENCHES:
        BENCHES[name](args.quick)


if __name__ == "__main__":
    main()

"""The anytime optimiser on a busy machine (issue 17): deadline, quality under load, peer-E.

Run: ``.venv/bin/python bench/anytime.py [--quick] [--burners 0,2,6] [--sizes 100,250,1000]
[--limits 10,30] [--families uniform,clustered,ring,city] [--fleets single,mixed]
[--windows] [--deterministic]``.

Prints one JSON line ``{"name", "value", "unit", ...}`` per measurement:

- ``..._runtime_over_limit``: wall time of the whole ``droneroute plan`` process (start-up
  included) over ``time_limit_s`` (target ≤ 1.05, plus 0.5 s);
- ``..._ratio_to_peer_e``: droneroute's energy over peer-E's (``bench/peers.py``) at equal
  wall time, both priced by ``routing.evaluate`` (target ≤ 0.995);
- ``..._bound_over_best``: droneroute's lower bound over the better of the two plans
  (targets ≥ 0.97 at 100 and 250 deliveries, ≥ 0.95 at 1,000);
- ``..._energy_over_b0``: energy at N burners over energy at 0 burners, same request and
  limit (targets ≤ 1.02 at 100 and 250, ≤ 1.05 at 1,000);
- with ``--deterministic``, ``..._same_sorties_as_b0``: 1 when the plan with
  ``solver.deterministic: true`` is identical to the one at 0 burners.

``--burners N[,M...]`` starts N CPU burners (busy-looping child processes) for each listed
count in turn, stopped afterwards by their own process ids. Instance families (seeded here,
planar, depot at the origin): ``uniform`` (10 km square), ``clustered`` (six clusters of
σ 500 m), ``ring`` (radius 3.5-4.5 km), ``city`` (60 % in a core of σ 800 m, 40 % in four
suburbs 6 km out); ``single`` fleets are 4 octo-16, ``mixed`` 3 octo-16 + 2 m100; payloads
U(0.2, 3) kg (mixed: a third U(0.1, 0.9) kg, which the m100 carries).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from bench.peers import emit, load, peer_e_plan  # noqa: E402

FAMILIES = ("uniform", "clustered", "ring", "city")
FLEETS = {
    "single": [{"drone": "octo-16", "count": 4}],
    "mixed": [{"drone": "octo-16", "count": 3}, {"drone": "m100", "count": 2}],
}
# Each family's own seed stream (the issue asks for our own seeds).
SEED_BASE = {"uniform": 1700, "clustered": 1710, "ring": 1720, "city": 1730}


def points_m(family: str, n: int, rng: np.random.Generator) -> np.ndarray:
    """``n`` delivery positions (m) of a family around a depot at the origin."""
    if family == "uniform":
        return rng.uniform(-5000.0, 5000.0, size=(n, 2))
    if family == "clustered":
        centres = rng.uniform(-4500.0, 4500.0, size=(6, 2))
        return centres[rng.integers(0, 6, n)] + rng.normal(0.0, 500.0, size=(n, 2))
    if family == "ring":
        r = rng.uniform(3500.0, 4500.0, n)
        a = rng.uniform(0.0, 2 * np.pi, n)
        return np.c_[r * np.cos(a), r * np.sin(a)]
    if family == "city":
        core = rng.normal(0.0, 800.0, size=(n, 2))
        angles = np.array([0.3, 1.9, 3.4, 5.0])
        suburbs = 6000.0 * np.c_[np.cos(angles), np.sin(angles)]
        sub = suburbs[rng.integers(0, 4, n)] + rng.normal(0.0, 600.0, size=(n, 2))
        return np.where((rng.uniform(size=n) < 0.6)[:, None], core, sub)
    raise ValueError(f"unknown family {family!r}; use one of {', '.join(FAMILIES)}")


def request(family: str, fleet: str, n: int, limit_s: float, windows: bool,
            deterministic: bool) -> dict:
    """A planar plan request of the family (seeded by family and size)."""
    rng = np.random.default_rng(SEED_BASE[family] + n)
    pts = points_m(family, n, rng)
    q = rng.uniform(0.2, 3.0, n)
    if fleet == "mixed":
        light = rng.uniform(size=n) < 1 / 3
        q = np.where(light, rng.uniform(0.1, 0.9, n), q)
    deliveries = []
    for i in range(n):
        d = {"id": f"p{i}", "x_m": round(float(pts[i, 0]), 1), "y_m": round(float(pts[i, 1]), 1),
             "payload_kg": round(float(q[i]), 3)}
        if windows and i % 3 == 0:
            start = float(rng.uniform(0.0, 3 * 3600.0))
            d["time_window"] = {"earliest_s": round(start, 1), "latest_s": round(start + 3600, 1)}
        deliveries.append(d)
    solver = {"method": "auto", "time_limit_s": limit_s, "seed": 0}
    if deterministic:
        solver["deterministic"] = True
    return {"depot": {"id": "hub", "x_m": 0.0, "y_m": 0.0}, "deliveries": deliveries,
            "fleet": FLEETS[fleet], "objective": "energy", "solver": solver}


def start_burners(k: int) -> list[subprocess.Popen]:
    """``k`` busy-looping child processes (this script's own)."""
    return [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(k)]


def stop_burners(procs: list[subprocess.Popen]) -> None:
    for p in procs:
        p.terminate()
    for p in procs:
        p.wait(timeout=10)


def run_cli(body: dict) -> tuple[dict, float]:
    """``droneroute plan`` as its own process: the answer and the process wall time (s)."""
    with tempfile.NamedTemporaryFile("w", suffix=".json", delete=False) as f:
        json.dump(body, f)
        path = f.name
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    t = time.perf_counter()
    out = subprocess.run([sys.executable, "-m", "app.cli.main", "plan", path],
                         capture_output=True, text=True, env=env, check=False)
    wall = time.perf_counter() - t
    os.unlink(path)
    if out.returncode not in (0, 3):
        raise RuntimeError(f"droneroute plan failed ({out.returncode}): {out.stderr[-500:]}")
    return json.loads(out.stdout), wall


def priced(data, ids: list[str], answer: dict):
    """droneroute's answer as routing sorties, priced by ``routing.evaluate``."""
    from routing import Sortie, evaluate

    index = {name: i for i, name in enumerate(ids)}
    sorties = [Sortie(int(s["fleet_index"]), tuple(index[x] for x in s["stops"]))
               for s in answer["sorties"]]
    return sorties, evaluate(data, sorties)


def sorties_digest(answer: dict) -> str:
    """The plan's sorties (type, stops), hashed: equal digests, identical sorties."""
    key = sorted((s["fleet_index"], tuple(s["stops"])) for s in answer["sorties"])
    return hashlib.sha256(json.dumps(key).encode()).hexdigest()


def bench_case(family, fleet, n, limit, windows, deterministic, burners, seen) -> None:
    from app.schemas.routes import PlanRequest
    from app.services.problem import build_problem
    from routing import evaluate

    body = request(family, fleet, n, limit, windows, deterministic)
    data, _, _, _, ids = build_problem(PlanRequest.model_validate(body))
    tag = f"anytime_{family}_{fleet}_{n}{'_windows' if windows else ''}_{int(limit)}s_b{burners}"
    la = load()
    answer, wall = run_cli(body)
    _, ev = priced(data, ids, answer)
    facts = {"load_avg_1min": la, "burners": burners, "stop_reason": answer["stop_reason"],
             "status": answer["status"], "droneroute_mj": ev.total_energy_j / 1e6,
             "reported_runtime_s": answer["runtime_s"]}
    emit(f"{tag}_runtime_over_limit", wall / limit, "ratio", target="<= 1.05 (+0.5 s)",
         process_wall_s=wall, **facts)
    best = ev.total_energy_j
    if not windows:  # peer-E has no time windows
        peer, pf = peer_e_plan(data, limit, seed=0)
        pev = evaluate(data, peer)
        best = min(best, pev.total_energy_j) if pev.feasible else best
        emit(f"{tag}_ratio_to_peer_e", ev.total_energy_j / pev.total_energy_j, "ratio",
             target=0.995, peer_e_mj=pev.total_energy_j / 1e6, peer_feasible=pev.feasible,
             **pf, **facts)
    if answer.get("lower_bound_j") is not None and best > 0:
        emit(f"{tag}_bound_over_best", answer["lower_bound_j"] / best, "ratio",
             target=0.97 if n <= 250 else 0.95, bound_kind=answer.get("bound_kind"), **facts)
    key = (family, fleet, n, limit, windows)
    if burners == 0 or key not in seen:
        seen[key] = (ev.total_energy_j, sorties_digest(answer))
    else:
        e0, digest0 = seen[key]
        emit(f"{tag}_energy_over_b0", ev.total_energy_j / e0, "ratio",
             target=1.02 if n <= 250 else 1.05, **facts)
        if deterministic:
            emit(f"{tag}_same_sorties_as_b0", float(sorties_digest(answer) == digest0),
                 "bool", target=1, **facts)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quick", action="store_true",
                        help="smoke run: one small uniform single-fleet case, 3 s, 0 burners")
    parser.add_argument("--burners", default="0", help="comma-separated CPU burner counts")
    parser.add_argument("--sizes", default=None, help="comma-separated delivery counts")
    parser.add_argument("--limits", default=None, help="comma-separated seconds")
    parser.add_argument("--families", default=None, help=", ".join(FAMILIES))
    parser.add_argument("--fleets", default=None, help="single,mixed")
    parser.add_argument("--windows", action="store_true", help="a third of deliveries get "
                        "one-hour windows (no peer-E then)")
    parser.add_argument("--deterministic", action="store_true",
                        help="plan with solver.deterministic: true and compare sorties")
    args = parser.parse_args()
    burners = [int(x) for x in args.burners.split(",")]
    sizes = [int(x) for x in args.sizes.split(",")] if args.sizes else (
        [30] if args.quick else [100, 250, 1000])
    limits = [float(x) for x in args.limits.split(",")] if args.limits else (
        [3.0] if args.quick else [10.0, 30.0])
    families = args.families.split(",") if args.families else (
        ["uniform"] if args.quick else list(FAMILIES))
    fleets = args.fleets.split(",") if args.fleets else (
        ["single"] if args.quick else list(FLEETS))
    seen: dict = {}
    for k in burners:
        procs = start_burners(k)
        try:
            for family in families:
                for fleet in fleets:
                    for n in sizes:
                        for limit in limits:
                            bench_case(family, fleet, n, limit, args.windows,
                                       args.deterministic, k, seen)
        finally:
            stop_burners(procs)


if __name__ == "__main__":
    main()

"""Batch throughput: jobs per second under each executor, and Dask's overhead.

Runs :func:`app.jobs.batch.run_batch` end to end (results written, fsynced, renamed; summary
kept) on 1,000 optimum jobs and 100 ten-delivery plan jobs, with 1 and 2 workers, on the
local process pool and on a Dask ``LocalCluster``. Executor start-up is timed apart from
the run, since a long batch pays it once. Prints one JSON line per number:
``{"name", "value", "unit"}``.

    .venv/bin/python bench/batch.py            # the full run (about a minute on 2 cores)
    .venv/bin/python bench/batch.py --quick    # 200 optimum, 20 plan jobs
    .venv/bin/python bench/batch.py --service-plans   # the scenario below, alone

``--service-plans``: a real ``droneroute serve`` (its default two job workers) gets 6
concurrent 300-delivery plan jobs (heuristic, ``time_limit_s`` 3) while two CPU burners
(``while True: pass``) run; every job must succeed, none may be lost to its worker. Prints
how many succeeded, the wall time and the slowest job.
"""

from __future__ import annotations

import argparse
import json
import os
import random
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

# Run as a script, this folder comes first on sys.path and bench/energy.py would shadow the
# energy package: import from the project root instead.
_HERE = Path(__file__).resolve().parent
sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != _HERE]
sys.path.insert(0, str(_HERE.parent))

from app.jobs.batch import Job, load_jobs, run_batch  # noqa: E402
from app.jobs.executors import make_executor  # noqa: E402

DRONES = ("m100", "alta8", "octo-16")


def optimum_envelopes(n: int) -> list[dict]:
    """``n`` optimum jobs over distinct payloads, so the per-drone cache rarely helps."""
    from energy import get_drone

    limits = {d: get_drone(d).max_payload_kg for d in DRONES}
    per_drone = max(1, n // len(DRONES))
    envs = []
    for i in range(n):
        drone = DRONES[i % len(DRONES)]
        payload = round(limits[drone] * 0.9 * (i // len(DRONES)) / per_drone, 4)
        envs.append({"id": f"opt-{i}", "kind": "optimum",
                     "request": {"drone": drone, "payload_kg": payload}})
    return envs


def plan_envelopes(n: int, deliveries: int = 10) -> list[dict]:
    """``n`` plan jobs of ``deliveries`` stops each within a few km of the depot."""
    envs = []
    for i in range(n):
        stops = [
            {"id": f"d{k}", "x_m": -2500.0 + 211.0 * ((i * 7 + k * 13) % 25),
             "y_m": -2500.0 + 173.0 * ((i * 11 + k * 5) % 29),
             "payload_kg": round(0.3 + 0.25 * ((i + k) % 6), 2)}
            for k in range(deliveries)
        ]
        envs.append({"id": f"plan-{i}", "kind": "plan", "request": {
            "depot": {"id": "hub", "x_m": 0, "y_m": 0},
            "deliveries": stops,
            "fleet": [{"drone": "octo-16", "count": 2}],
            "objective": "energy",
            "solver": {"method": "auto", "time_limit_s": 2},
        }})
    return envs


def _jobs(envs: list[dict], folder: Path) -> list[Job]:
    path = folder / "jobs.jsonl"
    path.write_text("\n".join(json.dumps(e) for e in envs) + "\n", encoding="utf-8")
    return load_jobs([str(path)])


def measure(kind: str, workers: int, envs: list[dict]) -> tuple[float, float, dict]:
    """(start-up s, run s, summary) of one batch on a fresh executor."""
    with tempfile.TemporaryDirectory(prefix="bench-batch-") as tmp:
        jobs = _jobs(envs, Path(tmp))
        t0 = time.perf_counter()
        executor = make_executor(kind, workers)  # type: ignore[arg-type]
        # Warm-up jobs, a few per worker, so start-up includes every worker's imports
        # (OR-Tools for plans) and the run measures the steady state.
        for fut in [executor.submit(envs[0], 600.0) for _ in range(3 * workers)]:
            fut.result()
        startup = time.perf_counter() - t0
        try:
            t1 = time.perf_counter()
            summary = run_batch(jobs, Path(tmp) / "out", executor, progress=False)
            run = time.perf_counter() - t1
        finally:
            executor.close()
    return startup, run, summary


def big_plan(n: int, seed: int, time_limit_s: float = 3.0) -> dict:
    """A ``n``-delivery heuristic plan around a Davis hub (within about 2 km)."""
    rng = random.Random(seed)
    return {
        "depot": {"id": "hub", "lat": 38.54, "lon": -121.76},
        "deliveries": [
            {"id": f"d{k}", "lat": 38.54 + rng.uniform(-0.018, 0.018),
             "lon": -121.76 + rng.uniform(-0.022, 0.022),
             "payload_kg": round(rng.uniform(0.2, 1.2), 2)}
            for k in range(n)
        ],
        "fleet": [{"drone": "octo-16", "count": 6}],
        "objective": "energy",
        "solver": {"method": "heuristic", "time_limit_s": time_limit_s},
    }


def _http(method: str, url: str, body: dict | None = None) -> tuple[int, dict]:
    # Imported here: bench/http.py would shadow the standard library's http before the
    # sys.path fix above has run.
    import urllib.error
    import urllib.request

    data = json.dumps(body).encode() if body is not None else None
    req = urllib.request.Request(url, data=data, method=method,
                                 headers={"Content-Type": "application/json"})
    try:
        with urllib.request.urlopen(req, timeout=60) as r:
            return r.status, json.loads(r.read() or b"null")
    except urllib.error.HTTPError as e:
        return e.code, json.loads(e.read() or b"null")


def service_plans(jobs: int = 6, deliveries: int = 300, burners: int = 2) -> None:
    """The issue-9 scenario: big plan jobs through the service's pool on a busy machine."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    base = f"http://127.0.0.1:{port}"
    tmp = tempfile.mkdtemp(prefix="bench-service-")
    env = {**os.environ, "DRONEROUTE_DATABASE_URL": f"sqlite:///{tmp}/jobs.db",
           "DRONEROUTE_LOG_LEVEL": "WARNING", "DRONEROUTE_WORKERS": "2"}
    env.pop("DRONEROUTE_API_KEYS", None)
    exe = Path(sys.executable).with_name("droneroute")
    server = subprocess.Popen([str(exe), "serve", "--host", "127.0.0.1", "--port", str(port)],
                              env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    hogs: list[subprocess.Popen] = []
    try:
        for _ in range(120):
            try:
                if _http("GET", base + "/readyz")[0] == 200:
                    break
            except OSError:
                pass
            time.sleep(0.5)
        hogs = [subprocess.Popen([sys.executable, "-c", "while True: pass"])
                for _ in range(burners)]
        t0 = time.perf_counter()
        ids = []
        for i in range(jobs):
            status, body = _http("POST", base + "/v1/jobs",
                                 {"kind": "plan", "request": big_plan(deliveries, i)})
            assert status == 202, body
            ids.append(body["id"])
        final: dict[str, dict] = {}
        while len(final) < len(ids) and time.perf_counter() - t0 < 600:
            time.sleep(0.5)
            for job_id in ids:
                if job_id not in final:
                    job = _http("GET", f"{base}/v1/jobs/{job_id}")[1]
                    if job["status"] in ("succeeded", "failed", "cancelled"):
                        final[job_id] = job
        wall = time.perf_counter() - t0
    finally:
        for hog in hogs:
            hog.kill()
            hog.wait()
        server.send_signal(signal.SIGTERM)
        try:
            server.wait(30)
        except subprocess.TimeoutExpired:
            server.kill()
    ok = [j for j in final.values() if j["status"] == "succeeded"]
    from datetime import datetime

    def took_s(job: dict) -> float:
        start, end = (datetime.fromisoformat(job[k].replace("Z", "+00:00"))
                      for k in ("started_at", "finished_at"))
        return (end - start).total_seconds()

    slowest = max((took_s(j) for j in final.values() if j.get("finished_at")), default=0.0)
    for job in final.values():
        if job["status"] != "succeeded":
            error = job.get("error") or {}
            print(json.dumps({"failed": job["id"], "type": error.get("type"),
                              "detail": error.get("detail")}), file=sys.stderr)
    emit("batch.service_plans300.succeeded", len(ok), "jobs")
    emit("batch.service_plans300.jobs", len(ids), "jobs")
    emit("batch.service_plans300.wall_s", wall, "s")
    emit("batch.service_plans300.slowest_job_s", slowest, "s")
    emit("batch.service_plans300.burners", burners, "processes")


def emit(name: str, value: float, unit: str) -> None:
    print(json.dumps({"name": name, "value": round(value, 4), "unit": unit}), flush=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--quick", action="store_true", help="200 optimum and 20 plan jobs")
    parser.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    parser.add_argument("--service-plans", action="store_true",
                        help="only the service scenario: 6 x 300-delivery plans, 2 burners")
    args = parser.parse_args()
    if args.service_plans:
        service_plans()
        return
    suites = {
        "optimum": optimum_envelopes(200 if args.quick else 1000),
        "plan10": plan_envelopes(20 if args.quick else 100),
    }
    for suite, envs in suites.items():
        for workers in args.workers:
            rates = {}
            for kind in ("process", "dask"):
                startup, run, summary = measure(kind, workers, envs)
                assert summary["counts"]["succeeded"] == len(envs), summary["failures"][:3]
                rates[kind] = len(envs) / run
                prefix = f"batch.{suite}.{kind}.w{workers}"
                emit(f"{prefix}.jobs_per_s", rates[kind], "jobs/s")
                emit(f"{prefix}.startup_s", startup, "s")
            overhead_ms = (1 / rates["dask"] - 1 / rates["process"]) * 1000
            emit(f"batch.{suite}.w{workers}.dask_overhead_ms_per_job", overhead_ms, "ms/job")
            emit(f"batch.{suite}.w{workers}.dask_over_process_time_ratio",
                 rates["process"] / rates["dask"], "x")
    emit("batch.jobs.optimum", len(suites["optimum"]), "jobs")
    emit("batch.jobs.plan10", len(suites["plan10"]), "jobs")
    service_plans()


if __name__ == "__main__":
    main()

"""POST /v1/routes/plan: contract fields, synchronous caps, deadlines."""

from __future__ import annotations

import pytest

from tests.app.factories import plan_body
from tests.conftest import service_settings, wait_warm


def test_plan_matches_contract(client) -> None:
    r = client.post("/v1/routes/plan", json=plan_body(10))
    assert r.status_code == 200, r.text
    plan = r.json()
    top = {"status", "total_energy_j", "total_distance_m", "total_flight_time_s", "lower_bound_j",
           "sorties", "unserved", "baselines"}  # fmt: skip
    assert top <= plan.keys()
    assert plan["status"] in ("optimal", "feasible")
    served = [s for sortie in plan["sorties"] for s in sortie["stops"]]
    assert sorted(served) == sorted(f"p{i}" for i in range(10))
    sortie = plan["sorties"][0]
    assert {"drone", "vehicle", "stops", "payload_kg", "energy_j", "distance_m", "flight_time_s",
            "battery_fraction", "legs"} <= sortie.keys()  # fmt: skip
    leg = sortie["legs"][0]
    assert {"from", "to", "distance_m", "mass_kg", "speed_mps", "pitch_deg", "energy_j",
            "time_s"} <= leg.keys()  # fmt: skip
    assert leg["from"] == "hub"
    assert plan["total_energy_j"] == pytest.approx(sum(s["energy_j"] for s in plan["sorties"]))
    assert "shortest_distance_energy_j" in plan["baselines"]


def test_sync_caps_point_to_jobs(client) -> None:
    limit = client.app.state.settings.sync_plan_max_time_limit_s
    r = client.post("/v1/routes/plan", json=plan_body(5, time_limit_s=limit + 1))
    assert r.status_code == 422
    err = r.json()["errors"][0]
    assert err["loc"] == ["body", "solver", "time_limit_s"]
    assert "/v1/jobs" in err["msg"]
    n = client.app.state.settings.sync_plan_max_deliveries + 1
    r = client.post("/v1/routes/plan", json=plan_body(n))
    assert r.status_code == 422
    assert r.json()["errors"][0]["loc"] == ["body", "deliveries"]
    assert "/v1/jobs" in r.json()["detail"]


def test_plan_bad_input_is_422_naming_field(client) -> None:
    body = plan_body(3)
    body["fleet"] = [{"drone": "nope", "count": 1}]
    r = client.post("/v1/routes/plan", json=body)
    assert r.status_code == 422
    assert r.headers["content-type"].startswith("application/problem+json")
    body = plan_body(3)
    body["deliveries"][1]["payload_kg"] = -2
    r = client.post("/v1/routes/plan", json=body)
    assert r.status_code == 422
    assert r.json()["errors"][0]["loc"][:3] == ["body", "deliveries", 1]


def test_plan_honours_time_limit(client) -> None:
    """A heuristic solve of 20 deliveries ends within its time limit plus the grace.

    The plan worker is killed at time_limit_s + DRONEROUTE_JOB_GRACE_S (a 504), so a 200
    is the proof; wall-clock time on a loaded machine is not asserted.
    """
    r = client.post("/v1/routes/plan", json=plan_body(20, time_limit_s=1.0, method="heuristic"))
    assert r.status_code == 200, r.text


def test_worker_overrunning_deadline_is_killed(tmp_path, monkeypatch) -> None:
    """The pool kills a solve that overruns its deadline, and the next task still runs."""
    import asyncio

    from app.jobs.workers import SolveTimeout, WorkerPool
    from tests.gated_worker import GATE_ENV, gated_job

    gate = tmp_path / "gate"
    gate.mkdir()
    monkeypatch.setenv(GATE_ENV, str(gate))

    async def scenario() -> tuple[bool, dict, int, int]:
        # The stub holds every task until the gate opens: this one cannot finish in time.
        pool = WorkerPool("t", 1, target=gated_job)
        await pool.start()
        try:
            pid = pool._slots[0].proc.pid
            task = ("call", "plan", plan_body(3, 1.0), ("body",))
            try:
                await pool.run(task, timeout=1.5)
                timed_out = False
            except SolveTimeout:
                timed_out = True
            (gate / "open").touch()
            after = await pool.run(("call", "plan", plan_body(3, 1.0), ("body",)), timeout=120)
            return timed_out, after, pid, pool._slots[0].proc.pid
        finally:
            await pool.close()

    timed_out, after, old_pid, new_pid = asyncio.run(scenario())
    assert timed_out
    assert new_pid != old_pid  # the overrunning worker was killed and replaced
    assert after["ok"]["status"] in ("optimal", "feasible")


def test_sync_busy_is_503(tmp_path, monkeypatch) -> None:
    """With the only plan worker busy beyond the queue wait, the answer is a 503 problem."""
    import threading

    from fastapi.testclient import TestClient

    from app.main import create_app
    from tests.conftest import wait_for
    from tests.gated_worker import GATE_ENV, gated_job, started

    gate = tmp_path / "gate"
    gate.mkdir()
    monkeypatch.setenv(GATE_ENV, str(gate))  # inherited by the spawned worker
    settings = service_settings(tmp_path, sync_plan_queue_timeout_s=0.5, run_workers=False)
    app = create_app(settings, worker_target=gated_job)
    with TestClient(app) as c:
        wait_warm(c)  # the workers warm up after the server starts
        first: list = []
        slow = threading.Thread(
            target=lambda: first.append(c.post("/v1/routes/plan", json=plan_body(3, 1.0)))
        )
        slow.start()
        try:
            # The worker holds the first plan until the gate opens: it is busy, by design.
            wait_for(lambda: started(gate) == 1, 60)
            r = c.post("/v1/routes/plan", json=plan_body(3, 1.0))
        finally:
            (gate / "open").touch()
            slow.join(60)
    assert r.status_code == 503, r.text
    assert r.headers["retry-after"] == "1"
    assert "/v1/jobs" in r.json()["detail"]
    assert first and first[0].status_code == 200  # the held plan still answers

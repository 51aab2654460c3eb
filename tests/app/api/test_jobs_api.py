"""The jobs resource through HTTP: submit, poll, idempotency, listing, cancel, time limits."""

from __future__ import annotations

from tests.app.factories import plan_body
from tests.conftest import service_settings, wait_for, wait_warm

OPTIMUM_JOB = {"kind": "optimum", "request": {"drone": "m100", "payload_kg": 0.5}}


def _final(client, location: str, timeout: float = 60) -> dict:
    def done() -> dict | None:
        job = client.get(location).json()
        return job if job["status"] in ("succeeded", "failed", "cancelled") else None

    return wait_for(done, timeout)  # type: ignore[return-value]


def test_submit_poll_result(client) -> None:
    r = client.post("/v1/jobs", json=OPTIMUM_JOB)
    assert r.status_code == 202
    accepted = r.json()
    assert accepted.keys() >= {"id", "kind", "status"} and accepted["status"] == "queued"
    assert r.headers["location"] == f"/v1/jobs/{accepted['id']}"
    job = _final(client, r.headers["location"])
    assert {"id", "kind", "status", "created_at", "started_at", "finished_at"} <= job.keys()
    assert job["status"] == "succeeded", job
    direct = client.post("/v1/energy/optimum", json=OPTIMUM_JOB["request"]).json()
    assert job["result"] == direct
    assert job["created_at"] <= job["started_at"] <= job["finished_at"]


def test_plan_job_result_and_infeasible_job(client) -> None:
    r = client.post("/v1/jobs", json={"kind": "plan", "request": plan_body(6, 2.0)})
    job = _final(client, r.headers["location"])
    assert job["status"] == "succeeded", job
    assert job["result"]["status"] in ("optimal", "feasible")
    # Schema-valid but infeasible: refused before the 202, naming the field in the request.
    before = client.get("/v1/jobs").json()["total"]
    r = client.post(
        "/v1/jobs", json={"kind": "optimum", "request": {"drone": "m100", "payload_kg": 9}}
    )
    assert r.status_code == 422, r.text
    assert r.json()["errors"][0]["loc"] == ["body", "request", "payload_kg"]
    assert client.get("/v1/jobs").json()["total"] == before


def test_invalid_request_rejected_before_storing(client) -> None:
    before = client.get("/v1/jobs").json()["total"]
    r = client.post(
        "/v1/jobs", json={"kind": "mission", "request": {"drone": "m100", "payload_kg": 0}}
    )
    assert r.status_code == 422
    assert ["body", "request", "distance_m"] in [e["loc"] for e in r.json()["errors"]]
    r = client.post("/v1/jobs", json={"kind": "teleport", "request": {}})
    assert r.status_code == 422 and r.json()["errors"][0]["loc"] == ["body", "kind"]
    assert client.get("/v1/jobs").json()["total"] == before


def test_idempotency_key(client) -> None:
    h = {"Idempotency-Key": "order-7781"}
    a = client.post("/v1/jobs", json=OPTIMUM_JOB, headers=h)
    b = client.post("/v1/jobs", json=OPTIMUM_JOB, headers=h)
    assert a.status_code == b.status_code == 202
    assert a.json()["id"] == b.json()["id"]
    assert b.headers["idempotent-replayed"] == "true"
    other = {"kind": "optimum", "request": {"drone": "m100", "payload_kg": 0.6}}
    c = client.post("/v1/jobs", json=other, headers=h)
    assert c.status_code == 422
    assert c.json()["errors"][0]["loc"] == ["header", "Idempotency-Key"]
    d = client.post("/v1/jobs", json=other, headers={"Idempotency-Key": "order-7782"})
    assert d.json()["id"] != a.json()["id"]


def test_caller_id_and_conflict(client) -> None:
    env = {**OPTIMUM_JOB, "id": "caller-job-1"}
    r = client.post("/v1/jobs", json=env)
    assert r.status_code == 202 and r.json()["id"] == "caller-job-1"
    again = client.post("/v1/jobs", json=env)
    assert again.json()["id"] == "caller-job-1"
    clash = client.post("/v1/jobs", json={**env, "request": {"drone": "m100", "payload_kg": 0.1}})
    assert clash.status_code == 409
    assert "a different job" in clash.json()["detail"]
    # The identical job under a new Idempotency-Key is not "a different job".
    same = client.post("/v1/jobs", json=env, headers={"Idempotency-Key": "fresh-key-1"})
    assert same.status_code == 409
    assert "different" not in same.json()["detail"]
    assert "same body" in same.json()["detail"] and "/v1/jobs/caller-job-1" in same.json()["detail"]


def test_list_filter_and_pages(client) -> None:
    ids = [client.post("/v1/jobs", json=OPTIMUM_JOB).json()["id"] for _ in range(3)]
    for i in ids:
        _final(client, f"/v1/jobs/{i}")
    page = client.get("/v1/jobs?status=succeeded&limit=2").json()
    assert len(page["items"]) == 2 and page["total"] >= 3
    assert all(j["status"] == "succeeded" for j in page["items"])
    assert page["next"] is not None
    nxt = client.get(page["next"]).json()
    assert not {j["id"] for j in nxt["items"]} & {j["id"] for j in page["items"]}
    assert client.get("/v1/jobs?status=bogus").status_code == 422
    assert client.get("/v1/jobs/does-not-exist").status_code == 404
    assert client.delete("/v1/jobs/does-not-exist").status_code == 404


def test_cancel_running_job_kills_its_worker(tmp_path, monkeypatch) -> None:
    from fastapi.testclient import TestClient

    from app.main import create_app
    from tests.gated_worker import GATE_ENV, gated_job, started

    gate = tmp_path / "gate"
    gate.mkdir()
    monkeypatch.setenv(GATE_ENV, str(gate))
    with TestClient(create_app(service_settings(tmp_path), worker_target=gated_job)) as c:
        wait_warm(c)  # the workers warm up after the server starts
        # The job's worker holds it until the gate opens: it is running for as long as the
        # test needs, whatever the machine's speed.
        loc = c.post("/v1/jobs", json={"kind": "plan", "request": plan_body(4)}).headers[
            "location"
        ]
        wait_for(lambda: c.get(loc).json()["status"] == "running" and started(gate) == 1, 60)
        pool = c.app.state.pools["jobs"]
        assert pool.free == 0  # every job worker is busy ...
        for _ in range(5):  # ... and the service still answers
            assert c.post("/v1/energy/range", json=OPTIMUM_JOB["request"]).status_code == 200
            assert c.get(loc).status_code == 200
        pid = pool._slots[0].proc.pid
        d = c.delete(loc)
        assert d.status_code == 200 and d.json()["status"] == "cancelled"
        # The solve is stopped: its process is replaced, and the next job runs.
        wait_for(lambda: pool._slots[0].proc.pid != pid, 30)
        (gate / "open").touch()
        nxt = c.post("/v1/jobs", json=OPTIMUM_JOB)
        assert _final(c, nxt.headers["location"], 60)["status"] == "succeeded"
        assert c.get(loc).json()["status"] == "cancelled"  # never overwritten
        assert c.delete(loc).status_code == 200  # cancelling again is harmless
        assert c.delete(nxt.headers["location"]).status_code == 409


def test_job_time_limits(tmp_path, monkeypatch) -> None:
    """A job overrunning its hard limit is stopped; a plan's time limit is capped for jobs.

    The workers run a stub that never finishes (its gate stays shut), so every job overruns
    by construction and the test does not depend on how fast this machine solves.
    """
    from fastapi.testclient import TestClient

    from app.main import create_app
    from tests.gated_worker import GATE_ENV, gated_job

    gate = tmp_path / "gate"
    gate.mkdir()
    monkeypatch.setenv(GATE_ENV, str(gate))
    settings = service_settings(
        tmp_path, job_max_time_limit_s=1.0, job_grace_s=0.5, job_energy_time_limit_s=0.2
    )
    with TestClient(create_app(settings, worker_target=gated_job)) as c:
        wait_warm(c)  # the workers warm up after the server starts
        # Asked for 60 s, capped at 1 s: killed at 1 + 0.5 grace + 0.1 * 1 = 1.6 s.
        r = c.post("/v1/jobs", json={"kind": "plan", "request": plan_body(4, 60.0, "heuristic")})
        job = _final(c, r.headers["location"], 60)
        assert job["status"] == "failed", job
        assert job["error"]["status"] == 504
        assert "hard limit of 1.6 s" in job["error"]["detail"]
        # Energy jobs have their own (shorter) hard limit.
        job = _final(c, c.post("/v1/jobs", json=OPTIMUM_JOB).headers["location"], 60)
        assert job["status"] == "failed", job
        assert job["error"]["status"] == 504
        assert "hard limit of 0.2 s" in job["error"]["detail"]


def test_job_size_limits(tmp_path) -> None:
    from fastapi.testclient import TestClient

    from app.main import create_app

    settings = service_settings(tmp_path, max_deliveries=5, max_matrix_size=4, run_workers=False)
    with TestClient(create_app(settings)) as c:
        wait_warm(c)  # the workers warm up after the server starts
        r = c.post("/v1/jobs", json={"kind": "plan", "request": plan_body(6)})
        assert r.status_code == 422
        err = r.json()["errors"][0]
        assert err["loc"] == ["body", "request", "deliveries"] and "5" in err["msg"]
        body = {
            "depot": {"id": "d"},
            "deliveries": [{"id": f"q{i}", "payload_kg": 0.2} for i in range(4)],
            "fleet": [{"drone": "octo-16", "count": 1}],
            "distance_matrix_m": [[0 if i == j else 1000 for j in range(5)] for i in range(5)],
        }
        r = c.post("/v1/jobs", json={"kind": "plan", "request": body})
        assert r.status_code == 422, r.text
        assert r.json()["errors"][0]["loc"] == ["body", "request", "distance_matrix_m"]
        assert c.get("/v1/jobs").json()["total"] == 0  # nothing stored
        assert c.get("/docs").status_code == 200  # Swagger UI

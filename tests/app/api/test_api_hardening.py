"""The service hardened, over HTTP: keys isolated, bad jobs refused at the door, limits held,
storage faults answered as 503, the key checked before any body is read."""

from __future__ import annotations

import asyncio
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest
from fastapi.testclient import TestClient
from sqlalchemy.exc import OperationalError

from app.main import create_app
from tests.app.factories import plan_body
from tests.conftest import service_settings, wait_for, wait_warm

A = {"X-API-Key": "key-a"}
B = {"X-API-Key": "key-b"}
OPTIMUM_JOB = {"kind": "optimum", "request": {"drone": "m100", "payload_kg": 0.5}}


@pytest.fixture
def keyed(tmp_path):
    """An app with two API keys and no dispatcher: submitted jobs stay queued."""
    app = create_app(service_settings(tmp_path, api_keys="key-a,key-b", run_workers=False))
    with TestClient(app) as c:
        wait_warm(c)  # the workers warm up after the server starts
        yield c


def test_jobs_belong_to_their_key(keyed) -> None:
    r = keyed.post("/v1/jobs", json=OPTIMUM_JOB, headers={**A, "Idempotency-Key": "order-1"})
    assert r.status_code == 202, r.text
    job_a = r.headers["location"]
    assert keyed.get(job_a, headers=A).status_code == 200
    # Key B can neither see, list, cancel nor replay A's job.
    for method in ("GET", "DELETE"):
        r = keyed.request(method, job_a, headers=B)
        assert r.status_code == 404, (method, r.text)
        assert r.headers["content-type"].startswith("application/problem+json")
    assert keyed.get("/v1/jobs", headers=B).json()["total"] == 0
    replay = keyed.post("/v1/jobs", json=OPTIMUM_JOB, headers={**B, "Idempotency-Key": "order-1"})
    assert replay.status_code == 202 and "idempotent-replayed" not in replay.headers
    assert replay.headers["location"] != job_a
    # A's job is untouched, and A's own replay still finds it.
    assert keyed.get(job_a, headers=A).json()["status"] == "queued"
    again = keyed.post("/v1/jobs", json=OPTIMUM_JOB, headers={**A, "Idempotency-Key": "order-1"})
    assert again.headers["location"] == job_a and again.headers["idempotent-replayed"] == "true"
    assert [j["id"] for j in keyed.get("/v1/jobs", headers=A).json()["items"]] == [
        job_a.rsplit("/", 1)[1]
    ]
    assert keyed.delete(job_a, headers=A).json()["status"] == "cancelled"


def test_another_keys_job_id_is_not_revealed(keyed) -> None:
    """B choosing the id of A's job gets a job of its own, as for any fresh id (no 409)."""
    env = {**OPTIMUM_JOB, "id": "shared-name"}
    first = keyed.post("/v1/jobs", json=env, headers=A)
    other = keyed.post("/v1/jobs", json={**env, "request": {**env["request"], "payload_kg": 0.1}},
                       headers=B)
    assert first.status_code == other.status_code == 202, other.text
    assert other.headers["location"] == first.headers["location"] == "/v1/jobs/shared-name"
    assert keyed.get("/v1/jobs/shared-name", headers=B).json()["status"] == "queued"
    assert keyed.delete("/v1/jobs/shared-name", headers=B).json()["status"] == "cancelled"
    assert keyed.get("/v1/jobs/shared-name", headers=A).json()["status"] == "queued"
    clash = keyed.post("/v1/jobs", json={**env, "request": {**env["request"], "payload_kg": 1}},
                       headers=A)
    assert clash.status_code == 409  # the caller's own id with another body still is


@pytest.mark.parametrize(
    ("request_body", "kind", "loc"),
    [
        ({"drone": "no-such-drone", "payload_kg": 0.5}, "optimum", ["drone"]),
        ({"drone": "m100", "payload_kg": 9.0}, "range", ["payload_kg"]),
        ({"drone": "m100", "payload_kg": 9.0, "distance_m": 1000}, "mission", ["payload_kg"]),
        (
            {**plan_body(3), "fleet": [{"drone": "octo-16", "count": 1}, {"drone": "no-such"}]},
            "plan",
            ["fleet", 1, "drone"],
        ),
    ],
)
def test_bad_job_is_422_at_the_door(keyed, request_body, kind, loc) -> None:
    r = keyed.post("/v1/jobs", json={"kind": kind, "request": request_body}, headers=A)
    assert r.status_code == 422, r.text
    assert r.json()["errors"][0]["loc"] == ["body", "request", *loc]
    assert keyed.get("/v1/jobs", headers=A).json()["total"] == 0  # nothing stored


def test_malformed_json_is_located_at_the_body(keyed) -> None:
    raw = b'{"drone": "m100",\n "payload_kg": 0.5,,}'
    for path in ("/v1/energy/optimum", "/v1/jobs", "/v1/routes/plan"):
        r = keyed.post(path, content=raw, headers={**A, "Content-Type": "application/json"})
        assert r.status_code == 422, (path, r.text)
        err = r.json()["errors"][0]
        assert err["loc"] == ["body"], (path, err)
        assert "line 2 column" in err["msg"], err


def test_lax_json_types_refused(keyed) -> None:
    """One strict parse: a string where a number belongs is a 422, not coerced."""
    r = keyed.post("/v1/energy/optimum", json={"drone": "m100", "payload_kg": "0.5"}, headers=A)
    assert r.status_code == 422
    assert r.json()["errors"][0]["loc"] == ["body", "payload_kg"]


def test_large_bodies_are_parsed_off_the_loop(keyed, monkeypatch) -> None:
    import app.api.body as body

    calls: list[int] = []
    real = body.run_in_threadpool

    async def spy(fn, model, raw):  # type: ignore[no-untyped-def]
        calls.append(len(raw))
        return await real(fn, model, raw)

    monkeypatch.setattr(body, "run_in_threadpool", spy)
    big = plan_body(3)
    big["depot"]["id"] = "hub-" + "x" * 150  # still valid, ids up to 200 characters
    big["deliveries"] = big["deliveries"] * 1  # small: stays on the loop
    keyed.post("/v1/routes/plan", json=big, headers=A)
    assert calls == []
    limit = keyed.app.state.settings.large_body_bytes
    padded = {**plan_body(3), "deliveries": plan_body(3)["deliveries"] + [
        {"id": f"q{i}" + "y" * 150, "x_m": 1.0, "y_m": 1.0, "payload_kg": 0.1}
        for i in range(limit // 150)
    ]}  # fmt: skip
    r = keyed.post("/v1/routes/plan", json=padded, headers=A)
    assert r.status_code == 422  # mixed coordinates, too many deliveries for a sync plan
    assert calls and calls[0] > limit


def _asgi_call(app, scope_extra: dict, chunks: list[bytes], then_block: bool) -> dict:
    """Drive the ASGI app directly: what it sends, and how many times it read the body."""
    sent: list[dict] = []
    reads = [0]

    async def receive() -> dict:
        reads[0] += 1
        if reads[0] <= len(chunks):
            more = reads[0] < len(chunks) or then_block
            return {"type": "http.request", "body": chunks[reads[0] - 1], "more_body": more}
        await asyncio.Event().wait()  # a client that never sends the rest
        raise AssertionError("unreachable")

    async def send(message: dict) -> None:
        sent.append(message)

    scope = {
        "type": "http",
        "asgi": {"version": "3.0"},
        "http_version": "1.1",
        "method": "POST",
        "scheme": "http",
        "path": "/v1/energy/optimum",
        "raw_path": b"/v1/energy/optimum",
        "query_string": b"",
        "root_path": "",
        "headers": [(b"content-type", b"application/json")],
        "client": ("127.0.0.1", 1234),
        "server": ("127.0.0.1", 80),
        **scope_extra,
    }
    asyncio.run(asyncio.wait_for(app(scope, receive, send), 10))
    start = next(m for m in sent if m["type"] == "http.response.start")
    body = b"".join(m.get("body", b"") for m in sent if m["type"] == "http.response.body")
    return {"status": start["status"], "headers": dict(start["headers"]), "body": body,
            "reads": reads[0]}  # fmt: skip


def test_key_checked_before_the_body_is_read(tmp_path) -> None:
    app = create_app(service_settings(tmp_path, api_keys="key-a", run_workers=False))
    out = _asgi_call(app, {}, [b'{"drone": "m100", "payload_kg": 0.5}'], then_block=False)
    assert out["status"] == 401 and out["reads"] == 0
    assert out["headers"][b"www-authenticate"] == b'APIKey header="X-API-Key"'
    ok = _asgi_call(
        app,
        {"headers": [(b"content-type", b"application/json"), (b"x-api-key", b"key-a")]},
        [b'{"drone": "m100", "payload_kg": 0.5}'],
        then_block=False,
    )
    assert ok["status"] == 200 and json.loads(ok["body"])["speed_mps"] > 0


def test_slow_upload_gets_408_and_is_closed(tmp_path) -> None:
    app = create_app(service_settings(tmp_path, body_read_timeout_s=0.3, run_workers=False))
    t0 = time.monotonic()
    out = _asgi_call(app, {}, [b'{"drone": "m1'], then_block=True)
    assert out["status"] == 408
    assert out["headers"][b"connection"] == b"close"
    assert "DRONEROUTE_BODY_READ_TIMEOUT_S" in json.loads(out["body"])["detail"]
    assert time.monotonic() - t0 < 5


def test_queue_bounded_per_key_and_overall(tmp_path) -> None:
    settings = service_settings(
        tmp_path, api_keys="key-a,key-b", run_workers=False, job_queue_max_per_key=2,
        job_queue_max=4, job_queue_retry_after_s=7,
    )  # fmt: skip
    with TestClient(create_app(settings)) as c:
        wait_warm(c)  # the workers warm up after the server starts

        def submit(headers: dict, i: int):  # type: ignore[no-untyped-def]
            env = {"kind": "optimum", "request": {"drone": "m100", "payload_kg": i / 10}}
            return c.post("/v1/jobs", json=env, headers=headers)

        assert submit(A, 1).status_code == submit(A, 2).status_code == 202
        r = submit(A, 3)
        assert r.status_code == 429 and r.headers["retry-after"] == "7", r.text
        assert "DRONEROUTE_JOB_QUEUE_MAX_PER_KEY" in r.json()["detail"]
        assert submit(B, 4).status_code == submit(B, 5).status_code == 202  # B has room ...
        r = submit(B, 7)  # ... until the whole queue is full
        assert r.status_code == 503 and r.headers["retry-after"] == "7", r.text
        # A finished (here: cancelled) job frees its place.
        first = c.get("/v1/jobs", headers=A).json()["items"][-1]["id"]
        c.delete(f"/v1/jobs/{first}", headers=A)
        assert submit(A, 6).status_code == 202


def test_storage_faults_are_fast_503s_not_404s(tmp_path, monkeypatch) -> None:
    settings = service_settings(tmp_path, run_workers=False, ready_probe_cache_s=0.0)
    with TestClient(create_app(settings)) as c:
        wait_warm(c)  # the workers warm up after the server starts
        loc = c.post("/v1/jobs", json=OPTIMUM_JOB).headers["location"]
        assert c.get("/readyz").status_code == 200
        engine = c.app.state.store.engine

        def broken(*args, **kwargs):  # type: ignore[no-untyped-def]
            raise OperationalError("SELECT", {}, Exception("database is locked"))

        monkeypatch.setattr(engine, "connect", broken)
        monkeypatch.setattr(engine, "begin", broken)
        t0 = time.monotonic()
        for method, path, body in (
            ("GET", loc, None),
            ("GET", "/v1/jobs", None),
            ("DELETE", loc, None),
            ("POST", "/v1/jobs", OPTIMUM_JOB),
        ):
            r = c.request(method, path, json=body)
            assert r.status_code == 503, (method, path, r.text)  # never 404, never 500
            assert r.headers["retry-after"] == str(settings.store_retry_after_s)
            assert "locked" in r.json()["detail"]
        assert time.monotonic() - t0 < 5
        r = c.get("/readyz")
        assert r.status_code == 503 and "locked" in r.json()["checks"]["database"]
        monkeypatch.undo()
        assert c.get(loc).status_code == 200  # the job was there all along
        # Writes fail fast for a moment after a fault; then the service is ready again.
        wait_for(lambda: c.get("/readyz").status_code == 200, 10)


def test_read_only_database_makes_the_service_not_ready(tmp_path) -> None:
    settings = service_settings(tmp_path, run_workers=False, ready_probe_cache_s=0.0)
    db = Path(settings.database_url.removeprefix("sqlite:///"))
    with TestClient(create_app(settings)) as c:
        wait_warm(c)  # the workers warm up after the server starts
        loc = c.post("/v1/jobs", json=OPTIMUM_JOB).headers["location"]
    ro = settings.model_copy(
        update={"database_url": f"sqlite:///file:{db}?mode=ro&uri=true"}
    )  # a read-only file: the disk cannot take writes
    with TestClient(create_app(ro)) as c:
        wait_warm(c)  # the workers warm up after the server starts
        r = c.get("/readyz")
        assert r.status_code == 503 and "readonly" in r.json()["checks"]["database"]
        assert c.get(loc).json()["status"] == "queued"  # reads still answer
        r = c.post("/v1/jobs", json={**OPTIMUM_JOB, "id": "new-one"})
        assert r.status_code == 503 and "retry-after" in r.headers


def test_job_progress_and_listed_errors(tmp_path) -> None:
    with TestClient(create_app(service_settings(tmp_path, run_workers=False))) as c:
        wait_warm(c)  # the workers warm up after the server starts
        store = c.app.state.store
        running = c.post("/v1/jobs", json={"kind": "plan", "request": plan_body(3)}).json()["id"]
        claimed = store.claim("test-worker")
        assert claimed is not None and claimed.id == running
        assert c.get(f"/v1/jobs/{running}").json()["progress"] is None
        p = {"best_objective": 1234.5, "elapsed_s": 1.5, "phase": "local search"}
        store.set_progress(running, p)
        assert c.get(f"/v1/jobs/{running}").json()["progress"] == p
        error = {"type": "about:blank", "title": "x", "status": 504, "detail": "too slow"}
        store.finish(running, "test-worker", "failed", error=error)
        listed = c.get("/v1/jobs").json()["items"][0]
        assert listed["id"] == running and listed["error"] == error
        assert c.get(f"/v1/jobs/{running}").json()["progress"] is None


def test_empty_key_list_refuses_to_start(tmp_path) -> None:
    env = {**os.environ, "DRONEROUTE_API_KEYS": " , ",
           "DRONEROUTE_DATABASE_URL": f"sqlite:///{tmp_path}/x.db"}  # fmt: skip
    exe = Path(sys.executable).with_name("droneroute")
    r = subprocess.run(
        [str(exe), "serve", "--port", "1"], env=env, capture_output=True, text=True, timeout=60
    )
    assert r.returncode == 2, r.stderr
    assert "DRONEROUTE_API_KEYS is set but holds no key" in r.stderr

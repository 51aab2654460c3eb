"""Issue 22: synchronous plans and evaluates are bounded per key, in time, and by the client.

The gated worker stub holds every solve until the test opens its gate, so "a solve still
running" is arranged, never guessed from timings.
"""

from __future__ import annotations

import asyncio
import json
import os
import signal
import threading
import types

import pytest
from fastapi.testclient import TestClient

from app.api.errors import ProblemException
from app.api.limits import FairShare
from app.main import create_app
from tests.app.factories import plan_body
from tests.conftest import service_settings, wait_for
from tests.gated_worker import GATE_ENV, gated_job, started, taken_order

A = {"X-API-Key": "key-a"}
B = {"X-API-Key": "key-b"}


@pytest.fixture
def gate(tmp_path, monkeypatch):
    folder = tmp_path / "gate"
    folder.mkdir()
    monkeypatch.setenv(GATE_ENV, str(folder))  # inherited by the spawned workers
    return folder


def _evaluate_body() -> dict:
    body = plan_body(3, 1.0)
    body["sorties"] = [{"drone": "octo-16", "stops": [d["id"]]} for d in body["deliveries"]]
    return body


def test_another_key_does_not_wait_behind_one_keys_backlog(tmp_path, gate) -> None:
    """A holds the only solver and has more plans waiting; B's plan goes before them."""
    settings = service_settings(tmp_path, api_keys="key-a,key-b", run_workers=False,
                                sync_max_per_key=1, sync_plan_queue_timeout_s=60)
    with TestClient(create_app(settings, worker_target=gated_job)) as c:
        pool = c.app.state.pools["plan"]
        done: list[str] = []
        lock = threading.Lock()

        def post(name: str, headers: dict, n: int) -> threading.Thread:
            def run() -> None:
                r = c.post("/v1/routes/plan", json=plan_body(n, 1.0), headers=headers)
                assert r.status_code == 200, r.text
                with lock:
                    done.append(name)

            t = threading.Thread(target=run)
            t.start()
            return t

        threads = [post("a1", A, 3)]
        wait_for(lambda: started(gate) == 1, 60)  # a1 holds the only solver
        threads += [post("a2", A, 4), post("a3", A, 5)]  # wait in A's own queue
        wait_for(lambda: c.app.state.sync_share.users.get(_owner("key-a")) == 3, 30)
        threads.append(post("b1", B, 6))
        wait_for(lambda: len(pool.executor._queue) == 1, 30)  # b1 is next for the solver
        (gate / "open").touch()
        for t in threads:
            t.join(120)
    # The order the solver took the plans (a1: 3 deliveries, b1: 6, a2/a3: 4/5), not the
    # order the client threads happened to record their answers in, which load can swap.
    order = taken_order(gate)
    assert order[:2] == [3, 6] and sorted(order[2:]) == [4, 5], order
    assert sorted(done) == ["a1", "a2", "a3", "b1"]


def _owner(key: str) -> str:
    from app.jobs.store import key_hash

    return key_hash(key)


def test_evaluate_has_a_deadline(tmp_path, gate) -> None:
    settings = service_settings(tmp_path, run_workers=False, sync_evaluate_timeout_s=1.0)
    with TestClient(create_app(settings, worker_target=gated_job)) as c:
        r = c.post("/v1/routes/evaluate", json=_evaluate_body())  # held past its deadline
        assert r.status_code == 504, r.text
        assert "/v1/jobs" in r.json()["detail"]
        (gate / "open").touch()
        assert c.post("/v1/routes/evaluate", json=_evaluate_body()).status_code == 200


def _held(c: TestClient, gate, path: str, body: dict, hold_s: float):
    """POST ``body`` while the worker that took it is held at the gate ``hold_s`` seconds
    (a late hand-over, as a slow body or a queue would make it); the response."""
    import time

    out: list = []
    t = threading.Thread(target=lambda: out.append(c.post(path, json=body)))
    t.start()
    wait_for(lambda: started(gate) >= 1, 60)
    time.sleep(hold_s)
    (gate / "open").touch()
    t.join(120)
    return out[0]


def test_a_plan_budget_counts_from_arrival_not_from_the_hand_over(tmp_path, gate) -> None:
    """The plan's runtime, counted from its arrival at the edge, includes the time it was
    held before its worker ran it: the worker got only what was left of its limit."""
    settings = service_settings(tmp_path, run_workers=False)
    with TestClient(create_app(settings, worker_target=gated_job)) as c:
        # Held four times its limit: counted from the hand-over it would report about 0.5 s.
        r = _held(c, gate, "/v1/routes/plan", plan_body(4, 0.5, method="heuristic"), 2.0)
    assert r.status_code == 200, r.text  # the best plan, never a 504 while one exists
    assert r.json()["runtime_s"] >= 2.0
    assert r.json()["sorties"]


def test_an_evaluate_handed_over_past_its_deadline_answers_504_itself(tmp_path, gate) -> None:
    """Held past its 1 s deadline (counted from arrival), the worker answers the 504 itself
    as soon as it runs, rather than evaluating on until the pool's kill."""
    settings = service_settings(tmp_path, run_workers=False, sync_evaluate_timeout_s=1.0)
    with TestClient(create_app(settings, worker_target=gated_job)) as c:
        r = _held(c, gate, "/v1/routes/evaluate", _evaluate_body(), 1.5)
    assert r.status_code == 504, r.text
    assert "cannot finish within the deadline" in r.json()["detail"]


def test_evaluate_beyond_the_job_size_cap_is_refused_at_once(tmp_path) -> None:
    settings = service_settings(tmp_path, run_workers=False, max_deliveries=5)
    with TestClient(create_app(settings)) as c:
        body = plan_body(6, 1.0)
        body["sorties"] = [{"drone": "octo-16", "stops": [d["id"]]} for d in body["deliveries"]]
        r = c.post("/v1/routes/evaluate", json=body)
        assert r.status_code == 422, r.text
        assert r.json()["errors"][0]["loc"] == ["body", "deliveries"]


def test_a_killed_solver_is_a_500_with_the_request_id(tmp_path, gate) -> None:
    settings = service_settings(tmp_path, run_workers=False)
    with TestClient(create_app(settings, worker_target=gated_job)) as c:
        pool = c.app.state.pools["plan"]
        out: list = []
        t = threading.Thread(
            target=lambda: out.append(c.post("/v1/routes/plan", json=plan_body(3, 1.0)))
        )
        t.start()
        wait_for(lambda: started(gate) == 1, 60)
        os.kill(pool._slots[0].proc.pid, signal.SIGKILL)
        t.join(60)
    r = out[0]
    assert r.status_code == 500, r.text
    body = r.json()
    assert body["request_id"] == r.headers["x-request-id"]
    assert body["request_id"] in body["detail"]


def test_a_solve_whose_client_has_gone_is_cancelled(tmp_path, gate) -> None:
    """The client disconnects while its plan is held: the worker is killed, not left busy."""
    from app.api.routes.routes import run_sync
    from app.jobs.executors import ParsedJob
    from app.jobs.workers import WorkerPool
    from app.schemas.routes import PlanRequest
    from app.telemetry.metrics import Metrics

    async def scenario() -> tuple[int, int, int]:
        pool = WorkerPool("plan", 1, target=gated_job)
        await pool.start()
        try:
            pid = pool._slots[0].proc.pid

            async def receive() -> dict:
                while started(gate) < 1:  # the solve has begun; then the client leaves
                    await asyncio.sleep(0.02)
                return {"type": "http.disconnect"}

            state = types.SimpleNamespace(
                settings=service_settings(tmp_path), metrics=Metrics(), pools={"plan": pool},
                sync_share=FairShare(),
            )
            request = types.SimpleNamespace(
                app=types.SimpleNamespace(state=state), scope={"request_id": "r1"},
                receive=receive,
            )
            try:
                job = ParsedJob("plan", PlanRequest.model_validate_json(
                    json.dumps(plan_body(3, 1.0)), strict=True))
                await run_sync(request, job, deadline=120)
                status = 200
            except ProblemException as exc:
                status = exc.body["status"]
            return status, pid, pool._slots[0].proc.pid
        finally:
            await pool.close()

    status, old_pid, new_pid = asyncio.run(scenario())
    assert status == 400
    assert new_pid != old_pid  # the gate never opened: only a kill ends that solve

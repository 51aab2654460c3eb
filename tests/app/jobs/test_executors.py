"""The execution interface: deadlines, cancel by id, own worker deaths, progress, big answers.

Slow things are stubs that block until the test releases them (``executor_stubs``), so no
assertion depends on how fast the machine is.
"""

from __future__ import annotations

import asyncio
import os
import signal
import threading
import time
from pathlib import Path

import pytest
from executor_stubs import stub_job

from app.jobs.executors import JobLimits, ProcessExecutor, job_deadline
from app.jobs.workers import SolveTimeout, WorkerPool

WAIT_S = 120  # generous: only a broken executor comes near it


def env(job_id: str, **request: object) -> dict:
    return {"id": job_id, "kind": "optimum", "request": request}


def started(handle) -> threading.Event:
    event = threading.Event()
    handle.add_start_callback(lambda h: event.set())
    return event


@pytest.fixture
def pool():
    with ProcessExecutor(2, retries=1, target=stub_job) as ex:
        yield ex


def test_deadline_kills_a_runaway_job_and_the_pool_goes_on(pool) -> None:
    runaway = pool.submit(env("runaway", spin=True), deadline=0.5)
    job = runaway.result(timeout=WAIT_S)
    assert job["status"] == "failed" and job["outcome"] == "timeout"
    assert job["error"]["status"] == 504 and job["worker_deaths"] == 0
    after = pool.submit(env("after"), deadline=WAIT_S).result(timeout=WAIT_S)
    assert after["status"] == "succeeded" and after["outcome"] == "done"


def test_a_hung_job_is_stopped_by_the_wall_clock_backstop(tmp_path: Path, pool) -> None:
    # Blocked without using CPU: only the backstop (WALL_BACKSTOP times the deadline) ends it.
    job = pool.submit(env("hung", block=str(tmp_path / "never")), deadline=0.25)
    assert job.result(timeout=WAIT_S)["outcome"] == "timeout"


def test_a_job_slowed_by_a_busy_machine_is_not_stopped(tmp_path: Path, pool) -> None:
    """Past its deadline in wall time, but without having used it in CPU: it may finish."""
    gate = tmp_path / "go"
    handle = pool.submit(env("slowed", block=str(gate)), deadline=1.0)
    assert started(handle).wait(WAIT_S)
    time.sleep(1.5)  # past the deadline (a lower bound: sleeping longer is fine)
    gate.touch()
    job = handle.result(timeout=WAIT_S)
    assert (job["status"], job["outcome"]) == ("succeeded", "done")


def test_cancel_stops_a_running_job_and_a_queued_one(tmp_path: Path) -> None:
    with ProcessExecutor(1, retries=0, target=stub_job) as ex:
        running = ex.submit(env("running", block=str(tmp_path / "never")))
        queued = ex.submit(env("queued"))
        assert started(running).wait(WAIT_S)
        old_pid = ex._slots[0].proc.pid
        assert ex.cancel("queued") and ex.cancel("running")
        assert queued.result(timeout=WAIT_S)["status"] == "cancelled"
        job = running.result(timeout=WAIT_S)
        assert (job["status"], job["outcome"]) == ("cancelled", "cancelled")
        assert not ex.cancel("running")  # finished: nothing to cancel
        after = ex.submit(env("after")).result(timeout=WAIT_S)
    assert after["status"] == "succeeded"
    assert after["result"]["pid"] != old_pid  # the killed worker was replaced


def test_only_the_jobs_own_worker_death_counts(tmp_path: Path, pool) -> None:
    gate = tmp_path / "go"
    bystander = pool.submit(env("bystander", block=str(gate)))
    assert started(bystander).wait(WAIT_S)
    doomed = pool.submit(env("doomed", die=True)).result(timeout=WAIT_S)
    gate.touch()
    other = bystander.result(timeout=WAIT_S)
    # retries=1: the dying job ran twice, both deaths are its own; the other job is untouched.
    assert (doomed["status"], doomed["outcome"]) == ("failed", "worker-lost")
    assert doomed["error"]["type"].endswith("/worker-lost")
    assert (doomed["attempts"], doomed["worker_deaths"]) == (2, 2)
    assert (other["status"], other["attempts"], other["worker_deaths"]) == ("succeeded", 1, 0)


def test_a_killed_worker_reruns_its_job(tmp_path: Path, pool) -> None:
    gate, mark = tmp_path / "go", tmp_path / "pid"
    handle = pool.submit(env("victim", block=str(gate), started=str(mark)))
    assert started(handle).wait(WAIT_S)
    while not mark.exists():  # the stub writes its pid once it runs
        time.sleep(0.01)
    first_pid = int(mark.read_text())
    mark.unlink()
    os.kill(first_pid, signal.SIGKILL)
    gate.touch()
    job = handle.result(timeout=WAIT_S)
    assert job["status"] == "succeeded" and job["result"]["pid"] != first_pid
    assert (job["attempts"], job["worker_deaths"]) == (2, 1)


def test_progress_reaches_the_parent_before_the_job_ends(tmp_path: Path, pool) -> None:
    seen: list[dict] = []
    got = threading.Event()

    def hook(update: dict) -> None:
        seen.append(update)
        got.set()

    gate = tmp_path / "go"
    handle = pool.submit(env("p", progress=123.5, block=str(gate)), progress=hook)
    assert got.wait(WAIT_S)
    assert not handle.done()  # still blocked: the update came while it ran
    gate.touch()
    assert handle.result(timeout=WAIT_S)["status"] == "succeeded"
    assert seen == [{"best_objective": 123.5, "elapsed_s": 0.0, "phase": "stub"}]


def test_megabyte_answers_and_requests_cross_the_pipe_under_uvloop() -> None:
    """Regression: uvloop's add_reader made the pipe non-blocking and big answers failed."""
    uvloop = pytest.importorskip("uvloop")
    size = 6 * 1024 * 1024
    big_request = "y" * (3 * 1024 * 1024)

    async def scenario() -> list[dict]:
        pool = WorkerPool("t", 2, target=stub_job)
        await pool.start()
        try:
            tasks = [
                pool.run(("job", env(f"big-{i}", answer_bytes=size, echo=big_request)),
                         timeout=WAIT_S)
                for i in range(4)
            ]
            out = await asyncio.gather(*tasks)
            fds = [slot.conn.fileno() for slot in pool._slots]
            assert all(os.get_blocking(fd) for fd in fds)
            return out
        finally:
            await pool.close()

    results = uvloop.run(scenario())
    assert [r["status"] for r in results] == ["succeeded"] * 4
    assert all(len(r["result"]["blob"]) == size for r in results)
    assert all(r["result"]["echo"] == big_request for r in results)


def test_pool_timeout_raises_for_the_service(tmp_path: Path) -> None:
    async def scenario() -> dict:
        pool = WorkerPool("t", 1, target=stub_job)
        await pool.start()
        try:
            with pytest.raises(SolveTimeout):
                await pool.run(("call", "optimum", {"spin": True}, ("body",)), timeout=0.5)
            return await pool.run(("call", "optimum", {}, ("body",)), timeout=WAIT_S)
        finally:
            await pool.close()

    assert "pid" in asyncio.run(scenario())["ok"]


def test_job_deadline_caps_the_plan_time_limit() -> None:
    limits = JobLimits(max_time_limit_s=30.0, energy_time_limit_s=7.0, grace_s=2.0)
    plan = {"kind": "plan", "request": {"solver": {"time_limit_s": 100.0}}}
    capped, deadline = job_deadline(plan, limits)
    assert capped["request"]["solver"]["time_limit_s"] == 30.0
    assert plan["request"]["solver"]["time_limit_s"] == 100.0  # the input is not changed
    assert deadline == pytest.approx(30.0 + 2.0 + 3.0)
    assert job_deadline({"kind": "range", "request": {}}, limits)[1] == pytest.approx(7.0)
    assert job_deadline([1, 2], limits)[1] == pytest.approx(7.0)


class FakeStore:
    """Just what the dispatcher calls, recorded; the jobs to hand out are given up front."""

    def __init__(self, jobs: list) -> None:
        self.queue = list(jobs)
        self.progress: list[tuple[str, dict]] = []
        self.finished: dict[str, tuple] = {}
        self.lost: dict[str, tuple] = {}
        self.done = threading.Event()
        self.expected = len(jobs)

    def _check(self) -> None:
        if len(self.finished) + len(self.lost) == self.expected:
            self.done.set()

    def running_owners(self) -> dict:
        return {}

    def recover(self, lease_s: float, max_attempts: int, dead: list) -> tuple[int, int]:
        return 0, 0

    def claim(self, owner: str):
        return self.queue.pop(0) if self.queue else None

    def heartbeat(self, owner: str, ids: list) -> set:
        return set()

    def purge(self, retention_s: float) -> int:
        return 0

    def release(self, owner: str) -> int:
        return 0

    def set_progress(self, job_id: str, progress: dict) -> bool:
        self.progress.append((job_id, progress))
        return True

    def finish(self, job_id, owner, status, result, error, elapsed) -> bool:
        self.finished[job_id] = (status, result, error)
        self._check()
        return True

    def worker_lost(self, job_id, owner, max_attempts, error=None) -> str:
        self.lost[job_id] = (max_attempts, error)
        self._check()
        return "failed"


def test_dispatcher_saves_progress_and_reports_own_worker_deaths(tmp_path: Path) -> None:
    from conftest import service_settings

    from app.jobs.store import Claimed
    from app.jobs.workers import Dispatcher
    from app.telemetry.metrics import Metrics

    gate = tmp_path / "go"
    store = FakeStore([
        Claimed(id="slow", kind="optimum", request={"progress": 7.0, "block": str(gate)},
                attempts=1),
        Claimed(id="crash", kind="optimum", request={"die": True}, attempts=1),
    ])
    settings = service_settings(tmp_path, job_max_attempts=3)

    async def scenario() -> None:
        with ProcessExecutor(2, retries=0, target=stub_job) as ex:
            dispatcher = Dispatcher(store, None, settings, Metrics(), executor=ex)
            await dispatcher.start()
            try:
                for _ in range(WAIT_S * 10):  # the update arrives while "slow" is blocked
                    if store.progress:
                        break
                    await asyncio.sleep(0.1)
                assert "slow" not in store.finished
                gate.touch()
                assert await asyncio.to_thread(store.done.wait, WAIT_S)
            finally:
                await dispatcher.stop()

    asyncio.run(scenario())
    assert store.progress[0] == ("slow", {"best_objective": 7.0, "elapsed_s": 0.0,
                                          "phase": "stub"})
    assert store.finished["slow"][0] == "succeeded"
    # The crash was the job's own worker: the store is told so, with the attempt budget.
    max_attempts, error = store.lost["crash"]
    assert max_attempts == 3 and error["type"].endswith("/worker-lost")
    assert "crash" not in store.finished


def test_the_same_envelope_twice_resolves_twice(pool) -> None:
    handles = [pool.submit(env("same"), deadline=WAIT_S) for _ in range(5)]
    assert [h.result(timeout=WAIT_S)["status"] for h in handles] == ["succeeded"] * 5
    assert pool.busy == 0

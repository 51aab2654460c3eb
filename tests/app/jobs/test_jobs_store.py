"""The job store on SQLite and (when DRONEROUTE_TEST_POSTGRES_URL is set) PostgreSQL."""

from __future__ import annotations

import threading
import time
import uuid

import pytest
from sqlalchemy import text

from app.jobs.store import IdempotencyConflict, JobStore, StoreUnavailable, key_hash
from tests.conftest import POSTGRES_URL, requires_postgres, wait_warm

REQ = {"drone": "m100", "payload_kg": 0.5}


@pytest.fixture(
    params=["sqlite", pytest.param("postgres", marks=[pytest.mark.postgres, requires_postgres])]
)
def store(request, tmp_path):
    if request.param == "sqlite":
        s = JobStore(f"sqlite:///{tmp_path}/deep/dir/jobs.db")
    else:
        s = JobStore(POSTGRES_URL)
        s.init()
        with s.engine.begin() as conn:  # a clean table per test
            conn.execute(text("DELETE FROM jobs"))
    s.init()
    yield s
    s.dispose()


def test_submit_get_and_idempotency(store: JobStore) -> None:
    job, new = store.submit("optimum", REQ, idempotency_key="k")
    assert new and job.status == "queued" and job.created_at.tzinfo is not None
    again, new = store.submit("optimum", REQ, idempotency_key="k")
    assert not new and again.id == job.id
    with pytest.raises(IdempotencyConflict):
        store.submit("optimum", {**REQ, "payload_kg": 0.7}, idempotency_key="k")
    assert store.count_by_status() == {"queued": 1}


def test_concurrent_claims_take_each_job_once(store: JobStore) -> None:
    ids = {store.submit("optimum", {**REQ, "payload_kg": i / 100})[0].id for i in range(30)}
    claimed: list[str] = []
    lock = threading.Lock()

    def worker(name: str) -> None:
        while (job := store.claim(name)) is not None:
            with lock:
                claimed.append(job.id)

    threads = [threading.Thread(target=worker, args=(f"w{i}",)) for i in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert sorted(claimed) == sorted(ids)  # every job once, none twice
    assert store.count_by_status() == {"running": 30}


def test_final_state_reached_once(store: JobStore) -> None:
    job, _ = store.submit("optimum", REQ)
    claimed = store.claim("me")
    assert claimed is not None and claimed.attempts == 1
    cancelled, before = store.cancel(job.id)
    assert before == "running" and cancelled.status == "cancelled"
    # The worker's late answer must not overwrite the cancellation.
    assert not store.finish(job.id, "me", "succeeded", {"x": 1})
    assert store.get(job.id).status == "cancelled"
    assert store.heartbeat("me", [job.id]) == {job.id}  # tells the worker to stop
    other, _ = store.submit("optimum", REQ)
    store.claim("me")
    assert not store.finish(other.id, "someone-else", "succeeded", {"x": 1})  # not the owner
    assert store.finish(other.id, "me", "succeeded", {"x": 1})
    assert not store.finish(other.id, "me", "failed", None, {"oops": 1})  # only once
    assert store.get(other.id).result == {"x": 1}


def test_a_job_never_starts_before_it_was_created(store: JobStore, monkeypatch) -> None:
    # The dispatcher reads the clock, then claims; a job submitted in between is claimed
    # with a clock reading older than its own creation. Replay that order with a clock that
    # lags by a second, so the test does not depend on winning a race.
    import datetime as dt

    import app.jobs.store as store_module

    job, _ = store.submit("optimum", REQ)
    real = store_module.utcnow
    monkeypatch.setattr(store_module, "utcnow", lambda: real() - dt.timedelta(seconds=1))
    assert store.claim("me") is not None
    monkeypatch.setattr(store_module, "utcnow", real)
    assert store.finish(job.id, "me", "succeeded", {"x": 1})
    got = store.get(job.id)
    assert got.created_at <= got.started_at <= got.finished_at


def test_server_deaths_never_fail_a_job(store: JobStore) -> None:
    """Orphaned by dying servers any number of times, a job is queued again, not failed."""
    job, _ = store.submit("plan", {"any": 1})
    for attempt in (1, 2, 3, 4):
        assert store.claim("dead-server").attempts == attempt
        dead = ["dead-server"] if attempt % 2 else None  # known dead, or a stale lease
        requeued, failed = store.recover(lease_s=3600 if dead else 0.0, max_attempts=3,
                                         dead_owners=dead)  # fmt: skip
        assert (requeued, failed) == (1, 0)
        assert store.get(job.id).status == "queued"


def test_worker_deaths_count_then_give_up(store: JobStore) -> None:
    job, _ = store.submit("plan", {"any": 1})
    for _ in range(2):
        store.claim("me")
        assert store.worker_lost(job.id, "me", max_attempts=3) == "queued"
    store.claim("me")
    assert store.worker_lost(job.id, "someone-else", max_attempts=3) is None  # not ours
    assert store.worker_lost(job.id, "me", max_attempts=3) == "failed"
    final = store.get(job.id)
    assert final.status == "failed" and final.error["type"].endswith("/abandoned")
    assert store.worker_lost(job.id, "me", max_attempts=3) is None  # final already


def test_jobs_are_scoped_to_their_key(store: JobStore) -> None:
    a, b = key_hash("key-a"), key_hash("key-b")
    assert a != b and len(a) == 64 and "key-a" not in a
    ja, _ = store.submit("optimum", REQ, idempotency_key="same", owner_key=a)
    jb, new = store.submit("optimum", REQ, idempotency_key="same", owner_key=b)
    assert new and jb.id != ja.id  # B's Idempotency-Key never replays A's job
    assert store.get(ja.id, a).id == ja.id
    assert store.get(ja.id, b) is None
    assert store.get(ja.store_key) is not None  # unscoped: the dispatcher's view (row key)
    assert [j.id for j in store.list(owner_key=b)[0]] == [jb.id]
    assert store.cancel(ja.id, b) == (None, None)
    assert store.get(ja.store_key).status == "queued"
    assert store.count_unfinished(a) == 1 and store.count_unfinished() == 2
    with store.engine.connect() as conn:  # the key itself is never stored
        dump = " ".join(str(r) for r in conn.execute(text("SELECT * FROM jobs")).all())
    assert "key-a" not in dump and "same" not in dump


def test_progress_shown_while_running_only(store: JobStore) -> None:
    job, _ = store.submit("plan", {"any": 1})
    assert not store.set_progress(job.id, {"phase": "x"})  # queued: dropped
    store.claim("me")
    p = {"best_objective": 12.5, "elapsed_s": 1.0, "phase": "search"}
    assert store.set_progress(job.id, p)
    assert store.get(job.id).progress == p
    store.finish(job.id, "me", "succeeded", {"x": 1})
    assert store.get(job.id).progress is None


def test_write_probe_reports_a_read_only_file(tmp_path) -> None:
    s = JobStore(f"sqlite:///{tmp_path}/ro.db", busy_timeout_s=0.2)
    s.init()
    assert s.check(max_age_s=0) is None
    s.dispose()
    ro = JobStore(f"sqlite:///file:{tmp_path}/ro.db?mode=ro&uri=true", busy_timeout_s=0.2)
    reason = ro.check(max_age_s=0)
    assert reason is not None and "readonly" in reason.replace(" ", "").lower()
    assert ro.check(max_age_s=60) == reason  # cached
    with pytest.raises(StoreUnavailable):
        ro.submit("optimum", REQ)


def test_locked_file_is_unavailable_fast_not_missing(tmp_path) -> None:
    """A write lock held elsewhere: writes fail within the busy timeout, reads still work."""
    url = f"sqlite:///{tmp_path}/locked.db"
    s = JobStore(url, busy_timeout_s=0.3)
    s.init()
    job, _ = s.submit("optimum", REQ)
    holder = JobStore(url).engine.raw_connection()
    holder.execute("BEGIN IMMEDIATE")  # takes the write lock and keeps it
    try:
        t0 = time.monotonic()
        with pytest.raises(StoreUnavailable, match="locked"):
            s.submit("optimum", {**REQ, "payload_kg": 0.2})
        with pytest.raises(StoreUnavailable):  # the next write fails at once
            s.cancel(job.id)
        assert time.monotonic() - t0 < 5  # never a 30 s wait
        assert s.get(job.id).status == "queued"  # WAL readers are not blocked
    finally:
        holder.rollback()
        holder.close()


def test_corrupt_file_is_unavailable_not_missing(tmp_path) -> None:
    path = tmp_path / "corrupt.db"
    s = JobStore(f"sqlite:///{path}", busy_timeout_s=0.2)
    s.init()
    job, _ = s.submit("optimum", REQ)
    s.dispose()
    path.write_bytes(b"this is not a database" * 512)
    for f in tmp_path.glob("corrupt.db-*"):
        f.unlink()
    with pytest.raises(StoreUnavailable):
        s.get(job.id)  # an error, not None ("no such job")
    assert s.check(max_age_s=0) is not None


def test_release_and_purge(store: JobStore) -> None:
    a, _ = store.submit("optimum", REQ)
    store.claim("me")
    assert store.release("me") == 1 and store.get(a.id).status == "queued"
    store.claim("me")
    store.finish(a.id, "me", "succeeded", {"ok": True})
    assert store.purge(retention_s=3600) == 0  # still within retention
    assert store.purge(retention_s=1e-6) == 1
    assert store.get(a.id) is None


def test_list_pages_newest_first(store: JobStore) -> None:
    ids = [store.submit("optimum", {**REQ, "payload_kg": i / 10})[0].id for i in range(5)]
    page, total = store.list(limit=2)
    assert total == 5 and [j.id for j in page] == ids[::-1][:2]
    rest, _ = store.list(limit=10, offset=2)
    assert [j.id for j in rest] == ids[::-1][2:]
    assert store.list(status="succeeded") == ([], 0)


def test_schema_migrates_forward(tmp_path) -> None:
    """A database from an older version (fewer columns) gains the new ones on start."""
    url = f"sqlite:///{tmp_path}/old.db"
    s = JobStore(url)
    with s.engine.begin() as conn:
        conn.execute(
            text(
                "CREATE TABLE jobs (id VARCHAR(128) PRIMARY KEY, kind VARCHAR(16), status "
                "VARCHAR(16), request JSON, result JSON, error JSON, idempotency_key "
                "VARCHAR(255) UNIQUE, body_hash VARCHAR(64), created_at DATETIME, started_at "
                "DATETIME, finished_at DATETIME, attempts INTEGER)"
            )
        )
        conn.execute(
            text(
                "INSERT INTO jobs (id, kind, status, request, body_hash, created_at, attempts) "
                "VALUES ('old', 'optimum', 'queued', '{\"drone\": \"m100\", \"payload_kg\": 0}', "
                "'h', '2024-01-01 00:00:00', 0)"
            )
        )
    s.init()
    claimed = s.claim("me")  # the old queued job still runs, with the new columns in use
    assert claimed is not None and claimed.id == "old"
    assert s.heartbeat("me", ["old"]) == set()


@pytest.mark.parametrize(
    "backend", ["sqlite", pytest.param("postgres", marks=[pytest.mark.postgres, requires_postgres])]
)
def test_processes_starting_together_create_the_schema_once(backend, tmp_path) -> None:
    """An API replica and workers that start at once on an empty database all come up.

    Without the schema lock, PostgreSQL fails the second CREATE TABLE on a unique violation
    in its catalogue (pg_type), which is how a compose stack's worker died at start-up.
    """
    url = f"sqlite:///{tmp_path}/fresh.db" if backend == "sqlite" else POSTGRES_URL
    if backend == "postgres":
        first = JobStore(url)
        with first.engine.begin() as conn:
            conn.execute(text("DROP TABLE IF EXISTS jobs, store_probe"))
        first.dispose()
    stores = [JobStore(url) for _ in range(6)]
    barrier = threading.Barrier(len(stores))
    errors: list[BaseException] = []

    def start(s: JobStore) -> None:
        barrier.wait()
        try:
            s.init()
        except BaseException as exc:  # collected, and asserted below
            errors.append(exc)

    threads = [threading.Thread(target=start, args=(s,)) for s in stores]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    try:
        assert errors == []
        job, _ = stores[0].submit("optimum", REQ)
        assert stores[-1].get(job.id) is not None
    finally:
        for s in stores:
            s.dispose()


def test_sqlite_is_in_wal_mode(tmp_path) -> None:
    s = JobStore(f"sqlite:///{tmp_path}/wal.db")
    s.init()
    with s.engine.connect() as conn:
        assert conn.execute(text("PRAGMA journal_mode")).scalar() == "wal"


@pytest.mark.postgres
@requires_postgres
def test_service_on_postgres(tmp_path) -> None:
    """The whole service, jobs included, on PostgreSQL."""
    from fastapi.testclient import TestClient

    from app.main import create_app
    from tests.conftest import service_settings, wait_for

    app = create_app(service_settings(tmp_path, database_url=POSTGRES_URL))
    with TestClient(app) as c:
        wait_warm(c)  # the workers warm up after the server starts
        assert c.get("/readyz").json()["checks"]["database"] == "ok"
        key = {"Idempotency-Key": uuid.uuid4().hex}
        env = {"kind": "range", "request": {"drone": "octo-16", "payload_kg": 1.0}}
        loc = c.post("/v1/jobs", json=env, headers=key).headers["location"]
        assert c.post("/v1/jobs", json=env, headers=key).headers["location"] == loc
        job = wait_for(lambda: (j := c.get(loc).json())["status"] == "succeeded" and j, 60)
        assert job["result"]["range_m"] > 0

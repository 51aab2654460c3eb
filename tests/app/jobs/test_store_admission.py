"""Issue 22: admission is atomic and fair, and a 202 only follows a commit that is kept."""

from __future__ import annotations

import shutil
import socket
import threading

import pytest
from sqlalchemy import text

from app.jobs.store import JobStore, QueueFull, QueueLimits, StoreUnavailable, key_hash
from tests.conftest import POSTGRES_URL, requires_postgres

REQ = {"drone": "m100", "payload_kg": 0.5}


@pytest.fixture(
    params=["sqlite", pytest.param("postgres", marks=[pytest.mark.postgres, requires_postgres])]
)
def store(request, tmp_path):
    if request.param == "sqlite":
        s = JobStore(f"sqlite:///{tmp_path}/jobs.db", busy_timeout_s=5.0)
    else:
        s = JobStore(POSTGRES_URL, busy_timeout_s=5.0)
        s.init()
        with s.engine.begin() as conn:
            conn.execute(text("DELETE FROM jobs"))
    s.init()
    yield s
    s.dispose()


def _race(store: JobStore, owner: str, n: int, limits: QueueLimits) -> tuple[int, int]:
    """``n`` threads submit at once as ``owner``: (accepted, refused)."""
    barrier = threading.Barrier(n)
    outcome: list[str] = []
    lock = threading.Lock()

    def one(i: int) -> None:
        barrier.wait()
        try:
            store.submit("optimum", {**REQ, "payload_kg": i / 100}, owner_key=owner,
                         limits=limits)
            got = "ok"
        except QueueFull:
            got = "full"
        with lock:
            outcome.append(got)

    threads = [threading.Thread(target=one, args=(i,)) for i in range(n)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    return outcome.count("ok"), outcome.count("full")


def test_forty_concurrent_submissions_never_pass_the_limit(store: JobStore) -> None:
    a, b = key_hash("A"), key_hash("B")
    limits = QueueLimits(per_key=5, total=8)
    accepted, refused = _race(store, a, 40, limits)
    assert accepted + refused == 40
    assert 1 <= accepted <= 5
    assert store.count_unfinished(a) == accepted
    # Another key still gets in: one key never fills the global queue.
    store.submit("optimum", REQ, owner_key=b, limits=limits)
    assert store.count_unfinished(b) == 1


def test_one_key_cannot_fill_the_global_queue(store: JobStore) -> None:
    a, b, c = key_hash("A"), key_hash("B"), key_hash("C")
    limits = QueueLimits(per_key=100, total=8)
    accepted, _ = _race(store, a, 20, limits)
    assert accepted == limits.share(0) < limits.total
    with pytest.raises(QueueFull) as info:
        store.submit("optimum", REQ, owner_key=a, limits=limits)
    assert info.value.scope == "key" and "share" in info.value.reason
    store.submit("optimum", REQ, owner_key=b, limits=limits)
    store.submit("optimum", REQ, owner_key=c, limits=limits)
    # B and C wait now: A, already above its share among three keys, is refused.
    assert store.count_unfinished() <= limits.total


def test_global_limit_is_a_503_scope(store: JobStore) -> None:
    limits = QueueLimits(per_key=1, total=2)
    for k in "ABC"[:2]:
        store.submit("optimum", REQ, owner_key=key_hash(k), limits=limits)
    with pytest.raises(QueueFull) as info:
        store.submit("optimum", REQ, owner_key=key_hash("C"), limits=limits)
    assert info.value.scope == "global" and info.value.count == 2


def test_a_replay_is_answered_even_with_the_queue_full(store: JobStore) -> None:
    limits = QueueLimits(per_key=1, total=10)
    job, _ = store.submit("optimum", REQ, idempotency_key="k", limits=limits)
    again, new = store.submit("optimum", REQ, idempotency_key="k", limits=limits)
    assert not new and again.id == job.id


def test_deleted_database_folder_refuses_instead_of_acknowledging(tmp_path) -> None:
    folder = tmp_path / "data"
    s = JobStore(f"sqlite:///{folder}/jobs.db")
    s.init()
    s.submit("optimum", REQ)
    assert s.check(max_age_s=0) is None
    shutil.rmtree(folder)
    with pytest.raises(StoreUnavailable, match="removed or replaced"):
        s.submit("optimum", REQ)
    reason = s.check(max_age_s=0)
    assert reason is not None and "removed or replaced" in reason
    s.dispose()


def test_missing_database_at_start_is_retried(tmp_path) -> None:
    blocker = tmp_path / "not-a-folder"
    blocker.write_text("a file where the database's folder should be")
    s = JobStore(f"sqlite:///{blocker}/data/jobs.db")
    assert s.try_init() is not None  # no exception: the service starts, not ready
    assert s.check(max_age_s=0) is not None
    with pytest.raises(StoreUnavailable):
        s.submit("optimum", REQ)
    blocker.unlink()  # the operator fixes it: the next call initialises the store
    assert s.check(max_age_s=0) is None
    job, new = s.submit("optimum", REQ)
    assert new and s.get(job.id) is not None
    s.dispose()


def test_the_listing_reads_no_results(store: JobStore, monkeypatch) -> None:
    """A page of jobs selects only the columns it shows, never the stored results."""
    job, _ = store.submit("optimum", REQ)
    store.claim("me")
    store.finish(job.id, "me", "succeeded", {"big": "x" * 100_000})
    statements: list[str] = []
    from sqlalchemy import event

    def seen(conn, cursor, statement, *args) -> None:  # type: ignore[no-untyped-def]
        statements.append(statement)

    event.listen(store.engine, "before_cursor_execute", seen)
    try:
        page, total = store.list()
    finally:
        event.remove(store.engine, "before_cursor_execute", seen)
    assert total == 1 and page[0].id == job.id and page[0].result is None
    selects = [s for s in statements if "FROM jobs" in s and "count" not in s.lower()]
    assert selects and all("result" not in s and "request" not in s for s in selects)
    assert store.get(job.id).result == {"big": "x" * 100_000}


def test_job_ids_live_in_one_namespace_per_key(store: JobStore) -> None:
    """Key B reusing key A's job id gets a job of its own: it cannot learn A's exists."""
    a, b = key_hash("A"), key_hash("B")
    job_a, new = store.submit("optimum", REQ, job_id="order-7", owner_key=a)
    assert new and job_a.id == "order-7"
    job_b, new = store.submit("optimum", {**REQ, "payload_kg": 0.9}, job_id="order-7",
                              owner_key=b)
    assert new and job_b.id == "order-7" and job_b.store_key != job_a.store_key
    assert store.get("order-7", a).store_key == job_a.store_key
    assert store.get("order-7", b).store_key == job_b.store_key
    page, total = store.list(owner_key=b)
    assert total == 1 and page[0].id == "order-7"
    # The same id and body again is A's replay; B's cancel touches only B's job.
    again, new = store.submit("optimum", REQ, job_id="order-7", owner_key=a)
    assert not new and again.store_key == job_a.store_key
    cancelled, before = store.cancel("order-7", b)
    assert before == "queued" and cancelled.id == "order-7"
    assert store.get("order-7", a).status == "queued"
    # The dispatcher runs both under their store keys.
    claimed = store.claim("me")
    assert claimed is not None and claimed.id == job_a.store_key
    assert store.claim("me") is None  # B's was cancelled


def test_service_starts_not_ready_without_its_database_and_heals(tmp_path) -> None:
    from fastapi.testclient import TestClient

    from app.main import create_app
    from tests.conftest import service_settings, wait_for

    blocker = tmp_path / "not-a-folder"
    blocker.write_text("a file where the database's folder should be")
    settings = service_settings(tmp_path, database_url=f"sqlite:///{blocker}/data/jobs.db",
                                ready_probe_cache_s=0.0)
    with TestClient(create_app(settings)) as c:  # starts: no exception, no exit
        assert c.get("/healthz").status_code == 200
        r = c.get("/readyz")
        assert r.status_code == 503 and "database" in r.json()["checks"]
        job = {"kind": "optimum", "request": REQ}
        r = c.post("/v1/jobs", json=job)
        assert r.status_code == 503 and "retry-after" in r.headers
        blocker.unlink()  # the database can be made now: the next calls open it
        wait_for(lambda: c.get("/readyz").status_code == 200, 30)
        loc = c.post("/v1/jobs", json=job).headers["location"]
        done = wait_for(lambda: c.get(loc).json()["status"] == "succeeded" or None, 60)
        assert done


def test_an_unreachable_postgresql_at_start_is_not_ready_not_fatal() -> None:
    with socket.socket() as s:  # a loopback port nothing listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    store = JobStore(f"postgresql://droneroute:x@127.0.0.1:{port}/none", busy_timeout_s=1.0)
    reason = store.try_init()
    assert reason is not None and reason.startswith("job store unavailable")
    assert store.check(max_age_s=0) is not None
    with pytest.raises(StoreUnavailable):
        store.submit("optimum", REQ)
    store.dispose()

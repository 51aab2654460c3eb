"""At start-up the service waits for its database instead of exiting (issue 18)."""

from __future__ import annotations

import asyncio
import logging
from pathlib import Path

import pytest
from sqlalchemy.exc import OperationalError

from app.jobs import workers
from app.jobs.workers import open_store
from tests.conftest import service_settings


class _LateDatabase:
    """JobStore.init that fails as a refused connection does until the test says "up"."""

    def __init__(self) -> None:
        self.up = False
        self.attempts = 0
        self.real = workers.JobStore.init

    def __call__(self, store) -> None:
        self.attempts += 1
        if not self.up:
            raise OperationalError("connect", {}, ConnectionRefusedError("refused"))
        self.real(store)


def test_an_unreachable_database_is_retried_until_it_appears(tmp_path: Path, monkeypatch,
                                                              caplog) -> None:
    late = _LateDatabase()
    monkeypatch.setattr(workers.JobStore, "init", lambda store: late(store))
    monkeypatch.setattr(workers, "DB_RETRY_PAUSE_S", (0.01, 0.05))
    settings = service_settings(tmp_path, db_startup_retry_s=3600.0)

    async def scenario():
        opening = asyncio.create_task(open_store(settings))
        while late.attempts < 3:  # refused three times, and still trying
            assert not opening.done(), "open_store gave up on a database still starting"
            await asyncio.sleep(0.01)
        late.up = True
        return await opening

    with caplog.at_level(logging.WARNING, logger="droneroute.workers"):
        store = asyncio.run(scenario())
    try:
        assert store.check(0.0) is None  # reads and writes
    finally:
        store.dispose()
    assert any("not reachable" in r.getMessage() for r in caplog.records)


def test_without_retry_time_the_error_is_raised_at_once(tmp_path: Path, monkeypatch) -> None:
    late = _LateDatabase()
    monkeypatch.setattr(workers.JobStore, "init", lambda store: late(store))
    settings = service_settings(tmp_path, db_startup_retry_s=0.0)
    with pytest.raises(OperationalError):
        asyncio.run(open_store(settings))
    assert late.attempts == 1

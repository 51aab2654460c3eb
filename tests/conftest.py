"""Fixtures of the HTTP service tests: one running app (workers and all) per test session."""

from __future__ import annotations

import os
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest
from hypothesis import HealthCheck, settings

from app.settings import Settings

# The suite gates every landing, so a property test draws the same examples on every run
# (derandomize) and never fails on a loaded machine for being slow (no deadline, no too_slow
# check). HYPOTHESIS_PROFILE=explore draws fresh examples when hunting for new cases.
settings.register_profile(
    "gate", derandomize=True, deadline=None, suppress_health_check=[HealthCheck.too_slow]
)
settings.register_profile("explore", deadline=None, max_examples=200)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "gate"))


def service_settings(tmp: Path, **overrides: object) -> Settings:
    """Settings for a test app: its own SQLite file, one job worker, quick maintenance."""
    values: dict[str, object] = {
        "database_url": f"sqlite:///{tmp}/jobs.db",
        "workers": 1,
        "plan_workers": 1,
        "job_lease_s": 3.0,
        "poll_interval_s": 0.2,
        "sync_plan_max_time_limit_s": 5.0,
        "sync_plan_max_deliveries": 20,
        "job_grace_s": 3.0,
        "access_log": False,
    }
    values.update(overrides)
    return Settings(_env_file=None, **values)  # type: ignore[arg-type]


@pytest.fixture(scope="session")
def client(tmp_path_factory: pytest.TempPathFactory) -> Iterator[object]:
    """A TestClient over a started app (database, worker processes, dispatcher)."""
    from fastapi.testclient import TestClient

    from app.main import create_app

    app = create_app(service_settings(tmp_path_factory.mktemp("service")))
    with TestClient(app) as c:
        wait_warm(c)
        yield c


def wait_warm(client: object, timeout: float = 300) -> None:
    """Wait until every worker pool of a started TestClient's app is warm (ready).

    The server answers while its workers warm up; a test that needs them (a plan, a 200
    from /readyz) waits for that moment, which the pools signal, rather than for a time.
    """
    for pool in client.app.state.pools.values():  # type: ignore[attr-defined]
        assert pool.executor is not None and pool.executor.wait_ready(timeout), pool.name


def wait_for(predicate: Callable[[], object], timeout: float = 30, every: float = 0.1) -> object:
    """Poll ``predicate`` until it returns something truthy; fail after ``timeout`` s."""
    deadline = time.monotonic() + timeout
    while True:
        value = predicate()
        if value:
            return value
        if time.monotonic() > deadline:
            raise AssertionError(f"condition not met within {timeout} s")
        time.sleep(every)


POSTGRES_URL = os.environ.get("DRONEROUTE_TEST_POSTGRES_URL")
requires_postgres = pytest.mark.skipif(
    not POSTGRES_URL,
    reason="DRONEROUTE_TEST_POSTGRES_URL is not set: no PostgreSQL server to test against "
    "(.ci/run installs and starts one when run as root)",
)

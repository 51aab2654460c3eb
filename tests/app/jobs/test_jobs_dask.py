"""With DRONEROUTE_DASK_SCHEDULER set, the service runs its jobs on that Dask cluster."""

from __future__ import annotations

import pytest
from conftest import service_settings, wait_for, wait_warm

from tests.app.checks import approx_json


def test_jobs_run_on_dask_scheduler(tmp_path) -> None:
    distributed = pytest.importorskip("distributed")
    from fastapi.testclient import TestClient

    from app.main import create_app

    cluster = distributed.LocalCluster(
        n_workers=1, threads_per_worker=1, dashboard_address=None, host="127.0.0.1"
    )
    try:
        settings = service_settings(tmp_path, dask_scheduler=cluster.scheduler_address)
        with TestClient(create_app(settings)) as c:
            wait_warm(c)  # the workers warm up after the server starts
            assert "jobs" not in c.app.state.pools  # no local job processes
            body = {"drone": "octo-16", "payload_kg": 1.5, "distance_m": 4000}
            loc = c.post("/v1/jobs", json={"kind": "mission", "request": body}).headers["location"]
            job = wait_for(
                lambda: (j := c.get(loc).json())["status"] in ("succeeded", "failed") and j, 60
            )
            assert job["status"] == "succeeded", job
            sync = c.post("/v1/energy/mission", json=body).json()
            # The same answer, to rounding: the two paths may sum in another order.
            assert job["result"] == approx_json(sync)
    finally:
        cluster.close()

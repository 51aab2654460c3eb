"""Workers start in parallel with the server and take no job before they are ready (issue 18).

A worker that starts late is arranged with a gate (``executor_stubs.gated_warm_up``): it
stays in its warm-up until the test creates ``release``. Compilations are counted
(``compile_counter``), never timed.
"""

from __future__ import annotations

import json
import multiprocessing as mp
from pathlib import Path

import pytest
from compile_counter import COUNT_ENV, counted_job
from executor_stubs import (
    PRELOAD_SEEN_ENV,
    PRELOADED_MODULES,
    WARM_GATE_ENV,
    gated_warm_up,
    record_preloaded,
    stub_job,
)

from app.jobs.executors import ProcessExecutor
from tests.conftest import service_settings, wait_for

WAIT_S = 120  # generous: only a broken executor comes near it


def env(job_id: str, **request: object) -> dict:
    return {"id": job_id, "kind": "optimum", "request": request}


@pytest.fixture
def gate(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    folder = tmp_path / "gate"
    folder.mkdir()
    monkeypatch.setenv(WARM_GATE_ENV, str(folder))  # handed to each worker at its start
    return folder


def test_a_late_worker_gets_no_job_before_its_ready_message(gate: Path) -> None:
    with ProcessExecutor(1, target=stub_job, warm_up=gated_warm_up, name="late") as ex:
        wait_for(lambda: (gate / "late").exists(), WAIT_S)  # the worker is warming up
        handle = ex.submit(env("j1", echo="the answer", started=str(gate / "ran")))
        assert ex.ready_workers == 0
        assert ex.readiness() == "0 of 1 workers ready (1 starting)"
        assert not handle.done() and not (gate / "ran").exists()
        (gate / "release").touch()
        out = handle.result(timeout=WAIT_S)
        # The job's own answer, not the late "ready" message taken for it (issue 18).
        assert out["status"] == "succeeded" and out["outcome"] == "done"
        assert out["result"]["echo"] == "the answer"
        assert ex.readiness() == "ok"


def test_jobs_go_to_the_ready_worker_while_the_late_one_warms_up(gate: Path) -> None:
    with ProcessExecutor(2, target=stub_job, warm_up=gated_warm_up, name="late") as ex:
        wait_for(lambda: (gate / "late").exists() and ex.ready_workers == 1, WAIT_S)
        late_pid = int((gate / "late").read_text())
        assert ex.readiness() == "1 of 2 workers ready (1 starting)"
        outs = [ex.submit(env(f"j{k}", echo=k)).result(timeout=WAIT_S) for k in range(3)]
        assert [o["result"]["echo"] for o in outs] == [0, 1, 2]
        assert all(o["result"]["pid"] != late_pid for o in outs)
        (gate / "release").touch()
        assert ex.wait_ready(WAIT_S) and ex.readiness() == "ok"


def test_the_server_answers_while_workers_warm_and_is_ready_after(gate: Path) -> None:
    from fastapi.testclient import TestClient

    from app.main import create_app

    app = create_app(service_settings(gate.parent, run_workers=False),
                     worker_target=stub_job, worker_warm_up=gated_warm_up)
    with TestClient(app) as c:
        wait_for(lambda: (gate / "late").exists(), WAIT_S)
        assert c.get("/healthz").status_code == 200  # serving while the worker warms up
        r = c.get("/readyz")
        assert r.status_code == 503
        assert r.json()["checks"]["workers:plan"] == "0 of 1 workers ready (1 starting)"
        (gate / "release").touch()
        wait_for(lambda: c.get("/readyz").status_code == 200, WAIT_S, 0.2)


def _calm_plan(n: int) -> dict:
    """A plan the bound's compiled column generation prices (calm air, no avionics)."""
    from energy import get_drone

    drone = get_drone("octo-16").model_dump(mode="json")
    drone["avionics_power_w"] = 0.0  # linear legs: the column generation bound applies
    deliveries = [
        {"id": f"p{k}", "x_m": 300.0 + 97.0 * ((7 + k * 13) % 23),
         "y_m": -800.0 + 131.0 * ((5 + k * 11) % 17), "payload_kg": 0.3 + 0.2 * (k % 4)}
        for k in range(n)
    ]
    return {"depot": {"id": "hub", "x_m": 0, "y_m": 0}, "deliveries": deliveries,
            "fleet": [{"drone": drone, "count": 2}],
            "solver": {"method": "heuristic", "time_limit_s": 2}}


@pytest.mark.slow  # a real plan worker warms up: routing, OR-Tools and the kernels
def test_the_first_plan_after_readyz_runs_no_compilation(tmp_path, monkeypatch) -> None:
    from fastapi.testclient import TestClient

    from app.main import create_app

    counts = tmp_path / "compiles"
    counts.mkdir()
    monkeypatch.setenv(COUNT_ENV, str(counts))
    app = create_app(service_settings(tmp_path, run_workers=False), worker_target=counted_job)
    with TestClient(app) as c:
        wait_for(lambda: c.get("/readyz").status_code == 200, 300, 0.2)
        # A zone between the depot and the deliveries: the leg table's kernels run too.
        plan = _calm_plan(14)
        plan["airspace"] = {"buffer_m": 10.0, "no_fly_zones": [
            {"id": "wall", "polygon": [[100, -400], [200, -400], [200, 400], [100, 400]]}]}
        r = c.post("/v1/routes/plan", json=plan)
        assert r.status_code == 200, r.text
        assert any(len(leg["path"]) > 2 for s in r.json()["sorties"] for leg in s["legs"])
        # The compiled kernels did run: the bound is the column generation's.
        assert r.json()["bound_kind"].startswith("column generation")
    # No compilation, and no kernel even loaded from the disk cache, during that plan.
    assert [p.read_text() for p in counts.glob("job-*")] == ["0 0"]


def test_a_warm_up_import_error_keeps_the_pool_not_ready_and_says_why() -> None:
    from executor_stubs import broken_warm_up

    with ProcessExecutor(1, target=stub_job, warm_up=broken_warm_up, name="broken") as ex:
        reason = wait_for(lambda: (r := ex.readiness()).startswith("warm-up failed") and r,
                          WAIT_S)
        assert "ModuleNotFoundError" in reason and "app.no_such_module" in reason
        assert not ex.healthy()


@pytest.mark.skipif("forkserver" not in mp.get_all_start_methods(), reason="no fork server")
def test_workers_start_with_the_solver_stack_the_fork_server_preloaded(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    # Set after the fork server may already run (an earlier test started it): the worker
    # still sees it, as it sees the server's environment at its start.
    monkeypatch.setenv(PRELOAD_SEEN_ENV, str(tmp_path))
    executor = ProcessExecutor(2, name="preload", target=stub_job, warm_up=record_preloaded)
    try:
        assert executor.wait_ready(WAIT_S)
    finally:
        executor.close()
    reports = [json.loads(p.read_text()) for p in tmp_path.glob("worker-*")]
    assert len(reports) == 2
    for seen in reports:  # imported before the worker's own warm-up began
        assert seen == dict.fromkeys(PRELOADED_MODULES, True)

"""Health and metrics: open even when API keys are required."""

from __future__ import annotations

import asyncio

from fastapi import APIRouter
from fastapi.responses import Response
from prometheus_client import CONTENT_TYPE_LATEST, generate_latest
from pydantic import BaseModel, Field

from app.api.deps import DispatcherDep, MetricsDep, PoolsDep, SettingsDep, StoreDep
from app.api.errors import ProblemException, http_problem, problem_responses

router = APIRouter(tags=["health"])


class Health(BaseModel):
    """Liveness or readiness."""

    status: str = Field(description="`ok` when healthy.", examples=["ok"])
    checks: dict[str, str] = Field(
        default_factory=dict, description="Each check and its outcome (`ok` or why not)."
    )


@router.get("/healthz", response_model=Health, summary="Liveness: the process answers")
async def healthz() -> Health:
    return Health(status="ok")


@router.get(
    "/readyz",
    response_model=Health,
    summary="Readiness: database reachable and workers alive and warm",
    description="200 when the job database takes writes and reads (a probe row is "
    "rewritten, at most once a second) and every worker process is alive and warmed up "
    "(its modules imported and compiled kernels loaded, so no plan pays a compile pause); "
    "503 (a problem document naming the failed check, e.g. `1 of 2 workers ready (1 "
    "starting)`) otherwise.",
    responses=problem_responses(503),
)
async def readyz(
    store: StoreDep, settings: SettingsDep, pools: PoolsDep, dispatcher: DispatcherDep
) -> Health:
    checks: dict[str, str] = {}
    max_age = settings.ready_probe_cache_s
    try:
        # A real write and read (cached briefly): a read-only or full disk, a held lock or
        # a corrupt file make the service not ready, where SELECT 1 would still pass.
        reason = await asyncio.wait_for(asyncio.to_thread(store.check, max_age), timeout=5)
        checks["database"] = reason or "ok"
    except Exception as exc:  # any failure means not ready, and says why
        checks["database"] = f"unreachable: {type(exc).__name__}"
    for name, pool in pools.items():
        # "ok" only once every worker has warmed up (imports done, compiled kernels
        # loaded), so a plan served after a 200 pays no compile pause.
        checks[f"workers:{name}"] = pool.readiness()
    if dispatcher is not None:
        checks["dispatcher"] = "ok" if dispatcher.alive() else "stopped"
    failed = {k: v for k, v in checks.items() if v != "ok"}
    if failed:
        detail = "; ".join(f"{k}: {v}" for k, v in failed.items())
        raise ProblemException(http_problem(503, f"not ready: {detail}", checks=checks))
    return Health(status="ok", checks=checks)


@router.get(
    "/metrics",
    summary="Prometheus metrics",
    description="Requests by route and status, request latencies (s), solve durations (s), "
    "job queue depth and stored jobs by status, busy workers.",
    response_class=Response,
    responses={200: {"content": {"text/plain": {"schema": {"type": "string"}}}}},
)
async def metrics(store: StoreDep, metrics: MetricsDep, pools: PoolsDep) -> Response:
    try:
        counts = await asyncio.wait_for(asyncio.to_thread(store.count_by_status), timeout=5)
    except Exception:  # metrics must answer even when the database does not
        counts = None
    if counts is not None:
        metrics.queue_depth.set(counts.get("queued", 0))
        for status in ("queued", "running", "succeeded", "failed", "cancelled"):
            metrics.jobs.labels(status).set(counts.get(status, 0))
    for name, pool in pools.items():
        metrics.workers_busy.labels(name).set(pool.busy)
        metrics.workers_total.labels(name).set(pool.size)
    return Response(generate_latest(metrics.registry), media_type=CONTENT_TYPE_LATEST)

"""The FastAPI application: ``create_app(settings)`` builds one service instance.

``droneroute serve`` runs it with uvicorn in factory mode (``app.main:create_app``). The
lifespan creates or migrates the job database, starts the worker processes and the job
dispatcher (which first queues again the jobs a killed server left behind), and stops them
on shutdown. The workers' fork server (started first by ``droneroute serve``) imports the
solver stack and loads the compiled kernels while the server imports its own; the server
starts its workers (and answers ``/healthz``) once that preload is done, and ``/readyz``
turns 200 when every worker is warm, milliseconds later (see
:func:`app.jobs.executors.process.worker_context`).
"""

from __future__ import annotations

import asyncio
import gc
import json
import logging
import time
from collections.abc import AsyncIterator, Callable
from contextlib import AbstractAsyncContextManager, asynccontextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from fastapi import Depends, FastAPI
from fastapi.openapi.utils import get_openapi
from fastapi_offline import FastAPIOffline

from app.api import errors
from app.api.deps import reject_unknown_query
from app.api.errors import Problem
from app.api.limits import FairShare
from app.api.middleware import ServiceMiddleware
from app.api.routes import drones, energy, health, jobs
from app.jobs.store import JobStore
from app.jobs.workers import Dispatcher, WorkerPool
from app.problems import PROBLEM_MEDIA_TYPE
from app.settings import Settings, get_settings
from app.telemetry.metrics import Metrics

log = logging.getLogger("droneroute.app")

DESCRIPTION = """\
Energy-optimal multirotor delivery (Patnaik, Michel & Lin). Solve a drone's optimal pitch
Θ* and energy constant C once, then answer energy questions in microseconds and plan
delivery sorties that minimise energy (J) rather than distance (m).

* **Drones**: presets (`m100`, `alta8`, `octo-16`) usable by id wherever a request takes
  a `drone`, or describe one inline.
* **Energy**: optimum speed and pitch, range, the energy of a flight, and EPM against speed.
* **Routes**: `POST /v1/routes/plan` answers small plans synchronously; larger or longer
  plans go to **jobs** (`POST /v1/jobs`), which are stored and survive a server restart.

Units are SI and spelled in each field name: `_kg`, `_m`, `_s`, `_mps`, `_w`, `_j`,
`_wh`, `_deg`, `_radps`. Every error is an RFC 9457 `application/problem+json` document
whose `errors[].loc` names the field (e.g. `["body", "payload_kg"]`) and whose `detail`
names the limit. When the server sets `DRONEROUTE_API_KEYS`, every `/v1` route needs an
`X-API-Key` header (click *Authorize*).
"""

TAGS = [
    {"name": "drones", "description": "Preset drones and their solved optimum."},
    {"name": "energy", "description": "Energy of one drone at one payload (SI units)."},
    {"name": "routes", "description": "Energy-optimal delivery sorties (synchronous)."},
    {"name": "jobs", "description": "Asynchronous, stored, restart-safe solves."},
    {"name": "health", "description": "Liveness, readiness and Prometheus metrics."},
]


def _route_modules() -> list[Any]:
    # Imported here, not hidden behind a try: a broken install fails at start-up rather
    # than serving without its plan endpoint.
    from app.api.routes import routes

    return [drones, energy, routes, jobs, health]


_EXAMPLES_FILE = Path(__file__).parent / "api" / "openapi_examples.json"


def _add_response_examples(schema: dict[str, Any]) -> None:
    """Put the recorded real responses (tools/openapi_examples.py) into the document."""
    try:
        recorded = json.loads(_EXAMPLES_FILE.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return  # no examples recorded: the document is still valid without them
    for path, item in schema.get("paths", {}).items():
        for method, op in item.items():
            for code, resp in op.get("responses", {}).items():
                body = recorded.get(path, {}).get(method, {}).get(code)
                if body is None:
                    continue
                for media in resp.setdefault("content", {}).values():
                    media["example"] = body


def _problem_openapi(app: FastAPI) -> dict[str, Any]:
    """The OpenAPI document, with every 4xx/5xx declared as an RFC 9457 problem."""
    if app.openapi_schema:
        return app.openapi_schema
    schema = get_openapi(
        title=app.title,
        version=app.version,
        description=app.description,
        routes=app.routes,
        tags=app.openapi_tags,
    )
    ref = {"$ref": "#/components/schemas/Problem"}
    components = schema.setdefault("components", {}).setdefault("schemas", {})
    components["Problem"] = Problem.model_json_schema(ref_template="#/components/schemas/{model}")
    defs = components["Problem"].pop("$defs", {})
    components.update(defs)
    for path_item in schema.get("paths", {}).values():
        for op in path_item.values():
            for code, resp in op.get("responses", {}).items():
                if code.isdigit() and int(code) >= 400:
                    resp["content"] = {PROBLEM_MEDIA_TYPE: {"schema": ref}}
                    if code == "422":
                        resp["description"] = (
                            "Invalid or infeasible request: `errors[].loc` names each field, "
                            "`detail` the limit it breaks."
                        )
    for unused in ("HTTPValidationError", "ValidationError"):
        components.pop(unused, None)
    _add_response_examples(schema)
    app.openapi_schema = schema
    return schema


HEAL_INTERVAL_S = 5.0


async def _announce_ready(pools: dict[str, WorkerPool], started: float) -> None:
    """Log when every worker pool is warm: the moment /readyz can turn 200."""
    for pool in pools.values():
        if not await pool.wait_ready():
            return
    log.info("workers warm: ready to serve plans (/readyz)",
             extra={"workers": {n: p.size for n, p in pools.items()},
                    "warm_up_s": round(time.monotonic() - started, 2)})


async def _heal_pools(pools: dict[str, WorkerPool]) -> None:
    """Every few seconds, replace idle worker processes that died, so readiness recovers."""
    while True:
        await asyncio.sleep(HEAL_INTERVAL_S)
        for pool in pools.values():
            try:
                pool.heal()
            except Exception:  # never let the healer die; readiness reports what is wrong
                log.exception("could not replace a dead worker in pool %s", pool.name)


@dataclass
class _Running:
    """What the lifespan started, in the order it started, for :func:`_shutdown`."""

    store: JobStore
    pools: dict[str, WorkerPool] = field(default_factory=dict)
    dispatcher: Dispatcher | None = None
    executor: Any = None
    tasks: list[asyncio.Task] = field(default_factory=list)


async def _open_store(app: FastAPI, settings: Settings) -> JobStore:
    """The job store, initialised off the loop; a store that is not ready yet is logged and
    retried on every store call (the service serves, not ready, with 503s)."""
    store = JobStore(settings.database_url, settings.db_busy_timeout_s)
    failed = await asyncio.to_thread(store.try_init)
    if failed:
        log.error("job store not ready; retrying", extra={"reason": failed})
    app.state.store = store
    app.state.loop = asyncio.get_running_loop()
    return store


async def _start_jobs(
    running: _Running, settings: Settings, metrics: Metrics, target: dict[str, Any]
) -> None:
    """The job pool (or the Dask executor) and the dispatcher, when this server runs jobs."""
    if not settings.run_workers:
        return
    job_pool = None
    if settings.dask_scheduler:
        from app.jobs.executors import executor_from_env

        # The one rule for choosing an executor (batch and `droneroute worker` use it too);
        # connecting to the scheduler blocks, so keep it off the event loop.
        running.executor = await asyncio.to_thread(
            executor_from_env, settings.workers, settings.dask_scheduler
        )
    else:
        job_pool = WorkerPool("jobs", settings.workers, **target)
        await job_pool.start()
        running.pools["jobs"] = job_pool
    running.dispatcher = Dispatcher(
        running.store, job_pool, settings, metrics, executor=running.executor
    )
    await running.dispatcher.start()


async def _start_up(
    app: FastAPI, settings: Settings, metrics: Metrics, target: dict[str, Any]
) -> _Running:
    """Start the service's resources in order: store, plan pool, job pool or Dask,
    dispatcher, then the healer and the readiness announcement."""
    running = _Running(await _open_store(app, settings))
    began = time.monotonic()
    log.info("starting workers; they warm up while the server answers (/readyz turns "
             "200 once they are warm)",
             extra={"plan_workers": settings.plan_workers,
                    "job_workers": settings.workers if settings.run_workers else 0})
    plan_pool = WorkerPool("plan", settings.plan_workers, **target)
    await plan_pool.start()
    running.pools["plan"] = plan_pool
    await _start_jobs(running, settings, metrics, target)
    app.state.pools = running.pools
    app.state.dispatcher = running.dispatcher
    log.info(
        "droneroute service started",
        extra={"database": running.store.engine.url.render_as_string(hide_password=True)},
    )
    # Everything allocated so far (modules, schemas, presets) lives as long as the
    # process: move it out of the collector's sight, so full collections stay short
    # and the tail latency low.
    gc.collect()
    gc.freeze()
    running.tasks = [
        asyncio.create_task(_heal_pools(running.pools), name="droneroute-heal"),
        asyncio.create_task(_announce_ready(running.pools, began), name="droneroute-ready"),
    ]
    return running


async def _shutdown(running: _Running) -> None:
    """Stop what :func:`_start_up` started, the last started first."""
    for task in running.tasks:
        task.cancel()
    if running.dispatcher is not None:
        await running.dispatcher.stop()
    for pool in running.pools.values():
        await pool.close()
    if running.executor is not None:
        running.executor.close()
    running.store.dispose()


def _lifespan(
    settings: Settings, metrics: Metrics, worker_target: Any, worker_warm_up: Any
) -> Callable[[FastAPI], AbstractAsyncContextManager[None]]:
    """The app's lifespan: :func:`_start_up` on entry, :func:`_shutdown` on exit."""
    target: dict[str, Any] = {"warm_up": worker_warm_up}
    if worker_target is not None:
        target["target"] = worker_target

    @asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        running = await _start_up(app, settings, metrics, target)
        try:
            yield
        finally:
            await _shutdown(running)

    return lifespan


def create_app(
    settings: Settings | None = None, worker_target: Any = None, worker_warm_up: Any = None
) -> FastAPI:
    """Build the service.

    Parameters
    ----------
    settings
        Configuration; default: read from the ``DRONEROUTE_*`` environment.
    worker_target
        The job function of the worker processes (a module-level function); default the
        real one. Tests pass a stub that blocks until released.
    worker_warm_up
        What each worker runs before it says ready (a module-level function); default
        the imports and compiled kernels. Tests pass one that waits for their signal.

    Returns
    -------
    FastAPI
        The ASGI application; its lifespan owns the database, workers and dispatcher.
    """
    settings = settings or get_settings()
    metrics = Metrics()
    lifespan = _lifespan(settings, metrics, worker_target, worker_warm_up)

    # Swagger UI and ReDoc are served from the installed package, not a CDN: planners on a
    # closed network (or an air-gapped depot) still get working docs.
    app = FastAPIOffline(
        title="droneroute",
        version="0.1.0",
        description=DESCRIPTION,
        openapi_tags=TAGS,
        lifespan=lifespan,
        # The service exports its own Prometheus metrics; FastAPI's OpenTelemetry hooks
        # would otherwise probe for a configured provider on every request.
        telemetry={"tracing": False, "metrics": False, "logs": False},
    )
    app.state.settings = settings
    app.state.metrics = metrics
    app.state.api_keys = [k.encode() for k in settings.api_keys]
    # Until the lifespan starts them: no store (metrics and readiness say so), no workers.
    app.state.store = None
    app.state.pools = {}
    # The per-key queues in front of the plan pool: one per app, made with it.
    app.state.sync_share = FairShare()
    app.state.dispatcher = None
    errors.install(app)
    index = [
        (r.path_regex, set(r.methods)) for r in app.router.routes if getattr(r, "methods", None)
    ]
    for module in _route_modules():
        app.include_router(module.router, dependencies=[Depends(reject_unknown_query)])
        index += [(r.path_regex, set(r.methods)) for r in module.router.routes]
    # Path → methods across all routers, for the Allow header of 405 answers.
    app.state.route_index = index
    app.add_middleware(
        ServiceMiddleware,
        metrics=metrics,
        max_body_bytes=settings.max_body_bytes,
        body_read_timeout_s=settings.body_read_timeout_s,
        access_log_enabled=settings.access_log,
        fast=energy.fast_answer,
        api_keys=app.state.api_keys,
    )
    app.openapi = lambda: _problem_openapi(app)  # type: ignore[method-assign]
    return app

"""``POST /v1/routes/plan``: energy-optimal sorties, solved synchronously in a worker process.

The solve is CPU-heavy (OR-Tools), so it never runs on the event loop: it goes to the
service's ``plan`` worker pool with a hard deadline of the plan's own time limit plus a
grace period. Plans beyond the synchronous caps (deliveries, time limit) are a 422 that
points to ``POST /v1/jobs``.
"""

from __future__ import annotations

import asyncio
import json
import logging
import time
from typing import Annotated, Literal

from fastapi import APIRouter, Body, Query, Request
from fastapi.responses import Response

from app.api.body import StrictBodyRoute
from app.api.deps import (
    ARRIVED_SCOPE_KEY,
    OWNER_SCOPE_KEY,
    ApiKey,
    SettingsDep,
    get_metrics,
    get_pools,
    get_settings,
    get_sync_share,
)
from app.api.errors import ProblemException, http_problem, internal_problem, problem_responses
from app.api.limits import check_plan_size, check_sync_time_limit
from app.jobs.executors import JobLimits, ParsedJob, job_deadline
from app.jobs.workers import NoCapacity, SolveCancelled, SolveTimeout, WorkerDied
from app.schemas.routes import EXAMPLE_REQUEST, EvaluateRequest, PlanRequest, PlanResponse

log = logging.getLogger("droneroute.routes")


async def _watch_disconnect(request: Request, gone: asyncio.Event) -> None:
    """Set ``gone`` when the client disconnects (its body was read already)."""
    while True:
        message = await request.receive()
        if message["type"] == "http.disconnect":
            gone.set()
            return


async def _solve_in_pool(
    request: Request, job: ParsedJob, deadline: float, wait_s: float, label: str
) -> dict:
    """One call in the plan pool, cancelled if the client disconnects first."""
    kind = job.kind
    metrics = get_metrics(request)
    start = time.perf_counter()
    pool = get_pools(request)["plan"]
    gone = asyncio.Event()
    watcher = asyncio.create_task(_watch_disconnect(request, gone))
    try:
        return await pool.run(
            ("call", job, ("body",)), timeout=deadline, cancel=gone,
            wait_for_slot=wait_s,
        )
    except SolveTimeout:
        metrics.solve.labels(label, "timeout").observe(time.perf_counter() - start)
        raise ProblemException(
            http_problem(
                504,
                f"the {kind} overran its deadline of {deadline:.1f} s and was stopped; "
                f'submit it as a job (POST /v1/jobs with kind "{kind}")',
            )
        ) from None
    except SolveCancelled:
        # The client disconnected: its solve was stopped, and no one reads this answer.
        metrics.solve.labels(label, "cancelled").observe(time.perf_counter() - start)
        raise ProblemException(http_problem(400, "the client disconnected")) from None
    except WorkerDied as exc:
        rid = request.scope.get("request_id", "")
        log.error("the %s solver process died: %s", kind, exc, extra={"request_id": rid})
        raise ProblemException(internal_problem(rid)) from None
    finally:
        watcher.cancel()


async def run_sync(request: Request, job: ParsedJob, deadline: float) -> dict:
    """Run a plan or evaluate call in the plan pool, bounded; its answer or a problem.

    ``job`` carries the request as validated at the edge: the worker runs it as it is.

    At most ``sync_max_per_key`` solves of one API key in the pool at once (the key's
    further requests wait in its own queue, so other keys are not stuck behind them), a
    place and a free solver within ``sync_plan_queue_timeout_s`` each (503), ``deadline``
    seconds (504), and the solve is cancelled (its worker killed) when the client
    disconnects first.
    """
    settings = get_settings(request)
    owner = request.scope.get(OWNER_SCOPE_KEY) or ""
    share = get_sync_share(request)
    metrics = get_metrics(request)
    label = f"{job.kind}-sync"
    start = time.perf_counter()
    busy = ProblemException(
        http_problem(
            503,
            "every synchronous solver is busy; retry shortly or submit a job (POST /v1/jobs)",
        ),
        headers={"Retry-After": "1"},
    )
    try:
        async with share.hold(
            owner, settings.sync_max_per_key, settings.sync_plan_queue_timeout_s
        ) as wait_left:
            out = await _solve_in_pool(request, job, deadline, wait_left, label)
    except TimeoutError:  # the key's own queue did not move in time
        metrics.solve.labels(label, "busy").observe(time.perf_counter() - start)
        raise busy from None
    except NoCapacity:
        metrics.solve.labels(label, "busy").observe(time.perf_counter() - start)
        raise busy from None
    elapsed = time.perf_counter() - start
    if "problem" in out:
        metrics.solve.labels(label, "failed").observe(elapsed)
        raise ProblemException(out["problem"])
    metrics.solve.labels(label, "succeeded").observe(elapsed)
    return out["ok"]


router = APIRouter(
    prefix="/v1/routes", tags=["routes"], dependencies=[ApiKey], route_class=StrictBodyRoute
)

_EXAMPLES = {
    "latlon": {
        "summary": "Four deliveries around a Davis hub, two octocopters",
        "value": EXAMPLE_REQUEST,
    },
    "planar": {
        "summary": "Planar coordinates (m), distance objective for comparison",
        "value": {
            "depot": {"id": "hub", "x_m": 0, "y_m": 0},
            "deliveries": [
                {"id": "a", "x_m": 1500, "y_m": 200, "payload_kg": 0.5},
                {"id": "b", "x_m": -800, "y_m": 1200, "payload_kg": 1.0},
            ],
            "fleet": [{"drone": "octo-16", "count": 1}],
            "objective": "distance",
            "solver": {"method": "heuristic", "time_limit_s": 1},
        },
    },
}


def arrival(request: Request) -> float:
    """The request's arrival (``time.monotonic()``), as the middleware recorded it (now
    when it did not: an app without the middleware, in tests)."""
    arrived = request.scope.get(ARRIVED_SCOPE_KEY)
    return float(arrived) if isinstance(arrived, float) else time.monotonic()


def wants_geojson(request: Request) -> bool:
    """Whether the client's ``Accept`` asks for GeoJSON rather than the plan JSON.

    Content negotiation (RFC 9110 §12.5.1) reduced to what a client sends in practice: GeoJSON
    when ``application/geo+json`` is listed with a non-zero weight and ranks above
    ``application/json`` (equal weights keep the JSON, the documented default).
    """
    weights: dict[str, float] = {}
    for part in request.headers.get("accept", "").split(","):
        media, *params = (p.strip() for p in part.split(";"))
        q = 1.0
        for param in params:
            key, _, value = param.partition("=")
            if key.strip() == "q":
                try:
                    q = float(value)
                except ValueError:
                    q = 0.0
        weights[media.lower()] = max(q, weights.get(media.lower(), 0.0))
    geo = weights.get("application/geo+json", 0.0)
    return geo > 0.0 and geo > weights.get("application/json", 0.0)


@router.post(
    "/plan",
    response_model=PlanResponse,
    summary="Plan delivery sorties",
    description="Assign deliveries to sorties of the fleet and order them so the total "
    "energy (J, paper Eq. 35) is least: each leg is flown at the energy-optimal speed for "
    "the mass on board. Answers `status` (optimal, feasible, infeasible), totals (J, m, s), "
    "a lower bound (J), every sortie with its legs, deliveries that cannot be served and "
    "why, and the energy of the shortest-distance plan for comparison. Synchronous: at most "
    "50 deliveries and `solver.time_limit_s` ≤ 10 s by default "
    "(DRONEROUTE_SYNC_PLAN_MAX_DELIVERIES, DRONEROUTE_SYNC_PLAN_MAX_TIME_LIMIT_S); larger "
    "plans are a 422 that says to submit a job.",
    responses={
        **problem_responses(401, 413, 415, 422, 503, 504),
        200: {
            "description": "The plan (JSON), or with `?format=geojson` or "
            "`Accept: application/geo+json` a GeoJSON "
            "FeatureCollection: a Point per depot and delivery, a LineString per sortie.",
            "content": {"application/geo+json": {"schema": {"type": "object"}}},
        },
    },
)
async def plan(
    request: Request,
    settings: SettingsDep,
    req: Annotated[PlanRequest, Body(openapi_examples=_EXAMPLES)],
    format: Annotated[
        Literal["json", "geojson"],
        Query(description="json: the plan response; geojson: the plan as a GeoJSON "
              "FeatureCollection (application/geo+json)."),
    ] = "json",
) -> Response:
    check_plan_size(req, settings.sync_plan_max_deliveries, settings.max_matrix_size)
    check_sync_time_limit(req, settings.sync_plan_max_time_limit_s)
    # The request as validated here goes to the worker as it is (no second parse there);
    # a GeoJSON answer is built in the worker from the response model, not re-validated.
    geojson = format == "geojson" or wants_geojson(request)
    # The budget counts from the request's arrival (body read, parse and queue inside it):
    # the worker stops itself by then with its best plan, well before the pool's kill.
    job = ParsedJob("plan", req, answer="geojson" if geojson else "json",
                    arrived_at=arrival(request))
    # One deadline rule for synchronous plans, jobs and batch.
    _, deadline = job_deadline(job, JobLimits.from_settings(settings))
    out = await run_sync(request, job, deadline)
    if geojson:
        from app.render.geojson import MEDIA_TYPE

        return Response(json.dumps(out, allow_nan=False).encode(), media_type=MEDIA_TYPE)
    return Response(json.dumps(out, allow_nan=False).encode(), media_type="application/json")


# POST /v1/routes/evaluate (issue 10, H-cost): prices given sorties with the planner's cost
# model. Thousands of sorties in wind take seconds of exact pricing: like a plan it runs in
# the plan pool, with a deadline, the job size caps and the per-key cap, never on the API's
# threads.

_EVALUATE_EXAMPLES = {
    "davis": {
        "summary": "The four Davis deliveries as two given sorties",
        "value": {
            **EXAMPLE_REQUEST,
            "sorties": [
                {"drone": "octo-16", "stops": ["p1", "p2"]},
                {"drone": "octo-16", "stops": ["p3", "p4"]},
            ],
        },
    },
}


@router.post(
    "/evaluate",
    response_model=PlanResponse,
    summary="Price and check given sorties",
    description="The plan request plus `sorties: [{drone, stops, vehicle?}]`: every leg and "
    "stop priced by the planner's cost model, answered in the plan's shape with `status` "
    "feasible or infeasible and every broken limit in `violations`. Unknown drones or stop "
    "ids are a 422 naming `sorties.i.drone` / `sorties.i.stops.j`. Runs in a solver process "
    "with a deadline (DRONEROUTE_SYNC_EVALUATE_TIMEOUT_S, default 10 s; past it a 504 that "
    "says to submit a job) and the plan job's size limits.",
    responses=problem_responses(401, 413, 415, 422, 503, 504),
)
async def evaluate(
    request: Request,
    settings: SettingsDep,
    req: Annotated[EvaluateRequest, Body(openapi_examples=_EVALUATE_EXAMPLES)],
) -> Response:
    check_plan_size(req, settings.max_deliveries, settings.max_matrix_size, sync=True)
    # Its deadline counts from arrival; the worker answers a 504 itself when it cannot
    # finish by then, rather than running on until the pool's kill.
    timeout_s = settings.sync_evaluate_timeout_s
    job = ParsedJob("evaluate", req, arrived_at=arrival(request), deadline_s=timeout_s)
    _, deadline = job_deadline(job, JobLimits.from_settings(settings))
    out = await run_sync(request, job, min(deadline, timeout_s))
    return Response(json.dumps(out, allow_nan=False).encode(), media_type="application/json")

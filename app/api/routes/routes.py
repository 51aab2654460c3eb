"""``POST /v1/routes/plan``: energy-optimal sorties, solved synchronously in a worker process.

The solve is CPU-heavy (OR-Tools), so it never runs on the event loop: it goes to the
service's ``plan`` worker pool with a hard deadline of the plan's own time limit plus a
grace period. Plans beyond the synchronous caps (deliveries, time limit) are a 422 that
points to ``POST /v1/jobs``.
"""

from __future__ import annotations

import json
import time
from typing import Annotated, Literal

from fastapi import APIRouter, Body, Query, Request
from fastapi.responses import Response

from app.api.body import StrictBodyRoute
from app.api.deps import ApiKey
from app.api.errors import ProblemException, http_problem, problem_responses
from app.api.limits import check_plan_size, check_sync_time_limit
from app.jobs.executors import JobLimits, job_deadline
from app.jobs.workers import NoCapacity, SolveTimeout, WorkerDied
from app.schemas.routes import EXAMPLE_REQUEST, PlanRequest, PlanResponse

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
    req: Annotated[PlanRequest, Body(openapi_examples=_EXAMPLES)],
    format: Annotated[
        Literal["json", "geojson"],
        Query(description="json: the plan response; geojson: the plan as a GeoJSON "
              "FeatureCollection (application/geo+json)."),
    ] = "json",
) -> Response:
    settings = request.app.state.settings
    check_plan_size(req, settings.sync_plan_max_deliveries, settings.max_matrix_size)
    check_sync_time_limit(req, settings.sync_plan_max_time_limit_s)
    pool = request.app.state.pools["plan"]
    payload = req.model_dump(mode="json", by_alias=True)
    # One deadline rule for synchronous plans, jobs and batch.
    limits = JobLimits.from_settings(settings)
    _, deadline = job_deadline({"kind": "plan", "request": payload}, limits)
    metrics = request.app.state.metrics
    start = time.perf_counter()
    try:
        out = await pool.run(
            ("call", "plan", payload, ("body",)),
            timeout=deadline,
            wait_for_slot=settings.sync_plan_queue_timeout_s,
        )
    except NoCapacity:
        metrics.solve.labels("plan-sync", "busy").observe(time.perf_counter() - start)
        raise ProblemException(
            http_problem(
                503,
                "every synchronous solver is busy; retry shortly or submit a job (POST /v1/jobs)",
            ),
            headers={"Retry-After": "1"},
        ) from None
    except SolveTimeout:
        metrics.solve.labels("plan-sync", "timeout").observe(time.perf_counter() - start)
        raise ProblemException(
            http_problem(
                504,
                f"the solve overran its deadline of {deadline:.1f} s and was stopped; "
                "submit it as a job (POST /v1/jobs)",
            )
        ) from None
    except WorkerDied as exc:
        raise ProblemException(http_problem(500, f"the solver process died: {exc}")) from None
    elapsed = time.perf_counter() - start
    if "problem" in out:
        metrics.solve.labels("plan-sync", "failed").observe(elapsed)
        raise ProblemException(out["problem"])
    metrics.solve.labels("plan-sync", "succeeded").observe(elapsed)
    if format == "geojson" or wants_geojson(request):
        from app.render.geojson import MEDIA_TYPE, plan_geojson

        doc = plan_geojson(req, PlanResponse.model_validate(out["ok"]))
        return Response(json.dumps(doc, allow_nan=False).encode(), media_type=MEDIA_TYPE)
    return Response(json.dumps(out["ok"], allow_nan=False).encode(), media_type="application/json")


# POST /v1/routes/evaluate (issue 10, H-cost): prices given sorties with the planner's cost
# model; no solve, so it runs in the threadpool, and bad input is the usual 422 problem.
from app.schemas.routes import EvaluateRequest  # noqa: E402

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
    "ids are a 422 naming `sorties.i.drone` / `sorties.i.stops.j`.",
    responses=problem_responses(401, 413, 415, 422),
)
async def evaluate(
    request: Request, req: Annotated[EvaluateRequest, Body(openapi_examples=_EVALUATE_EXAMPLES)]
) -> Response:
    from starlette.concurrency import run_in_threadpool

    from app.services import registry

    out = await run_in_threadpool(registry.get("evaluate").call, req)
    body = json.dumps(out.model_dump(mode="json", by_alias=True), allow_nan=False)
    return Response(body.encode(), media_type="application/json")

"""``/v1/jobs``: submit, read, list and cancel stored asynchronous solves.

Every job belongs to the API key that submitted it: another key gets 404 for it, does not
list it, cannot cancel it, and its Idempotency-Key never replays it. A submission is
checked in full before the 202 (schema, drone, payload, size, queue), so a job that is
stored can run.
"""

from __future__ import annotations

from typing import Annotated, Any

from fastapi import APIRouter, Body, Depends, Header, Path, Query
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from pydantic import BaseModel, Field, ValidationError

from app.api.body import StrictBodyRoute, prefixed_errors
from app.api.deps import ApiKey, JobSignalsDep, OwnerDep, SettingsDep, StoreDep, raw_body
from app.api.errors import ProblemException, http_problem, problem_responses
from app.api.limits import check_plan_size, queue_full, queue_limits
from app.jobs.parsed import ParsedJob
from app.jobs.store import IdempotencyConflict, JobIdConflict, JobRecord, QueueFull
from app.problems import problem, problem_for_exception
from app.schemas.jobs import JobEnvelope, JobStatus
from app.schemas.routes import EXAMPLE_REQUEST
from app.services import registry
from energy import get_drone, optimal_cruise
from energy.errors import InfeasibleError

router = APIRouter(
    prefix="/v1/jobs", tags=["jobs"], dependencies=[ApiKey], route_class=StrictBodyRoute
)



class JobAccepted(BaseModel):
    """What ``POST /v1/jobs`` answers: where to poll."""

    id: str = Field(description="Job id; poll GET /v1/jobs/{id}.")
    kind: str = Field(description="optimum, range, mission, curve or plan.")
    status: str = Field(description="Status at the time of the answer (usually `queued`).")


class JobSummary(BaseModel):
    """A job in a listing (no result body)."""

    id: str
    kind: str
    status: str
    created_at: Any = Field(description="When accepted (UTC, ISO 8601).")
    started_at: Any = Field(None, description="When last started (UTC).")
    finished_at: Any = Field(None, description="When it ended (UTC).")
    attempts: int = Field(0, description="Times a worker started it.")
    error: dict[str, Any] | None = Field(
        None, description="The RFC 9457 problem of a failed or cancelled job."
    )


class JobPage(BaseModel):
    """One page of jobs, newest first."""

    items: list[JobSummary]
    total: int = Field(description="Jobs matching the filter.")
    limit: int
    offset: int
    next: str | None = Field(None, description="URL of the next page, if any.")


_PREFIX = ("body", "request")


def _check_drones(req: BaseModel) -> None:
    """Raise what a worker would answer about the request's drones, before storing it.

    An unknown preset, a payload beyond the drone's limit, or a drone its rotors cannot
    lift; for a plan or an evaluate job every fleet entry, and the given sorties' drones and
    stop ids: the same checks the service functions start with (a preset's are cached, an
    inline drone's cost a few milliseconds, in the threadpool).
    """
    drone = getattr(req, "drone", None)
    if drone is not None and hasattr(req, "payload_kg"):
        optimal_cruise(get_drone(drone), req.payload_kg)  # type: ignore[attr-defined]
    if getattr(req, "fleet", None):
        from app.services.admission import check_admissible

        check_admissible(req)  # type: ignore[arg-type]


def _admit(kind: str, body: bytes, settings: Any) -> BaseModel:
    """The request of the envelope ``body`` validated as ``kind``'s model, once, from the
    bytes it came as; a 422 naming the field (under ``request``) unless the job can run as
    submitted."""
    case = registry.available().get(kind)
    if case is None:
        raise ProblemException(
            problem(
                422,
                "Kind unavailable",
                f"jobs of kind {kind!r} are not available on this server",
                "validation-error",
                errors=[{"loc": ["body", "kind"], "msg": "kind not available", "type": "kind"}],
            )
        )
    try:
        req = registry.parse_envelope(body)[2]
    except registry.InvalidJobRequest as exc:
        raise RequestValidationError(
            [{**e, "loc": ("body", *e["loc"])} for e in exc.errors]
        ) from None
    except ValidationError as exc:  # not reached: the envelope itself was parsed already
        raise RequestValidationError(prefixed_errors(exc, ("body",))) from None
    if kind == "plan":
        check_plan_size(req, settings.max_deliveries, settings.max_matrix_size, _PREFIX, sync=False)
    try:
        _check_drones(req)
    except (InfeasibleError, LookupError) as exc:
        body = problem_for_exception(exc, _PREFIX)
        if body is None:
            raise
        raise ProblemException(body) from None
    return req

_EXAMPLES = {
    "optimum": {
        "summary": "Optimum of the M100 with 0.5 kg",
        "value": {"kind": "optimum", "request": {"drone": "m100", "payload_kg": 0.5}},
    },
    "mission": {
        "summary": "Energy of an 8 km flight with 2 kg",
        "value": {
            "kind": "mission",
            "request": {"drone": "octo-16", "payload_kg": 2.0, "distance_m": 8000},
        },
    },
    "plan": {
        "summary": "Plan four deliveries around a Davis hub with two octocopters",
        "value": {"kind": "plan", "request": EXAMPLE_REQUEST},
    },
}


@router.post(
    "",
    status_code=202,
    response_model=JobAccepted,
    summary="Submit a job",
    description="Queue a solve: `kind` names the endpoint and `request` is that endpoint's "
    "body (validated now, so bad input is a 422 and nothing is stored). Answers 202 with a "
    "`Location` header to poll. The job is stored before the answer, so it survives a server "
    "crash. Send an `Idempotency-Key` header to make retries safe: the same key with the same "
    "body returns the first job; with a different body, a 422. A plan job's "
    "`solver.time_limit_s` is capped at DRONEROUTE_JOB_MAX_TIME_LIMIT_S (default 600 s).",
    responses={
        202: {
            "description": "Accepted; poll the Location.",
            "headers": {
                "Location": {"description": "URL of the job.", "schema": {"type": "string"}}
            },
        },
        **problem_responses(401, 408, 409, 413, 415, 422, 429, 503),
    },
)
def submit_job(
    store: StoreDep,
    settings: SettingsDep,
    owner: OwnerDep,
    signals: JobSignalsDep,
    envelope: Annotated[JobEnvelope, Body(openapi_examples=_EXAMPLES)],
    raw: Annotated[bytes, Depends(raw_body)],
    idempotency_key: Annotated[
        str | None,
        Header(
            alias="Idempotency-Key",
            max_length=255,
            description="Any unique string (e.g. a UUID); a retry with the same key and body "
            "returns the first job instead of queuing another.",
        ),
    ] = None,
) -> JSONResponse:
    req = _admit(envelope.kind, raw, settings)
    try:
        job, created = store.submit(
            envelope.kind,
            envelope.request,
            envelope.id,
            idempotency_key=idempotency_key,
            owner_key=owner,
            limits=queue_limits(settings),
        )
    except QueueFull as exc:
        raise queue_full(exc, settings) from None
    except IdempotencyConflict as exc:
        raise ProblemException(
            problem(
                422,
                "Idempotency key reused",
                f"Idempotency-Key {exc.key!r} was used for job {exc.job_id} with a different "
                "body; use a new key for a new job",
                "idempotency-conflict",
                errors=[
                    {
                        "loc": ["header", "Idempotency-Key"],
                        "msg": "key already used with a different body",
                        "type": "idempotency_conflict",
                    }
                ],
            )
        ) from None
    except JobIdConflict as exc:
        if exc.same_body:
            detail = (
                f"job {envelope.id!r} already exists with this same body, submitted under "
                f"another Idempotency-Key (or none); fetch it at /v1/jobs/{envelope.id}, or "
                "resend with its first key"
            )
        else:
            detail = f"a different job with id {envelope.id!r} already exists"
        raise ProblemException(http_problem(409, detail)) from None
    if created:
        # Validated once, here: the worker runs this model, not the stored JSON again.
        signals.hand_over(job.store_key, ParsedJob(envelope.kind, req, job.store_key))
        signals.wake()
    headers = {"Location": f"/v1/jobs/{job.id}"}
    if not created:
        headers["Idempotent-Replayed"] = "true"
    return JSONResponse(
        JobAccepted(id=job.id, kind=job.kind, status=job.status).model_dump(),
        status_code=202,
        headers=headers,
    )


@router.get(
    "",
    response_model=JobPage,
    summary="List jobs",
    description="Jobs newest first, optionally only those with one `status`; page with "
    "`limit` and `offset` (or follow `next`). Results are left out: GET the job for them.",
    responses=problem_responses(401, 422, 503),
)
def list_jobs(
    store: StoreDep,
    owner: OwnerDep,
    status: Annotated[JobStatus | None, Query(description="Only jobs in this status.")] = None,
    limit: Annotated[int, Query(ge=1, le=500, description="Page size.")] = 50,
    offset: Annotated[int, Query(ge=0, le=10**9, description="Jobs to skip.")] = 0,
) -> JobPage:
    items, total = store.list(status, limit, offset, owner_key=owner)
    nxt = None
    if offset + len(items) < total:
        q = f"limit={limit}&offset={offset + limit}" + (f"&status={status}" if status else "")
        nxt = f"/v1/jobs?{q}"
    return JobPage(
        items=[
            JobSummary(**i.model_dump(exclude={"result", "duration_s", "progress"}))
            for i in items
        ],
        total=total,
        limit=limit,
        offset=offset,
        next=nxt,
    )


JobId = Annotated[str, Path(max_length=128, description="Job id from POST /v1/jobs.")]


@router.get(
    "/{job_id}",
    response_model=JobRecord,
    summary="Get a job",
    description="Status (`queued`, `running`, `succeeded`, `failed`, `cancelled`), "
    "timestamps (UTC), and once finished the `result` (the body the matching endpoint "
    "answers) or the `error` (a problem document); while a plan runs, its `progress`. "
    "Finished jobs are kept for DRONEROUTE_JOB_RETENTION_S (default 7 days). Another API "
    "key's job is a 404.",
    responses=problem_responses(401, 404, 503),
)
def get_job(store: StoreDep, owner: OwnerDep, job_id: JobId) -> JobRecord:
    job = store.get(job_id, owner)
    if job is None:
        raise ProblemException(http_problem(404, f"no job {job_id!r}"))
    return job


@router.delete(
    "/{job_id}",
    response_model=JobRecord,
    summary="Cancel a job",
    description="Cancel a queued or running job; a running solve is stopped (its worker "
    "process is killed). Cancelling a cancelled job answers it again; a job that already "
    "succeeded or failed cannot be cancelled (409).",
    responses=problem_responses(401, 404, 409, 503),
)
def cancel_job(
    store: StoreDep, owner: OwnerDep, signals: JobSignalsDep, job_id: JobId
) -> JobRecord:
    job, before = store.cancel(job_id, owner)
    if job is None:
        raise ProblemException(http_problem(404, f"no job {job_id!r}"))
    if before in ("succeeded", "failed"):
        raise ProblemException(
            http_problem(
                409, f"job {job_id!r} already {before}; nothing to cancel", job_status=before
            )
        )
    if before == "running":
        signals.kill(job.store_key)
    return job

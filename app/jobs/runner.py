"""Run one job envelope: plain JSON (or a request validated where it came in) in, JSON out.

Only JSON-compatible dicts and validated request models (:class:`ParsedJob`, pickled)
cross this boundary, so the same function runs in a local worker process, a Dask worker
or inline (the command line, tests). Bad input never
raises: it comes back as ``{"status": "failed", "error": <problem>}``. What each kind
computes is looked up in :mod:`app.services.registry`; this module adds only the envelope
and the mapping of exceptions to RFC 9457 problems.
"""

from __future__ import annotations

import time
from typing import Any

from pydantic import ValidationError

from app.jobs.parsed import ParsedJob, RawJob, capped
from app.problems import errors_problem, problem, problem_for_exception, validation_problem
from app.schemas.jobs import JobEnvelope
from app.services import registry
from app.services.registry import Progress


def execute(
    kind: str, request: Any, progress: Progress | None = None, answer: str = "json",
    clock: dict[str, float] | None = None,
) -> dict[str, Any]:
    """Run ``request`` for ``kind`` (validated first unless it is the kind's model already);
    raises on bad input. ``answer="geojson"``: a plan's answer as GeoJSON, from its model.
    ``clock``: ``started_at`` / ``deadline_s`` for the kinds that take them (``_clock``)."""
    if answer == "geojson":
        from app.render.geojson import plan_geojson

        return plan_geojson(request, registry.get(kind).answer(request, progress, clock))
    return registry.run(kind, request, progress, clock)


def run_request(
    kind: str,
    request: Any,
    prefix: tuple[str, ...] = ("request",),
    progress: Progress | None = None,
    answer: str = "json",
    clock: dict[str, float] | None = None,
) -> tuple[dict[str, Any] | None, dict[str, Any] | None]:
    """Run one request; return ``(result, None)`` or ``(None, problem)``, never raise.

    Bad input becomes its RFC 9457 problem with ``errors[].loc`` under ``prefix``; anything
    else is a 500 problem that names the exception type but carries no traceback.
    """
    try:
        return execute(kind, request, progress, answer, clock), None
    except Exception as exc:  # one request's failure must never stop a batch or a worker
        known = problem_for_exception(exc, prefix)
        return None, known or problem(
            500,
            "Internal error",
            f"the job failed unexpectedly: {type(exc).__name__}",
            "internal-error",
        )


def run_job(
    envelope: Any,
    prefix: tuple[str, ...] = ("request",),
    progress: Progress | None = None,
) -> dict[str, Any]:
    """Run one envelope; return ``{id, kind, status, result | error, duration_s}``.

    ``envelope`` is a :class:`~app.jobs.executors.ParsedJob` (run as it is), a
    :class:`~app.jobs.parsed.RawJob` (JSON text, validated here from that text, once) or
    parsed JSON ``{id?, kind, request}`` (validated here, once). ``status`` is ``succeeded`` or
    ``failed``; a failure carries an RFC 9457 problem whose ``errors[].loc`` starts at
    ``prefix`` (``["request", "payload_kg"]``).
    """
    start = time.perf_counter()
    if isinstance(envelope, RawJob):
        out = {"id": envelope.id, "kind": envelope.kind or envelope.named_kind}
        try:
            envelope = _validated(envelope)
        except (ValidationError, registry.InvalidJobRequest) as exc:
            error = (errors_problem(exc.errors) if isinstance(exc, registry.InvalidJobRequest)
                     else validation_problem(exc, () if envelope.kind is None else prefix))
            out.update(status="failed", error=error, duration_s=time.perf_counter() - start)
            return out
    clock = None
    if isinstance(envelope, ParsedJob):
        out: dict[str, Any] = {"id": envelope.id, "kind": envelope.kind}
        kind, request, answer = envelope.kind, envelope.request, envelope.answer
        clock = _clock(envelope)
    else:
        out = {"id": envelope.get("id") if isinstance(envelope, dict) else None,
               "kind": envelope.get("kind") if isinstance(envelope, dict) else None}
        try:
            env = JobEnvelope.model_validate(envelope)
        except ValidationError as exc:
            out.update(status="failed", error=validation_problem(exc),
                       duration_s=time.perf_counter() - start)
            return out
        kind, request, answer = env.kind, env.request, "json"
    result, error = run_request(kind, request, prefix, progress, answer, clock)
    if error is None:
        out.update(status="succeeded", result=result)
    else:
        out.update(status="failed", error=error)
    out["duration_s"] = time.perf_counter() - start
    return out


def _clock(job: ParsedJob) -> dict[str, float] | None:
    """The budget's start in this process (``time.perf_counter()``) of a request that
    arrived elsewhere, and its deadline after arrival if it has one; None for a job that
    counts from its start here."""
    if job.arrived_at is None:
        return None
    # Imported only here: routing is heavy, and only a synchronous call carries an arrival.
    from routing.model.budget import perf_start

    clock = {"started_at": perf_start(job.arrived_at)}
    if job.deadline_s is not None:
        clock["deadline_s"] = float(job.deadline_s)
    return clock


def _validated(raw: RawJob) -> ParsedJob:
    """The job of ``raw``'s text, validated once from that text (its time limit capped).

    Raises ``ValidationError`` (a bad envelope, or a bad request of a known kind) or
    :class:`~app.services.registry.InvalidJobRequest` (an envelope's bad request).
    """
    if raw.kind is None:
        job_id, kind, request = registry.parse_envelope(raw.text)
        job = ParsedJob(kind, request, raw.id if raw.id is not None else job_id)
    else:
        job = ParsedJob(raw.kind, registry.parse_request(raw.kind, raw.text), raw.id)
    if raw.max_time_limit_s is not None:
        job = capped(job, raw.max_time_limit_s)[0]
    return job


def warm_up() -> None:
    """Import every available kind's modules now (routing, OR-Tools), not in a timed job.

    Also the bound's compiled kernels (numba): a first compile takes seconds, which a
    timed plan would otherwise pay.
    """
    registry.available()
    # CP-SAT is imported only where a timed schedule uses it (a one-plan command skips it);
    # a worker loads it now so that its first timed plan does not.
    import routing.time.cpsat  # noqa: F401
    from routing.kernels import compile_kernels

    compile_kernels()



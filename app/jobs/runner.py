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

from app.jobs.parsed import ParsedJob
from app.problems import problem, problem_for_exception, validation_problem
from app.schemas.jobs import JobEnvelope
from app.services import registry
from app.services.registry import Progress


def execute(
    kind: str, request: Any, progress: Progress | None = None, answer: str = "json"
) -> dict[str, Any]:
    """Run ``request`` for ``kind`` (validated first unless it is the kind's model already);
    raises on bad input. ``answer="geojson"``: a plan's answer as GeoJSON, from its model."""
    if answer == "geojson":
        from app.render.geojson import plan_geojson

        return plan_geojson(request, registry.get(kind).answer(request, progress))
    return registry.run(kind, request, progress)


def run_request(
    kind: str,
    request: Any,
    prefix: tuple[str, ...] = ("request",),
    progress: Progress | None = None,
    answer: str = "json",
) -> tuple[dict[str, Any] | None, dict[str, Any] | None]:
    """Run one request; return ``(result, None)`` or ``(None, problem)``, never raise.

    Bad input becomes its RFC 9457 problem with ``errors[].loc`` under ``prefix``; anything
    else is a 500 problem that names the exception type but carries no traceback.
    """
    try:
        return execute(kind, request, progress, answer), None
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

    ``envelope`` is a :class:`~app.jobs.executors.ParsedJob` (run as it is) or parsed JSON
    ``{id?, kind, request}`` (validated here, once). ``status`` is ``succeeded`` or
    ``failed``; a failure carries an RFC 9457 problem whose ``errors[].loc`` starts at
    ``prefix`` (``["request", "payload_kg"]``).
    """
    start = time.perf_counter()
    if isinstance(envelope, ParsedJob):
        out: dict[str, Any] = {"id": envelope.id, "kind": envelope.kind}
        kind, request, answer = envelope.kind, envelope.request, envelope.answer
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
    result, error = run_request(kind, request, prefix, progress, answer)
    if error is None:
        out.update(status="succeeded", result=result)
    else:
        out.update(status="failed", error=error)
    out["duration_s"] = time.perf_counter() - start
    return out


def warm_up() -> None:
    """Import every available kind's modules now (routing, OR-Tools), not in a timed job.

    Also the bound's compiled kernels (numba): a first compile takes seconds, which a
    timed plan would otherwise pay.
    """
    registry.available()
    # CP-SAT is imported only where a timed schedule uses it (a one-plan command skips it);
    # a worker loads it now so that its first timed plan does not.
    import routing.time.cpsat  # noqa: F401
    from routing.bounds.colgen import compile_kernels
    from routing.exact.columns import compile_kernels as compile_subset_dp

    compile_kernels()
    compile_subset_dp()



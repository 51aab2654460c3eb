"""Run one job envelope: plain JSON in, plain JSON out.

Nothing but JSON-compatible dicts crosses this boundary, so the same function runs in a
local worker process, a Dask worker or inline (the command line, tests). Bad input never
raises: it comes back as ``{"status": "failed", "error": <problem>}``. What each kind
computes is looked up in :mod:`app.services.registry`; this module adds only the envelope
and the mapping of exceptions to RFC 9457 problems.
"""

from __future__ import annotations

import time
from typing import Any

from pydantic import ValidationError

from app.problems import problem, problem_for_exception, validation_problem
from app.schemas.jobs import JobEnvelope
from app.services import registry
from app.services.registry import Progress


def execute(kind: str, request: Any, progress: Progress | None = None) -> dict[str, Any]:
    """Validate ``request`` for ``kind`` and run it; raises on bad input."""
    return registry.run(kind, request, progress)


def run_request(
    kind: str,
    request: Any,
    prefix: tuple[str, ...] = ("request",),
    progress: Progress | None = None,
) -> tuple[dict[str, Any] | None, dict[str, Any] | None]:
    """Run one request; return ``(result, None)`` or ``(None, problem)``, never raise.

    Bad input becomes its RFC 9457 problem with ``errors[].loc`` under ``prefix``; anything
    else is a 500 problem that names the exception type but carries no traceback.
    """
    try:
        return execute(kind, request, progress), None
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

    ``status`` is ``succeeded`` or ``failed``; a failure carries an RFC 9457 problem whose
    ``errors[].loc`` starts at ``prefix`` (``["request", "payload_kg"]``).
    """
    start = time.perf_counter()
    job_id = envelope.get("id") if isinstance(envelope, dict) else None
    kind = envelope.get("kind") if isinstance(envelope, dict) else None
    out: dict[str, Any] = {"id": job_id, "kind": kind}
    try:
        env = JobEnvelope.model_validate(envelope)
    except ValidationError as exc:
        out.update(status="failed", error=validation_problem(exc))
    else:
        result, error = run_request(env.kind, env.request, prefix, progress)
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
    from routing.bounds.colgen import compile_kernels

    compile_kernels()



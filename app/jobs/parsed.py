"""A request validated where it came in, on its way to a worker (no second parse there)."""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any, Literal


@dataclass(frozen=True)
class ParsedJob:
    """A job whose request was validated once, where it came in, and is run as it is.

    The synchronous endpoints and the job dispatcher (for a job submitted to this server)
    send this instead of an envelope of parsed JSON: the request model goes to the worker
    pickled (unpickling a pydantic model runs no validator, and keeps lists and tuples as
    they were validated, so JSON-mode strictness holds), and the worker runs it without
    validating it again. An envelope of parsed JSON is validated in the worker, once.

    Attributes
    ----------
    kind
        The job kind (``plan``, ``evaluate``, ``optimum``, ...).
    request
        The validated request model of ``kind``.
    id
        The job's id, if it has one.
    answer
        ``json`` (the response as a JSON dict) or ``geojson`` (a plan as a GeoJSON
        FeatureCollection, built in the worker from the response model).
    arrived_at
        ``time.monotonic()`` value of the request's arrival at the service's edge (a
        synchronous call): its budget counts from there, not from the hand-over to the
        worker (``routing.model.budget.perf_start``). None: from when the worker starts.
    deadline_s
        Seconds after ``arrived_at`` by which the answer must be ready, for a kind whose
        request carries no limit of its own (a synchronous evaluate); None: no such limit.
    """

    kind: str
    request: Any
    id: str | None = None
    answer: Literal["json", "geojson"] = "json"
    arrived_at: float | None = None
    deadline_s: float | None = None


@dataclass(frozen=True)
class RawJob:
    """A job as the JSON text it arrived as, validated once, in the worker, from that text.

    A batch line (the whole envelope) or a stored job (its request's text, read from the
    store as text) goes to the worker like this: the worker validates the text in JSON
    mode, in one pass, and never turns a dict back into JSON to validate it.

    Attributes
    ----------
    text
        A whole envelope ``{"id"?, "kind", "request"}`` (``kind`` None) or the request of
        ``kind``.
    kind
        The kind of a request's text; None for a whole envelope.
    id
        The job's id (a batch line without one gets its derived id).
    max_time_limit_s
        The cap on a plan's ``solver.time_limit_s`` (:func:`capped`), if any.
    named_kind
        The ``kind`` a whole envelope names, as read (reported if it fails to validate).
    """

    text: str
    kind: str | None = None
    id: str | None = None
    max_time_limit_s: float | None = None
    named_kind: Any = None


def capped(job: ParsedJob, max_time_limit_s: float) -> tuple[ParsedJob, float | None]:
    """``job`` with its plan's ``solver.time_limit_s`` at most ``max_time_limit_s``, and that
    limit (None for a job without a solver)."""
    solver = getattr(job.request, "solver", None)
    if job.kind not in ("plan", "evaluate") or solver is None:
        return job, None
    limit = min(float(solver.time_limit_s), max_time_limit_s)
    if limit != solver.time_limit_s:
        request = job.request.model_copy(
            update={"solver": solver.model_copy(update={"time_limit_s": limit})}
        )
        job = replace(job, request=request)
    return job, limit

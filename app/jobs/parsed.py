"""A request validated where it came in, on its way to a worker (no second parse there)."""

from __future__ import annotations

from dataclasses import dataclass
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
    """

    kind: str
    request: Any
    id: str | None = None
    answer: Literal["json", "geojson"] = "json"

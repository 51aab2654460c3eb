"""Dependencies shared by the routers: what the app holds, typed, and the API-key check.

Handlers take what they need as typed parameters (``settings: SettingsDep``, ``store:
StoreDep``, ...) and never read ``request.app.state`` themselves: the app's state is read
here, in one place, and a handler's signature says what it uses.
"""

from __future__ import annotations

import hmac
from typing import Annotated, TypeVar

from fastapi import Depends, Request, Security
from fastapi.exceptions import RequestValidationError
from fastapi.security import APIKeyHeader
from pydantic import BaseModel

from app.api.body import parse_body
from app.api.errors import ProblemException, http_problem
from app.api.limits import FairShare
from app.jobs.parsed import ParsedJob
from app.jobs.store import JobStore, key_hash
from app.jobs.workers import Dispatcher, WorkerPool
from app.settings import Settings
from app.telemetry.metrics import Metrics

M = TypeVar("M", bound=BaseModel)

# Where the middleware leaves the caller's key hash (the owner of the jobs it submits).
OWNER_SCOPE_KEY = "droneroute.owner"
# The request's arrival at the service's edge, a time.monotonic() value (one clock for every
# process of the host): a synchronous solve's budget counts from it (set by the middleware).
ARRIVED_SCOPE_KEY = "droneroute.arrived_at"

_api_key_header = APIKeyHeader(
    name="X-API-Key",
    auto_error=False,
    description="Required on every /v1 route when the server sets DRONEROUTE_API_KEYS.",
)


def get_settings(request: Request) -> Settings:
    """The settings the app was created with."""
    return request.app.state.settings


def get_store(request: Request) -> JobStore:
    """The job repository of this app."""
    return request.app.state.store


def get_metrics(request: Request) -> Metrics:
    """The app's Prometheus metrics."""
    return request.app.state.metrics


def get_pools(request: Request) -> dict[str, WorkerPool]:
    """The app's worker pools by name (``plan``; ``jobs`` unless jobs run on Dask)."""
    return request.app.state.pools


def get_sync_share(request: Request) -> FairShare:
    """The per-key queues in front of the plan pool."""
    return request.app.state.sync_share


def get_dispatcher(request: Request) -> Dispatcher | None:
    """The job dispatcher of this process (None on an API-only replica)."""
    return request.app.state.dispatcher


class JobSignals:
    """Signals to this process's job dispatcher, from any thread (no-ops without one).

    The dispatcher lives on the event loop; sync endpoints run in the threadpool, so each
    signal is handed to the loop.
    """

    def __init__(self, request: Request) -> None:
        self._dispatcher = get_dispatcher(request)
        self._loop = getattr(request.app.state, "loop", None)

    def wake(self) -> None:
        """A job was queued: claim it now rather than at the next poll."""
        if self._dispatcher is not None:
            self._loop.call_soon_threadsafe(self._dispatcher.wake)

    def hand_over(self, store_key: str, job: ParsedJob) -> None:
        """The job's request as validated here: the dispatcher runs it without a new parse."""
        if self._dispatcher is not None:
            self._loop.call_soon_threadsafe(self._dispatcher.hand_over, store_key, job)

    def kill(self, store_key: str) -> None:
        """A running job was cancelled: stop its worker."""
        if self._dispatcher is not None:
            self._loop.call_soon_threadsafe(self._dispatcher.kill, store_key)


def key_problem(keys: list[bytes], given: bytes | None) -> dict | None:
    """None when ``given`` is one of ``keys`` (or no key is required), else the 401 body.

    The one API-key check: the service middleware runs it before reading any body, and
    :func:`require_api_key` reuses its outcome. Every key is compared in constant time, so
    timing does not reveal a prefix.
    """
    if not keys:
        return None
    ok = False
    for k in keys:
        ok |= hmac.compare_digest(given or b"", k)
    if ok:
        return None
    detail = "X-API-Key is not a valid key" if given else "missing X-API-Key header"
    return http_problem(401, detail)


UNAUTHORIZED_HEADERS = {"WWW-Authenticate": 'APIKey header="X-API-Key"'}


def require_api_key(
    request: Request, key: Annotated[str | None, Security(_api_key_header)] = None
) -> str:
    """The caller's owner tag (key hash); 401 unless ``X-API-Key`` is a valid key.

    The middleware has normally checked already (and left the hash in the scope); the
    check runs here only for a request that did not pass through it.
    """
    owner = request.scope.get(OWNER_SCOPE_KEY)
    if owner is not None:
        return owner
    keys: list[bytes] = request.app.state.api_keys
    given = key.encode() if key else None
    body = key_problem(keys, given)
    if body is not None:
        raise ProblemException(body, headers=UNAUTHORIZED_HEADERS)
    owner = key_hash(given) if keys else ""
    request.scope[OWNER_SCOPE_KEY] = owner
    return owner


SettingsDep = Annotated[Settings, Depends(get_settings)]
StoreDep = Annotated[JobStore, Depends(get_store)]
MetricsDep = Annotated[Metrics, Depends(get_metrics)]
PoolsDep = Annotated[dict[str, WorkerPool], Depends(get_pools)]
DispatcherDep = Annotated[Dispatcher | None, Depends(get_dispatcher)]
JobSignalsDep = Annotated[JobSignals, Depends(JobSignals)]
ApiKey = Depends(require_api_key)
OwnerDep = Annotated[str, Depends(require_api_key)]


async def strict_body(request: Request, model: type[M]) -> M:
    """The JSON body as ``model``, strictly (see :func:`app.api.body.parse_body`).

    Routes of a :class:`app.api.body.StrictBodyRoute` router receive their body parsed
    already; this is for a route that reads its body itself.
    """
    return await parse_body(request, model)


async def raw_body(request: Request) -> bytes:
    """The request body's bytes, as read (a route validating part of it from them)."""
    return await request.body()


def reject_unknown_query(request: Request) -> None:
    """422 naming any query parameter the route does not declare.

    A misspelt parameter (``?limt=5``, ``?fromat=geojson``) would otherwise be ignored
    silently and the caller would get an answer to a question it did not ask. Every router
    of the app carries this dependency.
    """
    route = request.scope.get("route")
    dependant = getattr(route, "dependant", None)
    if dependant is None or not request.query_params:
        return
    known: set[str] = set()
    todo = [dependant]
    while todo:  # the route's own query parameters and those of its dependencies
        d = todo.pop()
        known.update(p.alias for p in d.query_params)
        todo.extend(d.dependencies)
    unknown = [k for k in request.query_params if k not in known]
    if unknown:
        allowed = ", ".join(sorted(known)) or "none"
        raise RequestValidationError([
            {"type": "extra_forbidden", "loc": ("query", k), "input": request.query_params[k],
             "msg": f"unknown query parameter {k!r}; this operation takes: {allowed}"}
            for k in unknown
        ])

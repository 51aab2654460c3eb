"""One pure-ASGI middleware: request id, API key, body limits, media type, metrics, log.

Pure ASGI (not ``BaseHTTPMiddleware``) because it sits on every request of a service that
must answer a thousand requests a second on two cores. The order matters: the API key is
checked first (a 401 reads no body), then the body is read within the limits of
:mod:`app.api.limits` (413, 408), then the hot preset energy requests are answered
directly, and everything else goes to the routes.
"""

from __future__ import annotations

import json
import logging
import os
import re
import time
from collections.abc import Callable
from typing import Any

from app.api.deps import ARRIVED_SCOPE_KEY, OWNER_SCOPE_KEY, UNAUTHORIZED_HEADERS, key_problem
from app.api.errors import http_problem, internal_problem
from app.api.limits import BodyReadWatchdog, ClientGone, read_body
from app.jobs.store import key_hash
from app.problems import PROBLEM_MEDIA_TYPE
from app.telemetry.logs import request_id_var
from app.telemetry.metrics import Metrics

access_log = logging.getLogger("droneroute.access")

_BODY_METHODS = frozenset({"POST", "PUT", "PATCH"})
_RID = re.compile(r"^[A-Za-z0-9._:-]{1,128}$")
_HEADERS = frozenset({b"content-length", b"content-type", b"x-request-id", b"x-api-key"})
# Paths that need the API key when DRONEROUTE_API_KEYS is set (health and docs stay open).
_PROTECTED_PREFIX = "/v1/"
_UNAUTHORIZED_HEADERS = [(k.lower().encode(), v.encode()) for k, v in UNAUTHORIZED_HEADERS.items()]
_JSON_CONTENT_TYPE = (b"content-type", b"application/json")


def _is_json(content_type: str) -> bool:
    media = content_type.split(";", 1)[0].strip().lower()
    return media == "application/json" or (
        media.startswith("application/") and media.endswith("+json")
    )


class ServiceMiddleware:
    """Wrap the app: API key (401), body limits (413, 408), JSON bodies (415); measure, log.

    Parameters
    ----------
    app
        The ASGI app.
    metrics
        Where request counts and latencies go.
    max_body_bytes, body_read_timeout_s
        Largest body (bytes) and longest time to receive it (s).
    access_log_enabled
        Log one JSON line per request.
    fast
        ``fast(path, body) -> bytes | None``: the 200 body of a hot request, or None.
    api_keys
        Valid keys; empty: no authentication.
    """

    def __init__(
        self,
        app: Any,
        *,
        metrics: Metrics,
        max_body_bytes: int,
        body_read_timeout_s: float = 10.0,
        access_log_enabled: bool = True,
        fast: Callable[[str, bytes], bytes | None] | None = None,
        api_keys: list[bytes] | None = None,
    ) -> None:
        self.app = app
        self.fast = fast
        self.api_keys = api_keys or []
        self.metrics = metrics
        self.max_body = max_body_bytes
        self.body_timeout_s = body_read_timeout_s
        self.body_watchdog = BodyReadWatchdog(body_read_timeout_s)
        self.log_enabled = access_log_enabled
        # The labelled metric children by (method, route template, status): prometheus's
        # labels() takes a lock and builds a key on every call, a few microseconds of each
        # hot request. Bounded: methods are the parser's, templates the app's routes.
        self._series: dict[tuple[str, str, int], tuple[Any, Any]] = {}

    async def __call__(self, scope: dict, receive: Any, send: Any) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        start = time.perf_counter()
        # Before the body is read or parsed: a synchronous solve's limit is the request's.
        scope[ARRIVED_SCOPE_KEY] = time.monotonic()
        headers = {}
        for k, v in scope["headers"]:
            if k in _HEADERS:
                headers[k] = v.decode("latin-1")
        rid = headers.get(b"x-request-id", "")
        if not _RID.match(rid):
            # 32 random hex digits, like uuid4().hex without building a UUID object.
            rid = os.urandom(16).hex()
        scope["request_id"] = rid
        token = request_id_var.set(rid)
        status_holder = [500]
        started = [False]
        fast_route: list[str | None] = [None]
        rid_header = (b"x-request-id", rid.encode())

        async def send_wrapper(message: dict) -> None:
            if message["type"] == "http.response.start":
                status_holder[0] = message["status"]
                started[0] = True
                message["headers"] = [*message.get("headers", []), rid_header]
            await send(message)

        try:
            method = scope["method"]
            early = None
            extra: list[tuple[bytes, bytes]] = []
            body = b""
            if scope["path"].startswith(_PROTECTED_PREFIX):
                # The key before the body: an unauthenticated client costs no body read.
                given = headers.get(b"x-api-key")
                given_b = given.encode("latin-1") if given is not None else None
                early = key_problem(self.api_keys, given_b)
                if early is not None:
                    extra = _UNAUTHORIZED_HEADERS
                else:
                    # The caller's owner tag; hashed only for requests the routes answer.
                    scope[OWNER_SCOPE_KEY] = given_b if self.api_keys else b""
            if early is None and method in _BODY_METHODS:
                early, receive, body = await self._check_body(headers, receive)
            if early is not None:
                await self._send_problem(send_wrapper, early, extra)
            elif (
                method == "POST"
                and self.fast is not None
                and (answer := self.fast(scope["path"], body)) is not None
            ):
                fast_route[0] = scope["path"]
                await self._send_json(send_wrapper, answer)
            else:
                owner = scope.get(OWNER_SCOPE_KEY)
                if isinstance(owner, bytes):
                    scope[OWNER_SCOPE_KEY] = key_hash(owner)
                try:
                    await self.app(scope, receive, send_wrapper)
                except Exception as exc:
                    # Answer here rather than in Starlette's outermost handler, so the 500
                    # carries the request id and is counted; the traceback goes to the log.
                    if started[0]:
                        raise
                    access_log.error(
                        "unhandled %s on %s", type(exc).__name__, scope["path"], exc_info=exc
                    )
                    await self._send_problem(send_wrapper, internal_problem(rid))
        finally:
            request_id_var.reset(token)
            self._account(scope, rid, fast_route[0], status_holder[0], start)

    def _account(
        self, scope: dict, rid: str, fast_route: str | None, status: int, start: float
    ) -> None:
        """Count the request (by route template and status), time it, and log it."""
        elapsed = time.perf_counter() - start
        route = scope.get("route")
        template = fast_route or getattr(route, "path", None) or "unmatched"
        method = scope["method"]
        series = self._series.get((method, template, status))
        if series is None:
            series = self._series[(method, template, status)] = (
                self.metrics.requests.labels(method, template, str(status)),
                self.metrics.latency.labels(method, template),
            )
        series[0].inc()
        series[1].observe(elapsed)
        # The record's fields are built only when the line is written (the level check is
        # what logger.info does first anyway).
        if self.log_enabled and access_log.isEnabledFor(logging.INFO):
            access_log.info(
                "request",
                extra={
                    "request_id": rid,
                    "method": scope["method"],
                    "path": scope["path"],
                    "route": template,
                    "status": status,
                    "duration_ms": round(elapsed * 1000, 3),
                },
            )

    async def _check_body(self, headers: dict, receive: Any) -> tuple[dict | None, Any, bytes]:
        """Read the whole body (within the limits) up front; return an early problem or replay."""
        length = headers.get(b"content-length")
        declared = None
        if length is not None:
            try:
                declared = int(length)
            except ValueError:
                return http_problem(400, "Content-Length is not an integer"), receive, b""
        try:
            early, body = await read_body(
                receive, declared, self.max_body, self.body_timeout_s, self.body_watchdog
            )
        except ClientGone:
            # Client went away: hand the disconnect on, nothing to answer.
            async def gone() -> dict:
                return {"type": "http.disconnect"}

            return None, gone, b""
        if early is not None:
            return early, receive, b""
        ctype = headers.get(b"content-type")
        if body and ctype is not None and not _is_json(ctype):
            return (
                http_problem(
                    415,
                    f"request bodies must be application/json, not {ctype.split(';')[0]!r}",
                ),
                receive,
                b"",
            )
        sent = False

        async def replay() -> dict:
            nonlocal sent
            if not sent:
                sent = True
                return {"type": "http.request", "body": body, "more_body": False}
            return await receive()

        return None, replay, body

    @staticmethod
    async def _send_json(send: Any, payload: bytes) -> None:
        await send(
            {
                "type": "http.response.start",
                "status": 200,
                "headers": [(b"content-length", b"%d" % len(payload)), _JSON_CONTENT_TYPE],
            }
        )
        await send({"type": "http.response.body", "body": payload})

    @staticmethod
    async def _send_problem(
        send: Any, body: dict, extra: list[tuple[bytes, bytes]] | None = None
    ) -> None:
        payload = json.dumps(body).encode()
        await send(
            {
                "type": "http.response.start",
                "status": body["status"],
                "headers": [
                    (b"content-type", PROBLEM_MEDIA_TYPE.encode()),
                    (b"content-length", str(len(payload)).encode()),
                    # The body may be unread (or half-sent): end the connection.
                    (b"connection", b"close"),
                    *(extra or ()),
                ],
            }
        )
        await send({"type": "http.response.body", "body": payload})

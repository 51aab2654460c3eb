"""uvicorn's HTTP/1.1 protocol with the limits the service needs before any ASGI code runs.

``droneroute serve`` runs uvicorn with :class:`LimitedHttpProtocol` (a subclass of its
httptools protocol), which adds:

* a **header size cap** (``MAX_HEADER_BYTES``): a request line and headers larger than this
  are answered ``431`` and the connection is closed, as soon as the bytes received while
  reading headers pass the cap (a 200 MB header is never buffered whole);
* a **header read timeout** (``HEADER_READ_TIMEOUT_S``): a connection that has not sent a
  complete request head within it (from its opening, or from the first byte of its next
  request) is answered ``408`` and closed, so half-sent requests cannot pile up. One sweep
  per event loop checks them (no timer per request), to within a tenth of the timeout;
* a **connection cap** (``MAX_CONNECTIONS``, by default below the process's file-descriptor
  limit): a connection beyond it first evicts the oldest connection that has been sending
  its head for over a second (``408``), else it is answered ``503`` with ``Retry-After``
  and closed, rather than left to fail the accept loop;
* RFC 9457 problem bodies (``application/problem+json``) for all of these and for malformed
  requests (a bad ``Content-Length``, a broken request line), where uvicorn answers a
  plain-text 400;
* one write per small answer (:class:`_HeadWithBody`): the response head goes out with the
  body's first part instead of in a system call (and often a TCP segment) of its own.
"""

from __future__ import annotations

import asyncio
import itertools
import json
import resource
from typing import Any, ClassVar

from uvicorn.protocols.http.httptools_impl import HttpToolsProtocol

# File descriptors kept back from the connection cap: the database, worker pipes, logs.
FD_RESERVE = 128
# A connection still sending its head after this long may be evicted for a newcomer (s).
EVICT_AFTER_S = 1.0


def default_max_connections() -> int:
    """The connection cap when none is set: the soft descriptor limit less a reserve."""
    soft, _hard = resource.getrlimit(resource.RLIMIT_NOFILE)
    if soft == resource.RLIM_INFINITY:
        soft = 65536
    return max(16, min(soft - FD_RESERVE, 8192))


def _problem_bytes(status: int, title: str, detail: str, kind: str,
                   headers: tuple[tuple[str, str], ...] = ()) -> bytes:
    from app.problems import PROBLEM_MEDIA_TYPE, problem

    body = json.dumps(problem(status, title, detail, kind), allow_nan=False).encode()
    head = [f"HTTP/1.1 {status} {title}", f"content-type: {PROBLEM_MEDIA_TYPE}",
            f"content-length: {len(body)}", "connection: close"]
    head += [f"{k}: {v}" for k, v in headers]
    return ("\r\n".join(head) + "\r\n\r\n").encode("latin-1") + body


class _HeadWithBody:
    """A response's view of the connection's transport: its head is sent with its body.

    uvicorn writes a response's status line and headers, then its body: two ``send()``
    system calls per answer, a good part of a microsecond-scale energy request. This holds
    the head (the first write that is not a ``100 Continue``) and sends it in one write with
    the next one, the body's first part. A response to ``HEAD`` writes no body, so its head
    is not held; ``close()`` sends anything held first. Holds no reference to the request
    cycle (no reference loop for the collector).
    """

    __slots__ = ("_head_sent", "_held", "_no_body", "_transport")

    def __init__(self, transport: asyncio.Transport, method: str) -> None:
        self._transport = transport
        self._no_body = method == "HEAD"
        self._head_sent = False
        self._held = b""

    def write(self, data: bytes) -> None:
        """Hold the head; send it with the next write."""
        if not self._head_sent and not data.startswith(b"HTTP/1.1 100 "):
            self._head_sent = True
            if not self._no_body:
                self._held = data
                return
        elif self._held:
            data, self._held = self._held + data, b""
        self._transport.write(data)

    def close(self) -> None:
        """Send what is held, then close the connection."""
        if self._held:
            self._transport.write(self._held)
            self._held = b""
        self._transport.close()

    def is_closing(self) -> bool:
        """Whether the connection is closing."""
        return self._transport.is_closing()

    def __getattr__(self, name: str) -> Any:
        return getattr(self._transport, name)


class _HeadersTooLarge(Exception):
    """Raised from a parser callback: the request head is over the cap."""


class _HeadSweep:
    """Connections of one event loop that are sending a request head, with their deadlines.

    Registering and unregistering cost a dict insert and delete; one task wakes every tick
    and answers 408 to the connections past their deadline.
    """

    def __init__(self, loop: asyncio.AbstractEventLoop, timeout_s: float) -> None:
        self.loop = loop
        self.timeout_s = timeout_s
        self.tick_s = max(0.01, min(1.0, timeout_s / 10.0))
        self.reading: dict[LimitedHttpProtocol, float] = {}
        self.task: asyncio.Task | None = None

    def begin(self, proto: LimitedHttpProtocol) -> None:
        if proto not in self.reading:
            self.reading[proto] = self.loop.time()
            if self.task is None or self.task.done():
                self.task = self.loop.create_task(self._sweep())

    def end(self, proto: LimitedHttpProtocol) -> None:
        self.reading.pop(proto, None)

    def oldest(self, older_than_s: float) -> LimitedHttpProtocol | None:
        """The connection sending its head the longest, if that is over ``older_than_s``."""
        for proto, since in self.reading.items():  # insertion order: the oldest first
            return proto if self.loop.time() - since > older_than_s else None
        return None

    async def _sweep(self) -> None:
        while self.reading:
            await asyncio.sleep(self.tick_s)
            cutoff = self.loop.time() - self.timeout_s
            for proto, since in list(self.reading.items()):
                if since > cutoff:
                    break  # the rest started later
                proto.reject(
                    408, "Request Timeout",
                    f"the request line and headers did not arrive within {self.timeout_s:g} s "
                    "(DRONEROUTE_HEADER_READ_TIMEOUT_S)", "request-timeout",
                )


class LimitedHttpProtocol(HttpToolsProtocol):
    """uvicorn's httptools protocol with a header size cap, a header timeout, a connection
    cap and problem-document answers (see the module docstring). Configure it once per
    process with :meth:`configure` before uvicorn starts."""

    max_header_bytes: int = 65536
    header_timeout_s: float = 10.0
    max_connections: int = 1000
    _sweeps: ClassVar[dict[asyncio.AbstractEventLoop, _HeadSweep]] = {}

    @classmethod
    def configure(cls, max_header_bytes: int, header_timeout_s: float,
                  max_connections: int | None) -> None:
        """Set the limits (from :class:`app.settings.Settings`)."""
        cls.max_header_bytes = max_header_bytes
        cls.header_timeout_s = header_timeout_s
        cls.max_connections = max_connections or default_max_connections()

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self._head_bytes = 0
        self._reject_with: tuple[int, str, str, str] | None = None
        sweep = self._sweeps.get(self.loop)
        if sweep is None or sweep.timeout_s != self.header_timeout_s:
            sweep = self._sweeps[self.loop] = _HeadSweep(self.loop, self.header_timeout_s)
        self._sweep = sweep

    # -- connection -----------------------------------------------------------------------

    def connection_made(self, transport: asyncio.Transport) -> None:  # type: ignore[override]
        super().connection_made(transport)
        if len(self.connections) > self.max_connections:
            victim = self._sweep.oldest(min(EVICT_AFTER_S, self.header_timeout_s / 2))
            if victim is None:
                self.reject(
                    503, "Service Unavailable",
                    f"the server holds its limit of {self.max_connections} connections "
                    "(DRONEROUTE_MAX_CONNECTIONS); retry shortly", "unavailable",
                    (("retry-after", "1"),),
                )
                return
            victim.reject(
                408, "Request Timeout",
                "the request head was still arriving when the server needed the connection "
                "for another client", "request-timeout",
            )
        self._sweep.begin(self)

    def connection_lost(self, exc: Exception | None) -> None:
        self._sweep.end(self)
        super().connection_lost(exc)

    def reject(self, status: int, title: str, detail: str, kind: str,
               headers: tuple[tuple[str, str], ...] = ()) -> None:
        """Answer a problem and close the connection (nothing of the request runs)."""
        self._sweep.end(self)
        if self.transport is None or self.transport.is_closing():
            return
        if self.cycle is not None and not self.cycle.response_complete:
            # A response is under way on this connection: just end it.
            self.transport.close()
            return
        self.transport.write(_problem_bytes(status, title, detail, kind, headers))
        self.transport.close()

    # -- parsing --------------------------------------------------------------------------

    def data_received(self, data: bytes) -> None:
        reading = self in self._sweep.reading
        if reading:
            self._head_bytes += len(data)
        super().data_received(data)
        if (
            self in self._sweep.reading
            and self._head_bytes > self.max_header_bytes
            and not self.transport.is_closing()
        ):
            self._reject_head_too_large()

    def _reject_head_too_large(self) -> None:
        self.reject(
            431, "Request Header Fields Too Large",
            f"the request line and headers exceed {self.max_header_bytes} bytes "
            "(DRONEROUTE_MAX_HEADER_BYTES)", "header-too-large",
        )

    def send_400_response(self, msg: str) -> None:
        if self._reject_with is not None:
            self.reject(*self._reject_with)
            return
        self.reject(
            400, "Bad Request",
            "the request is not valid HTTP/1.1 (request line, header syntax, Content-Length "
            "or chunked framing)", "bad-request",
        )

    def on_message_begin(self) -> None:
        super().on_message_begin()
        self._sweep.begin(self)

    def on_headers_complete(self) -> None:
        self._sweep.end(self)
        # Each header line is name, ": ", value, CRLF; summed without a Python-level loop.
        size = (len(self.url) + 4 * len(self.headers)
                + sum(map(len, itertools.chain.from_iterable(self.headers))))
        self._head_bytes = 0
        if size > self.max_header_bytes:
            self._reject_with = (
                431, "Request Header Fields Too Large",
                f"the request line and headers are {size} bytes, more than "
                f"{self.max_header_bytes} (DRONEROUTE_MAX_HEADER_BYTES)", "header-too-large",
            )
            raise _HeadersTooLarge()
        super().on_headers_complete()
        cycle = self.cycle
        if cycle is not None and cycle.transport is self.transport:  # a new request's cycle
            cycle.transport = _HeadWithBody(self.transport, self.scope["method"])

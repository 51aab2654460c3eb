"""The service's limits policy, in one place: body size and read time, problem size, queues.

Every number comes from :class:`app.settings.Settings` (documented in ``docs/service.md``):

* request bodies: at most ``max_body_bytes`` (413), sent within ``body_read_timeout_s``
  (408, and the connection is closed), so slow or endless uploads cannot pile up;
* plans: at most ``sync_plan_max_deliveries`` deliveries and ``sync_plan_max_time_limit_s``
  synchronously, ``max_deliveries`` as a job, a ``distance_matrix_m`` side of at most
  ``max_matrix_size`` (422 naming the field; the schema's absolute cap is 10,000);
* the job queue: at most ``job_queue_max_per_key`` unfinished jobs per API key, and no
  more than a fair share of ``job_queue_max`` while other keys wait (429), and
  ``job_queue_max`` overall (503), both with ``Retry-After``, counted atomically with the
  insert.
"""

from __future__ import annotations

import asyncio
import contextlib
import time
from collections.abc import AsyncIterator, Awaitable, Callable
from typing import Any

from app.api.errors import ProblemException, http_problem
from app.jobs.store import QueueFull, QueueLimits
from app.problems import problem
from app.settings import Settings

Receive = Callable[[], Awaitable[dict]]


def _too_big(loc: list[Any], msg: str) -> ProblemException:
    return ProblemException(
        problem(
            422,
            "Request too large",
            msg,
            "limit-exceeded",
            errors=[{"loc": loc, "msg": msg, "type": "limit_exceeded"}],
        )
    )


def check_plan_size(
    req: Any,
    max_deliveries: int,
    max_matrix: int,
    prefix: tuple[str, ...] = ("body",),
    sync: bool = True,
) -> None:
    """Raise a 422 problem naming the field when a plan exceeds a size limit.

    Parameters
    ----------
    req
        A validated ``PlanRequest``.
    max_deliveries, max_matrix
        Most deliveries; largest ``distance_matrix_m`` side.
    prefix
        Location of the plan in the HTTP request (``body`` or ``body.request``).
    sync
        True for ``POST /v1/routes/plan``: the message then points to ``POST /v1/jobs``.
    """
    hint = '; submit it as a job (POST /v1/jobs with kind "plan")' if sync else ""
    n = len(getattr(req, "deliveries", None) or ())
    if n > max_deliveries:
        raise _too_big(
            [*prefix, "deliveries"],
            f"{n} deliveries exceed the limit of {max_deliveries} per request{hint}",
        )
    matrix = getattr(req, "distance_matrix_m", None)
    if matrix is not None and len(matrix) > max_matrix:
        raise _too_big(
            [*prefix, "distance_matrix_m"],
            f"distance_matrix_m of side {len(matrix)} exceeds the limit of {max_matrix}{hint}",
        )


def check_sync_time_limit(req: Any, max_time_limit_s: float) -> float:
    """The plan's time limit (s); a 422 naming ``solver.time_limit_s`` beyond the cap."""
    solver = getattr(req, "solver", None)
    limit = float(getattr(solver, "time_limit_s", max_time_limit_s) or max_time_limit_s)
    if limit > max_time_limit_s:
        raise _too_big(
            ["body", "solver", "time_limit_s"],
            f"time_limit_s {limit:g} s exceeds the synchronous limit of {max_time_limit_s:g} s; "
            'submit longer solves as a job (POST /v1/jobs with kind "plan")',
        )
    return limit


def queue_limits(settings: Settings) -> QueueLimits:
    """The admission bounds the store checks with each insert (see ``JobStore.submit``)."""
    return QueueLimits(per_key=settings.job_queue_max_per_key, total=settings.job_queue_max)


def queue_full(exc: QueueFull, settings: Settings) -> ProblemException:
    """The answer to a refused submission: 429 for the caller's share, 503 when all is full.

    Counted over unfinished (queued or running) jobs, in the insert's own transaction, so a
    key cannot queue hours of work ahead of everyone else, nor take more than its share of
    the global queue while other keys wait, and the server never holds more than it can run.
    """
    return ProblemException(
        http_problem(429 if exc.scope == "key" else 503, exc.reason, limit=exc.limit),
        headers={"Retry-After": str(settings.job_queue_retry_after_s)},
    )


def too_large_problem(size: int, max_bytes: int, streamed: bool = False) -> dict:
    """The 413 body for a request body of ``size`` bytes."""
    what = "more than " if streamed else ""
    return http_problem(
        413,
        f"request body of {what}{size} bytes exceeds the limit of {max_bytes} bytes "
        "(DRONEROUTE_MAX_BODY_BYTES)",
        limit_bytes=max_bytes,
    )


class ClientGone(Exception):
    """The client disconnected while sending its body."""


class BodyReadWatchdog:
    """One timer for every request body being read, instead of one timer per request.

    A request registers its task while it reads its body; a single watchdog task ticks every
    ``tick_s`` and cancels the reads that are past ``timeout_s``. Per request that costs a
    dict insert and delete: ``asyncio.timeout`` would schedule and cancel a loop timer on
    every request, about a fifth of the hot energy path, to catch the rare slow upload. The
    deadline is kept to within one tick (at most a tenth of the timeout, and 1 s).

    Parameters
    ----------
    timeout_s
        How long a body may take to arrive (s).
    """

    def __init__(self, timeout_s: float) -> None:
        self.timeout_s = timeout_s
        self.tick_s = max(0.01, min(1.0, timeout_s / 10.0))
        self._reading: dict[asyncio.Task, float] = {}
        self._expired: set[asyncio.Task] = set()
        self._watcher: asyncio.Task | None = None

    def begin(self, task: asyncio.Task) -> None:
        """``task`` starts reading a body now."""
        loop = task.get_loop()
        self._reading[task] = loop.time() + self.timeout_s
        if self._watcher is None or self._watcher.done():
            self._watcher = loop.create_task(self._watch())

    def end(self, task: asyncio.Task) -> bool:
        """``task`` stopped reading; True if the watchdog cancelled it for being too slow."""
        self._reading.pop(task, None)
        if task in self._expired:
            self._expired.discard(task)
            return True
        return False

    async def _watch(self) -> None:
        loop = asyncio.get_running_loop()
        # Ends when nothing is being read; the next read starts it again.
        while self._reading:
            await asyncio.sleep(self.tick_s)
            now = loop.time()
            for task, deadline in list(self._reading.items()):
                if now >= deadline:
                    # The task is suspended in its read (the loop runs one thing at a time),
                    # so the cancellation lands inside read_body, which turns it into a 408.
                    del self._reading[task]
                    self._expired.add(task)
                    task.cancel()


async def read_body(
    receive: Receive,
    declared: int | None,
    max_bytes: int,
    timeout_s: float,
    watchdog: BodyReadWatchdog | None = None,
) -> tuple[dict | None, bytes]:
    """Read a whole request body within the size limit and the read timeout.

    Returns ``(problem, b"")`` when the body is too large (413) or too slow (408), else
    ``(None, body)``. Raises :class:`ClientGone` when the client disconnects. With a
    ``watchdog`` (the service's, whose ``timeout_s`` then rules) the deadline costs no timer
    per request.
    """
    if declared is not None and declared > max_bytes:
        return too_large_problem(declared, max_bytes), b""
    chunks: list[bytes] = []
    size = 0

    async def collect(first: Any) -> dict | None:
        # ``first`` is the first message, or an awaitable of it.
        nonlocal size
        message = first if isinstance(first, dict) else await first
        while True:
            if message["type"] == "http.disconnect":
                raise ClientGone()
            chunk = message.get("body", b"")
            size += len(chunk)
            # Chunked uploads carry no Content-Length: count what actually arrives.
            if size > max_bytes:
                return too_large_problem(size, max_bytes, streamed=True)
            chunks.append(chunk)
            if not message.get("more_body", False):
                return None
            message = await receive()

    def too_slow() -> tuple[dict, bytes]:
        return (
            http_problem(
                408,
                f"the request body did not arrive within {timeout_s:g} s "
                f"(DRONEROUTE_BODY_READ_TIMEOUT_S; {size} bytes received)",
            ),
            b"",
        )

    if watchdog is not None:
        timeout_s = watchdog.timeout_s
        first = _first_message(receive)
        if isinstance(first, dict) and not first.get("more_body", False):
            # The whole body had arrived with the head (a small request): nothing waited,
            # so there is no deadline to watch.
            early = await collect(first)
            return early, (b"" if early else b"".join(chunks))
        task = asyncio.current_task()
        assert task is not None  # an ASGI request always runs in a task
        watchdog.begin(task)
        try:
            early = await collect(first)
        except asyncio.CancelledError:
            if watchdog.end(task):
                task.uncancel()
                return too_slow()
            raise
        finally:
            watchdog.end(task)
        return early, (b"" if early else b"".join(chunks))
    try:
        async with asyncio.timeout(timeout_s):
            early = await collect(receive())
    except TimeoutError:
        return too_slow()
    return early, (b"" if early else b"".join(chunks))


class _Resumed:
    """The rest of an awaitable that has been stepped once and is waiting on ``pending``.

    Awaiting it hands ``pending`` to the event loop, then drives the original awaitable
    on, passing cancellation (the watchdog's) into it as ``await`` would.
    """

    __slots__ = ("pending", "steps")

    def __init__(self, steps: Any, pending: Any) -> None:
        self.steps = steps
        self.pending = pending

    def __await__(self) -> Any:
        steps, pending = self.steps, self.pending
        while True:
            try:
                sent = yield pending
            except BaseException as exc:  # thrown in by the task (a cancel): pass it on
                try:
                    pending = steps.throw(exc)
                except StopIteration as stop:
                    return stop.value
                continue
            try:
                pending = steps.send(sent)
            except StopIteration as stop:
                return stop.value


def _first_message(receive: Receive) -> dict | _Resumed:
    """The first message of ``receive`` if it is there without waiting, else an awaitable.

    A small request's body usually arrives in the same packet as its head, so the server's
    ``receive()`` returns it without suspending: run it one step, and only when it would
    wait register the read with the watchdog (a dict insert and delete, and a watchdog
    task to schedule, per request otherwise).
    """
    steps = receive().__await__()
    try:
        pending = steps.send(None)
    except StopIteration as stop:
        return stop.value
    return _Resumed(steps, pending)


class FairShare:
    """Per-API-key queues in front of the plan pool (this process).

    Each key has at most ``cap`` solves in the pool (running or queued there) at once; its
    further requests wait in the key's own queue. Another key's request therefore waits
    behind at most ``cap`` solves of each busy key, not behind everything one key queued.
    """

    def __init__(self) -> None:
        self.slots: dict[str, asyncio.Semaphore] = {}
        self.users: dict[str, int] = {}

    @contextlib.asynccontextmanager
    async def hold(self, owner: str, cap: int, wait_s: float) -> AsyncIterator[float]:
        """Wait (at most ``wait_s``) for one of ``owner``'s ``cap`` places; yield the wait
        left. Raises ``TimeoutError`` when none came free in time."""
        slot = self.slots.setdefault(owner, asyncio.Semaphore(cap))
        self.users[owner] = self.users.get(owner, 0) + 1
        t0 = time.monotonic()
        try:
            async with asyncio.timeout(wait_s):
                await slot.acquire()
            try:
                yield max(0.1, wait_s - (time.monotonic() - t0))
            finally:
                slot.release()
        finally:
            self.users[owner] -= 1
            if not self.users[owner]:
                del self.users[owner], self.slots[owner]

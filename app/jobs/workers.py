"""The service's side of job execution: an async face on the executors, and the dispatcher.

:class:`WorkerPool` is a :class:`~app.jobs.executors.ProcessExecutor` (killable worker
processes, blocking pipe I/O in its own threads) seen from the event loop: ``await
pool.run(task, timeout)`` raises :class:`SolveTimeout`, :class:`SolveCancelled`,
:class:`WorkerDied` or :class:`NoCapacity` where the executor's job dict says so. The
synchronous plan endpoint uses it.

:class:`Dispatcher` claims queued jobs from the :class:`~app.jobs.store.JobStore` whenever a
slot of its executor is free (local processes or Dask, through the same ``submit(envelope,
deadline)`` / ``cancel(id)`` interface), renews their leases, stops cancelled ones, saves
their progress, queues again the jobs of servers that died, and deletes finished jobs past
their retention period.
"""

from __future__ import annotations

import asyncio
import collections
import contextlib
import dataclasses
import logging
import os
import signal
import socket
import time
import uuid
from typing import Any

from app.jobs.executors import (
    JobExecutor,
    JobHandle,
    JobLimits,
    ParsedJob,
    ProcessExecutor,
    RawJob,
    Target,
    WarmUp,
    executor_from_env,
    job_deadline,
    pid_alive,
    run_timed,
)
from app.jobs.store import Claimed, JobStore, StoreUnavailable

log = logging.getLogger("droneroute.workers")


class SolveTimeout(Exception):
    """The solve overran its hard deadline; its worker was killed."""


class SolveCancelled(Exception):
    """The solve was cancelled; its worker was killed."""


class WorkerDied(Exception):
    """The worker process exited while solving (crash, out of memory)."""


class NoCapacity(Exception):
    """No worker became free in time."""


async def _await_job(
    executor: JobExecutor, handle: JobHandle, cancel: asyncio.Event | None
) -> dict[str, Any]:
    """The job dict of ``handle``; a set ``cancel`` stops the job through the executor."""
    fut = asyncio.wrap_future(handle)
    if cancel is None:
        return await fut
    cancel_wait = asyncio.ensure_future(cancel.wait())
    try:
        await asyncio.wait({fut, cancel_wait}, return_when="FIRST_COMPLETED")
        if not fut.done():
            executor.cancel(handle.id)
        return await fut
    except asyncio.CancelledError:
        executor.cancel(handle.id)  # the caller went away: don't leave the worker busy
        raise
    finally:
        cancel_wait.cancel()


async def _wait_started(handle: JobHandle, timeout: float) -> bool:
    """True once a worker has taken ``handle`` (or it ended), False after ``timeout`` s."""
    loop = asyncio.get_running_loop()
    started = asyncio.Event()
    handle.add_start_callback(lambda h: loop.call_soon_threadsafe(started.set))
    handle.add_done_callback(lambda h: loop.call_soon_threadsafe(started.set))
    with contextlib.suppress(TimeoutError):
        await asyncio.wait_for(started.wait(), timeout)
    return started.is_set()


class WorkerPool:
    """``size`` killable worker processes, used from the event loop.

    Parameters
    ----------
    name
        Label for metrics and readiness (``jobs``, ``plan``).
    size
        Number of processes.
    target
        The job function of the workers (tests pass stubs); default ``run_timed``.
    warm_up
        What each worker runs before it says ready; default the imports and compiled
        kernels (``app.jobs.executors.default_warm_up``).
    """

    def __init__(
        self, name: str, size: int, target: Target = run_timed, warm_up: WarmUp | None = None
    ) -> None:
        self.name = name
        self.size = size
        self._target = target
        self._warm_up = warm_up
        self.executor: ProcessExecutor | None = None

    async def start(self) -> None:
        """Start the processes; they warm up in the background (see :meth:`wait_ready`)."""
        self.executor = await asyncio.to_thread(
            ProcessExecutor, self.size, 0, self.name, self._target, self._warm_up
        )

    def readiness(self) -> str:
        """``ok`` when every worker is alive and warm, else why not (for /readyz)."""
        return self.executor.readiness() if self.executor is not None else "not started"

    async def wait_ready(self) -> bool:
        """Wait until every worker is warm (True), or the pool closed (False)."""
        if self.executor is None:
            return False
        return await asyncio.to_thread(self.executor.wait_ready)

    @property
    def _slots(self) -> list[Any]:
        return self.executor._slots if self.executor is not None else []

    @property
    def free(self) -> int:
        """Idle workers."""
        return self.executor.idle if self.executor is not None else 0

    @property
    def busy(self) -> int:
        """Workers running a task."""
        return self.executor.busy if self.executor is not None else 0

    def healthy(self) -> bool:
        """True while started and every worker is alive and warm."""
        return self.readiness() == "ok"

    def heal(self) -> int:
        """Replace idle workers that died (killed, out of memory); return how many."""
        return self.executor.heal() if self.executor is not None else 0

    async def run(
        self,
        task: tuple,
        timeout: float,
        cancel: asyncio.Event | None = None,
        wait_for_slot: float | None = None,
    ) -> dict[str, Any]:
        """Run ``task`` in a worker: ``("job", envelope)``, ``("call", parsed, loc)`` or
        ``("call", kind, request, loc)``.

        A job answers its job dict; a call answers ``{"ok": result}`` or ``{"problem":
        body}`` (bad input, ``errors[].loc`` under ``loc``). ``parsed`` is a
        :class:`~app.jobs.executors.ParsedJob` (a request validated at the edge, not parsed
        again in the worker); ``request`` parsed JSON, validated in the worker.

        Raises
        ------
        SolveTimeout
            No answer within ``timeout`` seconds (the worker is killed and replaced).
        SolveCancelled
            ``cancel`` was set first (the worker is killed and replaced).
        WorkerDied
            The worker exited mid-task.
        NoCapacity
            No worker became free within ``wait_for_slot`` seconds.
        """
        assert self.executor is not None, "pool not started"
        if task[0] == "job":
            envelope, prefix = task[1], ("request",)
        else:
            envelope, prefix = task[1], tuple(task[2])
            if not isinstance(envelope, ParsedJob):
                envelope, prefix = {"kind": task[1], "request": task[2]}, tuple(task[3])
        handle = self.executor.submit(envelope, timeout, prefix=prefix)
        if wait_for_slot is not None and not await _wait_started(handle, wait_for_slot):
            if handle.cancel():
                raise NoCapacity(self.name)
        out = await _await_job(self.executor, handle, cancel)
        outcome = out.get("outcome")
        if outcome == "timeout":
            raise SolveTimeout(timeout)
        if outcome == "cancelled":
            raise SolveCancelled()
        if outcome == "worker-lost":
            raise WorkerDied(out["error"]["detail"])
        if task[0] == "job":
            return out
        return {"ok": out["result"]} if out["status"] == "succeeded" else {"problem": out["error"]}

    async def close(self) -> None:
        """Kill every worker."""
        if self.executor is not None:
            await asyncio.to_thread(self.executor.close)


# -- the job store at start-up -------------------------------------------------------------

DB_RETRY_PAUSE_S = (0.5, 5.0)  # first and longest pause between start-up connection attempts


async def open_store(settings: Any) -> JobStore:
    """The job store, its schema created or migrated, retrying an unreachable database.

    A service started beside its database (compose, a pod) often comes up first: until
    ``settings.db_startup_retry_s`` has passed, a failed connection is logged and tried
    again with a growing pause, instead of the process exiting at once.

    Raises
    ------
    sqlalchemy.exc.OperationalError
        The database still cannot be reached when the retry time is over.
    """
    from sqlalchemy.exc import InterfaceError, OperationalError

    store = JobStore(settings.database_url, settings.db_busy_timeout_s)
    give_up = time.monotonic() + settings.db_startup_retry_s
    pause = DB_RETRY_PAUSE_S[0]
    while True:
        try:
            await asyncio.to_thread(store.init)
            return store
        except (OperationalError, InterfaceError, StoreUnavailable) as exc:
            left = give_up - time.monotonic()
            if left <= 0:
                store.dispose()
                raise
            log.warning("database not reachable yet; retrying",
                        extra={"error": type(getattr(exc, "orig", None) or exc).__name__,
                               "retry_s": round(left)})
            await asyncio.sleep(min(pause, left))
            pause = min(2 * pause, DB_RETRY_PAUSE_S[1])


# -- the dispatcher ------------------------------------------------------------------------


def _owner_id() -> str:
    return f"{socket.gethostname()}:{os.getpid()}:{uuid.uuid4().hex[:8]}"


def _owner_dead(owner: str, me: str) -> bool:
    """True when ``owner`` was a process on this host that no longer exists."""
    try:
        host, pid_text, _tag = owner.rsplit(":", 2)
        pid = int(pid_text)
    except ValueError:
        return False
    if host != socket.gethostname() or owner == me:
        return False
    if pid == os.getpid():
        return True  # our pid with another tag: a previous life of this container
    return not pid_alive(pid)


# Most validated requests a dispatcher keeps for jobs not yet claimed (see hand_over).
HANDOVER_MAX = 4096


class Dispatcher:
    """Runs stored jobs on a :class:`~app.jobs.executors.JobExecutor`.

    Parameters
    ----------
    store
        The job repository.
    pool
        A started :class:`WorkerPool` whose executor runs the jobs; ignored when
        ``executor`` is given.
    settings
        The service settings (time limits, lease, retention, poll interval).
    metrics
        The service metrics (solve durations), injected so jobs need not import the API.
    executor
        The executor to run jobs on (``executor_from_env``: Dask or local processes).
    """

    def __init__(
        self,
        store: JobStore,
        pool: WorkerPool | None,
        settings: Any,
        metrics: Any,
        executor: JobExecutor | None = None,
    ) -> None:
        self.store = store
        self.pool = pool
        self.settings = settings
        self.metrics = metrics
        if executor is None:
            assert pool is not None and pool.executor is not None, "start the pool first"
            executor = pool.executor
        self.executor: JobExecutor = executor
        self.limits = JobLimits.from_settings(settings)
        self.owner = _owner_id()
        self.running: dict[str, asyncio.Event] = {}
        # Requests this server validated when their jobs were submitted, by store key: the
        # job runs from the model (no second parse); without one (a restart, another
        # replica's job, a rerun) the stored JSON is validated in the worker, once.
        self._validated: collections.OrderedDict[str, ParsedJob] = collections.OrderedDict()
        self._wake = asyncio.Event()
        self._tasks: list[asyncio.Task] = []
        self._jobs: set[asyncio.Task] = set()
        self._stopping = False
        self._loop: asyncio.AbstractEventLoop | None = None

    @property
    def capacity(self) -> int:
        """Jobs that can run at once."""
        return int(self.executor.capacity)

    def alive(self) -> bool:
        """True while the dispatch loop runs."""
        return bool(self._tasks) and not any(t.done() for t in self._tasks)

    def wake(self) -> None:
        """A job was submitted here: look for work now rather than at the next poll."""
        self._wake.set()

    def hand_over(self, store_key: str, job: ParsedJob) -> None:
        """Keep the request of job ``store_key`` as validated at submission, to run it from.

        Thread-safe enough for its use (dict operations under the GIL); at most
        ``HANDOVER_MAX`` are kept, the oldest dropped (those jobs parse their stored JSON).
        """
        self._validated[store_key] = job
        while len(self._validated) > HANDOVER_MAX:
            self._validated.popitem(last=False)

    def kill(self, job_id: str) -> bool:
        """Stop a running job of ours (it was cancelled)."""
        event = self.running.get(job_id)
        if event is not None:
            event.set()
            return True
        return False

    async def start(self) -> None:
        """Recover orphaned jobs, then start the dispatch and maintenance loops."""
        self._loop = asyncio.get_running_loop()
        try:
            await self._recover()
        except Exception:  # the store is not ready yet: the maintenance loop retries
            log.exception("could not recover orphaned jobs at start; retrying")
        self._tasks = [
            asyncio.create_task(self._dispatch_loop(), name="droneroute-dispatch"),
            asyncio.create_task(self._maintenance_loop(), name="droneroute-maintenance"),
        ]

    async def stop(self) -> None:
        """Stop dispatching; give unfinished jobs back to the queue."""
        self._stopping = True
        for t in self._tasks:
            t.cancel()
        for t in list(self._jobs):
            t.cancel()
        await asyncio.gather(*self._tasks, *self._jobs, return_exceptions=True)
        with contextlib.suppress(Exception):
            n = await asyncio.to_thread(self.store.release, self.owner)
            if n:
                log.info("released running jobs back to the queue", extra={"jobs": n})

    async def _recover(self) -> None:
        owners = await asyncio.to_thread(self.store.running_owners)
        dead = [o for o in owners if o and _owner_dead(o, self.owner)]
        requeued, failed = await asyncio.to_thread(
            self.store.recover,
            self.settings.job_lease_s,
            self.settings.job_max_attempts,
            dead,
        )
        if requeued or failed:
            log.warning("recovered orphaned jobs", extra={"requeued": requeued, "failed": failed})
            self._wake.set()

    async def _dispatch_loop(self) -> None:
        while not self._stopping:
            try:
                while len(self.running) < self.capacity:
                    job = await asyncio.to_thread(self.store.claim, self.owner)
                    if job is None:
                        break
                    self.running[job.id] = asyncio.Event()
                    task = asyncio.create_task(self._run(job))
                    self._jobs.add(task)
                    task.add_done_callback(self._jobs.discard)
            except asyncio.CancelledError:
                raise
            except Exception:  # a database hiccup must not end dispatching
                log.exception("dispatch failed; retrying")
                await asyncio.sleep(1)
            with contextlib.suppress(TimeoutError):
                await asyncio.wait_for(self._wake.wait(), self.settings.poll_interval_s)
            self._wake.clear()

    async def _maintenance_loop(self) -> None:
        beat = max(0.2, min(self.settings.job_lease_s / 3, 5.0))
        last_purge = 0.0
        while not self._stopping:
            await asyncio.sleep(beat)
            try:
                gone = await asyncio.to_thread(self.store.heartbeat, self.owner, list(self.running))
                for job_id in gone:  # cancelled through another server process
                    self.kill(job_id)
                await self._recover()
                if time.monotonic() - last_purge > 60:
                    last_purge = time.monotonic()
                    await asyncio.to_thread(self.store.purge, self.settings.job_retention_s)
            except asyncio.CancelledError:
                raise
            except Exception:
                log.exception("job maintenance failed; retrying")

    def _progress_hook(self, job_id: str) -> Any:
        """A callable (run on an executor thread) that saves the job's progress updates."""
        set_progress = getattr(self.store, "set_progress", None)
        loop = self._loop
        if set_progress is None or loop is None:
            return None

        async def save(update: dict[str, Any]) -> None:
            with contextlib.suppress(Exception):  # progress is best effort
                await asyncio.to_thread(set_progress, job_id, update)

        def hook(update: dict[str, Any]) -> None:
            with contextlib.suppress(RuntimeError):  # the loop has closed
                asyncio.run_coroutine_threadsafe(save(update), loop)

        return hook

    async def _run(self, job: Claimed) -> None:
        cancel = self.running[job.id]
        parsed = self._validated.pop(job.id, None)
        if parsed is None or parsed.kind != job.kind:
            envelope, deadline = job_deadline(
                {"id": job.id, "kind": job.kind, "request": job.request}, self.limits
            )
            if job.request_text is not None:  # validated in the worker, from the stored text
                envelope = RawJob(job.request_text, job.kind, job.id, self.limits.max_time_limit_s)
        else:
            envelope, deadline = job_deadline(dataclasses.replace(parsed, id=job.id), self.limits)
        start = time.perf_counter()
        out: dict[str, Any]
        try:
            handle = self.executor.submit(envelope, deadline, progress=self._progress_hook(job.id))
            out = await _await_job(self.executor, handle, cancel)
        except asyncio.CancelledError:
            self.running.pop(job.id, None)
            raise
        except Exception as exc:  # the executor itself failed
            log.exception("job %s failed in its executor", job.id)
            from app.problems import problem

            out = {
                "status": "failed",
                "outcome": "executor-error",
                "error": problem(
                    500, "Internal error", f"executor error: {type(exc).__name__}",
                    "internal-error",
                ),
            }
        elapsed = time.perf_counter() - start
        self.running.pop(job.id, None)
        self._wake.set()
        status = out.get("status", "failed")
        self.metrics.solve.labels(job.kind, status).observe(elapsed)
        if status == "cancelled":
            return  # the store already says cancelled
        if out.get("outcome") == "worker-lost" and hasattr(self.store, "worker_lost"):
            # The job's own worker died: the store counts it and queues the job again or
            # fails it after job_max_attempts such deaths (a server's death never counts).
            record = (self.store.worker_lost, job.id, self.owner,
                      self.settings.job_max_attempts, out.get("error"))
        else:
            record = (self.store.finish, job.id, self.owner, status, out.get("result"),
                      out.get("error"), elapsed)
        for attempt in range(5):
            try:
                await asyncio.to_thread(*record)
                if record[0] != self.store.finish:
                    self._wake.set()  # a requeued job can run at once
                return
            except Exception:
                log.exception("could not record job %s (attempt %d)", job.id, attempt + 1)
                await asyncio.sleep(1 + attempt)
        # Still running in the store: the lease runs out and another attempt redoes the job.


async def run_standalone(settings: Any) -> None:
    """Run only the job dispatcher and its workers, until SIGTERM or SIGINT.

    ``droneroute worker`` uses this for job-worker containers that share the database with
    API replicas started with ``DRONEROUTE_RUN_WORKERS=false``. The jobs run on
    :func:`~app.jobs.executors.executor_from_env`: the Dask cluster of
    ``DRONEROUTE_DASK_SCHEDULER`` when set, else ``settings.workers`` local processes.
    """
    from app.telemetry.metrics import Metrics

    store = await open_store(settings)
    executor = await asyncio.to_thread(
        executor_from_env, settings.workers, settings.dask_scheduler, 0, "jobs"
    )
    dispatcher = Dispatcher(store, None, settings, Metrics(), executor=executor)
    await dispatcher.start()
    stop = asyncio.Event()
    loop = asyncio.get_running_loop()
    for sig in (signal.SIGTERM, signal.SIGINT):
        loop.add_signal_handler(sig, stop.set)
    log.info("job worker started",
             extra={"owner": dispatcher.owner, "workers": dispatcher.capacity})
    try:
        await stop.wait()
    finally:
        await dispatcher.stop()
        await asyncio.to_thread(executor.close)
        store.dispose()

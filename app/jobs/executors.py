"""The one execution interface: run job envelopes under a hard deadline, cancel them by id.

The HTTP service's job dispatcher, its synchronous plan endpoint and the batch runner all run
their jobs through a :class:`JobExecutor`::

    from app.jobs.executors import executor_from_env

    executor = executor_from_env(workers=4)        # Dask when DRONEROUTE_DASK_SCHEDULER is
    handle = executor.submit(envelope, deadline_s)  # set, else killable local processes
    executor.cancel(handle.id)                      # queued or running: it stops
    job = handle.result()                           # or: await asyncio.wrap_future(handle)
    executor.close()

``submit`` returns a :class:`JobHandle` (a :class:`concurrent.futures.Future` with the job's
``id``). Its result is always a job dict, whatever happened to the job::

    {id, kind, status, result | error, duration_s, started_at, finished_at, worker,
     attempts, worker_deaths, outcome}

The deadline counts from the moment a worker starts the job. A local job is stopped once it
has run that long in wall time *and* used that much CPU time of its own, or has run
``WALL_BACKSTOP`` (10) times as long in wall time: a machine busy with other work (other
jobs, other programs) slows a job down without making it fail, while a runaway solve, or
one that hangs, is still stopped.

``status`` is ``succeeded``, ``failed`` or ``cancelled``. ``outcome`` says why the job ended:
``done`` (it ran to its own answer, which may be a ``failed`` one for bad input), ``timeout``
(it ran past its deadline and was stopped: a 504 problem), ``cancelled`` (``cancel(id)``),
``worker-lost`` (its worker process died on every attempt: a 500 problem). ``worker_deaths``
counts the deaths of the job's *own* worker while it ran this job (a crash, out of memory):
a server restart or another job's crash never counts, so a job store can charge a job only
for what it did. The future raises only for faults of the executor itself (it was closed).

:class:`ProcessExecutor` keeps N long-lived worker processes, each owned by one thread of
this process that feeds it through a pipe with blocking reads and writes. The event loop of
an async caller never touches the pipe (``loop.add_reader`` would switch it to non-blocking
under uvloop and a large answer would fail half-way). A job that overruns its deadline or is
cancelled is stopped by killing its process, the only way to stop CPU-bound OR-Tools code,
and the thread starts a fresh one; the other workers carry on. :class:`DaskExecutor` runs
the same job function on a Dask cluster; Dask cannot kill a running task, so there a
deadline or a cancel resolves the job at once and the task's late answer is dropped (a
plan's own ``time_limit_s``, capped by :func:`job_deadline`, still ends its search).

Every executor runs :func:`run_timed` (``app.jobs.runner.run_job`` plus wall-clock
timings): plain JSON in, plain JSON out, so no OR-Tools object is ever pickled and a Dask
worker needs only ``droneroute`` installed.
"""

from __future__ import annotations

import collections
import concurrent.futures as cf
import contextlib
import ctypes
import logging
import math
import multiprocessing as mp
import multiprocessing.connection as mpc
import os
import signal
import socket
import threading
import time
import uuid
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field
from datetime import UTC, datetime
from typing import Any, Literal

from app.problems import problem

SCHEDULER_ENV = "DRONEROUTE_DASK_SCHEDULER"
DEFAULT_RETRIES = 2
PROGRESS_INTERVAL_S = 1.0
START_TIMEOUT_S = 120.0  # most a worker may take to import its modules and take a job
WALL_BACKSTOP = 10.0  # a job is stopped after this many times its deadline in wall time
ExecutorKind = Literal["process", "dask"]
Progress = Callable[[dict[str, Any]], None]
# target(envelope, prefix, progress) -> job dict; module-level, so a spawned worker imports it.
Target = Callable[[Any, tuple[str, ...], Progress | None], dict[str, Any]]

log = logging.getLogger("droneroute.executors")

__all__ = [
    "DEFAULT_RETRIES",
    "SCHEDULER_ENV",
    "DaskExecutor",
    "ExecutorKind",
    "JobExecutor",
    "JobHandle",
    "JobLimits",
    "ProcessExecutor",
    "default_workers",
    "executor_from_env",
    "job_deadline",
    "make_executor",
    "run_timed",
]


def _now() -> str:
    return datetime.now(UTC).isoformat(timespec="milliseconds").replace("+00:00", "Z")


def run_timed(
    envelope: Any, prefix: tuple[str, ...] = ("request",), progress: Progress | None = None
) -> dict[str, Any]:
    """Run one envelope with ``run_job`` and add when and where it ran.

    This is the function every executor ships to its workers.

    Parameters
    ----------
    envelope
        A job envelope as parsed JSON (any value; a bad one becomes a ``failed`` job).
    prefix
        Where ``errors[].loc`` of a bad request starts (``request`` for jobs, ``body`` for
        the synchronous endpoint).
    progress
        Called with the solver's progress updates (plan jobs).

    Returns
    -------
    dict
        The job dict of ``run_job`` plus ``started_at`` and ``finished_at`` (ISO 8601, UTC,
        the worker's clock) and ``worker`` (``host:pid``).
    """
    from app.jobs.runner import run_job

    started = _now()
    out = run_job(envelope, tuple(prefix), progress)
    out["started_at"] = started
    out["finished_at"] = _now()
    out["worker"] = f"{socket.gethostname()}:{os.getpid()}"
    return out


# -- deadlines -----------------------------------------------------------------------------


def _setting(name: str) -> float:
    # The defaults are the service's settings, so batch runs and jobs share one rule.
    from app.settings import Settings

    return float(Settings.model_fields[name].default)


@dataclass(frozen=True)
class JobLimits:
    """Hard time limits of jobs; the defaults are those of the service's ``Settings``.

    Attributes
    ----------
    max_time_limit_s
        Cap on a plan's ``solver.time_limit_s`` and on any job's running time (s).
    energy_time_limit_s
        Hard limit of an energy job (optimum, range, mission, curve) (s).
    grace_s
        Allowance beyond a plan's time limit, for building the model and the report (s).
    """

    max_time_limit_s: float = field(default_factory=lambda: _setting("job_max_time_limit_s"))
    energy_time_limit_s: float = field(
        default_factory=lambda: _setting("job_energy_time_limit_s")
    )
    grace_s: float = field(default_factory=lambda: _setting("job_grace_s"))

    @classmethod
    def from_settings(cls, settings: Any) -> JobLimits:
        """The limits of the service's ``Settings``."""
        return cls(
            settings.job_max_time_limit_s, settings.job_energy_time_limit_s, settings.job_grace_s
        )


def _default_plan_limit_s() -> float:
    try:
        from app.schemas.routes import SolverOptions

        return float(SolverOptions.model_fields["time_limit_s"].default)
    except Exception:  # routing schemas missing: the documented default
        return 10.0


def job_deadline(envelope: Any, limits: JobLimits) -> tuple[Any, float]:
    """The envelope as it will run (a plan's time limit capped) and its hard deadline (s).

    A plan (or evaluate) job may run for its ``solver.time_limit_s`` (at most
    ``max_time_limit_s``; a deterministic plan its safety net, a multiple of it) plus
    ``grace_s`` and a tenth of the limit for building the model and pricing the answer; any
    other job gets ``energy_time_limit_s``. Past the deadline
    the job's worker is killed and the job fails ``timeout``.
    """
    if not isinstance(envelope, dict) or envelope.get("kind") not in ("plan", "evaluate"):
        return envelope, min(limits.energy_time_limit_s, limits.max_time_limit_s)
    request = envelope.get("request")
    if not isinstance(request, dict):
        return envelope, min(limits.energy_time_limit_s, limits.max_time_limit_s)
    cap = limits.max_time_limit_s
    solver = request.get("solver")
    asked = solver.get("time_limit_s") if isinstance(solver, dict) else None
    if isinstance(asked, int | float) and not isinstance(asked, bool) and math.isfinite(asked):
        limit = min(float(asked), cap)
        if limit != asked:
            request = {**request, "solver": {**solver, "time_limit_s": limit}}  # type: ignore[dict-item]
            envelope = {**envelope, "request": request}
    else:
        limit = min(_default_plan_limit_s(), cap)
    limit = max(limit, 0.0)
    run_s = limit
    if isinstance(solver, dict) and solver.get("deterministic") is True:
        # A deterministic plan ends by its work, its wall clock a safety net at a multiple
        # of the limit (routing.model.budget); imported only here, routing is heavy.
        from routing.model.budget import DETERMINISTIC_SLACK

        run_s = DETERMINISTIC_SLACK * limit
    return envelope, run_s + limits.grace_s + 0.1 * limit


# -- results that did not come from the job ------------------------------------------------


def _ended(envelope: Any, outcome: str, status: str, error: dict | None) -> dict[str, Any]:
    env = envelope if isinstance(envelope, dict) else {}
    out: dict[str, Any] = {"id": env.get("id"), "kind": env.get("kind"), "status": status}
    if error is not None:
        out["error"] = error
    out.update(duration_s=0.0, outcome=outcome)
    return out


def worker_lost_job(envelope: Any, attempts: int, detail: str) -> dict[str, Any]:
    """The ``failed`` job dict for a job whose worker died on every attempt."""
    out = _ended(
        envelope,
        "worker-lost",
        "failed",
        problem(
            500,
            "Job worker lost",
            f"the worker running this job died {attempts} time(s): {detail}",
            "worker-lost",
        ),
    )
    out.update(attempts=attempts, worker_deaths=attempts)
    return out


def timed_out_job(envelope: Any, deadline_s: float) -> dict[str, Any]:
    """The ``failed`` job dict for a job stopped at its hard deadline."""
    return _ended(
        envelope,
        "timeout",
        "failed",
        problem(
            504,
            "Time limit exceeded",
            f"the job ran longer than its hard limit of {deadline_s:.1f} s and was stopped",
            "timeout",
        ),
    )


def cancelled_job(envelope: Any) -> dict[str, Any]:
    """The job dict of a job stopped by ``cancel(id)``."""
    return _ended(envelope, "cancelled", "cancelled", None)


def default_workers() -> int:
    """The cores this process may use (CPU affinity and cgroup-aware where the OS says)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not Linux
        return max(1, os.cpu_count() or 1)


def _settle(outer: cf.Future, result: Any = None, exc: BaseException | None = None) -> bool:
    """Resolve ``outer`` unless it is already resolved (a race we must not crash on)."""
    try:
        if exc is not None:
            outer.set_exception(exc)
        else:
            outer.set_result(result)
    except cf.InvalidStateError:
        return False
    return True


class JobHandle(cf.Future):
    """The future of one submitted job; ``id`` is what :meth:`JobExecutor.cancel` takes.

    ``cancel()`` (the Future method) only drops a job that has not started;
    ``executor.cancel(handle.id)`` also stops a running one (and resolves it ``cancelled``).
    """

    def __init__(self, job_id: str) -> None:
        super().__init__()
        self.id = job_id
        self._start_lock = threading.Lock()
        self._started = False
        self._start_callbacks: list[Callable[[JobHandle], None]] = []

    def add_start_callback(self, fn: Callable[[JobHandle], None]) -> None:
        """Call ``fn(handle)`` when a worker starts the job (at once if it has)."""
        with self._start_lock:
            if not self._started:
                self._start_callbacks.append(fn)
                return
        fn(self)

    def _mark_started(self) -> None:
        with self._start_lock:
            self._started = True
            callbacks, self._start_callbacks = self._start_callbacks, []
        for fn in callbacks:
            with contextlib.suppress(Exception):
                fn(self)


def _job_id(envelope: Any) -> str:
    job_id = envelope.get("id") if isinstance(envelope, dict) else None
    return job_id if isinstance(job_id, str) and job_id else f"anon-{uuid.uuid4().hex}"


class JobExecutor:
    """Runs job envelopes somewhere; see the module docstring for the contract."""

    kind: ExecutorKind
    retries: int

    @property
    def capacity(self) -> int:
        """How many jobs can run at once (the number of worker slots)."""
        raise NotImplementedError

    def describe(self) -> dict[str, Any]:
        """What runs the jobs, for the batch summary: ``{kind, workers, scheduler?}``."""
        raise NotImplementedError

    def submit(
        self,
        envelope: Any,
        deadline: float | None = None,
        *,
        progress: Progress | None = None,
        prefix: tuple[str, ...] = ("request",),
    ) -> JobHandle:
        """Run ``envelope``; stop it ``deadline`` seconds after it starts.

        Parameters
        ----------
        envelope
            The job envelope ``{id?, kind, request}`` as parsed JSON.
        deadline
            Hard limit on its running time (s), in wall time and the job's own CPU time
            (see the module docstring); None: no limit.
        progress
            Called (from another thread) with each progress update of the job.
        prefix
            Where ``errors[].loc`` of a bad request starts.

        Returns
        -------
        JobHandle
            Resolves to the job dict (module docstring).
        """
        raise NotImplementedError

    def cancel(self, job_id: str) -> bool:
        """Stop job ``job_id`` (queued or running); False when it is not in this executor."""
        raise NotImplementedError

    def close(self) -> None:
        """Stop the workers (or disconnect from the cluster); unfinished jobs are dropped."""
        raise NotImplementedError

    def __enter__(self) -> JobExecutor:
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()


# -- the local, killable process pool ------------------------------------------------------


def _die_with_parent(parent_pid: int) -> None:
    # If the server is SIGKILLed its workers must not live on solving orphaned jobs (the
    # restarted server runs those jobs again). The signal follows the thread that started
    # us: that thread lives as long as this worker's slot. Linux only; elsewhere the closed
    # pipe ends the worker after its current job.
    with contextlib.suppress(Exception):
        libc = ctypes.CDLL("libc.so.6", use_errno=True)
        libc.prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
        if os.getppid() != parent_pid:  # the parent died before prctl took effect
            os._exit(0)


class _Forward:
    """The worker's ``progress`` callable: at most one update a second up the pipe."""

    def __init__(self, conn: Any) -> None:
        self.conn = conn
        self.last = -math.inf

    def __call__(self, update: dict[str, Any]) -> None:
        now = time.monotonic()
        if now - self.last < PROGRESS_INTERVAL_S:
            return
        self.last = now
        clean = {
            str(k): (None if isinstance(v, float) and not math.isfinite(v) else v)
            for k, v in dict(update).items()
            if v is None or isinstance(v, str | int | float | bool)
        }
        with contextlib.suppress(Exception):  # progress must never break the solve
            self.conn.send(("progress", clean))


def worker_main(conn: Any, parent_pid: int, target: Target) -> None:
    """Loop of a worker process: receive a job, run it, send progress and the answer back."""
    _die_with_parent(parent_pid)
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C stops the parent, which stops us
    with contextlib.suppress(Exception):
        from app.jobs.runner import warm_up

        warm_up()  # import routing and OR-Tools now, not during the first timed job
    try:
        conn.send(("ready", None))
    except (BrokenPipeError, OSError):
        return
    while True:
        try:
            message = conn.recv()
        except (EOFError, OSError):
            return
        _, envelope, prefix, wants_progress = message
        try:
            # The deadline runs from here: a fresh worker may still have been importing.
            conn.send(("started", None))
        except (BrokenPipeError, OSError):
            return
        try:
            out = target(envelope, tuple(prefix), _Forward(conn) if wants_progress else None)
        except Exception as exc:  # run_timed never raises; a custom target might
            out = _ended(
                envelope,
                "done",
                "failed",
                problem(500, "Internal error", f"the job failed: {type(exc).__name__}",
                        "internal-error"),
            )
        try:
            conn.send(("done", out))
        except (BrokenPipeError, OSError):
            return


class _Slot:
    """One worker process and the parent's end of its pipe."""

    def __init__(self, ctx: Any, target: Target) -> None:
        parent, child = ctx.Pipe(duplex=True)
        self.conn = parent
        self.proc = ctx.Process(
            target=worker_main, args=(child, os.getpid(), target), daemon=True
        )
        self.proc.start()
        child.close()

    def alive(self) -> bool:
        return self.proc.is_alive()

    def kill(self) -> None:
        with contextlib.suppress(Exception):
            self.proc.kill()
        with contextlib.suppress(Exception):
            self.proc.join(timeout=5)
        with contextlib.suppress(Exception):
            self.conn.close()


class _Task:
    __slots__ = ("deadline", "envelope", "handle", "prefix", "progress", "stop", "worker_deaths")

    def __init__(self, handle: JobHandle, envelope: Any, deadline: float | None,
                 progress: Progress | None, prefix: tuple[str, ...]) -> None:
        self.handle = handle
        self.envelope = envelope
        self.deadline = deadline
        self.progress = progress
        self.prefix = prefix
        self.stop: str | None = None  # "cancelled" or "closed" once asked to stop
        self.worker_deaths = 0


class ProcessExecutor(JobExecutor):
    """``workers`` killable local worker processes.

    Parameters
    ----------
    workers
        Worker processes; default :func:`default_workers`.
    retries
        How many times a job is rerun after its own worker died; then it fails
        ``worker-lost``. The service uses 0 (its job store decides about reruns).
    name
        Label for logs and readiness (``jobs``, ``plan``, ``batch``).
    target
        The job function the workers run (module level, importable by a fresh process);
        default :func:`run_timed`. Tests pass stubs that block until released.
    """

    kind: ExecutorKind = "process"

    def __init__(
        self,
        workers: int | None = None,
        retries: int = DEFAULT_RETRIES,
        name: str = "batch",
        target: Target = run_timed,
    ) -> None:
        if workers is not None and workers < 1:
            raise ValueError("workers must be at least 1")
        self.workers = workers or default_workers()
        self.retries = retries
        self.name = name
        self._target = target
        # spawn, not fork: the caller may hold threads (SQLAlchemy, anyio, tqdm, a Dask
        # client) that fork would copy in an arbitrary state.
        self._ctx = mp.get_context("spawn")
        self._cond = threading.Condition()
        self._queue: collections.deque[_Task] = collections.deque()
        # Running task -> its slot. Keyed by task, not job id: two submissions may share
        # an id (the same envelope twice), and each must resolve.
        self._running: dict[_Task, int] = {}
        self._closed = False
        self._slots: list[_Slot | None] = [None] * self.workers
        self._wake = [os.pipe() for _ in range(self.workers)]
        started = [threading.Event() for _ in range(self.workers)]
        self._threads = [
            threading.Thread(target=self._serve, args=(i, started[i]), daemon=True,
                             name=f"droneroute-{name}-{i}")
            for i in range(self.workers)
        ]
        for thread in self._threads:
            thread.start()
        for event in started:
            event.wait(60)

    # -- what callers see

    @property
    def capacity(self) -> int:
        return self.workers

    @property
    def busy(self) -> int:
        """Jobs running now."""
        return len(self._running)

    @property
    def idle(self) -> int:
        """Workers without a job."""
        return max(0, self.workers - len(self._running))

    @property
    def queued(self) -> int:
        """Jobs waiting for a worker."""
        return len(self._queue)

    def describe(self) -> dict[str, Any]:
        return {"kind": self.kind, "workers": self.workers}

    def healthy(self) -> bool:
        """True while open and every worker process is alive."""
        return not self._closed and all(s is not None and s.alive() for s in self._slots)

    def heal(self) -> int:
        """Have idle workers that died (killed, out of memory) replaced; return how many."""
        with self._cond:
            busy = set(self._running.values())
            dead = [i for i, s in enumerate(self._slots)
                    if i not in busy and (s is None or not s.alive())]
            self._cond.notify_all()
        for i in dead:
            self._poke(i)
        return len(dead)

    def submit(
        self,
        envelope: Any,
        deadline: float | None = None,
        *,
        progress: Progress | None = None,
        prefix: tuple[str, ...] = ("request",),
    ) -> JobHandle:
        handle = JobHandle(_job_id(envelope))
        task = _Task(handle, envelope, deadline, progress, tuple(prefix))
        with self._cond:
            if self._closed:
                raise RuntimeError("the executor is closed")
            self._queue.append(task)
            self._cond.notify()
        return handle

    def cancel(self, job_id: str) -> bool:
        with self._cond:
            queued = [t for t in self._queue if t.handle.id == job_id]
            for task in queued:
                self._queue.remove(task)
            running = [(t, i) for t, i in self._running.items()
                       if t.handle.id == job_id and not t.handle.done()]
            for task, _ in running:
                task.stop = "cancelled"
        for task in queued:
            if task.handle.set_running_or_notify_cancel():  # not cancelled by its caller
                _settle(task.handle, cancelled_job(task.envelope))
        for _, index in running:
            self._poke(index)
        return bool(queued or running)

    def close(self) -> None:
        with self._cond:
            if self._closed:
                return
            self._closed = True
            pending = list(self._queue)
            self._queue.clear()
            for task in self._running:
                task.stop = "closed"
            self._cond.notify_all()
        for task in pending:
            if not task.handle.cancel():
                _settle(task.handle, exc=RuntimeError("the executor was closed"))
        for i in range(self.workers):
            self._poke(i)
        for thread in self._threads:
            thread.join(timeout=10)
        for r, w in self._wake:
            for fd in (r, w):
                with contextlib.suppress(OSError):
                    os.close(fd)

    # -- the slot threads

    def _poke(self, index: int) -> None:
        with contextlib.suppress(OSError):
            os.write(self._wake[index][1], b"x")

    def _take(self, index: int) -> _Task | None:
        with self._cond:
            while True:
                if self._closed:
                    return None
                while self._queue:
                    task = self._queue.popleft()
                    if task.handle.set_running_or_notify_cancel():
                        self._running[task] = index
                        return task
                slot = self._slots[index]
                if slot is None or not slot.alive():
                    return _HEAL
                self._cond.wait(5.0)

    def _respawn(self, index: int) -> _Slot:
        old = self._slots[index]
        if old is not None:
            old.kill()
        slot = _Slot(self._ctx, self._target)
        self._slots[index] = slot
        # Take no job before the worker has imported its modules: that time is not the
        # job's. A worker that never gets ready is found dead (or too slow) by the job.
        ready_by = time.monotonic() + START_TIMEOUT_S
        with contextlib.suppress(OSError, EOFError):
            while not self._closed and time.monotonic() < ready_by:
                if slot.conn.poll(0.5):
                    slot.conn.recv()
                    break
        return slot

    def _serve(self, index: int, started: threading.Event) -> None:
        try:
            self._respawn(index)
        except Exception:
            log.exception("could not start worker %d of pool %s", index, self.name)
        finally:
            started.set()
        try:
            while True:
                task = self._take(index)
                if task is None:
                    break
                if task is _HEAL:
                    log.warning("replacing a dead idle worker", extra={"pool": self.name})
                    self._respawn(index)
                    continue
                try:
                    self._run(index, task)
                except BaseException as exc:  # never leave a job unresolved
                    _settle(task.handle, exc=exc)
                    log.exception("worker thread %d of pool %s failed", index, self.name)
                finally:
                    with self._cond:
                        self._running.pop(task, None)
        finally:
            slot = self._slots[index]
            if slot is not None:
                slot.kill()

    def _run(self, index: int, task: _Task) -> None:
        task.handle._mark_started()
        attempt = 1
        while True:
            slot = self._slots[index]
            if slot is None or not slot.alive():
                slot = self._respawn(index)
            ended, value = self._attempt(index, slot, task)
            if ended == "done":
                value.setdefault("outcome", "done")
                value["attempts"] = attempt
                value["worker_deaths"] = task.worker_deaths
                _settle(task.handle, value)
                return
            self._respawn(index)  # killed, or died: a fresh process for the next job
            if ended == "died":
                task.worker_deaths += 1
                if attempt <= self.retries and task.stop is None:
                    attempt += 1
                    continue
                out = worker_lost_job(task.envelope, attempt, value)
            elif ended == "timeout":
                out = timed_out_job(task.envelope, task.deadline or 0.0)
            elif task.stop == "closed":
                _settle(task.handle, exc=RuntimeError("the executor was closed"))
                return
            else:
                out = cancelled_job(task.envelope)
            out["attempts"] = attempt
            out["worker_deaths"] = task.worker_deaths
            _settle(task.handle, out)
            return

    def _attempt(self, index: int, slot: _Slot, task: _Task) -> tuple[str, Any]:
        """Run ``task`` once on ``slot``: ``(done, job dict)`` or ``(died|timeout|stopped, _)``."""
        wake_r = self._wake[index][0]
        try:
            # Blocking write from this thread: a large request waits for the worker to read.
            slot.conn.send(("job", task.envelope, task.prefix, task.progress is not None))
        except (OSError, ValueError) as exc:
            return "died", f"cannot reach the worker: {exc}"
        # Until the worker says it started (it may still be importing OR-Tools after a
        # restart), the wait is bounded by START_TIMEOUT_S on top of the deadline.
        limit = task.deadline if task.deadline is not None else math.inf
        ends_at = time.monotonic() + limit + START_TIMEOUT_S
        began = cpu_began = None
        while True:
            if task.stop is not None:
                return "stopped", None
            left = ends_at - time.monotonic()
            if left <= 0:
                if began is None:
                    return "timeout", None
                # The wall-clock deadline has passed: on a busy machine the job may have had
                # only part of a core, so it is stopped once it has also used the deadline
                # in CPU time of its own, or has run WALL_BACKSTOP times the deadline.
                now = time.monotonic()
                cpu = _cpu_time_s(slot.proc.pid)
                used = now - began if cpu is None or cpu_began is None else cpu - cpu_began
                backstop = began + WALL_BACKSTOP * limit
                if used >= limit or now >= backstop:
                    return "timeout", None
                ends_at = now + max(0.05, min(limit - used, backstop - now))
                continue
            ready = mpc.wait([slot.conn, slot.proc.sentinel, wake_r], timeout=min(left, 3600.0))
            if wake_r in ready:
                with contextlib.suppress(OSError):
                    os.read(wake_r, 512)
                continue
            readable = slot.conn in ready
            if not readable and slot.proc.sentinel in ready:
                with contextlib.suppress(OSError, EOFError):
                    readable = slot.conn.poll(0)  # the answer may precede the exit
            if readable:
                try:
                    # Blocking read: the whole answer, however large, or EOF if it died.
                    tag, payload = slot.conn.recv()
                except (EOFError, OSError) as exc:
                    slot.proc.join(timeout=1)
                    return "died", f"worker exited with code {slot.proc.exitcode} ({exc})"
                if tag == "started":
                    began, cpu_began = time.monotonic(), _cpu_time_s(slot.proc.pid)
                    ends_at = began + limit
                    continue
                if tag == "progress":
                    if task.progress is not None:
                        try:
                            task.progress(payload)
                        except Exception:
                            log.exception("progress hook failed")
                    continue
                return "done", payload
            if slot.proc.sentinel in ready:
                slot.proc.join(timeout=1)
                return "died", f"worker exited with code {slot.proc.exitcode}"


_HEAL: Any = object()  # _take's answer when this slot's idle worker died
_CLOCK_TICKS = os.sysconf("SC_CLK_TCK") if hasattr(os, "sysconf") else 100


def _cpu_time_s(pid: int | None) -> float | None:
    """CPU time (user + system, all threads) process ``pid`` has used; None if unknown."""
    if pid is None:
        return None
    try:
        with open(f"/proc/{pid}/stat", "rb") as stat:
            # Fields after the parenthesised command name (which may hold spaces).
            fields = stat.read().rsplit(b")", 1)[1].split()
        return (int(fields[11]) + int(fields[12])) / _CLOCK_TICKS
    except (OSError, IndexError, ValueError):  # not Linux, or the process is gone
        return None


# -- Dask ----------------------------------------------------------------------------------


class DaskExecutor(JobExecutor):
    """Jobs on a Dask cluster: a new ``LocalCluster``, or an existing one by address.

    Parameters
    ----------
    workers
        Worker processes of the ``LocalCluster`` (one thread each); default
        :func:`default_workers`. Ignored with ``scheduler``: the cluster's workers decide.
    scheduler
        Address of a running scheduler (``tcp://host:8786``); default the
        ``DRONEROUTE_DASK_SCHEDULER`` environment variable; if neither, a ``LocalCluster``
        on 127.0.0.1 is started and shut down by :meth:`close`.
    retries
        Dask ``retries`` for a job that raised. A worker lost mid-job is rescheduled by the
        scheduler itself (``distributed.scheduler.allowed-failures``, default 3); past that
        the job fails ``worker-lost``.
    connect_timeout
        Seconds to wait for ``scheduler``.

    Notes
    -----
    A deadline or ``cancel(id)`` resolves the job at once and releases its task; a task
    already running on a worker cannot be interrupted by Dask and finishes in the
    background (its answer is dropped). Progress updates are not forwarded from Dask.
    """

    kind: ExecutorKind = "dask"

    def __init__(
        self,
        workers: int | None = None,
        scheduler: str | None = None,
        retries: int = DEFAULT_RETRIES,
        connect_timeout: float = 10.0,
    ) -> None:
        from distributed import Client, LocalCluster

        if workers is not None and workers < 1:
            raise ValueError("workers must be at least 1")
        self.retries = retries
        self.scheduler = scheduler or os.environ.get(SCHEDULER_ENV) or None
        self._cluster = None
        if self.scheduler:
            self._client = Client(
                self.scheduler, timeout=connect_timeout, set_as_default=False
            )
        else:
            with warnings.catch_warnings():
                # The scheduler's HTTP endpoint (health, metrics) moves off a busy 8787 to a
                # free port on 127.0.0.1, with a warning that is noise here.
                warnings.filterwarnings("ignore", message="Port .* is already in use")
                self._cluster = LocalCluster(
                    n_workers=workers or default_workers(),
                    threads_per_worker=1,  # jobs are CPU-bound Python: one per process
                    processes=True,
                    host="127.0.0.1",  # never listen beyond this machine
                    dashboard_address=None,
                    silence_logs=logging.ERROR,
                )
            self._client = Client(self._cluster, set_as_default=False)
        # Dask cancels a task whose last Future is garbage-collected: hold each until done.
        # Keyed by handle, not job id: two submissions may share an id.
        self._live: dict[JobHandle, tuple[Any, JobHandle, Any]] = {}
        self._live_lock = threading.Lock()

    @property
    def capacity(self) -> int:
        try:
            return max(1, sum(self._client.nthreads().values()))
        except Exception:  # scheduler briefly unreachable: assume one slot, keep going
            return 1

    def describe(self) -> dict[str, Any]:
        info: dict[str, Any] = {"kind": self.kind, "workers": self.capacity}
        info["scheduler"] = self.scheduler or self._client.scheduler.address
        return info

    def submit(
        self,
        envelope: Any,
        deadline: float | None = None,
        *,
        progress: Progress | None = None,
        prefix: tuple[str, ...] = ("request",),
    ) -> JobHandle:
        handle = JobHandle(_job_id(envelope))
        fut = self._client.submit(
            run_timed, envelope, tuple(prefix), pure=False, retries=self.retries
        )
        timer = None
        if deadline is not None:
            # Dask queues the task; the deadline counts from submission, a safe upper bound
            # on its running time once the scheduler has a free worker.
            timer = threading.Timer(deadline, self._expire, args=(handle, deadline))
            timer.daemon = True
        with self._live_lock:
            self._live[handle] = (fut, handle, envelope)
        handle.add_done_callback(lambda h: h.cancelled() and fut.cancel())
        fut.add_done_callback(self._on_done(envelope, handle, timer))
        if timer is not None:
            timer.start()
        return handle

    def _drop(self, handle: JobHandle) -> tuple[Any, JobHandle, Any] | None:
        with self._live_lock:
            return self._live.pop(handle, None)

    def _expire(self, handle: JobHandle, deadline: float) -> None:
        entry = self._drop(handle)
        if entry is not None:
            fut, handle, envelope = entry
            _settle(handle, {**timed_out_job(envelope, deadline), "attempts": 1,
                             "worker_deaths": 0})
            with contextlib.suppress(Exception):
                fut.cancel()

    def cancel(self, job_id: str) -> bool:
        with self._live_lock:
            mine = [h for h in self._live if h.id == job_id]
            entries = [self._live.pop(h) for h in mine]
        for fut, handle, envelope in entries:
            _settle(handle, {**cancelled_job(envelope), "attempts": 1, "worker_deaths": 0})
            with contextlib.suppress(Exception):
                fut.cancel()
        return bool(entries)

    def _on_done(self, envelope: Any, handle: JobHandle, timer: Any) -> Callable[[Any], None]:
        from distributed.scheduler import KilledWorker

        def done(fut: Any) -> None:
            if timer is not None:
                timer.cancel()
            if self._drop(handle) is None:
                return  # already resolved: timed out or cancelled
            if fut.cancelled() or fut.status == "cancelled":
                handle.cancel() or _settle(handle, exc=cf.CancelledError())
                return
            try:
                result = fut.result()
            except KilledWorker as exc:
                _settle(handle, worker_lost_job(envelope, self.retries + 1, str(exc)))
            except BaseException as exc:
                _settle(handle, exc=exc)
            else:
                # Worker-loss reruns happen inside the scheduler, which does not say how many.
                result.update(outcome="done", attempts=1, worker_deaths=0)
                _settle(handle, result)

        return done

    def close(self) -> None:
        with self._live_lock:
            live = list(self._live.values())
            self._live.clear()
        for _, handle, _ in live:
            if not handle.cancel():
                _settle(handle, exc=RuntimeError("the executor was closed"))
        with contextlib.suppress(Exception):
            self._client.cancel([fut for fut, _, _ in live])
        with contextlib.suppress(Exception):
            self._client.close()
        if self._cluster is not None:
            with contextlib.suppress(Exception):
                self._cluster.close()


# -- construction --------------------------------------------------------------------------


def make_executor(
    kind: ExecutorKind = "process",
    workers: int | None = None,
    scheduler: str | None = None,
    retries: int = DEFAULT_RETRIES,
    name: str = "batch",
) -> JobExecutor:
    """Build an executor by name.

    Parameters
    ----------
    kind
        ``process`` (local killable processes) or ``dask``.
    workers
        Local worker processes (process pool or ``LocalCluster``); default the cores.
    scheduler
        Dask only: an existing scheduler's address (default ``DRONEROUTE_DASK_SCHEDULER``).
    retries
        Reruns of a job whose own worker died.
    name
        Label of a process pool in logs.

    Returns
    -------
    JobExecutor
        Close it (or use it as a context manager) to stop its workers.
    """
    if kind == "process":
        if scheduler:
            raise ValueError("a scheduler address needs the dask executor")
        return ProcessExecutor(workers, retries, name=name)
    if kind == "dask":
        return DaskExecutor(workers, scheduler, retries)
    raise ValueError(f"unknown executor {kind!r}: use process or dask")


def executor_from_env(
    workers: int | None = None,
    scheduler: str | None = None,
    retries: int = DEFAULT_RETRIES,
    name: str = "jobs",
) -> JobExecutor:
    """Dask on ``scheduler`` (default ``DRONEROUTE_DASK_SCHEDULER``) if set, else local processes.

    The service's job dispatcher and ``droneroute worker`` build their executor with this.
    """
    scheduler = scheduler or os.environ.get(SCHEDULER_ENV) or None
    if scheduler:
        return DaskExecutor(workers, scheduler, retries)
    return ProcessExecutor(workers, retries, name=name)

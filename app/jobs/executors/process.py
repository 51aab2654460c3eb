"""Killable local worker processes: :class:`ProcessExecutor` and the workers' side.

N long-lived worker processes, each owned by one thread of this process that feeds it
through a pipe with blocking reads and writes (see :mod:`app.jobs.executors`). Each worker
warms up (imports, compiled kernels) before it says ready, and takes no job before; every
message on the pipe is tagged (``MSG_*``) and read by its tag alone.
"""

from __future__ import annotations

import collections
import contextlib
import ctypes
import logging
import math
import multiprocessing as mp
import multiprocessing.connection as mpc
import os
import signal
import threading
import time
from collections.abc import Callable
from typing import Any

from app.jobs.executors.base import (
    DEFAULT_RETRIES,
    ExecutorKind,
    JobExecutor,
    JobHandle,
    Progress,
    Target,
    _ended,
    _job_id,
    _settle,
    cancelled_job,
    default_workers,
    pid_alive,
    run_timed,
    timed_out_job,
    worker_lost_job,
)
from app.problems import problem

PROGRESS_INTERVAL_S = 1.0
START_TIMEOUT_S = 120.0  # most a ready worker may take to say it started a job
RESPAWN_PAUSE_S = 1.0  # wait before starting again a worker that died while starting
WALL_BACKSTOP = 10.0  # a job is stopped after this many times its deadline in wall time
# warm_up() -> None: run once by each worker before it says it is ready; module-level too.
WarmUp = Callable[[], None]

# The pipe protocol between a ProcessExecutor and its workers. Every message is a
# ``(tag, payload)`` pair and each side acts on the tag alone, never on a message's place in
# the conversation: a worker's "ready" that arrives late can never be taken for a job's
# answer (issue 18: it was, and the job failed with a 500).
MSG_JOB = "job"  # parent -> worker: (MSG_JOB, envelope, prefix, wants_progress)
MSG_READY = "ready"  # worker -> parent, once: warmed up; payload {"warm_up_error": str|None}
MSG_STARTED = "started"  # worker -> parent: took the job; its deadline runs from here
MSG_PROGRESS = "progress"  # worker -> parent: a progress update (dict)
MSG_DONE = "done"  # worker -> parent: the job dict, the only message that ends a job

log = logging.getLogger("droneroute.executors")


# -- the local, killable process pool ------------------------------------------------------


def _die_with_parent(server_pid: int) -> None:
    # If the server is SIGKILLed its workers must not live on solving orphaned jobs (the
    # restarted server runs those jobs again). The signal follows the thread that started
    # us: the server's thread for this slot (spawn), or the fork server, which exits when
    # the server does (it reads EOF on its "alive" pipe). Linux only; elsewhere the closed
    # pipe ends the worker after its current job.
    with contextlib.suppress(Exception):
        libc = ctypes.CDLL("libc.so.6", use_errno=True)
        libc.prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
        if os.getppid() == 1 or not pid_alive(server_pid):  # it died before prctl took effect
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
            self.conn.send((MSG_PROGRESS, clean))


def default_warm_up() -> None:
    """The workers' warm-up: import every kind's modules and load the compiled kernels."""
    from app.jobs.runner import warm_up

    warm_up()


def worker_main(
    conn: Any, parent_pid: int, target: Target, warm_up: WarmUp | None = None,
    environ: dict[str, str] | None = None,
) -> None:
    """Loop of a worker process: warm up, say ready, then run jobs and send their answers.

    Every message is tagged (see ``MSG_*``); the parent sends no job before ``MSG_READY``.
    ``environ`` is the server's environment when it started this worker: a worker forked
    from the fork server would otherwise see the fork server's, as it was at its start.
    """
    _die_with_parent(parent_pid)
    if environ is not None:
        os.environ.clear()
        os.environ.update(environ)
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C stops the parent, which stops us
    error = None
    try:
        # Import routing and OR-Tools and load the compiled kernels now, before saying
        # ready, so that no timed job (and no plan after /readyz) pays for them.
        (warm_up or default_warm_up)()
    except Exception as exc:  # reported in the ready message; readiness shows it
        error = f"{type(exc).__name__}: {exc}"
    try:
        conn.send((MSG_READY, {"warm_up_error": error}))
    except (BrokenPipeError, OSError):
        return
    while True:
        try:
            message = conn.recv()
        except (EOFError, OSError):
            return
        if not (isinstance(message, tuple) and len(message) == 4 and message[0] == MSG_JOB):
            continue  # not a job: nothing else is sent to a worker
        _, envelope, prefix, wants_progress = message
        try:
            # The deadline runs from here, not from when the job was queued.
            conn.send((MSG_STARTED, None))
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
            conn.send((MSG_DONE, out))
        except (BrokenPipeError, OSError):
            return


PRELOAD = "app.jobs.preload"
"""What the fork server imports before it forks any worker (the whole warm-up)."""


def worker_context() -> Any:
    """The ``multiprocessing`` context workers start in: ``forkserver`` preloading
    :data:`PRELOAD` where the platform has it, else ``spawn``.

    Never plain fork: the caller may hold threads (SQLAlchemy, anyio, tqdm, a Dask client)
    that fork would copy in an arbitrary state. The fork server is a fresh, single-threaded
    process that imports the solver stack and loads the compiled kernels once; each worker
    forked from it starts warm at once, where a spawned one imports for seconds of CPU.
    """
    if "forkserver" not in mp.get_all_start_methods():
        return mp.get_context("spawn")
    ctx = mp.get_context("forkserver")
    ctx.set_forkserver_preload([PRELOAD])
    return ctx


def start_fork_server() -> None:
    """Start the workers' fork server now, so that it preloads the solver stack while the
    caller goes on importing its own (``droneroute serve`` calls this first of all).

    Returns at once; the first worker started waits for the preload to end. A no-op where
    there is no fork server (the workers are spawned) or it already runs.
    """
    ctx = worker_context()
    if ctx.get_start_method() == "forkserver":
        from multiprocessing import forkserver

        forkserver.ensure_running()


class _Slot:
    """One worker process, the parent's end of its pipe, and whether it said ready."""

    def __init__(self, ctx: Any, target: Target, warm_up: WarmUp | None) -> None:
        parent, child = ctx.Pipe(duplex=True)
        self.conn = parent
        self.proc = ctx.Process(
            target=worker_main, args=(child, os.getpid(), target, warm_up, dict(os.environ)),
            daemon=True,
        )
        self.proc.start()
        child.close()
        self.ready = False  # set once its MSG_READY arrived; no job is sent before
        self.warm_up_error: str | None = None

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
    warm_up
        What each worker runs once before it says ready (module level); default
        :func:`default_warm_up` (imports and compiled kernels). Tests pass one that waits
        for their signal, to make a worker start late.

    Notes
    -----
    The constructor starts the worker processes and returns without waiting for them to
    warm up: jobs submitted meanwhile queue until a worker is ready (their deadline counts
    from then). :meth:`readiness` and :meth:`wait_ready` tell when every worker is.
    """

    kind: ExecutorKind = "process"

    def __init__(
        self,
        workers: int | None = None,
        retries: int = DEFAULT_RETRIES,
        name: str = "batch",
        target: Target = run_timed,
        warm_up: WarmUp | None = None,
    ) -> None:
        if workers is not None and workers < 1:
            raise ValueError("workers must be at least 1")
        self.workers = workers or default_workers()
        self.retries = retries
        self.name = name
        self._target = target
        self._warm_up = warm_up
        self._ctx = worker_context()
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
        for event in started:  # each process spawned (not yet warm): _slots is filled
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

    @property
    def ready_workers(self) -> int:
        """Workers alive and warm (they said ready): each can take a job at once."""
        return sum(1 for s in self._slots if s is not None and s.ready and s.alive())

    def readiness(self) -> str:
        """``ok`` when every worker is alive and warm, else what is not (for /readyz)."""
        if self._closed:
            return "closed"
        slots = list(self._slots)
        failed = next((s.warm_up_error for s in slots if s is not None and s.warm_up_error),
                      None)
        if failed:
            return f"warm-up failed: {failed}"
        ready = sum(1 for s in slots if s is not None and s.ready and s.alive())
        if ready == self.workers:
            return "ok"
        dead = sum(1 for s in slots if s is None or not s.alive())
        starting = self.workers - ready - dead
        parts = [f"{n} {what}" for n, what in ((starting, "starting"), (dead, "dead")) if n]
        return f"{ready} of {self.workers} workers ready ({', '.join(parts)})"

    def healthy(self) -> bool:
        """True while open and every worker process is alive and warm."""
        return self.readiness() == "ok"

    def wait_ready(self, timeout: float | None = None) -> bool:
        """Block until every worker is ready (True) or ``timeout`` s passed (False)."""
        ends = math.inf if timeout is None else time.monotonic() + timeout
        with self._cond:
            while not self._closed and self.ready_workers < self.workers:
                left = ends - time.monotonic()
                if left <= 0:
                    return False
                self._cond.wait(min(left, 0.5))
        return not self._closed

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

    def _spawn(self, index: int) -> _Slot:
        old = self._slots[index]
        if old is not None:
            old.kill()
        slot = _Slot(self._ctx, self._target, self._warm_up)
        self._slots[index] = slot
        return slot

    def _respawn(self, index: int, stop: Callable[[], bool] | None = None) -> _Slot | None:
        """A fresh, ready worker in slot ``index``; None if ``stop()`` or close came first."""
        return self._wait_ready(index, self._spawn(index), stop)

    def _wait_ready(
        self, index: int, slot: _Slot, stop: Callable[[], bool] | None = None
    ) -> _Slot | None:
        """Wait for ``slot``'s worker to say ready; None if ``stop()`` or close came first.

        No job is sent before the worker's ``MSG_READY``, however long its warm-up takes
        (a slow one keeps its slot out of service; the jobs go to the others). A worker
        that dies while starting is started again after ``RESPAWN_PAUSE_S``.
        """
        stopped = stop or (lambda: False)
        wake_r = self._wake[index][0]
        while not (self._closed or stopped()):
            ready = mpc.wait([slot.conn, slot.proc.sentinel, wake_r])
            if wake_r in ready:
                with contextlib.suppress(OSError):
                    os.read(wake_r, 512)
                continue
            message = None
            if slot.conn in ready:
                with contextlib.suppress(OSError, EOFError):
                    message = slot.conn.recv()
            if isinstance(message, tuple) and message and message[0] == MSG_READY:
                payload = message[1] if len(message) > 1 else None
                if isinstance(payload, dict) and payload.get("warm_up_error"):
                    slot.warm_up_error = str(payload["warm_up_error"])
                    log.error("worker %d of pool %s could not warm up: %s", index, self.name,
                              slot.warm_up_error)
                with self._cond:
                    slot.ready = True
                    self._cond.notify_all()
                return slot
            if message is not None:
                log.warning("ignoring a %r message from a starting worker", message[:1])
                continue
            if slot.alive() and slot.proc.sentinel not in ready:
                continue
            slot.proc.join(timeout=1)
            log.warning("worker %d of pool %s exited with code %s while starting; retrying",
                        index, self.name, slot.proc.exitcode)
            with contextlib.suppress(OSError):
                mpc.wait([wake_r], timeout=RESPAWN_PAUSE_S)
            if not (self._closed or stopped()):
                slot = self._spawn(index)
        return None

    def _serve(self, index: int, started: threading.Event) -> None:
        try:
            self._spawn(index)
        except Exception:
            log.exception("could not start worker %d of pool %s", index, self.name)
        finally:
            started.set()
        try:
            while True:
                slot = self._slots[index]
                if slot is not None and slot.alive() and not slot.ready:
                    # Warm up in parallel with the caller (the server answers meanwhile):
                    # this slot takes no job until its worker said ready.
                    self._wait_ready(index, slot)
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
        stop = lambda: task.stop is not None  # noqa: E731
        while True:
            slot = self._slots[index]
            if slot is None or not slot.alive():
                slot = self._respawn(index, stop)
            elif not slot.ready:  # restarted after the last attempt: let it warm up
                slot = self._wait_ready(index, slot, stop)
            if slot is None:  # cancelled or closed while a worker warmed up
                ended, value = "stopped", None
            else:
                ended, value = self._attempt(index, slot, task)
            if ended == "done":
                value["outcome"] = value.get("outcome") or "done"
                value["attempts"] = attempt
                value["worker_deaths"] = task.worker_deaths
                _settle(task.handle, value)
                return
            if slot is not None:
                # Killed, or died: start a fresh process for the next job, but answer this
                # one now (the new worker warms up while the slot waits for its next job).
                self._spawn(index)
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
            slot.conn.send((MSG_JOB, task.envelope, task.prefix, task.progress is not None))
        except (OSError, ValueError) as exc:
            return "died", f"cannot reach the worker: {exc}"
        # The worker is warm (it said ready), so it says it started at once; until it
        # does, the wait is bounded by START_TIMEOUT_S on top of the deadline.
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
                    message = slot.conn.recv()
                except (EOFError, OSError) as exc:
                    slot.proc.join(timeout=1)
                    return "died", f"worker exited with code {slot.proc.exitcode} ({exc})"
                tag, payload = message if isinstance(message, tuple) and len(message) == 2 \
                    else (None, None)
                if tag == MSG_STARTED:
                    began, cpu_began = time.monotonic(), _cpu_time_s(slot.proc.pid)
                    ends_at = began + limit
                elif tag == MSG_PROGRESS:
                    if task.progress is not None:
                        try:
                            task.progress(payload)
                        except Exception:
                            log.exception("progress hook failed")
                elif tag == MSG_DONE and isinstance(payload, dict):
                    return "done", payload
                elif tag == MSG_DONE:
                    return "done", _ended(task.envelope, "done", "failed", problem(
                        500, "Internal error", "the worker answered no job dict",
                        "internal-error"))
                else:  # a control message (a late "ready") or noise: never an answer
                    log.warning("ignoring a %r message from worker %d of pool %s",
                                tag, index, self.name)
                continue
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

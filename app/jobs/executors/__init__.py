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

A :class:`ProcessExecutor` returns from its constructor at once: its workers warm up
(imports, compiled kernels) in the background and each takes no job before its tagged
``ready`` message (``process.MSG_*``; every message on the pipe is read by its tag, so a
late ``ready`` is never taken for an answer). ``readiness()`` and ``wait_ready()`` say when
all are warm; the service's ``/readyz`` waits for that.

Every executor runs :func:`run_timed` (``app.jobs.runner.run_job`` plus wall-clock
timings): an envelope of plain JSON, or a :class:`ParsedJob` (a request model validated
where it came in, pickled as it is, never validated again), in; plain JSON out. No
OR-Tools object is ever pickled and a Dask worker needs only ``droneroute`` installed.
"""

from __future__ import annotations

import os

from app.jobs.executors.base import (
    DEFAULT_RETRIES,
    SCHEDULER_ENV,
    ExecutorKind,
    JobExecutor,
    JobHandle,
    JobLimits,
    ParsedJob,
    Progress,
    RawJob,
    Target,
    cancelled_job,
    default_workers,
    job_deadline,
    pid_alive,
    run_timed,
    timed_out_job,
    worker_lost_job,
)
from app.jobs.executors.dask import DaskExecutor
from app.jobs.executors.process import (
    ProcessExecutor,
    WarmUp,
    default_warm_up,
    worker_main,
)

__all__ = [
    "DEFAULT_RETRIES",
    "SCHEDULER_ENV",
    "DaskExecutor",
    "ExecutorKind",
    "JobExecutor",
    "JobHandle",
    "JobLimits",
    "ParsedJob",
    "ProcessExecutor",
    "Progress",
    "RawJob",
    "Target",
    "WarmUp",
    "cancelled_job",
    "default_warm_up",
    "default_workers",
    "executor_from_env",
    "job_deadline",
    "make_executor",
    "pid_alive",
    "run_timed",
    "timed_out_job",
    "worker_lost_job",
    "worker_main",
]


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

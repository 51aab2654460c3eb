"""Jobs on a Dask cluster: :class:`DaskExecutor` (``distributed`` is imported on use).

Dask cannot kill a running task, so a deadline or a cancel resolves the job at once and
the task's late answer is dropped (see :mod:`app.jobs.executors`).
"""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import logging
import os
import threading
import warnings
from collections.abc import Callable
from typing import Any

from app.jobs.executors.base import (
    DEFAULT_RETRIES,
    SCHEDULER_ENV,
    ExecutorKind,
    JobExecutor,
    JobHandle,
    Progress,
    _job_id,
    _settle,
    cancelled_job,
    default_workers,
    run_timed,
    timed_out_job,
    worker_lost_job,
)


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

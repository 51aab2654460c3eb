"""The execution interface every executor implements, and what all of them share.

:class:`JobExecutor` (``submit(envelope, deadline)`` → :class:`JobHandle`, ``cancel(id)``,
``close()``), :func:`run_timed` (the job function every executor ships to its workers),
the deadlines of jobs (:class:`JobLimits`, :func:`job_deadline`) and the job dicts of jobs
that ended without an answer of their own (timeout, cancelled, worker lost). The contract
is in :mod:`app.jobs.executors`; the executors are in ``process`` and ``dask``.
"""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import math
import os
import socket
import threading
import uuid
from collections.abc import Callable
from dataclasses import dataclass, field
from datetime import UTC, datetime
from typing import Any, Literal

from app.jobs.parsed import ParsedJob, RawJob, capped
from app.problems import problem

SCHEDULER_ENV = "DRONEROUTE_DASK_SCHEDULER"
DEFAULT_RETRIES = 2
ExecutorKind = Literal["process", "dask"]
Progress = Callable[[dict[str, Any]], None]
# target(envelope, prefix, progress) -> job dict; module-level, so a spawned worker imports it.
Target = Callable[[Any, tuple[str, ...], Progress | None], dict[str, Any]]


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
    ``max_time_limit_s``; a deterministic plan too: the limit is its hard cap) plus
    ``grace_s`` and a tenth of the limit for building the model and pricing the answer; any
    other job gets ``energy_time_limit_s``. Past the deadline the job's worker is killed and
    the job fails ``timeout``.
    """
    if isinstance(envelope, ParsedJob):
        return _parsed_deadline(envelope, limits)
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
    return envelope, _plan_deadline(limit, limits)


def _plan_deadline(limit: float, limits: JobLimits) -> float:
    """The hard deadline of a plan or evaluate job whose (capped) time limit is ``limit``."""
    # The solve stops itself by its limit, a deterministic one too (its work is sized to
    # end well inside it, the limit its hard cap: routing.model.budget); the kill comes
    # after the grace and a tenth of the limit. This is routing.model.budget.kill_after_s
    # (a test holds them equal), not imported: the API process does not load routing.
    limit = max(limit, 0.0)
    return limit + limits.grace_s + 0.1 * limit


def _parsed_deadline(job: ParsedJob, limits: JobLimits) -> tuple[ParsedJob, float]:
    """:func:`job_deadline` of a validated request: the same rule, read from the model."""
    job, limit = capped(job, limits.max_time_limit_s)
    if limit is None:
        return job, min(limits.energy_time_limit_s, limits.max_time_limit_s)
    return job, _plan_deadline(limit, limits)


# -- results that did not come from the job ------------------------------------------------


def _ended(envelope: Any, outcome: str, status: str, error: dict | None) -> dict[str, Any]:
    if isinstance(envelope, ParsedJob | RawJob):
        env: dict[str, Any] = {"id": envelope.id, "kind": envelope.kind}
    else:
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


def pid_alive(pid: int) -> bool:
    """True while a process ``pid`` exists on this host (ours to signal or not)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # exists, but not ours to signal
        return True
    return True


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
    if isinstance(envelope, ParsedJob | RawJob):
        job_id = envelope.id
    else:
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

"""The job repository: every state change of a job is one conditional UPDATE.

A job moves ``queued → running → succeeded | failed``, or to ``cancelled`` from either of
the first two. Each transition is ``UPDATE ... WHERE status = <expected>``, so when two
actors race (a worker finishing while a client cancels, two dispatchers claiming the same
job) exactly one wins, and a job reaches its final state exactly once.

Jobs belong to the API key that submitted them: reads, listings, cancellation and
Idempotency-Key replays take the key's hash (:func:`key_hash`) and see only its jobs. A
database fault (a locked or read-only file, a full disk, a corrupt file, a lost server) is
raised as :class:`StoreUnavailable`, never answered as "no such job".
"""

from __future__ import annotations

import contextlib
import dataclasses
import datetime as dt
import functools
import hashlib
import json
import os
import threading
import time
import uuid
from collections.abc import Callable, Iterator
from typing import Any, ParamSpec, TypeVar

from pydantic import BaseModel, Field, PrivateAttr
from sqlalchemy import Engine, Text, and_, case, cast, delete, func, or_, select, text, update
from sqlalchemy.exc import DBAPIError, IntegrityError
from sqlalchemy.exc import TimeoutError as PoolTimeout

from app.db import JobRow, ProbeRow, init_db, make_engine, sqlite_path
from app.problems import problem

FINAL = ("succeeded", "failed", "cancelled")
UNFINISHED = ("queued", "running")
# Lifetime of the fail-fast window after a failed write (s): see JobStore._guard.
_WRITE_FAULT_HOLD_S = 1.0

P = ParamSpec("P")
R = TypeVar("R")


def utcnow() -> dt.datetime:
    """Timezone-aware now, UTC."""
    return dt.datetime.now(dt.UTC)


def _aware(value: dt.datetime | None) -> dt.datetime | None:
    # SQLite hands datetimes back naive; they were written as UTC.
    if value is not None and value.tzinfo is None:
        return value.replace(tzinfo=dt.UTC)
    return value


def key_hash(api_key: str | bytes | None) -> str:
    """The owner tag of jobs submitted with ``api_key``: its SHA-256, ``""`` without a key.

    Only the hash is stored, so a copy of the database does not hand out working keys.
    """
    if not api_key:
        return ""
    raw = api_key.encode() if isinstance(api_key, str) else api_key
    return hashlib.sha256(raw).hexdigest()


def body_hash(kind: str, request: Any, job_id: str | None) -> str:
    """Canonical hash of a submission, to tell a retry from a different body."""
    blob = json.dumps(
        {"kind": kind, "request": request, "id": job_id}, sort_keys=True, separators=(",", ":")
    )
    return hashlib.sha256(blob.encode()).hexdigest()


class JobRecord(BaseModel):
    """A stored job as the API shows it (``GET /v1/jobs/{id}``)."""

    id: str = Field(description="Job id.")
    kind: str = Field(description="optimum, range, mission, curve or plan.")
    status: str = Field(description="queued, running, succeeded, failed or cancelled.")
    created_at: dt.datetime = Field(description="When the job was accepted (UTC).")
    started_at: dt.datetime | None = Field(None, description="When it last started (UTC).")
    finished_at: dt.datetime | None = Field(None, description="When it ended (UTC).")
    attempts: int = Field(0, description="How many times a worker has started it.")
    duration_s: float | None = Field(None, description="Solve wall time (s).")
    result: dict[str, Any] | None = Field(
        None, description="The response body of the matching endpoint (succeeded only)."
    )
    error: dict[str, Any] | None = Field(
        None, description="An RFC 9457 problem (failed or cancelled only)."
    )
    progress: dict[str, Any] | None = Field(
        None,
        description="While a plan job runs: its latest `best_objective`, `elapsed_s` (s) and "
        "`phase`, updated about once a second.",
    )
    # The row's key in the store (the dispatcher's name for the job); see JobRow.public_id.
    _key: str = PrivateAttr("")

    @property
    def store_key(self) -> str:
        """The job's key in the store (what the dispatcher and workers call it)."""
        return self._key or self.id

    def _keyed(self, key: str) -> JobRecord:
        self._key = key
        return self

    @classmethod
    def listed(cls, row: Any, **more: Any) -> JobRecord:
        """A listing's view of a row holding only the ``_LISTED`` columns (no result);
        ``more`` adds the other fields."""
        return cls(
            id=getattr(row, "public_id", None) or row.id,
            kind=row.kind,
            status=row.status,
            created_at=_aware(row.created_at),
            started_at=_aware(row.started_at),
            finished_at=_aware(row.finished_at),
            attempts=row.attempts or 0,
            duration_s=row.duration_s,
            error=row.error,
            **more,
        )._keyed(row.id)

    @classmethod
    def of(cls, row: JobRow) -> JobRecord:
        """The API view of a stored row."""
        # Only a running job's progress is news; a finished job has its result.
        progress = row.progress if row.status == "running" else None
        return cls.listed(row, result=row.result, progress=progress)


# The columns a listing shows (JobRecord.listed).
_LISTED = ("id", "public_id", "kind", "status", "created_at", "started_at", "finished_at",
           "attempts", "duration_s", "error")


class Claimed(BaseModel):
    """A job a dispatcher has just claimed, with what it needs to run it."""

    id: str
    kind: str
    request: dict[str, Any]
    attempts: int
    request_text: str | None = None
    """The request as the store holds it, JSON text (validated from this, not re-encoded)."""


class IdempotencyConflict(Exception):
    """The Idempotency-Key was used before with a different body."""

    def __init__(self, key: str, job_id: str) -> None:
        super().__init__(key)
        self.key = key
        self.job_id = job_id


class JobIdConflict(Exception):
    """A job with the caller's id already exists.

    ``same_body`` says whether it is the caller's own identical job (sent again under a new
    Idempotency-Key), so the answer can say "this job exists" rather than "a different one".
    """

    def __init__(self, job_id: str, same_body: bool = False) -> None:
        super().__init__(job_id)
        self.same_body = same_body


class QueueFull(Exception):
    """A submission would take a key (``scope="key"``) or the server (``"global"``) past its
    queue limit; nothing was stored.

    ``count`` is the caller's (or everyone's) unfinished jobs, ``limit`` the bound it hit.
    """

    def __init__(self, scope: str, count: int, limit: int, reason: str) -> None:
        super().__init__(reason)
        self.scope = scope
        self.count = count
        self.limit = limit
        self.reason = reason


@dataclasses.dataclass(frozen=True, slots=True)
class QueueLimits:
    """Admission bounds checked in the same transaction as a job's insert.

    Parameters
    ----------
    per_key
        Most unfinished jobs of one API key.
    total
        Most unfinished jobs over all keys.
    """

    per_key: int
    total: int

    def share(self, others: int) -> int:
        """Most unfinished jobs one key may hold while ``others`` other keys have some.

        ``ceil(total / (others + 2))``: the global queue split between the keys waiting and
        one more, so that a newcomer finds room, and one key never fills the queue.
        """
        return max(1, min(self.per_key, -(-self.total // (others + 2))))


class StoreUnavailable(Exception):
    """The database cannot answer now (locked, read-only, full, corrupt or unreachable).

    Says nothing about whether a job exists: the HTTP layer answers 503 with Retry-After.
    """


def _guarded(method: Callable[P, R]) -> Callable[P, R]:
    """Run a store method; turn database faults into :class:`StoreUnavailable`."""

    @functools.wraps(method)
    def run(*args: P.args, **kwargs: P.kwargs) -> R:
        self: JobStore = args[0]  # type: ignore[assignment]
        writes = method.__name__ in _WRITES
        if writes and time.monotonic() < self._write_fault_until:
            # A write just failed: answer at once instead of waiting out another lock
            # timeout, so a burst of submits cannot hold every threadpool thread.
            raise StoreUnavailable(self._write_fault)
        try:
            if not self._initialised and method.__name__ != "init":
                # Not created yet (the database was missing or read-only at start-up):
                # every call tries again, so the service heals once the database is back.
                self.init()
            return method(*args, **kwargs)
        except IntegrityError:
            raise
        except OSError as exc:  # the database's folder cannot be made
            raise StoreUnavailable(f"job store unavailable: {exc}") from exc
        except (DBAPIError, PoolTimeout) as exc:
            reason = _reason(exc)
            if writes:
                with self._lock:
                    self._write_fault = reason
                    self._write_fault_until = time.monotonic() + _WRITE_FAULT_HOLD_S
            raise StoreUnavailable(reason) from exc

    return run


def _reason(exc: Exception) -> str:
    orig = getattr(exc, "orig", None) or exc
    text_ = str(orig).splitlines()[0] if str(orig) else type(orig).__name__
    return f"job store unavailable: {text_}"


# Methods that write (the fail-fast window applies to them only; reads may still work).
_WRITES = frozenset(
    "submit cancel claim finish heartbeat release recover purge set_progress worker_lost "
    "probe".split()
)


class JobStore:
    """Jobs in a SQL database (SQLite or PostgreSQL); every method is thread-safe.

    Parameters
    ----------
    url_or_engine
        A SQLAlchemy URL or an engine.
    """

    def __init__(self, url_or_engine: str | Engine, busy_timeout_s: float = 2.0) -> None:
        self.engine = (
            make_engine(url_or_engine, busy_timeout_s)
            if isinstance(url_or_engine, str)
            else url_or_engine
        )
        self._lock = threading.Lock()
        self._write_fault = ""
        self._write_fault_until = 0.0
        self._probe: tuple[float, str | None] = (-1e18, None)
        self._initialised = False
        self._path = sqlite_path(self.engine)
        # (device, inode) of the SQLite file, or the jobs table's OID on PostgreSQL, as
        # opened at init: a commit only counts once it is known to have landed there.
        self._identity: tuple[int, ...] | None = None

    @_guarded
    def init(self) -> None:
        """Create or migrate the schema, and note which database file (or table) it is."""
        if self._path is not None:
            self._path.parent.mkdir(parents=True, exist_ok=True)
        init_db(self.engine)
        self._identity = self._current_identity()
        self._initialised = True

    def try_init(self) -> str | None:
        """:meth:`init`, answering why it failed instead of raising (None: done).

        The service starts even when its database is missing or read-only; it is then not
        ready, and every store call tries to initialise again.
        """
        try:
            self.init()
        except StoreUnavailable as exc:
            return str(exc)
        return None

    def _current_identity(self) -> tuple[int, ...] | None:
        if self._path is not None:
            st = os.stat(self._path)
            return (st.st_dev, st.st_ino)
        if self.engine.dialect.name == "postgresql":
            with self.engine.connect() as conn:
                return (int(conn.execute(text("SELECT 'jobs'::regclass::oid")).scalar()),)
        return None

    def verify_identity(self) -> None:
        """Raise :class:`StoreUnavailable` unless the database is still the one opened.

        A SQLite file deleted (or replaced) under the running server still takes commits
        through the open connections, into a file no restart will see: every 202 must be
        preceded by this check, and readiness fails with it.
        """
        if self._identity is None:
            return
        try:
            now = self._current_identity()
        except FileNotFoundError:
            now = None
        except DBAPIError:
            now = None
        if now != self._identity:
            where = str(self._path) if self._path is not None else "the jobs table"
            raise StoreUnavailable(
                f"job store unavailable: {where} was removed or replaced since the server "
                "opened it; jobs committed now would be lost, restart the server"
            )

    def dispose(self) -> None:
        """Close pooled connections."""
        self.engine.dispose()

    def ping(self) -> None:
        """Raise unless the database answers."""
        with self.engine.connect() as conn:
            conn.execute(text("SELECT 1"))

    def check(self, max_age_s: float = 1.0) -> str | None:
        """None when the store reads and writes; otherwise why not. Cached ``max_age_s``.

        A real write (one row of ``store_probe`` rewritten) and a read of the jobs index:
        a read-only or full disk, a held lock and a corrupt file all fail it, where
        ``SELECT 1`` would still succeed.
        """
        at, outcome = self._probe
        if time.monotonic() - at < max_age_s:
            return outcome
        try:
            self.probe()
            outcome = None
        except StoreUnavailable as exc:
            outcome = str(exc)
        except Exception as exc:  # readiness reports any failure, never raises
            outcome = f"job store unavailable: {type(exc).__name__}"
        self._probe = (time.monotonic(), outcome)
        return outcome

    @_guarded
    def probe(self) -> None:
        """Write the probe row and read the newest job; raise :class:`StoreUnavailable`."""
        self.verify_identity()
        now = utcnow()
        with self.engine.begin() as conn:
            n = conn.execute(
                update(ProbeRow).where(ProbeRow.id == 1).values(at=now)
            ).rowcount
            if n == 0:
                conn.execute(ProbeRow.__table__.insert().values(id=1, at=now))
            conn.execute(
                select(JobRow.id).order_by(JobRow.created_at.desc()).limit(1)
            ).first()

    # -- submission and reads -------------------------------------------------------------

    @_guarded
    def submit(
        self,
        kind: str,
        request: dict[str, Any],
        job_id: str | None = None,
        idempotency_key: str | None = None,
        owner_key: str = "",
        limits: QueueLimits | None = None,
    ) -> tuple[JobRecord, bool]:
        """Store a queued job; return it and whether it is new.

        A repeated ``idempotency_key`` of the same ``owner_key`` (a :func:`key_hash`) with
        the same body returns the first job (``False``); with another body it raises
        :class:`IdempotencyConflict`. Another key's Idempotency-Key never matches. A
        repeated caller ``job_id`` is treated the same way, raising :class:`JobIdConflict`
        if the body (or the owner) differs.

        With ``limits``, the queue is counted and the job inserted in one transaction that
        holds the database's write lock from its first statement (SQLite ``BEGIN
        IMMEDIATE``, a PostgreSQL transaction-level advisory lock), so concurrent
        submissions cannot all pass the count: :class:`QueueFull` when the caller's share
        or the global queue is full. The answer is returned only once the commit is known
        to be in the database file opened at start (see :meth:`verify_identity`).
        """
        digest = body_hash(kind, request, job_id)
        scoped_key = _scoped(owner_key, idempotency_key)
        public = job_id or uuid.uuid4().hex
        stored = _stored_id(owner_key, public)
        row = JobRow(
            id=stored,
            public_id=public if stored != public else None,
            kind=kind,
            status="queued",
            request=request,
            idempotency_key=scoped_key,
            body_hash=digest,
            created_at=utcnow(),
            attempts=0,
            key_hash=owner_key,
            worker_deaths=0,
        )
        table = JobRow.__table__
        try:
            with self._admission() as conn:
                earlier, via = self._earlier(conn, scoped_key, job_id, owner_key)
                if earlier is None:
                    if limits is not None:
                        _admit(conn, owner_key, limits)
                    conn.execute(table.insert().values(**_columns(row)))
        except IntegrityError:
            # Raced a submission of the same id or key on a store without the lock.
            with self.engine.connect() as conn:
                earlier, via = self._earlier(conn, scoped_key, job_id, owner_key)
            if earlier is None:
                # A row of that key exists that the caller may not see (a job stored under
                # another owner before ids had namespaces): refuse without saying whose.
                raise JobIdConflict(job_id or "") from None
        self.verify_identity()
        if earlier is None:
            return JobRecord.of(row), True
        return self._replay(earlier, via, digest, owner_key, idempotency_key, job_id), False

    def _admission(self) -> Any:
        """A transaction holding the write lock that serialises admissions."""
        if self.engine.dialect.name == "sqlite":
            return _immediate_begin(self.engine)
        return _locked_begin(self.engine)

    @staticmethod
    def _earlier(
        conn: Any, scoped_key: str | None, job_id: str | None, owner_key: str
    ) -> tuple[Any, str]:
        """The caller's row an Idempotency-Key (``"key"``) or caller id (``"id"``) names.

        Only ``owner_key``'s jobs: another key's job of the same id is not found (its id
        lives in another namespace), so a submission never learns that it exists."""
        table = JobRow.__table__
        if scoped_key is not None:
            first = conn.execute(
                select(table).where(JobRow.idempotency_key == scoped_key)
            ).first()
            if first is not None:
                return first, "key"
        if job_id is not None:
            named = select(table).where(_named(job_id, owner_key), *_owned(owner_key))
            return conn.execute(named).first(), "id"
        return None, ""

    @staticmethod
    def _replay(
        earlier: Any, via: str, digest: str, owner_key: str, idempotency_key: str | None,
        job_id: str | None,
    ) -> JobRecord:
        """The earlier job when this submission repeats it; else the conflict it is."""
        if via == "key":
            if earlier.body_hash != digest:
                    raise IdempotencyConflict(idempotency_key or "", earlier.id)
            return JobRecord.of(earlier)
        mine = (earlier.key_hash or "") == owner_key
        if mine and earlier.body_hash == digest and idempotency_key is None:
            return JobRecord.of(earlier)
        raise JobIdConflict(job_id or earlier.id,
                            same_body=mine and earlier.body_hash == digest)

    def _get_row_record(self, job_id: str) -> JobRecord:
        record = self.get(job_id)
        assert record is not None
        return record

    @_guarded
    def get(self, job_id: str, owner_key: str | None = None) -> JobRecord | None:
        """The job, or None when there is none (of ``owner_key``, when given)."""
        with self.engine.connect() as conn:
            row = conn.execute(
                select(JobRow.__table__).where(_named(job_id, owner_key), *_owned(owner_key))
            ).first()
        return JobRecord.of(row) if row is not None else None  # type: ignore[arg-type]

    @_guarded
    def list(
        self,
        status: str | None = None,
        limit: int = 50,
        offset: int = 0,
        owner_key: str | None = None,
    ) -> tuple[list[JobRecord], int]:
        """A page of jobs (of ``owner_key``, when given), newest first, and the total.

        Only the listing's columns are read (no ``request``, ``result`` or ``progress``):
        stored results can be hundreds of kilobytes each, and a listing shows none.
        """
        where = [JobRow.status == status] if status else []
        where += _owned(owner_key)
        with self.engine.connect() as conn:
            total = conn.execute(select(func.count()).select_from(JobRow).where(*where)).scalar()
            rows = conn.execute(
                select(*(getattr(JobRow, c) for c in _LISTED))
                .where(*where)
                .order_by(JobRow.created_at.desc(), JobRow.id.desc())
                .limit(limit)
                .offset(offset)
            ).all()
        return [JobRecord.listed(r) for r in rows], int(total or 0)

    @_guarded
    def count_by_status(self) -> dict[str, int]:
        """Number of stored jobs by status."""
        with self.engine.connect() as conn:
            rows = conn.execute(select(JobRow.status, func.count()).group_by(JobRow.status)).all()
        return {status: int(n) for status, n in rows}

    @_guarded
    def count_unfinished(self, owner_key: str | None = None) -> int:
        """Queued and running jobs (of ``owner_key``, when given): the queue's length."""
        with self.engine.connect() as conn:
            n = conn.execute(
                select(func.count())
                .select_from(JobRow)
                .where(JobRow.status.in_(UNFINISHED), *_owned(owner_key))
            ).scalar()
        return int(n or 0)

    # -- transitions ----------------------------------------------------------------------

    @_guarded
    def cancel(
        self, job_id: str, owner_key: str | None = None
    ) -> tuple[JobRecord | None, str | None]:
        """Cancel a queued or running job (of ``owner_key``); return it and its status before."""
        for _ in range(3):
            before = self.get(job_id, owner_key)
            if before is None or before.status in FINAL:
                return before, before.status if before else None
            now = utcnow()
            body = problem(409, "Cancelled", "the job was cancelled by a client", "cancelled")
            with self.engine.begin() as conn:
                n = conn.execute(
                    update(JobRow)
                    .where(JobRow.id == before.store_key, JobRow.status == before.status)
                    .values(status="cancelled", finished_at=now, error=body)
                ).rowcount
            if n == 1:
                return self.get(before.store_key), before.status
        # Lost three races in a row: report the state as it now stands.
        after = self.get(job_id, owner_key)
        return after, after.status if after else None

    @_guarded
    def claim(self, owner: str) -> Claimed | None:
        """Atomically move the oldest queued job to running, owned by ``owner``."""
        oldest = (
            select(JobRow.id)
            .where(JobRow.status == "queued")
            .order_by(JobRow.created_at, JobRow.id)
            .limit(1)
            .scalar_subquery()
        )
        now = utcnow()
        for _ in range(5):
            with self.engine.begin() as conn:
                row = conn.execute(
                    update(JobRow)
                    .where(JobRow.id == oldest, JobRow.status == "queued")
                    .values(
                        status="running",
                        # A job submitted after `now` was read can still be the one claimed:
                        # it never starts before it was created.
                        started_at=case((JobRow.created_at > now, JobRow.created_at), else_=now),
                        heartbeat_at=now,
                        owner=owner,
                        attempts=JobRow.attempts + 1,
                    )
                    .returning(JobRow.id, JobRow.kind, JobRow.request, JobRow.attempts,
                               cast(JobRow.request, Text).label("request_text"))
                ).first()
            if row is not None:
                return Claimed(id=row.id, kind=row.kind, request=row.request,
                               attempts=row.attempts, request_text=row.request_text)
            with self.engine.connect() as conn:
                if conn.execute(select(oldest)).scalar() is None:
                    return None
            # Another dispatcher took that job between our select and update: try the next.
        return None

    @_guarded
    def finish(
        self,
        job_id: str,
        owner: str,
        status: str,
        result: dict | None = None,
        error: dict | None = None,
        duration_s: float | None = None,
    ) -> bool:
        """Record the outcome of a running job we own; False if it was cancelled meanwhile."""
        with self.engine.begin() as conn:
            n = conn.execute(
                update(JobRow)
                .where(JobRow.id == job_id, JobRow.status == "running", JobRow.owner == owner)
                .values(
                    status=status,
                    result=result,
                    error=error,
                    finished_at=utcnow(),
                    duration_s=duration_s,
                )
            ).rowcount
        return n == 1

    @_guarded
    def set_progress(self, job_id: str, progress: dict[str, Any]) -> bool:
        """Record a running job's progress (``{"best_objective", "elapsed_s", "phase"}``).

        Returns False when the job is no longer running (the update is dropped).
        """
        with self.engine.begin() as conn:
            n = conn.execute(
                update(JobRow)
                .where(JobRow.id == job_id, JobRow.status == "running")
                .values(progress=progress)
            ).rowcount
        return n == 1

    @_guarded
    def worker_lost(
        self, job_id: str, owner: str, max_attempts: int, error: dict | None = None
    ) -> str | None:
        """The job's own worker process died: count it, queue the job again or fail it.

        Only this counts towards ``max_attempts``; a server that dies while running the job
        (see :meth:`recover`) does not. Returns the job's new status, or None when it was
        not running under ``owner`` (cancelled meanwhile).
        """
        body = error or problem(
            500,
            "Job abandoned",
            f"the job's worker process died {max_attempts} times while running it; "
            "it is not retried again",
            "abandoned",
        )
        mine = and_(JobRow.id == job_id, JobRow.status == "running", JobRow.owner == owner)
        deaths = func.coalesce(JobRow.worker_deaths, 0) + 1
        with self.engine.begin() as conn:
            n = conn.execute(
                update(JobRow)
                .where(mine, deaths >= max_attempts)
                .values(
                    status="failed",
                    error=body,
                    finished_at=utcnow(),
                    worker_deaths=deaths,
                    progress=None,
                )
            ).rowcount
            if n:
                return "failed"
            n = conn.execute(
                update(JobRow)
                .where(mine)
                .values(
                    status="queued",
                    owner=None,
                    heartbeat_at=None,
                    worker_deaths=deaths,
                    progress=None,
                )
            ).rowcount
        return "queued" if n else None

    @_guarded
    def heartbeat(self, owner: str, job_ids: list[str]) -> set[str]:
        """Renew the lease of our running jobs; return those no longer ours to run."""
        if not job_ids:
            return set()
        with self.engine.begin() as conn:
            conn.execute(
                update(JobRow)
                .where(JobRow.id.in_(job_ids), JobRow.status == "running", JobRow.owner == owner)
                .values(heartbeat_at=utcnow())
            )
            still = conn.execute(
                select(JobRow.id).where(
                    JobRow.id.in_(job_ids), JobRow.status == "running", JobRow.owner == owner
                )
            ).scalars()
            return set(job_ids) - set(still)

    @_guarded
    def release(self, owner: str) -> int:
        """Give our running jobs back to the queue (graceful shutdown)."""
        with self.engine.begin() as conn:
            return conn.execute(
                update(JobRow)
                .where(JobRow.status == "running", JobRow.owner == owner)
                .values(status="queued", owner=None, heartbeat_at=None)
            ).rowcount

    @_guarded
    def running_owners(self) -> dict[str, list[str]]:
        """Owner → ids of its running jobs."""
        with self.engine.connect() as conn:
            rows = conn.execute(
                select(JobRow.owner, JobRow.id).where(JobRow.status == "running")
            ).all()
        out: dict[str, list[str]] = {}
        for owner, job_id in rows:
            out.setdefault(owner or "", []).append(job_id)
        return out

    @_guarded
    def recover(
        self, lease_s: float, max_attempts: int, dead_owners: list[str] | None = None
    ) -> tuple[int, int]:
        """Queue again running jobs whose server died.

        A job is orphaned when its owner is known dead (``dead_owners``) or its heartbeat is
        older than ``lease_s``. A server's death is not the job's fault, so it is not
        counted against ``max_attempts``: only :meth:`worker_lost` (the job's own worker
        died) is, and such a job was already failed there. ``max_attempts`` is kept for
        callers; nothing is failed here. Returns (requeued, failed), ``failed`` always 0.
        """
        del max_attempts
        stale = utcnow() - dt.timedelta(seconds=lease_s)
        orphaned = [JobRow.heartbeat_at.is_(None), JobRow.heartbeat_at < stale]
        if dead_owners:
            orphaned.append(JobRow.owner.in_(dead_owners))
        cond = and_(JobRow.status == "running", or_(*orphaned))
        with self.engine.begin() as conn:
            requeued = conn.execute(
                update(JobRow)
                .where(cond)
                .values(status="queued", owner=None, heartbeat_at=None, progress=None)
            ).rowcount
        return requeued, 0

    @_guarded
    def purge(self, retention_s: float) -> int:
        """Delete finished jobs older than the retention period."""
        cutoff = utcnow() - dt.timedelta(seconds=retention_s)
        with self.engine.begin() as conn:
            return conn.execute(
                delete(JobRow).where(JobRow.status.in_(FINAL), JobRow.finished_at < cutoff)
            ).rowcount


# Key of the PostgreSQL advisory lock that serialises admissions (any constant bigint).
_ADMISSION_LOCK = 0x6472_6F6E_6572_6F75


@contextlib.contextmanager
def _immediate_begin(engine: Engine) -> Iterator[Any]:
    """A SQLite transaction begun with ``BEGIN IMMEDIATE`` (the write lock, up front)."""
    with engine.connect() as conn:
        conn.execution_options(sqlite_begin="IMMEDIATE")
        with conn.begin():
            yield conn


@contextlib.contextmanager
def _locked_begin(engine: Engine) -> Iterator[Any]:
    """A PostgreSQL transaction that first takes the admission lock (released at its end)."""
    with engine.begin() as conn:
        conn.execute(text("SELECT pg_advisory_xact_lock(:k)"), {"k": _ADMISSION_LOCK})
        yield conn


def _admit(conn: Any, owner_key: str, limits: QueueLimits) -> None:
    """Raise :class:`QueueFull` unless ``owner_key`` may queue one more job now.

    Runs inside the admission transaction: one grouped count of the unfinished jobs.
    """
    rows = conn.execute(
        select(JobRow.key_hash, func.count())
        .where(JobRow.status.in_(UNFINISHED))
        .group_by(JobRow.key_hash)
    ).all()
    counts: dict[str, int] = {}
    for k, n in rows:  # NULL: jobs stored before they had owners, the keyless caller's
        counts[k or ""] = counts.get(k or "", 0) + int(n)
    total = sum(counts.values())
    mine = counts.pop(owner_key, 0)
    if total >= limits.total:
        raise QueueFull(
            "global", total, limits.total,
            f"the job queue is full ({total} unfinished jobs, limit "
            f"DRONEROUTE_JOB_QUEUE_MAX = {limits.total}); retry later",
        )
    share = limits.share(len(counts))
    if mine >= share:
        why = (
            f"the limit (DRONEROUTE_JOB_QUEUE_MAX_PER_KEY) is {limits.per_key}"
            if share == limits.per_key
            else f"its fair share of the global queue ({limits.total} jobs, "
            f"{len(counts)} other keys waiting) is {share}"
        )
        raise QueueFull(
            "key", mine, share,
            f"this API key already has {mine} unfinished jobs, {why}; wait for some to "
            "finish or cancel them",
        )


def _scoped(owner_key: str, idempotency_key: str | None) -> str | None:
    # One key's Idempotency-Key must never match another key's job: store them hashed
    # together (the unique column then holds 64 hex digits whatever the header's length).
    if idempotency_key is None:
        return None
    return hashlib.sha256(f"{owner_key}\0{idempotency_key}".encode()).hexdigest()


def _stored_id(owner_key: str, public_id: str) -> str:
    """The row key of job ``public_id`` of ``owner_key``: the id itself without API keys,
    else derived from both, so that every key has its own namespace of job ids."""
    if not owner_key:
        return public_id
    return "k" + hashlib.sha256(f"{owner_key}\0{public_id}".encode()).hexdigest()[:47]


def _named(job_id: str, owner_key: str | None) -> Any:
    """WHERE term for the job the caller calls ``job_id`` (internal callers: the row key).

    Rows stored before ids had namespaces keep their id as key (``public_id`` NULL)."""
    if owner_key is None:
        return JobRow.id == job_id
    stored = _stored_id(owner_key, job_id)
    if stored == job_id:
        return JobRow.id == job_id
    return or_(JobRow.id == stored, and_(JobRow.id == job_id, JobRow.public_id.is_(None)))


def _owned(owner_key: str | None) -> list[Any]:
    """WHERE terms restricting to ``owner_key``'s jobs (none when it is None: internal use)."""
    if owner_key is None:
        return []
    if owner_key == "":
        # Without authentication every job is the caller's, also those stored before
        # jobs had owners.
        return [or_(JobRow.key_hash == "", JobRow.key_hash.is_(None))]
    return [JobRow.key_hash == owner_key]


def _columns(row: JobRow) -> dict[str, Any]:
    return {c.name: getattr(row, c.key) for c in JobRow.__table__.columns}

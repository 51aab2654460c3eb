"""The job database: SQLAlchemy 2 engine and the ``jobs`` table.

SQLite (a file under ``./data/`` by default, in WAL mode so readers never wait for the
writer) or PostgreSQL when ``DRONEROUTE_DATABASE_URL`` names one. :func:`init_db` creates
the schema, and adds any column a newer version introduced, every time the service starts.
"""

from __future__ import annotations

import contextlib
import datetime as dt
from pathlib import Path

from sqlalchemy import (
    JSON,
    Connection,
    DateTime,
    Engine,
    Index,
    Integer,
    String,
    create_engine,
    event,
    inspect,
    text,
)
from sqlalchemy.engine import make_url
from sqlalchemy.orm import DeclarativeBase, Mapped, mapped_column


class Base(DeclarativeBase):
    """Declarative base of the service's tables."""


class JobRow(Base):
    """One job: its envelope, where it is in its life, and its outcome."""

    __tablename__ = "jobs"

    id: Mapped[str] = mapped_column(String(128), primary_key=True)
    kind: Mapped[str] = mapped_column(String(16))
    status: Mapped[str] = mapped_column(String(16))
    request: Mapped[dict] = mapped_column(JSON)
    result: Mapped[dict | None] = mapped_column(JSON, nullable=True)
    error: Mapped[dict | None] = mapped_column(JSON, nullable=True)
    idempotency_key: Mapped[str | None] = mapped_column(String(255), nullable=True, unique=True)
    body_hash: Mapped[str] = mapped_column(String(64))
    created_at: Mapped[dt.datetime] = mapped_column(DateTime(timezone=True))
    started_at: Mapped[dt.datetime | None] = mapped_column(DateTime(timezone=True), nullable=True)
    finished_at: Mapped[dt.datetime | None] = mapped_column(DateTime(timezone=True), nullable=True)
    heartbeat_at: Mapped[dt.datetime | None] = mapped_column(DateTime(timezone=True), nullable=True)
    attempts: Mapped[int] = mapped_column(Integer, default=0)
    owner: Mapped[str | None] = mapped_column(String(255), nullable=True)
    duration_s: Mapped[float | None] = mapped_column(nullable=True)
    # SHA-256 of the API key that submitted the job ("" without authentication): jobs are
    # only visible to that key, and the key itself is never stored.
    key_hash: Mapped[str | None] = mapped_column(String(64), nullable=True)
    # Latest progress of a running solve: {"best_objective", "elapsed_s", "phase"}.
    progress: Mapped[dict | None] = mapped_column(JSON, nullable=True)
    # Times the job's own worker process died while running it (server deaths not counted).
    worker_deaths: Mapped[int | None] = mapped_column(Integer, nullable=True, default=0)
    # The id the API shows when it differs from the row's key: with API keys, ids live in
    # one namespace per key (the row's id is derived from the key and this), so one key's
    # job id never collides with, nor reveals, another key's. NULL: the same as ``id``.
    public_id: Mapped[str | None] = mapped_column(String(128), nullable=True)

    __table_args__ = (
        Index("ix_jobs_status_created", "status", "created_at"),
        Index("ix_jobs_finished", "finished_at"),
        Index("ix_jobs_key_status", "key_hash", "status"),
    )


class ProbeRow(Base):
    """One row the readiness check rewrites, to prove the database still takes writes."""

    __tablename__ = "store_probe"

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    at: Mapped[dt.datetime] = mapped_column(DateTime(timezone=True))


def _sqlite_pragmas(busy_timeout_s: float):  # type: ignore[no-untyped-def]
    def on_connect(dbapi_conn, _record) -> None:  # type: ignore[no-untyped-def]
        # Transactions are begun by _begin_sqlite, not by the driver.
        dbapi_conn.isolation_level = None
        cur = dbapi_conn.cursor()
        # WAL: API readers and the dispatcher's writes do not block each other; NORMAL is
        # durable across process crashes (only an OS crash can lose the last commit).
        cur.execute("PRAGMA journal_mode=WAL")
        cur.execute("PRAGMA synchronous=NORMAL")
        # Short: a locked file must become a quick 503, not a request (and a threadpool
        # thread) held for half a minute.
        cur.execute(f"PRAGMA busy_timeout={int(busy_timeout_s * 1000)}")
        cur.close()

    return on_connect


def sqlite_path(engine: Engine) -> Path | None:
    """The database file of a SQLite engine (None for PostgreSQL or an in-memory database)."""
    if engine.dialect.name != "sqlite":
        return None
    database = engine.url.database or ""
    if database.startswith("file:"):  # a URI filename: file:/path?mode=ro
        database = database[len("file:"):].split("?", 1)[0]
    if not database or database == ":memory:":
        return None
    return Path(database).expanduser().absolute()


def _begin_sqlite(conn) -> None:  # type: ignore[no-untyped-def]
    # pysqlite would open transactions itself, lazily and DEFERRED: emit BEGIN here so a
    # transaction can ask for the write lock up front (execution option sqlite_begin=
    # "IMMEDIATE"), which admission needs to count and insert atomically.
    mode = conn.get_execution_options().get("sqlite_begin", "")
    conn.exec_driver_sql(f"BEGIN {mode}".strip())


def make_engine(url: str, busy_timeout_s: float = 2.0) -> Engine:
    """Engine for ``url``; a SQLite file's folder is created, ``postgresql://`` uses psycopg 3.

    Parameters
    ----------
    url
        SQLAlchemy URL.
    busy_timeout_s
        How long one statement waits for a lock (SQLite) or a connection (pool) (s).
    """
    parsed = make_url(url)
    if parsed.drivername in ("postgresql", "postgres"):
        parsed = parsed.set(drivername="postgresql+psycopg")
    if parsed.get_backend_name() == "sqlite":
        database = parsed.database or ""
        if database and database != ":memory:" and not database.startswith("file:"):
            # A folder that cannot be made is reported by the store (not ready, 503s),
            # which tries again: the service still starts.
            with contextlib.suppress(OSError):
                Path(database).expanduser().parent.mkdir(parents=True, exist_ok=True)
        engine = create_engine(
            parsed,
            connect_args={"check_same_thread": False, "timeout": busy_timeout_s},
            pool_pre_ping=True,
            pool_timeout=busy_timeout_s,
        )
        event.listen(engine, "connect", _sqlite_pragmas(busy_timeout_s))
        event.listen(engine, "begin", _begin_sqlite)
        return engine
    return create_engine(
        parsed,
        pool_pre_ping=True,
        pool_size=10,
        max_overflow=10,
        pool_timeout=busy_timeout_s,
        connect_args={
            "connect_timeout": max(1, int(busy_timeout_s)),
            "options": f"-c lock_timeout={int(busy_timeout_s * 1000)}",
        },
    )


# Key of the PostgreSQL advisory lock held while the schema is created or migrated (any
# constant bigint other than the store's admission lock).
_SCHEMA_LOCK = 0x6472_6F6E_6573_6368


def init_db(engine: Engine) -> None:
    """Create the schema, or migrate it forward by adding columns it lacks.

    Columns are only ever added (nullable), so a database written by an older version keeps
    working, and its queued jobs are still run. Several processes may start at once (an API
    replica and workers waiting for the same database): the whole of it runs in one
    transaction that first takes a lock (PostgreSQL's advisory lock; SQLite's write lock),
    so the second process finds the first one's tables instead of racing to create the same
    types and failing on a unique violation in PostgreSQL's catalogue.
    """
    with engine.connect() as conn:
        if engine.dialect.name == "sqlite":
            conn = conn.execution_options(sqlite_begin="IMMEDIATE")
        with conn.begin():
            if engine.dialect.name == "postgresql":
                conn.execute(text("SELECT pg_advisory_xact_lock(:k)"), {"k": _SCHEMA_LOCK})
            _create_or_migrate(conn)


def _create_or_migrate(conn: Connection) -> None:
    Base.metadata.create_all(conn)
    existing = {c["name"] for c in inspect(conn).get_columns(JobRow.__tablename__)}
    for column in JobRow.__table__.columns:
        if column.name not in existing:
            ddl = column.type.compile(dialect=conn.dialect)
            conn.execute(text(f'ALTER TABLE jobs ADD COLUMN "{column.name}" {ddl}'))
    for index in JobRow.__table__.indexes:
        # create_all leaves an existing table's indexes alone: add the ones it lacks.
        index.create(conn, checkfirst=True)

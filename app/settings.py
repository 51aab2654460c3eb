"""Service settings: one pydantic-settings class read from ``DRONEROUTE_*`` variables.

Every knob of the HTTP service lives here, so the contract's environment variables
(``DRONEROUTE_DATABASE_URL``, ``DRONEROUTE_API_KEYS``, ``DRONEROUTE_DASK_SCHEDULER``) and the
operational limits are documented in one place.
"""

from __future__ import annotations

from functools import lru_cache
from typing import Annotated

from pydantic import Field, field_validator
from pydantic_settings import BaseSettings, NoDecode, SettingsConfigDict

from app.schemas.routes import MAX_DELIVERIES


class Settings(BaseSettings):
    """Configuration of ``droneroute serve`` (environment variables prefixed ``DRONEROUTE_``)."""

    model_config = SettingsConfigDict(env_prefix="DRONEROUTE_", extra="ignore")

    database_url: str = Field(
        "sqlite:///./data/droneroute.db",
        description="SQLAlchemy URL of the job store: a SQLite file (default) or postgresql://...",
    )
    api_keys: Annotated[list[str], NoDecode] = Field(
        default_factory=list,
        description="Comma-separated API keys; unset or empty means no authentication. Set "
        "but holding no key (e.g. ``,``) is refused: the server does not start.",
    )
    dask_scheduler: str | None = Field(
        None, description="Address of a Dask scheduler; jobs then run on that cluster."
    )
    workers: int = Field(2, ge=1, le=64, description="Job worker processes.")
    plan_workers: int = Field(
        1, ge=1, le=64, description="Processes reserved for synchronous POST /v1/routes/plan."
    )
    run_workers: bool = Field(
        True, description="Run the job dispatcher in this process (false: an API-only replica)."
    )
    # 10,000 deliveries (a job's cap) take about 1 MB of JSON.
    max_body_bytes: int = Field(4 << 20, ge=1024, description="Largest request body (bytes).")
    body_read_timeout_s: float = Field(
        10.0,
        gt=0,
        description="Longest time a client may take to send a request body; slower uploads "
        "get a 408 and their connection is closed (s).",
    )
    max_header_bytes: int = Field(
        65536,
        ge=1024,
        description="Largest request line plus headers (bytes); larger is a 431 and the "
        "connection is closed.",
    )
    header_read_timeout_s: float = Field(
        10.0,
        gt=0,
        description="Longest time a connection may take to send a request's line and headers "
        "(s); slower is a 408 and the connection is closed.",
    )
    max_connections: int | None = Field(
        None,
        ge=1,
        description="Most open client connections; beyond it the oldest one still sending "
        "its headers is closed, else the newcomer gets a 503. Default: the file-descriptor "
        "limit less 128 (at most 8192).",
    )
    large_body_bytes: int = Field(
        64 * 1024,
        ge=0,
        description="Bodies larger than this are parsed in a worker thread, not on the event "
        "loop (bytes).",
    )
    max_deliveries: int = Field(
        MAX_DELIVERIES,
        ge=1,
        le=MAX_DELIVERIES,
        description="Most deliveries in one plan job (the schema's absolute cap, 10,000).",
    )
    max_matrix_size: int = Field(
        1001, ge=2, description="Largest distance_matrix_m side (depot + deliveries)."
    )
    sync_plan_max_time_limit_s: float = Field(
        10.0, gt=0, description="Largest solver.time_limit_s POST /v1/routes/plan accepts (s)."
    )
    sync_plan_max_deliveries: int = Field(
        50, ge=1, description="Most deliveries POST /v1/routes/plan accepts; more need a job."
    )
    sync_plan_queue_timeout_s: float = Field(
        30.0,
        gt=0,
        description="How long POST /v1/routes/plan waits for a free solver before a 503 (s).",
    )
    sync_max_per_key: int = Field(
        4,
        ge=1,
        description="Most synchronous plans and evaluates of one API key in the plan pool "
        "at once (running or queued there); the key's further requests wait in its own "
        "queue, so other keys are never stuck behind one key's backlog.",
    )
    sync_evaluate_timeout_s: float = Field(
        10.0,
        gt=0,
        description="Hard deadline of POST /v1/routes/evaluate (s): its worker is killed "
        "past it (504); larger evaluations go to jobs.",
    )
    job_queue_max: int = Field(
        1000,
        ge=1,
        description="Most unfinished (queued or running) jobs over all keys; beyond it "
        "POST /v1/jobs answers 503 with Retry-After.",
    )
    job_queue_max_per_key: int = Field(
        100,
        ge=1,
        description="Most unfinished (queued or running) jobs of one API key; beyond it "
        "POST /v1/jobs answers 429 with Retry-After.",
    )
    job_queue_retry_after_s: int = Field(
        5, ge=1, description="Retry-After of the 429 and 503 answers of a full queue (s)."
    )
    db_busy_timeout_s: float = Field(
        2.0,
        gt=0,
        description="How long a database call waits for a lock before the request answers "
        "503 with Retry-After (s).",
    )
    store_retry_after_s: int = Field(
        2, ge=1, description="Retry-After of a 503 answered because the store failed (s)."
    )
    ready_probe_cache_s: float = Field(
        1.0,
        ge=0,
        description="How long /readyz reuses its last database write probe (s).",
    )
    job_max_time_limit_s: float = Field(
        600.0, gt=0, description="Hard cap on any job's running time (s)."
    )
    job_energy_time_limit_s: float = Field(
        60.0, gt=0, description="Hard time limit of energy jobs (optimum/range/mission/curve) (s)."
    )
    job_grace_s: float = Field(
        5.0, ge=0, description="Allowance beyond a plan's time_limit_s before its worker is killed."
    )
    job_lease_s: float = Field(
        15.0,
        gt=0,
        description="A running job whose heartbeat is older than this is taken to be orphaned "
        "(its server died) and is queued again (s).",
    )
    job_max_attempts: int = Field(
        3, ge=1, description="A job orphaned this many times is failed instead of retried."
    )
    job_retention_s: float = Field(
        7 * 86400.0, gt=0, description="How long finished jobs are kept (s)."
    )
    poll_interval_s: float = Field(
        0.5, gt=0, description="How often the dispatcher looks for work from other processes (s)."
    )
    db_startup_retry_s: float = Field(
        60.0,
        ge=0,
        description="How long `droneroute worker` keeps retrying an unreachable database "
        "at start-up (a container started before its database) before it exits (s); 0: try "
        "once. The API never exits for its database: it serves, not ready, and retries.",
    )
    log_level: str = Field("INFO", description="Logging level: DEBUG, INFO, WARNING, ERROR.")
    access_log: bool = Field(True, description="Log one JSON line per request.")

    @field_validator("api_keys", mode="before")
    @classmethod
    def _split_keys(cls, value: object) -> object:
        # The contract spells the variable comma-separated, not as a JSON list.
        if isinstance(value, str):
            keys = [k.strip() for k in value.split(",") if k.strip()]
            if value.strip() and not keys:
                # "," would otherwise turn authentication off without a word.
                raise ValueError(
                    "DRONEROUTE_API_KEYS is set but holds no key; give at least one key "
                    "(comma-separated), or leave it empty to run without authentication"
                )
            return keys
        return value

    @field_validator("log_level")
    @classmethod
    def _upper(cls, value: str) -> str:
        return value.upper()


@lru_cache(maxsize=1)
def get_settings() -> Settings:
    """Settings from the environment, read once per process."""
    return Settings()

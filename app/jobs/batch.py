"""The batch runner: many job envelopes, one result file each, resumable, never half-written.

``droneroute batch INPUT... --out DIR`` (``app/cli/batch.py``) is a thin layer over
:func:`load_jobs` and :func:`run_batch`; the guide is ``docs/batch.md``.

Inputs and ids
    An input is a JSON file (one envelope, or an array of them), a JSON Lines file
    (``.jsonl`` / ``.ndjson``, one envelope a line, blank lines skipped), ``-`` (JSON Lines on
    standard input), or a folder: its ``*.json``, ``*.jsonl`` and ``*.ndjson`` files, sorted,
    not recursive, hidden files skipped. An envelope without ``id`` gets the file's stem
    (``day-1.json`` → ``day-1``), ``<stem>-<line>`` for JSON Lines and ``<stem>-<n>`` for an
    array element (both 1-based); characters a job id cannot hold become ``_``.

What is unusable input (exit 2, nothing runs) and what is a failed job (exit 1)
    Unusable: a path that does not exist or cannot be read, a JSON file that does not parse,
    an explicit id that is not a safe file name, the reserved id ``summary``, two jobs with
    one id, and no job at all. These are reported together, in one problem body, before
    anything runs.
    A failed job: a line of a JSON Lines input that does not parse (its id is the derived
    ``<stem>-<line>``, its problem names the file, line and column; fixing the line and
    running again reruns just it, since its digest is of the line's text), or JSON that
    parses but is not a valid envelope or request (not an object, no ``kind``, a payload
    above the limit...). It gets ``DIR/<id>.json`` with its problem body, and the other jobs
    run on.

Limits
    Each job runs under a hard deadline (:func:`app.jobs.executors.job_deadline`, the same
    rule as the service's jobs): a plan's ``solver.time_limit_s`` is capped and its worker is
    killed past the limit plus a grace; the job then fails ``timeout`` and the run goes on.

Outputs
    ``DIR/<id>.json``: the job dict of ``run_job`` (``id, kind, status, result | error,
    duration_s``) plus ``started_at``, ``finished_at``, ``worker``, ``attempts``, ``source``
    (file and line), ``run_id`` (the run that wrote it) and ``input_sha256`` (of the envelope).
    ``DIR/summary.json``: counts by status, wall time, plan energy, the failures. Only this
    process writes into ``DIR``, each file to a temporary name in ``DIR`` first, flushed and
    fsynced, then renamed over the target, so a reader or a crash sees a whole file or none.

Resume
    A job is skipped when ``DIR/<id>.json`` parses, has a final status (``succeeded`` or
    ``failed``; ``failed`` too unless ``retry_failed``) and was made from the same envelope
    (``input_sha256``): an edited envelope runs again. A run killed half-way loses only the
    jobs in flight; they have no file, so the next run does them. A lock on ``DIR/.lock``
    stops two runs from sharing one ``DIR``.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import re
import sys
import tempfile
import time
import uuid
from collections import Counter
from collections.abc import Iterable, Iterator
from concurrent import futures as cf
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import IO, Any

from app.jobs.executors import JobExecutor, JobLimits, RawJob, job_deadline
from app.problems import problem
from app.schemas import load_json
from app.schemas.jobs import JobEnvelope

FINAL_STATUSES = frozenset({"succeeded", "failed"})
SUMMARY_NAME = "summary.json"
LOCK_NAME = ".lock"
JSONL_SUFFIXES = frozenset({".jsonl", ".ndjson"})
INPUT_SUFFIXES = frozenset({".json"}) | JSONL_SUFFIXES

def _envelope_id_rule() -> tuple[re.Pattern[str], int]:
    # The JobEnvelope's own id rule (pattern, length), so batch and the service agree.
    meta = JobEnvelope.model_fields["id"].metadata
    pattern = next(m.pattern for m in meta if getattr(m, "pattern", None))
    longest = next(m.max_length for m in meta if getattr(m, "max_length", None))
    return re.compile(pattern), int(longest)


_ID_RE, _ID_MAX = _envelope_id_rule()
_UNSAFE_CHARS = re.compile(r"[^A-Za-z0-9._:-]")  # what _ID_RE allows, negated
_RESERVED_IDS = frozenset({"summary"})
_TMP_PREFIX = "."  # temporary files are hidden: never read as a result, cleaned on start
_TMP_SUFFIX = ".tmp"


class BatchInputError(Exception):
    """The inputs are unusable (exit 2); ``body`` is the problem document listing why."""

    def __init__(self, body: dict) -> None:
        super().__init__(body["detail"])
        self.body = body


@dataclass(frozen=True)
class Job:
    """One envelope to run: its id, the envelope (id filled in) and where it came from.

    ``error`` is set, and the job fails without running, when its line did not parse.
    ``text`` is the JSON text of an object envelope (a line, or a file of one object): the
    worker validates that text, once, instead of the parsed ``envelope`` re-encoded.
    """

    id: str
    envelope: Any
    source: str
    digest: str
    error: dict | None = None
    generated_id: bool = False
    text: str | None = None


# --------------------------------------------------------------------------- inputs


def _digest(envelope: Any) -> str:
    canonical = json.dumps(envelope, sort_keys=True, separators=(",", ":"), ensure_ascii=False)
    return hashlib.sha256(canonical.encode("utf-8")).hexdigest()


def derived_id(stem: str, index: int | None = None) -> str:
    """The id of an envelope that has none: the file stem, ``-<index>`` for a line or item.

    Characters a job id cannot hold become ``_``; a leading dot too, so the result file can
    never be hidden (or be ``..``).
    """
    base = _UNSAFE_CHARS.sub("_", stem) or "job"
    if base.startswith("."):
        base = "_" + base[1:]
    suffix = f"-{index}" if index is not None else ""
    return base[: _ID_MAX - len(suffix)] + suffix


def id_problem(job_id: Any) -> str | None:
    """Why ``job_id`` cannot name a result file, or None when it can."""
    if not isinstance(job_id, str):
        return f"id must be a string, not {type(job_id).__name__}"
    if not (0 < len(job_id) <= _ID_MAX and _ID_RE.fullmatch(job_id)):
        return (
            f"id {job_id!r} is not a safe file name: use 1-128 characters from "
            "A-Z a-z 0-9 . _ : -"
        )
    if job_id.startswith("."):
        return f"id {job_id!r} must not start with a dot"
    if job_id in _RESERVED_IDS:
        return f"id {job_id!r} is reserved for the batch's {SUMMARY_NAME}"
    return None


@dataclass
class _Collector:
    jobs: list[Job] = field(default_factory=list)
    errors: list[dict] = field(default_factory=list)

    def error(self, source: str, msg: str, kind: str) -> None:
        self.errors.append({"loc": [source], "msg": msg, "type": kind})

    def add(self, value: Any, fallback_id: str, source: str, text: str | None = None) -> None:
        text = text if isinstance(value, dict) else None  # a non-object fails as it is
        if isinstance(value, dict) and value.get("id") is not None:
            why = id_problem(value["id"])
            if why:
                self.error(source, why, "unsafe_id")
                return
            job_id, envelope = value["id"], value
        else:
            job_id = fallback_id
            why = id_problem(job_id)
            if why:
                self.error(source, why, "unsafe_id")
                return
            # The id goes in first so it leads the envelope; a non-object stays as it is and
            # fails in run_job with its own problem.
            envelope = {"id": job_id, **value} if isinstance(value, dict) else value
            self.jobs.append(Job(job_id, envelope, source, _digest(envelope), generated_id=True,
                                 text=text))
            return
        self.jobs.append(Job(job_id, envelope, source, _digest(envelope), text=text))

    def unparsed(self, line: str, job_id: str, source: str, exc: json.JSONDecodeError) -> None:
        """A JSON Lines line that does not parse: a job that fails without running."""
        msg = f"{source}: malformed JSON: {exc.msg} at column {exc.colno}"
        error = problem(400, "Malformed JSON", msg, "malformed-json",
                        errors=[{"loc": [source], "msg": msg, "type": "malformed_json"}])
        digest = hashlib.sha256(line.strip().encode("utf-8")).hexdigest()
        self.jobs.append(Job(job_id, None, source, digest, error, generated_id=True))


def _json_error(source: str, exc: json.JSONDecodeError) -> str:
    return f"{source}: malformed JSON: {exc.msg} at line {exc.lineno} column {exc.colno}"


def _read_json_file(path: Path, display: str, out: _Collector) -> None:
    try:
        text = path.read_text(encoding="utf-8-sig")
    except (OSError, UnicodeDecodeError) as exc:
        out.error(display, f"cannot read {display}: {_os_reason(exc)}", "unreadable")
        return
    try:
        value = load_json(text)
    except json.JSONDecodeError as exc:
        out.error(display, _json_error(display, exc), "malformed_json")
        return
    if isinstance(value, list):
        for n, item in enumerate(value, start=1):
            out.add(item, derived_id(path.stem, n), f"{display}[{n}]")
    else:
        out.add(value, derived_id(path.stem), display, text)


def _read_jsonl(stream: Iterable[str], stem: str, display: str, out: _Collector) -> None:
    for lineno, line in enumerate(stream, start=1):
        if not line.strip():
            continue
        source = f"{display}:{lineno}"
        try:
            value = load_json(line)
        except json.JSONDecodeError as exc:
            out.unparsed(line, derived_id(stem, lineno), source, exc)
            continue
        out.add(value, derived_id(stem, lineno), source, line)


def _read_jsonl_file(path: Path, display: str, out: _Collector) -> None:
    try:
        with path.open(encoding="utf-8-sig") as stream:
            _read_jsonl(stream, path.stem, display, out)
    except (OSError, UnicodeDecodeError) as exc:
        out.error(display, f"cannot read {display}: {_os_reason(exc)}", "unreadable")


def _os_reason(exc: Exception) -> str:
    if isinstance(exc, OSError):
        return exc.strerror or str(exc)
    return "not UTF-8 text"


def _expand(inputs: list[str], out_dir: Path | None, out: _Collector) -> list[tuple[str, Path]]:
    """Input arguments → the files to read, in order, each once."""
    files: list[tuple[str, Path]] = []
    seen: set[Path] = set()
    out_resolved = out_dir.resolve() if out_dir is not None else None

    def take(display: str, path: Path) -> None:
        key = path.resolve()
        if key not in seen:  # the same file named twice (or via its folder) is one input
            seen.add(key)
            files.append((display, path))

    for arg in inputs:
        if arg == "-":
            files.append(("-", Path("-")))
            continue
        path = Path(arg)
        if path.is_dir():
            if out_resolved is not None and path.resolve() == out_resolved:
                out.error(arg, f"{arg} is the output folder: its results are not jobs", "input")
                continue
            try:
                entries = sorted(path.iterdir())
            except OSError as exc:
                out.error(arg, f"cannot list {arg}: {_os_reason(exc)}", "unreadable")
                continue
            for entry in entries:
                if (
                    entry.suffix.lower() in INPUT_SUFFIXES
                    and not entry.name.startswith(".")
                    and entry.is_file()
                ):
                    take(str(entry), entry)
        elif path.exists():
            take(arg, path)
        else:
            out.error(arg, f"{arg}: no such file or folder", "not_found")
    return files


def _unclash_generated_ids(jobs: list[Job]) -> list[Job]:
    """``jobs`` with every generated id made unique against every other id.

    A generated id (``day-3`` for line 3 of ``day.jsonl``) must never collide with an id a
    user wrote, nor with another generated id: the colliding one takes the first free
    ``-2``, ``-3``, ... suffix, so the same inputs always give the same ids (a resumed batch
    finds its results) and a duplicate id is only ever the user's own.
    """
    taken = {j.id for j in jobs if not j.generated_id}
    out = []
    for job in jobs:
        if job.generated_id:
            job_id, n = job.id, 1
            while job_id in taken:
                n += 1
                suffix = f"-{n}"
                job_id = job.id[: _ID_MAX - len(suffix)] + suffix
            if job_id != job.id:
                envelope = job.envelope
                if isinstance(envelope, dict):
                    envelope = {**envelope, "id": job_id}
                job = Job(job_id, envelope, job.source,
                          _digest(envelope) if envelope is not None else job.digest,
                          job.error, generated_id=True)  # fmt: skip
        taken.add(job.id)
        out.append(job)
    return out


def load_jobs(inputs: list[str], out_dir: Path | None = None, stdin: IO[str] | None = None
              ) -> list[Job]:
    """Read every input and return the jobs, in input order; raise if the inputs are unusable.

    Parameters
    ----------
    inputs
        Files, folders, and ``-`` for JSON Lines on standard input.
    out_dir
        The output folder, so that it is never read as input.
    stdin
        Stream for ``-``; default ``sys.stdin``.

    Returns
    -------
    list of Job

    Raises
    ------
    BatchInputError
        Unreadable or malformed inputs, unsafe or duplicate ids, or no job at all; all of the
        reasons at once, before anything runs.
    """
    out = _Collector()
    for display, path in _expand(inputs, out_dir, out):
        if display == "-":
            _read_jsonl(stdin or sys.stdin, "stdin", "-", out)
        elif path.suffix.lower() in JSONL_SUFFIXES:
            _read_jsonl_file(path, display, out)
        else:
            _read_json_file(path, display, out)

    out.jobs = _unclash_generated_ids(out.jobs)
    first_source: dict[str, str] = {}
    for job in out.jobs:
        if job.id in first_source:
            out.error(
                job.source,
                f"duplicate id {job.id!r}: also {first_source[job.id]}",
                "duplicate_id",
            )
        else:
            first_source[job.id] = job.source

    if out.errors:
        # Lines that did not parse would fail as jobs; since nothing runs, say so here too,
        # so a broken line is never hidden behind another input error.
        out.errors += [e for job in out.jobs if job.error for e in job.error["errors"]]
        n = len(out.errors)
        more = f" (and {n - 1} more)" if n > 1 else ""
        raise BatchInputError(
            problem(
                400,
                "Unusable batch input",
                f"{out.errors[0]['msg']}{more}; nothing was run",
                "batch-input",
                errors=out.errors,
            )
        )
    if not out.jobs:
        raise BatchInputError(
            problem(
                400,
                "Nothing to run",
                "the inputs hold no job envelopes: " + ", ".join(inputs or ["(none)"]),
                "batch-empty",
            )
        )
    return out.jobs


# --------------------------------------------------------------------------- outputs


def _umask() -> int:
    """The process's umask, read without changing it where the OS allows (Linux /proc)."""
    with contextlib.suppress(OSError, ValueError):
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("Umask:"):
                return int(line.split()[1], 8)
    mask = os.umask(0o022)  # elsewhere: read by setting, then put back at once
    os.umask(mask)
    return mask


def write_json_atomic(path: Path, data: Any) -> None:
    """Write ``data`` as JSON to ``path`` so that no reader or crash sees a partial file.

    The text goes to a hidden temporary file in the same folder (a rename is atomic only
    within one file system), is fsynced so that a power cut cannot leave the renamed file
    empty, then replaces ``path``. NaN or infinity is refused, as everywhere in the contract.
    """
    text = json.dumps(data, indent=2, allow_nan=False, ensure_ascii=False) + "\n"
    fd, tmp = tempfile.mkstemp(
        dir=path.parent, prefix=f"{_TMP_PREFIX}{path.name}.", suffix=_TMP_SUFFIX
    )
    try:
        # mkstemp makes the file 0600; a result file is an ordinary file, so it gets the
        # mode open(2) would give it: 0666 less the umask.
        os.fchmod(fd, 0o666 & ~_umask())
        with os.fdopen(fd, "w", encoding="utf-8") as stream:
            stream.write(text)
            stream.flush()
            os.fsync(stream.fileno())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


def _fsync_dir(path: Path) -> None:
    # Makes the renames durable; done once per run rather than per file (a lost rename only
    # means the job runs again on resume, never a half-written result).
    with contextlib.suppress(OSError, AttributeError):
        fd = os.open(path, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)


def _clean_temporaries(out_dir: Path) -> int:
    removed = 0
    for entry in out_dir.glob(f"{_TMP_PREFIX}*.json.*{_TMP_SUFFIX}"):
        with contextlib.suppress(OSError):
            entry.unlink()
            removed += 1
    return removed


@contextlib.contextmanager
def _locked(out_dir: Path) -> Iterator[None]:
    """Hold an exclusive lock on ``DIR/.lock``; the OS drops it when the process dies."""
    try:
        import fcntl
    except ImportError:  # not POSIX: no lock, documented
        yield
        return
    with (out_dir / LOCK_NAME).open("a") as handle:
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as exc:
            raise BatchInputError(
                problem(
                    409,
                    "Output folder in use",
                    f"another batch run holds {out_dir / LOCK_NAME}",
                    "batch-locked",
                )
            ) from exc
        try:
            yield
        finally:
            fcntl.flock(handle, fcntl.LOCK_UN)


def read_result(out_dir: Path, job_id: str) -> dict | None:
    """The stored result of ``job_id`` if it is a whole, final one; else None."""
    try:
        data = json.loads((out_dir / f"{job_id}.json").read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError):
        return None
    if isinstance(data, dict) and data.get("id") == job_id and data.get("status") in FINAL_STATUSES:
        return data
    return None


# --------------------------------------------------------------------------- progress


class Progress:
    """A tqdm bar (rate, ETA) on a terminal; otherwise a plain line every ``interval`` s.

    Parameters
    ----------
    total
        Jobs to run in this run (skipped ones excluded).
    stream
        Where to write; default standard error.
    interval
        Seconds between plain lines.
    enabled
        False prints nothing.
    """

    def __init__(
        self,
        total: int,
        stream: IO[str] | None = None,
        interval: float = 10.0,
        enabled: bool = True,
    ) -> None:
        self.total = total
        self.stream = stream or sys.stderr
        self.interval = interval
        self.enabled = enabled and total > 0
        self.done = 0
        self.failed = 0
        self._start = time.monotonic()
        self._last = self._start
        self._bar = None
        if self.enabled and _isatty(self.stream):
            from tqdm import tqdm

            self._bar = tqdm(total=total, unit="job", file=self.stream, dynamic_ncols=True,
                             smoothing=0.1)

    def update(self, status: str) -> None:
        """Count one finished job."""
        self.done += 1
        self.failed += status != "succeeded"
        if not self.enabled:
            return
        if self._bar is not None:
            self._bar.update(1)
            if self.failed:
                self._bar.set_postfix(failed=self.failed, refresh=False)
        else:
            self.tick()

    def tick(self, force: bool = False) -> None:
        """Print a plain line if ``interval`` has passed (no-op with a bar)."""
        if not self.enabled or self._bar is not None:
            return
        now = time.monotonic()
        if not force and now - self._last < self.interval:
            return
        self._last = now
        elapsed = now - self._start
        rate = self.done / elapsed if elapsed > 0 else 0.0
        left = self.total - self.done
        eta = f"{left / rate:.0f}s" if rate > 0 else "?"
        self.stream.write(
            f"batch: {self.done}/{self.total} jobs ({self.failed} failed), "
            f"{rate:.1f} jobs/s, elapsed {elapsed:.0f}s, ETA {eta}\n"
        )
        self.stream.flush()

    def close(self) -> None:
        """Finish the bar, or print the last plain line."""
        if self._bar is not None:
            self._bar.close()
        else:
            self.tick(force=True)


def _isatty(stream: IO[str]) -> bool:
    try:
        return stream.isatty()
    except (AttributeError, ValueError):
        return False


# --------------------------------------------------------------------------- running


def _now() -> str:
    return datetime.now(UTC).isoformat(timespec="milliseconds").replace("+00:00", "Z")


@dataclass
class _Tally:
    """What the summary needs of each finished job, without holding whole results."""

    status: Counter = field(default_factory=Counter)
    plan_status: Counter = field(default_factory=Counter)
    plan_energy_j: float = 0.0
    plans: int = 0
    failures: list[dict] = field(default_factory=list)

    def add(self, job: Job, record: dict) -> None:
        self.status[record["status"]] += 1
        if record["status"] == "succeeded":
            result = record.get("result") or {}
            if record.get("kind") == "plan":
                self.plans += 1
                self.plan_status[str(result.get("status"))] += 1
                energy = result.get("total_energy_j")
                if isinstance(energy, int | float):
                    self.plan_energy_j += energy
        else:
            error = record.get("error") or {}
            self.failures.append(
                {
                    "id": job.id,
                    "kind": record.get("kind"),
                    "source": job.source,
                    "type": error.get("type"),
                    "title": error.get("title"),
                    "status": error.get("status"),
                    "detail": error.get("detail"),
                }
            )


def _record(job: Job, result: dict, run_id: str, executor: str) -> dict:
    """The result file's content: the job dict, then where it came from and which run."""
    record = dict(result)
    record["id"] = job.id  # also for a non-object envelope, whose job dict has no id
    if record.get("kind") is None and isinstance(job.envelope, dict):
        record["kind"] = job.envelope.get("kind")
    record["source"] = job.source
    record["executor"] = executor
    record["run_id"] = run_id
    record["input_sha256"] = job.digest
    return record


def run_batch(
    jobs: list[Job],
    out_dir: Path,
    executor: JobExecutor,
    *,
    retry_failed: bool = False,
    progress: bool = True,
    progress_interval: float = 10.0,
    progress_stream: IO[str] | None = None,
    summary_every_s: float = 5.0,
    max_in_flight: int | None = None,
    limits: JobLimits | None = None,
) -> dict:
    """Run ``jobs`` on ``executor``, writing ``out_dir/<id>.json`` and ``summary.json``.

    Parameters
    ----------
    jobs
        From :func:`load_jobs` (ids unique).
    out_dir
        Created if missing. Jobs whose result is already there are skipped (see module doc).
    executor
        Where the jobs run; the caller owns it and closes it.
    retry_failed
        Also rerun jobs whose stored result is ``failed``.
    progress
        Report progress (a bar on a terminal, else plain lines; see :class:`Progress`).
    progress_interval
        Seconds between plain progress lines.
    progress_stream
        Where progress goes; default standard error.
    summary_every_s
        How often ``summary.json`` is rewritten while running (``finished: false``).
    max_in_flight
        Jobs handed to the executor at once; default twice its capacity. Bounded so memory
        stays flat for any batch size.
    limits
        Hard time limits of the jobs (:func:`app.jobs.executors.job_deadline`); default
        the service's defaults. A job past its deadline is stopped and fails ``timeout``.

    Returns
    -------
    dict
        The summary, as written to ``summary.json``.
    """
    started = _now(), time.perf_counter()
    limits = limits or JobLimits()
    out_dir.mkdir(parents=True, exist_ok=True)
    with _locked(out_dir):
        _clean_temporaries(out_dir)
        tally, todo = _resume(jobs, out_dir, retry_failed)
        reporter = Progress(len(todo), progress_stream, progress_interval, progress)
        run = _BatchRun(jobs, todo, out_dir, executor, limits, max_in_flight, tally, reporter,
                        started)
        interrupted = False
        try:
            run.drive(min(progress_interval, summary_every_s), summary_every_s)
        except KeyboardInterrupt:
            interrupted = True
            for fut in run.in_flight:
                fut.cancel()
        finally:
            reporter.close()
            final = run.summary(not interrupted and not run.errors)
            _write_summary(out_dir / SUMMARY_NAME, final)
            _fsync_dir(out_dir)
            if run.full:
                sys.stderr.write(
                    f"batch: {run.full['reason']}; stopped starting jobs. Free space and run "
                    "again with the same --out to resume\n"
                )
        if interrupted:
            raise KeyboardInterrupt
        return final


def _resume(jobs: list[Job], out_dir: Path, retry_failed: bool) -> tuple[_Tally, list[Job]]:
    """(the tally of the results already in ``out_dir`` for these very inputs, the jobs
    still to run): a stored result counts when its input digest matches, and a failed one
    unless ``retry_failed``."""
    tally = _Tally()
    todo: list[Job] = []
    for job in jobs:
        previous = read_result(out_dir, job.id)
        if (
            previous is not None
            and previous.get("input_sha256") == job.digest
            and not (retry_failed and previous["status"] == "failed")
        ):
            tally.add(job, previous)
        else:
            todo.append(job)
    return tally, todo


class _BatchRun:
    """One run of :func:`run_batch`: the jobs in flight, each result settled into its file,
    the tally and the summary. Memory stays flat: at most ``limit()`` jobs are in flight."""

    def __init__(
        self, jobs: list[Job], todo: list[Job], out_dir: Path, executor: JobExecutor,
        limits: JobLimits, max_in_flight: int | None, tally: _Tally, reporter: Progress,
        started: tuple[str, float],
    ) -> None:
        self.started_at, self.t0 = started  # the run's start: clock time, perf_counter
        self.run_id = uuid.uuid4().hex
        self.jobs, self.out_dir, self.executor, self.limits = jobs, out_dir, executor, limits
        self.max_in_flight, self.tally, self.reporter = max_in_flight, tally, reporter
        self.skipped = len(jobs) - len(todo)
        self.describe = executor.describe()
        self.errors: list[dict] = []
        self.ran = 0
        self.queue = iter(todo)
        self.in_flight: dict[cf.Future, Job] = {}
        self.sized = {"limit": 0, "at": -1e9}
        # Set when the output disk fails: no new job is started (its result could not be
        # kept either); the reason is reported.
        self.full: dict[str, str] = {}

    def summary(self, finished: bool) -> dict:
        """``summary.json`` as of now."""
        tally = self.tally
        wall = time.perf_counter() - self.t0
        pending = len(self.jobs) - sum(tally.status.values())
        return {
            "run_id": self.run_id,
            "finished": finished,
            "started_at": self.started_at,
            "updated_at": _now(),
            "wall_time_s": wall,
            "executor": self.describe,
            "jobs": len(self.jobs),
            "counts": {
                "succeeded": tally.status["succeeded"],
                "failed": tally.status["failed"],
                "pending": pending,
            },
            "ran": self.ran,
            "skipped": self.skipped,
            "jobs_per_s": self.ran / wall if wall > 0 else 0.0,
            "total_energy_j": tally.plan_energy_j,
            "plans": {
                "succeeded": tally.plans,
                "total_energy_j": tally.plan_energy_j,
                "by_status": dict(sorted(tally.plan_status.items())),
            },
            "failures": tally.failures,
            "errors": self.errors,
        }

    def limit(self) -> int:
        """Jobs to keep in flight: re-read now and then, as workers may join a Dask
        cluster during the run."""
        if self.max_in_flight:
            return self.max_in_flight
        if time.monotonic() - self.sized["at"] > 10.0:
            self.sized["limit"] = max(2, 2 * self.executor.capacity)
            self.sized["at"] = time.monotonic()
        return int(self.sized["limit"])

    def settle(self, job: Job, result: dict) -> None:
        """Write ``job``'s result file and count it (or, when the disk fails, leave the job
        pending for a resume and stop starting jobs)."""
        out_dir, run_id, kind = self.out_dir, self.run_id, self.describe["kind"]
        record = _record(job, result, run_id, kind)
        try:
            try:
                write_json_atomic(out_dir / f"{job.id}.json", record)
            except ValueError:  # NaN or infinity in a result: a bug, kept visible
                record = _record(job, _internal_failure(result, "non-finite number"),
                                 run_id, kind)
                write_json_atomic(out_dir / f"{job.id}.json", record)
        except OSError as exc:
            # A full (or failing) output disk: this result is lost, so the job stays
            # pending and runs again on resume; no new job is started (its result
            # could not be kept either), the ones running still try to write.
            self.full["reason"] = (
                f"cannot write {out_dir / f'{job.id}.json'}: {_os_reason(exc)}"
            )
            self.errors.append({"id": job.id, "source": job.source,
                                "detail": self.full["reason"]})
            self.reporter.update("error")
            return
        self.ran += 1
        self.tally.add(job, record)
        self.reporter.update(record["status"])

    def fill(self) -> None:
        """Hand jobs to the executor up to ``limit()`` (none once the disk failed)."""
        while not self.full and len(self.in_flight) < self.limit():
            job = next(self.queue, None)
            if job is None:
                return
            if job.error is not None:  # its line did not parse: nothing to run
                self.settle(job, {"id": job.id, "kind": None, "status": "failed",
                                  "error": job.error, "duration_s": 0.0, "attempts": 0})
                continue
            envelope, deadline = job_deadline(job.envelope, self.limits)
            if job.text is not None:  # validated in the worker from the text it came as
                envelope = RawJob(job.text, id=job.id, named_kind=job.envelope.get("kind"),
                                  max_time_limit_s=self.limits.max_time_limit_s)
            self.in_flight[self.executor.submit(envelope, deadline)] = job

    def drive(self, wait_s: float, summary_every_s: float) -> None:
        """Run every job: keep the executor fed, settle what finishes, rewrite the summary
        every ``summary_every_s`` (``finished: false``)."""
        last_summary = time.monotonic()
        self.fill()
        while self.in_flight:
            finished, _ = cf.wait(self.in_flight, timeout=wait_s,
                                  return_when=cf.FIRST_COMPLETED)
            for fut in finished:
                self.collect(fut)
            self.fill()
            self.reporter.tick()
            if time.monotonic() - last_summary >= summary_every_s:
                _write_summary(self.out_dir / SUMMARY_NAME, self.summary(False))
                last_summary = time.monotonic()

    def collect(self, fut: cf.Future) -> None:
        """Settle the job of a finished future (an executor fault is an error, no file)."""
        job = self.in_flight.pop(fut)
        try:
            result = fut.result()
        except Exception as exc:  # the executor's fault, not the job's: no file
            self.errors.append({"id": job.id, "source": job.source,
                                "detail": f"{type(exc).__name__}: {exc}"})
            self.reporter.update("error")
            return
        self.settle(job, result)


def _write_summary(path: Path, data: dict) -> None:
    """``summary.json``, atomically if there is room, else in place, else not at all.

    On a full disk the temporary copy cannot be written, but rewriting the file in place
    reuses its own blocks: the summary of a run that ran out of space is still kept when at
    all possible (the command line prints it to standard output anyway).
    """
    try:
        write_json_atomic(path, data)
        return
    except OSError:
        pass
    text = json.dumps(data, indent=2, allow_nan=False, ensure_ascii=False) + "\n"
    try:
        with path.open("r+" if path.exists() else "w", encoding="utf-8") as stream:
            stream.write(text)
            stream.truncate()
    except OSError as exc:
        sys.stderr.write(f"batch: cannot write {path}: {_os_reason(exc)}\n")


def _internal_failure(result: dict, why: str) -> dict:
    out = {k: result.get(k) for k in ("id", "kind", "duration_s", "started_at", "finished_at",
                                      "worker", "attempts")}
    out["status"] = "failed"
    out["error"] = problem(500, "Internal error", f"the job's result holds a {why}",
                           "internal-error")
    return out


def exit_code(summary: dict) -> int:
    """0 when every job succeeded, else 1 (a job failed or could not be run)."""
    counts = summary["counts"]
    return 0 if counts["failed"] == 0 and counts["pending"] == 0 else 1

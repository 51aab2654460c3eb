"""``droneroute batch INPUT... --out DIR [--workers N] [--executor process|dask] [--scheduler]``.

Exit codes: 0 every job succeeded, 1 some failed (or could not be run), 2 the inputs are
unusable (a problem body on standard error, nothing run). The summary JSON goes to standard
output as well as ``DIR/summary.json``. See ``app/jobs/batch.py`` and ``docs/batch.md``.
"""

from __future__ import annotations

import argparse
import os
import signal
import sys
import time
from pathlib import Path

from app.cli.common import EXIT_INVALID, CliError, emit_json, guarded
from app.problems import problem

EXIT_INTERRUPTED = 130


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a whole number") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"{value} is below 1")
    return value


def _positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not value > 0 or value == float("inf"):
        raise argparse.ArgumentTypeError(f"{text} must be a positive number")
    return value


def _choose_executor(args: argparse.Namespace) -> tuple[str, str | None]:
    from app.jobs.executors import SCHEDULER_ENV

    scheduler = args.scheduler or None
    kind = args.executor
    if kind == "process" and scheduler:
        raise CliError(problem(400, "Invalid command line",
                               "--scheduler needs --executor dask", "usage"))
    if kind is None:
        # The contract: DRONEROUTE_DASK_SCHEDULER means run jobs on that Dask cluster.
        scheduler = scheduler or os.environ.get(SCHEDULER_ENV) or None
        kind = "dask" if scheduler else "process"
    return kind, scheduler


def _raise_interrupt(signum: int, frame: object) -> None:
    raise KeyboardInterrupt


def _batch(args: argparse.Namespace) -> int:
    from app.jobs.batch import BatchInputError, exit_code, load_jobs, run_batch
    from app.jobs.executors import make_executor

    out_dir = Path(args.out)
    if out_dir.exists() and not out_dir.is_dir():
        raise CliError(problem(400, "Unusable batch input",
                               f"--out {args.out} exists and is not a folder", "batch-input"))
    kind, scheduler = _choose_executor(args)
    try:
        jobs = load_jobs(args.inputs, out_dir)
    except BatchInputError as exc:
        raise CliError(exc.body, EXIT_INVALID) from exc

    if scheduler and args.workers:
        sys.stderr.write("batch: --workers is ignored with a scheduler: its workers decide\n")
    t0 = time.perf_counter()
    try:
        executor = make_executor(kind, args.workers, scheduler)  # type: ignore[arg-type]
    except (OSError, TimeoutError) as exc:
        raise CliError(problem(503, "Dask scheduler unreachable",
                               f"cannot connect to {scheduler}: {exc}", "scheduler-unreachable"
                               )) from exc
    startup_s = time.perf_counter() - t0
    # SIGTERM (a CI timeout, `kill`) stops like Ctrl-C: in-flight jobs are dropped, done ones
    # are kept, summary.json says finished: false, and the next run resumes.
    previous = signal.signal(signal.SIGTERM, _raise_interrupt)
    try:
        summary = run_batch(
            jobs, out_dir, executor, retry_failed=args.retry_failed,
            progress=not args.quiet, progress_interval=args.progress_interval,
        )
    except BatchInputError as exc:  # the output folder is locked by another run
        raise CliError(exc.body, EXIT_INVALID) from exc
    except KeyboardInterrupt:
        sys.stderr.write(f"batch: interrupted; run again with --out {args.out} to resume\n")
        return EXIT_INTERRUPTED
    finally:
        signal.signal(signal.SIGTERM, previous)
        executor.close()
    summary["executor_startup_s"] = startup_s
    emit_json(summary)
    return exit_code(summary)


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "batch",
        help="run job envelopes (files, folders, JSON Lines); one result file per job",
        description=(
            "Run job envelopes and write DIR/<id>.json per job and DIR/summary.json. "
            "Resumable: run again with the same --out and finished jobs are skipped. "
            "Exit 0 all succeeded, 1 some failed, 2 unusable input."
        ),
    )
    p.add_argument("inputs", nargs="+", metavar="INPUT",
                   help="envelope .json file, .jsonl/.ndjson file, folder of them, or - "
                        "(JSON Lines on standard input)")
    p.add_argument("--out", required=True, metavar="DIR", help="folder for the results")
    p.add_argument("--workers", type=_positive_int, metavar="N",
                   help="worker processes (default: the cores; ignored with --scheduler)")
    p.add_argument("--executor", choices=("process", "dask"),
                   help="process: a local process pool (default); dask: a Dask LocalCluster, "
                        "or the cluster at --scheduler / DRONEROUTE_DASK_SCHEDULER")
    p.add_argument("--scheduler", metavar="ADDRESS",
                   help="Dask scheduler address, e.g. tcp://10.0.0.5:8786 "
                        "(default: DRONEROUTE_DASK_SCHEDULER)")
    p.add_argument("--retry-failed", action="store_true",
                   help="also rerun jobs whose stored result failed")
    p.add_argument("--progress-interval", type=_positive_float, default=10.0, metavar="S",
                   help="seconds between progress lines when not on a terminal (default 10)")
    p.add_argument("--quiet", action="store_true", help="no progress output")
    p.set_defaults(handler=guarded(_batch))

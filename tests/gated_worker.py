"""A worker job function the tests control: it blocks until the test opens its gate.

``GATE`` (from ``DRONEROUTE_TEST_GATE``, inherited by spawned workers) names a folder: the
stub creates ``started-<pid>`` there when it takes a job, waits until ``open`` exists, and
then runs the job for real. With no ``open`` file it blocks until the worker is killed, so
"a solve still running" is a fact the test arranged, not a guess about how long a solve
takes.
"""

from __future__ import annotations

import os
import time
from pathlib import Path
from typing import Any

GATE_ENV = "DRONEROUTE_TEST_GATE"


def gated_job(envelope: Any, prefix: tuple[str, ...] = ("request",), progress: Any = None):
    """Announce the job, wait for the gate to open, then run it as the real workers do."""
    from app.jobs.executors import run_timed

    gate = Path(os.environ[GATE_ENV])
    # The file names the job (its delivery count) and when it was taken, so a test can read
    # the order in which the solver took its jobs.
    (gate / f"started-{time.monotonic_ns():020d}-{_deliveries(envelope)}-{os.getpid()}").touch()
    while not (gate / "open").exists():
        time.sleep(0.01)
    return run_timed(envelope, prefix, progress)


def _deliveries(envelope: Any) -> int:
    """How many deliveries a plan envelope carries (0 when it is not a plan)."""
    try:
        request = envelope["request"] if isinstance(envelope, dict) else envelope.request
        deliveries = request["deliveries"] if isinstance(request, dict) else request.deliveries
        return len(deliveries)
    except (AttributeError, KeyError, TypeError):
        return 0


def taken_order(gate: Path) -> list[int]:
    """The delivery counts of the jobs taken so far, in the order the workers took them."""
    return [int(p.name.split("-")[2]) for p in sorted(gate.glob("started-*"))]


def started(gate: Path) -> int:
    """How many jobs the gated workers have taken so far."""
    return len(list(gate.glob("started-*")))

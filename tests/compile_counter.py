"""A worker job function that counts the numba compilations each job runs.

``counted_job`` runs the real job (``run_timed``) and writes, into the folder named by
``DRONEROUTE_TEST_COMPILES``, a file ``job-<pid>-<ns>`` holding two counts for the time it
ran: ``numba:compile`` events (numba fires one only when it compiles) and new machine-code
overloads of the routing kernels (one per signature first used, compiled *or* loaded from
the on-disk cache, which is a pause too). ``0 0`` means the job found every kernel it ran
ready in memory: counted, not timed.
"""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path
from typing import Any

COUNT_ENV = "DRONEROUTE_TEST_COMPILES"
_compiles = [0]
_installed = [False]


def _install() -> None:
    if _installed[0]:
        return
    from numba.core import event

    class _Count(event.Listener):
        def on_start(self, ev: Any) -> None:
            _compiles[0] += 1

        def on_end(self, ev: Any) -> None:
            pass

    event.register("numba:compile", _Count())
    _installed[0] = True


def compilations() -> int:
    """numba compilations in this process since the listener was installed."""
    return _compiles[0]


def kernel_overloads() -> int:
    """Signatures compiled or loaded so far, over every numba kernel of ``routing``."""
    total = 0
    for name, module in list(sys.modules.items()):
        if module is None or not (name == "routing" or name.startswith("routing.")):
            continue
        for value in list(vars(module).values()):
            if hasattr(value, "py_func") and hasattr(value, "overloads"):
                total += len(value.overloads)
    return total


def counted_job(envelope: Any, prefix: tuple[str, ...] = ("request",), progress: Any = None):
    """Run the job as the real workers do; record the compilations it caused."""
    from app.jobs.executors import run_timed

    _install()
    before = _compiles[0], kernel_overloads()
    out = run_timed(envelope, prefix, progress)
    counts = f"{_compiles[0] - before[0]} {kernel_overloads() - before[1]}"
    (Path(os.environ[COUNT_ENV]) / f"job-{os.getpid()}-{time.monotonic_ns()}").write_text(counts)
    return out


def no_warm_up() -> None:
    """A warm-up that does nothing (to show the counts see a cold worker)."""

"""Job functions for executor tests, importable by freshly spawned worker processes.

Each takes ``(envelope, prefix, progress)`` like ``app.jobs.executors.run_timed``. Their
behaviour is set by the envelope's request, so a test controls when a job ends: ``block``
names a file the job waits for (the test creates it to release the job), ``spin`` keeps a
core busy forever, ``die`` ends the worker process, ``answer_bytes`` makes a large
answer, ``echo`` sends its value back and ``echo_request`` the whole request as the job
received it.
"""

from __future__ import annotations

import json
import os
import time
from pathlib import Path
from typing import Any


def stub_job(envelope: Any, prefix: tuple[str, ...], progress: Any) -> dict[str, Any]:
    """Do what ``envelope["request"]`` says; answer a ``succeeded`` job dict.

    A :class:`~app.jobs.parsed.RawJob` (a batch line, a stored job) is read from its text.
    """
    cap = None
    if hasattr(envelope, "text"):
        cap = envelope.max_time_limit_s
        value = json.loads(envelope.text)
        envelope = value if envelope.kind is None else {
            "id": envelope.id, "kind": envelope.kind, "request": value}
    request = envelope["request"]
    if progress is not None and "progress" in request:
        progress({"best_objective": float(request["progress"]), "elapsed_s": 0.0,
                  "phase": "stub"})
    if "started" in request:  # tell the test (another process) that the job runs
        Path(request["started"]).write_text(str(os.getpid()))
    if "block" in request:
        release = Path(request["block"])
        while not release.exists():
            time.sleep(0.01)
    if request.get("spin"):  # busy forever, like a runaway solve
        while True:
            pass
    if request.get("die"):
        os._exit(3)
    result: dict[str, Any] = {"pid": os.getpid()}
    if "answer_bytes" in request:
        result["blob"] = "x" * int(request["answer_bytes"])
    if "echo" in request:
        result["echo"] = request["echo"]
    if request.get("echo_request"):
        result["request"] = request
        if cap is not None:  # a RawJob's cap, which the real worker applies once validated
            result["max_time_limit_s"] = cap
    return {"id": envelope.get("id"), "kind": envelope.get("kind"), "status": "succeeded",
            "result": result, "duration_s": 0.0}


WARM_GATE_ENV = "DRONEROUTE_TEST_WARM_GATE"


def gated_warm_up() -> None:
    """A worker warm-up the test controls: the first worker to start is the late one.

    ``DRONEROUTE_TEST_WARM_GATE`` names a folder. The first worker to claim ``late`` (an
    exclusive create) writes its pid there and waits until ``release`` exists; every other
    worker warms up at once. So "a worker that starts late" is arranged, not timed.
    """
    gate = Path(os.environ[WARM_GATE_ENV])
    try:
        fd = os.open(gate / "late", os.O_CREAT | os.O_EXCL | os.O_WRONLY)
    except FileExistsError:
        return
    os.write(fd, str(os.getpid()).encode())
    os.close(fd)
    while not (gate / "release").exists():
        time.sleep(0.01)


def broken_warm_up() -> None:
    """A warm-up that fails as a broken install does (a module that does not import)."""
    import app.no_such_module  # noqa: F401


PRELOAD_SEEN_ENV = "DRONEROUTE_TEST_PRELOAD_SEEN"
PRELOADED_MODULES = ("routing.solve", "ortools.sat.python.cp_model", "app.services.plan")


def record_preloaded() -> None:
    """A warm-up that only records which of :data:`PRELOADED_MODULES` the worker already
    has when it starts (inherited from the fork server's preload), into the folder
    ``DRONEROUTE_TEST_PRELOAD_SEEN`` names."""
    import json
    import sys

    seen = {name: name in sys.modules for name in PRELOADED_MODULES}
    (Path(os.environ[PRELOAD_SEEN_ENV]) / f"worker-{os.getpid()}").write_text(json.dumps(seen))

"""Kill a real server with SIGKILL mid-work; the restarted server finishes every job once."""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import time
import urllib.error
import urllib.request
from pathlib import Path

import pytest

from tests.app.factories import plan_body
from tests.conftest import wait_for

pytestmark = pytest.mark.skipif(sys.platform != "linux", reason="uses SIGKILL and /proc")

FINAL = {"succeeded", "failed", "cancelled"}


def _port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Server:
    """``droneroute serve`` in a subprocess on 127.0.0.1."""

    def __init__(self, tmp: Path, port: int) -> None:
        self.base = f"http://127.0.0.1:{port}"
        env = {
            **os.environ,
            "DRONEROUTE_DATABASE_URL": f"sqlite:///{tmp}/jobs.db",
            "DRONEROUTE_WORKERS": "1",
            "DRONEROUTE_JOB_LEASE_S": "2",
            "DRONEROUTE_POLL_INTERVAL_S": "0.2",
            "DRONEROUTE_LOG_LEVEL": "WARNING",
            # This test is about crashes, not limits: on a loaded machine a 3 s solve can
            # take twice as long, which the default grace would stop as a timeout.
            "DRONEROUTE_JOB_GRACE_S": "60",
        }
        env.pop("DRONEROUTE_API_KEYS", None)
        exe = Path(sys.executable).with_name("droneroute")
        self.log = open(tmp / f"server-{port}-{time.time()}.log", "wb")
        self.proc = subprocess.Popen(
            [str(exe), "serve", "--host", "127.0.0.1", "--port", str(port)],
            env=env,
            cwd=tmp,
            stdout=self.log,
            stderr=subprocess.STDOUT,
        )
        wait_for(self._ready, 60, 0.2)

    def _ready(self) -> bool:
        assert self.proc.poll() is None, "server exited"
        try:
            return self.call("GET", "/readyz")[0] == 200
        except OSError:
            return False

    def call(self, method: str, path: str, body: dict | None = None, headers=None):
        data = json.dumps(body).encode() if body is not None else None
        req = urllib.request.Request(
            self.base + path,
            data=data,
            method=method,
            headers={"Content-Type": "application/json", **(headers or {})},
        )
        try:
            with urllib.request.urlopen(req, timeout=30) as r:
                return r.status, json.loads(r.read() or b"null")
        except urllib.error.HTTPError as e:
            return e.code, json.loads(e.read() or b"null")

    def children(self) -> list[int]:
        # Worker processes are started by the executor's threads: read every thread's list.
        pids: list[int] = []
        for path in Path(f"/proc/{self.proc.pid}/task").glob("*/children"):
            try:
                pids += [int(p) for p in path.read_text().split()]
            except OSError:  # the thread ended meanwhile
                continue
        return pids

    def kill(self) -> None:
        self.proc.send_signal(signal.SIGKILL)
        self.proc.wait(10)

    def stop(self) -> None:
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(20)
            except subprocess.TimeoutExpired:
                self.proc.kill()
        self.log.close()


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    stat = Path(f"/proc/{pid}/stat")
    return stat.exists() and stat.read_text().split()[2] != "Z"


def test_sigkill_and_restart_loses_no_job(tmp_path: Path) -> None:
    first = Server(tmp_path, _port())
    second = None
    try:
        ids = []
        for i in range(3):  # quick ones first: they finish before the kill
            env = {"kind": "optimum", "request": {"drone": "m100", "payload_kg": 0.1 * i}}
            ids.append(first.call("POST", "/v1/jobs", env, {"Idempotency-Key": f"k{i}"})[1]["id"])
        for _ in range(3):  # then solves long enough to be cut off mid-run
            env = {"kind": "plan", "request": plan_body(30, time_limit_s=3.0, method="heuristic")}
            status, body = first.call("POST", "/v1/jobs", env)
            assert status == 202
            ids.append(body["id"])

        def state() -> dict[str, dict]:
            return {i: first.call("GET", f"/v1/jobs/{i}")[1] for i in ids}

        wait_for(lambda: any(j["status"] == "running" and j["kind"] == "plan"
                             for j in state().values()), 60)  # fmt: skip
        before = state()
        workers = first.children()
        assert workers, "the server runs its solves in child processes"
        first.kill()
        # Its workers die with it rather than finishing orphaned solves.
        wait_for(lambda: not any(_alive(p) for p in workers), 10)

        second = Server(tmp_path, _port())
        # Accepted before the crash, still known after it, idempotency included.
        retry = {"kind": "optimum", "request": {"drone": "m100", "payload_kg": 0.0}}
        assert second.call("POST", "/v1/jobs", retry, {"Idempotency-Key": "k0"})[1]["id"] == ids[0]

        def all_final() -> dict[str, dict] | None:
            jobs = {i: second.call("GET", f"/v1/jobs/{i}")[1] for i in ids}
            return jobs if all(j["status"] in FINAL for j in jobs.values()) else None

        after = wait_for(all_final, 90, 0.25)
        assert all(j["status"] == "succeeded" for j in after.values()), after
        for i in ids:
            if before[i]["status"] == "succeeded":  # finished once, never run again
                assert after[i]["finished_at"] == before[i]["finished_at"]
                assert after[i]["attempts"] == 1
            elif before[i]["status"] == "running":  # cut off, then run again
                assert after[i]["attempts"] == before[i]["attempts"] + 1
        # Settled for good: nothing runs a finished job again.
        time.sleep(2.5)
        settled = {i: second.call("GET", f"/v1/jobs/{i}")[1] for i in ids}
        assert settled == after
        listing = second.call("GET", "/v1/jobs?limit=100")[1]
        assert sorted(j["id"] for j in listing["items"]) == sorted(ids)
    finally:
        first.stop()
        if second is not None:
            second.stop()

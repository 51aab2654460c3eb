"""Issue 22: HTTP limits of a real ``droneroute serve`` (uvicorn), not of a test client.

The header size cap (431), the header read timeout (408), the connection cap (503 or the
eviction of a connection still sending its head) and problem bodies for malformed requests
live in the server's HTTP protocol, below the ASGI app, so only a real server shows them.
"""

from __future__ import annotations

import json
import os
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from tests.conftest import wait_for

pytestmark = pytest.mark.slow


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _answer(sock: socket.socket, timeout: float = 10.0) -> tuple[int, dict, dict | None]:
    """Read one response (until the server closes or the body is complete)."""
    sock.settimeout(timeout)
    data = b""
    while b"\r\n\r\n" not in data:
        chunk = sock.recv(65536)
        if not chunk:
            break
        data += chunk
    head, _, rest = data.partition(b"\r\n\r\n")
    lines = head.decode("latin-1").split("\r\n")
    status = int(lines[0].split()[1])
    headers = {k.lower(): v.strip() for k, _, v in (ln.partition(":") for ln in lines[1:])}
    length = int(headers.get("content-length", "0"))
    while len(rest) < length:
        chunk = sock.recv(65536)
        if not chunk:
            break
        rest += chunk
    body = json.loads(rest[:length]) if length else None
    return status, headers, body


def _connect(port: int) -> socket.socket:
    return socket.create_connection(("127.0.0.1", port), timeout=10)


@pytest.fixture(scope="module")
def server(tmp_path_factory) -> Iterator[int]:
    tmp = tmp_path_factory.mktemp("limits")
    port = _free_port()
    env = {
        **os.environ,
        "PYTHONPATH": str(Path(__file__).resolve().parents[3]),
        "DRONEROUTE_DATABASE_URL": f"sqlite:///{tmp}/jobs.db",
        "DRONEROUTE_RUN_WORKERS": "false",
        "DRONEROUTE_ACCESS_LOG": "false",
        "DRONEROUTE_HEADER_READ_TIMEOUT_S": "1.5",
        "DRONEROUTE_MAX_CONNECTIONS": "24",
    }
    proc = subprocess.Popen(
        [sys.executable, "-m", "app.cli.main", "serve", "--port", str(port)],
        env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
    )
    try:
        def up() -> bool:
            try:
                with _connect(port) as s:
                    s.sendall(b"GET /healthz HTTP/1.1\r\nhost: x\r\n\r\n")
                    return _answer(s)[0] == 200
            except OSError:
                return False

        wait_for(up, 60, 0.2)
        yield port
    finally:
        proc.terminate()
        proc.wait(30)


def test_a_2_mb_header_is_refused_431(server: int) -> None:
    with _connect(server) as s:
        s.sendall(b"GET /healthz HTTP/1.1\r\nhost: x\r\nx-big: ")
        try:
            for _ in range(32):  # 2 MB in 64 KB pieces; the server answers long before
                s.sendall(b"a" * 65536)
        except OSError:
            pass  # closed by the server after its answer
        status, headers, body = _answer(s)
    assert status == 431
    assert headers["content-type"].startswith("application/problem+json")
    assert body["status"] == 431 and "DRONEROUTE_MAX_HEADER_BYTES" in body["detail"]


def test_a_half_sent_head_is_408_and_closed(server: int) -> None:
    with _connect(server) as s:
        s.sendall(b"GET /healthz HTTP/1.1\r\nhost: x\r\n")  # no blank line: never complete
        status, _, body = _answer(s)
    assert status == 408 and "DRONEROUTE_HEADER_READ_TIMEOUT_S" in body["detail"]


def test_malformed_requests_get_problem_bodies(server: int) -> None:
    with _connect(server) as s:
        s.sendall(b"POST /v1/energy/optimum HTTP/1.1\r\nhost: x\r\ncontent-length: 1x\r\n\r\n")
        status, headers, body = _answer(s)
    assert status == 400
    assert headers["content-type"].startswith("application/problem+json")
    assert body["status"] == 400 and body["detail"]


def test_connections_beyond_the_cap_are_answered_not_dropped(server: int) -> None:
    """40 half-sent heads against a cap of 24: /healthz still gets an answer at once."""
    held = []
    try:
        for _ in range(40):
            s = _connect(server)
            s.sendall(b"GET /healthz HTTP/1.1\r\n")
            held.append(s)
        time.sleep(1.1)  # the oldest have now been sending their heads for over a second
        with _connect(server) as s:
            s.sendall(b"GET /healthz HTTP/1.1\r\nhost: x\r\n\r\n")
            status, headers, body = _answer(s)
        assert status in (200, 503), status
        if status == 503:
            assert body["status"] == 503 and headers["retry-after"] == "1"
        answered = 0
        for s in held:
            try:
                code = _answer(s, 5)[0]
            except (OSError, IndexError, ValueError):
                continue
            assert code in (408, 503)
            answered += 1
        assert answered == len(held)  # every excess connection got an answer
    finally:
        for s in held:
            s.close()

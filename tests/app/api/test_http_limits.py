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


def test_keep_alive_answers_head_and_100_continue_still_work(server: int) -> None:
    # The response head now goes out with the body in one write (http_protocol's
    # _HeadWithBody): answers on one connection stay whole and in order, a HEAD answer (no
    # body follows) is not held back, and a 100 Continue is sent before the body comes.
    body = b'{"drone": "m100", "payload_kg": 0.5}'
    post = (
        b"POST /v1/energy/optimum HTTP/1.1\r\nhost: x\r\ncontent-type: application/json\r\n"
        b"content-length: %d\r\n" % len(body)
    )
    with _connect(server) as s:
        for _ in range(3):
            s.sendall(post + b"\r\n" + body)
            status, headers, answer = _answer(s)
            assert status == 200 and answer is not None and answer["speed_mps"] > 0
            assert headers["x-request-id"]
        s.sendall(b"HEAD /healthz HTTP/1.1\r\nhost: x\r\n\r\n")
        s.settimeout(10)
        head = b""
        while b"\r\n\r\n" not in head:
            chunk = s.recv(65536)
            assert chunk, "the server closed instead of answering HEAD"
            head += chunk
        assert head.split(b" ", 2)[1] in (b"200", b"405")
    with _connect(server) as s:
        s.sendall(post + b"expect: 100-continue\r\n\r\n")
        s.settimeout(10)
        interim = s.recv(65536)
        assert interim.startswith(b"HTTP/1.1 100 "), interim
        s.sendall(body)
        status, _, answer = _answer(s)
        assert status == 200 and answer is not None and answer["speed_mps"] > 0


def test_the_head_is_held_until_the_body_and_nothing_is_lost() -> None:
    from app.api.http_protocol import _HeadWithBody

    class Transport:
        def __init__(self) -> None:
            self.writes: list[bytes] = []
            self.closed = False

        def write(self, data: bytes) -> None:
            self.writes.append(data)

        def close(self) -> None:
            self.closed = True

        def is_closing(self) -> bool:
            return self.closed

    t = Transport()
    out = _HeadWithBody(t, "POST")  # type: ignore[arg-type]
    out.write(b"HTTP/1.1 100 Continue\r\n\r\n")
    out.write(b"HTTP/1.1 200 OK\r\ncontent-length: 2\r\n\r\n")
    assert t.writes == [b"HTTP/1.1 100 Continue\r\n\r\n"]  # the interim answer is not held
    out.write(b"{}")
    out.write(b"more")
    assert t.writes[1:] == [b"HTTP/1.1 200 OK\r\ncontent-length: 2\r\n\r\n{}", b"more"]
    t = Transport()
    out = _HeadWithBody(t, "HEAD")  # type: ignore[arg-type]
    out.write(b"HTTP/1.1 200 OK\r\n\r\n")
    assert t.writes == [b"HTTP/1.1 200 OK\r\n\r\n"]  # no body will follow: sent at once
    t = Transport()
    out = _HeadWithBody(t, "GET")  # type: ignore[arg-type]
    out.write(b"HTTP/1.1 500 Internal Server Error\r\n\r\n")
    out.close()  # an app that failed after starting its answer: the head still goes out
    assert t.writes == [b"HTTP/1.1 500 Internal Server Error\r\n\r\n"] and t.closed

"""HTTP load benchmark of ``droneroute serve`` on loopback.

Starts the service itself (a fresh SQLite database in a temporary folder, a free port on
127.0.0.1, API keys required), drives it from a separate load-generator process, and stops
it. Measures:

* throughput and p50/p99 latency of ``POST /v1/energy/optimum`` and of a 10-delivery
  ``POST /v1/routes/plan`` at 1, 16 and 64 concurrent clients, each the same body again
  (``optimum``, ``plan10``: answers the service may keep) and every request a different
  one (``optimumfresh``, ``plan10fresh``: each solved);
* the event loop under abuse: 8 clients posting 800 KB plan bodies (50 inline drones of
  200 blade stations, 60 deliveries) that end in 422 (more deliveries than a synchronous
  plan takes), while 16
  clients measure the optimum endpoint, then while one client polls ``/healthz``; then the
  same with the bodies sent without an API key (401). Reported: optimum throughput, its
  ratio to the optimum alone (``.vs_alone``), ``/healthz`` p50/p99 (and ``quiet.healthz``,
  with nothing else running);
* the HTTP stack without the energy core (``stack.*``): 64 clients on ``/healthz``, on a
  request with a wrong API key (401) and on a missing job (404);
* 1,500 uploads that stop after a few bytes (``halfsent.*``): how many the server ends
  (with a 408) within 25 s, and the slowest;
* hostile one-off requests (``hostile.*``): evaluates of 1,000 and 2,000 single-stop
  sorties in wind (seconds to the answer or refusal, and its status), a 2 MB header (431)
  and a bad ``Content-Length`` (400);
* the cost of one request through the ASGI app in-process (``inproc.*.us``, no sockets),
  which a shared machine's load does not blur.

With ``--base REV`` (a git revision of this repository, e.g. ``ee5316a`` for the first
round, exported with ``git archive`` into a temporary folder; or ``DIR``, a checkout of
another commit) that version is served too, from the same virtualenv with
``PYTHONPATH=DIR``, and measured in the same run: its numbers are named ``http.base.*`` and
each of ours gets a ``.vs_base`` ratio. Every phase is bounded in requests and in seconds.
Prints one JSON line per number: ``{"name", "value", "unit"}``.

The load generator speaks HTTP/1.1 keep-alive over raw asyncio streams: a full client
library would spend more CPU per request than the server does, and both share two cores.

Usage::

    .venv/bin/python bench/http.py [--quick] [--base ee5316a] [--repeat N] [--only optimum]
"""

from __future__ import annotations

import sys
from pathlib import Path

# This file is named http.py, and Python puts its folder first on sys.path, where it would
# shadow the standard library's http package (urllib, asyncio need it). Drop that entry.
sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != Path(__file__).resolve().parent]

import argparse  # noqa: E402
import asyncio  # noqa: E402
import contextlib  # noqa: E402
import json  # noqa: E402
import multiprocessing as mp  # noqa: E402
import os  # noqa: E402
import random  # noqa: E402
import signal  # noqa: E402
import socket  # noqa: E402
import statistics  # noqa: E402
import subprocess  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
import urllib.error  # noqa: E402
import urllib.request  # noqa: E402
from typing import Any  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
KEY = "bench-key"

OPTIMUM = {"drone": "m100", "payload_kg": 0.5}
PLAN = {
    "depot": {"id": "hub", "lat": 38.54, "lon": -121.76},
    "deliveries": [
        {
            "id": f"p{i}",
            "lat": 38.54 + 0.008 * (i % 4) - 0.012,
            "lon": -121.76 + 0.01 * (i // 4) - 0.01,
            "payload_kg": round(0.4 + 0.15 * i, 2),
        }
        for i in range(10)
    ],
    "fleet": [{"drone": "octo-16", "count": 3}],
    "objective": "energy",
    "solver": {"method": "auto", "time_limit_s": 2},
}
def _inline_drone(k: int, stations: int = 200) -> dict:
    """The octocopter preset of the paper's model as an inline drone, its blade resampled at
    ``stations`` radii (the schema's most): every version accepts it."""
    r0, radius = 0.02, 0.2032
    rs = [r0 + (radius - r0) * (i + 0.5) / stations for i in range(stations)]
    return {
        "name": f"inline-{k}", "empty_mass_kg": 10.0, "max_payload_kg": 8.0, "rotor_count": 8,
        "blades_per_rotor": 2, "rotor_radius_m": radius, "root_cutout_m": r0,
        "blade_stations": [
            {"r_m": r, "chord_m": 0.04 - 0.1 * (r - 0.06) ** 2, "twist_deg": 21.0 - 80.0 * r}
            for r in rs
        ],
        "lift_slope_per_rad": 5.7, "zero_lift_angle_deg": -3.51,
        "blade_drag_coefficient": 0.0216, "body_drag_coefficient_kg_per_m": 0.21,
        "battery_energy_wh": 1000.0,
    }  # fmt: skip


def heavy_plan() -> bytes:
    """A schema-valid plan of about 800 KB (50 inline drones of 200 blade stations each, 60
    deliveries) that a synchronous plan refuses: more than 50 deliveries (422)."""
    rng = random.Random(1)
    body = {
        "depot": {"id": "hub", "lat": 38.54, "lon": -121.76},
        "deliveries": [
            {
                "id": f"p{i}",
                "lat": 38.54 + rng.uniform(-0.05, 0.05),
                "lon": -121.76 + rng.uniform(-0.05, 0.05),
                "payload_kg": rng.uniform(0.1, 2.0),
            }
            for i in range(60)
        ],
        "fleet": [{"drone": _inline_drone(k), "count": 1} for k in range(50)],
        "objective": "energy",
        "solver": {"method": "auto", "time_limit_s": 2},
    }
    return json.dumps(body).encode()


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _head(method: str, path: str, body: bytes, key: str | None) -> bytes:
    auth = f"X-API-Key: {key}\r\n" if key else ""
    return (
        f"{method} {path} HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Type: application/json\r\n"
        f"{auth}Content-Length: {len(body)}\r\n\r\n"
    ).encode()


async def _client(
    port: int, method: str, path: str, body: bytes | list[bytes], key: str | None,
    expect: bytes, stop_at: float, budget: list[int], lat: list[float], errors: list[int],
    pause_s: float = 0.0,
) -> None:  # fmt: skip
    """Send the request again and again (reconnecting when the server closes); time each.

    A list of bodies is sent in turn, shared by all clients (each body once per round)."""
    bodies = body if isinstance(body, list) else [body]
    requests = [_head(method, path, b, key) + b for b in bodies]
    reader = writer = None
    try:
        while budget[0] > 0 and time.perf_counter() < stop_at:
            if writer is None:
                reader, writer = await asyncio.open_connection("127.0.0.1", port)
            budget[0] -= 1
            request = requests[budget[0] % len(requests)]
            t0 = time.perf_counter()
            close = False
            try:
                writer.write(request)
                status_line = await reader.readline()
                length = 0
                while True:
                    line = await reader.readline()
                    if line in (b"\r\n", b""):
                        break
                    low = line.lower()
                    if low.startswith(b"content-length:"):
                        length = int(line[15:])
                    elif low.startswith(b"connection:") and b"close" in low:
                        close = True
                await reader.readexactly(length)
            except (ConnectionError, asyncio.IncompleteReadError):
                errors[0] += 1
                close = True
            else:
                lat.append(time.perf_counter() - t0)
                if not status_line.startswith(b"HTTP/1.1 " + expect):
                    errors[0] += 1
            if close:
                writer.close()
                writer = None
            if pause_s:
                await asyncio.sleep(pause_s)
    finally:
        if writer is not None:
            writer.close()


Spec = tuple[str, str, bytes | list[bytes], str | None, bytes, int, int, float]
"""(method, path, body, key, expected status, clients, requests, pause between) of a load."""


async def _phase(port: int, specs: list[Spec], seconds: float) -> list[tuple[list, int, float]]:
    start = time.perf_counter()
    stop_at = start + seconds
    results, tasks = [], []
    for method, path, body, key, expect, clients, requests, pause in specs:
        budget, lat, errors = [requests], [], [0]
        results.append((lat, errors))
        tasks += [
            _client(port, method, path, body, key, expect, stop_at, budget, lat, errors, pause)
            for _ in range(clients)
        ]
    await asyncio.gather(*tasks)
    wall = time.perf_counter() - start
    return [(lat, errors[0], wall) for lat, errors in results]


def _load(port: int, specs: list[Spec], seconds: float, q) -> None:  # type: ignore[no-untyped-def]
    """Entry of the load-generator process: run one phase, send the samples back."""
    try:
        import uvloop

        uvloop.install()
    except ImportError:
        pass
    q.put(asyncio.run(_phase(port, specs, seconds)))


def _pct(sorted_lat: list[float], p: float) -> float:
    if not sorted_lat:
        return float("nan")
    return sorted_lat[min(len(sorted_lat) - 1, int(p * len(sorted_lat)))]


def _emit(name: str, value: float, unit: str) -> None:
    print(json.dumps({"name": name, "value": round(value, 3), "unit": unit}), flush=True)


class Server:
    """One ``droneroute serve`` process on a free port (``tree``: another checkout)."""

    def __init__(self, tree: Path | None) -> None:
        self.port = _free_port()
        tmp = tempfile.mkdtemp(prefix="droneroute-bench-")
        env = {
            **os.environ,
            "DRONEROUTE_DATABASE_URL": f"sqlite:///{tmp}/bench.db",
            # Access logs off by default (one JSON line per request costs ~25 % of the
            # throughput); DRONEROUTE_LOG_LEVEL=INFO measures with them.
            "DRONEROUTE_LOG_LEVEL": os.environ.get("DRONEROUTE_LOG_LEVEL", "WARNING"),
            "DRONEROUTE_PLAN_WORKERS": "2",
            "DRONEROUTE_WORKERS": "1",
            "DRONEROUTE_API_KEYS": KEY,
        }
        # Serve this checkout (or the base's), whatever the virtualenv's editable install
        # points at.
        env["PYTHONPATH"] = str(tree if tree is not None else ROOT)
        exe = Path(sys.executable).with_name("droneroute")
        self.proc = subprocess.Popen(
            [str(exe), "serve", "--host", "127.0.0.1", "--port", str(self.port)],
            env=env,
            cwd=tmp,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        deadline = time.monotonic() + 90
        while True:
            try:
                urllib.request.urlopen(f"http://127.0.0.1:{self.port}/readyz", timeout=2).read()
                break
            except Exception:
                if time.monotonic() > deadline or self.proc.poll() is not None:
                    self.stop()
                    raise RuntimeError("server did not become ready") from None
                time.sleep(0.2)

    def warm(self, path: str, body: bytes) -> None:
        """First solve per drone, worker imports, connection setup."""
        for _ in range(3):
            req = urllib.request.Request(
                f"http://127.0.0.1:{self.port}{path}",
                body,
                {"Content-Type": "application/json", "X-API-Key": KEY},
            )
            urllib.request.urlopen(req, timeout=60).read()

    def stop(self) -> None:
        self.proc.terminate()
        try:
            self.proc.wait(timeout=20)
        except subprocess.TimeoutExpired:
            self.proc.kill()


def _run(port: int, specs: list[Spec], seconds: float) -> list[tuple[list, int, float]]:
    ctx = mp.get_context("spawn")
    q = ctx.Queue()
    proc = ctx.Process(target=_load, args=(port, specs, seconds, q))
    proc.start()
    out = q.get(timeout=seconds + 180)
    proc.join(timeout=30)
    return out


def _load_phase(server: Server, name: str, path: str, body: bytes, n: int, secs: float,
                clients: int) -> tuple[dict[str, float], int]:  # fmt: skip
    ((lat, errors, wall),) = _run(
        server.port, [("POST", path, body, KEY, b"200", clients, n, 0.0)], secs
    )
    lat.sort()
    out = {
        f"{name}.c{clients}.throughput": len(lat) / wall,
        f"{name}.c{clients}.p50": _pct(lat, 0.50) * 1000,
        f"{name}.c{clients}.p99": _pct(lat, 0.99) * 1000,
        f"{name}.c{clients}.requests": len(lat),
        f"{name}.c{clients}.errors": errors,
    }
    return out, errors


HEALTHZ: Spec = ("GET", "/healthz", b"", None, b"200", 1, 10**7, 0.005)


def _quiet_phase(server: Server, secs: float) -> tuple[dict[str, float], int]:
    ((lat, errors, _),) = _run(server.port, [HEALTHZ], secs)
    lat.sort()
    return {"quiet.healthz.p50": _pct(lat, 0.5) * 1000,
            "quiet.healthz.p99": _pct(lat, 0.99) * 1000}, errors  # fmt: skip


def _heavy_phase(server: Server, name: str, heavy: bytes, key: str | None, expect: bytes,
                 secs: float) -> tuple[dict[str, float], int]:  # fmt: skip
    optimum = json.dumps(OPTIMUM).encode()
    bodies: Spec = ("POST", "/v1/routes/plan", heavy, key, expect, 8, 10**7, 0.0)
    # The optimum endpoint's throughput beside the bodies (16 clients, as measured alone).
    (opt_lat, opt_err, wall), (b_lat, b_err, _) = _run(
        server.port,
        [("POST", "/v1/energy/optimum", optimum, KEY, b"200", 16, 10**7, 0.0), bodies],
        secs,
    )
    # /healthz latency beside the bodies alone (beside 16 optimum clients as well, it would
    # measure the optimum load's queueing, not the bodies' effect).
    (h_lat, h_err, _), _ = _run(server.port, [HEALTHZ, bodies], secs)
    h_lat.sort()
    out = {
        f"{name}.optimum.c16.throughput": len(opt_lat) / wall,
        f"{name}.healthz.p50": _pct(h_lat, 0.50) * 1000,
        f"{name}.healthz.p99": _pct(h_lat, 0.99) * 1000,
        f"{name}.bodies.throughput": len(b_lat) / wall,
        f"{name}.bodies.unexpected": b_err,
    }
    return out, opt_err + h_err


def _stack_phase(server: Server, n: int, secs: float) -> tuple[dict[str, float], int]:
    """The HTTP stack without the energy core: 64 clients on /healthz, a 401 and a 404."""
    optimum = json.dumps(OPTIMUM).encode()
    out: dict[str, float] = {}
    failures = 0
    for name, spec in (
        ("stack.healthz", ("GET", "/healthz", b"", None, b"200", 64, n, 0.0)),
        ("stack.unauthorized", ("POST", "/v1/energy/optimum", optimum, "wrong", b"401", 64, n,
                                0.0)),
        ("stack.job404", ("GET", "/v1/jobs/none", b"", KEY, b"404", 64, n, 0.0)),
    ):  # fmt: skip
        ((lat, errors, wall),) = _run(server.port, [spec], secs)
        out[f"{name}.c64.throughput"] = len(lat) / wall
        failures += errors
    return out, failures


async def _half_sent(port: int, n: int, wait_s: float) -> tuple[int, int, float]:
    """Open ``n`` uploads that stop after a few bytes; how many the server ends (and how)."""

    async def one() -> tuple[bool, bool, float]:
        reader, writer = await asyncio.open_connection("127.0.0.1", port)
        writer.write(_head("POST", "/v1/energy/optimum", b"x" * 1000, KEY) + b'{"drone"')
        await writer.drain()
        t0 = time.perf_counter()
        try:
            data = await asyncio.wait_for(reader.read(), wait_s)
        except TimeoutError:
            return False, False, wait_s
        finally:
            writer.close()
        return True, data.startswith(b"HTTP/1.1 408"), time.perf_counter() - t0

    got = await asyncio.gather(*(one() for _ in range(n)))
    return sum(g[0] for g in got), sum(g[1] for g in got), max(g[2] for g in got)


def _half_sent_load(port: int, n: int, wait_s: float, q) -> None:  # type: ignore[no-untyped-def]
    q.put(asyncio.run(_half_sent(port, n, wait_s)))


def _half_sent_phase(server: Server, n: int) -> tuple[dict[str, float], int]:
    """``n`` half-sent bodies: the server should end each after its body-read timeout."""
    wait_s = 25.0
    ctx = mp.get_context("spawn")
    q = ctx.Queue()
    proc = ctx.Process(target=_half_sent_load, args=(server.port, n, wait_s, q))
    proc.start()
    ended, answered_408, slowest = q.get(timeout=wait_s + 120)
    proc.join(timeout=30)
    return {
        "halfsent.ended": ended,
        "halfsent.answered_408": answered_408,
        "halfsent.still_open": n - ended,
        "halfsent.slowest_end_s": slowest,
    }, 0


def _sorties_body(n: int) -> bytes:
    """An evaluate of ``n`` single-stop sorties in wind at 60 m (issue 22's hostile case)."""
    rng = random.Random(0)
    deliveries = [
        {"id": f"d{i}", "lat": 38.54 + rng.uniform(-0.03, 0.03),
         "lon": -121.76 + rng.uniform(-0.03, 0.03), "payload_kg": 0.5}
        for i in range(n)
    ]  # fmt: skip
    return json.dumps({
        "depot": PLAN["depot"], "deliveries": deliveries,
        "fleet": [{"drone": "octo-16", "count": 50}],
        "conditions": {"cruise_altitude_m": 60, "wind": {"speed_mps": 5, "from_deg": 270}},
        "sorties": [{"drone": "octo-16", "stops": [d["id"]]} for d in deliveries],
    }).encode()  # fmt: skip


def _hostile_phase(server: Server) -> tuple[dict[str, float], int]:
    """Seconds to an answer (and its status) of the hostile one-off requests: evaluates of
    1,000 and 2,000 single-stop sorties (to answer or refuse within 15 s), a 2 MB header
    (refused 431), a bad Content-Length (a 400 problem)."""
    out: dict[str, float] = {}
    for n in (1000, 2000):
        body = _sorties_body(n)
        t0 = time.perf_counter()
        req = urllib.request.Request(
            f"http://127.0.0.1:{server.port}/v1/routes/evaluate", body,
            {"Content-Type": "application/json", "X-API-Key": KEY},
        )  # fmt: skip
        try:
            status = urllib.request.urlopen(req, timeout=120).status
        except urllib.error.HTTPError as exc:
            status = exc.code
        out[f"hostile.evaluate{n}.seconds"] = time.perf_counter() - t0
        out[f"hostile.evaluate{n}.status"] = status
    for name, raw in (
        ("header2mb", b"GET /healthz HTTP/1.1\r\nhost: x\r\nx-big: " + b"a" * (2 << 20)
         + b"\r\n\r\n"),
        ("badlength", b"POST /v1/energy/optimum HTTP/1.1\r\nhost: x\r\n"
         b"content-length: 1x\r\n\r\n"),
    ):  # fmt: skip
        t0 = time.perf_counter()
        status = 0
        with socket.create_connection(("127.0.0.1", server.port), timeout=30) as sock:
            try:
                sock.sendall(raw)
            except OSError:
                pass  # closed after its answer
            with contextlib.suppress(OSError, ValueError, IndexError):
                status = int(sock.recv(4096).split(b" ", 2)[1])
        out[f"hostile.{name}.seconds"] = time.perf_counter() - t0
        out[f"hostile.{name}.status"] = status
    return out, 0


def phases(scale: float) -> list[tuple[str, Any]]:
    """(label, measure(server) -> (numbers, failures)) of every phase, in order."""
    optimum = json.dumps(OPTIMUM).encode()
    plan = json.dumps(PLAN).encode()

    def fresh(clients: int) -> list[bytes]:
        # Every request a different plan (payloads shifted, per phase too): no answer can
        # come from the workers' cache of exact answers, so this is the solve throughput.
        base = 1000 * clients
        return [
            json.dumps({**PLAN, "deliveries": [
                {**d, "payload_kg": round(d["payload_kg"] + 1e-6 * (base + k), 6)}
                for d in PLAN["deliveries"]
            ]}).encode()
            for k in range(int(400 * scale) + 1)
        ]  # fmt: skip
    def fresh_optimum(clients: int) -> list[bytes]:
        # Every request a different payload: the fast path's answers by body (a cache)
        # never hit, so this is the uncached optimum's throughput.
        base = 100_000 * clients
        return [json.dumps({**OPTIMUM, "payload_kg": round(0.5 + 1e-9 * (base + k), 9)}
                           ).encode() for k in range(int(20000 * scale) + 1)]  # fmt: skip
    heavy = heavy_plan()
    secs = 10.0 if scale >= 1 else 4.0
    out: list[tuple[str, Any]] = []
    for name, path, body, n, limit_s in (
        ("optimum", "/v1/energy/optimum", optimum, int(20000 * scale), 10.0),
        ("optimumfresh", "/v1/energy/optimum", fresh_optimum, int(20000 * scale), 10.0),
        ("plan10", "/v1/routes/plan", plan, int(400 * scale), 20.0),
        ("plan10fresh", "/v1/routes/plan", fresh, int(400 * scale), 20.0),
    ):
        first = body(0)[0] if callable(body) else body
        out.append((f"warm {name}", lambda srv, p=path, b=first: (srv.warm(p, b), ({}, 0))[1]))
        for clients in (1, 16, 64):
            sent = body(clients) if callable(body) else body
            out.append((
                f"{name} c{clients}",
                lambda srv, a=(name, path, sent, n, limit_s, clients): _load_phase(srv, *a),
            ))  # fmt: skip
    out.append(("stack", lambda srv: _stack_phase(srv, int(20000 * scale), secs)))
    out.append(("quiet", lambda srv: _quiet_phase(srv, secs)))
    out.append(("halfsent", lambda srv: _half_sent_phase(srv, 1500)))
    out.append(("hostile", _hostile_phase))
    for name, key, expect in (("heavy422", KEY, b"422"), ("heavy401", None, b"401")):
        out.append((
            name, lambda srv, a=(name, heavy, key, expect, secs): _heavy_phase(srv, *a)
        ))  # fmt: skip
    return out


def in_process(n: int = 3000) -> dict[str, float]:
    """Microseconds per request through the ASGI app alone (no sockets, no load generator).

    Separates the HTTP stack's cost from the machine's noise: ``healthz`` (routing and the
    middleware), ``unauthorized`` (a wrong key on an energy route), ``optimum`` (the hot
    path, the same body again: an answer the fast path keeps) and ``optimumfresh`` (a new
    payload every request: validation, the solve and the serialisation, as a server's
    ``optimumfresh`` phase does).
    """
    from app.main import create_app
    from app.settings import Settings

    tmp = tempfile.mkdtemp(prefix="droneroute-bench-")
    app = create_app(
        Settings(_env_file=None, database_url=f"sqlite:///{tmp}/x.db", api_keys=KEY,
                 access_log=False)
    )  # fmt: skip
    body = json.dumps(OPTIMUM).encode()
    # One payload per request of the fresh run (warm-up included), none of them repeated.
    fresh = iter([
        json.dumps({**OPTIMUM, "payload_kg": round(0.5 + 1e-9 * k, 9)}).encode()
        for k in range(n + 201)
    ])  # fmt: skip

    def scope(path: str, method: str, key: bytes | None) -> dict:
        headers = [(b"content-type", b"application/json")]
        if key is not None:
            headers.append((b"x-api-key", key))
        return {"type": "http", "asgi": {"version": "3.0"}, "http_version": "1.1",
                "method": method, "scheme": "http", "path": path, "raw_path": path.encode(),
                "query_string": b"", "root_path": "", "headers": headers,
                "client": ("127.0.0.1", 1), "server": ("127.0.0.1", 80), "state": {}}  # fmt: skip

    async def receive() -> dict:
        return {"type": "http.request", "body": body, "more_body": False}

    async def receive_fresh() -> dict:
        return {"type": "http.request", "body": next(fresh), "more_body": False}

    async def send(message: dict) -> None:
        return None

    async def run() -> dict[str, float]:
        out = {}
        for name, sc, recv in (
            ("healthz", scope("/healthz", "GET", None), receive),
            ("unauthorized", scope("/v1/energy/optimum", "POST", b"wrong"), receive),
            ("optimum", scope("/v1/energy/optimum", "POST", KEY.encode()), receive),
            ("optimumfresh", scope("/v1/energy/optimum", "POST", KEY.encode()), receive_fresh),
        ):
            for _ in range(200):
                await app(dict(sc), recv, send)
            t0 = time.perf_counter()
            for _ in range(n):
                await app(dict(sc), recv, send)
            out[f"inproc.{name}.us"] = (time.perf_counter() - t0) / n * 1e6
        return out

    return asyncio.run(run())


def _in_process_of(tree: Path | None) -> dict[str, float]:
    """:func:`in_process` of this tree, or of ``tree`` in a subprocess (its own imports)."""
    if tree is None:
        return in_process()
    env = {**os.environ, "PYTHONPATH": str(tree)}
    out = subprocess.run(
        [sys.executable, __file__, "--in-process"], env=env, cwd=tempfile.gettempdir(),
        capture_output=True, text=True, check=True, timeout=600,
    )  # fmt: skip
    return {
        row["name"].removeprefix("http."): row["value"]
        for row in map(json.loads, out.stdout.splitlines())
    }


def _unit(name: str) -> str:
    last = name.rsplit(".", 1)[1]
    return {"throughput": "req/s", "p50": "ms", "p99": "ms", "vs_alone": "ratio",
            "vs_base": "ratio", "us": "us", "slowest_end_s": "s", "seconds": "s",
            "status": "http-status"}.get(last, "requests")  # fmt: skip


def _base_tree(base: str) -> Path:
    """The folder to serve the base version from: ``base`` itself when it is a folder, else
    the git revision ``base`` of this repository exported into a temporary folder."""
    if Path(base).is_dir():
        return Path(base)
    rev = subprocess.run(
        ["git", "-C", str(ROOT), "rev-parse", "--verify", f"{base}^{{commit}}"],
        capture_output=True, text=True, check=False,
    )
    if rev.returncode != 0:
        raise SystemExit(f"--base {base}: neither a folder nor a git revision of {ROOT}")
    tree = Path(tempfile.mkdtemp(prefix="droneroute-base-"))
    archive = subprocess.Popen(
        ["git", "-C", str(ROOT), "archive", rev.stdout.strip()], stdout=subprocess.PIPE
    )
    subprocess.run(["tar", "-x", "-C", str(tree)], stdin=archive.stdout, check=True)
    archive.wait()
    print(json.dumps({"base": base, "commit": rev.stdout.strip(), "tree": str(tree)}),
          file=sys.stderr)
    return tree


def main() -> int:
    """Run the benchmark; exit 1 when any request failed."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="fewer requests (smoke run)")
    ap.add_argument(
        "--base", default=None,
        help="a git revision (or a checkout folder) of a version to compare with",
    )
    ap.add_argument(
        "--repeat", type=int, default=1, help="run each phase N times (median reported)"
    )
    ap.add_argument(
        "--only", default=None, help="run only the phases whose label starts with this"
    )
    ap.add_argument(
        "--in-process", action="store_true", help="only the in-process cost per request"
    )
    args = ap.parse_args()
    if args.base is not None:
        args.base = _base_tree(args.base)
    if args.in_process:
        for name, value in in_process().items():
            _emit(f"http.{name}", value, _unit(name))
        return 0
    # A terminated benchmark still stops its servers (the finally below).
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(1))
    scale = 0.2 if args.quick else 1.0
    failures = 0
    samples: dict[str, dict[str, list[float]]] = {"ours": {}, "base": {}}
    servers: dict[str, Server] = {}
    try:
        servers["ours"] = Server(None)
        if args.base is not None:
            servers["base"] = Server(args.base)
        # Phase by phase, each version in turn (alternating who goes first), so both see
        # the same state of a shared machine.
        todo = [
            (label, measure)
            for label, measure in phases(scale)
            if args.only is None or label.startswith(("warm", args.only))
        ]
        turn = 0
        for _label, measure in todo:
            for _ in range(args.repeat):
                turn += 1
                for which in sorted(servers, reverse=bool(turn % 2)):
                    got, failed = measure(servers[which])
                    for key, value in got.items():
                        samples[which].setdefault(key, []).append(value)
                    if which == "ours":
                        failures += failed
    finally:
        for server in servers.values():
            server.stop()
    numbers = {
        which: {key: statistics.median(values) for key, values in got.items()}
        for which, got in samples.items()
    }
    if args.only is None or args.only.startswith("inproc"):
        numbers["ours"].update(_in_process_of(None))
        if args.base is not None:
            numbers["base"].update(_in_process_of(args.base))
    for into in numbers.values():
        for name in ("heavy422", "heavy401"):
            if f"{name}.optimum.c16.throughput" in into and "optimum.c16.throughput" in into:
                into[f"{name}.optimum.c16.vs_alone"] = (
                    into[f"{name}.optimum.c16.throughput"] / into["optimum.c16.throughput"]
                )
    base, ours = numbers["base"], numbers["ours"]
    for name, value in base.items():
        _emit(f"http.base.{name}", value, _unit(name))
    for name, value in ours.items():
        _emit(f"http.{name}", value, _unit(name))
        if name.endswith((".throughput", ".us")) and base.get(name):
            _emit(f"http.{name}.vs_base", value / base[name], "ratio")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())

"""Start-up: how soon each way in answers, beside ``python -c "import numpy"`` (issue 18).

Every figure is the median of 5 fresh processes (``--quick``: 1 compose start, the rest
still 5), printed as one JSON line ``{"name", "value", "unit", ...}`` carrying the same
run's ``import numpy`` median (``numpy_import_s``) and the ratio to it, so a loaded
machine's numbers can still be read against the targets:

- ``cli_optimum_s``: ``droneroute optimum examples/optimum.json`` (a preset), process wall.
- ``cli_plan_exact_10_s``: ``droneroute plan`` on examples/plan_davis.json (10 deliveries)
  with ``solver.method`` ``exact``, process wall.
- ``serve_ready_s``: ``droneroute serve`` from process start to ``/readyz`` 200, on a fresh
  database (the kernels come from the cache ``make install`` built).
- ``image_ready_s``: ``podman run`` of the image to ``/readyz`` 200 on a fresh container.
- ``image_size_mb``: the image's size, with its largest layers and installed packages.
- ``compose_plan_job_ok``: fresh starts of the stack (API, worker and PostgreSQL, the
  database last; docker/image-test.sh's layout) whose plan job succeeded, of 5.

The checkout's bytecode is compiled first (``compileall``), as an install compiles it. The
image figures are skipped, with the reason, when podman or the images are missing
(``make image``).

    .venv/bin/python bench/startup.py [--quick] [--no-image]
"""

from __future__ import annotations

import sys
from pathlib import Path

# Run as a script, this folder comes first on sys.path and bench/http.py would shadow the
# standard library's http (urllib needs it): drop the folder from the path.
_HERE = Path(__file__).resolve().parent
sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != _HERE]

import argparse  # noqa: E402
import json  # noqa: E402
import os  # noqa: E402
import shutil  # noqa: E402
import signal  # noqa: E402
import socket  # noqa: E402
import statistics  # noqa: E402
import subprocess  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
import urllib.error  # noqa: E402
import urllib.request  # noqa: E402
from collections.abc import Callable  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
RUNS = 5
READY_TIMEOUT_S = 300.0
IMAGE = os.environ.get("IMAGE", "localhost/droneroute:latest")
PG_IMAGE = os.environ.get("PG_IMAGE", "localhost/droneroute-postgres:latest")
PODMAN = [str(ROOT / "docker" / "podman.sh")]
CLI = [sys.executable, "-m", "app.cli.main"]


def emit(name: str, value: float, unit: str, numpy_s: float | None = None, **extra) -> None:
    row: dict = {"name": name, "value": round(value, 4), "unit": unit}
    if numpy_s:
        row["numpy_import_s"] = round(numpy_s, 4)
        if unit == "s":
            row["ratio_to_numpy"] = round(value / numpy_s, 2)
    row.update(extra)
    print(json.dumps(row), flush=True)


def skip(name: str, reason: str) -> None:
    print(json.dumps({"name": name, "skipped": reason}), flush=True)


def median_of(runs: int, once: Callable[[], float]) -> float:
    return statistics.median(once() for _ in range(runs))


def wall(cmd: list[str], **kwargs) -> float:
    """Wall time (s) of one process, which must succeed."""
    start = time.perf_counter()
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, cwd=ROOT, **kwargs)
    return time.perf_counter() - start


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def http_status(url: str) -> int | None:
    try:
        with urllib.request.urlopen(url, timeout=5) as r:
            return r.status
    except urllib.error.HTTPError as exc:
        return exc.code
    except OSError:
        return None


def wait_ready(base: str, alive: Callable[[], bool]) -> float:
    """Seconds until ``base``/readyz answers 200 (polled every 50 ms)."""
    start = time.perf_counter()
    while http_status(base + "/readyz") != 200:
        if not alive():
            raise RuntimeError(f"{base}: the server exited before /readyz turned 200")
        if time.perf_counter() - start > READY_TIMEOUT_S:
            raise RuntimeError(f"{base}/readyz not 200 within {READY_TIMEOUT_S} s")
        time.sleep(0.05)
    return time.perf_counter() - start


def post_json(url: str, body: dict) -> dict:
    req = urllib.request.Request(url, json.dumps(body).encode(),
                                 {"Content-Type": "application/json"})
    with urllib.request.urlopen(req, timeout=60) as r:
        return json.loads(r.read())


# -- the command line and the service, from this checkout -----------------------------------


def cli_plan_request(folder: Path) -> Path:
    request = json.loads((ROOT / "examples" / "plan_davis.json").read_text())
    assert len(request["deliveries"]) == 10
    request["solver"] = {**request.get("solver", {}), "method": "exact"}
    path = folder / "plan_exact_10.json"
    path.write_text(json.dumps(request))
    return path


def serve_once(folder: Path) -> float:
    """``droneroute serve`` on a fresh database: process start to /readyz 200."""
    port = free_port()
    db = tempfile.mkdtemp(dir=folder)
    env = {**os.environ, "DRONEROUTE_DATABASE_URL": f"sqlite:///{db}/jobs.db",
           "DRONEROUTE_ACCESS_LOG": "false", "DRONEROUTE_LOG_LEVEL": "WARNING"}
    start = time.perf_counter()
    proc = subprocess.Popen([*CLI, "serve", "--port", str(port)], cwd=ROOT, env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        wait_ready(f"http://127.0.0.1:{port}", lambda: proc.poll() is None)
        return time.perf_counter() - start
    finally:
        proc.send_signal(signal.SIGTERM)
        try:
            proc.wait(30)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


# -- the image ----------------------------------------------------------------------------


def podman(*args: str, check: bool = True) -> str:
    done = subprocess.run([*PODMAN, *args], check=check, capture_output=True, text=True)
    return done.stdout.strip()


def image_problem() -> str | None:
    """Why the image figures cannot be measured here, or None."""
    if shutil.which("podman") is None:
        return "podman is not installed (make image installs it)"
    for image in (IMAGE, PG_IMAGE):
        if subprocess.run(["podman", "image", "exists", image]).returncode != 0:
            return f"no image {image}: run make image"
    return None


def running(name: str) -> bool:
    return podman("inspect", "-f", "{{.State.Running}}", name, check=False) == "true"


def image_ready_once() -> float:
    port = free_port()
    name = f"droneroute-bench-{os.getpid()}-{port}"
    start = time.perf_counter()
    podman("run", "-d", "--name", name, "-p", f"127.0.0.1:{port}:8000", IMAGE)
    try:
        wait_ready(f"http://127.0.0.1:{port}", lambda: running(name))
        return time.perf_counter() - start
    finally:
        podman("rm", "-f", "-t", "5", name, check=False)


def largest_packages(count: int = 8) -> list[dict]:
    """The image's largest installed packages (MB), from ``du`` inside a container."""
    script = ('site=$(python -c "import sysconfig; print(sysconfig.get_paths()[\'purelib\'])")'
              ' && du -sk "$site"/* | sort -n -r | head -n ' + str(count))
    out = podman("run", "--rm", IMAGE, "sh", "-c", script, check=False)
    rows = []
    for line in out.splitlines():
        size_kb, _, path = line.partition("\t")
        if size_kb.strip().isdigit():
            rows.append({"size_mb": round(int(size_kb) / 1e3, 1), "package": Path(path).name})
    return rows


def compile_bytecode() -> None:
    """Write this checkout's bytecode, as an install does: a checkout run with
    ``PYTHONDONTWRITEBYTECODE`` (or never run) would compile every module in every timed
    process, which no installed droneroute does."""
    subprocess.run([sys.executable, "-m", "compileall", "-q", "energy", "routing", "app"],
                   cwd=ROOT, check=True, stdout=subprocess.DEVNULL)


def image_size() -> tuple[float, list[dict]]:
    """The image's size (MB) and its four largest layers (MB, and the step that made it)."""
    size_b = float(podman("image", "inspect", "-f", "{{.Size}}", IMAGE))
    history = json.loads(podman("history", "--no-trunc", "--format", "json", IMAGE))
    layers = [{"size_mb": round(float(h.get("size", 0)) / 1e6, 1),
               "step": str(h.get("CreatedBy") or h.get("createdBy") or "")[:120]}
              for h in history]
    layers.sort(key=lambda r: -r["size_mb"])
    return size_b / 1e6, layers[:4]


def compose_once() -> bool:
    """A fresh stack (API and worker first, PostgreSQL last); True if its plan job succeeds."""
    tag = f"droneroute-bench-stack-{os.getpid()}-{free_port()}"
    pg_port, api_port = free_port(), free_port()
    db_url = f"postgresql://droneroute:droneroute@127.0.0.1:{pg_port}/droneroute"
    names = [f"{tag}-api", f"{tag}-worker", f"{tag}-db"]
    try:
        podman("run", "-d", "--name", names[0], "--network", "host",
               "-e", f"DRONEROUTE_DATABASE_URL={db_url}", "-e", "DRONEROUTE_RUN_WORKERS=false",
               IMAGE, "droneroute", "serve", "--host", "127.0.0.1", "--port", str(api_port))
        podman("run", "-d", "--name", names[1], "--network", "host",
               "-e", f"DRONEROUTE_DATABASE_URL={db_url}", IMAGE,
               "droneroute", "worker", "--workers", "1")
        podman("run", "-d", "--name", names[2], "--network", "host",
               "-e", "POSTGRES_USER=droneroute", "-e", "POSTGRES_PASSWORD=droneroute",
               "-e", "POSTGRES_DB=droneroute", PG_IMAGE,
               "-c", "listen_addresses=127.0.0.1", "-c", f"port={pg_port}")
        base = f"http://127.0.0.1:{api_port}"
        wait_ready(base, lambda: all(running(n) for n in names))
        request = json.loads((ROOT / "examples" / "plan_davis.json").read_text())
        job = post_json(base + "/v1/jobs", {"kind": "plan", "request": request})
        ends = time.monotonic() + READY_TIMEOUT_S
        while time.monotonic() < ends:
            with urllib.request.urlopen(f"{base}/v1/jobs/{job['id']}", timeout=10) as r:
                status = json.loads(r.read())["status"]
            if status in ("succeeded", "failed", "cancelled"):
                return status == "succeeded"
            time.sleep(0.25)
        return False
    except (RuntimeError, OSError, subprocess.CalledProcessError) as exc:
        print(json.dumps({"name": "compose_start_error", "error": str(exc)[:300]}),
              file=sys.stderr)
        return False
    finally:
        for name in names:
            podman("rm", "-f", "-t", "5", name, check=False)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="one compose start, not five")
    parser.add_argument("--no-image", action="store_true", help="skip the image figures")
    args = parser.parse_args()

    compile_bytecode()
    numpy_s = median_of(RUNS, lambda: wall([sys.executable, "-c", "import numpy"]))
    emit("numpy_import_s", numpy_s, "s")
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        emit("cli_optimum_s", median_of(RUNS, lambda: wall(
            [*CLI, "optimum", "examples/optimum.json"])), "s", numpy_s,
            target="<= 0.6 s idle, <= 3x import numpy loaded")
        plan = cli_plan_request(folder)
        emit("cli_plan_exact_10_s", median_of(RUNS, lambda: wall(
            [*CLI, "plan", str(plan)])), "s", numpy_s, target="<= 1.5 s")
        emit("serve_ready_s", median_of(RUNS, lambda: serve_once(folder)), "s", numpy_s,
             target="<= 5 s idle, <= 15x import numpy loaded")

    problem = "--no-image given" if args.no_image else image_problem()
    if problem:
        for name in ("image_ready_s", "image_size_mb", "compose_plan_job_ok"):
            skip(name, problem)
        return
    emit("image_ready_s", median_of(RUNS, image_ready_once), "s", numpy_s, target="<= 10 s")
    size_mb, layers = image_size()
    emit("image_size_mb", size_mb, "MB", largest_layers=layers,
         largest_packages=largest_packages(), target="<= 700 MB")
    starts = 1 if args.quick else 5
    ok = sum(compose_once() for _ in range(starts))
    emit("compose_plan_job_ok", ok, "starts", of=starts, target="5 of 5")


if __name__ == "__main__":
    main()

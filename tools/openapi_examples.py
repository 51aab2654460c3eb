"""Record the OpenAPI document's response examples from real runs of the service.

Run: ``PYTHONPATH=$PWD .venv/bin/python tools/openapi_examples.py`` (about 20 s); it writes
``app/api/openapi_examples.json``, which ``app.main`` merges into ``/openapi.json`` (then
regenerate ``openapi.json`` with ``droneroute openapi``). Every success example is the body
a request example of that operation answered; every error example is the problem body a real
request answered (an unknown drone, a wrong API key, a bad field, a clashing job id, ...),
or, for the statuses a short run cannot provoke (busy, timeout, overload), the body the
service's own problem builder makes for them. ``tests/app/api/test_api_examples.py`` checks the
result against the schemas.
"""

from __future__ import annotations

import json
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
OUT = ROOT / "app" / "api" / "openapi_examples.json"
KEY = "example-key"
_VOLATILE = ("runtime_s", "created_at", "started_at", "finished_at", "updated_at")


def _steady(body: Any) -> Any:
    """``body`` with wall times zeroed, so the file changes only when the answers do."""
    if isinstance(body, dict):
        return {k: (0.0 if k in _VOLATILE and isinstance(v, float) else _steady(v))
                for k, v in body.items()}  # fmt: skip
    if isinstance(body, list):
        return [_steady(v) for v in body]
    return body


def main() -> None:
    """Run every example against a fresh service and write the examples file."""
    from fastapi.testclient import TestClient

    from app.api.errors import http_problem
    from app.main import create_app
    from app.settings import Settings

    tmp = tempfile.mkdtemp(prefix="droneroute-examples-")
    settings = Settings(_env_file=None, database_url=f"sqlite:///{tmp}/jobs.db", workers=1,  # type: ignore[call-arg]
                        plan_workers=1, api_keys=[KEY], access_log=False)  # fmt: skip
    app = create_app(settings)
    out: dict[str, dict[str, dict[str, Any]]] = {}

    def keep(path: str, method: str, status: int, body: Any) -> None:
        out.setdefault(path, {}).setdefault(method, {}).setdefault(str(status), _steady(body))

    with TestClient(app) as c:
        h = {"X-API-Key": KEY}
        schema = c.get("/openapi.json").json()
        for path, item in schema["paths"].items():
            for method, op in item.items():
                body = op.get("requestBody", {}).get("content", {}).get("application/json", {})
                for ex in (body.get("examples") or {}).values():
                    r = c.request(method.upper(), path, json=ex["value"], headers=h)
                    keep(path, method, r.status_code, r.json())
        for path, concrete in (("/healthz",) * 2, ("/readyz",) * 2, ("/v1/drones",) * 2,
                               ("/v1/drones/{drone_id}", "/v1/drones/m100"), ("/v1/jobs",) * 2):
            r = c.get(concrete, headers=h)
            keep(path, "get", r.status_code, r.json())
        # A job to read, and one to cancel.
        env = {"kind": "optimum", "request": {"drone": "m100", "payload_kg": 0.5}, "id": "ex-1"}
        c.post("/v1/jobs", json=env, headers=h)
        for _ in range(100):
            r = c.get("/v1/jobs/ex-1", headers=h)
            if r.json().get("status") in ("succeeded", "failed"):
                break
            time.sleep(0.1)
        keep("/v1/jobs/{job_id}", "get", r.status_code, r.json())
        clash = c.post("/v1/jobs", json={**env, "request": {"drone": "m100", "payload_kg": 0.1}},
                       headers=h)  # fmt: skip
        keep("/v1/jobs", "post", clash.status_code, clash.json())
        done = c.delete("/v1/jobs/ex-1", headers=h)
        keep("/v1/jobs/{job_id}", "delete", done.status_code, done.json())
        slow = {"kind": "plan", "id": "ex-2", "request": {
            **schema["paths"]["/v1/routes/plan"]["post"]["requestBody"]["content"][
                "application/json"]["examples"]["latlon"]["value"],
            "solver": {"method": "heuristic", "time_limit_s": 30}}}  # fmt: skip
        c.post("/v1/jobs", json=slow, headers=h)
        cancelled = c.delete("/v1/jobs/ex-2", headers=h)
        keep("/v1/jobs/{job_id}", "delete", cancelled.status_code, cancelled.json())
        # Errors from real requests.
        for path, item in schema["paths"].items():
            for method, op in item.items():
                codes = set(op["responses"])
                concrete = path.replace("{drone_id}", "nope").replace("{job_id}", "nope")
                if "401" in codes:
                    r = c.request(method.upper(), concrete, json={},
                                  headers={"X-API-Key": "wrong"})  # fmt: skip
                    keep(path, method, r.status_code, r.json())
                if "404" in codes:
                    r = c.request(method.upper(), concrete, headers=h)
                    keep(path, method, r.status_code, r.json())
                if "415" in codes:
                    r = c.request(method.upper(), concrete, content=b"payload_kg=1",
                                  headers={**h, "Content-Type": "text/plain"})  # fmt: skip
                    keep(path, method, r.status_code, r.json())
                if "422" in codes and method == "post":
                    r = c.post(concrete, json={"payload_kg": -1}, headers=h)
                    keep(path, method, r.status_code, r.json())
                if "422" in codes and method in ("get", "delete"):
                    bad = concrete.replace("nope", "x" * 300) if "nope" in concrete else (
                        concrete + "?limit=0")  # fmt: skip
                    r = c.request(method.upper(), bad, headers=h)
                    if r.status_code == 422:
                        keep(path, method, 422, r.json())
        # Statuses a short run cannot provoke: the body the service's problem builder makes.
        made = {
            408: "the request body did not arrive within 10 s",
            413: "request body larger than 1048576 bytes (DRONEROUTE_MAX_BODY_BYTES)",
            429: "this API key has 100 unfinished jobs (DRONEROUTE_MAX_QUEUED_JOBS_PER_KEY); "
            "retry after Retry-After seconds",
            503: "every synchronous solver is busy; retry shortly or submit a job "
            "(POST /v1/jobs)",
            504: "the solve overran its deadline of 13.0 s and was stopped; submit it as a "
            "job (POST /v1/jobs)",
        }
        for path, item in schema["paths"].items():
            for method, op in item.items():
                for code in op["responses"]:
                    if code.isdigit() and int(code) in made:
                        keep(path, method, int(code), http_problem(int(code), made[int(code)]))
    OUT.write_text(json.dumps(out, indent=1, sort_keys=True, allow_nan=False) + "\n")
    print(f"wrote {OUT.relative_to(ROOT)}")


if __name__ == "__main__":
    main()

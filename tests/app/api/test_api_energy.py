"""Drones, energy, health and error handling through the HTTP API."""

from __future__ import annotations

import pytest

from tests.conftest import wait_warm

DRONE_SUMMARY = {"id", "source", "drone", "optimal_pitch_deg", "c_j_per_m_per_kg"}
OPTIMUM = {
    "total_mass_kg", "pitch_deg", "speed_mps", "power_w", "epm_j_per_m", "c_j_per_m_per_kg",
    "rotor_speed_radps", "induced_velocity_mps", "thrust_per_rotor_n",
}  # fmt: skip
PROBLEM = {"type", "title", "status", "detail"}


def _problem(r, status: int) -> dict:
    assert r.status_code == status, r.text
    assert r.headers["content-type"].startswith("application/problem+json")
    body = r.json()
    assert PROBLEM <= body.keys() and body["status"] == status
    return body


def test_list_and_get_drones(client) -> None:
    r = client.get("/v1/drones")
    assert r.status_code == 200
    drones = r.json()
    ids = [d["id"] for d in drones]
    assert {"m100", "alta8", "octo-16"} <= set(ids) and ids == sorted(ids)
    assert all(DRONE_SUMMARY <= d.keys() for d in drones)
    one = client.get("/v1/drones/octo-16").json()
    assert one == next(d for d in drones if d["id"] == "octo-16")
    body = _problem(client.get("/v1/drones/nope"), 404)
    assert "nope" in body["detail"]


def test_optimum_fields_and_physics(client) -> None:
    light = client.post("/v1/energy/optimum", json={"drone": "m100", "payload_kg": 0.0}).json()
    heavy = client.post("/v1/energy/optimum", json={"drone": "m100", "payload_kg": 0.8}).json()
    assert OPTIMUM <= light.keys()
    # EPM* = C·m by definition of C. (Θ* independent of mass is the paper's result without
    # avionics power; the presets now carry their avionics, so it is not asserted here.)
    assert heavy["epm_j_per_m"] == pytest.approx(
        heavy["c_j_per_m_per_kg"] * heavy["total_mass_kg"], rel=1e-6
    )
    assert heavy["epm_j_per_m"] > light["epm_j_per_m"]


def test_range_mission_curve(client) -> None:
    rng = client.post("/v1/energy/range", json={"drone": "octo-16", "payload_kg": 1.0}).json()
    assert {"range_m", "speed_mps", "flight_time_s", "usable_energy_j"} <= rng.keys()
    assert rng["range_m"] == pytest.approx(rng["speed_mps"] * rng["flight_time_s"], rel=1e-6)
    mis = client.post(
        "/v1/energy/mission", json={"drone": "octo-16", "payload_kg": 1.0, "distance_m": 5000}
    ).json()
    keys = {"energy_j", "energy_wh", "speed_mps", "flight_time_s", "battery_fraction", "feasible"}
    assert keys <= mis.keys()
    assert mis["energy_wh"] == pytest.approx(mis["energy_j"] / 3600)
    assert mis["feasible"] is True
    cur = client.post(
        "/v1/energy/curve", json={"drone": "m100", "payload_kg": 0.5, "speeds_mps": [5, 10, 12]}
    ).json()
    assert [p["speed_mps"] for p in cur["points"]] == [5, 10, 12]
    # 15 m/s would need more than 85 % of the m100's rotor speed: refused, naming the margin.
    over = client.post(
        "/v1/energy/curve", json={"drone": "m100", "payload_kg": 0.5, "speeds_mps": [5, 10, 15]}
    )
    assert over.status_code == 422 and "max_cruise_rotor_speed_fraction" in over.text
    assert all(
        {"speed_mps", "pitch_deg", "power_w", "epm_j_per_m"} <= p.keys() for p in cur["points"]
    )


def test_inline_drone_matches_preset(client) -> None:
    preset = client.get("/v1/drones/m100").json()["drone"]
    # A preset is answered by the middleware's fast path, an inline drone by the router:
    # both must give the very same document.
    for path, extra in (("optimum", {}), ("range", {}), ("mission", {"distance_m": 3000})):
        a = client.post(f"/v1/energy/{path}", json={"drone": preset, "payload_kg": 0.3, **extra})
        b = client.post(f"/v1/energy/{path}", json={"drone": "m100", "payload_kg": 0.3, **extra})
        assert a.status_code == b.status_code == 200
        assert a.json() == b.json()
        assert a.headers["content-type"] == b.headers["content-type"] == "application/json"
    text = client.get("/metrics").text
    assert 'route="/v1/energy/optimum",status="200"' in text  # fast path is measured too


def test_infeasible_payload_names_field_and_limit(client) -> None:
    r = client.post("/v1/energy/optimum", json={"drone": "m100", "payload_kg": 50})
    body = _problem(r, 422)
    assert body["errors"][0]["loc"] == ["body", "payload_kg"]
    assert "max_payload_kg" in body["detail"]


def test_validation_and_unknown_preset(client) -> None:
    body = _problem(client.post("/v1/energy/mission", json={"drone": "m100", "payload_kg": 1}), 422)
    assert ["body", "distance_m"] in [e["loc"] for e in body["errors"]]
    body = _problem(client.post("/v1/energy/range", json={"drone": "x9", "payload_kg": 0}), 422)
    assert body["errors"][0]["loc"] == ["body", "drone"]
    body = _problem(client.post("/v1/energy/range", json={"drone": "m100", "payload_kg": -1}), 422)
    assert body["errors"][0]["loc"] == ["body", "payload_kg"]
    body = _problem(
        client.post(
            "/v1/energy/range", content=b"{not json", headers={"content-type": "application/json"}
        ),
        422,
    )
    assert body["errors"][0]["loc"][0] == "body"
    bad_utf8 = b'\xff/U\xfe\x04'
    for path in ("/v1/energy/optimum", "/v1/routes/plan", "/v1/jobs"):
        r = client.post(path, content=bad_utf8, headers={"content-type": "application/json"})
        assert _problem(r, 422)["errors"][0]["loc"] == ["body"]


def test_http_errors_are_problems(client) -> None:
    _problem(client.get("/v1/nothing-here"), 404)
    r = client.get("/v1/energy/optimum")
    _problem(r, 405)
    assert r.headers["allow"] == "POST"
    r = client.post(
        "/v1/energy/optimum", content=b"drone=m100", headers={"content-type": "text/plain"}
    )
    assert "application/json" in _problem(r, 415)["detail"]


def test_body_limit_by_header_and_by_stream(client) -> None:
    limit = client.app.state.settings.max_body_bytes
    big = b'{"drone": "m100", "payload_kg": 0.5, "pad": "' + b"x" * limit + b'"}'
    body = _problem(
        client.post(
            "/v1/energy/optimum", content=big, headers={"content-type": "application/json"}
        ),
        413,
    )
    assert str(limit) in body["detail"]

    def chunks():  # no Content-Length: the limit must hold on what actually arrives
        for _ in range(limit // 65536 + 2):
            yield b"x" * 65536

    r = client.post(
        "/v1/energy/optimum", content=chunks(), headers={"content-type": "application/json"}
    )
    _problem(r, 413)


def test_health_ready_metrics_and_request_id(client) -> None:
    assert client.get("/healthz").json()["status"] == "ok"
    ready = client.get("/readyz").json()
    assert ready["status"] == "ok" and ready["checks"]["database"] == "ok"
    r = client.get("/v1/drones", headers={"X-Request-ID": "trace-123"})
    assert r.headers["x-request-id"] == "trace-123"
    assert len(client.get("/healthz").headers["x-request-id"]) == 32
    text = client.get("/metrics").text
    assert 'droneroute_http_requests_total{method="GET",route="/v1/drones",status="200"}' in text
    assert "droneroute_http_request_duration_seconds_bucket" in text
    assert "droneroute_jobs_queue_depth" in text


def test_internal_error_leaks_no_traceback(tmp_path) -> None:
    from fastapi.testclient import TestClient

    from app.main import create_app
    from tests.conftest import service_settings

    app = create_app(service_settings(tmp_path))

    @app.get("/v1/boom")
    def boom() -> None:
        raise RuntimeError("secret internals at /srv/app.py line 42")

    # No lifespan: this checks the handler only, without starting workers.
    r = TestClient(app, raise_server_exceptions=False).get("/v1/boom")
    body = _problem(r, 500)
    assert "secret" not in r.text and "Traceback" not in r.text
    assert body["request_id"] == r.headers["x-request-id"]


def test_api_keys(tmp_path) -> None:
    from fastapi.testclient import TestClient

    from app.main import create_app
    from tests.conftest import service_settings

    app = create_app(service_settings(tmp_path, api_keys="k1,k2"))
    c = TestClient(app)
    body = _problem(c.get("/v1/drones"), 401)
    assert "X-API-Key" in body["detail"]
    _problem(c.get("/v1/drones", headers={"X-API-Key": "wrong"}), 401)
    _problem(c.post("/v1/energy/optimum", json={"drone": "m100", "payload_kg": 0}), 401)
    _problem(c.get("/v1/jobs"), 401)
    assert c.get("/v1/drones", headers={"X-API-Key": "k2"}).status_code == 200
    ok = c.post(
        "/v1/energy/optimum", json={"drone": "m100", "payload_kg": 0}, headers={"X-API-Key": "k1"}
    )
    assert ok.status_code == 200
    assert c.get("/healthz").status_code == 200  # health stays open
    assert c.get("/metrics").status_code == 200


def test_every_openapi_example_runs(client) -> None:
    """Swagger's examples work as they stand: each answers 2xx."""
    doc = client.get("/openapi.json").json()
    ran = 0
    for path, item in doc["paths"].items():
        for method, op in item.items():
            media = op.get("requestBody", {}).get("content", {}).get("application/json", {})
            for name, example in media.get("examples", {}).items():
                r = client.request(method.upper(), path, json=example["value"])
                assert r.status_code in (200, 202), (path, name, r.text)
                ran += 1
    assert ran >= 10


def test_readyz_reports_a_dead_worker(tmp_path) -> None:
    from fastapi.testclient import TestClient

    from app.main import create_app
    from tests.conftest import service_settings, wait_for

    with TestClient(create_app(service_settings(tmp_path, run_workers=False))) as c:
        wait_warm(c)  # the workers warm up after the server starts
        assert c.get("/readyz").status_code == 200
        slot = c.app.state.pools["plan"]._slots[0]
        slot.proc.kill()
        slot.proc.join(5)
        r = wait_for(lambda: (r := c.get("/readyz")).status_code == 503 and r, 10)
        assert "workers:plan" in r.json()["detail"]
        assert c.get("/healthz").status_code == 200  # alive, just not ready
        # The dead idle worker is replaced within a few seconds and readiness recovers.
        wait_for(lambda: c.get("/readyz").status_code == 200, 20, 0.25)
        assert c.app.state.pools["plan"]._slots[0] is not slot


def test_json_log_lines_carry_request_id() -> None:
    import json
    import logging

    from app.telemetry.logs import JsonFormatter, request_id_var

    token = request_id_var.set("rid-42")
    try:
        record = logging.makeLogRecord(
            {"name": "droneroute.access", "levelname": "INFO", "msg": "request", "status": 200}
        )
        line = json.loads(JsonFormatter().format(record))
    finally:
        request_id_var.reset(token)
    assert line["request_id"] == "rid-42" and line["status"] == 200 and line["msg"] == "request"

"""The energy subcommands end to end, as a user runs them."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from app.schemas.energy import CurveResponse, MissionResponse, OptimumResponse, RangeResponse

ROOT = Path(__file__).resolve().parents[3]


def run(*args: str, stdin: str | None = None) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "app.cli.main", *args],
        input=stdin,
        capture_output=True,
        text=True,
        cwd=ROOT,
        check=False,
        timeout=120,
    )


@pytest.mark.parametrize(
    ("command", "request_body", "model"),
    [
        ("optimum", {"drone": "m100", "payload_kg": 0.5}, OptimumResponse),
        ("range", {"drone": "alta8", "payload_kg": 4}, RangeResponse),
        ("mission", {"drone": "octo-16", "payload_kg": 2, "distance_m": 8000}, MissionResponse),
        ("curve", {"drone": "m100", "payload_kg": 0.5, "speeds_mps": [5, 10]}, CurveResponse),
    ],
)
def test_command_prints_the_contract_response(tmp_path, command, request_body, model):
    path = tmp_path / "req.json"
    path.write_text(json.dumps(request_body))
    proc = run(command, str(path))
    assert proc.returncode == 0, proc.stderr
    model.model_validate_json(proc.stdout)


def test_optimum_reads_standard_input_and_reports_contract_fields():
    proc = run("optimum", "-", stdin='{"drone": "octo-16", "payload_kg": 8}')
    assert proc.returncode == 0
    out = json.loads(proc.stdout)
    for field in (
        "total_mass_kg",
        "pitch_deg",
        "speed_mps",
        "power_w",
        "epm_j_per_m",
        "c_j_per_m_per_kg",
        "rotor_speed_radps",
        "induced_velocity_mps",
        "thrust_per_rotor_n",
    ):
        assert field in out
    assert out["epm_j_per_m"] == pytest.approx(out["c_j_per_m_per_kg"] * 18.0)


@pytest.mark.parametrize(
    ("stdin", "status", "needle"),
    [
        ('{"drone": "m100", "payload_kg": 9}', 422, "max_payload_kg"),
        ('{"drone": "m100"}', 422, "payload_kg"),
        ('{"drone": "nope", "payload_kg": 0}', 422, "known presets"),
        ("{not json", 400, "Malformed JSON"),
        ('{"drone": "m100", "payload_kg": NaN}', 422, "finite"),
    ],
)
def test_bad_input_exits_2_with_a_problem_and_no_traceback(stdin, status, needle):
    proc = run("optimum", "-", stdin=stdin)
    assert proc.returncode == 2
    body = json.loads(proc.stderr)
    assert body["status"] == status
    assert needle in json.dumps(body)
    assert "Traceback" not in proc.stderr and proc.stdout == ""


def test_missing_file_and_bad_usage_exit_2():
    proc = run("range", "/nonexistent/req.json")
    assert proc.returncode == 2 and json.loads(proc.stderr)["status"] == 400
    proc = run("optimum")
    assert proc.returncode == 2 and "Traceback" not in proc.stderr


def test_drones_lists_every_preset_with_its_optimum():
    proc = run("drones")
    assert proc.returncode == 0
    listed = {d["id"]: d for d in json.loads(proc.stdout)}
    assert {"m100", "alta8", "octo-16"} <= set(listed)
    assert all(
        0 < d["optimal_pitch_deg"] < 45 and d["c_j_per_m_per_kg"] > 0 for d in listed.values()
    )


def test_figures_writes_three_pngs(tmp_path):
    proc = run("figures", "--drone", "m100", "--out", str(tmp_path))
    assert proc.returncode == 0, proc.stderr
    files = json.loads(proc.stdout)["files"]
    assert len(files) == 3
    for f in files:
        assert Path(f).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        assert Path(f).stat().st_size > 10_000


def test_cli_holds_requests_to_json_types_like_the_service():
    """A string or boolean where a number belongs is bad input on every way in."""
    for body in (
        '{"drone": "m100", "payload_kg": "0.5"}',
        '{"drone": "m100", "payload_kg": false}',
    ):
        proc = run("optimum", "-", stdin=body)
        assert proc.returncode == 2
        assert json.loads(proc.stderr)["errors"][0]["loc"] == ["payload_kg"]

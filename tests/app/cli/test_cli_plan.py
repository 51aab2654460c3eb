"""``droneroute plan`` outputs and messages, and ``droneroute drones``, as a user runs them."""

from __future__ import annotations

import json
import os
import pty
import subprocess
import sys
from pathlib import Path

from render_cases import city, planned

from app.cli.drones import COLUMNS, drone_row, format_table
from app.cli.plan import STDERR_REASONS_MAX, infeasible_message
from app.services.drones import list_drones

ROOT = Path(__file__).resolve().parents[3]


def run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "app.cli.main", *args],
        capture_output=True, text=True, cwd=ROOT, timeout=180, check=False,
    )  # fmt: skip


def test_infeasible_plan_says_why_on_stderr_and_exits_3(tmp_path: Path) -> None:
    body = city(4)  # the last parcel is too heavy for every drone
    path = tmp_path / "req.json"
    path.write_text(json.dumps(body))
    out = {k: tmp_path / f"plan.{k}" for k in ("png", "geojson", "html")}
    proc = run("plan", str(path), *(a for k, p in out.items() for a in (f"--{k}", str(p))))
    assert proc.returncode == 3
    plan = json.loads(proc.stdout)
    assert plan["status"] == "infeasible"
    heavy = body["deliveries"][-1]["id"]
    assert "infeasible" in proc.stderr and heavy in proc.stderr
    assert plan["unserved"][0]["reason"] in proc.stderr
    # Every requested output is still written: the planner wants to see the partial plan.
    assert out["png"].read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert json.loads(out["geojson"].read_text())["type"] == "FeatureCollection"
    assert "L.map(" in out["html"].read_text()


def test_feasible_plan_prints_nothing_on_stderr(tmp_path: Path) -> None:
    body = city(4)
    body["deliveries"] = body["deliveries"][:-1]  # drop the too-heavy parcel
    path = tmp_path / "req.json"
    path.write_text(json.dumps(body))
    proc = run("plan", str(path))
    assert proc.returncode == 0, proc.stderr
    assert proc.stderr == ""


def test_infeasible_message_lists_at_most_the_stated_number() -> None:
    _req, resp = planned(city(4))
    many = resp.model_copy(update={"unserved": resp.unserved * (STDERR_REASONS_MAX + 5)})
    text = infeasible_message(many)
    assert text.count(resp.unserved[0].reason) == STDERR_REASONS_MAX
    assert "and 5 more" in text
    assert "1 delivery cannot" in infeasible_message(resp)


def test_drones_json_when_piped_has_one_summary_row_per_preset() -> None:
    proc = run("drones")
    assert proc.returncode == 0, proc.stderr
    rows = json.loads(proc.stdout)
    assert len(proc.stdout.splitlines()) < 40 * len(rows)  # no blade stations
    presets = {s.id for s in list_drones()}
    assert {r["id"] for r in rows} == presets
    for r in rows:
        assert r["speed_full_mps"] > r["speed_empty_mps"] > 0  # V* grows with mass
        assert r["range_empty_m"] > r["range_full_m"] > 0
        assert "drone" not in r
    full = json.loads(run("drones", "--full").stdout)
    assert all("blade" in json.dumps(r["drone"]) for r in full)


def test_drones_on_a_terminal_is_a_table() -> None:
    primary, secondary = pty.openpty()
    proc = subprocess.Popen(
        [sys.executable, "-m", "app.cli.main", "drones"],
        stdout=secondary, stderr=subprocess.PIPE, cwd=ROOT,
    )  # fmt: skip
    os.close(secondary)
    chunks = []
    while True:
        try:
            chunk = os.read(primary, 4096)
        except OSError:  # the child closed the terminal
            break
        if not chunk:
            break
        chunks.append(chunk)
    os.close(primary)
    assert proc.wait(timeout=120) == 0
    text = b"".join(chunks).decode()
    lines = [line for line in text.splitlines() if line.strip()]
    assert len(lines) == 2 + len(list_drones())  # header, rule, one row per preset
    assert lines[0].split()[0] == "id" and "range full km" in lines[0]
    assert not text.lstrip().startswith("[")


def test_table_rows_align_and_show_each_column() -> None:
    rows = [drone_row(s) for s in list_drones()]
    table = format_table(rows).splitlines()
    assert len({len(line) for line in table[:2]}) == 1  # header and rule equally wide
    for header, _, _ in COLUMNS:
        assert header in table[0]
    octo = next(line for line in table if line.startswith("octo-16"))
    row = next(r for r in rows if r["id"] == "octo-16")
    assert f"{row['range_empty_m'] / 1000:.1f}" in octo
    assert f"{row['c_j_per_m_per_kg']:.3f}" in octo

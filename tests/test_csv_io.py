"""CSV in and out (issue 20): deliveries from a spreadsheet, the schedule as a printout."""

from __future__ import annotations

import csv
import io
import json
import subprocess
import sys
from pathlib import Path

import pytest

from app.csv_io import (
    CsvError,
    read_deliveries_csv,
    request_with_csv,
    schedule_csv,
    write_deliveries_csv,
)
from app.schemas.routes import PlanRequest
from app.services.plan import plan

ROOT = Path(__file__).resolve().parents[1]
BASE = {"depot": {"id": "hub", "lat": 38.54, "lon": -121.76},
        "fleet": [{"drone": "octo-16", "count": 2}],
        "start_time": "2026-06-01T08:00:00-07:00",
        "solver": {"method": "heuristic", "time_limit_s": 2}}  # fmt: skip


def _request() -> PlanRequest:
    deliveries = [
        {"id": "p1", "lat": 38.55, "lon": -121.74, "payload_kg": 1.2},
        {"id": "p2", "lat": 38.53, "lon": -121.73, "payload_kg": 2.5, "hover_s": 20.0,
         "time_window": {"earliest_s": 600.0, "latest_s": 3000.0}},
        {"id": "p3", "lat": 38.56, "lon": -121.78, "payload_kg": 0.8, "priority": 5},
        {"id": "é-4", "lat": 38.52, "lon": -121.79, "payload_kg": 3.0 / 7.0},
    ]  # fmt: skip
    return PlanRequest.model_validate({**BASE, "deliveries": deliveries})


@pytest.mark.parametrize("sep", [",", ";"])
def test_deliveries_round_trip(sep: str) -> None:
    req = _request()
    text = write_deliveries_csv(req.deliveries, sep=sep)
    back = request_with_csv(BASE, "\ufeff" + text, "day.csv")  # with a BOM, as Excel writes
    assert [d.model_dump() for d in back.deliveries] == [d.model_dump() for d in req.deliveries]


def test_semicolons_decimal_commas_and_clock_windows() -> None:
    text = ("id;lat;lon;payload_kg;earliest;latest\n"
            "a;38,55;-121,74;1,5;2026-06-01T08:30:00-07:00;\n"
            "\n"
            "b;38.53;-121.73;2;;3600\n")  # fmt: skip
    req = request_with_csv(BASE, text, "d.csv")
    a, b = req.deliveries
    assert (a.lat, a.lon, a.payload_kg) == (38.55, -121.74, 1.5)
    assert a.time_window.earliest_s == 1800.0 and b.time_window.latest_s == 3600.0
    assert b.time_window.earliest_s == 0.0


@pytest.mark.parametrize(
    ("text", "line", "column", "words"),
    [
        ("id,lat,lon,payload_kg\na,38.5,-121.7,1\nb,38.5,-121.7,heavy\n", 3, "payload_kg",
         "not a number"),
        ("id,lat,lon,payload_kg\na,38.5,-121.7,1\nb,38.5,-121.7,-2\n", 3, "payload_kg",
         "greater than or equal"),
        ("id,lat,lon,payload_kg,colour\na,38.5,-121.7,1,red\n", 1, "colour", "unknown column"),
        ("id,lat,payload_kg\na,38.5,1\n", 1, "lon", "missing column"),
        ("id,lat,lon,payload_kg\na,38.5,-121.7\n", 2, None, "fields"),
        ("id,lat,lon,payload_kg,priority\na,38.5,-121.7,1,1.5\n", 2, "priority", "whole"),
        ("id,lat,lon,payload_kg,earliest\na,38.5,-121.7,1,tomorrow\n", 2, "earliest",
         "datetime"),
        ("id,lat,lon,payload_kg\na,38.5,-121.7,1\na,38.6,-121.7,1\n", 3, "id", "already"),
    ],
)  # fmt: skip
def test_bad_rows_name_their_line_and_column(text, line, column, words) -> None:
    with pytest.raises(CsvError) as exc:
        request_with_csv(BASE, text, "d.csv")
    assert (exc.value.line, exc.value.column) == (line, column)
    assert words in str(exc.value) and f"d.csv line {line}" in str(exc.value)


def test_quoted_fields_and_multiline_cells_keep_physical_line_numbers() -> None:
    text = 'id,lat,lon,payload_kg\n"a, the\nfirst",38.5,-121.7,1\nb,38.5,-121.7,x\n'
    with pytest.raises(CsvError) as exc:
        read_deliveries_csv(text, "d.csv")
    assert exc.value.line == 4  # the second record starts on the file's fourth line


def test_schedule_csv_has_one_row_per_stop_matching_the_plan() -> None:
    req = _request()
    resp = plan(req)
    rows = list(csv.DictReader(io.StringIO(schedule_csv(req, resp))))
    served = [(k, stop) for k, s in enumerate(resp.sorties) for stop in s.stops]
    assert sorted((int(r["sortie"]), r["delivery"]) for r in rows) == sorted(served)
    for r in rows:
        s = resp.sorties[int(r["sortie"])]
        n = int(r["stop"])
        assert s.stops[n] == r["delivery"] and r["drone"] == s.vehicle_id
        assert float(r["arrival_s"]) == pytest.approx(s.legs[n].arrive_s, abs=1e-9)
        assert float(r["departure_s"]) >= float(r["arrival_s"])
        assert r["arrival_at"].startswith("2026-06-01T") and r["arrival_at"].endswith("-07:00")
        assert float(r["payload_on_board_kg"]) == pytest.approx(s.legs[n].payload_kg)
        assert 0 < float(r["cruise_energy_so_far_j"]) <= float(r["sortie_energy_j"]) + 1e-6
        assert float(r["battery_fraction"]) == pytest.approx(s.battery_fraction)


def _cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "app.cli.main", "plan", *args],
                          capture_output=True, text=True, cwd=ROOT, timeout=120,
                          check=False)  # fmt: skip


def test_cli_deliveries_and_schedule_csv(tmp_path: Path) -> None:
    req_path = tmp_path / "req.json"
    req_path.write_text(json.dumps(BASE))
    deliveries = tmp_path / "day.csv"
    deliveries.write_text(write_deliveries_csv(_request().deliveries, sep=";"),
                          encoding="utf-8-sig")  # fmt: skip
    out = tmp_path / "schedule.csv"
    run = _cli(str(req_path), "--deliveries", str(deliveries), "--schedule-csv", str(out))
    assert run.returncode == 0, run.stderr
    planned = json.loads(run.stdout)
    rows = list(csv.DictReader(out.open(encoding="utf-8")))
    assert len(rows) == sum(len(s["stops"]) for s in planned["sorties"]) == 4
    # A bad row: exit 2, the problem names the file, the line and the column.
    deliveries.write_text("id,lat,lon,payload_kg\na,38.55,-121.74,1\nb,38.53,x,1\n")
    bad = _cli(str(req_path), "--deliveries", str(deliveries))
    assert bad.returncode == 2
    body = json.loads(bad.stderr)
    assert body["errors"][0]["loc"] == [str(deliveries), 3, "lon"]
    assert "line 3" in body["detail"] and "'lon'" in body["detail"]

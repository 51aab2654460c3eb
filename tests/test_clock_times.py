"""Clock times (issue 20): start_time, windows as timestamps, every *_s time with its *_at."""

from __future__ import annotations

from datetime import datetime, timedelta

import pytest
from pydantic import ValidationError

from app.render.geojson import plan_geojson
from app.render.layout import sortie_label
from app.schemas import parse_strict
from app.schemas.routes import PlanRequest
from app.services.plan import plan

START = "2026-06-01T08:00:00+02:00"


def _body(**window) -> dict:
    return {
        "start_time": START,
        "depot": {"id": "hub", "x_m": 0, "y_m": 0},
        "deliveries": [
            {"id": "a", "x_m": 900.0, "y_m": 300.0, "payload_kg": 1.0, "time_window": window},
            {"id": "b", "x_m": -700.0, "y_m": 500.0, "payload_kg": 0.5},
        ],
        "fleet": [{"drone": "octo-16", "count": 1}],
        "solver": {"method": "exact", "time_limit_s": 5},
    }


def _at(text: str) -> datetime:
    at = datetime.fromisoformat(text)
    assert at.utcoffset() == timedelta(hours=2)  # in the start_time's own offset
    return at


def test_windows_as_clock_times_become_seconds_and_survive_a_round_trip() -> None:
    req = PlanRequest.model_validate(
        _body(earliest="2026-06-01T06:30:00Z", latest="2026-06-01T09:00:00+02:00")
    )
    w = req.deliveries[0].time_window
    assert (w.earliest_s, w.latest_s) == (1800.0, 3600.0)  # 06:30 UTC is 08:30 at +02:00
    # HTTP, the CLI and jobs hold requests to JSON's strict types; jobs dump the request
    # and read it again: both forms then agree and are accepted.
    strict = parse_strict(PlanRequest, _body(earliest="2026-06-01T06:30:00Z"))
    assert strict.deliveries[0].time_window.earliest_s == 1800.0
    again = parse_strict(PlanRequest, req.model_dump(mode="json", by_alias=True))
    assert again.deliveries[0].time_window.earliest_s == 1800.0


@pytest.mark.parametrize(
    ("change", "field", "words"),
    [
        ({"start_time": None}, "earliest", "start_time"),
        ({"window": {"earliest": "2026-06-01T07:00:00+02:00"}}, "earliest", "0 to"),
        ({"window": {"earliest": "2026-06-01T08:30:00+02:00", "earliest_s": 60}},
         "earliest", "disagree"),
        ({"window": {"earliest": "2026-06-01T09:00:00+02:00",
                     "latest": "2026-06-01T08:30:00+02:00"}}, "latest", "at least"),
        ({"window": {"earliest": "2026-06-01T08:30:00"}}, "earliest", "timezone"),
    ],
)  # fmt: skip
def test_bad_clock_windows_name_their_field(change: dict, field: str, words: str) -> None:
    window = change.get("window", {"earliest": "2026-06-01T08:30:00+02:00"})
    body = _body(**window)
    if "start_time" in change:
        body["start_time"] = change["start_time"]
    with pytest.raises(ValidationError) as exc:
        PlanRequest.model_validate(body)
    err = exc.value.errors()[0]
    assert err["loc"][:3] == ("deliveries", 0, "time_window") and field in err["loc"]
    assert words in err["msg"]


def test_every_time_is_answered_as_a_clock_time_too() -> None:
    req = PlanRequest.model_validate(_body(earliest="2026-06-01T08:30:00+02:00"))
    resp = plan(req)
    start = _at(START)
    assert resp.start_time is not None and _at(resp.start_time) == start
    assert resp.makespan_s is not None
    assert abs((_at(resp.makespan_at) - start).total_seconds() - resp.makespan_s) <= 0.5
    for s in resp.sorties:
        assert abs((_at(s.start_at) - start).total_seconds() - s.start_s) <= 0.5
        assert abs((_at(s.end_at) - start).total_seconds() - s.end_s) <= 0.5
        for leg in s.legs:
            assert abs((_at(leg.arrive_at) - start).total_seconds() - leg.arrive_s) <= 0.5
            assert abs((_at(leg.depart_at) - start).total_seconds() - leg.depart_s) <= 0.5
    stop = next(st for day in resp.schedule for st in day.stops if st.id == "a")
    assert stop.arrive_s + stop.wait_s >= 1800 - 1e-6 and stop.hover_wait_s == stop.wait_s
    assert _at(stop.depart_at) >= _at("2026-06-01T08:30:00+02:00")
    # The maps and the GeoJSON speak clock time too.
    label = sortie_label(0, resp.sorties[0], req)
    assert f", {_at(resp.sorties[0].start_at):%H:%M}-" in label
    doc = plan_geojson(req, resp)
    a = next(f["properties"] for f in doc["features"] if f["properties"].get("id") == "a")
    assert _at(a["arrive_at"]) and doc["plan"]["start_time"] == resp.start_time


def test_without_start_time_no_clock_times() -> None:
    body = _body(earliest_s=1800)
    del body["start_time"]
    resp = plan(PlanRequest.model_validate(body))
    assert resp.start_time is None and resp.makespan_at is None
    assert all(s.start_at is None and s.start_s is not None for s in resp.sorties)

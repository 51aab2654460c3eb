"""Deliveries from a spreadsheet, and the schedule a dispatcher prints (issue 20).

``droneroute plan REQUEST.json --deliveries FILE.csv`` takes the plan's deliveries from a
CSV; ``--schedule-csv FILE`` writes one row per stop. Both are plain CSV as spreadsheets
write it: UTF-8 (a byte-order mark is fine), ``,`` or ``;`` between fields (with ``;``, a
decimal comma such as ``1,5`` is read as 1.5), a header row naming the columns.

Deliveries columns: ``id``, ``lat`` and ``lon`` (or ``x_m`` and ``y_m``), ``payload_kg``;
optional ``earliest``, ``latest`` (seconds from the plan's start, or ISO 8601 clock times
with an offset, which need the request's ``start_time``), ``hover_s``, ``priority``. An
empty cell is an absent value. Every error names the file, the line and the column.
"""

from __future__ import annotations

import csv
import io
import re
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from pydantic import ValidationError

from app.schemas import parse_strict
from app.schemas.routes import PlanRequest, PlanResponse

DELIVERY_COLUMNS = ("id", "lat", "lon", "x_m", "y_m", "payload_kg", "earliest", "latest",
                    "hover_s", "priority")  # fmt: skip
_NUMBER_COLUMNS = frozenset({"lat", "lon", "x_m", "y_m", "payload_kg", "hover_s"})
_WINDOW_COLUMNS = ("earliest", "latest")
_DECIMAL_COMMA = re.compile(r"^[+-]?\d+,\d+$")

SCHEDULE_COLUMNS = (
    "drone", "sortie", "stop", "delivery", "arrival_s", "departure_s", "arrival_at",
    "departure_at", "wait_s", "payload_on_board_kg", "cruise_energy_so_far_j",
    "sortie_energy_j", "sortie_energy_wh", "battery_fraction",
)  # fmt: skip


class CsvError(ValueError):
    """A CSV that cannot be read as deliveries; the message names the line and column.

    Attributes
    ----------
    line, column
        Where (1-based physical line, column name); ``column`` is None for a whole-row or
        whole-file error.
    """

    def __init__(self, source: str, line: int, column: str | None, msg: str) -> None:
        where = f"{source} line {line}" + (f" column {column!r}" if column else "")
        super().__init__(f"{where}: {msg}")
        self.source, self.line, self.column = source, line, column


def _separator(header: str) -> str:
    # A header has no quoted commas in practice; whichever separator it uses more wins.
    return ";" if header.count(";") > header.count(",") else ","


def _number(text: str, sep: str) -> float:
    if sep == ";" and _DECIMAL_COMMA.match(text):
        text = text.replace(",", ".")
    return float(text)


def read_deliveries_csv(text: str, source: str = "deliveries.csv") -> tuple[list[dict], list[int]]:
    """The deliveries of a CSV as request dicts, and the line each came from.

    Parameters
    ----------
    text
        The file's text (a leading byte-order mark is dropped).
    source
        The file's name, for messages.

    Returns
    -------
    (deliveries, lines)
        ``deliveries`` in the request's shape (``time_window`` built from ``earliest`` and
        ``latest``), ``lines[i]`` the 1-based line of delivery ``i``.

    Raises
    ------
    CsvError
        An unknown or missing column, a cell that is not a number where one is needed, or
        no rows at all.
    """
    text = text.removeprefix("\ufeff")
    first = text.split("\n", 1)[0]
    sep = _separator(first)
    reader = csv.reader(io.StringIO(text), delimiter=sep)
    try:
        header = [h.strip() for h in next(reader)]
    except StopIteration:
        raise CsvError(source, 1, None, "the file is empty; it needs a header row") from None
    for h in header:
        if h not in DELIVERY_COLUMNS:
            raise CsvError(source, 1, h or "(empty)",
                           "unknown column; the columns are " + ", ".join(DELIVERY_COLUMNS))
    if len(set(header)) != len(header):
        twice = next(h for h in header if header.count(h) > 1)
        raise CsvError(source, 1, twice, "the column appears twice")
    coords = ("lat", "lon") if "lat" in header or "lon" in header else ("x_m", "y_m")
    for need in ("id", *coords, "payload_kg"):
        if need not in header:
            raise CsvError(source, 1, need, "missing column (needed: id, lat and lon or x_m "
                           "and y_m, payload_kg)")
    deliveries: list[dict] = []
    lines: list[int] = []
    for row in reader:
        line = reader.line_num
        if not any(cell.strip() for cell in row):
            continue  # a blank line, as spreadsheets leave at the end
        if len(row) != len(header):
            raise CsvError(source, line, None,
                           f"{len(row)} fields but the header has {len(header)}")
        d: dict[str, Any] = {}
        window: dict[str, Any] = {}
        for name, raw in zip(header, row, strict=True):
            cell = raw.strip()
            if not cell:
                continue
            try:
                if name in _NUMBER_COLUMNS:
                    d[name] = _number(cell, sep)
                elif name == "priority":
                    d[name] = int(cell)
                elif name in _WINDOW_COLUMNS:
                    try:
                        window[f"{name}_s"] = _number(cell, sep)
                    except ValueError:
                        window[name] = cell  # a clock time; the schema checks it
                else:
                    d[name] = cell
            except ValueError:
                kind = "a whole number" if name == "priority" else "a number"
                raise CsvError(source, line, name, f"{cell!r} is not {kind}") from None
        if window:
            d["time_window"] = window
        deliveries.append(d)
        lines.append(line)
    if not deliveries:
        raise CsvError(source, 2, None, "no delivery rows under the header")
    return deliveries, lines


def _column_of(loc: tuple[Any, ...]) -> str | None:
    """The CSV column a request error inside ``deliveries[i]`` points at."""
    rest = [p for p in loc[2:] if isinstance(p, str)]
    if not rest:
        return None
    if rest[0] == "time_window" and len(rest) > 1:
        return rest[1].removesuffix("_s")
    return rest[0]


def request_with_csv(body: Any, text: str, source: str) -> PlanRequest:
    """``body`` (a plan request dict) with its deliveries taken from the CSV ``text``.

    Errors inside a delivery are raised as :class:`CsvError` naming the CSV's line and
    column; the rest of the request is validated as usual (a ValidationError).
    """
    deliveries, lines = read_deliveries_csv(text, source)
    merged = {**(body if isinstance(body, dict) else {}), "deliveries": deliveries}
    try:
        return parse_strict(PlanRequest, merged)
    except ValidationError as exc:
        for err in exc.errors():
            loc = err["loc"]
            if len(loc) >= 2 and loc[0] == "deliveries" and isinstance(loc[1], int):
                raise CsvError(source, lines[loc[1]], _column_of(loc), err["msg"]) from None
        raise


def write_deliveries_csv(deliveries: Iterable[Any], sep: str = ",") -> str:
    """Deliveries (schema objects) as CSV text, the columns :func:`read_deliveries_csv` reads."""
    rows = []
    for d in deliveries:
        w = d.time_window
        rows.append({
            "id": d.id, "lat": d.lat, "lon": d.lon, "x_m": d.x_m, "y_m": d.y_m,
            "payload_kg": d.payload_kg, "hover_s": d.hover_s, "priority": d.priority,
            "earliest": None if w is None else w.earliest_s,
            "latest": None if w is None else w.latest_s,
        })  # fmt: skip
    used = [c for c in DELIVERY_COLUMNS if any(r[c] is not None for r in rows)]
    out = io.StringIO()
    writer = csv.DictWriter(out, used, delimiter=sep, lineterminator="\n",
                            extrasaction="ignore")  # fmt: skip
    writer.writeheader()
    writer.writerows({k: ("" if v is None else repr(v) if isinstance(v, float) else v)
                      for k, v in r.items()} for r in rows)  # fmt: skip
    return out.getvalue()


def schedule_rows(req: PlanRequest, resp: PlanResponse) -> list[dict[str, Any]]:
    """One row per stop of the plan, in each drone's order: what a dispatcher prints.

    ``payload_on_board_kg`` is the payload arriving at the stop (before the drop-off);
    ``cruise_energy_so_far_j`` the cruise energy of the sortie's legs up to the stop (the
    climbs, descents and hovers are in ``sortie_energy_j``); ``battery_fraction`` the
    sortie's share of the usable battery.
    """
    from energy.constants import J_PER_WH

    stop_times = {(st.sortie, st.id): st for day in resp.schedule or [] for st in day.stops}
    order = [k for day in resp.schedule or [] for k in day.sorties]
    order += [k for k in range(len(resp.sorties)) if k not in set(order)]
    rows = []
    for k in order:
        s = resp.sorties[k]
        so_far = 0.0
        for n, (leg, stop) in enumerate(zip(s.legs, s.stops, strict=False)):
            so_far += leg.energy_j
            st = stop_times.get((k, stop))
            rows.append({
                "drone": s.vehicle_id or s.drone, "sortie": k, "stop": n, "delivery": stop,
                "arrival_s": leg.arrive_s, "departure_s": None if st is None else st.depart_s,
                "arrival_at": leg.arrive_at, "departure_at": None if st is None else st.depart_at,
                "wait_s": None if st is None else st.wait_s,
                "payload_on_board_kg": leg.payload_kg, "cruise_energy_so_far_j": so_far,
                "sortie_energy_j": s.energy_j, "sortie_energy_wh": s.energy_j / J_PER_WH,
                "battery_fraction": s.battery_fraction,
            })  # fmt: skip
    return rows


def schedule_csv(req: PlanRequest, resp: PlanResponse) -> str:
    """:func:`schedule_rows` as CSV text (``,``-separated, header first)."""
    out = io.StringIO()
    writer = csv.DictWriter(out, SCHEDULE_COLUMNS, lineterminator="\n")
    writer.writeheader()
    for row in schedule_rows(req, resp):
        writer.writerow({k: "" if v is None else v for k, v in row.items()})
    return out.getvalue()


def read_text(path: str) -> str:
    """A CSV file's text: UTF-8, with or without a byte-order mark."""
    return Path(path).read_text(encoding="utf-8-sig")

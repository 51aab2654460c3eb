"""``droneroute drones [--json] [--full]``: the preset drones at a glance.

On a terminal: one table row per preset (mass, payload, Θ*, C, V* and range empty and with
the largest payload). Piped, or with ``--json``: the same rows as JSON (``--full`` adds each
drone's whole description, blade stations included).
"""

from __future__ import annotations

import argparse
import sys
from typing import Any

from app.cli.common import emit_json, guarded
from app.services.drones import DroneSummary, list_drones
from energy import InfeasibleError, max_range

# (header, field, format) of each table column, in order.
COLUMNS: tuple[tuple[str, str, str], ...] = (
    ("id", "id", "{}"),
    ("name", "name", "{}"),
    ("empty kg", "empty_mass_kg", "{:.2f}"),
    ("max payload kg", "max_payload_kg", "{:.2f}"),
    ("Θ* deg", "optimal_pitch_deg", "{:.2f}"),
    ("C J/(m·kg)", "c_j_per_m_per_kg", "{:.3f}"),
    ("V* empty m/s", "speed_empty_mps", "{:.1f}"),
    ("V* full m/s", "speed_full_mps", "{:.1f}"),
    ("range empty km", "range_empty_m", "km"),
    ("range full km", "range_full_m", "km"),
)
NAME_CHARS = 40


def _reach(summary: DroneSummary, payload_kg: float) -> tuple[float | None, float | None]:
    """(V*, range) with ``payload_kg`` on board; None where the drone cannot fly it."""
    try:
        best = max_range(summary.drone, payload_kg)
    except InfeasibleError:
        return None, None
    return best.speed_mps, best.range_m


def drone_row(summary: DroneSummary, full: bool = False) -> dict[str, Any]:
    """One preset's summary: its optimum, and speed and range empty and fully loaded.

    "Fully loaded" is the largest payload the drone may carry: ``max_payload_kg``, or less
    where the MTOW or the thrust margins cap the take-off mass (``payload_capacity_kg``).
    """
    drone = summary.drone
    payload = summary.payload_capacity_kg
    v_empty, r_empty = _reach(summary, 0.0)
    v_full, r_full = _reach(summary, payload)
    row: dict[str, Any] = {
        "id": summary.id,
        "name": drone.name,
        "source": summary.source,
        "empty_mass_kg": drone.empty_mass_kg,
        "max_payload_kg": payload,
        "optimal_pitch_deg": summary.optimal_pitch_deg,
        "c_j_per_m_per_kg": summary.c_j_per_m_per_kg,
        "max_takeoff_mass_kg": summary.max_takeoff_mass_kg,
        "thrust_limited_takeoff_mass_kg": summary.thrust_limited_takeoff_mass_kg,
        "speed_empty_mps": v_empty,
        "speed_full_mps": v_full,
        "range_empty_m": r_empty,
        "range_full_m": r_full,
    }
    if full:
        row["drone"] = drone.model_dump(mode="json")
    return row


def _cell(value: Any, fmt: str) -> str:
    if value is None:
        return "-"
    if fmt == "km":
        return f"{value / 1000:.1f}"
    text = fmt.format(value)
    return text if len(text) <= NAME_CHARS else text[: NAME_CHARS - 1] + "…"


def format_table(rows: list[dict[str, Any]]) -> str:
    """The rows as an aligned text table (text left, numbers right), newline-terminated."""
    cells = [[_cell(r[field], fmt) for _, field, fmt in COLUMNS] for r in rows]
    heads = [h for h, _, _ in COLUMNS]
    widths = [max(len(h), *(len(c[i]) for c in cells)) for i, h in enumerate(heads)]
    text_cols = {0, 1}

    def line(values: list[str]) -> str:
        return "  ".join(
            v.ljust(w) if i in text_cols else v.rjust(w)
            for i, (v, w) in enumerate(zip(values, widths, strict=True))
        ).rstrip()

    out = [line(heads), line(["-" * w for w in widths]), *(line(c) for c in cells)]
    return "\n".join(out) + "\n"


def _drones(args: argparse.Namespace) -> int:
    rows = [drone_row(s, full=args.full) for s in list_drones()]
    if args.json or args.full or not sys.stdout.isatty():
        emit_json(rows)
    else:
        sys.stdout.write(format_table(rows))
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "drones",
        help="list the preset drones (a table on a terminal, JSON when piped)",
        description="The preset drones: mass, payload, Θ*, C, V* and range empty and full. "
        "A table on a terminal; JSON with --json or when standard output is not a terminal.",
    )
    p.add_argument("--json", action="store_true", help="print JSON even on a terminal")
    p.add_argument(
        "--full", action="store_true", help="JSON with each drone's whole description"
    )
    p.set_defaults(handler=guarded(_drones))

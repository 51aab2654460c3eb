"""``droneroute plan REQUEST.json [--deliveries FILE.csv] [--png FILE] [--geojson FILE]
[--html FILE] [--schedule-csv FILE]``.

Prints the plan JSON on standard output. ``--deliveries`` takes the deliveries from a CSV
(``app.csv_io``: a bad row is an exit 2 naming its line and column); ``--schedule-csv``
writes one row per stop. When the plan is infeasible (some delivery
unserved, or nothing planned) the reasons go to standard error and the exit code is 3.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

from app.cli.common import (
    EXIT_INFEASIBLE,
    CliError,
    emit_json,
    guarded,
    read_json,
    read_model,
    require_package,
)
from app.problems import problem
from app.schemas.routes import PlanResponse

# More reasons than this on stderr would bury the message; the JSON has them all.
STDERR_REASONS_MAX = 20
# Field 22 of /proc/self/stat (starttime, clock ticks after boot), counted after the
# command name's closing parenthesis (fields 3 on).
_STAT_STARTTIME = 22 - 3


def process_start() -> float:
    """``time.perf_counter()`` value at which this process started (Linux), else now.

    ``solver.time_limit_s`` is the budget of the whole CLI process, start-up included
    (contract, third round): the plan's budget counts from here.
    """
    now = time.perf_counter()
    try:
        with open("/proc/self/stat", encoding="ascii") as f:
            ticks = int(f.read().rpartition(")")[2].split()[_STAT_STARTTIME])
        with open("/proc/uptime", encoding="ascii") as f:
            uptime_s = float(f.read().split()[0])
        age_s = uptime_s - ticks / os.sysconf("SC_CLK_TCK")
    except (OSError, ValueError, IndexError):
        return now
    # An implausible age (clock oddities) counts as none rather than as an expired budget.
    return now - age_s if 0.0 <= age_s < 3600.0 else now


class StderrProgress:
    """One self-overwriting line on a terminal: best objective, bound, elapsed time."""

    def __init__(self, objective: str, limit_s: float, stream=None) -> None:
        self.stream = stream or sys.stderr
        self.unit, self.scale = ("MJ", 1e-6) if objective == "energy" else ("km", 1e-3)
        self.limit_s = limit_s
        self.shown = False

    def __call__(self, event: dict) -> None:
        best = event.get("best_objective")
        bound = event.get("lower_bound")
        parts = [f"best {best * self.scale:.4f} {self.unit}" if best is not None else "no plan"]
        parts.append(f"bound {bound * self.scale:.4f} {self.unit}" if bound is not None
                     else "bound -")
        parts.append(f"{event.get('elapsed_s', 0.0):.1f} s of {self.limit_s:g} s")
        line = f"droneroute plan: {', '.join(parts)} [{event.get('phase', '')}]"
        self.stream.write("\r" + line.ljust(78))
        self.stream.flush()
        self.shown = True

    def close(self) -> None:
        """End the progress line (so later messages start on their own line)."""
        if self.shown:
            self.stream.write("\n")
            self.stream.flush()


def infeasible_message(resp: PlanResponse) -> str:
    """What a planner reads on stderr for an infeasible plan: each unserved delivery's reason.

    Parameters
    ----------
    resp
        A plan with ``status == "infeasible"``.

    Returns
    -------
    str
        One headline and one line per unserved delivery (at most
        :data:`STDERR_REASONS_MAX`), newline-terminated.
    """
    n = len(resp.unserved)
    if n == 0:
        return f"droneroute plan: infeasible: {resp.method_reason}\n"
    noun = "delivery" if n == 1 else "deliveries"
    lines = [f"droneroute plan: infeasible: {n} {noun} cannot be served:"]
    lines += [f"  {u.id}: {u.reason}" for u in resp.unserved[:STDERR_REASONS_MAX]]
    if n > STDERR_REASONS_MAX:
        lines.append(f"  ... and {n - STDERR_REASONS_MAX} more (see \"unserved\" in the JSON)")
    return "\n".join(lines) + "\n"


def _write_text(path: str, text: str) -> None:
    try:
        Path(path).write_text(text, encoding="utf-8")
    except OSError as exc:
        raise CliError(
            problem(400, "Cannot write output", f"{path}: {exc.strerror}", "output")
        ) from exc


def _request_with_csv(request_path: str, csv_path: str):
    """The plan request of ``request_path`` with its deliveries from ``csv_path``."""
    from pydantic import ValidationError

    from app.csv_io import CsvError, read_text, request_with_csv
    from app.problems import validation_problem

    body = read_json(request_path)
    try:
        text = read_text(csv_path)
    except (OSError, UnicodeDecodeError) as exc:
        why = exc.strerror if isinstance(exc, OSError) else "not UTF-8 text"
        raise CliError(problem(400, "Cannot read input", f"{csv_path}: {why}", "input")) from exc
    try:
        return request_with_csv(body, text, csv_path)
    except CsvError as exc:
        loc = [csv_path, exc.line] + ([exc.column] if exc.column else [])
        raise CliError(problem(400, "Bad deliveries CSV", str(exc), "csv",
                               errors=[{"loc": loc, "msg": str(exc), "type": "csv"}])) from exc
    except ValidationError as exc:
        raise CliError(validation_problem(exc)) from exc


def _plan(args: argparse.Namespace) -> int:
    from app.services import registry

    case = registry.get("plan")
    if args.deliveries:
        request = _request_with_csv(args.request, args.deliveries)
    else:
        request = read_model(case.request_model, args.request)
    if args.png:
        require_package("matplotlib", "--png")
    if args.html:
        require_package("folium", "--html")
    if args.html and (request.distance_matrix_m is not None or request.depot.kind != "geo"):
        # Checked before solving: a map needs places on the Earth.
        raise CliError(
            problem(
                400,
                "No map for this plan",
                "--html needs lat/lon coordinates; this request has "
                + ("a distance matrix" if request.distance_matrix_m is not None else "x_m/y_m")
                + "; use --png or --geojson",
                "usage",
            )
        )
    started_at = process_start()
    progress = (StderrProgress(request.objective, request.solver.time_limit_s)
                if sys.stderr.isatty() else None)
    try:
        response = case.function(request, progress=progress, started_at=started_at)
    finally:
        if progress is not None:
            progress.close()
    emit_json(response.model_dump(mode="json", by_alias=True))
    if args.png:
        from app.render.png import write_plan_png

        write_plan_png(request, response, args.png)  # type: ignore[arg-type]
    if args.geojson:
        from app.render.geojson import plan_geojson

        doc = plan_geojson(request, response)  # type: ignore[arg-type]
        _write_text(args.geojson, json.dumps(doc, allow_nan=False) + "\n")
    if args.html:
        from app.render.html_map import plan_map_html

        _write_text(args.html, plan_map_html(request, response, tiles=args.tiles))  # type: ignore[arg-type]
    if args.schedule_csv:
        from app.csv_io import schedule_csv

        _write_text(args.schedule_csv, schedule_csv(request, response))  # type: ignore[arg-type]
    if response.status == "infeasible":
        sys.stderr.write(infeasible_message(response))
        return EXIT_INFEASIBLE
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "plan",
        help="plan deliveries by least energy (paper Eq. 35)",
        description="Print the plan response JSON (contract: Routes). Exit 3 if infeasible, "
        "with the reasons on standard error.",
    )
    p.add_argument("request", help="request JSON file, or - for standard input")
    p.add_argument(
        "--deliveries",
        metavar="FILE.csv",
        help="take the deliveries from this CSV (columns id, lat/lon or x_m/y_m, payload_kg; "
        "optional earliest, latest, hover_s, priority; ',' or ';'); replaces the request's",
    )
    p.add_argument("--png", metavar="FILE", help="also draw the plan to this PNG file")
    p.add_argument(
        "--geojson", metavar="FILE", help="also write the plan as a GeoJSON FeatureCollection"
    )
    p.add_argument(
        "--html",
        metavar="FILE",
        help="also write an HTML map (lat/lon plans; works offline: Leaflet is inlined)",
    )
    p.add_argument(
        "--tiles",
        metavar="NAME",
        default=None,
        help="background tiles for --html, e.g. OpenStreetMap (needs internet); default none",
    )
    p.add_argument(
        "--schedule-csv",
        metavar="FILE",
        help="also write the schedule as CSV, one row per stop (drone, sortie, stop, arrival, "
        "departure, payload on board, energy, battery)",
    )
    p.set_defaults(handler=guarded(_plan))

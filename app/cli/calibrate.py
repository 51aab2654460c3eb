"""``droneroute calibrate BENCH.csv --drone DRONE``: fit blade constants to bench data."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from app.cli.common import CliError, emit_json, guarded, read_model
from app.problems import problem
from energy import Drone, get_drone


def resolve_drone_arg(value: str) -> Drone:
    """A ``--drone`` argument: a preset id, or a path to a drone JSON file."""
    if Path(value).suffix == ".json" or Path(value).is_file():
        return read_model(Drone, value)
    return get_drone(value)


def _calibrate(args: argparse.Namespace) -> int:
    # The fit needs scipy.optimize: imported here, not when `figures` borrows the helper above.
    from energy.calibration import fit_bench, load_bench_csv

    drone = resolve_drone_arg(args.drone)
    try:
        bench = load_bench_csv(args.bench)
    except (OSError, ValueError) as exc:
        raise CliError(problem(400, "Unusable bench data", str(exc), "bench-data")) from exc
    result = fit_bench(drone, bench, fit_lift_slope=args.fit_lift_slope)
    out = {
        "zero_lift_angle_deg": result.zero_lift_angle_deg,
        "blade_drag_coefficient": result.blade_drag_coefficient,
        "lift_slope_per_rad": result.lift_slope_per_rad,
        "thrust_rms_rel_before": result.thrust_rms_rel_before,
        "torque_rms_rel_before": result.torque_rms_rel_before,
        "thrust_rms_rel_after": result.thrust_rms_rel_after,
        "torque_rms_rel_after": result.torque_rms_rel_after,
        "drone": result.drone.model_dump(mode="json"),
    }
    if args.write:
        Path(args.write).write_text(json.dumps(out["drone"], indent=2) + "\n", encoding="utf-8")
    emit_json(out)
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "calibrate",
        help="fit zero_lift_angle_deg and blade_drag_coefficient to static bench data",
        description="Least-squares fit of the blade's zero-lift angle and profile drag "
        "(optionally lift slope) to measured static thrust and torque against rotor speed.",
    )
    p.add_argument("bench", help="CSV with omega (rad/s) or RPM, T(N) and Q(Nm) columns")
    p.add_argument("--drone", required=True, help="preset id or drone JSON file")
    p.add_argument("--fit-lift-slope", action="store_true", help="also fit lift_slope_per_rad")
    p.add_argument("--write", metavar="FILE", help="write the calibrated drone JSON here")
    p.set_defaults(handler=guarded(_calibrate))

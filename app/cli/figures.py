"""``droneroute figures --drone ID --out DIR``: the paper's Figs. 5-7 as PNG files."""

from __future__ import annotations

import argparse

from app.cli.calibrate import resolve_drone_arg
from app.cli.common import emit_json, guarded, require_package


def _figures(args: argparse.Namespace) -> int:
    require_package("matplotlib", "droneroute figures")
    from app.figures import write_figures  # matplotlib is slow to import; only load it here

    drone = resolve_drone_arg(args.drone)
    paths = write_figures(
        drone, args.out, label=args.drone if isinstance(args.drone, str) else None
    )
    emit_json({"files": [str(p) for p in paths]})
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "figures",
        help="write PNG plots of EPM, EPM/m and pitch against speed (paper Figs. 5-7)",
    )
    p.add_argument("--drone", required=True, help="preset id or drone JSON file")
    p.add_argument("--out", required=True, help="output folder")
    p.set_defaults(handler=guarded(_figures))

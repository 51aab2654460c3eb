"""``droneroute validate --out DIR [--page FILE] [--quick]``: the validation figures, JSON, page."""

from __future__ import annotations

import argparse
from pathlib import Path

from app.cli.common import CliError, emit_json, guarded
from app.problems import problem

# The page renderer of a source checkout (not installed with the package).
_PAGE_TOOL = Path(__file__).resolve().parents[2] / "tools" / "validation_page.py"


def _validate(args: argparse.Namespace) -> int:
    # Imported here so that other subcommands never pay for matplotlib or the data.
    from app.validation.report import run_validation

    if args.page:
        # Fail before the run, not after it: the page renderer is a development tool.
        write_page = _page_writer()
    result = run_validation(args.out, quick=args.quick)
    if args.page:
        write_page(result, args.out, args.page)
    emit_json(
        {
            "out": str(args.out),
            "figures": result["figures"],
            "json": "validation.json",
            "page": args.page,
            "quick": result["quick"],
            "bench_thrust_rms_calibrated": result["bench"]["calibrated"][
                "thrust_rms_relative_error"
            ],
            "flights_rms_relative_error": result["flights"]["summary_airspeed"][
                "rms_relative_error"
            ],
            "flights_held_out_rms_relative_error": result["flights"][
                "held_out_rms_relative_error"
            ],
            # What the flights prove (issue 19): the physics-free baseline held out the same
            # way, η across the folds, C_BD's interval, and whether V* was ever flown.
            "baseline_held_out_rms_relative_error": result["flights"]["baseline"][
                "held_out_rms_relative_error"
            ],
            "model_beats_baseline": result["flights"]["model_beats_baseline"],
            "efficiency_across_folds": result["flights"]["efficiency_across_folds"],
            "body_drag_interval_kg_per_m": [
                result["flights"]["body_drag_interval"]["low_kg_per_m"],
                result["flights"]["body_drag_interval"]["high_kg_per_m"],
            ],
            "tested_above_optimal_speed": result["flights"]["optimal_speed_coverage"][
                "tested_above_optimal_speed"
            ],
            "routing_status": result["routing_consequence"].get("status"),
        }
    )
    return 0


def _page_writer():
    """``write_page`` of ``tools/validation_page.py`` in the source checkout.

    The page's prose generation is not part of the runtime package (issue 9); ``--page``
    works where the repository's ``tools/`` folder is present.
    """
    import importlib.util

    path = _PAGE_TOOL
    if not path.is_file():
        raise CliError(
            problem(
                400,
                "Page renderer not installed",
                f"--page needs the source checkout's tools/validation_page.py (not found at "
                f"{path}); run without --page and render with tools/validation_page.py",
                "page",
            )
        )
    spec = importlib.util.spec_from_file_location("validation_page", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.write_page


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "validate",
        help="hold the model against measurements and the literature (figures + JSON)",
        description="Write PNG figures and validation.json (every number of "
        "docs/validation.md) into --out and, with --page, the rendered page.",
    )
    p.add_argument("--out", required=True, help="output directory (created if missing)")
    p.add_argument(
        "--page",
        default=None,
        help="also write the validation page (markdown) to this file, its figure links "
        "relative to it (docs: --out docs/validation --page docs/validation.md)",
    )
    p.add_argument(
        "--quick", action="store_true", help="a small subset, for tests (seconds, not minutes)"
    )
    p.set_defaults(handler=guarded(_validate))

"""``droneroute validate --out DIR [--page FILE] [--quick]``: the validation figures, JSON, page."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from app.cli.common import CliError, emit_json, guarded
from app.problems import problem

# The source checkout this module runs from. The model-against-measurement validation
# (``validation/``, with its flight and bench data) and the page renderer live there: they are
# development tools, not installed with the runtime package.
_CHECKOUT = Path(__file__).resolve().parents[2]
_PAGE_TOOL = _CHECKOUT / "tools" / "validation_page.py"
_VALIDATION = _CHECKOUT / "validation"


def _run_validation():
    """``validation.report.run_validation`` of the source checkout (a 400 without one)."""
    try:
        from validation.report import run_validation
    except ModuleNotFoundError as exc:
        if exc.name != "validation":
            raise  # a broken checkout fails loudly
        if not (_VALIDATION / "report.py").is_file():
            raise CliError(
                problem(
                    400,
                    "Validation not installed",
                    f"droneroute validate needs the source checkout's validation/ package "
                    f"(not found at {_VALIDATION}): it holds the measurements and is not "
                    "part of the installed service",
                )
            ) from None
        sys.path.insert(0, str(_CHECKOUT))
        from validation.report import run_validation
    return run_validation


def _validate(args: argparse.Namespace) -> int:
    # Imported here so that other subcommands never pay for matplotlib or the data.
    run_validation = _run_validation()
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

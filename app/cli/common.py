"""Helpers shared by the subcommands: reading requests, printing results and problems."""

from __future__ import annotations

import json
import os
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

from pydantic import BaseModel, ValidationError

from app.problems import problem, problem_for_exception, validation_problem
from app.schemas import load_json

M = TypeVar("M", bound=BaseModel)

EXIT_OK = 0
EXIT_JOBS_FAILED = 1
EXIT_INVALID = 2
EXIT_INFEASIBLE = 3


class CliError(Exception):
    """Raised by a subcommand to exit with ``code`` after printing ``body`` to stderr."""

    def __init__(self, body: dict, code: int = EXIT_INVALID) -> None:
        super().__init__(body.get("detail", ""))
        self.body = body
        self.code = code


def emit_problem(body: dict) -> None:
    """Write a problem document to standard error as one JSON object."""
    sys.stderr.write(json.dumps(body, indent=2) + "\n")


def emit_json(data: Any) -> None:
    """Write a JSON document to standard output."""
    sys.stdout.write(json.dumps(data, indent=2, allow_nan=False) + "\n")


def _read_text(source: str) -> str:
    """The text of a file path or ``-`` (standard input); unreadable is a CliError."""
    try:
        return sys.stdin.read() if source == "-" else Path(source).read_text(encoding="utf-8")
    except OSError as exc:
        raise CliError(
            problem(400, "Cannot read input", f"{source}: {exc.strerror}", "input")
        ) from exc


def _loaded(source: str, text: str) -> Any:
    """``text`` parsed; malformed (or too deep) JSON is a CliError naming line and column."""
    try:
        return load_json(text)
    except json.JSONDecodeError as exc:
        raise CliError(
            problem(
                400,
                "Malformed JSON",
                f"{source}: {exc.msg} at line {exc.lineno} column {exc.colno}",
                "malformed-json",
            )
        ) from exc


def read_json(source: str) -> Any:
    """Read JSON from a file path or ``-`` (standard input); bad JSON is a CliError."""
    return _loaded(source, _read_text(source))


def read_model(model: type[M], source: str) -> M:
    """Read ``model`` from a file path or ``-``, validated once, strictly, from its text.

    Bad JSON is a CliError naming line and column, as :func:`read_json` has it; an invalid
    body a CliError with its validation problem (both exit 2).
    """
    text = _read_text(source)
    try:
        return model.model_validate_json(text, strict=True)
    except ValidationError as exc:
        if any(e["type"] == "json_invalid" for e in exc.errors()):
            _loaded(source, text)  # the malformed-JSON problem, with its line and column
        raise CliError(validation_problem(exc)) from exc


def run_use_case(kind: str, source: str) -> tuple[BaseModel, BaseModel]:
    """Read the request of ``kind`` from ``source`` (a path or ``-``), run it, return both.

    The request model and the function come from :mod:`app.services.registry`, the one
    table that HTTP, jobs and batch use too. Bad input is a CliError (exit 2).
    """
    from app.services import registry

    case = registry.get(kind)
    request = read_model(case.request_model, source)
    return request, case.call(request)


# Optional features and the package each needs (pyproject's ``maps`` extra): the service
# image leaves them out, so the command line checks before it does any work.
MAPS_EXTRA = "maps"


def require_package(module: str, feature: str, extra: str = MAPS_EXTRA) -> None:
    """Exit 2 with a 501 problem when ``feature`` needs ``module`` and it is not installed.

    Raises
    ------
    CliError
        Naming the missing package and the extra that installs it.
    """
    import importlib.util

    if importlib.util.find_spec(module) is None:
        raise CliError(
            problem(
                501,
                "Feature not installed",
                f"{feature} needs the Python package {module}, which this installation "
                f"lacks (the service image leaves it out): pip install 'droneroute[{extra}]'",
                "not-installed",
            )
        )


def guarded(handler: Callable[[Any], int | None]) -> Callable[[Any], int]:
    """Wrap a subcommand so bad input exits 2 with a problem body, never a traceback."""

    def run(args: Any) -> int:
        try:
            return int(handler(args) or EXIT_OK)
        except CliError as exc:
            emit_problem(exc.body)
            return exc.code
        except Exception as exc:
            body = problem_for_exception(exc)
            if body is not None:
                emit_problem(body)
                return EXIT_INVALID
            if os.environ.get("DRONEROUTE_DEBUG"):
                raise
            emit_problem(
                problem(
                    500,
                    "Internal error",
                    f"unexpected {type(exc).__name__}: {exc}",
                    "internal-error",
                )
            )
            return EXIT_JOBS_FAILED

    return run

"""RFC 9457 problem bodies, shared by the HTTP service, the command line and the batch runner.

One function turns every kind of bad input (pydantic validation, an infeasible request, an
unknown preset) into the same ``{type, title, status, detail, errors}`` document, so the
three ways in report an error identically.
"""

from __future__ import annotations

from typing import Any

from pydantic import ValidationError

from energy.errors import InfeasibleError

PROBLEM_MEDIA_TYPE = "application/problem+json"
_TYPE_BASE = "https://droneroute.dev/problems/"


def problem(status: int, title: str, detail: str, kind: str | None = None, **extra: Any) -> dict:
    """Build a problem document; ``kind`` becomes the ``type`` URI's last segment."""
    body = {
        "type": _TYPE_BASE + kind if kind else "about:blank",
        "title": title,
        "status": status,
        "detail": detail,
    }
    body.update(extra)
    return body


# Union branch tags pydantic inserts into error locations; they are not fields.
_UNION_TAGS = frozenset({"preset", "inline"})


def _loc(parts: tuple[Any, ...] | list[Any]) -> list[str | int]:
    return [p if isinstance(p, int) else str(p) for p in parts if p not in _UNION_TAGS]


def validation_problem(exc: ValidationError, prefix: tuple[str, ...] = ()) -> dict:
    """422 problem for a pydantic ``ValidationError``; each error names its field path."""
    return errors_problem(
        [{**e, "loc": (*prefix, *e["loc"])} for e in exc.errors(include_url=False)]
    )


def errors_problem(raw_errors: list[dict]) -> dict:
    """422 problem from pydantic-style errors (``loc``, ``msg``, ``type``), any source."""
    errors = [
        {
            "loc": _loc(tuple(e.get("loc", ()))),
            "msg": str(e.get("msg", "invalid")),
            "type": str(e.get("type", "")),
        }
        for e in raw_errors
    ]
    first = errors[0] if errors else {"loc": [], "msg": "invalid input"}
    where = ".".join(str(p) for p in first["loc"]) or "body"
    more = f" (and {len(errors) - 1} more)" if len(errors) > 1 else ""
    return problem(
        422, "Invalid request", f"{where}: {first['msg']}{more}", "validation-error", errors=errors
    )


def infeasible_problem(exc: InfeasibleError, prefix: tuple[str, ...] = ()) -> dict:
    """422 problem for a request that breaks a physical or configured limit."""
    loc = _loc(prefix + tuple(exc.field.split(".")))
    loc = [int(p) if isinstance(p, str) and p.isdigit() else p for p in loc]
    return problem(
        422,
        "Infeasible request",
        str(exc),
        "infeasible",
        errors=[{"loc": loc, "msg": str(exc), "type": "infeasible"}],
    )


def unknown_drone_problem(exc: KeyError, prefix: tuple[str, ...] = ("drone",)) -> dict:
    """422 problem for a preset id that does not exist."""
    msg = exc.args[0] if exc.args else "unknown drone preset"
    return problem(
        422,
        "Unknown drone",
        msg,
        "unknown-drone",
        errors=[{"loc": list(prefix), "msg": msg, "type": "unknown_drone"}],
    )


class DeadlineExceeded(TimeoutError):
    """A request cannot be answered within its deadline (a 504 the worker answers itself,
    at the deadline, rather than being killed well after it)."""


def problem_for_exception(exc: Exception, prefix: tuple[str, ...] = ()) -> dict | None:
    """Problem for a known bad-input exception, or None if ``exc`` is a genuine fault."""
    if isinstance(exc, DeadlineExceeded):
        return problem(504, "Time limit exceeded", str(exc), "timeout")
    if isinstance(exc, ValidationError):
        return validation_problem(exc, prefix)
    if isinstance(exc, InfeasibleError):
        return infeasible_problem(exc, prefix)
    if isinstance(exc, LookupError) and "preset" in str(exc):
        return unknown_drone_problem(exc, (*prefix, "drone"))  # type: ignore[arg-type]
    return None

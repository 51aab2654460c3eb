"""Pydantic bodies shared by the HTTP service, the command line and the job runner."""

from __future__ import annotations

import json
from typing import Any, TypeVar

from pydantic import BaseModel

M = TypeVar("M", bound=BaseModel)

# Deepest nesting of arrays and objects a request may have: what pydantic's JSON parser
# (which reads every HTTP body) accepts, so the CLI and batch lines refuse the same inputs.
# No request of the API needs more than a handful of levels.
MAX_JSON_DEPTH = 200


class JsonTooDeep(json.JSONDecodeError):
    """JSON nested deeper than :data:`MAX_JSON_DEPTH` (a malformed-JSON error: exit 2)."""

    def __init__(self, doc: str) -> None:
        super().__init__(f"nested deeper than {MAX_JSON_DEPTH} levels", doc, 0)


def json_depth(value: Any) -> int:
    """Nesting depth of a parsed JSON value (a scalar is 0), without recursion."""
    deepest = 0
    stack = [(value, 1)]
    while stack:
        item, depth = stack.pop()
        if isinstance(item, dict):
            item = item.values()
        elif not isinstance(item, list):
            continue
        deepest = max(deepest, depth)
        stack.extend((v, depth + 1) for v in item if isinstance(v, dict | list))
    return deepest


def load_json(text: str) -> Any:
    """``json.loads`` with the depth limit; raises ``json.JSONDecodeError`` for both.

    The standard parser recurses: a line of 100,000 ``[`` raised RecursionError, which
    stopped a whole batch and made the CLI exit 1. Here it is malformed input like any other.
    """
    try:
        value = json.loads(text)
    except RecursionError:
        raise JsonTooDeep(text) from None
    if isinstance(value, dict | list) and json_depth(value) > MAX_JSON_DEPTH:
        raise JsonTooDeep(text)
    return value


def parse_strict(model: type[M], value: Any) -> M:
    """Validate an already-parsed JSON value as ``model`` with JSON's own types.

    Pydantic's lax mode would take ``false`` or ``"0.5"`` for a number; the OpenAPI document
    promises JSON types, so the HTTP service, the command line and the job runners all hold
    requests to exactly that (integers still count as numbers). Raises ``ValidationError``.
    """
    return model.model_validate_json(json.dumps(value), strict=True)

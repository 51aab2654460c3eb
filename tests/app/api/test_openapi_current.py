"""openapi.json at the repository root is what the app generates (`droneroute openapi`)."""

from __future__ import annotations

import json
from pathlib import Path

from app.cli.serve import openapi_document

ROOT = Path(__file__).resolve().parents[3]


def test_committed_openapi_is_current() -> None:
    committed = json.loads((ROOT / "openapi.json").read_text(encoding="utf-8"))
    generated = json.loads(json.dumps(openapi_document(), sort_keys=True))
    assert committed == generated, (
        "openapi.json is out of date: regenerate it with "
        "`.venv/bin/droneroute openapi > openapi.json` (or `make openapi`)"
    )


def test_every_operation_documents_problems_and_examples() -> None:
    doc = openapi_document()
    for path, item in doc["paths"].items():
        for method, op in item.items():
            for code, resp in op["responses"].items():
                if int(code) >= 400:
                    assert list(resp["content"]) == ["application/problem+json"], (path, code)
            body = op.get("requestBody")
            if body is not None:
                media = body["content"]["application/json"]
                schema = media["schema"]
                name = schema["$ref"].rsplit("/", 1)[-1]
                has_example = (
                    "examples" in media or "examples" in doc["components"]["schemas"][name]
                )
                assert has_example, f"{method.upper()} {path} has no runnable example"
            if path.startswith("/v1"):
                assert op.get("security"), f"{method.upper()} {path} does not declare X-API-Key"

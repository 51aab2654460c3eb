"""Swagger's examples are real (issue 20): each request example runs and answers its
documented status, and each response example (recorded from real runs by
tools/openapi_examples.py) is a valid body of its schema."""

from __future__ import annotations

import json

import pytest
from fastapi.routing import APIRoute

from app.api.errors import Problem

# Statuses the recorder cannot provoke with a request, and that have no example.
_NO_EXAMPLE = {("/v1/drones/{drone_id}", "get", "422")}


def _operations(schema: dict):
    for path, item in schema["paths"].items():
        for method, op in item.items():
            yield path, method, op


def _success(op: dict) -> str:
    return next(code for code in op["responses"] if code.startswith("2"))


def test_every_request_example_runs_and_answers_its_documented_status(client) -> None:
    schema = client.get("/openapi.json").json()
    ran = 0
    for path, method, op in _operations(schema):
        media = op.get("requestBody", {}).get("content", {}).get("application/json", {})
        for name, ex in (media.get("examples") or {}).items():
            r = client.request(method.upper(), path, json=ex["value"])
            assert str(r.status_code) == _success(op), (path, name, r.text[:300])
            ran += 1
    assert ran >= 12
    evaluate = schema["paths"]["/v1/routes/evaluate"]["post"]["requestBody"]["content"]
    assert all("sorties" in ex["value"]
               for ex in evaluate["application/json"]["examples"].values())  # fmt: skip


def test_every_response_example_is_a_real_body_of_its_schema(client) -> None:
    schema = client.get("/openapi.json").json()
    text = json.dumps(schema)
    assert "additionalProp1" not in text
    models = {(r.path, m.lower()): r.response_model for r in client.app.routes
              if isinstance(r, APIRoute) for m in r.methods}  # fmt: skip
    missing = []
    for path, method, op in _operations(schema):
        if path == "/metrics":
            continue  # Prometheus text, not JSON
        for code, resp in op["responses"].items():
            examples = [m.get("example") for m in resp.get("content", {}).values()]
            example = next((e for e in examples if e is not None), None)
            if example is None:
                if (path, method, code) not in _NO_EXAMPLE:
                    missing.append((path, method, code))
                continue
            if int(code) >= 400:
                body = Problem.model_validate(example)
                assert body.status == int(code) and body.detail, (path, method, code)
                assert body.type != "string" and body.title != "string"
            else:
                model = models.get((path, method))
                if model is not None:
                    model.model_validate(example)
                assert example not in ({}, [], None)
    assert missing == [], "operations without a recorded example: run tools/openapi_examples.py"


@pytest.mark.parametrize("path", ["/v1/routes/plan", "/v1/energy/optimum"])
def test_success_examples_are_not_all_zero_bodies(client, path) -> None:
    op = client.get("/openapi.json").json()["paths"][path]["post"]
    example = op["responses"]["200"]["content"]["application/json"]["example"]
    numbers = [v for v in example.values() if isinstance(v, float)]
    assert numbers and any(v != 0.0 for v in numbers)

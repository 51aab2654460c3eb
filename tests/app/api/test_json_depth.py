"""Issue 22: JSON nested beyond the depth limit is bad input everywhere, never a crash."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from app.cli.main import main
from app.schemas import MAX_JSON_DEPTH, JsonTooDeep, json_depth, load_json

OPT = {"kind": "optimum", "request": {"drone": "m100", "payload_kg": 0.5}}


def _nested(depth: int) -> str:
    return '{"drone": "m100", "payload_kg": 0.5, "x": ' + "[" * depth + "]" * depth + "}"


def test_depth_is_counted_without_recursion() -> None:
    assert json_depth(1) == 0 and json_depth([]) == 1 and json_depth({"a": [{}]}) == 3
    deep: list = []
    for _ in range(50_000):  # far beyond Python's recursion limit
        deep = [deep]
    assert json_depth(deep) == 50_001


@pytest.mark.parametrize("depth", [MAX_JSON_DEPTH + 1, 5_000, 100_000])
def test_too_deep_is_a_decode_error(depth: int) -> None:
    with pytest.raises(JsonTooDeep, match=f"deeper than {MAX_JSON_DEPTH}"):
        load_json(_nested(depth))


def test_within_the_limit_parses() -> None:
    assert json_depth(load_json(_nested(MAX_JSON_DEPTH - 1))) == MAX_JSON_DEPTH


def test_cli_exits_2_on_deep_json(tmp_path: Path, capsys) -> None:
    src = tmp_path / "deep.json"
    src.write_text(_nested(100_000))
    assert main(["plan", str(src)]) == 2
    body = json.loads(capsys.readouterr().err)
    assert body["status"] == 400 and "deeper than" in body["detail"]


def test_a_deep_batch_line_fails_alone(tmp_path: Path, capsys) -> None:
    src = tmp_path / "day.jsonl"
    deep = '{"kind": "optimum", "request": ' + "[" * 100_000 + "]" * 100_000 + "}"
    src.write_text("\n".join([json.dumps(OPT), deep, json.dumps(OPT)]) + "\n")
    out = tmp_path / "out"
    assert main(["batch", str(src), "--out", str(out), "--workers", "1", "--quiet"]) == 1
    summary = json.loads(capsys.readouterr().out)
    assert summary["counts"] == {"succeeded": 2, "failed": 1, "pending": 0}
    bad = json.loads((out / "day-2.json").read_text())
    assert bad["error"]["type"].endswith("/malformed-json")
    assert "deeper than" in bad["error"]["detail"]


def test_http_refuses_deep_json_with_a_422(client) -> None:
    r = client.post("/v1/energy/optimum", content=_nested(100_000),
                    headers={"content-type": "application/json"})
    assert r.status_code == 422 and r.json()["errors"][0]["loc"] == ["body"]
    env = '{"kind": "plan", "request": {"x": ' + "[" * 5_000 + "]" * 5_000 + "}}"
    r = client.post("/v1/jobs", content=env, headers={"content-type": "application/json"})
    assert r.status_code == 422, r.text

"""A query parameter an operation does not take is a 422 naming it, never silently ignored."""

from __future__ import annotations

from fastapi.testclient import TestClient

from app.main import create_app
from tests.conftest import service_settings


def test_unknown_query_parameters_are_named_and_known_ones_still_work(tmp_path) -> None:
    with TestClient(create_app(service_settings(tmp_path, run_workers=False))) as c:
        typo = c.get("/v1/jobs?limt=5")
        assert typo.status_code == 422
        assert typo.headers["content-type"].startswith("application/problem+json")
        assert [e["loc"] for e in typo.json()["errors"]] == [["query", "limt"]]
        assert "limit" in typo.json()["errors"][0]["msg"]  # says what the operation takes
        empty = c.get("/v1/jobs?limit=1&=null")
        assert empty.status_code == 422
        assert c.get("/v1/jobs?limit=1&offset=0").status_code == 200
        assert c.get("/v1/drones?x=1").status_code == 422
        assert c.get("/v1/drones").status_code == 200

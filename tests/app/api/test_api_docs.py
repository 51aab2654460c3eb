"""Swagger UI works without the internet: its assets come from the installed package."""

from __future__ import annotations

import re


def test_swagger_ui_is_served_without_a_cdn(client):
    page = client.get("/docs")
    assert page.status_code == 200
    assert "swagger-ui" in page.text
    external = re.findall(r'(?:src|href)="(https?://[^"]+)"', page.text)
    assert external == []
    for asset in re.findall(r'(?:src|href)="(/[^"]+\.(?:js|css))"', page.text):
        response = client.get(asset)
        assert response.status_code == 200
        assert len(response.content) > 10_000


def test_docs_point_at_the_served_schema(client):
    page = client.get("/docs").text
    assert "/openapi.json" in page
    schema = client.get("/openapi.json").json()
    assert schema["openapi"].startswith("3.1")
    assert "/v1/energy/optimum" in schema["paths"]

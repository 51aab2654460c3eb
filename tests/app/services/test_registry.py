"""The use-case registry: one table of kinds for HTTP, the command line, jobs and batch."""

from __future__ import annotations

import pytest
from pydantic import BaseModel, ValidationError

from app.jobs.runner import run_job, run_request
from app.services import registry


def test_every_kind_is_listed_once_with_its_models() -> None:
    assert registry.KINDS == ("optimum", "range", "mission", "curve", "plan", "evaluate")
    for kind, case in registry.available().items():
        assert case.kind == kind
        assert issubclass(case.request_model, BaseModel)
        assert issubclass(case.response_model, BaseModel)
        assert callable(case.function) and registry.summary(kind)


def test_the_job_envelope_accepts_exactly_the_registry_kinds() -> None:
    # JobKind is the typed mirror the OpenAPI document needs (an enum); the registry is the
    # table. They must never drift apart.
    from typing import get_args

    from app.schemas.jobs import JobKind

    assert get_args(JobKind) == registry.KINDS


def test_run_parses_strictly_and_answers_the_response_shape() -> None:
    body = {"drone": "m100", "payload_kg": 0.5}
    answer = registry.run("optimum", body)
    case = registry.get("optimum")
    assert case.response_model.model_validate(answer).speed_mps > 0
    assert registry.run("optimum", case.parse(body)) == answer  # a parsed model works too
    with pytest.raises(ValidationError):
        registry.run("optimum", {"drone": "m100", "payload_kg": "0.5"})  # JSON types only


def test_unknown_kind_names_the_known_ones() -> None:
    with pytest.raises(registry.UnknownKind, match="optimum"):
        registry.get("teleport")


def test_a_kind_whose_module_is_missing_fails_loudly(monkeypatch) -> None:
    broken = registry._Spec("app.schemas.energy:OptimumRequest", "app.no_such_module:f",
                            "app.schemas.energy:OptimumResponse", "broken")
    monkeypatch.setitem(registry._SPECS, "broken", broken)
    monkeypatch.setattr(registry, "KINDS", (*registry.KINDS, "broken"))
    with pytest.raises(ImportError):
        registry.get("broken")
    # Never a quietly shorter list: the import error reaches whoever starts the service.
    with pytest.raises(ImportError, match=r"app\.no_such_module"):
        registry.available()
    assert registry.get("optimum").kind == "optimum"  # the others still load on their own


def test_progress_goes_only_to_functions_that_take_it() -> None:
    calls: list[tuple] = []

    def with_progress(request, progress=None):
        calls.append(("with", progress))
        return request

    def without(request):
        calls.append(("without",))
        return request

    class Empty(BaseModel):
        pass

    hook = calls.append
    base = {"kind": "k", "request_model": Empty, "response_model": Empty, "summary": ""}
    registry.UseCase(function=with_progress, takes_progress=True, **base).call(Empty(), hook)
    registry.UseCase(function=without, takes_progress=False, **base).call(Empty(), hook)
    assert calls == [("with", hook), ("without",)]
    assert registry._accepts_progress(with_progress) and not registry._accepts_progress(without)


def test_runner_maps_failures_to_problems_under_the_prefix() -> None:
    result, error = run_request("range", {"drone": "m100", "payload_kg": 50.0}, ("body",))
    assert result is None and error["errors"][0]["loc"] == ["body", "payload_kg"]
    job = run_job({"id": "j", "kind": "mission", "request": {"drone": "m100"}})
    assert job["status"] == "failed" and job["error"]["errors"][0]["loc"][0] == "request"

"""A request body is validated once (issue 16): a synchronous plan, a job and a batch line.

The request model's validator is wrapped to count its calls. The worker side runs in this
process on an executor that passes each job through pickle, as the worker pipe does (so a
worker's parse would be counted, and unpickling must not validate): the synchronous plan
is parsed at the edge and never in the worker, a job at its submission and never when it
runs, and a batch line once, in the worker (the batch runner itself parses no request).
"""

from __future__ import annotations

import json
import pickle
import threading
import time
from typing import Any

import pytest

from app.jobs.executors import JobExecutor, JobHandle, run_timed
from app.jobs.workers import WorkerPool
from app.schemas.routes import PlanRequest
from tests.app.factories import plan_body


class _Counting:
    """A pydantic validator that counts its ``validate_*`` calls."""

    def __init__(self, inner: Any) -> None:
        self.inner = inner
        self.calls = 0

    def __getattr__(self, name: str) -> Any:
        attr = getattr(self.inner, name)
        if not name.startswith("validate_"):
            return attr

        def counted(*args: Any, **kwargs: Any) -> Any:
            self.calls += 1
            return attr(*args, **kwargs)

        return counted


class _ThroughPickle(JobExecutor):
    """Runs each job in a thread of this process, sent through pickle like the pipe."""

    kind = "process"
    retries = 0

    def __init__(self) -> None:
        self.sent: list[Any] = []

    @property
    def capacity(self) -> int:
        return 1

    def describe(self) -> dict[str, Any]:
        return {"kind": self.kind, "workers": 1}

    def submit(self, envelope: Any, deadline: float | None = None, *, progress=None,
               prefix: tuple[str, ...] = ("request",)) -> JobHandle:  # fmt: skip
        handle = JobHandle(f"t-{len(self.sent)}")
        received = pickle.loads(pickle.dumps(envelope))
        self.sent.append(received)

        def work() -> None:
            handle.set_running_or_notify_cancel()
            handle._mark_started()
            out = run_timed(received, prefix, progress)
            out.update(outcome="done", attempts=1, worker_deaths=0)
            handle.set_result(out)

        threading.Thread(target=work, daemon=True).start()
        return handle

    def cancel(self, job_id: str) -> bool:
        return False

    def close(self) -> None:
        return None


class _Both:
    """Validations of a plan request: by its model, or inside a job envelope (one pass)."""

    def __init__(self, *counters: _Counting) -> None:
        self.counters = counters

    @property
    def calls(self) -> int:
        return sum(c.calls for c in self.counters)


@pytest.fixture
def counted(monkeypatch) -> _Both:
    from app.services import registry

    counter = _Counting(PlanRequest.__pydantic_validator__)
    monkeypatch.setattr(PlanRequest, "__pydantic_validator__", counter)
    # A batch line or a stored envelope validates its request inside the envelope's union
    # (PlanRequest's schema is part of it): count those too. Only plan envelopes run here.
    adapter = registry.envelope_adapter()
    in_envelope = _Counting(adapter.validator)
    monkeypatch.setattr(adapter, "validator", in_envelope)
    return _Both(counter, in_envelope)


def test_a_synchronous_plan_is_validated_once(client, counted, monkeypatch) -> None:
    pool = WorkerPool("plan", 1)
    pool.executor = _ThroughPickle()  # type: ignore[assignment]
    monkeypatch.setitem(client.app.state.pools, "plan", pool)
    body = plan_body(4, 1.0)
    body["deliveries"][0]["payload_kg"] = 0.3123  # a fresh plan, not a cached answer
    r = client.post("/v1/routes/plan", json=body)
    assert r.status_code == 200, r.text
    assert r.json()["sorties"]
    assert counted.calls == 1
    # The worker got the validated model itself, as the edge parsed it.
    (sent,) = pool.executor.sent
    assert isinstance(sent.request, PlanRequest)
    assert sent.request.deliveries[0].payload_kg == 0.3123


def test_a_geojson_plan_is_validated_once_and_built_in_the_worker(
    client, counted, monkeypatch
) -> None:
    pool = WorkerPool("plan", 1)
    pool.executor = _ThroughPickle()  # type: ignore[assignment]
    monkeypatch.setitem(client.app.state.pools, "plan", pool)
    r = client.post("/v1/routes/plan?format=geojson", json=plan_body(3, 1.0))
    assert r.status_code == 200, r.text
    assert r.headers["content-type"].startswith("application/geo+json")
    assert r.json()["type"] == "FeatureCollection"
    assert counted.calls == 1


def _run_a_job(client, monkeypatch, k: int, payload_kg: float) -> Any:
    """Submit a fresh plan job (delivery ``k`` weighing ``payload_kg``), wait for it to
    succeed, and return what its worker received."""
    executor = _ThroughPickle()
    monkeypatch.setattr(client.app.state.dispatcher, "executor", executor)
    body = plan_body(3, 1.0)
    body["deliveries"][k]["payload_kg"] = payload_kg
    r = client.post("/v1/jobs", json={"kind": "plan", "request": body})
    assert r.status_code == 202, r.text
    job_id = r.json()["id"]
    ends = time.monotonic() + 120
    while (job := client.get(f"/v1/jobs/{job_id}").json())["status"] in ("queued", "running"):
        assert time.monotonic() < ends, job
        time.sleep(0.1)
    assert job["status"] == "succeeded", job
    (sent,) = executor.sent
    return sent


def test_a_job_is_validated_once(client, counted, monkeypatch) -> None:
    sent = _run_a_job(client, monkeypatch, 1, 0.4321)
    assert counted.calls == 1
    assert isinstance(sent.request, PlanRequest)


def test_a_batch_line_is_validated_once(tmp_path, counted) -> None:
    from app.jobs.batch import load_jobs, run_batch

    line = tmp_path / "plans.jsonl"
    line.write_text(json.dumps({"id": "one", "kind": "plan", "request": plan_body(3, 1.0)}))
    jobs = load_jobs([str(line)])
    summary = run_batch(jobs, tmp_path / "out", _ThroughPickle(), progress=False)
    assert summary["counts"]["succeeded"] == 1, summary
    assert counted.calls == 1


@pytest.fixture
def no_reencode(monkeypatch) -> None:
    """``parse_strict`` (a dict turned back into JSON to validate it) fails the test."""

    def reencoded(model: Any, value: Any) -> Any:
        raise AssertionError(f"{model.__name__} validated from a re-encoded dict")

    import app.schemas
    import app.services.registry

    monkeypatch.setattr(app.schemas, "parse_strict", reencoded)
    monkeypatch.setattr(app.services.registry, "parse_strict", reencoded)


def test_a_batch_line_is_validated_from_its_text(tmp_path, counted, no_reencode) -> None:
    from app.jobs.batch import load_jobs, run_batch
    from app.jobs.parsed import RawJob

    bad = plan_body(3, 1.0)
    bad["deliveries"][0]["payload_kg"] = "0.5"  # a string: strict JSON types refuse it
    lines = tmp_path / "plans.jsonl"
    lines.write_text(
        json.dumps({"id": "one", "kind": "plan", "request": plan_body(3, 1.0)}) + "\n"
        + json.dumps({"kind": "plan", "request": bad}) + "\n"
        + json.dumps({"id": "three", "kind": "nope", "request": {}}) + "\n"
    )
    executor = _ThroughPickle()
    summary = run_batch(load_jobs([str(lines)]), tmp_path / "out", executor, progress=False)
    assert summary["counts"]["succeeded"] == 1, summary
    assert all(isinstance(sent, RawJob) for sent in executor.sent)
    # The bad request names its field under request, the bad envelope its kind.
    second = json.loads((tmp_path / "out" / "plans-2.json").read_text())
    assert second["status"] == "failed"
    assert second["error"]["errors"][0]["loc"] == ["request", "deliveries", 0, "payload_kg"]
    assert second["kind"] == "plan"
    third = json.loads((tmp_path / "out" / "three.json").read_text())
    assert third["error"]["errors"][0]["loc"] == ["kind"]
    assert third["kind"] == "nope"
    assert counted.calls == 3  # each line once, in the worker


def test_a_stored_job_is_validated_from_its_text(client, counted, no_reencode,
                                                 monkeypatch) -> None:  # fmt: skip
    from app.jobs.parsed import RawJob

    # Nothing handed over (as after a restart): the worker reads the job from the store.
    monkeypatch.setattr(client.app.state.dispatcher, "hand_over", lambda *args: None)
    sent = _run_a_job(client, monkeypatch, 2, 0.2468)
    assert isinstance(sent, RawJob) and sent.kind == "plan"
    assert json.loads(sent.text)["deliveries"][2]["payload_kg"] == 0.2468
    assert counted.calls == 2  # at submission, and in the worker from the stored text


def test_a_job_names_its_bad_field_without_reencoding(client, no_reencode) -> None:
    body = plan_body(3, 1.0)
    body["deliveries"][1]["payload_kg"] = False
    r = client.post("/v1/jobs", json={"kind": "plan", "request": body})
    assert r.status_code == 422, r.text
    locs = [e["loc"] for e in r.json()["errors"]]
    assert ["body", "request", "deliveries", 1, "payload_kg"] in locs


def test_a_cli_request_is_validated_from_its_file(tmp_path, counted, no_reencode,
                                                  capsys) -> None:  # fmt: skip
    from app.cli.main import main

    good = tmp_path / "plan.json"
    good.write_text(json.dumps(plan_body(3, 1.0)))
    assert main(["plan", str(good)]) == 0
    assert json.loads(capsys.readouterr().out)["sorties"]
    assert counted.calls == 1
    broken = tmp_path / "broken.json"
    broken.write_text('{"depot": [1,\n 2')
    assert main(["plan", str(broken)]) == 2
    err = json.loads(capsys.readouterr().err)
    assert err["title"] == "Malformed JSON" and "line 2" in err["detail"]

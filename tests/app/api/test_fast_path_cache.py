"""The energy fast path keeps its answers by body: the same bytes, the same answer, no solve."""

from __future__ import annotations

import json
from collections import OrderedDict

from app.api.routes import energy as routes
from app.services import registry


def test_the_same_body_is_answered_from_the_cache(monkeypatch) -> None:
    monkeypatch.setattr(routes, "_FAST_ANSWERS", OrderedDict())
    path = f"{routes.PREFIX}/optimum"
    body = json.dumps({"drone": "m100", "payload_kg": 0.437}).encode()
    first = routes.fast_answer(path, body)
    assert first is not None
    case = routes._fast_table()[path]
    calls = []
    real = case.function

    def counted(req):
        calls.append(req)
        return real(req)

    monkeypatch.setitem(routes._fast_table(), path, registry.UseCase(
        case.kind, case.request_model, counted, case.response_model, case.summary, False))
    assert routes.fast_answer(path, body) == first
    assert calls == []
    # Another body (another payload) is solved, and answers differently.
    other = routes.fast_answer(path, body.replace(b"0.437", b"0.5"))
    assert other is not None and other != first
    assert len(calls) == 1


def test_bad_bodies_and_large_bodies_are_not_kept(monkeypatch) -> None:
    monkeypatch.setattr(routes, "_FAST_ANSWERS", OrderedDict())
    path = f"{routes.PREFIX}/optimum"
    assert routes.fast_answer(path, b'{"drone": "m100", "payload_kg": "x"}') is None
    big = json.dumps({"drone": "m100", "payload_kg": 0.5,
                      "conditions": None}).encode() + b" " * routes.FAST_CACHE_MAX_BODY_BYTES
    assert routes.fast_answer(path, big) is not None
    assert routes._FAST_ANSWERS == {}


def test_the_cache_is_bounded(monkeypatch) -> None:
    monkeypatch.setattr(routes, "_FAST_ANSWERS", OrderedDict())
    monkeypatch.setattr(routes, "FAST_CACHE_SIZE", 3)
    path = f"{routes.PREFIX}/optimum"
    bodies = [
        json.dumps({"drone": "m100", "payload_kg": 0.1 * (k + 1)}).encode() for k in range(5)
    ]
    for body in bodies:
        assert routes.fast_answer(path, body) is not None
    assert len(routes._FAST_ANSWERS) == 3
    # The oldest answers went first: the last three bodies are the ones kept.
    assert [b for _, b in routes._FAST_ANSWERS] == bodies[2:]


def test_answers_are_encoded_finite_or_refused() -> None:
    # encode_answer uses pydantic's serialiser, which writes NaN and infinities as null:
    # an answer holding one must still be refused (ValueError, a 500 on the route), and a
    # real None must still read null.
    from app.schemas.energy import OptimumRequest
    from app.services.energy import optimum

    answer = optimum(OptimumRequest(drone="m100", payload_kg=0.5))
    assert json.loads(routes.encode_answer(answer)) == answer.model_dump()
    for bad in (float("nan"), float("inf"), -float("inf")):
        broken = answer.model_copy(update={"power_w": bad})
        try:
            routes.encode_answer(broken)
        except ValueError:
            continue
        raise AssertionError(f"an answer with power_w={bad} was encoded")
    none = answer.model_copy(update={"thrust_limited_takeoff_mass_kg": None})
    assert json.loads(routes.encode_answer(none))["thrust_limited_takeoff_mass_kg"] is None

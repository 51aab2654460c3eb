"""``/v1/energy/*``: optimum, range, mission and curve of one drone at one payload."""

from __future__ import annotations

import functools
import json
from collections import OrderedDict
from collections.abc import Callable
from typing import Annotated

from fastapi import APIRouter, Body
from fastapi.responses import Response
from pydantic import BaseModel
from starlette.concurrency import run_in_threadpool

from app.api.body import StrictBodyRoute
from app.api.deps import ApiKey
from app.api.errors import problem_responses
from app.schemas.energy import (
    CurveRequest,
    CurveResponse,
    MissionRequest,
    MissionResponse,
    OptimumRequest,
    OptimumResponse,
    RangeRequest,
    RangeResponse,
)
from app.services import registry

PREFIX = "/v1/energy"
router = APIRouter(
    prefix=PREFIX, tags=["energy"], dependencies=[ApiKey], route_class=StrictBodyRoute
)

_EX_OptimumRequest = {
    "m100": {"summary": "DJI M100 with 0.5 kg", "value": {"drone": "m100", "payload_kg": 0.5}},
    "octo": {"summary": "Octocopter with 3 kg", "value": {"drone": "octo-16", "payload_kg": 3}},
}
_EX_RangeRequest = {
    "octo": {"summary": "Octocopter, 1 kg", "value": {"drone": "octo-16", "payload_kg": 1.0}},
    "empty": {"summary": "Alta 8, no payload", "value": {"drone": "alta8", "payload_kg": 0}},
}
_EX_MissionRequest = {
    "octo": {
        "summary": "8 km with 2 kg on the octocopter",
        "value": {"drone": "octo-16", "payload_kg": 2.0, "distance_m": 8000},
    },
}
_EX_CurveRequest = {
    "speeds": {
        "summary": "M100 with 0.5 kg at five speeds",
        "value": {"drone": "m100", "payload_kg": 0.5, "speeds_mps": [4, 6, 8, 10, 12]},
    },
    "default": {
        "summary": "Default speed grid",
        "value": {"drone": "octo-16", "payload_kg": 1.0},
    },
}
_ERRORS = problem_responses(401, 413, 415, 422)
# allow_nan=False: the energy core answers finite numbers or raises InfeasibleError
# (tests/test_energy_robustness.py); anything else is a bug, reported as a 500. One encoder
# for every answer: json.dumps with options builds a new one per call.
_ENCODE = json.JSONEncoder(allow_nan=False, separators=(",", ":")).encode


def encode_answer(result: BaseModel) -> bytes:
    """The JSON body of an energy answer (finite numbers only; ValueError otherwise).

    pydantic's serialiser writes it several times faster than ``json`` (a tenth of a fresh
    optimum request), but writes a NaN or an infinity as ``null``. An answer without a
    ``null`` therefore holds only finite numbers; one with a ``null`` (a None, or a number
    that is not finite) goes through the standard encoder, which refuses the latter.
    """
    out = result.__pydantic_serializer__.to_json(result)
    if b"null" not in out:
        return out
    return _ENCODE(result.model_dump()).encode()


async def _answer(
    service: Callable[[BaseModel], BaseModel], req: BaseModel, heavy: bool
) -> Response:
    """Run ``service``; inline on the loop when it is a cached microsecond lookup.

    A preset's optimum is solved once and cached, so answering it costs microseconds and a
    threadpool hop would cost more than the work. An inline drone is solved afresh (a few
    ms), and a curve evaluates up to 2000 speeds: those go to the threadpool so the event
    loop stays free.
    """
    if heavy or not isinstance(getattr(req, "drone", None), str):
        result = await run_in_threadpool(service, req)
    else:
        result = service(req)
    return Response(encode_answer(result), media_type="application/json")


@router.post(
    "/optimum",
    response_model=OptimumResponse,
    summary="Energy-optimal cruise",
    description="Level flight at the speed that needs the least energy per metre (paper Eqs. "
    "12, 26-32): total mass (kg), pitch Θ* (deg), speed V* (m/s), power (W), energy per metre "
    "EPM* (J/m), the drone's constant C = EPM*/m (J/(m·kg)), rotor speed (rad/s), induced "
    "velocity (m/s) and thrust per rotor (N). `payload_kg` must be within the drone's "
    "`max_payload_kg`; beyond it, or beyond what the rotors can lift, the answer is a 422 that "
    "names the limit.",
    responses=_ERRORS,
)
async def optimum(
    req: Annotated[OptimumRequest, Body(openapi_examples=_EX_OptimumRequest)],
) -> Response:
    return await _answer(registry.get("optimum").function, req, heavy=False)


@router.post(
    "/range",
    response_model=RangeResponse,
    summary="Maximum range",
    description="How far the drone flies on its usable battery energy (battery less the "
    "reserve) at the energy-optimal speed (Eq. 34): range (m), speed (m/s), flight time (s) "
    "and usable energy (J).",
    responses=_ERRORS,
)
async def range_(
    req: Annotated[RangeRequest, Body(openapi_examples=_EX_RangeRequest)],
) -> Response:
    return await _answer(registry.get("range").function, req, heavy=False)


@router.post(
    "/mission",
    response_model=MissionResponse,
    summary="Energy of a flight",
    description="The least energy to fly `distance_m` metres with the payload (Eq. 33): energy "
    "(J and Wh), speed (m/s), flight time (s), share of the usable battery, and whether the "
    "battery suffices (`feasible`).",
    responses=_ERRORS,
)
async def mission(
    req: Annotated[MissionRequest, Body(openapi_examples=_EX_MissionRequest)],
) -> Response:
    return await _answer(registry.get("mission").function, req, heavy=False)


@router.post(
    "/curve",
    response_model=CurveResponse,
    summary="Energy per metre against speed",
    description="Pitch (deg), power (W) and energy per metre (J/m) at each airspeed (m/s) in "
    "`speeds_mps` (default: 60 speeds up to the pitch limit), plus the optimum for marking "
    "the curve: the data of the paper's Figs. 5-7.",
    responses=_ERRORS,
)
async def curve(
    req: Annotated[CurveRequest, Body(openapi_examples=_EX_CurveRequest)],
) -> Response:
    return await _answer(registry.get("curve").function, req, heavy=True)


# -- fast path -----------------------------------------------------------------------------

# The kinds whose preset answers are cached microsecond lookups; each is served at
# PREFIX/<kind>, so the table is generated from the use-case registry, not written out.
FAST_KINDS = ("optimum", "range", "mission")


@functools.cache
def _fast_table() -> dict[str, registry.UseCase]:
    return {f"{PREFIX}/{kind}": registry.get(kind) for kind in FAST_KINDS}


def fast_answer(path: str, body: bytes) -> bytes | None:
    """The 200 body of a well-formed preset-drone energy request, or None.

    The service middleware calls this (after the API-key check) before FastAPI's routing.
    Answering a preset's optimum costs microseconds, less than FastAPI's per-request
    machinery, so the hot endpoints are answered here with the same registry entry
    (model, strict validation, service function) and serialisation as the routes above.
    Anything else (an inline drone, invalid or infeasible input) returns None and takes
    the regular route, which produces the answer, or the problem document, exactly as it
    always does.
    """
    case = _fast_table().get(path)
    if case is None:
        return None
    key = (path, body)
    if (hit := _FAST_ANSWERS.get(key)) is not None:
        return hit
    try:
        req = case.request_model.model_validate_json(body, strict=True)
        if not isinstance(req.drone, str):  # type: ignore[attr-defined]
            return None
        result = case.function(req)
        answer = encode_answer(result)
    except Exception:  # the regular route reports it
        return None
    if len(body) <= FAST_CACHE_MAX_BODY_BYTES:
        # A preset's answer is a function of the body alone (presets are fixed, the energy
        # core deterministic): the same bytes again (a dashboard, a retry, a client sweeping
        # a few payloads) skip validation, the solve and the serialisation. Bounded FIFO.
        if len(_FAST_ANSWERS) >= FAST_CACHE_SIZE:
            _FAST_ANSWERS.popitem(last=False)
        _FAST_ANSWERS[key] = answer
    return answer


# The fast path's answers by (path, body bytes): at most FAST_CACHE_SIZE small bodies.
FAST_CACHE_SIZE = 4096
FAST_CACHE_MAX_BODY_BYTES = 2048
# An OrderedDict, not a dict: evicting a dict's oldest key (pop(next(iter(d)))) scans past
# every slot freed since its last resize, ~10 us a request once the cache is full of fresh
# bodies; popitem(last=False) is O(1).
_FAST_ANSWERS: OrderedDict[tuple[str, bytes], bytes] = OrderedDict()

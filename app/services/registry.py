"""The use-case registry: job kind -> (request model, service function, response model).

This is the one table of what droneroute can compute. The HTTP routes, the command line
(``droneroute optimum|range|mission|curve|plan|evaluate``), stored jobs and batch runs all
look a kind up here, so a kind is added in one place and every way in runs it the same way::

    from app.services import registry

    registry.KINDS                         # ("optimum", "range", ..., "evaluate")
    case = registry.get("plan")            # .request_model, .function, .response_model
    answer = registry.run("plan", body)    # dict (parsed JSON) or model in, JSON dict out

Each entry names its modules by import path and is imported on first use: routing pulls in
OR-Tools, which an energy command never needs. A module that fails to import raises its
``ImportError``: a broken install fails where it starts (a worker's warm-up, which keeps
``/readyz`` red and says why), never by silently dropping a kind.

A function that takes a ``progress`` keyword gets the caller's progress callable (a dict
``{"best_objective", "elapsed_s", "phase"}`` about once a second, see ``routing.solve``);
one that takes ``started_at`` (and ``deadline_s``) gets the request's clock when it arrived
elsewhere (a synchronous call: ``app.jobs.runner``); the others are called with the request
model alone.
"""

from __future__ import annotations

import functools
import importlib
import inspect
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Annotated, Any, Literal, Union

from pydantic import BaseModel, ConfigDict, Field, TypeAdapter, ValidationError, create_model

from app.schemas import load_json, parse_strict
from app.schemas.jobs import JobEnvelope

Progress = Callable[[dict[str, Any]], None]


@dataclass(frozen=True)
class _Spec:
    request: str
    function: str
    response: str
    summary: str


# "module:attribute" of the request model, the service function and the response model.
_SPECS: dict[str, _Spec] = {
    "optimum": _Spec(
        "app.schemas.energy:OptimumRequest",
        "app.services.energy:optimum",
        "app.schemas.energy:OptimumResponse",
        "optimal speed, pitch and EPM (Eq. 32)",
    ),
    "range": _Spec(
        "app.schemas.energy:RangeRequest",
        "app.services.energy:range_",
        "app.schemas.energy:RangeResponse",
        "longest range on the battery (Eq. 34)",
    ),
    "mission": _Spec(
        "app.schemas.energy:MissionRequest",
        "app.services.energy:mission",
        "app.schemas.energy:MissionResponse",
        "least energy for a distance (Eq. 33)",
    ),
    "curve": _Spec(
        "app.schemas.energy:CurveRequest",
        "app.services.energy:curve",
        "app.schemas.energy:CurveResponse",
        "EPM against speed (Figs. 5-7 as data)",
    ),
    "plan": _Spec(
        "app.schemas.routes:PlanRequest",
        "app.services.plan:plan",
        "app.schemas.routes:PlanResponse",
        "plan deliveries by least energy (paper Eq. 35)",
    ),
    "evaluate": _Spec(
        "app.schemas.routes:EvaluateRequest",
        "app.services.evaluate:evaluate",
        "app.schemas.routes:PlanResponse",
        "price and check given sorties with the planner's cost model",
    ),
}

KINDS: tuple[str, ...] = tuple(_SPECS)
"""Every kind, in a stable order (whether or not its modules import here)."""


class UnknownKind(KeyError):
    """No use case has this kind."""


@dataclass(frozen=True)
class UseCase:
    """One kind: how to parse its request, what computes it, what it answers.

    Attributes
    ----------
    kind
        The job kind (also the CLI subcommand and the last part of the HTTP path).
    request_model, response_model
        The pydantic models of the body and of the answer.
    function
        The service function, ``function(request) -> response``.
    summary
        One line for help texts.
    takes_progress
        True when ``function`` accepts a ``progress`` keyword.
    """

    kind: str
    request_model: type[BaseModel]
    function: Callable[..., BaseModel]
    response_model: type[BaseModel]
    summary: str
    takes_progress: bool
    # The clock keywords (started_at, deadline_s) the function accepts.
    takes_clock: frozenset[str] = frozenset()

    def parse(self, data: Any) -> BaseModel:
        """Validate parsed JSON strictly as the request model (raises ``ValidationError``)."""
        return parse_strict(self.request_model, data)

    def call(self, request: BaseModel, progress: Progress | None = None,
             clock: dict[str, float] | None = None) -> BaseModel:
        """Run the service function on a parsed request (``clock``: the keywords of the
        request's clock it accepts, the rest dropped)."""
        kwargs: dict[str, Any] = {k: v for k, v in (clock or {}).items()
                                  if k in self.takes_clock}
        if progress is not None and self.takes_progress:
            kwargs["progress"] = progress
        return self.function(request, **kwargs)

    def run(self, data: Any, progress: Progress | None = None,
            clock: dict[str, float] | None = None) -> dict[str, Any]:
        """Parse ``data`` (parsed JSON or a request model), run it, return the answer as JSON."""
        return self._finished(data, progress, clock)[1]

    def answer(self, data: Any, progress: Progress | None = None,
               clock: dict[str, float] | None = None) -> BaseModel:
        """The answer model of ``data`` (parsed JSON, validated, or a request model, as it is).

        Raises
        ------
        InfeasibleError
            The answer holds a NaN or an infinity (named by its path).
        """
        return self._finished(data, progress, clock)[0]

    def _finished(self, data: Any, progress: Progress | None,
                  clock: dict[str, float] | None = None) -> tuple[BaseModel, dict]:
        """The answer model and its JSON dump, checked finite (one dump serves both)."""
        request = data if isinstance(data, self.request_model) else self.parse(data)
        answer = self.call(request, progress, clock)
        # JSON mode keeps a NaN or an infinity as the float it is (only serialising to text
        # would turn it into null), so the dump that is answered is the one checked.
        dumped = answer.model_dump(mode="json", by_alias=True)
        where = _non_finite(dumped)
        if where is not None:
            # JSON would carry it as null, and a job would "succeed" with null energies:
            # an answer the model cannot give in numbers is a refusal instead.
            from energy.errors import InfeasibleError

            raise InfeasibleError(
                f"the answer's {where} is not a finite number: the request is beyond what "
                "the energy model can price (e.g. a climb, descent or hover lasting longer "
                "than any battery); change the conditions or the flight",
                field="conditions",
            )
        return answer, dumped


def _non_finite(value: Any, path: str = "") -> str | None:
    """The path (``sorties.0.energy_j``) of the first NaN or infinity in ``value``, if any."""
    stack = [(value, path)]
    while stack:
        item, where = stack.pop()
        if isinstance(item, float):
            if not math.isfinite(item):
                return where or "value"
        elif isinstance(item, dict):
            stack.extend((v, f"{where}.{k}" if where else str(k)) for k, v in item.items())
        elif isinstance(item, list | tuple):
            stack.extend((v, f"{where}.{i}" if where else str(i)) for i, v in enumerate(item))
    return None


def _load(path: str) -> Any:
    module, _, attribute = path.partition(":")
    return getattr(importlib.import_module(module), attribute)


def _clock_keywords(function: Callable[..., Any]) -> frozenset[str]:
    try:
        params = inspect.signature(function).parameters
    except (TypeError, ValueError):
        return frozenset()
    return frozenset(k for k in ("started_at", "deadline_s") if k in params)


def _accepts_progress(function: Callable[..., Any]) -> bool:
    try:
        params = inspect.signature(function).parameters
    except (TypeError, ValueError):
        return False
    return "progress" in params or any(
        p.kind is inspect.Parameter.VAR_KEYWORD for p in params.values()
    )


@functools.cache
def get(kind: str) -> UseCase:
    """The use case of ``kind``.

    Raises
    ------
    UnknownKind
        ``kind`` is not one of :data:`KINDS`.
    ImportError, AttributeError
        Its modules do not import here, or do not define what the table names (the
        failure is not cached: the next call tries again).
    """
    spec = _SPECS.get(kind)
    if spec is None:
        raise UnknownKind(f"unknown kind {kind!r}: use one of {', '.join(KINDS)}")
    function = _load(spec.function)
    return UseCase(
        kind=kind,
        request_model=_load(spec.request),
        function=function,
        response_model=_load(spec.response),
        summary=spec.summary,
        takes_progress=_accepts_progress(function),
        takes_clock=_clock_keywords(function),
    )


def summary(kind: str) -> str:
    """The one-line help of ``kind`` without importing its modules."""
    return _SPECS[kind].summary


def available() -> dict[str, UseCase]:
    """Every use case, by kind, its modules imported (for routers, schemas and warm-up).

    Raises
    ------
    ImportError, AttributeError
        A kind's modules do not import here: a broken install, reported, not hidden.
    """
    return {kind: get(kind) for kind in KINDS}


class InvalidJobRequest(ValueError):
    """An envelope whose ``request`` does not validate as its kind's model.

    Attributes
    ----------
    errors
        pydantic-style errors (``loc``, ``msg``, ``type``), each ``loc`` from ``request``
        (``["request", "payload_kg"]``), as :func:`app.problems.errors_problem` takes them.
    """

    def __init__(self, errors: list[dict[str, Any]]) -> None:
        super().__init__(errors[0]["msg"] if errors else "invalid request")
        self.errors = errors


@functools.cache
def envelope_adapter() -> TypeAdapter:
    """``{"id"?, "kind", "request"}`` as one type: a union on ``kind`` of each kind's model.

    Built from this table, so a kind added here is a kind a batch line or a stored job can
    carry. ``validate_json`` on it parses and validates a line in one pass, its request as
    the kind's model in JSON mode (no dict re-encoded to validate it again).
    """
    config = ConfigDict(extra="forbid", allow_inf_nan=False)
    members = [
        create_model(
            f"{kind.capitalize()}Envelope",
            __config__=config,
            id=(str | None, JobEnvelope.model_fields["id"]),
            kind=(Literal[kind], ...),  # type: ignore[valid-type]
            request=(case.request_model, ...),
        )
        for kind, case in available().items()
    ]
    return TypeAdapter(Annotated[Union[tuple(members)], Field(discriminator="kind")])  # noqa: UP007


def parse_envelope(text: str | bytes) -> tuple[str | None, str, BaseModel]:
    """A job envelope's JSON text as ``(id, kind, request model)``, validated once, strictly.

    Raises
    ------
    InvalidJobRequest
        The envelope is well formed and its request is not (errors under ``request``).
    ValidationError
        The envelope itself is not (no or unknown ``kind``, an unsafe ``id``, a ``request``
        that is not an object, an unknown field): the :class:`JobEnvelope` errors.
    """
    try:
        env = envelope_adapter().validate_json(text, strict=True)
    except ValidationError as exc:
        errors = exc.errors(include_url=False, include_context=False, include_input=False)
        # Each error's loc starts with the tag (the kind): drop it. Errors outside the
        # request are reported by the plain envelope model, with its messages as before
        # (validated from the parsed value as it always was: this is the failure path).
        inside = [{**e, "loc": e["loc"][1:]} for e in errors]
        if inside and all(len(e["loc"]) > 1 and e["loc"][0] == "request" for e in inside):
            raise InvalidJobRequest(inside) from None
        JobEnvelope.model_validate(load_json(text))
        raise
    return env.id, env.kind, env.request


def parse_request(kind: str, text: str | bytes) -> BaseModel:
    """The JSON text of a request as ``kind``'s model, strictly (raises ``ValidationError``)."""
    return get(kind).request_model.model_validate_json(text, strict=True)


def run(kind: str, data: Any, progress: Progress | None = None,
        clock: dict[str, float] | None = None) -> dict[str, Any]:
    """Validate ``data`` for ``kind``, run it and return the JSON answer; raises on bad input."""
    return get(kind).run(data, progress, clock)

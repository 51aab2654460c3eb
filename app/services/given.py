"""What a given plan (POST /v1/routes/evaluate) breaks, one rule for one depot and several:
the sorties the energy core cannot fly, and every broken limit in planner's units."""

from __future__ import annotations

import contextlib
import time
from collections import Counter
from collections.abc import Callable

import routing
from app.schemas.routes import BaselinesOut, PlanResponse, UnservedOut
from app.services.report import payload_limit, reported, response_totals
from energy import InfeasibleError


def violations_of(
    data: routing.ProblemData,
    labels: list[str],
    ids: list[str],
    sorties,
    ev,
    numbers: list[int],
    lost: set[int],
) -> tuple[list[str], list[UnservedOut]]:
    """Every broken limit in planner's units (kg, Wh), naming sorties (by their number in
    the request, ``numbers``) and delivery ids."""
    out: list[str] = []
    for k, s, chk in zip(numbers, sorties, ev.sorties, strict=True):
        vt = data.vehicle_types[s.vehicle_type]
        if not chk.payload_ok:
            out.append(
                f"sortie {k} ({labels[s.vehicle_type]}): payload {chk.payload_kg:.6g} kg "
                f"exceeds the payload capacity {vt.max_payload_kg:.6g} kg "
                f"({payload_limit(vt)})"
            )
        if not chk.battery_ok:
            out.append(
                f"sortie {k} ({labels[s.vehicle_type]}): needs {chk.energy_j / 3600:.6g} Wh, "
                f"more than the usable battery energy {vt.usable_energy_j / 3600:.6g} Wh"
            )
    seen = Counter(i for s in sorties for i in s.stops)
    unserved = []
    for i in range(1, data.num_deliveries + 1):
        if seen[i] == 0 and i not in lost:
            unserved.append(UnservedOut(id=ids[i], reason="not in any of the given sorties"))
            out.append(f"delivery {ids[i]} is not served")
        elif seen[i] > 1:
            out.append(f"delivery {ids[i]} is served {seen[i]} times, expected once")
    per_type = Counter(s.vehicle_type for s in sorties)
    for t, used in sorted(per_type.items()):
        limit = data.vehicle_types[t].sortie_limit
        if limit is not None and used > limit:
            out.append(
                f"{labels[t]}: {used} sorties, more than count × max_sorties_per_drone = {limit}"
            )
    return out, unserved


# Given sorties priced per vectorised batch; ``flyable``'s ``between`` runs between batches.
PRICE_BATCH = 100


def flyable(
    given, labels: list[str], cost_of, between: Callable[[], None] | None = None
) -> tuple[list, list[int], list[str]]:
    """The given sorties the energy core can fly, their indices, and a violation naming
    each one it cannot (e.g. a payload beyond the rotors): a violation, not bad input.
    ``cost_of(sortie)`` is the cost model that prices it (its hub's); ``between()``, when
    given, runs before each batch of :data:`PRICE_BATCH` sorties (a deadline check, which
    may raise)."""
    groups: dict[int, tuple] = {}
    for s in given:
        groups.setdefault(id(cost_of(s)), (cost_of(s), []))[1].append(s)
    for cost, mine in groups.values():
        for k in range(0, len(mine), PRICE_BATCH):
            if between is not None:
                between()
            with contextlib.suppress(InfeasibleError):
                # Given sorties priced in vectorised passes (thousands of sorties in wind);
                # one that cannot be flown is found and named sortie by sortie below.
                cost.price_sorties((s.vehicle_type, s.stops) for s in mine[k:k + PRICE_BATCH])
    sorties, kept, unflyable = [], [], []
    for k, s in enumerate(given):
        try:
            cost_of(s).price_sortie(s.vehicle_type, s.stops)
        except InfeasibleError as exc:
            unflyable.append(f"sortie {k} ({labels[s.vehicle_type]}) cannot be flown: {exc}")
            continue
        sorties.append(s)
        kept.append(k)
    return sorties, kept, unflyable


def given_answer(req, ev, rows, days, makespan_s: float, wait_j: float, violations: list[str],
                 unserved: list[UnservedOut], reason: str, t0: float) -> PlanResponse:
    """The answer to an evaluate, one depot or several: the plan's shape, ``feasible`` or
    ``infeasible`` with every broken limit named, no baselines."""
    return reported(PlanResponse(
        status="infeasible" if violations else "feasible",
        **response_totals(req, ev, rows, days, makespan_s, wait_j),
        method="given",
        method_reason=reason,
        runtime_s=time.perf_counter() - t0,
        unserved=unserved,
        baselines=BaselinesOut(note="no baselines for a given plan"),
        violations=violations,
    ), req.start_time)

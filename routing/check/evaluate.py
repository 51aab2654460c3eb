"""An evaluator independent of every solver: recompute a plan from first principles.

It prices each sortie exactly with the cost model's ``price_sortie`` (leg by leg with the
payload still on board, the energy core's exact functions), never with the search-grade
tables or recursions the solvers use, and checks the limits itself with its own looser
tolerance; tests use it to check the solvers.
"""

from __future__ import annotations

from dataclasses import dataclass

from routing.model.problem_data import ProblemData
from routing.model.result import Sortie

# Relative slack for float comparisons against battery and payload limits.
REL_TOL = 1e-9


@dataclass(frozen=True, slots=True)
class SortieCheck:
    """Recomputed quantities of one sortie (SI units)."""

    payload_kg: float
    distance_m: float
    energy_j: float
    payload_ok: bool
    battery_ok: bool
    time_s: float | None = None


@dataclass(frozen=True)
class Evaluation:
    """Recomputed plan: totals and every violation found."""

    sorties: tuple[SortieCheck, ...]
    total_energy_j: float
    total_distance_m: float
    objective: float
    violations: tuple[str, ...]

    @property
    def feasible(self) -> bool:
        return not self.violations


def check_sortie(data: ProblemData, sortie: Sortie) -> SortieCheck:
    """Fly one sortie leg by leg and compare it with its type's limits."""
    vt = data.vehicle_types[sortie.vehicle_type]
    price = data.cost.price_sortie(sortie.vehicle_type, sortie.stops)
    payload = sum(float(data.payloads_kg[s]) for s in sortie.stops)
    return SortieCheck(
        payload_kg=payload,
        distance_m=price.distance_m,
        energy_j=price.energy_j,
        payload_ok=payload <= vt.max_payload_kg * (1 + REL_TOL) + 1e-12,
        battery_ok=price.energy_j <= vt.usable_energy_j * (1 + REL_TOL),
        time_s=price.time_s,
    )


def evaluate(
    data: ProblemData, sorties: tuple[Sortie, ...] | list[Sortie], served: set[int] | None = None
) -> Evaluation:
    """Recompute ``sorties`` and list every violation.

    Parameters
    ----------
    data
        The problem.
    sorties
        The plan's flights.
    served
        Deliveries that must each appear exactly once (default: all 1..n).
    """
    must = set(range(1, data.num_deliveries + 1)) if served is None else set(served)
    seen: dict[int, int] = {}
    violations: list[str] = []
    checks = []
    per_type: dict[int, int] = {}
    for k, s in enumerate(sorties):
        if not 0 <= s.vehicle_type < len(data.vehicle_types):
            violations.append(f"sortie {k}: unknown vehicle type {s.vehicle_type}")
            continue
        if not s.stops:
            violations.append(f"sortie {k}: no stops")
        bad = False
        for i in s.stops:
            if not 1 <= i <= data.num_deliveries:
                violations.append(f"sortie {k}: stop {i} is not a delivery")
                bad = True
            seen[i] = seen.get(i, 0) + 1
        if bad:
            continue
        c = check_sortie(data, s)
        checks.append(c)
        per_type[s.vehicle_type] = per_type.get(s.vehicle_type, 0) + 1
        if not c.payload_ok:
            violations.append(f"sortie {k}: payload {c.payload_kg} kg over the limit")
        if not c.battery_ok:
            violations.append(f"sortie {k}: energy {c.energy_j} J over the usable battery")
    for i in sorted(must):
        if seen.get(i, 0) != 1:
            violations.append(f"delivery {i} served {seen.get(i, 0)} times, expected once")
    for i in sorted(set(seen) - must):
        violations.append(f"delivery {i} should not be served")
    for t, used in per_type.items():
        limit = data.vehicle_types[t].sortie_limit
        if limit is not None and used > limit:
            violations.append(f"vehicle type {t}: {used} sorties, limit {limit}")
    energy = sum(c.energy_j for c in checks)
    dist = sum(c.distance_m for c in checks)
    return Evaluation(
        sorties=tuple(checks),
        total_energy_j=energy,
        total_distance_m=dist,
        objective=energy if data.objective == "energy" else dist,
        violations=tuple(violations),
    )

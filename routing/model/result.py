"""What a solve returns: sorties, status, bound, and which method ran and why."""

from __future__ import annotations

from dataclasses import dataclass, field


@dataclass(frozen=True, slots=True)
class Sortie:
    """One flight: vehicle type index and the delivery indices (1..n) in visiting order."""

    vehicle_type: int
    stops: tuple[int, ...]


# Most candidate sets a result carries (the pool's first, in the order it found them).
CANDIDATES_MAX = 20_000


@dataclass(frozen=True)
class Result:
    """A plan for a :class:`routing.model.problem_data.ProblemData`.

    Parameters
    ----------
    sorties
        The flights; every served delivery appears in exactly one.
    status
        ``"optimal"`` (proven), ``"feasible"`` or ``"infeasible"`` (nothing could be planned).
    objective
        Total objective of the sorties as the evaluator recomputes it (J or m).
    lower_bound
        A proven lower bound on the objective of the served deliveries, or None.
    method
        ``"exact"`` or ``"heuristic"``: which solver produced the plan.
    method_reason
        Why that method ran and how it ended (time limit, proof, repair).
    unserved
        (delivery index, reason) for deliveries no drone can fly.
    runtime_s
        Wall time of the solve.
    stop_reason
        What ended the search: ``"proven optimal"``, ``"time limit"`` (wall clock; the plan
        may vary with machine load), ``"work limit"`` (deterministic), ``"nothing to plan"``.
    bound_kind
        Where ``lower_bound`` comes from: ``"set partitioning MILP"`` (proof over every
        feasible sortie), ``"column generation LP"``, ``"capacity"`` (radial bound, weak) or
        None without a bound. A gap is only as meaningful as its bound.
    schedule
        The plan in time (a :class:`routing.time.schedule.Schedule`) when the solve planned with
        time (windows or shifts, ``routing.time.timed``); None otherwise, and the report builds
        one with ``routing.time.schedule.build_schedule``.
    candidates
        Delivery sets the search found feasible, as (vehicle type, stops) on the problem's
        indices (the sortie pool or the exact method's columns, at most
        ``CANDIDATES_MAX``): another objective's plan can be partitioned from them (the
        service's shortest-distance baseline) instead of solved again. Empty when the
        method keeps no pool (timed plans, sectors).
    evaluation
        The independent check of ``sorties`` over the deliveries they serve (a
        :class:`routing.check.evaluate.Evaluation`) when the solve made it, so that a caller
        reporting the plan need not evaluate it again; None otherwise.
    """

    sorties: tuple[Sortie, ...]
    status: str
    objective: float
    lower_bound: float | None
    method: str
    method_reason: str
    unserved: tuple[tuple[int, str], ...] = field(default=())
    runtime_s: float = 0.0
    stop_reason: str = ""
    bound_kind: str | None = None
    schedule: object | None = None
    candidates: tuple[tuple[int, tuple[int, ...]], ...] = field(default=(), repr=False,
                                                                 compare=False)
    evaluation: object | None = field(default=None, repr=False, compare=False)

    @property
    def gap(self) -> float | None:
        """Relative gap (objective − bound) / objective, or None without a bound."""
        if self.lower_bound is None:
            return None
        if self.objective <= 0:
            return 0.0
        return max(0.0, (self.objective - self.lower_bound) / self.objective)

"""The timed heuristic's deadline discipline and work limits (issue 17).

The timed heuristic (``routing.time.timed``) runs, in one :class:`~routing.model.budget.Budget`:
the untimed search, the scheduling repair, the local search and ruin-and-recreate, then the
bound and the plan's checks. Here is what each may take:

* the finishing work after the search (flying left-over deliveries alone, both independent
  checks, the result) is O(n) and kept back as :func:`finish_reserve_s`;
* the bound is kept back as :func:`bound_reserve_s`: what ``routing.time.bound.reserve_s``
  asks for (adapted to the CPU the process gets, :meth:`Budget.optional`: none when
  starved, so the search keeps the wall), at least the capacity bound's own O(n²)
  estimate, which runs whatever the time;
* the untimed search gets a :meth:`Budget.part`, deterministic like the request, whose work
  a deterministic run sizes from the limit rather than from what the clock left
  (:func:`untimed_part`);
* a deterministic run's ruin-and-recreate stops after :func:`ruin_rounds` rounds (a work
  limit sized for ``Budget.work_s``), every other phase converges on its own; the clock is
  then only the hard cap, and a phase it cut makes the run "time limit" (``Budget.cut``).
"""

from __future__ import annotations

import time

from routing.model.budget import SHARES, TIMED_LARGE, Budget
from routing.model.problem_data import ProblemData
from routing.time.bound import reserve_s as bound_wants_s
from routing.untimed import capacity_bound_s

# Time kept back from the local search for building the result (s), at least...
DEADLINE_MARGIN_S = 0.4
# ... and per delivery (flying the left-over ones alone, both checks: ~0.07 s for 1,000
# deliveries on the development machine, doubled for a loaded one).
FINISH_S_PER_DELIVERY = 1.5e-4
# One ruin-and-recreate round, seconds: a base and a per-delivery part (its local search
# re-builds the schedule for every move it tries: 0.1-0.2 s at 40 deliveries on the loaded
# 2-core development machine); sets the deterministic round limit only.
RUIN_ROUND_BASE_S = 0.02
RUIN_ROUND_S_PER_DELIVERY = 2e-3
# The share of a deterministic run's work (Budget.work_s) planned for ruin-and-recreate
# (the untimed search has its own part; the repair and the local search converge).
RUIN_WORK_SHARE = 0.5


def finish_reserve_s(n: int) -> float:
    """Seconds kept back from the search for the bounded finishing work of ``n`` deliveries."""
    return max(DEADLINE_MARGIN_S, FINISH_S_PER_DELIVERY * n)


def bound_reserve_s(data: ProblemData, budget: Budget, n: int) -> float:
    """Seconds kept back from the search for the bound of a plan of ``n`` deliveries.

    What the bound asks for (``routing.time.bound.reserve_s``: its share of the limit, or
    the sector bound's estimate), adapted to the CPU the process gets
    (:meth:`Budget.optional`: none on a starved one, where only the capacity bound runs and
    the search keeps the wall); never less than what the capacity bound itself takes.
    """
    return max(budget.optional(bound_wants_s(data, n, budget.limit_s)), capacity_bound_s(n))


def untimed_part(budget: Budget, end: float, n: int) -> Budget:
    """The untimed search's budget: its share of the time to ``end`` (less above
    ``TIMED_LARGE`` deliveries, where that search overruns the most).

    A deterministic run sizes it from the limit (the share of ``end`` counted from the
    budget's start), so its work limits are the same under any load; either way it ends by
    ``end``.
    """
    share = SHARES["timed_untimed" if n <= TIMED_LARGE else "timed_untimed_large"]
    base = end - (budget.t0 if budget.deterministic else time.perf_counter())
    return budget.part(max(0.1, share * base), end)


def ruin_rounds(budget: Budget, n: int) -> int | None:
    """A deterministic run's ruin-and-recreate round limit (None: the clock ends it)."""
    if not budget.deterministic:
        return None
    per_round = RUIN_ROUND_BASE_S + RUIN_ROUND_S_PER_DELIVERY * n
    return max(1, int(RUIN_WORK_SHARE * budget.work_s() / per_round))


__all__ = [
    "DEADLINE_MARGIN_S",
    "bound_reserve_s",
    "finish_reserve_s",
    "ruin_rounds",
    "untimed_part",
]

"""``solve(data, method, time_limit_s, seed) -> Result``: the one entry point of routing."""

from __future__ import annotations

from collections.abc import Callable

from routing.model.budget import Budget
from routing.model.problem_data import ProblemData
from routing.model.result import Result
from routing.search.decompose import DECOMPOSE_MIN, whole_distance
from routing.time.timed import needs_time, solve_timed
from routing.untimed import solve_untimed

METHODS = ("auto", "exact", "heuristic")


def solve(
    data: ProblemData,
    method: str = "auto",
    time_limit_s: float = 10.0,
    seed: int = 0,
    progress: Callable[[dict], None] | None = None,
    map_fn: Callable | None = None,
    deterministic: bool = False,
    started_at: float | None = None,
) -> Result:
    """Plan ``data`` with ``method`` within ``time_limit_s`` seconds.

    Parameters
    ----------
    data
        The problem.
    method
        ``"auto"`` (exact whenever every feasible sortie enumerates within a quarter of the
        budget and the proof takes at most half, else the heuristic), ``"exact"`` (prove
        optimality or report a bound and gap) or ``"heuristic"`` (sortie pool and set partitioning).
    time_limit_s
        Wall-clock budget for the whole solve.
    seed
        Seed for randomised components (the methods are deterministic for a given seed).
    progress
        Optional callable, called at most about once a second with
        ``{"best_objective", "elapsed_s", "phase"}`` while the search runs.
    map_fn
        ``map``-like callable for the sectors of a large instance (more than
        ``DECOMPOSE_MIN`` deliveries): e.g. an executor's map to run them on Dask; default
        in process.
    deterministic
        Bound every search step by work, not by the clock: the same sorties for the same
        ``data`` and ``seed`` whatever the machine's load (``routing.model.budget``: the
        wall clock is then only a safety net at a multiple of the limit).
    started_at
        ``time.perf_counter()`` value the budget counts from (default now): a caller whose
        request started earlier passes its start, so the limit is the whole request's.

    Raises
    ------
    ValueError
        If ``method`` or ``time_limit_s`` is invalid.
    """
    if method not in METHODS:
        raise ValueError(f"method must be one of {', '.join(METHODS)}, got {method!r}")
    if not time_limit_s > 0:
        raise ValueError(f"time_limit_s must be positive, got {time_limit_s}")
    budget = Budget.start(time_limit_s, deterministic)
    if started_at is not None:
        budget = Budget(budget.limit_s, float(started_at), budget.deterministic)
    # Time windows or shifts: plan with time (routing/time/timed.py, issue 12).
    if needs_time(data):
        return solve_timed(data, method, budget, seed, progress)
    return solve_untimed(data, method, budget, seed, progress, map_fn)


def keeps_candidates(data: ProblemData) -> bool:
    """Whether ``solve(data)`` returns its pool in ``Result.candidates`` (untimed plans
    that are not split into sectors), from which another objective's plan can be
    partitioned without a solve of its own."""
    return not needs_time(data) and (
        data.num_deliveries <= DECOMPOSE_MIN or data.sortie_limited or whole_distance(data)
    )

"""Exact set partitioning over many explicit columns: LP by pricing, then reduced-cost fixing.

When every feasible sortie is enumerated (``routing.exact.columns.Columns``) but there are too many
for HiGHS's MILP at once, the proof goes in three steps, with unlimited sorties:

1. LP bound. Column generation over the explicit columns: a restricted master (HiGHS LP
   via ``routing.exact.partition.Partition``) gives row duals π; every column's reduced cost
   r_s = c_s − Σ_{i ∈ s} π_i is computed at once from the bit masks; the most negative ones
   join the master until none is negative. For any π and any plan x (a partition of the
   deliveries into k ≤ n columns), c(x) = Σπ + Σ_{s ∈ x} r_s ≥ Σπ + n·min(0, r_min), so
   LB = Σπ + n·min(0, r_min) is a lower bound whatever the LP's tolerances.
2. Upper bound UB: the restricted master solved as a MILP (its columns are real sorties).
3. Reduced-cost fixing. A plan with c(x) ≤ UB has Σ_{s ∈ x} r_s ≤ UB − Σπ, so each of its
   columns has r_s ≤ UB − Σπ + (n − 1)·max(0, −r_min). Only those columns are kept; the
   MILP over them, solved to optimality with value v ≤ UB, is optimal over all columns:
   a cheaper plan would cost less than v ≤ UB and so use kept columns only. If the MILP
   stops early, min(UB, its dual bound) is still a lower bound of the whole problem.
"""

from __future__ import annotations

import time

import highspy
import numpy as np

from routing.exact.columns import Columns, ExactOutcome
from routing.exact.partition import Partition, partition_pool
from routing.model.problem_data import ProblemData
from routing.model.result import Sortie

# From this many columns on, pricing and fixing beats one MILP over all of them (26,053
# columns at 40 deliveries: 13 s as one MILP, 2 s this way; 107,078 at 50: one MILP ran 62 s
# past an 8 s limit, this way 1 s); below, one MILP is as quick.
MIN_COLUMNS = 5_000
# Columns of least reduced cost, per delivery, beside the master's for the upper bound.
UB_COLUMNS_PER_DELIVERY = 40
# Columns added to the master per pricing round, per delivery.
ADD_PER_DELIVERY = 4
# Beyond this many columns after fixing, no MILP: HiGHS may overrun its time limit on
# one that large (see MIN_COLUMNS); the result is then the upper bound with the LP bound.
FIXED_MAX_COLUMNS = 20_000


def reduced_costs(cols: Columns, pi: np.ndarray) -> np.ndarray:
    """c_s − Σ_{i ∈ s} π_i for every column (π indexed by delivery - 1)."""
    rc = cols.costs.astype(float, copy=True)
    for i, p in enumerate(pi):
        if p != 0.0:
            rc -= p * ((cols.masks >> i) & 1)
    return rc


def lagrangian_bound(cols: Columns, pi: np.ndarray, n: int) -> tuple[float, np.ndarray]:
    """Σπ + n·min(0, min_s r_s), a lower bound on every partition of the n deliveries.

    Valid for any π (step 1 of the module docstring); also returns the reduced costs.
    """
    rc = reduced_costs(cols, pi)
    return float(np.sum(pi)) + n * min(0.0, float(rc.min())), rc


def fixed_columns(cols: Columns, pi: np.ndarray, n: int, ub: float) -> np.ndarray:
    """Indices of the only columns a partition costing at most ``ub`` can use (any π).

    Step 3 of the module docstring: r_s ≤ ub − Σπ + (n − 1)·max(0, −r_min), with a margin
    of 1e-9·|ub| for rounding.
    """
    rc = reduced_costs(cols, pi)
    slack = max(0.0, -float(rc.min()))
    return np.flatnonzero(rc <= ub - float(np.sum(pi)) + (n - 1) * slack + 1e-9 * abs(ub))


def price_and_fix(data: ProblemData, cols: Columns, deadline: float) -> ExactOutcome | None:
    """Optimal partition over ``cols`` by the LP, an upper bound and reduced-cost fixing.

    Only for unlimited sorties (no limit rows) with every delivery in some column; None if
    the LP does not converge or no plan is found before ``deadline``.
    """
    n = data.num_deliveries
    lp = _lp_by_pricing(data, cols, deadline)
    if lp is None:
        return None
    pi, rounds, master_cols = lp
    lb, rc = lagrangian_bound(cols, pi, n)
    ub_cols = _upper_bound(data, cols, rc, master_cols, deadline)
    if ub_cols is None:
        return None
    ub = float(sum(cols.costs[c] for c in ub_cols))

    keep = fixed_columns(cols, pi, n, ub)
    detail = (
        f"LP by pricing all {cols.masks.size} feasible sorties ({rounds} rounds, bound "
        f"{lb:.6g}), upper bound {ub:.6g}, reduced-cost fixing keeps {keep.size}"
    )
    best_cols, best, bound, proven = ub_cols, ub, lb, False
    remaining = deadline - time.perf_counter()
    if keep.size <= FIXED_MAX_COLUMNS and remaining > 0.05:
        where = {int(c): k for k, c in enumerate(keep)}
        columns = [(int(cols.types[c]), cols.orders[c], float(cols.costs[c])) for c in keep]
        _, out = partition_pool(data, columns, remaining, [where[c] for c in ub_cols])
        if out is not None:
            if out.objective <= best:
                best_cols, best = [int(keep[c]) for c in out.chosen], out.objective
            proven = out.optimal
            if out.bound is not None:
                bound = max(lb, min(ub, out.bound))
            detail += "; HiGHS set partitioning over them"
            if not proven:
                detail += ", time limit reached before the proof"
    else:
        detail += ", too many to prove in time"
    sorties = tuple(
        sorted((Sortie(int(cols.types[c]), cols.orders[c]) for c in best_cols),
               key=lambda s: s.stops)
    )
    return ExactOutcome(sorties, best, proven, best if proven else min(bound, best), detail)


def _lp_by_pricing(data: ProblemData, cols: Columns, deadline: float):
    """The LP over every column by pricing them into a master: (duals, rounds, the master's
    column indices), or None when it does not converge before ``deadline``."""
    n = data.num_deliveries
    scale = float(np.median(cols.costs))
    master = Partition(data, scale, allow_unserved=False)
    in_master = np.zeros(cols.masks.size, dtype=bool)
    master_cols: list[int] = []  # column index of each master column, in master order

    def add(idx: np.ndarray) -> None:
        for c in idx:
            k = master.add(int(cols.types[c]), cols.orders[c], float(cols.costs[c]))
            # x ≤ 1 is implied by the rows; as a bound it would hold its own duals, and the
            # row duals alone would no longer price the LP.
            master.h.changeColBounds(master.num_slack + k, 0.0, highspy.kHighsInf)
            master_cols.append(int(c))
        in_master[idx] = True

    # Start from the cheapest column covering each delivery alone: always feasible.
    bits = np.left_shift(np.int64(1), np.arange(n, dtype=np.int64))
    start = []
    for b in bits:
        alone = np.flatnonzero(cols.masks == b)
        if alone.size == 0:
            return None
        start.append(int(alone[np.argmin(cols.costs[alone])]))
    add(np.array(start))
    tol = 1e-9 * scale
    rounds = 0
    while True:
        remaining = deadline - time.perf_counter()
        if remaining <= 0.05:
            return None
        lp = master.solve_lp(remaining)
        if lp is None:
            return None
        rounds += 1
        pi = lp[1]
        rc = reduced_costs(cols, pi)
        neg = np.flatnonzero((rc < -tol) & ~in_master)
        if neg.size == 0:
            return pi, rounds, master_cols
        k = min(neg.size, ADD_PER_DELIVERY * n)
        add(neg[np.argpartition(rc[neg], k - 1)[:k]])


def _upper_bound(data: ProblemData, cols: Columns, rc: np.ndarray, master_cols: list[int],
                 deadline: float) -> list[int] | None:
    """A plan's column indices from the master's columns and the next ones by reduced cost:
    a near-optimal plan keeps the fixing tight (the master alone gives a weak one)."""
    n = data.num_deliveries
    remaining = deadline - time.perf_counter()
    if remaining <= 0.05:
        return None
    k = min(rc.size, UB_COLUMNS_PER_DELIVERY * n)
    near = np.union1d(np.argpartition(rc, k - 1)[:k], master_cols)
    _, ub_out = partition_pool(
        data,
        [(int(cols.types[c]), cols.orders[c], float(cols.costs[c])) for c in near],
        min(remaining, max(0.5, 0.2 * remaining)),
    )
    if ub_out is None:
        return None
    return [int(near[c]) for c in ub_out.chosen]

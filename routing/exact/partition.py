"""Set partitioning over a sortie pool with HiGHS: the best combination, its LP and duals.

    min Σ_s c_s x_s   s.t.  Σ_{s ∋ i} x_s = 1  (each delivery once),
                            Σ_{s of type t} x_s ≤ count_t · max_sorties_t,   x ∈ {0, 1}.

With sortie limits a delivery may be left out at a penalty above any plan's cost (a slack
column per delivery), so the model always has a solution and serves as many as it can.
The same model, relaxed, is the master problem of column generation (``routing.bounds.colgen``):
its row duals price new sorties. Costs are divided by one scale factor so HiGHS sees
numbers near 1; objective and bound are scaled back.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from routing.model.problem_data import ProblemData

_BANNER_DONE = False
# HiGHS's own default for mip_max_nodes (no limit).
_UNLIMITED_NODES = 2**31 - 1


def _highs():
    """A silent HiGHS instance (the first one of a process prints a banner on fd 1)."""
    global _BANNER_DONE
    import highspy

    if not _BANNER_DONE:
        import os
        import sys

        sys.stdout.flush()
        saved = os.dup(1)
        try:
            with open(os.devnull, "w") as null:
                os.dup2(null.fileno(), 1)
                h = highspy.Highs()
        finally:
            os.dup2(saved, 1)
            os.close(saved)
        _BANNER_DONE = True
    else:
        h = highspy.Highs()
    h.setOptionValue("output_flag", False)
    return h


@dataclass(frozen=True)
class PartitionOutcome:
    """Chosen column indices, objective, a proven bound, and whether it is optimal."""

    chosen: tuple[int, ...]
    objective: float
    bound: float | None
    optimal: bool
    unserved: tuple[int, ...]
    status: str


class Partition:
    """An incremental set-partitioning model of ``data`` (columns added as they come).

    Parameters
    ----------
    data
        The problem; row i-1 is delivery i.
    scale_j
        Typical sortie cost; costs are divided by it.
    """

    def __init__(self, data: ProblemData, scale_j: float, allow_unserved: bool | None = None):
        import highspy

        self._hs = highspy
        self.data = data
        self.n = data.num_deliveries
        self.scale = float(scale_j) if scale_j > 0 else 1.0
        h = _highs()
        h.setOptionValue("threads", 1)
        h.setOptionValue("random_seed", 0)
        self.h = h
        self.types: list[int] = []
        self.stops: list[tuple[int, ...]] = []
        self.costs: list[float] = []
        inf = highspy.kHighsInf
        lower = np.ones(self.n)
        upper = np.ones(self.n)
        h.addRows(self.n, lower, upper, 0, np.zeros(1, np.int32), np.zeros(0, np.int32),
                  np.zeros(0))
        self.limit_row: dict[int, int] = {}
        for t, vt in enumerate(data.vehicle_types):
            lim = vt.sortie_limit
            if lim is not None and lim < self.n:
                self.limit_row[t] = self.n + len(self.limit_row)
                h.addRow(-inf, float(lim), 0, np.zeros(0, np.int32), np.zeros(0))
        if allow_unserved is None:
            allow_unserved = bool(self.limit_row)
        self.num_slack = 0
        if allow_unserved:
            self.penalty = 1e3 * self.n + 1e3  # scaled: far above any plan's cost
            for i in range(self.n):
                h.addCol(self.penalty, 0.0, 1.0, 1, np.array([i], np.int32), np.ones(1))
            self.num_slack = self.n

    def add(self, t: int, stops: tuple[int, ...], cost: float, coef=None) -> int:
        """Add a column (delivery indices 1..n); ``coef`` overrides the 0/1 row counts."""
        rows = np.array(sorted({i - 1 for i in stops}), dtype=np.int32)
        vals = np.ones(rows.size) if coef is None else np.asarray(coef, dtype=float)
        if t in self.limit_row:
            rows = np.append(rows, np.int32(self.limit_row[t]))
            vals = np.append(vals, 1.0)
        self.h.addCol(cost / self.scale, 0.0, 1.0, rows.size, rows, vals)
        self.types.append(t)
        self.stops.append(tuple(stops))
        self.costs.append(float(cost))
        return len(self.costs) - 1

    def solve_lp(self, time_limit_s: float) -> tuple[float, np.ndarray, np.ndarray] | None:
        """LP relaxation: (value in J/m, delivery duals, limit-row duals) or None."""
        self._integrality(False)
        self.h.setOptionValue("time_limit", max(0.01, float(time_limit_s)))
        self.h.run()
        if self.h.getModelStatus() != self._hs.HighsModelStatus.kOptimal:
            return None
        sol = self.h.getSolution()
        dual = np.asarray(sol.row_dual, dtype=float) * self.scale
        value = self.h.getInfo().objective_function_value * self.scale
        return value, dual[: self.n], dual[self.n :]

    def lp_values(self) -> np.ndarray:
        """Primal values of the sortie columns in the last LP."""
        x = np.asarray(self.h.getSolution().col_value, dtype=float)
        return x[self.num_slack :]

    def solve_mip(
        self, time_limit_s: float, start: list[int] | None = None, rel_gap: float = 1e-9,
        max_nodes: int | None = None,
    ) -> PartitionOutcome | None:
        """Best 0/1 combination within ``time_limit_s``; ``start``: column indices to try;
        ``max_nodes``: a branch-and-bound node limit (a work limit, the same under any
        load; None: unlimited)."""
        hs = self._hs
        self._integrality(True)
        h = self.h
        h.setOptionValue("time_limit", max(0.05, float(time_limit_s)))
        h.setOptionValue("mip_max_nodes", int(max_nodes) if max_nodes is not None
                         else _UNLIMITED_NODES)
        h.setOptionValue("mip_rel_gap", rel_gap)
        h.setOptionValue("mip_abs_gap", 1e-9)
        if start is not None:
            x = np.zeros(self.num_slack + len(self.costs))
            x[[self.num_slack + c for c in start]] = 1.0
            covered = np.zeros(self.n, dtype=bool)
            for c in start:
                covered[[i - 1 for i in self.stops[c]]] = True
            if self.num_slack:
                x[: self.num_slack] = (~covered).astype(float)
            sol = hs.HighsSolution()
            sol.col_value = x.tolist()
            sol.value_valid = True
            h.setSolution(sol)
        h.run()
        status = h.getModelStatus()
        info = h.getInfo()
        if info.primal_solution_status != 2:  # 2: feasible point available
            return None
        x = np.asarray(h.getSolution().col_value, dtype=float)
        chosen = tuple(int(c) for c in np.flatnonzero(x[self.num_slack :] > 0.5))
        unserved = tuple(int(i) + 1 for i in np.flatnonzero(x[: self.num_slack] > 0.5))
        obj = float(sum(self.costs[c] for c in chosen))
        bound = info.mip_dual_bound * self.scale
        if unserved:
            bound = None  # the bound then mixes penalties and energy
        elif not math.isfinite(bound):
            bound = None
        optimal = status == hs.HighsModelStatus.kOptimal
        label = "optimal" if optimal else str(status).split(".")[-1]
        return PartitionOutcome(chosen, obj, bound, optimal, unserved, label)

    def _integrality(self, integer: bool) -> None:
        hs = self._hs
        num = self.num_slack + len(self.costs)
        if num == 0:
            return
        kind = hs.HighsVarType.kInteger if integer else hs.HighsVarType.kContinuous
        idx = np.arange(num, dtype=np.int32)
        self.h.changeColsIntegrality(num, idx, np.array([kind] * num))


def partition_pool(
    data: ProblemData, columns, time_limit_s: float, start: list[int] | None = None,
    rel_gap: float = 1e-9, max_nodes: int | None = None,
) -> tuple[Partition, PartitionOutcome | None]:
    """Solve set partitioning over ``columns`` ((type, order, cost) triples); the limits
    are :meth:`Partition.solve_mip`'s."""
    scale = float(np.median([c for _, _, c in columns])) if columns else 1.0
    part = Partition(data, scale)
    for t, order, c in columns:
        part.add(t, order, c)
    return part, part.solve_mip(time_limit_s, start, rel_gap, max_nodes)

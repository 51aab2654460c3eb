"""Exact multi-trip schedules by CP-SAT: sorties as columns, drones as no-overlap machines.

Every flyable sortie (set × Pareto-best order, ``routing.time.timed.sortie_options``) is a
column with its energy and its feasible take-off interval ``[release_s, latest_start_s]``
(``routing.time.schedule.SortieProfile``; a sortie's energy does not depend on when in that
interval it flies, since avoidable waits move to the ground). OR-Tools' CP-SAT chooses the
columns and assigns them to drones:

* one optional interval per (column, drone of its type), present when the drone flies it,
  of length ``duration_s + battery_swap_s`` (the swap follows each sortie; the last one's
  runs past the shift harmlessly), start within the take-off interval and no later than
  ``shift_s − duration_s``;
* no overlap of one drone's intervals; at most ``max_sorties`` per drone;
* the drones of a type are alike, so drone k flies only sorties whose lowest delivery
  (bit) is at least k (drones numbered by the first delivery they fly);
* each delivery flown exactly once, or left unserved at a penalty that makes serving one
  more delivery of a higher priority worth more than anything below it (the lexicographic
  rule of the labelling: most deliveries of the highest priority first, then least energy).

Times are integers of :data:`TICK_S` seconds and energies of :data:`ENERGY_TICK_J` joules,
each rounded the relaxing way (release and costs down, latest take-off and shift up,
durations and swaps down), so CP-SAT's bound bounds the true problem; the chosen sorties
are then put in time by ``build_schedule`` in the order CP-SAT flies them, which checks the
true times. With every column enumerated, status OPTIMAL is a proof (to ``ENERGY_TICK_J``
per sortie); otherwise its best bound certifies the gap.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

from ortools.sat.python import cp_model

from routing.model.problem_data import ProblemData
from routing.model.result import Sortie
from routing.time.schedule import SortieProfile, shift_of

# Time resolution of the model (s) and energy resolution (J).
TICK_S = 1e-6
ENERGY_TICK_J = 1e-3
# Take-off times beyond this (s) are cut to it (an unbounded window stays an integer).
MAX_TIME_S = 1e8
# More columns × drones than this and the model is not built (memory, time).
MAX_LITERALS = 400_000


@dataclass(frozen=True)
class CpOutcome:
    """CP-SAT's plan: sorties and drones in flying order, whether proven, and its bound."""

    sorties: list[Sortie]
    drones: list[int]
    proven: bool
    bound: float
    served: int
    literals: int
    detail: str


def _floor(x: float, tick: float) -> int:
    return math.floor(x / tick + 1e-9)


def _ceil(x: float, tick: float) -> int:
    return math.ceil(x / tick - 1e-9)


def cp_schedule(
    data: ProblemData,
    keep: list[int],
    options: dict[int, dict[int, list[tuple[float, SortieProfile]]]],
    deadline: float,
    workers: int = 1,
    seed: int = 0,
) -> CpOutcome | None:
    """The best sorties and drones by CP-SAT, or None when the model is too large or no
    solution is found by ``deadline`` (``time.perf_counter()``).

    Parameters
    ----------
    data, keep
        The problem and the deliveries to plan (bit b of an option's mask is ``keep[b]``).
    options
        Per vehicle type, ``sortie_options``'s Pareto-best orders of every flyable set.
    deadline
        When CP-SAT must stop.
    workers, seed
        CP-SAT's search workers and random seed (one worker: deterministic for a seed).
    """
    n = len(keep)
    # (type, mask, objective, profile) of every sortie.
    cols = [(t, mask, obj, p) for t, opts in options.items()
            for mask, orders in opts.items() for obj, p in orders]
    literals = sum(data.vehicle_types[t].count for t, *_ in cols)
    if not cols or literals > MAX_LITERALS:
        return None
    costs = [_floor(obj, ENERGY_TICK_J) for _, _, obj, _ in cols]
    m = cp_model.CpModel()
    cover, used = _drones(m, data, cols, n)
    pen = _penalties(data, keep, costs)
    out_vars = []
    for b in range(n):
        u = m.new_bool_var(f"u{b}")
        m.add_exactly_one([*cover[b], u])
        out_vars.append((u, pen[int(data.priority[keep[b]])]))
    m.minimize(
        sum(costs[c] * lit for c in range(len(cols)) for _, lit, _ in used[c])
        + sum(w * u for u, w in out_vars)
    )
    solver = cp_model.CpSolver()
    left = deadline - time.perf_counter()
    if left <= 0.05:
        return None
    solver.parameters.max_time_in_seconds = left
    solver.parameters.num_search_workers = workers
    solver.parameters.random_seed = seed
    # The set-partitioning rows are what bounds the energy: keep their LP in the search.
    solver.parameters.linearization_level = 2
    status = solver.solve(m)
    if status not in (cp_model.OPTIMAL, cp_model.FEASIBLE):
        return None
    flown = []  # (type, drone, start, sortie)
    for c, (t, _, _, p) in enumerate(cols):
        for k, lit, start in used[c]:
            if solver.value(lit):
                flown.append((t, k, solver.value(start), Sortie(t, p.stops)))
    flown.sort(key=lambda f: (f[0], f[1], f[2]))
    served = sum(len(s.stops) for *_, s in flown)
    # CP-SAT's bound is below every solution's objective, penalties included: with a plan
    # serving everything it bounds the energy of every plan that does.
    bound = solver.best_objective_bound * ENERGY_TICK_J if served == n else 0.0
    detail = (
        f"CP-SAT over {len(cols)} sorties (Pareto-best orders of every flyable set) on "
        f"{literals} optional drone intervals: {solver.status_name(status).lower()} in "
        f"{solver.wall_time:.2f} s"
    )
    return CpOutcome([f[3] for f in flown], [f[1] for f in flown], status == cp_model.OPTIMAL,
                     max(0.0, bound), served, literals, detail)


def _penalties(data: ProblemData, keep: list[int], costs: list[int]) -> dict[int, int]:
    """Penalty of leaving a delivery of each priority out: more than every energy and
    every penalty below it together (the lexicographic rule)."""
    weight, pen = sum(max(c, 0) for c in costs) + 1, {}
    for p in sorted({int(data.priority[i]) for i in keep}):
        pen[p] = weight
        weight *= len(keep) + 1
    return pen


def _drones(m: cp_model.CpModel, data: ProblemData, cols, n: int):
    """Each drone's optional intervals, no-overlap and sortie limit: (literals covering
    each delivery bit, per column its (drone, literal, start))."""
    cover: list[list] = [[] for _ in range(n)]
    used: list[list] = [[] for _ in cols]
    for t, vt in enumerate(data.vehicle_types):
        shift = shift_of(vt)
        swap = _floor(float(vt.battery_swap_s), TICK_S)
        mine = [c for c, col in enumerate(cols) if col[0] == t]
        for k in range(min(vt.count, n)):
            intervals, lits = [], []
            for c in mine:
                _, mask, _, p = cols[c]
                # The type's drones are alike: number them by the first delivery (bit) each
                # flies, so drone k flies no delivery below bit k (symmetry breaking).
                if (mask & -mask).bit_length() - 1 < k:
                    continue
                lo = _floor(p.release_s, TICK_S)
                hi = _ceil(min(p.latest_start_s, shift - p.duration_s, MAX_TIME_S), TICK_S)
                if hi < lo:
                    continue
                lit = m.new_bool_var(f"x{c}_{k}")
                start = m.new_int_var(lo, hi, f"s{c}_{k}")
                intervals.append(m.new_optional_fixed_size_interval_var(
                    start, _floor(p.duration_s, TICK_S) + swap, lit, f"i{c}_{k}"))
                used[c].append((k, lit, start))
                lits.append(lit)
                for b in range(n):
                    if mask >> b & 1:
                        cover[b].append(lit)
            m.add_no_overlap(intervals)
            if vt.max_sorties is not None:
                m.add(sum(lits) <= int(vt.max_sorties))
    return cover, used


__all__ = ["CpOutcome", "cp_schedule"]

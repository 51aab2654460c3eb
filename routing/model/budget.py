"""The one time budget of a request: its absolute deadline and every share of it.

A plan's wall-clock limit is divided among the service (the main solve, the baseline
solve, the report) and the solvers (enumeration, proof, search, bound, sectors, the timed
planner's stages). Every fraction is named here, in :data:`SHARES`, so the division can be
read and changed in one place::

    budget = Budget.start(time_limit_s)     # the clock starts now
    budget.deadline                         # time.perf_counter() value it ends at
    budget.until("auto_enumerate")          # absolute end of a share, from the start
    budget.share("search_before_bound")     # seconds of a share
    budget.remaining_s(), budget.expired()

A deterministic budget (``solver.deterministic``) sizes what sets the work (rounds,
iterations, node limits) for ``DETERMINISTIC_WORK_SHARE × limit_s`` (:meth:`Budget.work_s`),
so that the work ends well inside the limit even on a fraction of a core, and keeps its
wall-clock deadline at the limit itself, a hard cap: the work limits end its phases, the
same whatever the load, and when the cap ends a search first (the clock came within
:data:`CUT_MARGIN_S` of the deadline, see :meth:`Budget.cut`) ``stop_reason`` says "time
limit" and the answer says the plan was not deterministic after all.

A request that arrived in another process (the API's edge, then a worker) hands its arrival
over as a ``time.monotonic()`` value, which on Linux is one clock for every process of the
host; :func:`perf_start` turns it into this process's ``time.perf_counter()`` start.

Phases ask for their share of the *remaining* wall adapted to the CPU the process actually
gets (:meth:`Budget.cpu_fraction`: process CPU time over wall time since the budget was
made, read through an injectable CPU reader): :meth:`Budget.optional` shrinks an
optional phase (a bound, an extra round) in proportion and skips it on a starved process
(below :data:`STARVED_CPU`), and :meth:`Budget.essential_end` gives the phase that makes the
incumbent more of what is left. A deterministic budget never adapts (its plan must not
depend on the load), nor does one without :data:`CPU_OBSERVE_MIN_S` of evidence yet.

The service's job machinery (process kill after ``limit + grace + KILL_SLACK_SHARE·limit``)
reads :func:`kill_after_s`.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

SHARES: dict[str, float] = {
    # routing.untimed, method "auto": every feasible sortie must enumerate within this
    # share, and the proof must end by the next, so the heuristic keeps the rest.
    "auto_enumerate": 0.25,
    "auto_prove": 0.5,
    # The pool search's share when a column-generation bound follows it (the rest is the
    # bound's and the re-partition's: far from convergence its Lagrangian is weak).
    "search_before_bound": 0.7,
    # Above DECOMPOSE_MIN deliveries: kept back from the sectors for the plan's check
    # (besides SECTOR_CHECK_S).
    "sectors_check": 0.05,
    # routing.search.pool_search: the greedy construction's share, and the share its
    # deterministic rounds are planned to fill (unloaded; the rest is slack for a loaded
    # machine and the plan's check): it sets the work limit, not a deadline.
    "greedy": 0.05,
    # ... and, when a round is long against the limit, the early PyVRP incumbent's.
    "early_incumbent": 0.05,
    "search_rounds": 0.8,
    # routing.search.lead: the lead PyVRP run on the reference's own model (peer-E's for
    # energy, PyVRP alone's for distance), one uninterrupted solve first; the rounds get
    # the rest. Distance rounds are PyVRP segments themselves, so theirs is the larger.
    # Energy: most of the search, the rounds in its last part. At 0.25, peer-E (all of
    # the wall on one PyVRP run) won at equal wall time: the restarted segments and the
    # unions did not pay back the lead's lost iterations (smoke runs, loaded 2-core
    # machine, uniform 250 deliveries 10 s: 1.010 × peer-E at 0.25, 1.007 at 0.6).
    "search_lead": 0.6,
    "search_lead_distance": 0.8,
    # routing.bounds.sector: the largest share of the budget the bound may take from the
    # plan's sector searches: at 1,000 deliveries 30 s or more (10 s plans keep the whole
    # budget). At 30 s the plan pays for it: 336.1 → 338.4 MJ on seed 0 (+0.7 %),
    # 322.4-322.9 → 322.5 MJ on seed 1.
    "sector_bound_max": 0.45,
    # routing.untimed: above DECOMPOSE_MIN deliveries the capacity bound (O(n²) shortest
    # paths and spanning tree) runs only when its estimate fits in this share of the limit.
    "capacity_bound_max": 0.2,
    # routing.time.timed: the exact labelling may take this share (the heuristic keeps
    # the rest should it run out); the heuristic gives the untimed search this share of
    # what is left (the rest to the repair and the local search), less above
    # TIMED_LARGE deliveries.
    "timed_exact": 2 / 3,
    # routing.time.timed, method "exact" above EXACT_MAX deliveries: the sortie enumeration
    # CP-SAT's columns come from must end by the first share, CP-SAT by the second (the
    # heuristic runs in the rest if it stops before its proof).
    "timed_enumerate": 0.4,
    "timed_cp": 0.85,
    # The same when auto tries CP-SAT first (the heuristic keeps the rest).
    "auto_timed_enumerate": 0.2,
    "auto_timed_cp": 0.5,
    "timed_untimed": 0.5,
    "timed_untimed_large": 0.3,
    # routing.time.bound: kept back from the timed heuristic for the untimed bound of the
    # deliveries its plan serves (up to UNTIMED_SOLVE_MAX of them).
    "timed_bound": 0.15,
    # app.services.plan: the main solve's share when a baseline solve follows.
    "plan_main": 0.75,
    # At most this share is kept back from the solves for pricing and reporting a plan.
    "report_max": 0.2,
}
# Seconds kept back from the sectors' deadline for the plan's check (with "sectors_check").
SECTOR_CHECK_S = 0.3
# Above this many deliveries the timed heuristic's untimed search gets the smaller share.
TIMED_LARGE = 300
# The report's reserve: a base plus a per-delivery part (measured: ~1 s for 1,000
# deliveries on the 2-core development machine), at most SHARES["report_max"].
REPORT_BASE_S = 0.05
REPORT_PER_DELIVERY_S = 1e-3
# A deterministic run's work limits are sized for this share of its limit (measured on an
# idle core), so they end within the limit with as little as a quarter of a core; the wall
# clock at the limit itself is the hard cap (module docstring).
DETERMINISTIC_WORK_SHARE = 0.25
# A deterministic phase that ends this close to its deadline may have been cut by the clock
# (every clock-bounded step of a deterministic run stops at least this close to it).
CUT_MARGIN_S = 0.1
# Below this share of a core (process CPU over wall since the budget was made) the process is
# starved: optional phases are skipped (Budget.optional).
STARVED_CPU = 0.35
# Before this much wall time has passed the CPU share is not judged (too little evidence).
CPU_OBSERVE_MIN_S = 0.2
# A job's process is killed this share of its limit after limit + grace.
KILL_SLACK_SHARE = 0.1


def process_cpu_s() -> float:
    """The process's CPU seconds (every thread), the default CPU reader."""
    return time.process_time()


@dataclass(frozen=True)
class CpuMark:
    """Where a budget observes the CPU from: wall (``time.perf_counter()``) and CPU seconds
    at the mark, and the CPU reader (injectable: tests give a fake one)."""

    wall: float
    cpu: float
    reader: Callable[[], float] = process_cpu_s

    @classmethod
    def now(cls, reader: Callable[[], float] | None = None) -> CpuMark:
        """A mark taken now, with ``reader`` (default the process's CPU time)."""
        read = process_cpu_s if reader is None else reader
        return cls(time.perf_counter(), float(read()), read)


@dataclass(frozen=True)
class Budget:
    """A wall-clock budget of ``limit_s`` seconds from ``t0`` (``time.perf_counter()``),
    ending at ``end`` instead if that is earlier (a part of a larger budget)."""

    limit_s: float
    t0: float
    deterministic: bool = False
    end: float | None = None
    cpu_mark: CpuMark = field(default_factory=CpuMark.now, compare=False, repr=False)

    @classmethod
    def start(cls, time_limit_s: float, deterministic: bool = False) -> Budget:
        """A budget of ``time_limit_s`` seconds starting now (module docstring for
        ``deterministic``)."""
        return cls(float(time_limit_s), time.perf_counter(), bool(deterministic))

    @property
    def wall_s(self) -> float:
        """Seconds of wall clock the deadline allows: the limit, for every budget."""
        return self.limit_s

    def work_s(self, name: str | None = None) -> float:
        """Seconds the work limits of the whole limit (or of the named share) are sized
        for: all of it, or a deterministic run's ``DETERMINISTIC_WORK_SHARE`` of it."""
        whole = self.limit_s if name is None else self.share(name)
        return whole * (DETERMINISTIC_WORK_SHARE if self.deterministic else 1.0)

    def cut(self, deadline: float | None = None) -> bool:
        """Whether a phase ending now against ``deadline`` (default the budget's) may have
        been cut by the clock rather than ended by its work."""
        end = self.deadline if deadline is None else deadline
        return time.perf_counter() >= end - CUT_MARGIN_S

    @property
    def deadline(self) -> float:
        """The absolute end, a ``time.perf_counter()`` value."""
        own = self.t0 + self.wall_s
        return own if self.end is None else min(own, self.end)

    def share(self, name: str) -> float:
        """Seconds of the named share of the whole limit."""
        return SHARES[name] * self.limit_s

    def until(self, name: str) -> float:
        """Absolute end of the named share, counted from the start."""
        return self.t0 + SHARES[name] * self.wall_s

    def elapsed_s(self) -> float:
        """Seconds since the start."""
        return time.perf_counter() - self.t0

    def remaining_s(self) -> float:
        """Seconds left before the deadline (0 once it has passed)."""
        return max(0.0, self.deadline - time.perf_counter())

    def expired(self, margin_s: float = 0.0) -> bool:
        """Whether the deadline, less ``margin_s``, has passed."""
        return time.perf_counter() >= self.deadline - margin_s

    def shortened(self, limit_s: float) -> Budget:
        """The same start with another limit (e.g. less the report's reserve)."""
        return Budget(float(limit_s), self.t0, self.deterministic, self.end, self.cpu_mark)

    def part(self, limit_s: float, end: float | None = None) -> Budget:
        """A budget of ``limit_s`` seconds starting now, inside this one: it ends by this
        deadline (and ``end``, if given) whatever ``limit_s``, is deterministic like this
        one, sizes its work limits for ``limit_s`` and observes the CPU from this mark.

        A deterministic caller passes a ``limit_s`` computed from limits, not from the
        clock, so that the part's work is the same under any load.
        """
        cap = self.deadline if end is None else min(end, self.deadline)
        return Budget(float(limit_s), time.perf_counter(), self.deterministic, cap,
                      self.cpu_mark)

    def cpu_fraction(self) -> float:
        """Share of one core the process got since the mark (0-1), or 1.0 when that is not
        judged: a deterministic budget, or less than ``CPU_OBSERVE_MIN_S`` observed."""
        wall = time.perf_counter() - self.cpu_mark.wall
        if self.deterministic or wall < CPU_OBSERVE_MIN_S:
            return 1.0
        used = float(self.cpu_mark.reader()) - self.cpu_mark.cpu
        # Several threads (a solver's) can use more than a core: one core is all we ask.
        return min(1.0, max(0.0, used / wall))

    def optional(self, wanted_s: float) -> float:
        """Seconds an optional phase that wants ``wanted_s`` (on a full core) may take:
        scaled by the CPU share the process gets, none when it is starved (below
        ``STARVED_CPU``: the time goes to the search, whose plan is answered)."""
        c = self.cpu_fraction()
        return 0.0 if c < STARVED_CPU else wanted_s * c

    def essential_end(self, name: str) -> float:
        """Absolute end of the phase that makes the plan (the search before a bound):
        share ``f`` of the remaining wall on a full core, ``1 - (1 - f)·c`` of it on a
        share ``c`` of one, so a starved process spends its wall on reaching a plan."""
        if self.deterministic:
            return self.until(name)  # from the limit, not the clock: the same every run
        c = self.cpu_fraction()
        f = SHARES[name]
        return time.perf_counter() + self.remaining_s() * (1.0 - (1.0 - f) * c)

    def report_reserve_s(self, deliveries: int) -> float:
        """Seconds of this limit kept for pricing and reporting a plan of ``deliveries``:
        the idle core's estimate, stretched as :meth:`stretched`."""
        return min(
            SHARES["report_max"] * self.limit_s,
            self.stretched(REPORT_BASE_S + REPORT_PER_DELIVERY_S * deliveries),
        )

    def stretched(self, idle_s: float) -> float:
        """Seconds that work of ``idle_s`` on a full core takes at the CPU share the process
        gets (:meth:`cpu_fraction`, at least ``STARVED_CPU``): finishing work kept back
        from a search must fit on a loaded machine too, not only on an idle core."""
        return idle_s / max(self.cpu_fraction(), STARVED_CPU)


def perf_start(arrived_monotonic: float | None) -> float | None:
    """The ``time.perf_counter()`` value of an arrival given as a ``time.monotonic()`` value
    (taken in this process or another one of this host), or None without one.

    An arrival in the future (another host's clock) counts as now, so a budget never grows.
    """
    if arrived_monotonic is None:
        return None
    waited = max(0.0, time.monotonic() - float(arrived_monotonic))
    return time.perf_counter() - waited


def kill_after_s(limit_s: float, grace_s: float) -> float:
    """When a job's process is killed: its limit, the grace, and a share of the limit."""
    return limit_s + grace_s + KILL_SLACK_SHARE * limit_s

"""When each sortie flies and on which drone: ``build_schedule(data, sorties) -> Schedule``.

Every time comes from the routing cost model (``data.cost``): leg times from the ground speed
flown, descent, ``hover_s`` and climb at each drop-off, climb and descent at the depot. This
module adds only what happens between those pieces: waiting (hovering, priced at the cost
model's hover power) for a window's ``earliest_s``, the ground time ``battery_swap_s`` between
two sorties of one drone, and each drone's ``shift_s``.

Conventions (those of VROOM and Google's Route Optimization API): a time window bounds the
*start of the visit*, the moment the drone is over the drop-off after any wait; the descent,
``hover_s``, release and climb follow. Times are seconds from the plan's start; a drone's day
starts at 0.

A sortie with its stops in a fixed order is a job with three numbers (see
:class:`SortieProfile`): it may take off no earlier than is useful (``release_s``), no later
than its windows allow (``latest_start_s``), and it then takes ``duration_s``. Taking off at
the latest moment that does not delay the landing moves every avoidable wait to the ground,
where it costs nothing, so a sortie's energy (flight plus forced hovering) does not depend on
when it flies. Scheduling is therefore feasibility only: sorties are placed by priority and
then by latest take-off (earliest deadline first) on the drone of their type that can take
them earliest, in any idle gap of that drone's day. What cannot be placed is repaired (the
stops re-ordered, then its lowest-priority stop split off to fly alone) and, as a last resort,
listed as unserved with a reason in seconds.
"""

from __future__ import annotations

import bisect
import heapq
import math
from dataclasses import dataclass

import numpy as np

from routing.model.problem_data import ProblemData, route_length_m
from routing.model.result import Sortie
from routing.model.unserved import solo_battery_reason

# Slack for comparisons of computed times (s): sums of leg times round differently.
TIME_TOL_S = 1e-6


@dataclass(frozen=True, slots=True)
class SortieProfile:
    """One sortie in a fixed stop order, reduced to what scheduling needs.

    Parameters
    ----------
    vehicle_type, stops
        The sortie.
    arrive_offset_s, depart_offset_s
        Arrival over and departure from each stop, seconds after take-off, without waiting
        (from the cost model).
    end_offset_s
        Landing at the depot after take-off, without waiting.
    hover_w
        Hover power while waiting at each stop (W), for the payload still on board; 0 where
        the sortie never waits.
    earliest_s, latest_s
        Each stop's window on the visit start.
    flight_energy_j
        Energy of the sortie without waiting (cost model).
    window_ok
        Whether some take-off time meets every window of the sortie.
    release_s
        Earliest useful take-off: a drone ready earlier waits on the ground until then.
    latest_start_s
        Latest take-off that still meets every ``latest_s``.
    duration_s
        Take-off to landing when taking off at or after ``release_s`` (forced waits included).
    wait_s
        The waits (hovering) at each stop that no take-off time avoids.
    wait_energy_j
        Their energy.
    """

    vehicle_type: int
    stops: tuple[int, ...]
    arrive_offset_s: tuple[float, ...]
    depart_offset_s: tuple[float, ...]
    end_offset_s: float
    hover_w: tuple[float, ...]
    earliest_s: tuple[float, ...]
    latest_s: tuple[float, ...]
    flight_energy_j: float
    window_ok: bool
    release_s: float
    latest_start_s: float
    duration_s: float
    wait_s: tuple[float, ...]
    wait_energy_j: float

    @property
    def energy_j(self) -> float:
        """Battery energy of the sortie: flight plus forced hovering."""
        return self.flight_energy_j + self.wait_energy_j

    def takeoff_s(self, ready_s: float) -> float | None:
        """Best take-off for a drone ready at ``ready_s``, or None when it is too late."""
        t = max(ready_s, self.release_s)
        return t if t <= self.latest_start_s + TIME_TOL_S else None


def sortie_profile(data: ProblemData, vehicle_type: int, stops: tuple[int, ...]) -> SortieProfile:
    """Profile of depot → ``stops`` → depot flown by ``vehicle_type`` (see SortieProfile).

    The latest take-off comes from a backward pass over the latest visit starts (the
    latest start at a stop is its ``latest_s`` or what the next stop's latest start leaves,
    whichever is earlier); the earliest take-off that avoids every wait is
    ``max_k (earliest_k − arrival offset_k)``.
    """
    cost = data.cost
    stops = tuple(int(s) for s in stops)
    arrive, depart = cost.sortie_offsets_s(vehicle_type, list(stops))
    arrive = [float(a) for a in arrive]
    depart = [float(d) for d in depart]
    end = float(cost.sortie_time_s(vehicle_type, list(stops)))
    q = data.payloads_kg
    onboard = np.concatenate([np.cumsum(q[list(stops)][::-1])[::-1], [0.0]])
    energy = float(cost.sortie_energy_j(vehicle_type, list(stops)))
    e = [float(data.earliest_s[s]) for s in stops]
    lat = [float(data.latest_s[s]) for s in stops]
    m = len(stops)
    # Backward pass: latest visit start at each stop given the later stops.
    latest = [0.0] * m
    nxt = math.inf
    for k in range(m - 1, -1, -1):
        latest[k] = min(lat[k], nxt)
        if k:
            nxt = latest[k] - (arrive[k] - arrive[k - 1])
    window_ok = all(e[k] <= latest[k] + TIME_TOL_S for k in range(m)) if m else True
    latest_start = latest[0] - arrive[0] if m else math.inf
    no_wait_start = max([0.0, *(e[k] - arrive[k] for k in range(m))])
    release = max(0.0, min(no_wait_start, latest_start))
    waits, wait_energy = [0.0] * m, 0.0
    duration = end
    if window_ok and m:
        # Waits left at the best take-off (none unless no_wait_start > latest_start).
        t = clock = release + arrive[0]
        for k in range(m):
            if k:
                clock += arrive[k] - depart[k - 1]
            waits[k] = _wait_s(e[k] - clock)
            clock += waits[k] + (depart[k] - arrive[k])
        duration = clock + (end - depart[-1]) - (t - arrive[0])
    # Hover power only where the sortie waits: the paper's mode without a drone has none.
    hover = tuple(
        float(cost.hover_power_w(vehicle_type, float(onboard[k]))) if w > 0 else 0.0
        for k, w in enumerate(waits)
    )
    wait_energy = float(sum(w * p for w, p in zip(waits, hover, strict=True)))
    return SortieProfile(
        vehicle_type=vehicle_type,
        stops=stops,
        arrive_offset_s=tuple(arrive),
        depart_offset_s=tuple(depart),
        end_offset_s=end,
        hover_w=hover,
        earliest_s=tuple(e),
        latest_s=tuple(lat),
        flight_energy_j=energy,
        window_ok=window_ok,
        release_s=release,
        latest_start_s=latest_start,
        duration_s=duration,
        wait_s=tuple(waits),
        wait_energy_j=wait_energy,
    )


def _wait_s(early_s: float) -> float:
    # Sums of leg times round differently; a wait below a nanosecond is no wait.
    return early_s if early_s > 1e-9 else 0.0


def profile_fits(data: ProblemData, p: SortieProfile) -> bool:
    """Whether the sortie can fly at all: windows, battery with its waits, and the shift."""
    vt = data.vehicle_types[p.vehicle_type]
    if not (p.window_ok and data.cost.within_battery(p.vehicle_type, p.energy_j)):
        return False
    t = p.takeoff_s(0.0)
    return t is not None and t + p.duration_s <= shift_of(vt) + TIME_TOL_S


def shift_of(vt) -> float:
    """A drone's shift end (s); unlimited is +inf (internal only, never in output)."""
    return math.inf if vt.shift_s is None else float(vt.shift_s)


@dataclass(frozen=True, slots=True)
class TimedStop:
    """A drop-off in time (s from the plan's start)."""

    delivery: int
    arrive_s: float
    wait_s: float
    depart_s: float


@dataclass(frozen=True, slots=True)
class TimedSortie:
    """A sortie with its drone and times.

    ``drone`` is the 0-based number of the drone within its type; ``vehicle`` is the
    label ``"<type name>#<drone>"``.
    """

    sortie: Sortie
    drone: int
    vehicle: str
    start_s: float
    end_s: float
    stops: tuple[TimedStop, ...]
    flight_energy_j: float
    wait_energy_j: float

    @property
    def energy_j(self) -> float:
        return self.flight_energy_j + self.wait_energy_j


@dataclass(frozen=True, slots=True)
class DroneDay:
    """One drone's sorties in order (indices into ``Schedule.sorties``)."""

    vehicle_type: int
    drone: int
    vehicle: str
    sorties: tuple[int, ...]
    start_s: float
    end_s: float
    flight_s: float


@dataclass(frozen=True)
class Schedule:
    """Sorties in time, each drone's day, and what did not fit.

    Parameters
    ----------
    sorties
        Timed sorties ordered by take-off (then drone label).
    drones
        Every drone that flies, with its sorties in order.
    unserved
        (delivery index, reason) for deliveries the schedule could not place.
    makespan_s
        Plan start until the last landing (0 without sorties).
    """

    sorties: tuple[TimedSortie, ...]
    drones: tuple[DroneDay, ...]
    unserved: tuple[tuple[int, str], ...]
    makespan_s: float

    @property
    def wait_energy_j(self) -> float:
        """Energy spent hovering for windows (J)."""
        return float(sum(s.wait_energy_j for s in self.sorties))

    @property
    def energy_j(self) -> float:
        """Flight plus waiting energy of every sortie (J)."""
        return float(sum(s.energy_j for s in self.sorties))


def label_offset(data: ProblemData, vehicle_type: int) -> int:
    """Drones of earlier types with the same name: their labels come first (unique ``#k``)."""
    name = data.vehicle_types[vehicle_type].name
    return sum(vt.count for vt in data.vehicle_types[:vehicle_type] if vt.name == name)


def vehicle_label(data: ProblemData, vehicle_type: int, drone: int) -> str:
    """``"<type name>#<k>"``: k the 0-based drone number within its type, counted on across
    fleet entries of the same name, so that every drone has its own label."""
    return f"{data.vehicle_types[vehicle_type].name}#{label_offset(data, vehicle_type) + drone}"


def times_at(p: SortieProfile, takeoff_s: float) -> tuple[tuple[TimedStop, ...], float, float]:
    """Stops, landing time and waiting energy of ``p`` taking off at ``takeoff_s``."""
    stops = []
    clock = takeoff_s
    wait_energy = 0.0
    prev_depart_off = 0.0
    for k, s in enumerate(p.stops):
        lead = p.arrive_offset_s[k] - prev_depart_off
        clock += lead
        arrive = clock
        wait = _wait_s(p.earliest_s[k] - arrive)
        clock = arrive + wait + (p.depart_offset_s[k] - p.arrive_offset_s[k])
        stops.append(TimedStop(s, arrive, wait, clock))
        wait_energy += wait * p.hover_w[k]
        prev_depart_off = p.depart_offset_s[k]
    end = clock + (p.end_offset_s - prev_depart_off)
    return tuple(stops), end, wait_energy




@dataclass
class _Drone:
    """A drone's day while it is being built: (take-off, landing, job) sorted by take-off."""

    vehicle_type: int
    drone: int
    swap_s: float
    shift_s: float
    booked: list[tuple[float, float, int]]
    max_sorties: int | None = None
    _gap: tuple[int, float] | None = None  # (bookings, widest gap) when last measured

    def slot(self, p: SortieProfile) -> float | None:
        """Earliest take-off for ``p`` in an idle gap of this day, or None."""
        if self.max_sorties is not None and len(self.booked) >= self.max_sorties:
            return None
        # Skip the gaps that cannot hold it without walking the day (days of many
        # sorties): those that close before even the earliest useful flight could end
        # (bisection on the take-offs), and, once past the day's start, every gap when
        # none between two sorties is as wide as the flight with a swap on each side. The
        # bookings are disjoint, so later gaps only give later take-offs: the first gap
        # that fits is the one the walk over every gap would find.
        booked = self.booked
        narrow = self.widest_gap_s() < p.duration_s + 2.0 * self.swap_s - TIME_TOL_S
        k = bisect.bisect_left(booked, p.release_s + p.duration_s + self.swap_s - TIME_TOL_S,
                               key=lambda b: b[0])
        if k and narrow:
            k = len(booked)
        while True:
            ready = 0.0 if k == 0 else booked[k - 1][1] + self.swap_s
            t = p.takeoff_s(ready)
            if t is None:
                return None  # later gaps are only later
            end = t + p.duration_s
            if end > self.shift_s + TIME_TOL_S:
                return None
            if k == len(booked) or end + self.swap_s <= booked[k][0] + TIME_TOL_S:
                return t
            k = len(booked) if narrow else k + 1

    def widest_gap_s(self) -> float:
        """Longest idle time between two booked sorties (s; -inf with fewer than two),
        recomputed whenever the bookings change in number."""
        if self._gap is None or self._gap[0] != len(self.booked):
            b = self.booked
            self._gap = (len(b), max((b[k][0] - b[k - 1][1] for k in range(1, len(b))),
                                     default=-math.inf))
        return self._gap[1]

    def book(self, takeoff_s: float, p: SortieProfile, job: int) -> None:
        self.booked.append((takeoff_s, takeoff_s + p.duration_s, job))
        self.booked.sort()


def _priority(data: ProblemData, stops) -> int:
    return max((int(data.priority[s]) for s in stops), default=0)


def window_orders(data: ProblemData, stops: tuple[int, ...]) -> list[tuple[int, ...]]:
    """The given order, then the stops by earliest and by latest window (repair candidates,
    and the window-aware construction's orders)."""
    out = [stops]
    for key in (lambda s: (data.earliest_s[s], data.latest_s[s], s),
                lambda s: (data.latest_s[s], data.earliest_s[s], s)):
        alt = tuple(sorted(stops, key=key))
        if alt not in out:
            out.append(alt)
    return out


def build_schedule(
    data: ProblemData,
    sorties: tuple[Sortie, ...] | list[Sortie],
    drones: list[int] | None = None,
    repair: bool = True,
    profiles: dict | None = None,
) -> Schedule:
    """Assign ``sorties`` to the drones of their types and put them in time.

    Parameters
    ----------
    data
        The problem (windows, hover, swap and shift times, priorities; times from
        ``data.cost``).
    sorties
        The flights, each with its type and stop order.
    drones
        Optional drone number (0-based, within its type) for each sortie, None for a free
        one: the pinned sorties are then flown in the given order on those drones, each as
        early as useful (the exact method's schedule). One that does not fit there is
        placed like any other with ``repair``; without (checking a given plan) it is never
        moved: its deliveries are unserved, the reason naming its drone.
    repair
        Whether sorties that cannot fly as given may be repaired (below). Without repair
        (checking a given plan) such a sortie's deliveries are unserved, with the reason.
    profiles
        Optional memo of :func:`sortie_profile` by (type, stops), for callers that build
        many schedules of one problem (local search).

    Returns
    -------
    Schedule
        Deterministic for given inputs. Sorties that cannot be placed are first repaired
        (stops re-ordered by window, flown by another type that can carry them, or their
        lowest-priority stop split off to fly alone); deliveries still left over are in
        ``unserved`` with the limit they break, in seconds.
    """
    b = _Builder(data, repair, {} if profiles is None else profiles)
    # Every sortie's times and energy in vectorised passes, before the profiles read them
    # one by one (thousands of given sorties: one pass per type, not one per sortie).
    data.cost.prepare_sorties(
        (s.vehicle_type, tuple(s.stops)) for s in sorties
        if (s.vehicle_type, tuple(s.stops)) not in b.memo
    )
    if drones is not None:
        if len(drones) != len(sorties):
            raise ValueError("drones must give one drone number per sortie")
        for s, k in zip(sorties, drones, strict=True):
            if k is None:
                b.push(s.vehicle_type, tuple(s.stops))
            elif not b.book_on(s, k):
                if repair:
                    b.push(s.vehicle_type, tuple(s.stops))
                else:
                    why = _pinned_reason(data, s, k)
                    b.unserved.extend((i, why) for i in s.stops)
    else:
        for s in sorties:
            b.push(s.vehicle_type, tuple(s.stops))
    b.place_pending()
    return _assemble(data, b.profiles, b.days, b.unserved)


def _pinned_reason(data: ProblemData, s: Sortie, k: int) -> str:
    """Why a sortie pinned to drone ``k`` of its type cannot fly there as given."""
    return (
        f"its sortie is pinned to {vehicle_label(data, s.vehicle_type, k)}, where it overlaps "
        "that drone's earlier sorties in time: flown after them (with the battery swap) it "
        "misses a window or ends after the drone's shift, or the drone has flown "
        "max_sorties_per_drone already"
    )


class _Builder:
    """:func:`build_schedule`'s state: the drones' days, the placed profiles, the work list."""

    def __init__(self, data: ProblemData, repair: bool, memo: dict) -> None:
        self.data, self.repair, self.memo = data, repair, memo
        self.days = {
            (t, k): _Drone(t, k, float(vt.battery_swap_s), shift_of(vt), [], vt.max_sorties)
            for t, vt in enumerate(data.vehicle_types)
            for k in range(min(vt.count, max(1, data.num_deliveries)))
        }
        self.profiles: list[SortieProfile] = []
        self.unserved: list[tuple[int, str]] = []
        # Work list: (priority desc, latest take-off, release, stops) keeps it deterministic
        # and places what matters most first, so the lowest priorities are what is left over.
        self.pending: list[tuple[tuple, int, tuple[int, ...]]] = []

    def profile(self, t: int, stops: tuple[int, ...]) -> SortieProfile:
        key = (t, stops)
        if key not in self.memo:
            self.memo[key] = sortie_profile(self.data, t, stops)
        return self.memo[key]

    def place(self, p: SortieProfile, on: int | None = None) -> bool:
        """Book ``p`` at the earliest take-off on any drone of its type (or drone ``on``)."""
        days = self.days
        cands = [days[(p.vehicle_type, on)]] if on is not None else [
            d for d in days.values() if d.vehicle_type == p.vehicle_type
        ]
        best = None
        for d in cands:
            t = d.slot(p)
            if t is not None and (best is None or t < best[0] - TIME_TOL_S):
                best = (t, d)
        if best is None:
            return False
        self.profiles.append(p)
        best[1].book(best[0], p, len(self.profiles) - 1)
        return True

    def fits(self, p: SortieProfile) -> bool:
        return p.window_ok and self.data.cost.within_battery(p.vehicle_type, p.energy_j)

    def carriers(self, stops, first: int) -> list[int]:
        load = float(sum(self.data.payloads_kg[s] for s in stops))
        rest = [t for t, vt in enumerate(self.data.vehicle_types)
                if t != first and vt.carries(load)]
        return [first, *rest]

    def try_place(self, t: int, stops: tuple[int, ...]) -> bool:
        """Place the stops as one sortie: any repair order, then any type that carries them."""
        if not self.repair:
            p = self.profile(t, stops)
            return self.fits(p) and self.place(p)
        for tt in self.carriers(stops, t):
            options = [self.profile(tt, o) for o in window_orders(self.data, stops)]
            options = [p for p in options if self.fits(p)]
            options.sort(key=lambda p: (sortie_objective(self.data, p), p.stops))
            for p in options:
                if self.place(p):
                    return True
        return False

    def push(self, t: int, stops: tuple[int, ...]) -> None:
        p = self.profile(t, stops)
        key = (-_priority(self.data, stops), p.latest_start_s, p.release_s, t, stops)
        heapq.heappush(self.pending, (key, t, stops))

    def book_on(self, s: Sortie, k: int) -> bool:
        """Fly ``s`` next on drone ``k`` of its type, as early as useful, if it fits there."""
        data = self.data
        p = self.profile(s.vehicle_type, tuple(s.stops))
        ok = (
            0 <= k < data.vehicle_types[s.vehicle_type].count
            and (s.vehicle_type, k) in self.days
            and self.fits(p)
        )
        day = self.days.get((s.vehicle_type, k))
        if ok and day is not None and (
            day.max_sorties is None or len(day.booked) < day.max_sorties
        ):
            ready = (day.booked[-1][1] + day.swap_s) if day.booked else 0.0
            t = p.takeoff_s(ready)
            if t is not None and t + p.duration_s <= day.shift_s + TIME_TOL_S:
                self.profiles.append(p)
                day.book(t, p, len(self.profiles) - 1)
                return True
        return False

    def place_pending(self) -> None:
        """Place the work list; repair or report what does not fit."""
        data, pending = self.data, self.pending
        while pending:
            _, t, stops = heapq.heappop(pending)  # the least key, as sorting would give
            if self.try_place(t, stops):
                continue
            if not self.repair:
                why = _sortie_reason(data, self.profile(t, stops), self.days)
                self.unserved.extend((s, why) for s in stops)
                continue
            if len(stops) == 1:
                self.unserved.append((stops[0], _unplaced_reason(data, t, stops[0], self.days)))
                continue
            # Split off one stop, the lowest priority first (then the tightest window), so
            # the rest can still fly together; the split-off stop flies alone later.
            order = sorted(stops, key=lambda s: (data.priority[s], data.latest_s[s], s))
            for s in order:
                rest = tuple(x for x in stops if x != s)
                if self.try_place(t, rest):
                    self.push(t, (s,))
                    break
            else:
                s = order[0]
                self.push(t, (s,))
                self.push(t, tuple(x for x in stops if x != s))


def sortie_objective(data: ProblemData, p: SortieProfile) -> float:
    """A sortie's objective: energy with its waits (J), or its length (m)."""
    return data.objective_of(p.energy_j, route_length_m(data.distance_m, list(p.stops)))


def _assemble(data, profiles, days, unserved) -> Schedule:
    timed: list[tuple[float, str, TimedSortie]] = []
    per_day = []
    for (t, k), day in sorted(days.items()):
        if not day.booked:
            continue
        label = vehicle_label(data, t, k)
        flight = 0.0
        for takeoff, _, job in day.booked:
            p = profiles[job]
            stops, end, wait_e = times_at(p, takeoff)
            flight += end - takeoff
            timed.append(
                (
                    takeoff,
                    label,
                    TimedSortie(
                        sortie=Sortie(t, p.stops),
                        drone=k,
                        vehicle=label,
                        start_s=takeoff,
                        end_s=end,
                        stops=stops,
                        flight_energy_j=p.flight_energy_j,
                        wait_energy_j=wait_e,
                    ),
                )
            )
        per_day.append((t, k, label, day.booked, flight))
    timed.sort(key=lambda x: (x[0], x[1]))
    sorties = tuple(ts for _, _, ts in timed)
    by_label: dict[str, list[int]] = {}
    for i, ts in enumerate(sorties):
        by_label.setdefault(ts.vehicle, []).append(i)
    drones_out = tuple(
        DroneDay(
            vehicle_type=t,
            drone=k,
            vehicle=label,
            sorties=tuple(by_label[label]),
            start_s=sorties[by_label[label][0]].start_s,
            end_s=sorties[by_label[label][-1]].end_s,
            flight_s=flight,
        )
        for t, k, label, _, flight in per_day
    )
    makespan = max((s.end_s for s in sorties), default=0.0)
    return Schedule(
        sorties=sorties,
        drones=drones_out,
        unserved=tuple(sorted(unserved)),
        makespan_s=makespan,
    )


def _sortie_reason(data: ProblemData, p: SortieProfile, days) -> str:
    """Why a given sortie cannot fly as it is, in seconds or Wh."""
    vt = data.vehicle_types[p.vehicle_type]
    names = ", ".join(data.names[s] for s in p.stops)
    if not p.window_ok:
        return f"its sortie ({names}) cannot meet every time window in this order"
    if not data.cost.within_battery(p.vehicle_type, p.energy_j):
        over = p.energy_j - vt.usable_energy_j
        return (
            f"its sortie ({names}) needs {p.energy_j / 3600:.1f} Wh with "
            f"{sum(p.wait_s):.1f} s of waiting, {over / 3600:.1f} Wh over the "
            f"{vt.usable_energy_j / 3600:.1f} Wh usable battery of {vt.name}"
        )
    if p.latest_start_s < -TIME_TOL_S:
        return (
            f"its sortie ({names}) would need to take off {-p.latest_start_s:.1f} s before "
            "the plan starts to meet its windows"
        )
    booked = _booked_reason(data, p.vehicle_type, p, days)
    return f"its sortie ({names}) does not fit: {booked[1]}"


def unserved_reason(data: ProblemData, j: int, schedule: Schedule) -> str:
    """Why delivery ``j`` flown alone fits in no drone's day of ``schedule``."""
    days = {}
    for t, vt in enumerate(data.vehicle_types):
        for k in range(min(vt.count, max(1, data.num_deliveries))):
            days[(t, k)] = _Drone(
                t, k, float(vt.battery_swap_s), shift_of(vt), [], vt.max_sorties
            )
    for i, ts in enumerate(schedule.sorties):
        days[(ts.sortie.vehicle_type, ts.drone)].booked.append((ts.start_s, ts.end_s, i))
    for d in days.values():
        d.booked.sort()
    return _unplaced_reason(data, 0, j, days)


def _unplaced_reason(data: ProblemData, t: int, j: int, days) -> str:
    """Why delivery ``j`` flown alone fits no drone, in seconds (or Wh)."""
    prio = int(data.priority[j])
    tail = f" (priority {prio}; higher priorities are placed first)"
    lat = float(data.latest_s[j])
    best = None  # (excess_s, message)
    for tt in carriers_of(data, j):
        vt = data.vehicle_types[tt]
        p = sortie_profile(data, tt, (j,))
        if not data.cost.within_battery(tt, p.energy_j):
            msg = solo_battery_reason(data, j, tt)
            cand = (math.inf, msg)
        elif p.latest_start_s < -TIME_TOL_S:
            late = p.arrive_offset_s[0] - lat
            cand = (
                late,
                f"the earliest possible arrival, {p.arrive_offset_s[0]:.1f} s, is {late:.1f} s "
                f"after its window closes (latest_s {lat:.1f} s)",
            )
        elif p.release_s + p.duration_s > shift_of(vt) + TIME_TOL_S:
            end = p.release_s + p.duration_s
            cand = (
                end - shift_of(vt),
                f"a {vt.name} flying it alone lands at {end:.1f} s at the earliest, "
                f"{end - shift_of(vt):.1f} s after its shift ends (shift_s {shift_of(vt):.1f} s)",
            )
        else:
            excess, msg = _booked_reason(data, tt, p, days)
            cand = (excess, msg + tail)
        if best is None or cand[0] < best[0]:
            best = cand
    if best is None:
        return f"no drone type can carry its payload {data.payloads_kg[j]:.6g} kg"
    return best[1]


def _booked_reason(data, t, p: SortieProfile, days) -> tuple[float, str]:
    """Excess (s) and message for the drone of type t whose day comes closest to fitting p."""
    vt = data.vehicle_types[t]
    best = None
    for d in days.values():
        if d.vehicle_type != t:
            continue
        if d.max_sorties is not None and len(d.booked) >= d.max_sorties:
            msg = f"every {vt.name} drone has flown its {d.max_sorties} sorties"
            best = best or (math.inf, msg)
            continue
        ready = (d.booked[-1][1] + d.swap_s) if d.booked else 0.0
        start = max(ready, p.release_s)
        late = start - p.latest_start_s
        over = start + p.duration_s - d.shift_s
        excess = max(late, over)
        if best is None or excess < best[0] - TIME_TOL_S:
            label = vehicle_label(data, t, d.drone)
            if late >= over and len(p.stops) > 1:
                msg = (
                    f"every {vt.name} drone is busy: the first free one, {label}, would take "
                    f"off {late:.1f} s after the latest take-off that meets its windows"
                )
            elif late >= over:
                msg = (
                    f"every {vt.name} drone is busy: the first free one, {label}, would start "
                    f"the visit {late:.1f} s after its window closes "
                    f"(latest_s {p.latest_s[0]:.1f} s)"
                )
            else:
                msg = (
                    f"every {vt.name} drone is busy: the first free one, {label}, would land "
                    f"{over:.1f} s after its shift ends (shift_s {d.shift_s:.1f} s)"
                )
            best = (excess, msg)
    if best is not None and best[0] <= TIME_TOL_S:
        # It would fit after all: the search stopped before it placed it.
        label = vehicle_label(data, t, next(d.drone for d in days.values() if d.vehicle_type == t))
        best = (
            best[0],
            f"not placed before the search stopped, though a {vt.name} such as {label} could "
            "still fly it alone: raise solver.time_limit_s",
        )
    return best


def carriers_of(data: ProblemData, j: int) -> list[int]:
    """Types that can carry delivery ``j``'s payload."""
    return [t for t, vt in enumerate(data.vehicle_types) if vt.carries(data.payloads_kg[j])]

"""Every flyable sortie of a delivery set: its Pareto-best orders in time.

Used by the exact labelling (``routing.time.timed``), CP-SAT (``routing.time.cpsat``) and
the timed partitioning bound (``routing.time.tighten``), which prices a set's least timed
energy from them.
"""

from __future__ import annotations

import time

import numpy as np

from routing.model.problem_data import ProblemData, route_length_m
from routing.time.schedule import (
    TIME_TOL_S,
    SortieProfile,
    profile_fits,
    sortie_objective,
    sortie_profile,
    times_at,
)


def _dominates(a: SortieProfile, b: SortieProfile, obj_a: float, obj_b: float) -> bool:
    """Whether a is at least as good as b for every drone-ready time (see module doc)."""
    return (
        obj_a <= obj_b
        and a.latest_start_s >= b.latest_start_s - TIME_TOL_S
        and a.duration_s <= b.duration_s + TIME_TOL_S
        and a.release_s + a.duration_s <= b.release_s + b.duration_s + TIME_TOL_S
    )


def _suffix_dominates(data: ProblemData, a: SortieProfile, b: SortieProfile) -> bool:
    """Whether the stop order of ``a`` is at least as good as that of ``b`` behind any
    prefix (same set, same first stop; see :func:`sortie_options`).

    Both are flown from the depot: the leg to the first stop carries the same load, so
    with take-off t standing for the arrival at the first stop behind any prefix, a must
    fly no more energy and length, allow at least as late a take-off, and for every t up
    to b's latest land no later and hover no more. Landing and hovering are piecewise
    linear in t with breaks only where a stop's window opens on a no-wait arrival
    (visit k starts at offset_k + max(t, max_{j≤k}(earliest_j − offset_j))), and left of
    every break both hover only at the shared first stop: checking the breaks and b's
    latest take-off is checking every t.
    """
    tol = 1e-12 * max(1.0, b.flight_energy_j)
    if a.flight_energy_j > b.flight_energy_j + tol or (
        a.latest_start_s < b.latest_start_s - TIME_TOL_S
    ):
        return False
    d = data.distance_m
    if route_length_m(d, list(a.stops)) > route_length_m(d, list(b.stops)) * (1 + 1e-12):
        return False
    top = b.latest_start_s
    points = {top}
    for p in (a, b):
        points.update(e - off for e, off in zip(p.earliest_s, p.arrive_offset_s, strict=True)
                      if e - off < top)
    for t in points:
        _, land_a, hover_a = times_at(a, t)
        _, land_b, hover_b = times_at(b, t)
        if land_a > land_b + TIME_TOL_S or hover_a > hover_b + 1e-12 * max(1.0, hover_b):
            return False
    return True


def sortie_options(
    data: ProblemData, t: int, keep: list[int], deadline: float = float("inf")
) -> dict[int, list[tuple[float, SortieProfile]]]:
    """Pareto-best orders of every flyable delivery set of type ``t`` (bit i ↔ keep[i]).

    Orders are grown backwards, a stop put in front of a suffix, level by level (suffix
    length). The legs of a suffix carry known loads (its own parcels), so two suffixes of
    one set with the same first stop compare on their own: of those, only the ones no
    other dominates (:func:`_suffix_dominates`: no more energy, length, landing or hover
    for any arrival time, as late a take-off) are grown, since any sortie ending in a
    dominated one is matched, take-off for take-off, by the same prefix before the other.
    A suffix is not grown when it misses a window whatever the arrival (putting stops in
    front only delays it), is over the payload limit, or, in calm air, over the battery
    (a stop in front only adds energy: more mass on the first leg, a detour, a stop).
    Per set, the orders kept are Pareto-best (:func:`_dominates`).

    Raises
    ------
    TimeoutError
        When ``deadline`` (``time.perf_counter()``) passes.
    """
    vt = data.vehicle_types[t]
    q = [float(x) for x in data.payloads_kg]
    monotone = data.conditions.calm
    out: dict[int, list[tuple[float, SortieProfile]]] = {}
    # (set, first stop's bit) -> the suffixes kept, each (profile, load).
    level: dict[tuple[int, int], list[tuple[SortieProfile, float]]] = {}

    def offer(bucket: list, p: SortieProfile, load: float) -> None:
        if any(_suffix_dominates(data, o, p) for o, _ in bucket):
            return
        bucket[:] = [(o, lo) for o, lo in bucket if not _suffix_dominates(data, p, o)]
        bucket.append((p, load))

    singles: dict[int, SortieProfile] = {}
    for b in range(len(keep)):
        if vt.carries(q[keep[b]]):
            p = sortie_profile(data, t, (keep[b],))
            singles[b] = p
            if p.window_ok:
                level[(1 << b, b)] = [(p, q[keep[b]])]
    # A stop b in front of a suffix starting at f is visited at earliest_b at the soonest,
    # then served and flown to f: if that is after f's latest visit no order of the suffix
    # helps. The leg's time at the lighter and the heavier end of the loads bounds it (the
    # cruise speed is monotone in mass; 5 % off for safety, this only prunes less).
    idx = np.asarray(keep)
    legs = np.minimum(
        *(np.asarray(data.cost.leg_time_s(t, idx[:, None], idx[None, :], load), dtype=float)
          for load in (0.0, vt.max_payload_kg))
    ) * 0.95
    soonest = np.array([float(data.earliest_s[keep[b]]) + (
        singles[b].depart_offset_s[0] - singles[b].arrive_offset_s[0]) if b in singles else
        np.inf for b in range(len(keep))])
    reach = soonest[:, None] + legs
    while level:
        nxt: dict[tuple[int, int], list[tuple[SortieProfile, float]]] = {}
        for (mask, first), bucket in level.items():
            for p, load in bucket:
                latest_visit = p.latest_start_s + p.arrive_offset_s[0]
                if time.perf_counter() > deadline:
                    raise TimeoutError("sortie enumeration ran out of time")
                if monotone and not data.cost.within_battery(t, p.energy_j):
                    continue
                if profile_fits(data, p):
                    obj = sortie_objective(data, p)
                    opts = out.setdefault(mask, [])
                    if not any(_dominates(o, p, oo, obj) for oo, o in opts):
                        opts[:] = [(oo, o) for oo, o in opts if not _dominates(p, o, obj, oo)]
                        opts.append((obj, p))
                for b in range(len(keep)):
                    if mask >> b & 1 or not vt.carries(load + q[keep[b]]) or (
                        reach[b, first] > latest_visit + TIME_TOL_S
                    ):
                        continue
                    grown = sortie_profile(data, t, (keep[b], *p.stops))
                    if grown.window_ok:
                        offer(nxt.setdefault((mask | 1 << b, b), []), grown, load + q[keep[b]])
        level = nxt
    return out


__all__ = ["sortie_options"]

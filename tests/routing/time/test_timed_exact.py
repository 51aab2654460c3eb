"""The exact timed method against brute force: every partition × order × drone assignment.

The brute force shares no code with ``routing``: it flies each sortie leg by leg at the
energy core's V*(m) with its own arithmetic, tries every take-off time at which a window
binds, and enumerates every day of every drone (any number of sorties, in any order, any
subset of the deliveries when not all fit). It keeps the plan serving the most deliveries of
the highest priority, then the next, then the least energy, as the planner promises.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from energy import get_drone, hover_power_w, solve_optimum
from routing import ProblemData, VehicleType
from routing.check.schedule import evaluate_schedule
from routing.time.timed import solve_timed

TOL = 1e-7


def paper_drone(name: str):
    """A preset without avionics: the paper's C·m legs, with real speeds and hover power."""
    return get_drone(name).model_copy(update={"avionics_power_w": 0.0})


def vehicle(name: str, payload_kg: float, count: int, swap_s: float = 0.0,
            shift_s: float | None = None) -> VehicleType:
    drone = paper_drone(name)
    opt = solve_optimum(drone)
    return VehicleType(name, opt.c_j_per_m_per_kg, drone.empty_mass_kg, payload_kg,
                       drone.usable_energy_j, count=count, drone=drone,
                       battery_swap_s=swap_s, shift_s=shift_s)


def instance(n: int, seed: int, types, windows: int, priorities: bool = False,
             side_m: float = 5000.0) -> ProblemData:
    rng = np.random.default_rng(seed)
    pts = rng.uniform(-side_m / 2, side_m / 2, size=(n + 1, 2))
    pts[0] = 0.0
    d = np.sqrt(((pts[:, None] - pts[None]) ** 2).sum(axis=2))
    q = np.concatenate([[0.0], rng.uniform(0.5, 2.0, n)])
    e = np.zeros(n + 1)
    lat = np.full(n + 1, 1e9)
    for j in rng.choice(np.arange(1, n + 1), size=windows, replace=False):
        e[j] = rng.uniform(0, 1500)
        lat[j] = e[j] + rng.uniform(60, 900)
    prio = np.concatenate([[0], rng.integers(0, 3, n)]) if priorities else None
    return ProblemData(d, q, tuple(types), earliest_s=e, latest_s=lat, priority=prio)


class Brute:
    """Independent flight arithmetic for one instance."""

    def __init__(self, data: ProblemData) -> None:
        self.d = data.distance_m.tolist()
        self.q = data.payloads_kg.tolist()
        self.e = data.earliest_s.tolist()
        self.lat = data.latest_s.tolist()
        self.prio = data.priority.tolist()
        self.types = []
        for vt in data.vehicle_types:
            opt = solve_optimum(vt.drone)
            self.types.append((vt, opt))

    def fly(self, t: int, order, takeoff: float):
        """(landing, energy) flying ``order`` from ``takeoff``, or None if a window is missed."""
        vt, opt = self.types[t]
        load = sum(self.q[i] for i in order)
        clock, energy, here = takeoff, 0.0, 0
        for i in order:
            mass = vt.empty_mass_kg + load
            clock += self.d[here][i] / opt.speed_mps(mass)
            energy += opt.c_j_per_m_per_kg * mass * self.d[here][i]
            if clock > self.lat[i] + TOL:
                return None
            if clock < self.e[i]:
                energy += (self.e[i] - clock) * float(hover_power_w(vt.drone, mass))
                clock = self.e[i]
            load -= self.q[i]
            here = i
        m0 = vt.empty_mass_kg
        clock += self.d[here][0] / opt.speed_mps(m0)
        energy += opt.c_j_per_m_per_kg * m0 * self.d[here][0]
        return clock, energy

    def options(self, t: int, order, ready: float):
        """Pareto (landing, energy) over every take-off where some window binds."""
        vt, opt = self.types[t]
        cands = {ready}
        clock, here = 0.0, 0
        load = sum(self.q[i] for i in order)
        for i in order:
            clock += self.d[here][i] / opt.speed_mps(vt.empty_mass_kg + load)
            cands.update((self.e[i] - clock, self.lat[i] - clock))
            load -= self.q[i]
            here = i
        found = []
        shift = math.inf if vt.shift_s is None else vt.shift_s
        for take in sorted(c for c in cands if c >= ready):
            r = self.fly(t, order, take)
            if r and r[0] <= shift + TOL and r[1] <= vt.usable_energy_j * (1 + 1e-9):
                found.append(r)
        return [a for a in found if not any(
            b[0] <= a[0] and b[1] <= a[1] and b != a for b in found)]

    def best(self, data: ProblemData):
        """(served set, energy) of the best plan by brute force."""
        n = data.num_deliveries
        drones = [(t, k) for t, (vt, _) in enumerate(self.types) for k in range(vt.count)]
        best: dict[frozenset, float] = {}

        def record(served, energy):
            if energy < best.get(served, math.inf):
                best[served] = energy

        def day(di, remaining, ready, first, served, energy):
            record(served, energy)
            if di == len(drones):
                return
            day(di + 1, remaining, 0.0, True, served, energy)
            t = drones[di][0]
            vt = self.types[t][0]
            for r in range(1, len(remaining) + 1):
                for order in itertools.permutations(sorted(remaining), r):
                    if sum(self.q[i] for i in order) > vt.max_payload_kg + 1e-12:
                        continue
                    start = ready if first else ready + vt.battery_swap_s
                    for end, e in self.options(t, order, start):
                        day(di, remaining - set(order), end, False, served | set(order),
                            energy + e)

        day(0, frozenset(range(1, n + 1)), 0.0, True, frozenset(), 0.0)
        levels = sorted(set(self.prio[1:]), reverse=True)

        def key(item):
            served, energy = item
            return (*(sum(1 for i in served if self.prio[i] == p) for p in levels), -energy)

        return max(best.items(), key=key)


def check(data: ProblemData) -> None:
    res = solve_timed(data, "exact", 30.0)
    served, energy = Brute(data).best(data)
    got = {i for s in res.sorties for i in s.stops}
    assert got == set(served) or (
        sorted(data.priority[list(got)]) == sorted(data.priority[list(served)])
    )
    assert res.objective == pytest.approx(energy, rel=1e-9)
    assert evaluate_schedule(data, res.schedule).violations == ()
    assert {i for i, _ in res.unserved} == set(range(1, data.num_deliveries + 1)) - got
    assert res.status == ("optimal" if not res.unserved else "infeasible")


@pytest.mark.parametrize("seed", range(3))
@pytest.mark.slow
def test_seven_deliveries_one_drone_with_windows(seed):
    data = instance(7, seed, [vehicle("octo-16", 4.0, 1, swap_s=120.0)], windows=3)
    check(data)


@pytest.mark.parametrize("seed", range(4))
@pytest.mark.slow
def test_five_deliveries_two_drones_windows_and_shift(seed):
    types = [vehicle("octo-16", 4.0, 2, swap_s=300.0, shift_s=2400.0)]
    check(instance(5, seed, types, windows=3))


@pytest.mark.parametrize("seed", range(3))
@pytest.mark.slow
def test_five_deliveries_two_types_with_priorities(seed):
    types = [vehicle("octo-16", 3.0, 1, swap_s=200.0, shift_s=1800.0),
             vehicle("alta8", 3.0, 1, swap_s=100.0, shift_s=1500.0)]
    check(instance(5, seed, types, windows=2, priorities=True))


def narrow(seed: int) -> ProblemData:
    """Six deliveries, each with a 20-200 s window within the first 25 min, one drone."""
    rng = np.random.default_rng(seed)
    pts = rng.uniform(-1000, 1000, size=(7, 2))
    pts[0] = 0.0
    d = np.sqrt(((pts[:, None] - pts[None]) ** 2).sum(axis=2))
    q = np.concatenate([[0.0], rng.uniform(0.5, 2.0, 6)])
    e = np.concatenate([[0.0], rng.uniform(0, 1500, 6)])
    lat = e + np.concatenate([[1e9], rng.uniform(20, 200, 6)])
    prio = np.concatenate([[0], rng.integers(0, 3, 6)])
    types = (vehicle("octo-16", 6.0, 1, swap_s=60.0, shift_s=2000.0),)
    return ProblemData(d, q, types, earliest_s=e, latest_s=lat, priority=prio)


@pytest.mark.parametrize("seed", range(8))
@pytest.mark.slow
def test_six_deliveries_narrow_windows(seed):
    check(narrow(seed))


@pytest.mark.slow
def test_narrow_family_has_waits_and_unserved():
    """The family above exercises hovering for a window and leaving deliveries out."""
    results = [solve_timed(narrow(seed), "exact", 30.0) for seed in range(8)]
    assert any(r.schedule.wait_energy_j > 0 for r in results)
    assert any(r.unserved for r in results)
    for r in results:
        for _, reason in r.unserved:
            assert " s " in reason

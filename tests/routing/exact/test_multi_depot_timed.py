"""Several depots in time (issue 20): solve_hubs_timed against a brute force over the hubs.

The brute force tries every assignment of the deliveries to the two hubs and plans each
hub's share with the exact timed solver (itself checked against a brute force in
``tests/routing/time/test_timed_exact.py``): the least sum is the optimum. The heuristic is
never below it, serves what it serves, and its schedules pass the independent checker.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from energy import get_drone, solve_optimum
from routing import ProblemData, VehicleType
from routing.check.schedule import evaluate_schedule
from routing.multi_depot import Hubs, evaluate_hubs, solve_hubs_timed
from routing.solve import solve
from routing.time.schedule import build_schedule


def _vehicle(name: str, preset: str, payload_kg: float, swap_s: float,
             shift_s: float | None = None) -> VehicleType:
    drone = get_drone(preset)
    opt = solve_optimum(drone)
    return VehicleType(name, opt.c_j_per_m_per_kg, drone.empty_mass_kg, payload_kg,
                       drone.usable_energy_j, count=1, drone=drone, battery_swap_s=swap_s,
                       shift_s=shift_s)


def _hubs(seed: int, n: int, shift_west: float | None = None) -> Hubs:
    rng = np.random.default_rng(seed)
    hubs_xy = np.array([[-2000.0, 0.0], [2000.0, 300.0]])
    xy = rng.uniform(-3000, 3000, (n, 2))
    q = np.concatenate([[0.0], rng.uniform(0.3, 1.5, n)])
    e = np.concatenate([[0.0], rng.uniform(0, 1200, n)])
    lat = np.concatenate([[1e9], e[1:] + rng.uniform(300, 900, n)])
    types = (_vehicle("west", "octo-16", 4.0, 120.0, shift_west),
             _vehicle("east", "octo-16", 3.0, 60.0))
    problems = []
    for h in hubs_xy:
        pts = np.vstack([h, xy])
        d = np.hypot(*(pts[:, None, :] - pts[None, :, :]).transpose(2, 0, 1))
        problems.append(ProblemData(d, q, types, earliest_s=e, latest_s=lat))
    return Hubs(tuple(problems), (0, 1))


def _brute(hubs: Hubs) -> tuple[int, float]:
    """(most deliveries served, least energy serving that many) over every assignment."""
    n = hubs.num_deliveries
    best = (0, 0.0)
    for pick in itertools.product(range(2), repeat=n):
        served, energy = 0, 0.0
        for h in range(2):
            mine = [i + 1 for i in range(n) if pick[i] == h]
            if not mine:
                continue
            data, _ = hubs.local(h)
            res = solve(data.subset([0, *mine]), "exact", 2.0)
            assert res.status in ("optimal", "infeasible")
            served += sum(len(s.stops) for s in res.sorties)
            energy += res.schedule.energy_j
        if (served, -energy) > (best[0], -best[1]):
            best = (served, energy)
    return best


def _checked(hubs: Hubs, plan) -> float:
    """The plan's energy (flight and waits), every hub's schedule checked independently."""
    energy = 0.0
    for h, data in enumerate(hubs.problems):
        at = [k for k, s in enumerate(plan.sorties) if hubs.home[s.vehicle_type] == h]
        sched = build_schedule(data, [plan.sorties[k] for k in at],
                               [plan.drones[k] for k in at], repair=False)
        assert sched.unserved == ()
        assert evaluate_schedule(data, sched,
                                 {i for k in at for i in plan.sorties[k].stops}).violations == ()
        energy += sched.energy_j
    served = {i for s in plan.sorties for i in s.stops}
    assert evaluate_hubs(hubs, plan.sorties, served).violations == ()
    assert served | {i for i, _, _ in plan.unserved} == set(range(1, hubs.num_deliveries + 1))
    return energy


@pytest.mark.parametrize(("seed", "n"), [(1, 4), (2, 5)])
def test_timed_hubs_are_never_below_a_brute_force_and_pass_the_checker(seed, n) -> None:
    hubs = _hubs(seed, n)
    plan = solve_hubs_timed(hubs, 2.0, method="auto")
    energy = _checked(hubs, plan)
    most, least = _brute(hubs)
    served = sum(len(s.stops) for s in plan.sorties)
    assert served <= most
    if served == most:
        assert energy >= least * (1 - 1e-9)


def test_what_a_hub_cannot_fly_in_its_shift_goes_to_the_next_hub() -> None:
    # The west drone works 60 s: nothing of its own cell fits, the east hub flies it all.
    hubs = _hubs(3, 5, shift_west=60.0)
    plan = solve_hubs_timed(hubs, 2.0, method="auto")
    _checked(hubs, plan)
    assert all(hubs.home[s.vehicle_type] == 1 for s in plan.sorties)
    cell = [i for i in range(1, 6)
            if hubs.problems[0].distance_m[0, i] < hubs.problems[1].distance_m[0, i]]
    assert cell  # the case is what it says: some deliveries are nearer west
    served = {i for s in plan.sorties for i in s.stops}
    lost = {i for i, _, _ in plan.unserved}
    assert served & set(cell)
    # What east cannot fly either is left out with the last hub's reason.
    assert all(h == 1 for _, _, h in plan.unserved) and lost.isdisjoint(served)

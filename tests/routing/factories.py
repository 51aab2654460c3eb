"""Problems for the routing tests, written once: instances, drones, flight modes, requests.

``instance`` is the planar single-type problem most solver tests use (depot at the centre
of a square); ``fly`` is paper Eq. 35 for one sortie, written out independently of the
code under test.
"""

from __future__ import annotations

import numpy as np

from energy import get_drone, solve_optimum
from energy.conditions import FlightConditions, Wind
from routing import ProblemData, VehicleType, solve
from routing.model.cost_model import track_deg_planar
from routing.search.pool import SortiePool

# The paper-mode vehicle of ``instance``: C (J/m/kg) and empty mass (kg).
C, M = 7.0, 10.0
WIND = Wind(6.0, 270.0)


def instance(n: int, seed: int, battery_j: float = 1e9, q=(0.2, 3.0), *,
             cap_kg: float = 5.0, side_m: float = 4000.0, objective: str = "energy",
             max_sorties: int | None = None) -> ProblemData:
    """``n`` deliveries uniform in a ``side_m`` square around a central depot, payloads
    uniform in ``q``, one paper-mode type (C, M, ``cap_kg``, ``battery_j``)."""
    rng = np.random.default_rng(seed)
    pts = rng.uniform(0, side_m, size=(n + 1, 2))
    pts[0] = side_m / 2
    d = np.sqrt(((pts[:, None] - pts[None]) ** 2).sum(axis=2))
    payload = np.concatenate([[0.0], rng.uniform(*q, n)])
    vt = VehicleType("t", C, M, cap_kg, battery_j, count=1, max_sorties=max_sorties)
    return ProblemData(d, payload, (vt,), objective=objective)


def optimum_and_solo_pool(data: ProblemData):
    """The exact method's proven optimum and a pool of solo sorties to start a bound from."""
    opt = solve(data, "exact", 60.0)
    assert opt.status == "optimal"
    pool = SortiePool(data)
    pool.add_many([(i,) for i in range(1, data.num_deliveries + 1)])
    return opt, pool


def mixed_fleet_instance(n: int, seed: int, battery_j: float = 3.0e6) -> ProblemData:
    """``n`` deliveries in a 12 km square around the depot; an octocopter and a quad."""
    rng = np.random.default_rng(seed)
    xy = np.vstack([[0.0, 0.0], rng.uniform(-6000, 6000, size=(n, 2))])
    dist = np.linalg.norm(xy[:, None, :] - xy[None, :, :], axis=-1)
    payloads = np.concatenate([[0.0], rng.uniform(0.2, 4.0, size=n)])
    fleet = (
        VehicleType("octo", 7.6, 10.0, 8.0, battery_j, count=2),
        VehicleType("quad", 3.7, 3.7, 1.0, 3.7e5, count=1),
    )
    return ProblemData(distance_m=dist, payloads_kg=payloads, vehicle_types=fleet)


def fly(d, q, c: float, m_empty: float, order) -> float:
    """Paper Eq. 35 for the sortie depot → ``order`` → depot: Σ C·(m_v + on board)·d."""
    load = sum(q[i] for i in order)
    e, here = 0.0, 0
    for i in order:
        e += c * (m_empty + load) * d[here][i]
        load -= q[i]
        here = i
    return e + c * m_empty * d[here][0]


def partitions(items: list[int]):
    """All set partitions of ``items`` (Bell number many)."""
    if not items:
        yield []
        return
    first, rest = items[0], items[1:]
    for part in partitions(rest):
        for k in range(len(part)):
            yield [*part[:k], [first, *part[k]], *part[k + 1 :]]
        yield [[first], *part]


def scatter(
    n: int, seed: int, spread_m: float, payload_kg: tuple[float, float] = (0.2, 2.0)
) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    xy = rng.uniform(-spread_m, spread_m, size=(n + 1, 2))
    xy[0] = 0.0
    return xy, np.concatenate([[0.0], rng.uniform(*payload_kg, size=n)])


def paper_drone():
    """octo-16 without avionics power: the paper's C·m holds exactly."""
    return get_drone("octo-16").model_copy(update={"avionics_power_w": 0.0})


def vehicle(drone, **kw) -> VehicleType:
    """The vehicle type of ``drone`` with its own C (and its drone, for the cost model)."""
    return VehicleType(
        drone.name,
        solve_optimum(drone).c_j_per_m_per_kg,
        drone.empty_mass_kg,
        drone.max_payload_kg,
        drone.usable_energy_j,
        drone=drone,
        **kw,
    )


def problem(xy: np.ndarray, q: np.ndarray, drone, conditions=None) -> ProblemData:
    """The planar problem at ``xy`` (row 0 the depot) flown by ``drone`` in ``conditions``."""
    d = np.hypot(xy[:, None, 0] - xy[None, :, 0], xy[:, None, 1] - xy[None, :, 1])
    if conditions is None:
        return ProblemData(d, q, (vehicle(drone),))
    track = track_deg_planar(xy[:, 0], xy[:, 1])
    return ProblemData(d, q, (vehicle(drone),), conditions=conditions, track_deg=track)


CLIMB = FlightConditions(cruise_altitude_m=80.0)
# The modes off the paper's: (drone factory, conditions).
MODES = {
    "climb": (paper_drone, CLIMB),
    "avionics": (lambda: get_drone("octo-16"), None),
    "avionics+climb": (lambda: get_drone("octo-16"), CLIMB),
    "wind": (paper_drone, FlightConditions(wind=Wind(6.0, 270.0))),
}


def timed_request(n: int, seed: int, windows: int = 0, fleet=None, hover_s: float = 0.0,
                  conditions=None, priorities: bool = False, side_m: float = 4000.0) -> dict:
    """A plan request of ``n`` planar deliveries, ``windows`` of them with a time window."""
    rng = np.random.default_rng(seed)
    deliveries = []
    chosen = set(rng.choice(n, size=windows, replace=False).tolist()) if windows else set()
    for k in range(n):
        x, y = rng.uniform(-side_m / 2, side_m / 2, 2)
        item = {"id": f"p{k}", "x_m": float(x), "y_m": float(y),
                "payload_kg": float(rng.uniform(0.3, 2.5)), "hover_s": hover_s}
        if k in chosen:
            e = float(rng.uniform(0, 2400))
            item["time_window"] = {"earliest_s": e, "latest_s": e + float(rng.uniform(300, 1200))}
        if priorities:
            item["priority"] = int(rng.integers(0, 3))
        deliveries.append(item)
    body = {
        "depot": {"id": "hub", "x_m": 0.0, "y_m": 0.0},
        "deliveries": deliveries,
        "fleet": fleet or [{"drone": "octo-16", "count": 2, "battery_swap_s": 180.0}],
        "solver": {"time_limit_s": 1.0},
    }
    if conditions:
        body["conditions"] = conditions
    return body


class SlowClock:
    """``time.perf_counter`` at ``speed`` times the real one, from its making on, with
    :meth:`set_speed` to change it (the clock goes on from where it was). Tests of
    deterministic runs slow the clock so that no load on the test machine can make the hard
    cap, rather than the work, end a run: only the clock's speed differs between runs."""

    def __init__(self, speed: float) -> None:
        import time

        self._real = time.perf_counter
        self._base_real = self._base = self._real()
        self._speed = speed

    def __call__(self) -> float:
        return self._base + self._speed * (self._real() - self._base_real)

    def set_speed(self, speed: float) -> None:
        self._base, self._base_real = self(), self._real()
        self._speed = speed


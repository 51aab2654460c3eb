"""Issue 21's benchmark families: timed multi-trip drone instances (windows, swaps, shifts).

* :func:`small_family`: in the style of the published multi-trip drone instances with time
  windows: 10-50 customers uniform in a 1 km square around the hub, demands 0.2-1.5 kg,
  2-8 octo-16 carrying at most 3 kg, every customer a window of 15-60 min opening within
  a 2 h horizon, a shift of the horizon plus an hour and battery swaps of 2 min.
* :func:`city_family`: 100-1,000 city-scale deliveries (a 10 km square), windows of
  30-90 min within 3 h on half of them, demands 0.2-2.5 kg, octo-16 without avionics (the
  paper's mode, as ``bench/peers.py``'s energy instances: the column-generation bounds
  apply).

Deterministic for a seed; shared by ``bench/routing.py``'s ``issue21_*`` sections.
"""

from __future__ import annotations

import numpy as np

from energy import get_drone, solve_optimum
from routing import ProblemData, VehicleType

HORIZON_S = 2 * 3600.0
# The small family's drones carry at most this (the published instances' drones carry a few
# parcels a sortie, not the octo-16's 8 kg of 0.2-1.5 kg parcels).
SMALL_PAYLOAD_KG = 3.0


def vehicle(count: int, swap_s: float = 120.0, shift_s: float | None = None,
            name: str = "octo-16", payload_kg: float | None = None,
            paper: bool = False) -> VehicleType:
    """``count`` drones of the preset ``name`` (real physics: the cost model prices legs),
    carrying at most ``payload_kg`` (default the preset's limit); ``paper``: without
    avionics power, so the paper's C·m legs hold exactly and the linear bounds apply."""
    drone = get_drone(name)
    if paper:
        drone = drone.model_copy(update={"avionics_power_w": 0.0})
    opt = solve_optimum(drone)
    cap = drone.max_payload_kg if payload_kg is None else payload_kg
    return VehicleType(name, opt.c_j_per_m_per_kg, drone.empty_mass_kg, cap,
                       drone.usable_energy_j, count=count, drone=drone,
                       battery_swap_s=swap_s, shift_s=shift_s)


def _points(rng: np.random.Generator, n: int, side_m: float) -> np.ndarray:
    pts = rng.uniform(-side_m / 2, side_m / 2, size=(n + 1, 2))
    pts[0] = 0.0
    return np.sqrt(((pts[:, None] - pts[None]) ** 2).sum(axis=2))


def small_family(n: int, seed: int, drones: int | None = None) -> ProblemData:
    """``n`` customers in a 1 km square, each with a 15-60 min window within 2 h."""
    rng = np.random.default_rng(21_000 + seed)
    d = _points(rng, n, 1000.0)
    q = np.concatenate([[0.0], rng.uniform(0.2, 1.5, n)])
    k = int(rng.integers(2, 9)) if drones is None else drones
    e = np.concatenate([[0.0], rng.uniform(0.0, HORIZON_S - 900.0, n)])
    lat = e + np.concatenate([[1e9], rng.uniform(900.0, 3600.0, n)])
    lat = np.minimum(lat, np.concatenate([[1e9], np.full(n, HORIZON_S)]))
    vt = vehicle(k, swap_s=120.0, shift_s=HORIZON_S + 3600.0, payload_kg=SMALL_PAYLOAD_KG)
    return ProblemData(d, q, (vt,), earliest_s=e, latest_s=lat)


def city_family(n: int, seed: int, drones: int | None = None,
                windows: bool = True) -> ProblemData:
    """``n`` deliveries in a 10 km square; windows (30-90 min within 3 h) on half of them
    (``windows=False``: the same deliveries without)."""
    rng = np.random.default_rng(21_500 + seed)
    d = _points(rng, n, 10_000.0)
    q = np.concatenate([[0.0], rng.uniform(0.2, 2.5, n)])
    k = max(2, n // 10) if drones is None else drones
    e = np.zeros(n + 1)
    lat = np.full(n + 1, 1e9)
    picked = rng.choice(np.arange(1, n + 1), size=n // 2, replace=False)
    e[picked] = rng.uniform(0.0, 3 * 3600.0, picked.size)
    lat[picked] = e[picked] + rng.uniform(1800.0, 5400.0, picked.size)
    vt = vehicle(k, swap_s=180.0, paper=True)
    if not windows:
        return ProblemData(d, q, (vt,))
    return ProblemData(d, q, (vt,), earliest_s=e, latest_s=lat)

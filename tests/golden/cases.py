"""The golden set's requests and how each is run (shared by the generator and the test).

Recorded on the code before the routing restructure (issue 16) and replayed after it: a
refactor must give the same answers. Every case uses the ``octo-16`` preset or an inline
drone, moderate payloads (thrust-to-weight well above 1.6), winds of at most 6 m/s and no
hover or vertical flight in wind, so that the physics changes of issue 19 (new presets,
default flight margins, hover and vertical flight in wind) leave the set valid.

Determinism: exact methods are deterministic; the heuristic is run with its round share
(``SHARES["search_rounds"]``, before issue 16 ``_ROUNDS_SHARE``) so small that exactly one
round runs under a generous wall-clock limit, so the deterministic work limit, never the
clock, ends it whatever the load; timed
plans are exact (labelling), since the timed heuristic's local search runs to the clock.
"""

from __future__ import annotations

import contextlib
import importlib
from collections.abc import Iterator
from typing import Any

import numpy as np

# Where the heuristic's round share lives, newest path first (the module moved in issue 16).
_POOL_SEARCH_MODULES = ("routing.search.pool_search", "routing.pool_search")
# One round per heuristic run: int(share * limit / per_round) is 0, and at least one runs.
GOLDEN_ROUNDS_SHARE = 1e-4

INLINE_DRONE: dict[str, Any] = {
    "name": "inline octo, paper mode",
    "empty_mass_kg": 10.0,
    "max_payload_kg": 8.0,
    "rotor_count": 8,
    "blades_per_rotor": 2,
    "rotor_radius_m": 0.2032,
    "root_cutout_m": 0.01714285714285714,
    "blade_stations": [
        {"r_m": 0.04064, "chord_m": 0.032, "twist_deg": 19.6},
        {"r_m": 0.08128, "chord_m": 0.04, "twist_deg": 14.4},
        {"r_m": 0.12191999999999999, "chord_m": 0.03314285714285714, "twist_deg": 9.7},
        {"r_m": 0.16256, "chord_m": 0.024571428571428567, "twist_deg": 7.2},
        {"r_m": 0.18288, "chord_m": 0.01942857142857143, "twist_deg": 6.7},
    ],
    "lift_slope_per_rad": 5.7,
    "zero_lift_angle_deg": -3.51,
    "blade_drag_coefficient": 0.0216,
    "body_drag_coefficient_kg_per_m": 0.21,
    "air_density_kg_per_m3": 1.225,
    "tip_loss_factor": 0.97,
    "drivetrain_efficiency": 1.0,
    "avionics_power_w": 0.0,
    "battery_energy_wh": 1500.0,
    "battery_reserve_fraction": 0.2,
    "max_pitch_deg": 45.0,
    "max_rotor_speed_radps": 900.0,
}

INLINE_LOSSY = {**INLINE_DRONE, "name": "inline octo, lossy", "drivetrain_efficiency": 0.8,
                "avionics_power_w": 40.0, "battery_energy_wh": 1200.0}


@contextlib.contextmanager
def one_heuristic_round() -> Iterator[None]:
    """Run the heuristic for exactly one round (its deterministic work limit).

    The round share is ``routing.model.budget.SHARES["search_rounds"]`` since issue 16,
    ``_ROUNDS_SHARE`` of the pool search module before.
    """
    try:
        from routing.model.budget import SHARES
    except ImportError:
        SHARES = None
    if SHARES is not None and "search_rounds" in SHARES:
        old = SHARES["search_rounds"]
        SHARES["search_rounds"] = GOLDEN_ROUNDS_SHARE
        try:
            yield
        finally:
            SHARES["search_rounds"] = old
        return
    for name in _POOL_SEARCH_MODULES:
        try:
            module = importlib.import_module(name)
        except ImportError:
            continue
        if hasattr(module, "_ROUNDS_SHARE"):
            break
    else:
        raise ImportError("no pool search module with _ROUNDS_SHARE")
    old = module._ROUNDS_SHARE
    module._ROUNDS_SHARE = GOLDEN_ROUNDS_SHARE
    try:
        yield
    finally:
        module._ROUNDS_SHARE = old


def _planar(n: int, seed: int, spread_m: float = 3000.0, q=(0.3, 3.0), **extra) -> dict:
    rng = np.random.default_rng(seed)
    pts = rng.uniform(-spread_m, spread_m, size=(n, 2))
    loads = rng.uniform(q[0], q[1], n)
    body: dict[str, Any] = {
        "depot": {"id": "hub", "x_m": 0.0, "y_m": 0.0},
        "deliveries": [
            {"id": f"p{i}", "x_m": round(float(x), 3), "y_m": round(float(y), 3),
             "payload_kg": round(float(w), 3)}
            for i, ((x, y), w) in enumerate(zip(pts, loads, strict=True))
        ],
        "fleet": [{"drone": "octo-16", "count": 2}],
        "solver": {"method": "exact", "time_limit_s": 20},
    }
    body.update(extra)
    return body


def _matrix(n: int, seed: int) -> dict:
    rng = np.random.default_rng(seed)
    pts = rng.uniform(-3000, 3000, size=(n + 1, 2))
    pts[0] = 0
    d = np.sqrt(((pts[:, None] - pts[None]) ** 2).sum(axis=2))
    # Asymmetric, as road-like detours are: a few per cent longer one way.
    d = d * (1 + 0.05 * rng.uniform(0, 1, size=d.shape))
    np.fill_diagonal(d, 0.0)
    return {
        "depot": {"id": "hub"},
        "deliveries": [
            {"id": f"m{i}", "payload_kg": round(float(w), 3)}
            for i, w in enumerate(rng.uniform(0.3, 3.0, n))
        ],
        "distance_matrix_m": [[round(float(x), 3) for x in row] for row in d],
        "fleet": [{"drone": "octo-16", "count": 2}],
        "solver": {"method": "exact", "time_limit_s": 20},
    }


def _timed(n: int, seed: int, hover: bool) -> dict:
    body = _planar(n, seed, spread_m=2500.0)
    rng = np.random.default_rng(100 + seed)
    for k, d in enumerate(body["deliveries"]):
        if k % 2 == 0:
            lo = float(rng.uniform(0, 900))
            d["time_window"] = {"earliest_s": round(lo, 1), "latest_s": round(lo + 900, 1)}
        if hover:
            d["hover_s"] = 20.0
    body["solver"] = {"method": "auto", "time_limit_s": 20}
    return body


def plan_cases() -> list[tuple[str, dict]]:
    """(name, plan request) of every golden plan."""
    out: list[tuple[str, dict]] = []
    for seed in range(6):
        out.append((f"exact_planar_{seed}", _planar(7 + seed, seed)))
    out.append(("exact_auto_12", _planar(12, 11, solver={"method": "auto", "time_limit_s": 20})))
    out.append(("exact_one_drone", _planar(8, 12, fleet=[{"drone": "octo-16", "count": 1}])))
    out.append(("exact_sortie_limit", _planar(9, 13, max_sorties_per_drone=2)))
    heavy = _planar(6, 14)
    heavy["deliveries"][2]["payload_kg"] = 9.5  # octo-16 carries 8 kg
    out.append(("exact_unserved_payload", heavy))
    out.append(("exact_inline_paper", _planar(9, 15, fleet=[{"drone": INLINE_DRONE}])))
    out.append(("exact_mixed_fleet", _planar(10, 16, fleet=[
        {"drone": "octo-16", "count": 1}, {"drone": INLINE_LOSSY, "count": 1}])))
    out.append(("exact_calm_climb_hover", _planar(
        8, 17, conditions={"cruise_altitude_m": 40, "climb_rate_mps": 2.0,
                           "descent_rate_mps": 1.5})))
    for k, (speed, frm) in enumerate(((4.0, 270), (6.0, 45), (5.0, 180))):
        out.append((f"exact_wind_{k}", _planar(
            8 + k, 20 + k, conditions={"wind": {"speed_mps": speed, "from_deg": frm}})))
    for k in range(3):
        out.append((f"distance_exact_{k}", _planar(9 + k, 30 + k, objective="distance")))
    out.append(("distance_matrix", {**_matrix(9, 40), "objective": "distance"}))
    for k in range(2):
        out.append((f"matrix_energy_{k}", _matrix(8 + 2 * k, 41 + k)))
    for k in range(4):
        out.append((f"timed_exact_{k}", _timed(5 + k % 3, 50 + k, hover=k % 2 == 1)))
    for k, n in enumerate((12, 16)):
        out.append((f"heuristic_energy_{n}", _planar(
            n, 60 + k, solver={"method": "heuristic", "time_limit_s": 20})))
    out.append(("heuristic_energy_wind", _planar(
        14, 63, solver={"method": "heuristic", "time_limit_s": 20},
        conditions={"wind": {"speed_mps": 5.0, "from_deg": 300}})))
    for k, n in enumerate((22, 30)):
        out.append((f"heuristic_distance_{n}", _planar(
            n, 70 + k, objective="distance", fleet=[{"drone": "octo-16", "count": 4}],
            solver={"method": "heuristic", "time_limit_s": 20})))
    return out


def energy_cases() -> list[tuple[str, str, dict]]:
    """(name, kind, request) of every golden energy-endpoint answer."""
    wind = {"wind": {"speed_mps": 6.0, "from_deg": 270}}
    calm_climb = {"cruise_altitude_m": 60, "climb_rate_mps": 2.0, "descent_rate_mps": 1.5}
    return [
        ("optimum_empty", "optimum", {"drone": "octo-16", "payload_kg": 0.0}),
        ("optimum_4kg", "optimum", {"drone": "octo-16", "payload_kg": 4.0}),
        ("optimum_inline", "optimum", {"drone": INLINE_DRONE, "payload_kg": 3.0}),
        ("optimum_lossy_wind", "optimum", {"drone": INLINE_LOSSY, "payload_kg": 2.0,
                                           "conditions": wind, "heading_deg": 30}),
        ("range_4kg", "range", {"drone": "octo-16", "payload_kg": 4.0}),
        ("range_wind", "range", {"drone": "octo-16", "payload_kg": 2.0, "conditions": wind,
                                 "heading_deg": 90}),
        ("mission_calm", "mission", {"drone": "octo-16", "payload_kg": 4.0,
                                     "distance_m": 12000}),
        ("mission_calm_vertical_hover", "mission", {
            "drone": "octo-16", "payload_kg": 3.0, "distance_m": 8000, "hover_s": 30,
            "conditions": calm_climb}),
        ("mission_wind_cruise", "mission", {"drone": "octo-16", "payload_kg": 4.0,
                                            "distance_m": 12000, "heading_deg": 90,
                                            "conditions": wind}),
        ("mission_inline", "mission", {"drone": INLINE_DRONE, "payload_kg": 5.0,
                                       "distance_m": 6000}),
        ("curve_octo", "curve", {"drone": "octo-16", "payload_kg": 2.0,
                                 "speeds_mps": [4, 8, 12, 16]}),
        ("curve_inline_wind", "curve", {"drone": INLINE_DRONE, "payload_kg": 1.0,
                                        "speeds_mps": [8, 11, 14], "conditions": wind,
                                        "heading_deg": 180}),
    ]


def run(kind: str, request: dict) -> dict:
    """The service's JSON answer for ``request`` (through the use-case registry)."""
    from app.services import registry

    with one_heuristic_round():
        return registry.run(kind, request)


def plan_summary(answer: dict, request: dict) -> dict:
    """What a plan's golden record keeps: everything a refactor must not change."""
    keep_baseline = request["solver"]["method"] != "heuristic" or answer["objective"] == "distance"
    base = answer.get("baselines") or {}
    return {
        "status": answer["status"],
        "method": answer["method"],
        "total_energy_j": answer["total_energy_j"],
        "total_distance_m": answer["total_distance_m"],
        "makespan_s": answer.get("makespan_s"),
        "lower_bound": answer.get("lower_bound"),
        "unserved": sorted(u["id"] for u in answer.get("unserved", [])),
        "sorties": [
            {"drone": s["drone"], "stops": s["stops"], "vehicle_id": s.get("vehicle_id"),
             "energy_j": s["energy_j"], "start_s": s.get("start_s"), "end_s": s.get("end_s")}
            for s in answer["sorties"]
        ],
        "baselines": {
            k: base.get(k) for k in ("shortest_distance_energy_j", "fixed_speed_energy_j")
        } if keep_baseline else None,
    }

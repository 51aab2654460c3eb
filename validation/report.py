"""``run_validation``: every validation result, its figures and ``validation.json``.

Everything the page ``docs/validation.md`` states comes from the dict this returns (and the
JSON file it writes), so ``droneroute validate --out docs/validation`` regenerates the page's
figures and numbers. Only repository data is read (``energy/data``, ``validation/data``).
"""

from __future__ import annotations

import json
import math
import time
from pathlib import Path

import numpy as np

from energy import get_drone
from energy.calibration import static_thrust_torque
from energy.constants import STANDARD_GRAVITY_MPS2
from energy.mass_optimum import optimum_at_mass
from validation import bench, figures, flights, literature, wind

FLIGHT_PRESET_ID = "m100"


def _jsonable(x):
    """Floats made JSON-safe (NaN/inf → None), numpy scalars to Python."""
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_jsonable(v) for v in x]
    if isinstance(x, np.generic):
        x = x.item()
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x


def _flight_model_curves(result: dict) -> dict:
    """The model's electrical power against airspeed for each payload flown (for the figure):
    with the preset's η and avionics power."""
    drone = get_drone(FLIGHT_PRESET_ID)
    speeds = np.linspace(1.0, 14.0, 53)
    payloads = sorted({s["payload_kg"] for s in result["segments"]})
    curves = {}
    for p in payloads:
        shaft = flights.shaft_power_w(drone, result["vehicle_mass_kg"] + p, speeds)
        curves[f"{p:g}"] = flights.electrical_power_w(
            shaft, drone.drivetrain_efficiency, drone.avionics_power_w
        ).tolist()
    return {"speeds_mps": speeds.tolist(), "curves": curves}


def hover_figure_of_merit(drone_id: str) -> float:
    """Hover figure of merit of a preset's rotor at its empty mass: ideal / shaft power."""
    from scipy.optimize import brentq

    drone = get_drone(drone_id)
    thrust = drone.empty_mass_kg * STANDARD_GRAVITY_MPS2 / drone.rotor_count

    def excess(omega: float) -> float:
        return float(static_thrust_torque(drone, np.array([omega]))[0][0]) - thrust

    omega = brentq(excess, 1.0, 1e4, xtol=1e-12)
    torque = float(static_thrust_torque(drone, np.array([omega]))[1][0])
    area = math.pi * drone.rotor_radius_m**2
    ideal = thrust**1.5 / math.sqrt(2 * drone.air_density_kg_per_m3 * area)
    return ideal / (torque * omega)


def _flight_page_facts(records: list[flights.FlightRecord]) -> dict:
    """Preset constants and data facts the page quotes, so that none is typed by hand."""
    drone = get_drone(FLIGHT_PRESET_ID)
    return {
        "preset_body_drag_coefficient_kg_per_m": drone.body_drag_coefficient_kg_per_m,
        "preset_optimal_speed_empty_mps": optimum_at_mass(drone, drone.empty_mass_kg).speed_mps,
        "preset_hover_figure_of_merit": hover_figure_of_merit(FLIGHT_PRESET_ID),
        # The whole record, not only cruise: the page quotes it as the wind the flights met.
        "anemometer_median_mps": {
            r.flight_id: float(np.median(r.anemometer_speed_mps)) for r in records
        },
    }


def body_drag_interval(result: dict) -> dict:
    """C_BD's interval from the attitude fit and what it does to the m100 preset's V* and C.

    The interval spans the leave-one-flight-out fits and the fit with an attitude-sensor
    offset (``flights.attitude``): the spread the data allow, not a formal confidence
    interval. V* and C are the preset's optimum at its empty mass with C_BD at each end.
    """
    att = result["attitude"]
    values = [
        att["body_drag_coefficient_kg_per_m"],
        *att["leave_one_flight_out_c_kg_per_m"].values(),
        att["with_tilt_offset"]["body_drag_coefficient_kg_per_m"],
    ]
    low, high = min(values), max(values)
    drone = get_drone(FLIGHT_PRESET_ID)
    ends = {}
    for name, c_bd in (("low", low), ("fitted", drone.body_drag_coefficient_kg_per_m),
                       ("high", high)):
        varied = drone.model_copy(update={"body_drag_coefficient_kg_per_m": c_bd})
        opt = optimum_at_mass(varied, varied.empty_mass_kg)
        ends[name] = {
            "body_drag_coefficient_kg_per_m": c_bd,
            "optimal_speed_empty_mps": opt.speed_mps,
            "c_empty_j_per_m_per_kg": opt.c_j_per_m_per_kg,
        }
    return {
        "low_kg_per_m": low,
        "high_kg_per_m": high,
        "relative_half_width": 0.5 * (high - low) / att["body_drag_coefficient_kg_per_m"],
        "preset_optimum": ends,
    }


def optimal_speed_coverage(result: dict) -> dict:
    """Whether the flights reached the optimal speed V* at their own masses: the fastest
    airspeed flown beside V* of the m100 preset's physics at the flights' lightest and
    heaviest mass (η and avionics as fitted). Speeds above the fastest flown are untested."""
    drone = get_drone(FLIGHT_PRESET_ID)
    masses = [result["vehicle_mass_kg"] + s["payload_kg"] for s in result["segments"]]
    # The flights' masses (3.7-4.2 kg) lie above the preset's MTOW, so V* is solved on the
    # physics alone: the take-off limits are for planning, not for reading the data.
    free = drone.model_copy(update={"max_takeoff_mass_kg": None, "max_payload_kg": 2.0,
                                    "empty_mass_kg": min(masses)})
    v_star = [optimum_at_mass(free, m).speed_mps for m in (min(masses), max(masses))]
    fastest = result["fastest_airspeed_flown_mps"]
    return {
        "fastest_airspeed_flown_mps": fastest,
        "optimal_speed_at_flight_masses_mps": v_star,
        "tested_above_optimal_speed": bool(fastest > max(v_star)),
    }


def preset_summary() -> dict:
    """Each preset's η, avionics power, C at the empty mass, V* there and the range (m)."""
    from energy import PRESETS

    out = {}
    for pid, d in PRESETS.items():
        opt = optimum_at_mass(d, d.empty_mass_kg)
        out[pid] = {
            "drivetrain_efficiency": d.drivetrain_efficiency,
            "avionics_power_w": d.avionics_power_w,
            "body_drag_coefficient_kg_per_m": d.body_drag_coefficient_kg_per_m,
            "c_empty_j_per_m_per_kg": opt.c_j_per_m_per_kg,
            "optimal_speed_empty_mps": opt.speed_mps,
            "range_empty_m": d.usable_energy_j / opt.epm_j_per_m,
        }
    return out


def run_validation(out_dir: str | Path, quick: bool = False) -> dict:
    """Run every comparison, write PNG figures and ``validation.json`` into ``out_dir``.

    Parameters
    ----------
    out_dir
        Directory for the figures and the JSON (created if missing).
    quick
        Use a subset: four of the eight flights (two payloads at each of two speeds),
        coarser literature curves and fewer, smaller routing instances. For tests.

    Returns
    -------
    dict
        The same content as ``validation.json``.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()

    bench_result = bench.compare_bench()
    records = flights.load_flights(flight_ids=flights.QUICK_FLIGHTS if quick else None)
    flight_result = flights.compare_flights(get_drone(FLIGHT_PRESET_ID), records)
    flight_result["preset"] = FLIGHT_PRESET_ID
    flight_result["flights_used"] = [r.flight_id for r in records]
    flight_result["model_curves"] = _flight_model_curves(flight_result)
    flight_result.update(_flight_page_facts(records))
    flight_result["body_drag_interval"] = body_drag_interval(flight_result)
    flight_result["optimal_speed_coverage"] = optimal_speed_coverage(flight_result)
    lit = literature.compare_literature(curve_points=40 if quick else literature.CURVE_POINTS)

    wind_result = wind.wind_curves(curve_points=30 if quick else wind.CURVE_POINTS)

    result = {
        "quick": quick,
        "presets": preset_summary(),
        "bench": bench_result,
        "flights": flight_result,
        "wind": wind_result,
        "literature": lit,
    }
    try:
        from validation import routing_consequence
    except ImportError as exc:  # routing not installed: say so rather than fail the rest
        result["routing_consequence"] = {"status": "unavailable", "reason": str(exc)}
    else:
        result["routing_consequence"] = routing_consequence.compare_routing(quick=quick)

    figs = {
        "bench": figures.bench_figure(bench_result, out),
        "flights": figures.flights_figure(flight_result, flight_result["model_curves"], out),
        "literature": figures.literature_figure(lit, out),
        "wind": figures.wind_figure(wind_result, out),
    }
    if result["routing_consequence"].get("status") == "ok":
        figs["routing"] = figures.routing_figure(result["routing_consequence"], out)
    result["figures"] = figs
    result["elapsed_s"] = time.perf_counter() - t0
    result = _jsonable(result)
    (out / "validation.json").write_text(
        json.dumps(result, indent=1, allow_nan=False) + "\n", encoding="utf-8"
    )
    return result

"""The T-Motor 28" propeller on a static bench: the model before and after calibration.

Data: ``energy/data/tmotor28/tmotor28_data.csv`` (measured static thrust and torque, 1006-3223 rpm)
and the blade geometry of ``energy/data/tmotor28/tmotor28.ini``, both from the open-source pyBEMT
project (MIT licence). The uncalibrated model uses α0 = 0 (the paper's blade angle), the
default lift slope a = 5.7/rad and c_d = 0.015; calibration fits α0 and c_d (and, as a
variant, a) by :func:`energy.calibration.fit_bench`.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

import energy
from energy import BladeStation, Drone
from energy.calibration import BenchData, fit_bench, load_bench_csv, static_thrust_torque
from energy.presets import blades

BENCH_CSV = Path(energy.__file__).parent / "data" / "tmotor28" / "tmotor28_data.csv"


def bench_drone() -> Drone:
    """The T-Motor 28" rotor as a one-rotor 'drone' with α0 = 0 (same as
    ``examples/tmotor28_bench.json``; built here so the package needs no repo paths)."""
    return Drone(
        name="T-Motor 28-inch propeller on a static thrust stand (pyBEMT geometry)",
        empty_mass_kg=1.0,
        max_payload_kg=0.0,
        rotor_count=1,
        blades_per_rotor=2,
        rotor_radius_m=blades.TMOTOR28_RADIUS_M,
        root_cutout_m=blades.TMOTOR28_HUB_M,
        blade_stations=tuple(
            BladeStation(r_m=r, chord_m=c, twist_deg=t)
            for r, c, t in zip(
                blades.TMOTOR28_R_M,
                blades.TMOTOR28_CHORD_M,
                blades.TMOTOR28_TWIST_DEG,
                strict=True,
            )
        ),
        zero_lift_angle_deg=0.0,
        blade_drag_coefficient=0.015,
        body_drag_coefficient_kg_per_m=0.1,
        battery_energy_wh=1.0,
    )


def _errors(drone: Drone, bench: BenchData) -> dict:
    thrust, torque = static_thrust_torque(drone, bench.omega_radps)
    et = (thrust - bench.thrust_n) / bench.thrust_n
    eq = (torque - bench.torque_nm) / bench.torque_nm
    return {
        "zero_lift_angle_deg": drone.zero_lift_angle_deg,
        "blade_drag_coefficient": drone.blade_drag_coefficient,
        "lift_slope_per_rad": drone.lift_slope_per_rad,
        "thrust_rms_relative_error": float(np.sqrt(np.mean(et**2))),
        "torque_rms_relative_error": float(np.sqrt(np.mean(eq**2))),
        "thrust_max_abs_relative_error": float(np.max(np.abs(et))),
        "torque_max_abs_relative_error": float(np.max(np.abs(eq))),
        "thrust_mean_relative_error": float(np.mean(et)),
        "torque_mean_relative_error": float(np.mean(eq)),
        "thrust_relative_error": et.tolist(),
        "torque_relative_error": eq.tolist(),
    }


def compare_bench(bench_csv: Path = BENCH_CSV) -> dict:
    """Errors of the uncalibrated and calibrated rotor against the bench, per rotor speed.

    Returns a JSON-ready dict: ``rotor_speed_rpm``, the measurements, and for each of
    ``uncalibrated`` (α0 = 0), ``calibrated`` (α0, c_d fitted) and
    ``calibrated_lift_slope`` (α0, c_d, a fitted) the fitted constants and the relative
    errors (model − measured)/measured.
    """
    bench = load_bench_csv(bench_csv)
    base = bench_drone()
    fit = fit_bench(base, bench)
    fit_a = fit_bench(base, bench, fit_lift_slope=True)
    return {
        "source": "T-Motor 28-inch propeller, static bench (pyBEMT project, MIT licence)",
        "rotor_speed_rpm": (bench.omega_radps * 60 / (2 * math.pi)).tolist(),
        "measured_thrust_n": np.asarray(bench.thrust_n).tolist(),
        "measured_torque_nm": np.asarray(bench.torque_nm).tolist(),
        "uncalibrated": _errors(base, bench),
        "calibrated": _errors(fit.drone, bench),
        "calibrated_lift_slope": _errors(fit_a.drone, bench),
    }

"""Calibration against the T-Motor 28" bench data (pyBEMT project)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from energy import Drone
from energy.calibration import BenchData, fit_bench, load_bench_csv, static_thrust_torque
from energy.presets.calibrated import TMOTOR28_BLADE_DRAG, TMOTOR28_ZERO_LIFT_DEG

ROOT = Path(__file__).resolve().parents[1]
BENCH_CSV = ROOT / "energy" / "data" / "tmotor28" / "tmotor28_data.csv"
BENCH_DRONE = ROOT / "examples" / "tmotor28_bench.json"


@pytest.fixture(scope="module")
def bench() -> BenchData:
    return load_bench_csv(BENCH_CSV)


@pytest.fixture(scope="module")
def drone() -> Drone:
    return Drone.model_validate_json(BENCH_DRONE.read_text())


def test_bench_file_covers_the_published_speed_range(bench):
    rpm = bench.omega_radps * 60 / (2 * np.pi)
    assert rpm.min() == pytest.approx(1006, abs=1) and rpm.max() == pytest.approx(3223, abs=1)
    assert len(bench.omega_radps) == 30


def test_flat_plate_sections_underpredict_thrust_by_about_a_third(bench, drone):
    thrust, _ = static_thrust_torque(drone, bench.omega_radps)
    shortfall = 1 - np.mean(thrust / bench.thrust_n)
    assert 0.25 < shortfall < 0.45


def test_calibration_fits_thrust_and_torque_within_5_percent_rms(bench, drone):
    result = fit_bench(drone, bench)
    assert result.thrust_rms_rel_before > 0.25
    assert result.thrust_rms_rel_after < 0.05
    assert result.torque_rms_rel_after < 0.05
    # Cambered sections: negative zero-lift angle, physical profile drag.
    assert -8 < result.zero_lift_angle_deg < 0
    assert 0.005 < result.blade_drag_coefficient < 0.05
    # No point is far off: the worst is the slowest (lowest Reynolds number, where a
    # constant c_d is least apt), at about 11 %.
    t, q = static_thrust_torque(result.drone, bench.omega_radps)
    assert np.max(np.abs(t / bench.thrust_n - 1)) < 0.15
    assert np.max(np.abs(q / bench.torque_nm - 1)) < 0.15


def test_preset_constants_are_the_rounded_fit(bench, drone):
    result = fit_bench(drone, bench)
    assert result.zero_lift_angle_deg == pytest.approx(TMOTOR28_ZERO_LIFT_DEG, abs=0.01)
    assert result.blade_drag_coefficient == pytest.approx(TMOTOR28_BLADE_DRAG, abs=1e-4)


def test_fitting_the_lift_slope_does_not_worsen_the_fit(bench, drone):
    two = fit_bench(drone, bench)
    three = fit_bench(drone, bench, fit_lift_slope=True)
    cost = lambda r: r.thrust_rms_rel_after**2 + r.torque_rms_rel_after**2  # noqa: E731
    assert cost(three) <= cost(two) + 1e-9
    assert 2.0 <= three.lift_slope_per_rad <= 2 * np.pi


def test_fit_recovers_known_constants_from_synthetic_data(drone):
    truth = drone.model_copy(update={"zero_lift_angle_deg": -2.5, "blade_drag_coefficient": 0.03})
    omega = np.linspace(100, 350, 12)
    t, q = static_thrust_torque(truth, omega)
    result = fit_bench(drone, BenchData(omega, t, q))
    assert result.zero_lift_angle_deg == pytest.approx(-2.5, abs=1e-4)
    assert result.blade_drag_coefficient == pytest.approx(0.03, rel=1e-4)


def test_bad_bench_data_is_rejected(tmp_path):
    with pytest.raises(ValueError, match="> 0"):
        BenchData(np.array([1.0, 2.0]), np.array([1.0, -1.0]), np.array([1.0, 1.0]))
    bad = tmp_path / "bench.csv"
    bad.write_text("speed,force\n1,2\n3,4\n")
    with pytest.raises(ValueError, match="need columns"):
        load_bench_csv(bad)


def test_calibrate_command_prints_the_fit_and_writes_the_drone(tmp_path):
    out = tmp_path / "calibrated.json"
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "app.cli.main",
            "calibrate",
            str(BENCH_CSV),
            "--drone",
            str(BENCH_DRONE),
            "--write",
            str(out),
        ],
        capture_output=True,
        text=True,
        cwd=ROOT,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr
    report = json.loads(proc.stdout)
    assert report["thrust_rms_rel_after"] < 0.05 and report["torque_rms_rel_after"] < 0.05
    saved = Drone.model_validate_json(out.read_text())
    assert saved.zero_lift_angle_deg == pytest.approx(report["zero_lift_angle_deg"])


def test_calibrate_command_rejects_unusable_bench_data(tmp_path):
    bad = tmp_path / "bench.csv"
    bad.write_text("nothing here\n")
    proc = subprocess.run(
        [sys.executable, "-m", "app.cli.main", "calibrate", str(bad), "--drone", "m100"],
        capture_output=True,
        text=True,
        cwd=ROOT,
        check=False,
    )
    assert proc.returncode == 2
    assert json.loads(proc.stderr)["status"] == 400
    assert "Traceback" not in proc.stderr

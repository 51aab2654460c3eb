"""Fit blade-section constants to static (hover-stand) thrust and torque measurements.

On a bench the rotor does not move: v_x = v_z = 0, so the model reduces to momentum theory
v_i = √(T / 2ρπR²) and the azimuth-free blade-element thrust and torque. The fit adjusts
the section zero-lift angle α0 and profile drag c_d (optionally the lift slope a) by least
squares on the relative thrust and torque errors, so both quantities weigh alike over the
whole speed range.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.optimize import least_squares

from energy.drone import Drone
from energy.rotor import rotor_integrals


@dataclass(frozen=True, slots=True)
class BenchData:
    """Static test of one rotor: arrays of equal length, SI units."""

    omega_radps: np.ndarray
    thrust_n: np.ndarray
    torque_nm: np.ndarray

    def __post_init__(self) -> None:
        n = len(self.omega_radps)
        if n < 2 or len(self.thrust_n) != n or len(self.torque_nm) != n:
            raise ValueError(
                "bench data needs at least 2 rows with rotor speed, thrust and torque each"
            )
        for name in ("omega_radps", "thrust_n", "torque_nm"):
            values = np.asarray(getattr(self, name), dtype=float)
            if not np.all(np.isfinite(values)) or np.any(values <= 0):
                raise ValueError(f"bench column {name} must hold finite numbers > 0")


@dataclass(frozen=True, slots=True)
class CalibrationResult:
    """Fitted constants, the calibrated drone, and the fit's errors before and after."""

    drone: Drone
    zero_lift_angle_deg: float
    blade_drag_coefficient: float
    lift_slope_per_rad: float
    thrust_rms_rel_before: float
    torque_rms_rel_before: float
    thrust_rms_rel_after: float
    torque_rms_rel_after: float


_OMEGA_KEYS = ("omega", "omega_radps")
_RPM_KEYS = ("rpm",)
_THRUST_KEYS = ("t(n)", "thrust_n")
_TORQUE_KEYS = ("q(nm)", "torque_nm")


def load_bench_csv(path: str | Path) -> BenchData:
    """Read a bench CSV (``;`` or ``,`` separated) with rotor speed, thrust and torque.

    Accepted headers (case-insensitive): ``omega`` or ``omega_radps`` (rad/s) or ``RPM``;
    ``T(N)`` or ``thrust_n``; ``Q(Nm)`` or ``torque_nm``. The T-Motor 28" file of the pyBEMT
    project (``energy/data/tmotor28/tmotor28_data.csv``) has this form.
    """
    text = Path(path).read_text(encoding="utf-8-sig")
    delimiter = ";" if text.count(";") > text.count(",") else ","
    rows = [
        r for r in csv.reader(text.splitlines(), delimiter=delimiter) if any(c.strip() for c in r)
    ]
    if len(rows) < 3:
        raise ValueError(f"{path}: a header and at least 2 data rows are needed")
    header = [h.strip().lower() for h in rows[0]]

    def column(keys: tuple[str, ...]) -> int | None:
        for k in keys:
            if k in header:
                return header.index(k)
        return None

    i_omega, i_rpm = column(_OMEGA_KEYS), column(_RPM_KEYS)
    i_thrust, i_torque = column(_THRUST_KEYS), column(_TORQUE_KEYS)
    if (i_omega is None and i_rpm is None) or i_thrust is None or i_torque is None:
        raise ValueError(
            f"{path}: need columns for rotor speed (omega or RPM), thrust (T(N)) and torque "
            f"(Q(Nm)); found {rows[0]}"
        )
    data = np.array(
        [
            [float(r[i]) for i in (i_omega if i_omega is not None else i_rpm, i_thrust, i_torque)]
            for r in rows[1:]
        ]
    )
    omega = data[:, 0] if i_omega is not None else data[:, 0] * 2 * math.pi / 60
    return BenchData(omega_radps=omega, thrust_n=data[:, 1], torque_nm=data[:, 2])


def static_thrust_torque(drone: Drone, omega_radps: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Thrust (N) and torque (N·m) of one of ``drone``'s rotors on a static bench.

    With v_i = √(T/2ρA) the blade-element thrust T = K(A₂ω² − A₁ω v_i) is a quadratic in
    √T, solved in closed form.
    """
    omega = np.asarray(omega_radps, dtype=float)
    ints = rotor_integrals(drone)
    rho = drone.air_density_kg_per_m3
    area = math.pi * drone.rotor_radius_m**2
    k = 0.5 * drone.blades_per_rotor * rho * drone.lift_slope_per_rad
    b = k * ints.thrust_c_r_m3 * omega / math.sqrt(2 * rho * area)
    c = k * ints.thrust_c_theta_r2_m4 * omega**2
    root_t = 0.5 * (-b + np.sqrt(np.maximum(b**2 + 4 * c, 0.0)))
    thrust = np.maximum(root_t, 0.0) ** 2
    vi = np.sqrt(thrust / (2 * rho * area))
    torque = (
        0.5
        * drone.blades_per_rotor
        * rho
        * (
            drone.lift_slope_per_rad
            * (vi * omega * ints.torque_c_theta_r2_m4 - vi**2 * ints.torque_c_r_m3)
            + drone.blade_drag_coefficient * omega**2 * ints.torque_c_r3_m5
        )
    )
    return thrust, torque


def _rms_rel(model: np.ndarray, measured: np.ndarray) -> float:
    return float(np.sqrt(np.mean(((model - measured) / measured) ** 2)))


def fit_bench(drone: Drone, bench: BenchData, fit_lift_slope: bool = False) -> CalibrationResult:
    """Fit ``zero_lift_angle_deg`` and ``blade_drag_coefficient`` (and optionally
    ``lift_slope_per_rad``) of ``drone``'s blade to ``bench``.

    Parameters
    ----------
    drone
        Drone whose rotor geometry (radius, cut-out, stations, blade count) was tested.
    bench
        Measured static thrust and torque against rotor speed.
    fit_lift_slope
        Also fit the lift-curve slope a (bounded to 2-2π per rad).

    Returns
    -------
    CalibrationResult
        The drone with the fitted constants and the RMS relative errors before and after.
    """

    def with_params(p: np.ndarray) -> Drone:
        update = {"zero_lift_angle_deg": float(p[0]), "blade_drag_coefficient": float(p[1])}
        if fit_lift_slope:
            update["lift_slope_per_rad"] = float(p[2])
        # model_validate re-checks the bounds the fit must respect.
        return Drone.model_validate({**drone.model_dump(), **update})

    def residuals(p: np.ndarray) -> np.ndarray:
        t, q = static_thrust_torque(with_params(p), bench.omega_radps)
        return np.concatenate(
            ((t - bench.thrust_n) / bench.thrust_n, (q - bench.torque_nm) / bench.torque_nm)
        )

    x0 = [drone.zero_lift_angle_deg, max(drone.blade_drag_coefficient, 1e-3)]
    lower, upper = [-15.0, 0.0], [15.0, 0.2]
    if fit_lift_slope:
        x0.append(drone.lift_slope_per_rad)
        lower.append(2.0)
        upper.append(2 * math.pi)
    fit = least_squares(residuals, x0, bounds=(lower, upper), x_scale="jac")
    fitted = with_params(fit.x)
    t0, q0 = static_thrust_torque(drone, bench.omega_radps)
    t1, q1 = static_thrust_torque(fitted, bench.omega_radps)
    return CalibrationResult(
        drone=fitted,
        zero_lift_angle_deg=fitted.zero_lift_angle_deg,
        blade_drag_coefficient=fitted.blade_drag_coefficient,
        lift_slope_per_rad=fitted.lift_slope_per_rad,
        thrust_rms_rel_before=_rms_rel(t0, bench.thrust_n),
        torque_rms_rel_before=_rms_rel(q0, bench.torque_nm),
        thrust_rms_rel_after=_rms_rel(t1, bench.thrust_n),
        torque_rms_rel_after=_rms_rel(q1, bench.torque_nm),
    )

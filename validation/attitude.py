"""Airspeed and body drag from attitude: a force balance on the M100's cruise segments.

In steady level flight the rotor thrust carries the weight and balances the body drag, so
the thrust axis leans into the air-relative velocity by the tilt θ with

    C_BD · V_a² = m g tan θ,        V_g = V_a + W,

where V_a is the airspeed vector (along the horizontal part of the thrust axis), V_g the
ground velocity and W a steady wind. This is the model's own balance
(``energy.flight_state``: V = √(m g tan Θ / C_BD)), so C_BD found here is the one the model
needs. With k = 1/√C_BD the ground velocity is *linear* in the unknowns,

    V_g = k · û √(m g tan θ) + W_flight,

so one least-squares solve over every segment's mean vectors gives C_BD and one wind per
flight; nothing about power is used. Each segment's airspeed is then |V_g − W|.

Frames, as checked against the GPS track (``data/m100/README.md``): the quaternion rotates the
body frame (z up the thrust axis) into east-north-up, and the twist velocities are in the
body frame, so V_g = R(q)·v_twist (:func:`body_to_enu`); its vertical part tracks the GPS
climb rate (``tests/test_validation_frames.py``), the raw ``twist_linear_z`` does not.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from energy.constants import STANDARD_GRAVITY_MPS2


@dataclass(frozen=True, slots=True)
class SegmentAttitude:
    """What the force balance needs from one steady segment (means over its samples)."""

    flight_id: str
    total_mass_kg: float
    duration_s: float
    ground_east_mps: float
    ground_north_mps: float
    tilt_east: float
    """Mean of tan θ times the east part of the thrust axis' horizontal unit vector."""
    tilt_north: float
    anemometer_speed_mps: float
    heading_rad: float = 0.0
    """Mean yaw of the body x axis (rad, counter-clockwise from east); for the offset check."""


@dataclass(frozen=True, slots=True)
class AttitudeFit:
    """C_BD and a steady wind per flight from the force balance, with its checks."""

    body_drag_coefficient_kg_per_m: float
    wind_east_mps: dict[str, float]
    wind_north_mps: dict[str, float]
    airspeed_mps: np.ndarray
    """Per segment, in the order given: |V_g − W_flight|."""
    tilt_deg: np.ndarray
    residual_rms_mps: float
    """RMS of the fit's velocity residual (both components, duration-weighted)."""
    anemometer_slope: float
    anemometer_intercept_mps: float
    anemometer_correlation: float
    leave_one_flight_out_c_kg_per_m: dict[str, float]

    def wind_speed_mps(self, flight_id: str) -> float:
        return math.hypot(self.wind_east_mps[flight_id], self.wind_north_mps[flight_id])

    def wind_from_deg(self, flight_id: str) -> float:
        """Meteorological direction the wind blows FROM, degrees clockwise from north."""
        e, n = self.wind_east_mps[flight_id], self.wind_north_mps[flight_id]
        return math.degrees(math.atan2(-e, -n)) % 360.0


def tilt_components(
    qx: np.ndarray, qy: np.ndarray, qz: np.ndarray, qw: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """tan θ·û (east, north) and the yaw ψ (rad from east) of body-to-ENU quaternions."""
    # Third column of the rotation matrix: the body z (thrust) axis in east-north-up.
    zx = 2.0 * (qx * qz + qw * qy)
    zy = 2.0 * (qy * qz - qw * qx)
    zz = 1.0 - 2.0 * (qx * qx + qy * qy)
    yaw = np.arctan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))
    # tan θ · û = (z_x, z_y) / z_z: the horizontal specific force per unit weight.
    return zx / zz, zy / zz, yaw


def body_to_enu(
    qx: np.ndarray,
    qy: np.ndarray,
    qz: np.ndarray,
    qw: np.ndarray,
    vx: np.ndarray,
    vy: np.ndarray,
    vz: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Rotate body-frame vectors (the M100's ``twist_linear_*``) into east-north-up.

    Parameters
    ----------
    qx, qy, qz, qw
        Body-to-ENU attitude quaternions (any norm; normalised here).
    vx, vy, vz
        Body-frame components.

    Returns
    -------
    east, north, up
        The same vectors in east-north-up, R(q)·v.
    """
    n = np.sqrt(qx * qx + qy * qy + qz * qz + qw * qw)
    x, y, z, w = qx / n, qy / n, qz / n, qw / n
    east = (1 - 2 * (y * y + z * z)) * vx + 2 * (x * y - w * z) * vy + 2 * (x * z + w * y) * vz
    north = 2 * (x * y + w * z) * vx + (1 - 2 * (x * x + z * z)) * vy + 2 * (y * z - w * x) * vz
    up = 2 * (x * z - w * y) * vx + 2 * (y * z + w * x) * vy + (1 - 2 * (x * x + y * y)) * vz
    return east, north, up


def _design(segments: list[SegmentAttitude], flights: list[str]) -> tuple[np.ndarray, ...]:
    n = len(segments)
    x = np.zeros((2 * n, 1 + 2 * len(flights)))
    y = np.zeros(2 * n)
    g = STANDARD_GRAVITY_MPS2
    for k, s in enumerate(segments):
        tan = math.hypot(s.tilt_east, s.tilt_north)
        scale = math.sqrt(s.total_mass_kg * g * tan) / tan if tan > 0 else 0.0
        x[k, 0], x[n + k, 0] = s.tilt_east * scale, s.tilt_north * scale
        j = flights.index(s.flight_id)
        x[k, 1 + 2 * j] = x[n + k, 2 + 2 * j] = 1.0
        y[k], y[n + k] = s.ground_east_mps, s.ground_north_mps
    w = np.sqrt(np.tile([s.duration_s for s in segments], 2))
    return x, y, w


def _solve(segments: list[SegmentAttitude]) -> tuple[np.ndarray, list[str], np.ndarray]:
    flights = sorted({s.flight_id for s in segments})
    x, y, w = _design(segments, flights)
    sol, *_ = np.linalg.lstsq(x * w[:, None], y * w, rcond=None)
    if sol[0] <= 0:
        raise ValueError("attitude fit: the thrust axis does not lean into the motion")
    return sol, flights, (y - x @ sol)


def fit_body_drag(segments: list[SegmentAttitude]) -> AttitudeFit:
    """Fit C_BD and one steady wind per flight to the segments' attitude and velocity.

    Parameters
    ----------
    segments
        Steady level segments, at least two flights' worth (one wind per flight, one C_BD).

    Returns
    -------
    AttitudeFit
        C_BD (kg/m), each flight's wind, each segment's airspeed and tilt, the velocity
        residual, the anemometer's agreement with the airspeed (anemometer ≈ slope·V_a +
        intercept) and C_BD refitted with each flight left out (its stability).
    """
    if len({s.flight_id for s in segments}) < 2:
        raise ValueError("attitude fit needs segments from at least two flights")
    sol, flights, resid = _solve(segments)
    k = float(sol[0])
    we = {f: float(sol[1 + 2 * j]) for j, f in enumerate(flights)}
    wn = {f: float(sol[2 + 2 * j]) for j, f in enumerate(flights)}
    airspeed = np.array(
        [math.hypot(s.ground_east_mps - we[s.flight_id], s.ground_north_mps - wn[s.flight_id])
         for s in segments]
    )
    tilt = np.degrees(np.arctan(np.hypot([s.tilt_east for s in segments],
                                         [s.tilt_north for s in segments])))
    dur = np.tile([s.duration_s for s in segments], 2)
    anem = np.array([s.anemometer_speed_mps for s in segments])
    slope, intercept = np.polyfit(airspeed, anem, 1)
    lofo = {}
    for f in flights:
        rest = [s for s in segments if s.flight_id != f]
        if len({s.flight_id for s in rest}) >= 2:
            lofo[f] = float(1.0 / _solve(rest)[0][0] ** 2)
    return AttitudeFit(
        body_drag_coefficient_kg_per_m=1.0 / k**2,
        wind_east_mps=we,
        wind_north_mps=wn,
        airspeed_mps=airspeed,
        tilt_deg=tilt,
        residual_rms_mps=float(np.sqrt(np.average(resid**2, weights=dur) * 2)),
        anemometer_slope=float(slope),
        anemometer_intercept_mps=float(intercept),
        anemometer_correlation=float(np.corrcoef(airspeed, anem)[0, 1]),
        leave_one_flight_out_c_kg_per_m=lofo,
    )


def fit_with_tilt_offset(segments: list[SegmentAttitude]) -> dict[str, float]:
    """The same balance with a constant attitude-sensor offset b (body frame) fitted too.

    A level-mounting error of the attitude sensor adds R(ψ)·b to every measured tan θ·û.
    This non-linear fit (C_BD, b, winds) says how far such an offset could move C_BD; it
    is a sensitivity check, not the preset's value: with one more freedom the residual
    always falls.

    Returns
    -------
    dict
        ``body_drag_coefficient_kg_per_m``, ``offset_deg`` (the offset's tilt) and
        ``residual_rms_mps``.
    """
    from scipy.optimize import least_squares

    sol, flights, _ = _solve(segments)
    g = STANDARD_GRAVITY_MPS2
    mg = np.array([s.total_mass_kg * g for s in segments])
    f0 = np.array([complex(s.tilt_east, s.tilt_north) for s in segments])
    turn = np.exp(1j * np.array([s.heading_rad for s in segments]))
    vg = np.array([complex(s.ground_east_mps, s.ground_north_mps) for s in segments])
    j = np.array([flights.index(s.flight_id) for s in segments])
    w = np.sqrt([s.duration_s for s in segments])

    def residuals(p: np.ndarray) -> np.ndarray:
        f = f0 + turn * complex(p[1], p[2])
        va = p[0] * np.sqrt(mg * np.abs(f)) * f / np.abs(f)
        wind = p[3::2] + 1j * p[4::2]
        r = (vg - va - wind[j]) * w
        return np.concatenate([r.real, r.imag])

    start = np.concatenate([[sol[0], 0.0, 0.0], sol[1:]])
    fit = least_squares(residuals, start, x_scale="jac")
    r = fit.fun
    return {
        "body_drag_coefficient_kg_per_m": float(1.0 / fit.x[0] ** 2),
        "offset_deg": float(np.degrees(np.arctan(math.hypot(fit.x[1], fit.x[2])))),
        "residual_rms_mps": float(np.sqrt(2 * np.sum(r**2) / (2 * np.sum(w**2)))),
    }

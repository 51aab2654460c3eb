"""Measured blade geometries, scaled to a preset's propeller.

Sources
-------
- T-Motor 28-inch propeller (``energy/data/tmotor28/tmotor28.ini``): the open-source pyBEMT project
  (MIT licence), radius 0.3556 m, hub 0.03 m, 2 blades; its bench thrust and torque are in
  ``energy/data/tmotor28/tmotor28_data.csv``.
- DJI 9450 propeller (``energy/data/dji9450_*.csv``): the FLOWUnsteady rotor database
  (MIT licence), tip radius 0.12 m, hub 0.018 m, 2 blades. Its r/R = 0 is the hub end, so
  station x maps to r = R0 + x·(R − R0).

Scaling a geometry to another diameter keeps twist and c/R: a geometrically similar
propeller. That similarity is an assumption of every preset that uses it.

A propeller's nominal pitch P (the "4.5" of a 13x4.5 propeller) is, by the usual
convention, the advance per turn of the blade at 75 % radius: tan θ(0.75R) = P/(2π·0.75R).
:func:`pitched_stations` keeps a measured blade's chord and the shape of its twist and
shifts the twist so that this holds, for propellers whose diameter and pitch are published
but whose blade is not.
"""

from __future__ import annotations

import numpy as np

TMOTOR28_RADIUS_M = 0.3556
TMOTOR28_HUB_M = 0.03
TMOTOR28_R_M = (0.07112, 0.10668, 0.14224, 0.1778, 0.21336, 0.24892, 0.28448, 0.32004)
TMOTOR28_CHORD_M = (0.056, 0.07, 0.07, 0.065, 0.058, 0.05, 0.043, 0.034)
TMOTOR28_TWIST_DEG = (19.6, 17.9, 14.4, 11.6, 9.7, 8.4, 7.2, 6.7)

DJI9450_RADIUS_M = 0.12
DJI9450_HUB_M = 0.018
DJI9450_CHORD_X = (
    0.0,
    0.0594203,
    0.118116,
    0.176812,
    0.235507,
    0.294203,
    0.352899,
    0.412319,
    0.471014,
    0.52971,
    0.588406,
    0.647101,
    0.706522,
    0.764493,
    0.823913,
    0.881884,
    0.941304,
    1.0,
)
DJI9450_CHORD_PER_R = (
    0.17716,
    0.217901,
    0.248148,
    0.255556,
    0.240741,
    0.221605,
    0.204321,
    0.190123,
    0.178395,
    0.166049,
    0.154938,
    0.143827,
    0.133333,
    0.123457,
    0.114815,
    0.106173,
    0.095679,
    0.054321,
)
DJI9450_TWIST_X = (
    0.0,
    0.0246734,
    0.0507983,
    0.0783745,
    0.116836,
    0.175617,
    0.233672,
    0.318578,
    0.411466,
    0.470247,
    0.529028,
    0.597242,
    0.689405,
    0.72061,
    0.824383,
    0.880987,
    0.941945,
    1.0,
)
DJI9450_TWIST_DEG = (
    16.7037,
    17.6296,
    18.5926,
    19.5556,
    20.8519,
    21.1111,
    20.0741,
    17.8889,
    15.9259,
    15.037,
    14.0741,
    12.8519,
    11.2963,
    10.8889,
    9.77778,
    9.66667,
    9.92593,
    8.37037,
)


def tmotor28_stations(radius_m: float) -> tuple[float, list[dict[str, float]]]:
    """T-Motor 28" stations scaled to tip radius ``radius_m``: (root cut-out, stations)."""
    k = radius_m / TMOTOR28_RADIUS_M
    stations = [
        {"r_m": r * k, "chord_m": c * k, "twist_deg": t}
        for r, c, t in zip(TMOTOR28_R_M, TMOTOR28_CHORD_M, TMOTOR28_TWIST_DEG, strict=True)
    ]
    return TMOTOR28_HUB_M * k, stations


def dji9450_stations(radius_m: float) -> tuple[float, list[dict[str, float]]]:
    """DJI 9450 stations scaled to tip radius ``radius_m``: (root cut-out, stations).

    Chord and twist are tabulated at different r/R; both are merged onto the union of
    stations by linear interpolation, which is the model's own interpolation.
    """
    k = radius_m / DJI9450_RADIUS_M
    hub = DJI9450_HUB_M * k
    x = np.union1d(DJI9450_CHORD_X, DJI9450_TWIST_X)
    chord_per_r = np.interp(x, DJI9450_CHORD_X, DJI9450_CHORD_PER_R)
    twist = np.interp(x, DJI9450_TWIST_X, DJI9450_TWIST_DEG)
    stations = [
        {
            "r_m": float(hub + xi * (radius_m - hub)),
            "chord_m": float(c * radius_m),
            "twist_deg": float(t),
        }
        for xi, c, t in zip(x, chord_per_r, twist, strict=True)
    ]
    stations[-1]["r_m"] = radius_m  # exact tip, free of rounding
    return hub, stations


def pitched_stations(
    radius_m: float, pitch_m: float
) -> tuple[float, list[dict[str, float]]]:
    """T-Motor 28" stations scaled to ``radius_m``, twist shifted to nominal pitch ``pitch_m``.

    The chord (c/R) and the twist's radial shape are the measured T-Motor 28"'s; a constant
    angle is added to the twist so that the blade angle at 0.75R is atan(P / (2π·0.75R)).
    The T-Motor 28" itself has P/D ≈ 0.32 by this definition, so shifts stay small for
    low-pitch multirotor propellers.
    """
    hub, stations = tmotor28_stations(radius_m)
    r75 = 0.75 * radius_m
    twist75 = float(
        np.interp(r75, [s["r_m"] for s in stations], [s["twist_deg"] for s in stations])
    )
    shift = np.degrees(np.arctan(pitch_m / (2 * np.pi * r75))) - twist75
    return hub, [{**s, "twist_deg": float(s["twist_deg"] + shift)} for s in stations]

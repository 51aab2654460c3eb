"""The M100 twist velocities are body-frame: rotated by the attitude, their vertical part
tracks the GPS climb rate; read raw, it does not (issue 19)."""

from __future__ import annotations

import csv

import numpy as np

from validation import flights
from validation.attitude import body_to_enu


def _climb_pairs():
    records = flights.load_flights()
    gps = np.concatenate([flights.gps_climb_rate_mps(r, 0.5) for r in records])
    rotated = np.concatenate([r.vertical_mps for r in records])
    return gps, rotated


def test_rotated_vertical_velocity_tracks_the_gps_climb_rate():
    gps, rotated = _climb_pairs()
    assert np.corrcoef(rotated, gps)[0, 1] > 0.6
    assert np.sqrt(np.mean((rotated - gps) ** 2)) < 0.25


def test_raw_twist_z_does_not_track_the_climb_rate():
    # The same rows in the same order as load_flights (sorted by flight, then time).
    gps, _ = _climb_pairs()
    rows: dict[str, list[dict[str, str]]] = {}
    with flights.DATA_PATH.open(encoding="utf-8") as f:
        for row in csv.DictReader(f):
            rows.setdefault(row["flight"], []).append(row)
    raw = []
    for fid in sorted(rows):
        t = np.array([float(r["time"]) for r in rows[fid]])
        z = np.array([float(r["twist_linear_z"]) for r in rows[fid]])
        raw.append(z[np.argsort(t, kind="stable")])
    raw = np.concatenate(raw)
    assert np.corrcoef(raw, gps)[0, 1] < 0.3
    assert np.sqrt(np.mean((raw - gps) ** 2)) > 1.0


def test_body_to_enu_is_a_rotation():
    rng = np.random.default_rng(0)
    q = rng.normal(size=(4, 50))
    v = rng.normal(size=(3, 50))
    e, n, u = body_to_enu(*q, *v)
    assert np.allclose(np.sqrt(e**2 + n**2 + u**2), np.linalg.norm(v, axis=0), rtol=1e-12)
    # A yaw of 90 deg about up turns body x into north.
    s = np.sqrt(0.5)
    e, n, u = body_to_enu(0.0, 0.0, s, s, 1.0, 0.0, 0.0)
    assert abs(e) < 1e-12 and abs(n - 1.0) < 1e-12 and abs(u) < 1e-12

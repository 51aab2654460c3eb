"""The model against eight DJI Matrice 100 cruise flights (Rodrigues et al. 2021).

For each flight, steady cruise segments are found (level, near-constant ground speed, long
enough), their mean electrical power is measured, and the model's power for the ``m100``
preset at the same total mass and *airspeed* is compared with it. The airspeed comes from
the attitude force balance (:mod:`validation.attitude`); ground speed and the
anemometer's speed are compared too, for reference.

What the data's columns mean, as checked against the GPS track (see ``data/m100/README.md``):
``twist_linear_x/y/z`` are velocities in the body frame. Rotated by the attitude quaternion
(:func:`validation.attitude.body_to_enu`) they give the ground velocity in
east-north-up: the horizontal part is the ground speed, the vertical part tracks the GPS
climb rate (``tests/test_validation_frames.py``). The raw ``twist_linear_z`` reads about
2 m/s in level cruise because it is V·sin θ along the tilted body axis. Level flight is
judged from the GPS altitude ``position_z``.

The measurement is electrical power, P_elec = P_shaft / η + P_avionics with η the motor and
speed-controller efficiency (the propeller is in the model) and a constant avionics power.
Only these two level terms are fitted to power (:func:`fit_level_terms`); the held-out error
fits them on all flights but one and predicts that one. The table of η and avionics values
shows how the errors move with both.
"""

from __future__ import annotations

import csv
from collections import defaultdict
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from energy import Drone, flight_state, pitch_for_speed
from validation.attitude import (
    SegmentAttitude,
    body_to_enu,
    fit_body_drag,
    fit_with_tilt_offset,
    tilt_components,
)

DATA_PATH = Path(__file__).parent / "data" / "m100" / "cruise_flights_268-277.csv"

# Rodrigues et al. (2021): the M100 with its battery and sensor package weighed 3.715 kg.
M100_MASS_KG = 3.715

# The η × avionics grid of the sensitivity table.
SENSITIVITY_EFFICIENCIES = (0.6, 0.7, 0.75, 0.8, 0.9, 1.0)
SENSITIVITY_AVIONICS_W = (0.0, 20.0, 40.0, 60.0, 80.0)

# A subset with two payloads at each of the two speeds flown with 0 g: enough for --quick.
QUICK_FLIGHTS = ("270", "271", "272", "273")


@dataclass(frozen=True, slots=True)
class CruiseCriteria:
    """What counts as steady cruise (all thresholds SI).

    A sample qualifies when its ground speed is at least ``min_speed_mps`` and the GPS
    altitude rate is within ``max_climb_rate_mps``; a segment is a run of qualifying samples
    whose ground speed stays within ``speed_band_mps`` of the run's median, trimmed by
    ``trim_s`` at both ends (acceleration transients) and at least ``min_duration_s`` long.
    """

    min_speed_mps: float = 2.0
    max_climb_rate_mps: float = 0.5
    speed_band_mps: float = 1.0
    min_duration_s: float = 6.0
    trim_s: float = 1.0
    max_gap_s: float = 1.0
    climb_window_s: float = 1.0


@dataclass(frozen=True, slots=True)
class FlightRecord:
    """One flight's samples, time-ordered (SI units)."""

    flight_id: str
    payload_kg: float
    time_s: np.ndarray
    ground_speed_mps: np.ndarray
    altitude_m: np.ndarray
    anemometer_speed_mps: np.ndarray
    power_w: np.ndarray
    ground_east_mps: np.ndarray | None = None
    ground_north_mps: np.ndarray | None = None
    tilt_east: np.ndarray | None = None
    """tan θ times the east part of the thrust axis' horizontal direction (see attitude.py)."""
    tilt_north: np.ndarray | None = None
    heading_rad: np.ndarray | None = None
    """Yaw of the body x axis, radians counter-clockwise from east."""
    vertical_mps: np.ndarray | None = None
    """Up component of the rotated twist velocity (m/s)."""


@dataclass(frozen=True, slots=True)
class Segment:
    """A steady cruise segment: means over its samples."""

    flight_id: str
    payload_kg: float
    start_s: float
    duration_s: float
    samples: int
    ground_speed_mps: float
    ground_speed_std_mps: float
    anemometer_speed_mps: float
    climb_rate_mps: float
    power_w: float
    power_std_w: float
    ground_east_mps: float = 0.0
    ground_north_mps: float = 0.0
    tilt_east: float = 0.0
    tilt_north: float = 0.0
    heading_rad: float = 0.0


def load_flights(
    path: Path = DATA_PATH, flight_ids: tuple[str, ...] | None = None
) -> list[FlightRecord]:
    """Read the (column-reduced) M100 cruise-flight CSV, one record per flight."""
    rows: dict[str, list[dict[str, str]]] = defaultdict(list)
    with path.open(encoding="utf-8") as f:
        for row in csv.DictReader(f):
            if flight_ids is None or row["flight"] in flight_ids:
                rows[row["flight"]].append(row)
    records = []
    for fid in sorted(rows):
        rs = rows[fid]

        def col(name: str, rs: list[dict[str, str]] = rs) -> np.ndarray:
            return np.array([float(r[name]) for r in rs])

        order = np.argsort(col("time"), kind="stable")
        tilt_e, tilt_n, yaw = tilt_components(
            *(col(f"orientation_{a}") for a in "xyzw")
        )
        # The twist velocities are in the body frame: rotate by the attitude into ENU.
        east, north, up = body_to_enu(
            *(col(f"orientation_{a}") for a in "xyzw"),
            *(col(f"twist_linear_{a}") for a in "xyz"),
        )
        payloads = {r["payload"] for r in rs}
        if len(payloads) != 1:
            raise ValueError(f"flight {fid} has several payloads: {sorted(payloads)}")
        records.append(
            FlightRecord(
                flight_id=fid,
                payload_kg=float(payloads.pop()) / 1000.0,
                time_s=col("time")[order],
                ground_speed_mps=np.hypot(east, north)[order],
                altitude_m=col("position_z")[order],
                anemometer_speed_mps=col("wind_speed")[order],
                power_w=col("y")[order],
                ground_east_mps=east[order],
                ground_north_mps=north[order],
                vertical_mps=up[order],
                tilt_east=tilt_e[order],
                tilt_north=tilt_n[order],
                heading_rad=yaw[order],
            )
        )
    return records


def _runs(mask: np.ndarray, time_s: np.ndarray, max_gap_s: float) -> list[np.ndarray]:
    """Index arrays of the contiguous True runs of ``mask`` (a time gap also breaks a run)."""
    runs: list[np.ndarray] = []
    current: list[int] = []
    for i in range(mask.size):
        if mask[i] and (not current or time_s[i] - time_s[current[-1]] <= max_gap_s):
            current.append(i)
            continue
        if current:
            runs.append(np.array(current))
        current = [i] if mask[i] else []
    if current:
        runs.append(np.array(current))
    return runs


def gps_climb_rate_mps(record: FlightRecord, window_s: float = 1.0) -> np.ndarray:
    """Climb rate from the GPS altitude over ±``window_s`` (m/s): the altitude is noisy
    sample to sample, so the rate is a centred difference over the window."""
    t, w = record.time_s, window_s
    z_ahead = np.interp(t + w, t, record.altitude_m)
    z_behind = np.interp(t - w, t, record.altitude_m)
    return (z_ahead - z_behind) / (np.minimum(t + w, t[-1]) - np.maximum(t - w, t[0]))


def find_segments(record: FlightRecord, criteria: CruiseCriteria | None = None) -> list[Segment]:
    """Steady cruise segments of one flight (see :class:`CruiseCriteria`)."""
    c = criteria or CruiseCriteria()
    t, v = record.time_s, record.ground_speed_mps
    climb = gps_climb_rate_mps(record, c.climb_window_s)
    candidate = (v >= c.min_speed_mps) & (np.abs(climb) <= c.max_climb_rate_mps)
    segments = []
    for run in _runs(candidate, t, c.max_gap_s):
        # Two passes: the second median is that of the samples the first one kept.
        keep = run
        for _ in range(2):
            if keep.size == 0:
                break
            keep = keep[np.abs(v[keep] - np.median(v[keep])) <= c.speed_band_mps]
        inside = np.zeros(t.size, dtype=bool)
        inside[keep] = True
        for sub in _runs(inside, t, c.max_gap_s):
            t0, t1 = t[sub[0]] + c.trim_s, t[sub[-1]] - c.trim_s
            sub = sub[(t[sub] >= t0) & (t[sub] <= t1)]
            if sub.size < 3 or t[sub[-1]] - t[sub[0]] < c.min_duration_s:
                continue
            # Time-weighted means: the logger's sample interval is not uniform.
            dt = np.gradient(t[sub])

            def mean(x: np.ndarray, dt: np.ndarray = dt) -> float:
                return float(np.sum(x * dt) / np.sum(dt))

            segments.append(
                Segment(
                    flight_id=record.flight_id,
                    payload_kg=record.payload_kg,
                    start_s=float(t[sub[0]]),
                    duration_s=float(t[sub[-1]] - t[sub[0]]),
                    samples=int(sub.size),
                    ground_speed_mps=mean(v[sub]),
                    ground_speed_std_mps=float(np.std(v[sub])),
                    anemometer_speed_mps=mean(record.anemometer_speed_mps[sub]),
                    climb_rate_mps=float(np.polyfit(t[sub], record.altitude_m[sub], 1)[0]),
                    power_w=mean(record.power_w[sub]),
                    power_std_w=float(np.std(record.power_w[sub])),
                    **_vector_means(record, sub, mean),
                )
            )
    return segments


def _vector_means(record: FlightRecord, sub: np.ndarray, mean) -> dict[str, float]:
    """Segment means of the velocity and tilt vectors (zero when the record has none)."""
    names = ("ground_east_mps", "ground_north_mps", "tilt_east", "tilt_north")
    out = {k: mean(getattr(record, k)[sub]) for k in names if getattr(record, k) is not None}
    if record.heading_rad is not None:
        # An angle's mean is the direction of the mean unit vector.
        h = record.heading_rad[sub]
        out["heading_rad"] = float(np.arctan2(mean(np.sin(h)), mean(np.cos(h))))
    return out


def shaft_power_w(drone: Drone, total_mass_kg: float, speed_mps: np.ndarray) -> np.ndarray:
    """The model's shaft power (W) in level flight at airspeed ``speed_mps``.

    The preset's own avionics power is taken off and its η multiplied back in, so that the
    electrical terms the validation fits are applied once, here, and visibly.
    """
    v = np.atleast_1d(np.asarray(speed_mps, dtype=float))
    state = flight_state(drone, total_mass_kg, pitch_for_speed(drone, total_mass_kg, v))
    if not np.all(state.feasible):
        raise ValueError(f"model infeasible at {total_mass_kg} kg for some of {v} m/s")
    electrical = np.asarray(np.real(state.power_w), dtype=float)
    return (electrical - drone.avionics_power_w) * drone.drivetrain_efficiency


def electrical_power_w(shaft_w: np.ndarray | float, efficiency: float, avionics_w: float):
    """P_elec = P_shaft / η + P_avionics (W)."""
    return np.asarray(shaft_w) / efficiency + avionics_w


def fit_level_terms(
    shaft_w: np.ndarray, measured_w: np.ndarray, duration_s: np.ndarray
) -> tuple[float, float]:
    """η and avionics power (W) from P_meas = P_shaft/η + P_av, duration-weighted.

    The two level terms are the only ones fitted to power: C_BD comes from attitude and the
    rotor from its geometry, so the fit cannot bend the speed dependence of the model.
    """
    x = np.column_stack([shaft_w, np.ones_like(shaft_w)])
    w = np.sqrt(duration_s)
    (inv_eta, p_av), *_ = np.linalg.lstsq(x * w[:, None], measured_w * w, rcond=None)
    if inv_eta <= 0:
        raise ValueError("power fit: measured power does not grow with the model's shaft power")
    return float(1.0 / inv_eta), float(p_av)


def _weighted_slope(x: np.ndarray, y: np.ndarray, w: np.ndarray) -> tuple[float, float]:
    """Weighted least-squares slope of y on x and its standard error."""
    xm, ym = np.average(x, weights=w), np.average(y, weights=w)
    sxx = np.sum(w * (x - xm) ** 2)
    slope = float(np.sum(w * (x - xm) * (y - ym)) / sxx)
    resid = y - ym - slope * (x - xm)
    dof = max(x.size - 2, 1)
    # Effective error with weights normalised to the number of segments.
    wn = w * x.size / np.sum(w)
    se = float(np.sqrt(np.sum(wn * resid**2) / dof / np.sum(wn * (x - xm) ** 2)))
    return slope, se


def speed_groups(speeds_mps: np.ndarray, gap_mps: float = 1.0) -> np.ndarray:
    """Group labels: sorted speeds split wherever consecutive ones differ by > ``gap_mps``."""
    order = np.argsort(speeds_mps)
    labels = np.empty(speeds_mps.size, dtype=int)
    group = 0
    for k, i in enumerate(order):
        if k and speeds_mps[i] - speeds_mps[order[k - 1]] > gap_mps:
            group += 1
        labels[i] = group
    return labels


def attitude_segments(segs: list[Segment], vehicle_mass_kg: float) -> list[SegmentAttitude]:
    """The force balance's view of the segments."""
    return [
        SegmentAttitude(
            flight_id=s.flight_id,
            total_mass_kg=vehicle_mass_kg + s.payload_kg,
            duration_s=s.duration_s,
            ground_east_mps=s.ground_east_mps,
            ground_north_mps=s.ground_north_mps,
            tilt_east=s.tilt_east,
            tilt_north=s.tilt_north,
            anemometer_speed_mps=s.anemometer_speed_mps,
            heading_rad=s.heading_rad,
        )
        for s in segs
    ]


def _summary(flights: dict[str, dict]) -> dict[str, float]:
    e = np.array([f["relative_error"] for f in flights.values()])
    return {
        "mean_relative_error": float(e.mean()),
        "rms_relative_error": float(np.sqrt(np.mean(e**2))),
        "max_abs_relative_error": float(np.max(np.abs(e))),
    }


def compare_flights(
    drone: Drone,
    records: list[FlightRecord],
    criteria: CruiseCriteria | None = None,
    vehicle_mass_kg: float = M100_MASS_KG,
) -> dict:
    """Segments, airspeed from attitude, per-flight errors, held-out errors, sensitivities.

    The model is compared at the airspeed of the attitude force balance
    (:mod:`validation.attitude`); ground and anemometer speed are reported beside it.
    Only η and avionics power are fitted to power, and the held-out error fits them on all
    flights but one and predicts that one.

    Returns a JSON-ready dict (SI units in every key); relative errors are
    (model − measured) / measured.
    """
    segs = [s for r in records for s in find_segments(r, criteria)]
    if not segs:
        raise ValueError("no steady cruise segment found")
    att = fit_body_drag(attitude_segments(segs, vehicle_mass_kg))
    mass = np.array([vehicle_mass_kg + s.payload_kg for s in segs])
    v_ground = np.array([s.ground_speed_mps for s in segs])
    v_anem = np.array([s.anemometer_speed_mps for s in segs])
    v_air = att.airspeed_mps
    p_meas = np.array([s.power_w for s in segs])
    dur = np.array([s.duration_s for s in segs])
    fid = np.array([s.flight_id for s in segs])

    def shaft_at(speeds: np.ndarray) -> np.ndarray:
        return np.array(
            [shaft_power_w(drone, m, v)[0] for m, v in zip(mass, speeds, strict=True)]
        )

    shaft_air, shaft_ground, shaft_anem = shaft_at(v_air), shaft_at(v_ground), shaft_at(v_anem)
    eta, p_av = drone.drivetrain_efficiency, drone.avionics_power_w
    model_air = electrical_power_w(shaft_air, eta, p_av)

    def per_flight(model: np.ndarray) -> dict[str, dict]:
        out = {}
        for r in records:
            i = np.flatnonzero(fid == r.flight_id)
            if i.size == 0:
                continue
            meas = float(np.average(p_meas[i], weights=dur[i]))
            mod = float(np.average(model[i], weights=dur[i]))
            out[r.flight_id] = {
                "payload_kg": r.payload_kg,
                "segments": int(i.size),
                "cruise_s": float(dur[i].sum()),
                "ground_speed_mps": float(np.average(v_ground[i], weights=dur[i])),
                "airspeed_mps": float(np.average(v_air[i], weights=dur[i])),
                "anemometer_speed_mps": float(np.average(v_anem[i], weights=dur[i])),
                "wind_speed_mps": att.wind_speed_mps(r.flight_id),
                "wind_from_deg": att.wind_from_deg(r.flight_id),
                "measured_power_w": meas,
                "model_power_w": mod,
                "relative_error": (mod - meas) / meas,
            }
        return out

    # Leave one flight out: η and avionics fitted on the others, this flight predicted.
    held_out: dict[str, dict] = {}
    for f in sorted(set(fid)):
        train = fid != f
        if np.unique(fid[train]).size < 2:
            continue
        eta_f, p_av_f = fit_level_terms(shaft_air[train], p_meas[train], dur[train])
        i = ~train
        meas = float(np.average(p_meas[i], weights=dur[i]))
        mod = float(np.average(electrical_power_w(shaft_air[i], eta_f, p_av_f), weights=dur[i]))
        held_out[f] = {
            "fitted_drivetrain_efficiency": eta_f,
            "fitted_avionics_power_w": p_av_f,
            "measured_power_w": meas,
            "model_power_w": mod,
            "relative_error": (mod - meas) / meas,
        }
    fit_eta, fit_p_av = fit_level_terms(shaft_air, p_meas, dur)
    fit_model = electrical_power_w(shaft_air, fit_eta, fit_p_av)
    baseline = baseline_held_out(mass, p_meas, dur, fid)
    held_errors = np.array([h["relative_error"] for h in held_out.values()])
    fold_eta = np.array([h["fitted_drivetrain_efficiency"] for h in held_out.values()])
    fold_av = np.array([h["fitted_avionics_power_w"] for h in held_out.values()])
    model_rms = float(np.sqrt(np.mean(held_errors**2)))

    # Payload sensitivity at similar airspeed: regress power on payload within speed groups,
    # measured and model alike (model at each segment's own airspeed and mass).
    groups = speed_groups(v_air)
    payload_rows = []
    for g in np.unique(groups):
        i = np.flatnonzero(groups == g)
        payloads = np.array([segs[k].payload_kg for k in i])
        if np.unique(payloads).size < 2:
            continue
        meas_slope, meas_se = _weighted_slope(payloads, p_meas[i], dur[i])
        model_slope, _ = _weighted_slope(payloads, model_air[i], dur[i])
        payload_rows.append(
            {
                "speed_min_mps": float(v_air[i].min()),
                "speed_max_mps": float(v_air[i].max()),
                "payloads_kg": sorted({float(p) for p in payloads}),
                "segments": int(i.size),
                "measured_w_per_kg": meas_slope,
                "measured_standard_error_w_per_kg": meas_se,
                "model_w_per_kg": model_slope,
                "ratio_model_to_measured": model_slope / meas_slope,
                "same_sign": bool(np.sign(model_slope) == np.sign(meas_slope)),
                "within_two_standard_errors": bool(abs(model_slope - meas_slope) <= 2 * meas_se),
            }
        )

    sensitivity = []
    for e in SENSITIVITY_EFFICIENCIES:
        for a in SENSITIVITY_AVIONICS_W:
            s = _summary(per_flight(electrical_power_w(shaft_air, e, a)))
            sensitivity.append({"drivetrain_efficiency": e, "avionics_power_w": a, **s})

    flights_air = per_flight(model_air)
    flights_fit = per_flight(fit_model)
    return {
        "vehicle_mass_kg": vehicle_mass_kg,
        "preset_drivetrain_efficiency": eta,
        "preset_avionics_power_w": p_av,
        "criteria": {k: getattr(criteria or CruiseCriteria(), k) for k in CruiseCriteria.__slots__},
        "attitude": {
            "body_drag_coefficient_kg_per_m": att.body_drag_coefficient_kg_per_m,
            "residual_rms_mps": att.residual_rms_mps,
            "leave_one_flight_out_c_kg_per_m": att.leave_one_flight_out_c_kg_per_m,
            "with_tilt_offset": fit_with_tilt_offset(attitude_segments(segs, vehicle_mass_kg)),
            "anemometer_slope": att.anemometer_slope,
            "anemometer_intercept_mps": att.anemometer_intercept_mps,
            "anemometer_correlation": att.anemometer_correlation,
            "wind_speed_mps": {f: att.wind_speed_mps(f) for f in sorted(att.wind_east_mps)},
            "wind_from_deg": {f: att.wind_from_deg(f) for f in sorted(att.wind_east_mps)},
        },
        "segments": [
            {
                "flight": s.flight_id,
                "payload_kg": s.payload_kg,
                "start_s": s.start_s,
                "duration_s": s.duration_s,
                "samples": s.samples,
                "ground_speed_mps": s.ground_speed_mps,
                "ground_speed_std_mps": s.ground_speed_std_mps,
                "airspeed_mps": float(v_air[k]),
                "tilt_deg": float(att.tilt_deg[k]),
                "anemometer_speed_mps": s.anemometer_speed_mps,
                "climb_rate_mps": s.climb_rate_mps,
                "measured_power_w": s.power_w,
                "measured_power_std_w": s.power_std_w,
                "model_power_airspeed_w": float(model_air[k]),
            }
            for k, s in enumerate(segs)
        ],
        "flights_airspeed": flights_air,
        "summary_airspeed": _summary(flights_air),
        "flights_ground_speed": per_flight(electrical_power_w(shaft_ground, eta, p_av)),
        "flights_anemometer_speed": per_flight(electrical_power_w(shaft_anem, eta, p_av)),
        "power_fit": {
            "drivetrain_efficiency": fit_eta,
            "avionics_power_w": fit_p_av,
            "rms_residual_w": float(np.sqrt(np.average((p_meas - fit_model) ** 2, weights=dur))),
            **{f"in_sample_{k}": v for k, v in _summary(flights_fit).items()},
        },
        "flights_held_out": held_out,
        "held_out_rms_relative_error": float(np.sqrt(np.mean(held_errors**2))),
        "held_out_max_abs_relative_error": float(np.max(np.abs(held_errors))),
        "baseline": baseline,
        "model_beats_baseline": bool(model_rms < baseline["held_out_rms_relative_error"]),
        "efficiency_across_folds": {
            "min": float(fold_eta.min()),
            "max": float(fold_eta.max()),
            "avionics_min_w": float(fold_av.min()),
            "avionics_max_w": float(fold_av.max()),
            # Across the leave-one-flight-out folds; near −1 means the data trade one
            # against the other: η and avionics power are not separately identifiable.
            "efficiency_avionics_correlation": float(np.corrcoef(fold_eta, fold_av)[0, 1]),
        },
        "fastest_airspeed_flown_mps": float(v_air.max()),
        "payload_sensitivity": payload_rows,
        "efficiency_sensitivity": sensitivity,
        "speed_trend": _speed_trend(segs, v_air, p_meas, model_air, dur),
    }


def baseline_held_out(
    mass_kg: np.ndarray, measured_w: np.ndarray, duration_s: np.ndarray, flight_ids: np.ndarray
) -> dict:
    """The physics-free baseline P = a + b·m^1.5 (no speed term), held out like the model.

    Fitted duration-weighted on all flights but one and predicting that one's mean power,
    exactly as the model's two level terms are: if it scores as well as the model, the
    flights do not test the model's speed dependence.
    """
    x = np.column_stack([np.ones_like(mass_kg), mass_kg**1.5])
    w = np.sqrt(duration_s)
    out: dict[str, dict] = {}
    for f in sorted(set(flight_ids)):
        train = flight_ids != f
        if np.unique(flight_ids[train]).size < 2:
            continue
        (a, b), *_ = np.linalg.lstsq(x[train] * w[train, None], measured_w[train] * w[train],
                                     rcond=None)
        i = ~train
        meas = float(np.average(measured_w[i], weights=duration_s[i]))
        mod = float(np.average(a + b * mass_kg[i] ** 1.5, weights=duration_s[i]))
        out[f] = {"a_w": float(a), "b_w_per_kg15": float(b), "measured_power_w": meas,
                  "model_power_w": mod, "relative_error": (mod - meas) / meas}
    errors = np.array([v["relative_error"] for v in out.values()])
    return {
        "formula": "P = a + b*m^1.5",
        "flights_held_out": out,
        "held_out_rms_relative_error": float(np.sqrt(np.mean(errors**2))),
        "held_out_max_abs_relative_error": float(np.max(np.abs(errors))),
    }


def _speed_trend(
    segs: list[Segment],
    v: np.ndarray,
    p_meas: np.ndarray,
    p_model: np.ndarray,
    dur: np.ndarray,
) -> list[dict]:
    """Power change from the slowest to the fastest speed group, per payload."""
    out = []
    groups = speed_groups(v)
    for payload in sorted({s.payload_kg for s in segs}):
        i = np.array([k for k, s in enumerate(segs) if s.payload_kg == payload])
        g = groups[i]
        if np.unique(g).size < 2:
            continue
        lo, hi = i[g == g.min()], i[g == g.max()]

        def avg(x: np.ndarray, j: np.ndarray) -> float:
            return float(np.average(x[j], weights=dur[j]))

        out.append(
            {
                "payload_kg": payload,
                "slow_speed_mps": avg(v, lo),
                "fast_speed_mps": avg(v, hi),
                "measured_change_w": avg(p_meas, hi) - avg(p_meas, lo),
                "model_change_w": avg(p_model, hi) - avg(p_model, lo),
            }
        )
    return out

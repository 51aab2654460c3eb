"""``droneroute validate --quick``: the figures' numbers against physically stated bounds.

One quick run (module-scoped) feeds every check; the bounds are what the physics or the
issue requires, not copies of the output.
"""

from __future__ import annotations

import copy
import dataclasses
import fnmatch
import importlib.util
import json
import math
import re
from pathlib import Path

import numpy as np
import pytest

from app.cli.main import main
from energy import PRESETS, get_drone
from energy.presets import rodrigues2021_m100
from validation import attitude, flights

# The page renderer is a development tool in tools/, not part of the package.
_PAGE_PY = Path(__file__).resolve().parents[1] / "tools" / "validation_page.py"
_spec = importlib.util.spec_from_file_location("validation_page", _PAGE_PY)
validation_page = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(validation_page)
how_many, render_page = validation_page.how_many, validation_page.render_page


@pytest.fixture(scope="module")
def quick(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict]:
    out = tmp_path_factory.mktemp("validation")
    # The page goes next to the output folder, so its figure links must step into it.
    page = out.with_suffix(".md")
    assert main(["validate", "--out", str(out), "--quick", "--page", str(page)]) == 0
    return out, json.loads((out / "validation.json").read_text(encoding="utf-8"))


def test_command_writes_figures_and_json(quick: tuple[Path, dict]) -> None:
    out, result = quick
    assert result["quick"] is True
    for name in result["figures"].values():
        data = (out / name).read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 10_000


def test_bench_calibration_within_5_percent(quick: tuple[Path, dict]) -> None:
    bench = quick[1]["bench"]
    # Issue bound: the calibrated propeller within 5 % RMS, thrust and torque.
    assert bench["calibrated"]["thrust_rms_relative_error"] < 0.05
    assert bench["calibrated"]["torque_rms_relative_error"] < 0.05
    # The spec: with α0 = 0 the model under-predicts thrust by about a third.
    assert 0.2 < -bench["uncalibrated"]["thrust_mean_relative_error"] < 0.45
    # A cambered section's zero-lift angle is negative, a few degrees.
    assert -8.0 < bench["calibrated"]["zero_lift_angle_deg"] < -1.0
    assert len(bench["calibrated"]["thrust_relative_error"]) == len(bench["rotor_speed_rpm"])


def test_baselines_fixed_power_of_mass_and_ours_not(quick: tuple[Path, dict]) -> None:
    lit = quick[1]["literature"]
    for row in lit["fixed_speed_invariance"]:
        # Issue bounds: theirs constant across mass to 1e-9 at a fixed speed, ours not.
        assert row["dandrea_epm_per_kg_spread"] < 1e-9
        assert row["dorling_epm_per_kg_1_5_spread"] < 1e-9
        assert row["ours_epm_per_kg_spread"] > 0.01
    # Ours: EPM/m constant at the optimum (solved afresh at each mass, no scaling used).
    assert lit["ours_optimum_c_spread"] < 1e-8


def test_optimal_speeds_and_ranges(quick: tuple[Path, dict]) -> None:
    rows = quick[1]["literature"]["optimal_speeds_and_ranges"]
    m0 = rows[0]["total_mass_kg"]
    for row in rows:
        ratio = np.sqrt(row["total_mass_kg"] / m0)
        # Ours: V* ∝ √m (Eq. 32); D'Andrea's best speed does not move with mass.
        assert row["ours_optimal_speed_mps"] == pytest.approx(
            rows[0]["ours_optimal_speed_mps"] * ratio, rel=1e-6
        )
        assert row["dandrea_optimal_speed_mps"] == pytest.approx(
            rows[0]["dandrea_optimal_speed_mps"], rel=1e-12
        )
        # Nobody beats the true optimum when flown in our model.
        assert row["dandrea_actual_range_m"] <= row["ours_range_m"] * (1 + 1e-9)
        assert row["dorling_actual_range_m"] < row["ours_range_m"]
        # Dorling's ideal hover power over-promises range at its (fastest) speed.
        assert row["dorling_predicted_range_m"] > row["dorling_actual_range_m"]
    # D'Andrea's loss grows with the distance from its reference (empty) mass.
    losses = [r["dandrea_range_loss_fraction"] for r in rows]
    assert abs(losses[0]) < 1e-9 and all(np.diff(losses) > 0)


def test_flights_segments_and_errors(quick: tuple[Path, dict]) -> None:
    fl = quick[1]["flights"]
    assert set(fl["flights_used"]) == set(flights.QUICK_FLIGHTS)
    for seg in fl["segments"]:
        # Segments obey the stated criteria: level, steady, long enough, really cruising.
        assert abs(seg["climb_rate_mps"]) <= fl["criteria"]["max_climb_rate_mps"]
        assert seg["duration_s"] >= fl["criteria"]["min_duration_s"]
        assert seg["ground_speed_mps"] >= fl["criteria"]["min_speed_mps"]
        # An M100 draws a few hundred watts in cruise; anything else is a parsing error.
        assert 200 < seg["measured_power_w"] < 900
    for f in fl["flights_airspeed"].values():
        # A physical model with fitted η and avionics should be within a factor of ~2.
        assert -0.5 < f["relative_error"] < 0.5
        # Airspeed and ground speed differ by at most the flight's wind (triangle inequality).
        assert abs(f["airspeed_mps"] - f["ground_speed_mps"]) <= f["wind_speed_mps"] + 1.0
    # Every flight has a held-out prediction, fitted without it.
    assert set(fl["flights_held_out"]) == set(fl["flights_airspeed"])
    # Payload sensitivity: more payload, more power, in data and model alike.
    assert fl["payload_sensitivity"]
    for row in fl["payload_sensitivity"]:
        assert row["model_w_per_kg"] > 0 and row["same_sign"]


def test_sensitivity_moves_error_the_right_way(quick: tuple[Path, dict]) -> None:
    rows = quick[1]["flights"]["efficiency_sensitivity"]

    def mean_error(eta: float, p_av: float) -> float:
        (row,) = [
            r for r in rows if r["drivetrain_efficiency"] == eta and r["avionics_power_w"] == p_av
        ]
        return row["mean_relative_error"]

    # Lower efficiency or more avionics power means more modelled electrical power.
    assert mean_error(0.6, 20.0) > mean_error(0.8, 20.0) > mean_error(1.0, 20.0)
    assert mean_error(0.75, 40.0) > mean_error(0.75, 0.0)


def test_segment_finder_on_synthetic_flight() -> None:
    # 30 s level cruise at 8 m/s between hover phases: one segment, trimmed by trim_s.
    t = np.arange(0, 50, 0.1)
    v = np.where((t >= 10) & (t < 40), 8.0, 0.3)
    rec = flights.FlightRecord(
        flight_id="x",
        payload_kg=0.0,
        time_s=t,
        ground_speed_mps=v,
        altitude_m=np.full_like(t, 30.0),
        anemometer_speed_mps=v,
        power_w=np.where(v > 1, 400.0, 500.0),
    )
    c = flights.CruiseCriteria()
    (seg,) = flights.find_segments(rec, c)
    assert seg.power_w == pytest.approx(400.0)
    assert seg.duration_s == pytest.approx(30 - 0.1 - 2 * c.trim_s, abs=0.11)
    # Climbing at 2 m/s is not cruise.
    assert flights.find_segments(dataclasses.replace(rec, altitude_m=2.0 * t), c) == []


def test_routing_consequence(quick: tuple[Path, dict]) -> None:
    rc = quick[1]["routing_consequence"]
    assert rc["status"] == "ok" and rc["instances"] >= 3
    # Our plans are proven optimal for our energy, so no plan re-scored with our energy at
    # our speed can be cheaper; flying at another speed than V*(m) costs more still.
    assert rc["all_ours_optimal"]
    for rows in rc["waste_by_model"].values():
        for r in rows:
            assert r["waste_fraction"] >= -1e-9
            assert r["waste_fraction_at_its_speed"] >= r["waste_fraction"] - 1e-9
    # D'Andrea fitted at the empty mass implies our C exactly: same plans, waste only from
    # flying every leg at the empty-mass optimal speed.
    fitted = rc["summary"]["dandrea_fitted"]
    assert fitted["instances_same_plan"] == rc["instances"]
    assert fitted["waste_fraction"]["max"] < 1e-9
    assert fitted["waste_fraction_at_its_speed"]["max"] > 0
    # Dorling flies as fast as allowed; our model's EPM there is far above its minimum.
    assert rc["summary"]["dorling"]["waste_fraction_at_its_speed"]["mean"] > 0.2


DOC = Path(__file__).resolve().parents[1] / "docs" / "validation.md"
DOC_JSON = DOC.parent / "validation" / "validation.json"


def _pct(x: float) -> str:
    return f"{100 * x:.1f} %"


def test_doc_numbers_come_from_the_command(quick: tuple[Path, dict]) -> None:
    """The page's headline numbers match the committed full run; bench and literature
    numbers (independent of --quick) match the fresh quick run too."""
    doc = DOC.read_text(encoding="utf-8")
    full = json.loads(DOC_JSON.read_text(encoding="utf-8"))
    for result in (full, quick[1]):
        cal = result["bench"]["calibrated"]
        thrust, torque = cal["thrust_rms_relative_error"], cal["torque_rms_relative_error"]
        assert f"| {_pct(thrust)} | {_pct(torque)} |" in doc
        assert f"{cal['zero_lift_angle_deg']:.2f}".replace("-", "−") in doc
        c = result["literature"]["optimal_speeds_and_ranges"][0]["ours_c_j_per_m_per_kg"]
        assert f"C = {c:.3f} J/m/kg" in doc
    fl = full["flights"]
    assert f"RMS {_pct(fl['held_out_rms_relative_error'])}" in doc
    assert f"RMS {_pct(fl['summary_airspeed']['rms_relative_error'])}" in doc
    for fid, f in fl["flights_airspeed"].items():
        err = _pct(f["relative_error"]).replace("-", "−")
        assert f"| {fid} |" in doc and err in doc
    rc = full["routing_consequence"]["summary"]
    assert f"| {validation_page._pct_auto(rc['dorling']['waste_fraction']['mean'])} / " in doc
    assert f"{rc['dandrea_fitted']['instances_same_plan']} of 20" in doc
    for name in full["figures"].values():
        assert f"validation/{name}" in doc


def test_committed_page_is_rendered_from_committed_json() -> None:
    """The page cannot drift from its JSON: re-rendering the JSON reproduces it exactly."""
    full = json.loads(DOC_JSON.read_text(encoding="utf-8"))
    assert full["quick"] is False
    assert render_page(full) == DOC.read_text(encoding="utf-8")


def test_page_states_its_regenerate_command() -> None:
    doc = DOC.read_text(encoding="utf-8")
    assert "droneroute validate --out docs/validation --page docs/validation.md" in doc
    assert "Quick run" not in doc


def _table_rows(page: str, header_start: str) -> list[str]:
    """The body rows of the table whose header line starts with ``header_start``."""
    lines = page.splitlines()
    (i,) = [k for k, line in enumerate(lines) if line.startswith(header_start)]
    rows = []
    for line in lines[i + 2 :]:
        if not line.startswith("|"):
            break
        rows.append(line)
    return rows


def test_quick_page_has_every_table_row(quick: tuple[Path, dict]) -> None:
    out, result = quick
    page_path = out.with_suffix(".md")
    page = page_path.read_text(encoding="utf-8")
    assert page == render_page(
        result, figure_dir=out.name, out_label=str(out), page_label=str(page_path)
    )
    assert "Quick run" in page  # a quick page must not pass for the full validation
    fl, lit = result["flights"], result["literature"]
    assert len(_table_rows(page, "| model | α0")) == 3
    flight_rows = _table_rows(page, "| flight | payload")
    assert [r.split(" | ")[0][2:] for r in flight_rows] == list(fl["flights_airspeed"])
    assert len(_table_rows(page, "| speed group")) == len(fl["payload_sensitivity"])
    assert len(_table_rows(page, "| preset |")) == len(result["presets"])
    assert len(_table_rows(page, "| speed | D'Andrea")) == len(lit["fixed_speed_invariance"])
    assert len(_table_rows(page, "| mass |")) == len(lit["optimal_speeds_and_ranges"])
    routing_rows = _table_rows(page, "| model planned with")
    assert len(routing_rows) == 3
    assert all(f" of {result['routing_consequence']['instances']} |" in r for r in routing_rows)
    # Every table cell that should hold a number does: no empty cells, no "nan"/"None".
    for row in flight_rows + routing_rows:
        cells = [c.strip() for c in row.strip("|").split("|")]
        assert all(cells) and not any(c in ("nan", "None") for c in cells)
    # Figure links are relative to the page and point at the written PNGs.
    links = re.findall(r"!\[[^]]*\]\(([^)]+)\)", page)
    assert len(links) == len(result["figures"])
    for link in links:
        assert (page_path.parent / link).is_file()


def test_page_ignores_timing(quick: tuple[Path, dict]) -> None:
    result = copy.deepcopy(quick[1])
    before = render_page(result)
    result["elapsed_s"] = 1e6
    result["routing_consequence"]["elapsed_s"] = 1e6
    assert render_page(result) == before


def test_how_many_wording() -> None:
    assert how_many(8, 8, "case") == "in every case"
    assert how_many(2, 2, "group") == "in both groups"
    assert how_many(0, 3, "case") == "in no case"
    assert how_many(7, 8, "flight", prep="on") == "on 7 of 8 flights"


def _prose(results: dict) -> str:
    """The rendered page with line breaks folded, so phrases can be found across them."""
    return " ".join(render_page(results).split())


def test_page_wording_follows_the_numbers() -> None:
    """Change the numbers a conclusion rests on and the conclusion's wording changes."""
    full = json.loads(DOC_JSON.read_text(encoding="utf-8"))
    base = _prose(full)
    verdict = "within" if full["flights"]["held_out_rms_relative_error"] <= 0.06 else "outside"
    assert f"{verdict} the goal of 6 %" in base

    flipped = copy.deepcopy(full)
    flipped["flights"]["held_out_rms_relative_error"] = 0.5 if verdict == "within" else 0.01
    other = "outside" if verdict == "within" else "within"
    assert f"{other} the goal of 6 %" in _prose(flipped)

    no_wind = copy.deepcopy(full)
    no_wind["wind"]["optimum_against_headwind"] = {"status": "unavailable", "reason": "x"}
    assert "The optimum against headwind is not shown: x." in _prose(no_wind)


# -- presets and the M100 fits -----------------------------------------------------------


def test_every_preset_has_a_drivetrain_loss_and_avionics() -> None:
    for pid, d in PRESETS.items():
        assert 0 < d.drivetrain_efficiency < 1, pid
        assert d.avionics_power_w > 0, pid


@pytest.fixture(scope="module")
def all_flights() -> dict:
    return flights.compare_flights(get_drone("m100"), flights.load_flights())


def test_validation_reports_the_baseline_the_folds_and_the_drag_interval(
    all_flights: dict,
) -> None:
    """Issue 19: what the flights prove, each number able to fail."""
    base = all_flights["baseline"]
    held = all_flights["held_out_rms_relative_error"]
    assert set(base["flights_held_out"]) == set(all_flights["flights_held_out"])
    assert all_flights["model_beats_baseline"] == (held < base["held_out_rms_relative_error"])
    folds = all_flights["efficiency_across_folds"]
    etas = [h["fitted_drivetrain_efficiency"] for h in all_flights["flights_held_out"].values()]
    assert folds["min"] == min(etas) and folds["max"] == max(etas)
    assert -1.0 <= folds["efficiency_avionics_correlation"] <= 1.0
    # η and avionics trade against each other across folds: not separately identifiable.
    assert folds["efficiency_avionics_correlation"] > 0.9
    from validation.report import body_drag_interval

    cbd = body_drag_interval(all_flights)
    ends = cbd["preset_optimum"]
    fitted = all_flights["attitude"]["body_drag_coefficient_kg_per_m"]
    assert cbd["low_kg_per_m"] <= fitted <= cbd["high_kg_per_m"]
    # More drag: a slower optimum and a dearer metre.
    speeds = [ends[k]["optimal_speed_empty_mps"] for k in ("low", "fitted", "high")]
    cs = [ends[k]["c_empty_j_per_m_per_kg"] for k in ("low", "fitted", "high")]
    assert speeds[0] > speeds[1] > speeds[2] and cs[0] < cs[1] < cs[2]


def test_m100_preset_is_the_attitude_and_power_fit(all_flights: dict) -> None:
    """The preset's C_BD, η and avionics are the fits on all eight flights, rounded."""
    fitted_c = all_flights["attitude"]["body_drag_coefficient_kg_per_m"]
    assert rodrigues2021_m100.BODY_DRAG_COEFFICIENT_KG_PER_M == pytest.approx(fitted_c, rel=2e-3)
    fit = all_flights["power_fit"]
    assert rodrigues2021_m100.DRIVETRAIN_EFFICIENCY == pytest.approx(
        fit["drivetrain_efficiency"], abs=0.005
    )
    assert rodrigues2021_m100.AVIONICS_POWER_W == pytest.approx(fit["avionics_power_w"], abs=0.5)


def test_m100_held_out_error_meets_the_goal(all_flights: dict) -> None:
    # Issue 10: leave-one-flight-out RMS at most 6 %. Every flight with a steady segment is
    # held out once; with the body-frame velocities rotated by the attitude (issue 19),
    # flight 277's ground speed no longer stays within the 1 m/s band for 6 s.
    assert set(all_flights["flights_held_out"]) == set(all_flights["flights_airspeed"])
    assert len(all_flights["flights_held_out"]) >= 7
    assert all_flights["held_out_rms_relative_error"] <= 0.06
    # The attitude airspeed is what the anemometer sees (issue: slope ≈ 1, r ≈ 0.96).
    att = all_flights["attitude"]
    assert 0.9 < att["anemometer_slope"] < 1.3 and att["anemometer_correlation"] > 0.9
    # Winds of a few m/s, not an artefact absorbing the speed.
    assert all(0 <= w < 8 for w in att["wind_speed_mps"].values())


def test_attitude_fit_recovers_a_known_drag_and_wind() -> None:
    """Synthetic segments built from C_BD = 0.08 kg/m and two winds: the fit returns them."""
    c_true, mass, g = 0.08, 4.0, 9.80665
    winds = {"a": (1.5, -2.0), "b": (-3.0, 0.5)}
    segs = []
    for fid, (we, wn) in winds.items():
        for va, heading in ((4.0, 0.3), (9.0, 2.0), (12.0, 4.0)):
            tan = c_true * va**2 / (mass * g)
            ue, un = math.cos(heading), math.sin(heading)
            segs.append(
                attitude.SegmentAttitude(
                    flight_id=fid,
                    total_mass_kg=mass,
                    duration_s=10.0,
                    ground_east_mps=va * ue + we,
                    ground_north_mps=va * un + wn,
                    tilt_east=tan * ue,
                    tilt_north=tan * un,
                    anemometer_speed_mps=va,
                )
            )
    fit = attitude.fit_body_drag(segs)
    assert fit.body_drag_coefficient_kg_per_m == pytest.approx(c_true, rel=1e-9)
    for fid, (we, wn) in winds.items():
        assert fit.wind_east_mps[fid] == pytest.approx(we, abs=1e-9)
        assert fit.wind_north_mps[fid] == pytest.approx(wn, abs=1e-9)
    # Wind blowing towards the north-west comes from the south-east.
    assert fit.wind_from_deg("a") == pytest.approx(
        math.degrees(math.atan2(-1.5, 2.0)) % 360, abs=1e-9
    )
    assert fit.residual_rms_mps < 1e-9 and fit.anemometer_slope == pytest.approx(1.0)


def test_tilt_offset_fit_recovers_a_mounting_error() -> None:
    """Synthetic segments with a 1° body-frame sensor offset: the offset fit finds C_BD and
    the offset, and the plain fit (which cannot see it) is biased."""
    c_true, mass, g = 0.09, 4.0, 9.80665
    offset = complex(math.tan(math.radians(0.8)), math.tan(math.radians(0.6)))
    winds = {"a": complex(1.5, -2.0), "b": complex(-3.0, 0.5), "c": complex(0.5, 2.5)}
    segs = []
    for fid, wind in winds.items():
        for va, heading in ((4.0, 0.3), (9.0, 2.0), (12.0, 4.0), (7.0, 5.5)):
            u = complex(math.cos(heading), math.sin(heading))
            # The drone flies nose first: the body x axis (yaw) along its air velocity.
            measured = c_true * va**2 / (mass * g) * u + u * offset
            vg = va * u + wind
            segs.append(
                attitude.SegmentAttitude(
                    flight_id=fid,
                    total_mass_kg=mass,
                    duration_s=10.0,
                    ground_east_mps=vg.real,
                    ground_north_mps=vg.imag,
                    tilt_east=measured.real,
                    tilt_north=measured.imag,
                    anemometer_speed_mps=va,
                    heading_rad=heading,
                )
            )
    fit = attitude.fit_with_tilt_offset(segs)
    assert fit["body_drag_coefficient_kg_per_m"] == pytest.approx(c_true, rel=1e-6)
    assert fit["offset_deg"] == pytest.approx(math.degrees(math.atan(abs(offset))), rel=1e-5)
    assert fit["residual_rms_mps"] < 1e-6
    plain = attitude.fit_body_drag(segs)
    assert plain.residual_rms_mps > 0.01


def test_fit_level_terms_recovers_eta_and_avionics() -> None:
    shaft = np.array([300.0, 350.0, 420.0, 500.0])
    measured = shaft / 0.78 + 42.0
    eta, p_av = flights.fit_level_terms(shaft, measured, np.ones(4))
    assert eta == pytest.approx(0.78, rel=1e-9) and p_av == pytest.approx(42.0, rel=1e-9)


def test_quick_routing_figure_reads_as_data(quick: tuple[Path, dict]) -> None:
    """issue 12: the quick routing figure looked empty (all-zero bars); it now has a second
    panel at each model's own speed, where some waste is far from zero."""
    rc = quick[1]["routing_consequence"]
    at_speed = [r["waste_fraction_at_its_speed"] for v in rc["waste_by_model"].values() for r in v]
    assert max(at_speed) > 0.05


def test_page_command_without_tools_exits_2(monkeypatch, tmp_path) -> None:
    import app.cli.validate as cli_validate

    monkeypatch.setattr(cli_validate, "_PAGE_TOOL", tmp_path / "missing.py", raising=False)
    code = main(["validate", "--out", str(tmp_path / "v"), "--quick", "--page", "p.md"])
    assert code == 2


def test_wind_curves_and_optimum_agree(quick: tuple[Path, dict]) -> None:
    w = quick[1]["wind"]
    v = np.array(w["airspeed_mps"])
    epm = {
        k: np.array([np.nan if e is None else e for e in c]) for k, c in w["epm_j_per_m"].items()
    }
    # Per metre of ground: a headwind costs more than a crosswind, which costs more than calm,
    # which costs more than a tailwind, at every airspeed.
    ok = np.isfinite(epm["head"])
    assert np.all(epm["head"][ok] > epm["cross"][ok])
    assert np.all(epm["cross"][ok] > epm["calm"][ok]) and np.all(epm["calm"][ok] > epm["tail"][ok])
    opt = w["optimum_against_headwind"]
    if opt["status"] != "ok":
        pytest.skip("energy.cruise_in_wind not in this build")
    rows = [r for r in opt["rows"] if r["feasible"]]
    # Into a stronger headwind the best airspeed rises and its ground speed falls, until the
    # airspeed reaches the margins (pitch, cruise rotor speed): then it is flown there.
    air = np.diff([r["airspeed_mps"] for r in rows])
    assert np.all(air >= -1e-9) and np.all(air[:5] > 0)
    assert np.all(np.diff([r["ground_speed_mps"] for r in rows]) < 0)
    # The core's optimum in the curve's own headwind is no worse than any point of the curve.
    (best,) = [r for r in rows if r["headwind_mps"] == w["wind_speed_mps"]]
    assert best["epm_j_per_m"] <= np.nanmin(epm["head"]) * (1 + 1e-9)
    assert v.min() <= best["airspeed_mps"] <= v.max()


def test_validation_is_not_shipped_with_the_runtime_package() -> None:
    """validation/ (and its measurements) is a development tool beside the service, not in it:
    the wheel's packages are energy, routing and app only."""
    import tomllib

    root = Path(__file__).resolve().parents[1]
    setup = tomllib.loads((root / "pyproject.toml").read_text(encoding="utf-8"))["tool"]
    include = setup["setuptools"]["packages"]["find"]["include"]
    assert not any(fnmatch.fnmatch("validation", pattern) for pattern in include)
    assert not any("validation" in p for globs in setup["setuptools"]["package-data"].values()
                   for p in globs)
    assert not (root / "app" / "validation").exists()
    assert (root / "validation" / "report.py").is_file()

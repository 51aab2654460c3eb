"""``render_page``: the markdown of ``docs/validation.md`` from the validation JSON.

A development tool, not part of the runtime package: ``droneroute validate --page`` loads it
from a source checkout, or run ``python tools/validation_page.py docs/validation
docs/validation.md`` to render the page from an existing ``validation.json``.

Every number on the page is formatted from the dict :func:`validation.report.run_validation`
returns (the content of ``validation.json``), and every qualitative conclusion that rests on
numbers ("in every case", "agrees in sign", "optimistic") is chosen from the same numbers,
so the page cannot drift from its JSON or contradict itself. Timing fields are never used:
the page is a pure function of the results, so re-rendering the committed JSON reproduces the
committed page byte for byte (``tests/test_validation.py`` checks that).

What stays literal is what no run can change: citations, equation numbers, the data's column
names and documented facts about them, and the explanations.
"""

from __future__ import annotations

import itertools
import math
import os
import re
import textwrap
from collections.abc import Iterable, Sequence
from pathlib import Path

DEFAULT_OUT = "docs/validation"
DEFAULT_PAGE = "docs/validation.md"

_WORDS = "zero one two three four five six seven eight nine ten eleven twelve".split()

# "No measurement near the optimal speed" needs the optimum this much above the fastest flight.
_NEAR_OPTIMUM_MPS = 2.0
# Prose is re-wrapped to this width, so the page's layout does not depend on number widths.
_WIDTH = 92
# Relative differences below this are "identical" / "constant" (floating-point noise).
_SAME = 1e-6
# The issue's goal for the leave-one-flight-out error of the M100 flights.
_HELD_OUT_GOAL = 0.06


# ---------------------------------------------------------------------------------------------
# Formatting: one place decides how each kind of number looks on the page.


def _num(x: float, fmt: str) -> str:
    """``x`` formatted with ``fmt``, with a typographic minus and no "−0.0"."""
    s = format(x, fmt)
    if s.startswith("-") and float(s) == 0.0:
        s = s[1:]
    return s.replace("-", "−")


def _signed(x: float, fmt: str = ".0f") -> str:
    """``+24`` / ``−20``: a change, with its sign always shown."""
    s = _num(x, fmt)
    return s if s.startswith("−") or float(format(x, fmt)) == 0.0 else "+" + s


def _pct(x: float, digits: int = 1) -> str:
    """A fraction as a percentage: ``0.347`` → ``34.7 %``."""
    return f"{_num(100 * x, f'.{digits}f')} %"


def _pct_auto(x: float) -> str:
    """Percentages in the routing table: ``0 %`` for nothing, no decimals from 100 % up."""
    if abs(x) < 5e-5:
        return "0 %"
    return _pct(x, 0 if abs(x) >= 1 else 1)


def _sci(x: float) -> str:
    """A round-off-sized spread: ``2.2e-16`` (or ``0`` when exactly nothing)."""
    # ASCII exponent: a typographic minus inside "e-16" would only hinder copying.
    return "0" if x == 0 else format(x, ".1e")


def _eta(x: float) -> str:
    """An efficiency as the page writes it: ``0.75``, ``1.0``."""
    s = f"{x:g}"
    return s if "." in s else s + ".0"


def _word(n: int, capital: bool = False) -> str:
    """Small counts in words, as prose writes them ("eight flights")."""
    w = _WORDS[n] if 0 <= n < len(_WORDS) else str(n)
    return w[:1].upper() + w[1:] if capital else w


def _join(items: Sequence[str], last: str = "and") -> str:
    """``a, b and c`` (or ``a, b or c``)."""
    items = list(items)
    if len(items) <= 1:
        return "".join(items)
    return f"{', '.join(items[:-1])} {last} {items[-1]}"


def _span(values: Iterable[float], fmt: str, by_magnitude: bool = False) -> str:
    """``lo-hi`` of ``values`` (one value when they format alike)."""
    vals = sorted(values, key=abs) if by_magnitude else sorted(values)
    lo, hi = _num(vals[0], fmt), _num(vals[-1], fmt)
    return lo if lo == hi else f"{lo}-{hi}" if not by_magnitude else f"{lo} to {hi}"


def _id_ranges(ids: Sequence[str]) -> str:
    """Flight ids with runs of three or more consecutive ids collapsed: ``268-273, 276, 277``."""
    nums = sorted(int(i) for i in ids)
    parts: list[str] = []
    start = prev = nums[0]
    for n in [*nums[1:], None]:
        if n is not None and n == prev + 1:
            prev = n
            continue
        if prev - start >= 2:
            parts.append(f"{start}-{prev}")
        else:
            parts.extend(str(k) for k in range(start, prev + 1))
        if n is not None:
            start = prev = n
    return ", ".join(parts)


def _grams(kg: float) -> str:
    return f"{1000 * kg:.0f}"


def how_many(k: int, n: int, noun: str, plural: str | None = None, prep: str = "in") -> str:
    """The quantifier of a conclusion, chosen from the counts so prose cannot overstate.

    Parameters
    ----------
    k
        Cases for which the statement holds.
    n
        Cases in all.
    noun, plural
        The case's name (``plural`` defaults to ``noun + "s"``).
    prep
        The preposition in front ("in", "at", "on").

    Returns
    -------
    str
        ``"in every case"``, ``"in both cases"``, ``"in no case"`` or ``"in 3 of 8 cases"``.
    """
    plural = plural or noun + "s"
    if n == 2 and k == 2:
        return f"{prep} both {plural}"
    if k == n:
        return f"{prep} every {noun}"
    if k == 0:
        return f"{prep} no {noun}"
    return f"{prep} {k} of {n} {plural}"


def _same(values: Sequence[float]) -> bool:
    """Whether positive ``values`` are equal up to floating-point noise."""
    return max(values) <= min(values) * (1 + _SAME)


# ---------------------------------------------------------------------------------------------
# Verdicts: the qualitative statements, each a function of the numbers.


def _mean(values: Iterable[float]) -> float:
    vals = list(values)
    return sum(vals) / len(vals)


# ---------------------------------------------------------------------------------------------
# Sections.


def _header(results: dict, fig: str, out_label: str, page_label: str) -> list[str]:
    cmd = f"droneroute validate --out {out_label} --page {page_label}"
    lines = [
        "# Validation: the model against measurements and against simpler models",
        "",
        f"This page is generated: every number on it is in `{out_label}/validation.json`, and",
        f"every figure is in `{out_label}/`. Do not edit it by hand; regenerate the page, its",
        f"figures and its JSON with `{cmd}`:",
        "",
        "```",
        cmd,
        "droneroute validate --out /tmp/v --quick   # subset used by the tests, a few seconds",
        "```",
        "",
        "The command reads only repository data (`energy/data/tmotor28/tmotor28_data.csv`,",
        "`validation/data/m100/cruise_flights_268-277.csv`). `tests/test_validation.py` runs",
        "the quick variant and checks its numbers against physically stated bounds, and checks",
        "that this page is exactly what the committed JSON renders to. Relative errors are",
        "(model − measured) / measured throughout.",
    ]
    if results.get("quick"):
        # A quick run's page must not pass for the full one.
        lines += [
            "",
            "> **Quick run** (`--quick`): a subset of the flights and of the routing instances;",
            "> these are not the full validation's numbers.",
        ]
    return lines


def _bench(b: dict, fig: str, figures: dict) -> list[str]:
    rpm = b["rotor_speed_rpm"]
    unc, cal, cal_a = b["uncalibrated"], b["calibrated"], b["calibrated_lift_slope"]

    def alpha(x: float) -> str:
        return "0" if x == 0 else _num(x, ".2f")

    def row(label: str, r: dict) -> str:
        return (
            f"| {label} | {alpha(r['zero_lift_angle_deg'])} | "
            f"{r['blade_drag_coefficient']:.3g} | {r['lift_slope_per_rad']:.3g} | "
            f"{_pct(r['thrust_rms_relative_error'])} | {_pct(r['torque_rms_relative_error'])} | "
            f"{_pct(r['thrust_max_abs_relative_error'])} | "
            f"{_pct(r['torque_max_abs_relative_error'])} |"
        )

    # Uncalibrated: direction of the error and at how many rotor speeds it holds for both.
    mt, mq = unc["thrust_mean_relative_error"], unc["torque_mean_relative_error"]
    n = len(rpm)
    k = sum(
        (t < 0) == (mt < 0) and (q < 0) == (mq < 0)
        for t, q in zip(unc["thrust_relative_error"], unc["torque_relative_error"], strict=True)
    )
    verb = "under-predicts" if mt < 0 else "over-predicts"
    why = ": the flat blade angle misses the camber of real sections" if mt < 0 and mq < 0 else ""
    first = (
        f"- With α0 = {alpha(unc['zero_lift_angle_deg'])} the model {verb} thrust by "
        f"{_pct(abs(mt))} on average and torque by {_pct(abs(mq))},\n"
        f"  {how_many(k, n, 'rotor speed', prep='at')}{why}."
    )

    # Calibrated: where the worst thrust error sits and whether it shrinks with speed.
    err = [abs(e) for e in cal["thrust_relative_error"]]
    worst = max(range(n), key=err.__getitem__)
    order = sorted(range(n), key=rpm.__getitem__)
    half = n // 2
    shrinks = _mean(err[i] for i in order[half:]) < _mean(err[i] for i in order[:half])
    if worst == order[0]:
        where = (
            f"is at the lowest speed, {rpm[worst]:.0f} rpm (low Reynolds number, where a\n"
            "  constant c_d and lift slope are least right)"
        )
    else:
        where = f"is at {rpm[worst]:.0f} rpm"
    trend = " and shrinks as rotor speed rises (figure)" if shrinks else " (figure)"
    second = (
        f"- Calibrated, thrust is within {_pct(cal['thrust_rms_relative_error'])} RMS and torque "
        f"within {_pct(cal['torque_rms_relative_error'])} RMS. The worst thrust\n"
        f"  error ({_pct(cal['thrust_max_abs_relative_error'])}) {where}{trend}."
    )

    # The lift-slope variant: "nothing measurable" only if it changes no printed number.
    keys = [k for k in cal if k.endswith(("rms_relative_error", "max_abs_relative_error"))]
    if all(_pct(cal[q]) == _pct(cal_a[q]) for q in keys):
        third = (
            "- Fitting the lift slope as well changes nothing measurable: α0 and a trade off "
            "almost\n  exactly on static data, so the bench cannot separate them."
        )
    else:
        third = (
            "- Fitting the lift slope as well moves the thrust RMS error from "
            f"{_pct(cal['thrust_rms_relative_error'])} to "
            f"{_pct(cal_a['thrust_rms_relative_error'])} and the torque RMS error from\n"
            f"  {_pct(cal['torque_rms_relative_error'])} to "
            f"{_pct(cal_a['torque_rms_relative_error'])}."
        )
    return [
        '## 1. Propeller bench: T-Motor 28" static thrust and torque',
        "",
        f"Data: {n} static points, {min(rpm):.0f}-{max(rpm):.0f} rpm (pyBEMT project, MIT "
        "licence). The model at rest",
        "(v_x = v_z = 0) is momentum theory plus the blade-element thrust and torque of",
        "`energy-model.md`; `energy.calibration.fit_bench` fits the section zero-lift angle α0 and",
        "profile drag c_d (and, as a variant, the lift slope a) by least squares on relative "
        "errors.",
        "",
        f"![bench error]({fig}{figures['bench']})",
        "",
        "| model | α0 (deg) | c_d | a (1/rad) | thrust RMS | torque RMS | thrust max | "
        "torque max |",
        "|---|---|---|---|---|---|---|---|",
        row(f"α0 = {alpha(unc['zero_lift_angle_deg'])} (paper)", unc),
        row("calibrated α0, c_d", cal),
        row("calibrated α0, c_d, a", cal_a),
        "",
        first,
        second,
        third,
        "- These are the constants the T-Motor-based presets use (`energy/presets/calibrated.py`,",
        "  rounded; `tests/test_calibration.py` re-runs the fit and checks them).",
    ]


def _presets(presets: dict) -> list[str]:
    rows = [
        "| preset | η | avionics (W) | C_BD (kg/m) | C at empty mass (J/m/kg) | "
        "V* empty (m/s) | range empty (km) |",
        "|---|---|---|---|---|---|---|",
    ]
    for pid, p in presets.items():
        rows.append(
            f"| {pid} | {_eta(p['drivetrain_efficiency'])} | {p['avionics_power_w']:.0f} | "
            f"{p['body_drag_coefficient_kg_per_m']:g} | {p['c_empty_j_per_m_per_kg']:.3f} | "
            f"{p['optimal_speed_empty_mps']:.1f} | {p['range_empty_m'] / 1000:.1f} |"
        )
    return [
        "## The presets",
        "",
        "Every preset carries a drivetrain efficiency η (motor and speed controller; the "
        "propeller is the rotor model's) and a constant avionics power; each value and its "
        "source, or the word ASSUMPTION, is in the preset's file under `energy/presets/`. "
        "With avionics power the optimum depends on the mass, so C is given at the empty "
        "mass; the range is the usable battery energy over EPM* there.",
        "",
        *rows,
    ]


def _flights(fl: dict, fig: str, figures: dict) -> list[str]:
    air, ground, anem = (
        fl["flights_airspeed"],
        fl["flights_ground_speed"],
        fl["flights_anemometer_speed"],
    )
    held = fl["flights_held_out"]
    att, fit = fl["attitude"], fl["power_fit"]
    ids = list(air)
    n = len(ids)
    crit = fl["criteria"]
    eta, p_av = fl["preset_drivetrain_efficiency"], fl["preset_avionics_power_w"]
    winds = [att["wind_speed_mps"][i] for i in ids]
    c_lofo = list(att["leave_one_flight_out_c_kg_per_m"].values())
    held_rms, held_max = fl["held_out_rms_relative_error"], fl["held_out_max_abs_relative_error"]
    goal = "within" if held_rms <= _HELD_OUT_GOAL else "outside"

    table = [
        "| flight | payload | segments | cruise (s) | ground speed (m/s) | airspeed (m/s) | "
        "wind (m/s) | measured (W) | model (W) | error | held out | error, ground speed | "
        "error, anemometer |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for fid in ids:
        a = air[fid]
        h = _pct(held[fid]["relative_error"]) if fid in held else "–"
        table.append(
            f"| {fid} | {_grams(a['payload_kg'])} g | {a['segments']} | {a['cruise_s']:.0f} | "
            f"{a['ground_speed_mps']:.1f} | {a['airspeed_mps']:.1f} | "
            f"{a['wind_speed_mps']:.1f} | {a['measured_power_w']:.0f} | "
            f"{a['model_power_w']:.0f} | {_pct(a['relative_error'])} | {h} | "
            f"{_pct(ground[fid]['relative_error'])} | {_pct(anem[fid]['relative_error'])} |"
        )
    lines = [
        f"## 2. {_word(n, capital=True)} M100 cruise flights, at airspeed",
        "",
        "Data: T. A. Rodrigues et al., *In-flight positional and energy use data set of a DJI "
        "Matrice 100 quadcopter for small package delivery*, Scientific Data 8, 155 (2021); "
        f"flights {_id_ranges(ids)} (`validation/data/`). Steady cruise segments are "
        f"level (GPS altitude rate within {crit['max_climb_rate_mps']:g} m/s), at least "
        f"{crit['min_duration_s']:g} s long and within {crit['speed_band_mps']:g} m/s of "
        "their median ground speed.",
        "",
        "**Airspeed and body drag from attitude.** In steady level flight the thrust axis "
        "leans into the air-relative velocity by the tilt θ with C_BD·V_a² = m g tan θ, the "
        "model's own force balance, and the ground velocity is V_a plus a steady wind. One "
        "linear least-squares solve over the segments' mean attitude and velocity gives "
        f"C_BD = {att['body_drag_coefficient_kg_per_m']:.4f} kg/m "
        f"({_span(c_lofo, '.3f')} kg/m with any one flight left out) and winds of "
        f"{_span(winds, '.1f')} m/s; the velocity residual is "
        f"{att['residual_rms_mps']:.2f} m/s RMS. No power is used. The preset's "
        f"C_BD is {fl['preset_body_drag_coefficient_kg_per_m']:g} kg/m "
        "(`energy/presets/rodrigues2021_m100.py`). The on-board anemometer agrees with this "
        f"airspeed: anemometer = {att['anemometer_slope']:.2f}·V_a "
        f"{'+' if att['anemometer_intercept_mps'] >= 0 else '−'} "
        f"{abs(att['anemometer_intercept_mps']):.2f} m/s, r = "
        f"{att['anemometer_correlation']:.2f}. Ground speed is not airspeed: the flights at "
        f"about 4 m/s ground speed flew at {_span(_slow_airspeeds(fl), '.1f')} m/s through "
        "the air.",
        "",
        "**Only the level terms are fitted to power.** With C_BD from attitude and the rotor "
        "from its geometry, P_elec = P_shaft/η + P_avionics is fitted to the segments' "
        f"measured power: η = {fit['drivetrain_efficiency']:.3f} and "
        f"{fit['avionics_power_w']:.1f} W (the preset's values, from the fit to all eight "
        f"flights, are {eta:.3f} and {p_av:.1f} W), in-sample RMS "
        f"{_pct(fit['in_sample_rms_relative_error'])}. "
        f"**Leave one flight out** (fit on the other {_word(n - 1)}, predict this one): "
        f"RMS {_pct(held_rms)}, worst {_pct(held_max)}, {goal} the goal of "
        f"{_pct(_HELD_OUT_GOAL, 0)}. The preset's hover figure of merit is "
        f"{fl['preset_hover_figure_of_merit']:.2f}.",
        "",
        *table,
        "",
        "With the preset as shipped the error is RMS "
        f"{_pct(fl['summary_airspeed']['rms_relative_error'])} at airspeed; the same preset "
        "compared at ground speed would be RMS "
        f"{_pct(_rms(ground))}, and at the anemometer's speed RMS {_pct(_rms(anem))}.",
        "",
        f"![M100 flights]({fig}{figures['flights']})",
    ]
    lines += ["", *_what_the_flights_prove(fl)]
    ps = fl["payload_sensitivity"]
    if ps:
        lines += [
            "",
            "**Payload sensitivity** at similar airspeed (power regressed on payload within a "
            "speed group, measured and model alike):",
            "",
            "| speed group | payloads | segments | measured (W/kg) | model (W/kg) |",
            "|---|---|---|---|---|",
        ]
        for r in ps:
            lines.append(
                f"| {r['speed_min_mps']:.1f}-{r['speed_max_mps']:.1f} m/s | "
                f"{', '.join(_grams(p) for p in r['payloads_kg'])} g | {r['segments']} | "
                f"{r['measured_w_per_kg']:.0f} ± {r['measured_standard_error_w_per_kg']:.0f} | "
                f"{r['model_w_per_kg']:.0f} |"
            )
        missed = [r for r in ps if not r["within_two_standard_errors"]]
        if missed:
            groups = _join(
                [f"{r['speed_min_mps']:.1f}-{r['speed_max_mps']:.1f} m/s" for r in missed]
            )
            lines += [
                "",
                f"The model misses the measured payload slope by more than two standard errors "
                f"at {groups}.",
            ]
    return lines


def _what_the_flights_prove(fl: dict) -> list[str]:
    """Baseline, identifiability, C_BD's interval and the untested speeds, plainly."""
    base = fl["baseline"]
    folds = fl["efficiency_across_folds"]
    cbd = fl["body_drag_interval"]
    cover = fl["optimal_speed_coverage"]
    model_rms = fl["held_out_rms_relative_error"]
    base_rms = base["held_out_rms_relative_error"]
    ends = cbd["preset_optimum"]
    if fl["model_beats_baseline"]:
        verdict = (
            f"The model's held-out error ({_pct(model_rms)}) beats the baseline's "
            f"({_pct(base_rms)})."
        )
    else:
        verdict = (
            f"**The model does not beat this baseline**: held out, the baseline's error is "
            f"RMS {_pct(base_rms)} (worst {_pct(base['held_out_max_abs_relative_error'])}) "
            f"against the model's {_pct(model_rms)}. On these flights the power is explained "
            "by mass alone; they do not test the model's speed dependence."
        )
    v_star = cover["optimal_speed_at_flight_masses_mps"]
    untested = (
        f"**Speeds above V\\* are untested**: the fastest segment flew at "
        f"{cover['fastest_airspeed_flown_mps']:.1f} m/s through the air, below the model's "
        f"optimal airspeed of {_span(v_star, '.1f')} m/s at the flights' masses, so the "
        "optimum speed itself, and every faster cruise a headwind asks for, rests on the "
        "model alone."
        if not cover["tested_above_optimal_speed"]
        else f"The fastest segment ({cover['fastest_airspeed_flown_mps']:.1f} m/s) is above "
        f"V* ({_span(v_star, '.1f')} m/s)."
    )
    return [
        "**What the flights prove.** A physics-free baseline, P = a + b·m^1.5 with no speed "
        "term, fitted and held out exactly as the model's two level terms are: "
        + verdict,
        "",
        f"η and the avionics power are not separately identifiable: across the "
        f"leave-one-flight-out folds η ranges {folds['min']:.2f}-{folds['max']:.2f} and the "
        f"avionics term {folds['avionics_min_w']:.0f}-{folds['avionics_max_w']:.0f} W, with a "
        f"correlation of {folds['efficiency_avionics_correlation']:.3f} between them; only "
        "their combination is measured.",
        "",
        f"C_BD lies in {cbd['low_kg_per_m']:.3f}-{cbd['high_kg_per_m']:.3f} kg/m (the "
        "leave-one-flight-out fits and the fit with an attitude-sensor offset; "
        f"±{_pct(cbd['relative_half_width'], 0)}). Across it the m100 preset's V* (empty) "
        f"moves {ends['high']['optimal_speed_empty_mps']:.1f}-"
        f"{ends['low']['optimal_speed_empty_mps']:.1f} m/s and C "
        f"{ends['low']['c_empty_j_per_m_per_kg']:.2f}-"
        f"{ends['high']['c_empty_j_per_m_per_kg']:.2f} J/(m·kg) (fitted: "
        f"{ends['fitted']['optimal_speed_empty_mps']:.1f} m/s, "
        f"{ends['fitted']['c_empty_j_per_m_per_kg']:.2f} J/(m·kg)).",
        "",
        untested,
    ]


def _slow_airspeeds(fl: dict) -> list[float]:
    """Airspeeds of the segments flown at the slowest ground speeds (within 1 m/s)."""
    segs = fl["segments"]
    slowest = min(s["ground_speed_mps"] for s in segs)
    return [s["airspeed_mps"] for s in segs if s["ground_speed_mps"] < slowest + 1.0]


def _rms(flights: dict[str, dict]) -> float:
    return math.sqrt(_mean(f["relative_error"] ** 2 for f in flights.values()))


def _wind(w: dict, fig: str, figures: dict) -> list[str]:
    opt = w["optimum_against_headwind"]
    lines = [
        "## 3. Wind",
        "",
        f"Energy per metre of ground track against airspeed for the {w['preset']} preset at "
        f"{w['total_mass_kg']:g} kg in a {w['wind_speed_mps']:g} m/s head, tail and "
        "crosswind (the model's level-flight power at that airspeed over the ground speed "
        "of the wind triangle).",
    ]
    if opt["status"] == "ok":
        rows = [r for r in opt["rows"] if r["feasible"]]
        speeds = [r["airspeed_mps"] for r in rows]
        rises = all(b > a for a, b in itertools.pairwise(speeds))
        lines += [
            "",
            f"The energy-minimising airspeed {'rises' if rises else 'changes'} with the "
            "headwind (`energy.cruise_in_wind`; the star in the figure):",
            "",
            "| headwind (m/s) | airspeed (m/s) | ground speed (m/s) | EPM (J/m) |",
            "|---|---|---|---|",
            *(
                f"| {r['headwind_mps']:g} | {r['airspeed_mps']:.1f} | "
                f"{r['ground_speed_mps']:.1f} | {r['epm_j_per_m']:.1f} |"
                for r in rows
            ),
        ]
    else:
        lines += ["", f"The optimum against headwind is not shown: {opt['reason']}."]
    return [*lines, "", f"![wind]({fig}{figures['wind']})"]


def _literature(lit: dict, fig: str, figures: dict) -> list[str]:
    d, g = lit["dandrea"], lit["dorling"]
    rows = lit["optimal_speeds_and_ranges"]
    masses = lit["masses_kg"]
    preset = lit["preset"]
    kind = "octocopter" if g["rotor_count"] == 8 else f"{g['rotor_count']}-rotor"
    fixed = [
        f"| {r['speed_mps']:g} m/s | {_sci(r['dandrea_epm_per_kg_spread'])} | "
        f"{_sci(r['dorling_epm_per_kg_1_5_spread'])} | {_pct(r['ours_epm_per_kg_spread'], 0)} |"
        for r in lit["fixed_speed_invariance"]
    ]
    # Ours: EPM/m constant at the optimum but not at a fixed speed.
    c = [r["ours_c_j_per_m_per_kg"] for r in rows]
    only = all(r["ours_epm_per_kg_spread"] > _SAME for r in lit["fixed_speed_invariance"])
    const = lit["ours_optimum_c_spread"] < _SAME
    pitches = [r["ours_optimal_pitch_deg"] for r in rows]
    pitch = (
        f"at the same pitch {pitches[0]:.2f}°"
        if max(pitches) - min(pitches) < _SAME
        else f"at pitches {_span(pitches, '.2f')}°"
    )
    root = [r["ours_optimal_speed_mps"] / math.sqrt(r["total_mass_kg"]) for r in rows]
    sqrt_m = _same(root)
    grows = "grows as √m" if sqrt_m else "does not grow as √m"
    c_text = f"C = {c[0]:.3f} J/m/kg" if const else f"C = {_span(c, '.3f')} J/m/kg"
    constancy = ("constant only" if only else "constant") if const else "not constant"
    opt_line = (
        f"Ours has EPM/m {constancy}"
        f" at the optimum: {c_text} solved afresh at each of the\n{_word(len(rows))} masses, "
        f"spread {_sci(lit['ours_optimum_c_spread'])}, {pitch}, while V* {grows}."
    )

    def loss(x: float) -> str:
        return "0 %" if abs(x) < 5e-4 else _pct(x)

    table = [
        "| mass | ours V* | ours range | D'Andrea V | D'Andrea actual range (loss) | Dorling V | "
        "Dorling predicted range | Dorling actual range (loss) |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        table.append(
            f"| {r['total_mass_kg']:.1f} kg | {r['ours_optimal_speed_mps']:.1f} m/s | "
            f"{r['ours_range_m'] / 1000:.1f} km | {r['dandrea_optimal_speed_mps']:.1f} m/s | "
            f"{r['dandrea_actual_range_m'] / 1000:.1f} km "
            f"({loss(r['dandrea_range_loss_fraction'])})"
            f" | {r['dorling_speed_mps']:.1f} m/s | {r['dorling_predicted_range_m'] / 1000:.1f} km"
            f" | {r['dorling_actual_range_m'] / 1000:.1f} km "
            f"({_pct(r['dorling_range_loss_fraction'], 0)}) |"
        )

    d_still = _same([r["dandrea_optimal_speed_mps"] for r in rows])
    pred_k = sum(abs(r["dandrea_predicted_range_m"] / r["ours_range_m"] - 1) < _SAME for r in rows)
    masses_at = ("mass", "masses", "at")
    worst = max(rows, key=lambda r: r["dandrea_range_loss_fraction"])
    at = "at full payload" if worst is rows[-1] else f"at {worst['total_mass_kg']:.1f} kg"
    d_bullet = (
        f"- D'Andrea's best speed {'does not move' if d_still else 'moves'} with mass; ours "
        f"{grows}. Its *predicted* range equals ours {how_many(pred_k, len(rows), *masses_at)} "
        "(its minimum EPM is C·m, because r(V) was taken from our model\n  and our minimum is "
        "linear in mass), but a drone flown at its speed loses up to "
        f"{_pct(worst['dandrea_range_loss_fraction'], 0)} of\n  the range {at}."
    )
    pred = [r["dorling_predicted_range_m"] / 1000 for r in rows]
    act = [r["dorling_actual_range_m"] / 1000 for r in rows]
    lost = [100 * r["dorling_range_loss_fraction"] for r in rows]
    over = all(r["dorling_predicted_range_m"] > r["dorling_actual_range_m"] for r in rows)
    g_bullet = (
        f"- Dorling's model predicts {_span(pred, '.1f')} km where {_span(act, '.1f')} km are "
        f"achievable at the speed it favours{'' if over else ' (not everywhere less)'}"
        f": flown there, the drone loses {_span(lost, '.0f')} % of the achievable range."
    )
    return [
        "## 4. Against the literature's simpler models (paper Eqs. 36-37)",
        "",
        "`energy/baselines.py` implements both, with their parameters:",
        "",
        "- **D'Andrea** (IEEE T-ASE 11(3), 2014): EPM = m g / (η r(V)). r(V) is taken from our own",
        "  model at the empty mass, r(V) = m_e g / (η EPM_ours(V, m_e)), which makes the two "
        "models",
        "  agree exactly at the empty mass at every speed; all that differs is the mass dependence",
        f"  (the fairest version of Eq. 36). Maximum r = {d['max_lift_to_drag']:.2f} for "
        f"`{preset}`. D'Andrea's own constants",
        f"  (r = {d['constant_lift_to_drag']:g}, η = {d['constant_drivetrain_efficiency']:g}) are "
        "available as `DAndreaModel.constant()` and used in section 5.",
        "- **Dorling et al.** (IEEE T-SMC 47(1), 2017): P = (g m)^1.5 / (η √(2 n ρ ς)), ideal "
        "hover",
        f"  power, with the drone's rotors (n = {g['rotor_count']}, ς = π R² = "
        f"{g['rotor_disk_area_m2']:.3f} m² for `{preset}`), ρ = "
        f"{g['air_density_kg_per_m3']:g} kg/m³",
        f"  and η = {g['drivetrain_efficiency']:g} (the preset's motor and speed controller). "
        "EPM = P/V "
        "falls as 1/V without bound, so the",
        "  model has no optimal speed: it flies as fast as allowed, here the fastest level speed",
        f"  our model permits at that mass (pitch limit {lit['max_pitch_deg']:.0f}°, rotor-speed "
        "limit).",
        "",
        f"Preset: `{preset}` ({kind}, like the paper's Figs. 5-7; {lit['empty_mass_kg']:g} kg "
        f"empty, up to {lit['max_payload_kg']:.1f} kg",
        f"payload), masses {_join([f'{m:.1f}' for m in masses])} kg, in paper mode: "
        f"the preset's {lit['preset_avionics_power_w']:.0f} W of avionics power set to 0, the "
        "model in which the paper's EPM* = C·m holds exactly (with avionics power C depends "
        "on the mass; the presets table above gives C at the empty mass).",
        "",
        f"![literature]({fig}{figures['literature']})",
        "",
        f"**Fixed power of mass at a fixed speed.** Spread (max/min − 1) across the "
        f"{_word(len(masses))} masses:",
        "",
        "| speed | D'Andrea EPM/m | Dorling EPM/m^1.5 | ours EPM/m |",
        "|---|---|---|---|",
        *fixed,
        "",
        opt_line,
        "",
        f"**Optimal speeds and ranges** (usable energy {lit['usable_energy_j'] / 1e6:.2f} MJ; "
        '"actual" = the speed that model',
        "recommends, flown in our model):",
        "",
        *table,
        "",
        d_bullet,
        g_bullet,
    ]


_MODEL_LABELS = {"dandrea_fitted": "D'Andrea, r(V) fitted", "dorling": "Dorling"}


def _routing(rc: dict, lit: dict, fig: str, figures: dict) -> list[str]:
    title = ["## 5. Routing consequence", ""]
    if rc.get("status") != "ok":
        return [*title, f"Not run: {rc.get('reason', 'routing unavailable')}."]
    n = rc["instances"]
    fleet = rc["fleet"]
    side_km = 2 * rc["area_half_side_m"] / 1000
    lo, hi = rc["payload_range_kg"]
    optimal = sum(r["status"] == "optimal" for r in rc["ours"])
    exact = all(r["method"] == "exact" for r in rc["ours"])
    proven = (
        f"proven optimal{' (exact method)' if exact else ''} on all {n}"
        if optimal == n
        else f"proven optimal on {optimal} of {n}"
    )
    c, v = rc["planning_c_j_per_m_per_kg"], rc["flown_speed_mps"]
    d = lit["dandrea"]
    labels = {
        **_MODEL_LABELS,
        "dandrea_constant": f"D'Andrea, r = {d['constant_lift_to_drag']:g}, "
        f"η = {d['constant_drivetrain_efficiency']:g}",
    }

    def cs(name: str) -> str:
        return " / ".join(f"{x:.3f}" for x in c[name])

    def speeds(name: str) -> str:
        if all(s is None for s in v[name]):
            return "V*"
        return " / ".join("V*" if s is None else f"{s:.1f}" for s in v[name]) + " m/s"

    identical = all(
        abs(a / b - 1) < _SAME for a, b in zip(c["dandrea_fitted"], c["ours"], strict=True)
    )
    summ = rc["summary"]
    table = [
        "| model planned with | same plan as ours | extra energy, routing only (mean / max) | "
        "extra energy, at its speed (mean / max) |",
        "|---|---|---|---|",
    ]
    for name in ("dandrea_fitted", "dandrea_constant", "dorling"):
        s = summ[name]
        w, ws = s["waste_fraction"], s["waste_fraction_at_its_speed"]
        table.append(
            f"| {labels[name]} | {s['instances_same_plan']} of {n} | {_pct_auto(w['mean'])} / "
            f"{_pct_auto(w['max'])} | {_pct_auto(ws['mean'])} / {_pct_auto(ws['max'])} |"
        )

    battery = sum(s["instances_over_battery_in_our_model"] for s in summ.values())
    unserved = sum(s["instances_with_unserved"] for s in summ.values())
    if battery == 0 and unserved == 0:
        limits = "No plan broke our model's battery limit or went unserved."
    else:
        limits = (
            f"{battery} plans broke our model's battery limit and {unserved} left deliveries "
            "unserved."
        )
    fitted = summ["dandrea_fitted"]
    if fitted["instances_same_plan"] == n and fitted["waste_fraction"]["max"] < 1e-9:
        linear = (
            "The linear simpler model that is\nright at one mass routes exactly like ours, "
            "because the routing decision depends only on\nthe C ratios between drone types; it "
            "wastes energy only by flying every load at one speed."
        )
    else:
        linear = (
            "The linear simpler model that is\nright at one mass plans like ours in "
            f"{fitted['instances_same_plan']} of {n} instances."
        )
    wrong = [
        summ["dandrea_constant"]["waste_fraction"]["mean"],
        summ["dorling"]["waste_fraction"]["mean"],
    ]
    speed_waste = summ["dorling"]["waste_fraction_at_its_speed"]["mean"]
    far = "far more" if speed_waste > 3 * max(wrong) else "more"
    return [
        *title,
        f"{n} random instances: a depot and {rc['deliveries_per_instance']} deliveries uniform in "
        f"a {side_km:g} km × {side_km:g} km square, payloads",
        f"{lo:.1f}-{hi:.1f} kg, a fleet of {_join([f'one `{p}`' for p in fleet])} (unlimited "
        f"sorties, in paper mode: no avionics power, so that the linear cost is exact), seed "
        f"{rc['seed']}.",
        "`routing.solve` plans each with every model's C (it optimises Σ C (m_v + on board) L, Eq.",
        "35); every plan is re-scored with ours (a) through `routing.evaluate` with our C, i.e.",
        "flown at our V*(m) on every leg — the cost of the routing choices alone — and (b) leg by",
        "leg in our full model at the speed its model recommends. Our own plans are "
        f"{proven}; their mean energy is {rc['ours_mean_energy_wh']:.1f} Wh.",
        "",
        f"Planning C (J/m/kg, {' / '.join(fleet)}): ours {cs('ours')}; D'Andrea fitted "
        f"{cs('dandrea_fitted')}",
        f"({'identical to ours, ' if identical else ''}flown at {speeds('dandrea_fitted')}); "
        f"D'Andrea constant {cs('dandrea_constant')} (flown at",
        f"{speeds('dandrea_constant')}); Dorling {cs('dorling')} (secant of m^1.5 at mid payload, "
        f"flown at {speeds('dorling')}, the",
        "fastest speed within the limits at every load).",
        "",
        f"![routing waste]({fig}{figures['routing']})",
        "",
        *table,
        "",
        f"{limits} {linear}",
        "Wrong C ratios between types (D'Andrea's single constant, Dorling's hover power) waste",
        f"{_span([100 * w for w in wrong], '.1f')} % on average through the routing choices; "
        f"Dorling's preference for speed wastes {far}",
        f"({_pct_auto(speed_waste)} on average).",
    ]


def _limits(fl: dict) -> list[str]:
    off = fl["attitude"]["with_tilt_offset"]
    c_bd = fl["attitude"]["body_drag_coefficient_kg_per_m"]
    speeds = [f["airspeed_mps"] for f in fl["flights_airspeed"].values()]
    optimal = fl["preset_optimal_speed_empty_mps"]
    near = (
        f"no measurement near the model's optimal airspeed of {optimal:.0f} m/s"
        if optimal > max(speeds) + _NEAR_OPTIMUM_MPS
        else f"the fastest flight is near the model's optimal airspeed of {optimal:.0f} m/s"
    )
    return [
        "## Limits of this validation",
        "",
        "- One propeller on one bench (static only; no forward-flight rotor data).",
        f"- {_word(len(speeds), capital=True)} flights of one drone, at airspeeds of "
        f"{_span(speeds, '.1f')} m/s, with a borrowed blade shape (T-Motor 28\", pitched to "
        f"the 1345's 4.5 in) and borrowed section constants; {near}.",
        "- C_BD comes from attitude with one steady wind per flight; gusts and a level offset "
        "of the attitude sensor bias it. Fitting a constant offset as well gives C_BD = "
        f"{off['body_drag_coefficient_kg_per_m']:.3f} kg/m with an offset of "
        f"{off['offset_deg']:.1f}° (velocity residual {off['residual_rms_mps']:.2f} m/s against "
        f"{fl['attitude']['residual_rms_mps']:.2f} m/s without), "
        f"{_pct(off['body_drag_coefficient_kg_per_m'] / c_bd - 1)} from the value used. "
        "η and the avionics power are fitted, not measured: the "
        "avionics term also absorbs any constant power the rotor model misses.",
        "- The literature and routing comparisons use the presets in paper mode (no avionics), "
        "where EPM* = C·m holds exactly.",
        "- The routing comparison uses random instances and one fleet; Dorling's non-linear mass",
        "  dependence is planned through a linear secant because `routing` accepts only C·m·L.",
    ]


# A wrapped line must not start like markdown block syntax ("- ", "+ ", "20. ", "#", ">", "|").
_GLUE = "\x00"
_UNITS = "|".join(re.escape(u) for u in ("m/s", "s", "W", "g", "kg", "km", "rpm", "MJ", "Wh"))
_BLOCK_START = re.compile(r"^([-+*] |\d+[.)] |#|>|\|)")


def _glue(text: str) -> str:
    """Spaces that must not become line breaks (inside code, before units and "%", around
    "=") replaced by ``_GLUE``, so that "173 %" or "r = 3" never splits across lines."""
    text = re.sub(r"`[^`]*`", lambda m: m.group().replace(" ", _GLUE), text)
    text = re.sub(r" (?=%)", _GLUE, text)
    text = text.replace(" = ", f"{_GLUE}={_GLUE}")
    return re.sub(rf"(?<=\d) (?=({_UNITS})(\W|$))", _GLUE, text)


def _wrap(text: str, indent: str = "") -> str:
    """``text`` filled to ``_WIDTH`` columns, never starting a line like a markdown block."""
    text = _glue(text)
    for width in range(_WIDTH, _WIDTH - 20, -1):
        lines = textwrap.wrap(
            text,
            width=width,
            subsequent_indent=indent,
            break_long_words=False,
            break_on_hyphens=False,
        )
        if not any(_BLOCK_START.match(line.strip()) for line in lines[1:]):
            return "\n".join(lines).replace(_GLUE, " ")
    return text.replace(_GLUE, " ")  # unreachable in practice; one long line is valid markdown


def _rewrap(block: str) -> str:
    """Re-fill a paragraph or list; tables, code, headings, figures and quotes stay as they are."""
    if block.startswith(("|", "```", "#", "![", ">")):
        return block
    if block.startswith("- "):
        items = re.split(r"\n(?=- )", block)
        return "\n".join(_wrap(" ".join(i.split()), indent="  ") for i in items)
    return _wrap(" ".join(block.split()))


def render_page(
    results: dict,
    figure_dir: str = "validation",
    out_label: str = DEFAULT_OUT,
    page_label: str = DEFAULT_PAGE,
) -> str:
    """The whole markdown of the validation page, every number taken from ``results``.

    Parameters
    ----------
    results
        The dict :func:`validation.report.run_validation` returns, or ``validation.json``
        loaded back (the two render identically).
    figure_dir
        Folder of the PNG figures relative to the page's folder ("" when they sit together).
    out_label, page_label
        How the regenerate command on the page names the output folder and the page.

    Returns
    -------
    str
        Markdown, ending in one newline.
    """
    fig = f"{figure_dir.rstrip('/')}/" if figure_dir else ""
    figures = results["figures"]
    parts = [
        _header(results, fig, out_label, page_label),
        _presets(results["presets"]),
        _bench(results["bench"], fig, figures),
        _flights(results["flights"], fig, figures),
        _wind(results["wind"], fig, figures),
        _literature(results["literature"], fig, figures),
        _routing(results["routing_consequence"], results["literature"], fig, figures),
        _limits(results["flights"]),
    ]
    text = "\n\n".join("\n".join(p) for p in parts)
    return "\n\n".join(_rewrap(block) for block in text.split("\n\n")) + "\n"


def write_page(results: dict, out_dir: str | Path, page: str | Path) -> Path:
    """Render the page for ``results`` into ``page``, linking the figures in ``out_dir``.

    Parameters
    ----------
    results
        As for :func:`render_page`.
    out_dir
        The folder the figures were written to (``--out``).
    page
        The markdown file to write (``--page``); its folder is created if missing.

    Returns
    -------
    Path
        ``page``.
    """
    page = Path(page)
    page.parent.mkdir(parents=True, exist_ok=True)
    # Links relative to the page, so the page works wherever the repository is checked out.
    rel = os.path.relpath(Path(out_dir).resolve(), page.parent.resolve())
    rel = "" if rel == "." else Path(rel).as_posix()
    text = render_page(results, figure_dir=rel, out_label=str(out_dir), page_label=str(page))
    page.write_text(text, encoding="utf-8")
    return page


def main() -> None:
    """Render the page from ``OUT/validation.json``: ``validation_page.py OUT PAGE``."""
    import argparse
    import json

    p = argparse.ArgumentParser(description="Render docs/validation.md from validation.json.")
    p.add_argument("out", nargs="?", default=DEFAULT_OUT, help="folder with validation.json")
    p.add_argument("page", nargs="?", default=DEFAULT_PAGE, help="markdown file to write")
    args = p.parse_args()
    results = json.loads((Path(args.out) / "validation.json").read_text(encoding="utf-8"))
    print(write_page(results, args.out, args.page))


if __name__ == "__main__":
    main()

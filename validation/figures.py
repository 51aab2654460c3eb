"""Matplotlib (Agg) figures of the validation results; every plotted number is in the JSON."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

_DPI = 110


def _save(fig: plt.Figure, path: Path) -> str:
    fig.tight_layout()
    fig.savefig(path, dpi=_DPI)
    plt.close(fig)
    return path.name


def bench_figure(bench: dict, out_dir: Path) -> str:
    """Thrust and torque relative error against rotor speed, before and after calibration."""
    rpm = np.array(bench["rotor_speed_rpm"])
    fig, axes = plt.subplots(1, 2, figsize=(10, 4), sharex=True)
    labels = {
        "uncalibrated": "α0 = 0 (uncalibrated)",
        "calibrated": "calibrated α0, c_d",
        "calibrated_lift_slope": "calibrated α0, c_d, a",
    }
    styles = {"uncalibrated": "o-", "calibrated": "s-", "calibrated_lift_slope": "x--"}
    for ax, quantity in zip(axes, ("thrust", "torque"), strict=True):
        for key, label in labels.items():
            err = 100 * np.array(bench[key][f"{quantity}_relative_error"])
            rms = 100 * bench[key][f"{quantity}_rms_relative_error"]
            ax.plot(rpm, err, styles[key], ms=3, label=f"{label}: RMS {rms:.1f} %")
        ax.axhline(0, color="k", lw=0.6)
        ax.set_xlabel("rotor speed (rpm)")
        ax.set_ylabel(f"{quantity} error, model vs bench (%)")
        ax.set_title(f'T-Motor 28" static {quantity}')
        ax.legend(fontsize=8)
        ax.grid(alpha=0.3)
    return _save(fig, out_dir / "bench_error.png")


def flights_figure(flights: dict, model_curves: dict, out_dir: Path) -> str:
    """Segment power against airspeed (from attitude) with the model's curves; errors per flight."""
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2))
    ax = axes[0]
    colours = {0.0: "tab:blue", 0.25: "tab:orange", 0.5: "tab:red"}
    for payload, curve in model_curves["curves"].items():
        p = float(payload)
        ax.plot(
            model_curves["speeds_mps"],
            curve,
            "-",
            color=colours.get(p, "k"),
            label=f"model, {1000 * p:.0f} g",
        )
    for s in flights["segments"]:
        ax.errorbar(
            s["airspeed_mps"],
            s["measured_power_w"],
            yerr=s["measured_power_std_w"],
            fmt="o",
            ms=4,
            color=colours.get(s["payload_kg"], "k"),
            alpha=0.7,
            lw=0.8,
        )
        ax.plot(s["ground_speed_mps"], s["measured_power_w"], "x", ms=4, color="0.6")
    ax.plot([], [], "x", color="0.6", label="same segment at ground speed")
    ax.set_xlabel("airspeed from attitude (m/s)")
    ax.set_ylabel("electrical power (W)")
    ax.set_title(
        f"M100 cruise segments (dots, ±1σ) vs model\n"
        f"C_BD = {flights['preset_body_drag_coefficient_kg_per_m']:g} kg/m, "
        f"η = {flights['preset_drivetrain_efficiency']:g}, "
        f"avionics {flights['preset_avionics_power_w']:g} W"
    )
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    ax.set_ylim(bottom=0)

    ax = axes[1]
    ids = sorted(flights["flights_airspeed"])
    x = np.arange(len(ids))
    bars = {
        "at ground speed": flights["flights_ground_speed"],
        "at airspeed (preset)": flights["flights_airspeed"],
        "at airspeed, held out": flights["flights_held_out"],
    }
    width = 0.8 / len(bars)
    for k, (label, table) in enumerate(bars.items()):
        err = [100 * table[i]["relative_error"] if i in table else np.nan for i in ids]
        ax.bar(x + (k - 1) * width, err, width, label=label)
    air = flights["flights_airspeed"]
    ax.set_xticks(x)
    ax.set_xticklabels(
        [
            f"{i}\n{1000 * air[i]['payload_kg']:.0f} g\n{air[i]['airspeed_mps']:.1f} m/s"
            for i in ids
        ],
        fontsize=7,
    )
    ax.axhline(0, color="k", lw=0.6)
    ax.set_ylabel("model − measured (% of measured)")
    ax.set_title(
        f"error per flight; held out RMS {100 * flights['held_out_rms_relative_error']:.1f} %"
    )
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3, axis="y")
    return _save(fig, out_dir / "m100_flights.png")


def wind_figure(wind: dict, out_dir: Path) -> str:
    """EPM per ground metre against airspeed in head, tail and crosswind; V* against headwind."""
    opt = wind["optimum_against_headwind"]
    panels = 2 if opt["status"] == "ok" else 1
    fig, axes = plt.subplots(1, panels, figsize=(5.5 * panels, 4.2), squeeze=False)
    ax = axes[0][0]
    v = np.array(wind["airspeed_mps"])
    styles = {"calm": "k-", "head": "r-", "tail": "g-", "cross": "b--"}
    for name, epm in wind["epm_j_per_m"].items():
        y = np.array([np.nan if e is None else e for e in epm])
        label = "calm" if name == "calm" else f"{wind['wind_speed_mps']:g} m/s {name}wind"
        ax.plot(v, y, styles.get(name, "-"), label=label)
    if opt["status"] == "ok":
        # The core's optimum in the same headwind must sit at the bottom of the red curve.
        (best,) = [
            r for r in opt["rows"] if r["feasible"] and r["headwind_mps"] == wind["wind_speed_mps"]
        ] or [None]
        if best is not None:
            ax.plot(best["airspeed_mps"], best["epm_j_per_m"], "r*", ms=11, label="optimum")
    calm = np.array([np.nan if e is None else e for e in wind["epm_j_per_m"]["calm"]])
    ax.set_ylim(0, 2.5 * np.nanmin(calm))
    ax.set_xlabel("airspeed (m/s)")
    ax.set_ylabel("electrical energy per metre of ground track (J/m)")
    ax.set_title(f"{wind['preset']} at {wind['total_mass_kg']:g} kg")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    if panels == 2:
        ax = axes[0][1]
        rows = [r for r in opt["rows"] if r["feasible"]]
        head = [r["headwind_mps"] for r in rows]
        ax.plot(head, [r["airspeed_mps"] for r in rows], "o-", label="best airspeed")
        ax.plot(head, [r["ground_speed_mps"] for r in rows], "s--", label="its ground speed")
        ax.set_xlabel("headwind (m/s)")
        ax.set_ylabel("speed (m/s)")
        ax.set_title("energy-minimising speed against headwind")
        ax.legend(fontsize=8)
        ax.grid(alpha=0.3)
    return _save(fig, out_dir / "wind_epm.png")


def literature_figure(lit: dict, out_dir: Path) -> str:
    """EPM, EPM/m and EPM/m^1.5 against speed: ours (solid) vs D'Andrea and Dorling."""
    v = np.array(lit["speeds_mps"])
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.4))
    cmap = plt.get_cmap("viridis")
    n = len(lit["curves"])
    for k, c in enumerate(lit["curves"]):
        m = c["total_mass_kg"]
        col = cmap(k / max(n - 1, 1))
        ours = np.array([np.nan if x is None else x for x in c["ours_epm_j_per_m"]])
        dan = np.array(c["dandrea_epm_j_per_m"])
        dor = np.array(c["dorling_epm_j_per_m"])
        for ax, scale in zip(axes, (1.0, m, m**1.5), strict=True):
            ax.plot(v, ours / scale, "-", color=col, label=f"ours, {m:.1f} kg")
            if ax is not axes[2]:
                ax.plot(v, dan / scale, "--", color=col, label=f"D'Andrea, {m:.1f} kg")
            if ax is not axes[1]:
                ax.plot(v, dor / scale, ":", color=col, lw=2, label=f"Dorling, {m:.1f} kg")
        row = lit["optimal_speeds_and_ranges"][k]
        axes[1].plot(row["ours_optimal_speed_mps"], row["ours_c_j_per_m_per_kg"], "k*", ms=9)
    axes[0].set_ylabel("EPM (J/m)")
    axes[1].set_ylabel("EPM / m (J/m/kg)")
    axes[2].set_ylabel("EPM / m^1.5 (J/m/kg^1.5)")
    axes[0].set_title("EPM: ours (solid), D'Andrea (dashed), Dorling (dotted)")
    axes[1].set_title(
        "EPM/m: D'Andrea's collapse to one curve;\nours touch one value C at V*(m) (★)"
    )
    axes[2].set_title("EPM/m^1.5: Dorling's collapse to one curve")
    # The curves rise steeply at low speed; scale each panel to its interesting range:
    # a few times the largest of the per-mass minima of our curves.
    for ax, power in zip(axes, (0.0, 1.0, 1.5), strict=True):
        lows = []
        for c in lit["curves"]:
            ours = np.array([np.nan if x is None else x for x in c["ours_epm_j_per_m"]])
            lows.append(np.nanmin(ours) / c["total_mass_kg"] ** power)
        ax.set_ylim(0, 3.0 * max(lows))
        ax.set_xlabel("airspeed (m/s)")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=6, ncol=2)
    fig.suptitle(f"{lit['drone_name']} (preset {lit['preset']})", fontsize=10)
    return _save(fig, out_dir / "literature_epm.png")


def routing_figure(rc: dict, out_dir: Path) -> str:
    """Energy each baseline's plans waste, re-scored with our model, per instance.

    Two panels: the routing choices alone (flown at our V*; often exactly 0 %, as a simpler
    model picks the same plan) and the plan flown at the speed its model recommends. Every
    bar is labelled with its value, so a panel of zeros reads as "no waste", not as empty.
    """
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.2))
    names = list(rc["waste_by_model"])
    width = 0.8 / max(len(names), 1)
    keys = (
        ("waste_fraction", "routing choices only (flown at our V*)"),
        ("waste_fraction_at_its_speed", "flown at the speed its model recommends"),
    )
    for ax, (key, title) in zip(axes, keys, strict=True):
        for j, name in enumerate(names):
            waste = 100 * np.array([r[key] for r in rc["waste_by_model"][name]])
            x = np.arange(1, waste.size + 1) + (j - (len(names) - 1) / 2) * width
            bars = ax.bar(x, waste, width, label=name)
            ax.bar_label(bars, labels=[f"{w:.1f}" for w in waste], fontsize=6, padding=1)
        ax.axhline(0, color="k", lw=0.6)
        ax.set_xticks(np.arange(1, len(rc["ours"]) + 1))
        ax.set_xlabel("instance")
        ax.set_ylabel("extra energy vs our plan, by our model (%)")
        ax.set_title(title, fontsize=10)
        ax.margins(y=0.15)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    fig.suptitle("Plans made with a simpler model, re-scored with ours", fontsize=11)
    return _save(fig, out_dir / "routing_waste.png")

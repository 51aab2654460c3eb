"""Energy-core benchmarks: cold and warm optima, with and without avionics power, and the
wind table.

Prints one JSON line per measurement: ``{"name", "value", "unit"}``. Targets (issues 2, 10),
on the project's 2-core machine:

- paper mode (no avionics power): cold solve of Θ* and C, warm answer for a new payload, no
  worse than before the second round (``--base DIR``: the same measurements of an older
  checkout, e.g. ``git worktree add --detach /tmp/base ee5316a``, run in a subprocess in the
  same run and reported as ``energy.base.*`` with ratios ``energy.ratio.*``);
- a cold optimum with avionics power (a new drone: the per-mass interpolant is built): ≤ 5 ms;
- a warm answer with avionics power (every preset has it): ≤ 5 µs, from the checked state
  series; ``energy.warm_avionics_exact`` is the model evaluated at the interpolated pitch
  (the answer before the series, still the fallback) in the same run, for the ratio;
- ``CruiseTable`` build in a 6 m/s wind, and its evaluation for 40,000 (mass, track) pairs.

    .venv/bin/python bench/energy.py [--repeats N] [--base /tmp/base]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

# Run as a script, this folder comes first on sys.path and this file would shadow the
# ``energy`` package it measures; drop the folder.
sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != Path(__file__).parent.resolve()]

import numpy as np  # noqa: E402

from energy import (  # noqa: E402
    PRESETS,
    CruiseTable,
    Wind,
    optimal_cruise,
    optimum_at_mass,
    solve_optimum,
)


def emit(name: str, value: float, unit: str) -> None:
    print(json.dumps({"name": name, "value": value, "unit": unit}), flush=True)


def _fresh(drone, i: int):
    """A drone never seen before (a new mass), parsed anew so no cache can answer."""
    d = drone.model_copy(update={"empty_mass_kg": drone.empty_mass_kg * (1 + 1e-6 * i)})
    return d.model_validate(d.model_dump())


def paper_drone():
    """octo-16 without avionics power: the paper's model, where EPM* = C·m."""
    base = PRESETS["octo-16"]
    if "avionics_power_w" in type(base).model_fields:
        return base.model_copy(update={"avionics_power_w": 0.0})
    return base


def cold_solves_s(repeats: int) -> list[float]:
    drones = [_fresh(paper_drone(), i) for i in range(1, repeats + 1)]
    times = []
    for drone in drones:
        t0 = time.perf_counter()
        solve_optimum(drone)
        times.append(time.perf_counter() - t0)
    return times


def cold_avionics_s(repeats: int, avionics_w: float = 50.0) -> list[float]:
    """A new drone with avionics power: build its Θ*(m) interpolant and answer one mass."""
    base = PRESETS["octo-16"].model_copy(update={"avionics_power_w": avionics_w})
    drones = [_fresh(base, i) for i in range(1, repeats + 1)]
    times = []
    for drone in drones:
        mass = drone.empty_mass_kg + 0.5 * drone.max_payload_kg
        t0 = time.perf_counter()
        optimum_at_mass(drone, mass)
        times.append(time.perf_counter() - t0)
    return times


def warm_answers_s(repeats: int, drone, inline: bool = False) -> list[float]:
    """A new payload for a solved drone: the object itself, or (``inline``) an equal drone
    parsed anew, as an inline drone in each HTTP request is."""
    optimal_cruise(drone, 0.0)
    payloads = [drone.max_payload_kg * i / repeats for i in range(repeats)]
    times = []
    for p in payloads:
        d = type(drone).model_validate(drone.model_dump()) if inline else drone
        t0 = time.perf_counter()
        optimal_cruise(d, p)
        times.append(time.perf_counter() - t0)
    return times


def warm_avionics_exact_s(repeats: int, drone) -> list[float]:
    """As :func:`warm_answers_s` for ``drone``, through the exact fallback path."""
    from energy.cruise import check_payload
    from energy.mass_optimum import _exact_optimum_at_mass

    optimal_cruise(drone, 0.0)
    masses = [check_payload(drone, drone.max_payload_kg * i / repeats) for i in range(repeats)]
    times = []
    for m in masses:
        t0 = time.perf_counter()
        _exact_optimum_at_mass(drone, m)
        times.append(time.perf_counter() - t0)
    return times


def table_s(repeats: int) -> tuple[list[float], list[float]]:
    """CruiseTable build (a new drone each time) and a 40,000-pair evaluation."""
    builds, evals = [], []
    wind = Wind(6.0, 250.0)
    rng = np.random.default_rng(0)
    for i in range(1, repeats + 1):
        drone = _fresh(PRESETS["octo-16"], i)
        t0 = time.perf_counter()
        table = CruiseTable(drone, wind)
        builds.append(time.perf_counter() - t0)
        mass = rng.uniform(drone.empty_mass_kg, drone.max_total_mass_kg, 40_000)
        track = rng.uniform(0.0, 360.0, 40_000)
        t0 = time.perf_counter()
        table.epm_j_per_m(mass, track)
        table.ground_speed_mps(mass, track)
        evals.append(time.perf_counter() - t0)
    return builds, evals


def leg_cost_table_s(repeats: int) -> None:
    """Routing's leg-cost table in wind for 200 deliveries (40,401 legs; target ≤ 1 s).

    Cold: a new wind each time, so the energy core's cruise table is fitted too; then the
    cost model prices every leg at empty mass and fully loaded (its linearisation) and at one
    payload (issue 10; added by H-cost).
    """
    import numpy as np

    from energy.conditions import FlightConditions, Wind
    from routing import ProblemData, VehicleType
    from routing.model.cost_model import track_deg_planar

    drone = PRESETS["octo-16"]
    rng = np.random.default_rng(0)
    xy = rng.uniform(-5000, 5000, size=(201, 2))
    xy[0] = 0.0
    d = np.hypot(xy[:, None, 0] - xy[None, :, 0], xy[:, None, 1] - xy[None, :, 1])
    track = track_deg_planar(xy[:, 0], xy[:, 1])
    q = np.concatenate([[0.0], rng.uniform(0.2, 3.0, 200)])
    vt = VehicleType("octo-16", solve_optimum(drone).c_j_per_m_per_kg, drone.empty_mass_kg,
                     drone.max_payload_kg, drone.usable_energy_j, drone=drone)
    i, j = np.indices(d.shape)
    times = []
    for k in range(repeats):
        wind = Wind(6.0, 250.0 + 7.0 * k)  # never seen before: nothing cached
        t0 = time.perf_counter()
        data = ProblemData(d, q, (vt,), conditions=FlightConditions(wind=wind), track_deg=track)
        data.cost.linearised(0)
        data.cost.leg_energy_j(0, i, j, 1.5)
        times.append(time.perf_counter() - t0)
    emit("energy.leg_cost_table_200_wind.median", statistics.median(times), "s")
    emit("energy.leg_cost_table_200_wind.max", max(times), "s")


def median_ms(xs: list[float]) -> float:
    return statistics.median(xs) * 1e3


def p95(xs: list[float]) -> float:
    return sorted(xs)[int(0.95 * len(xs))]


def run_base(base: Path, repeats: int) -> dict[str, tuple[float, str]]:
    """The older checkout's own benchmark, in a subprocess that imports its ``energy``."""
    env = dict(os.environ, PYTHONPATH=str(base))
    out = subprocess.run(
        [sys.executable, str(base / "bench" / "energy.py"), "--repeats", str(repeats)],
        cwd=base,
        env=env,
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    rows = [json.loads(line) for line in out.splitlines() if line.strip()]
    return {row["name"]: (row["value"], row["unit"]) for row in rows}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=300)
    parser.add_argument("--base", type=Path, default=None, help="older checkout to compare")
    args = parser.parse_args()
    n = args.repeats
    cold_solves_s(10)  # warm up imports and numpy dispatch
    cold_avionics_s(3)
    cold = cold_solves_s(n)
    warm = warm_answers_s(n * 10, paper_drone())
    warm_inline = warm_answers_s(n, paper_drone(), inline=True)
    avionics = cold_avionics_s(n)
    warm_avionics = warm_answers_s(n * 10, PRESETS["octo-16"])
    warm_avionics_inline = warm_answers_s(n, PRESETS["octo-16"], inline=True)
    warm_exact = warm_avionics_exact_s(n * 10, PRESETS["octo-16"])
    builds, evals = table_s(max(3, n // 30))
    emit("energy.cold_solve.median", median_ms(cold), "ms")
    emit("energy.cold_solve.p95", p95(cold) * 1e3, "ms")
    emit("energy.warm_payload.median", statistics.median(warm) * 1e6, "us")
    emit("energy.warm_payload.p95", p95(warm) * 1e6, "us")
    emit("energy.warm_payload_inline_drone.median", statistics.median(warm_inline) * 1e6, "us")
    emit("energy.cold_avionics.median", median_ms(avionics), "ms")
    emit("energy.cold_avionics.p95", p95(avionics) * 1e3, "ms")
    emit("energy.warm_avionics_payload.median", statistics.median(warm_avionics) * 1e6, "us")
    emit("energy.warm_avionics_payload.p95", p95(warm_avionics) * 1e6, "us")
    emit(
        "energy.warm_avionics_payload_inline_drone.median",
        statistics.median(warm_avionics_inline) * 1e6,
        "us",
    )
    emit("energy.warm_avionics_exact.median", statistics.median(warm_exact) * 1e6, "us")
    emit(
        "energy.ratio.warm_avionics_payload_vs_exact",
        statistics.median(warm_avionics) / statistics.median(warm_exact),
        "x",
    )
    emit("energy.cruise_table_build_wind6.median", median_ms(builds), "ms")
    emit("energy.cruise_table_eval_40000.median", median_ms(evals), "ms")
    leg_cost_table_s(3)
    if args.base is not None:
        base = run_base(args.base, n)
        for name, (value, unit) in base.items():
            emit(f"energy.base.{name.removeprefix('energy.')}", value, unit)
        for name, mine in (
            ("cold_solve.median", median_ms(cold)),
            ("warm_payload.median", statistics.median(warm) * 1e6),
            ("cold_avionics.median", median_ms(avionics)),
            ("warm_avionics_payload.median", statistics.median(warm_avionics) * 1e6),
        ):
            theirs = base.get(f"energy.{name}", (None, ""))[0]
            if theirs:
                emit(f"energy.ratio.{name}", mine / theirs, "x")


if __name__ == "__main__":
    main()

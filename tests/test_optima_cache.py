"""The committed cache of the presets' optima (energy/optima_cache.py, issue 18).

Every preset is in it under today's key, and re-solving each gives the same numbers, so a
preset answered from the cache answers what a solve would; any other drone is solved.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from energy import optima_cache
from energy.mass_optimum import (
    MassOptimum,
    mass_optimum,
    max_takeoff_mass_kg,
    optimum_at_mass,
    solve_mass_optimum,
    solve_max_takeoff_mass_kg,
)
from energy.presets import PRESETS

RTOL = 1e-9


def _close(a, b) -> bool:
    """Nested JSON values equal, floats to RTOL (absolute 1e-15 for terms near zero)."""
    if isinstance(a, dict):
        return a.keys() == b.keys() and all(_close(a[k], b[k]) for k in a)
    if isinstance(a, list | tuple):
        return len(a) == len(b) and all(_close(x, y) for x, y in zip(a, b, strict=True))
    if isinstance(a, float) or isinstance(b, float):
        return math.isclose(a, b, rel_tol=RTOL, abs_tol=1e-15)
    return a == b


@pytest.mark.parametrize("preset", sorted(PRESETS))
def test_each_preset_is_cached_and_re_solves_to_the_same_numbers(preset):
    drone = PRESETS[preset]
    stored = optima_cache.lookup(drone, "mass_optimum")
    assert stored is not None, (
        f"{preset} is not in {optima_cache.CACHE_PATH.name} under today's key: "
        "run tools/preset_optima.py (and bump PHYSICS_VERSION if the physics changed)"
    )
    solved = solve_mass_optimum(drone)
    # The fitted series is compared by what it answers (below), not coefficient by
    # coefficient: its high-order terms are ill-conditioned, and another scipy or CPU moves
    # them by 1e-8 relative while every answer stays the same to 1e-9.
    fresh = solved.to_json()
    assert _close({k: v for k, v in stored.items() if k != "series"},
                  {k: v for k, v in fresh.items() if k != "series"})
    assert stored["series"].keys() == fresh["series"].keys()
    assert np.shape(stored["series"]["rows"]) == np.shape(fresh["series"]["rows"])
    assert _close(optima_cache.lookup(drone, "max_takeoff_mass_kg"),
                  solve_max_takeoff_mass_kg(drone))
    # The answers a request gets, from the cache and from a fresh solve, at several masses.
    cached = MassOptimum.from_json(drone, stored)
    for mass in np.linspace(drone.empty_mass_kg, drone.max_total_mass_kg, 25):
        assert cached.series is not None and solved.series is not None
        assert _close(list(cached.series.evaluate(float(mass))),
                      list(solved.series.evaluate(float(mass))))


def test_the_live_answer_comes_from_the_cache():
    drone = PRESETS["m100"]
    stored = optima_cache.lookup(drone, "mass_optimum")
    assert mass_optimum(drone).to_json() == stored
    assert max_takeoff_mass_kg(drone) == optima_cache.lookup(drone, "max_takeoff_mass_kg")


def test_a_label_is_not_a_parameter_but_any_number_is():
    drone = PRESETS["m100"]
    assert optima_cache.drone_key(drone.model_copy(update={"name": "mine"})) == \
        optima_cache.drone_key(drone)
    # The last bit of a derived parameter (numpy's arctan may differ between CPUs) is not.
    ulp = drone.model_copy(update={"rotor_radius_m": math.nextafter(drone.rotor_radius_m, 1.0)})
    assert ulp.rotor_radius_m != drone.rotor_radius_m
    assert optima_cache.drone_key(ulp) == optima_cache.drone_key(drone)
    heavier = drone.model_copy(update={"avionics_power_w": drone.avionics_power_w + 1.0})
    assert optima_cache.lookup(heavier, "mass_optimum") is None
    # ... and such a drone is solved: its optimum differs from the preset's.
    state = optimum_at_mass(heavier, drone.empty_mass_kg + 0.5)
    assert state.power_w > optimum_at_mass(drone, drone.empty_mass_kg + 0.5).power_w


def test_another_physics_version_misses(monkeypatch):
    drone = PRESETS["m100"]
    key = optima_cache.drone_key(drone)
    monkeypatch.setattr(optima_cache, "PHYSICS_VERSION", optima_cache.PHYSICS_VERSION + 1)
    assert optima_cache.drone_key(drone) != key
    optima_cache._table.cache_clear()
    try:
        assert optima_cache.lookup(drone, "mass_optimum") is None
    finally:
        monkeypatch.undo()
        optima_cache._table.cache_clear()
    assert optima_cache.lookup(drone, "mass_optimum") is not None


@pytest.mark.parametrize("preset", sorted(PRESETS))
def test_each_presets_paper_optimum_is_cached_and_re_solves_to_the_same_numbers(preset):
    from energy.optimum import OPTIMUM_FIELDS, solve_optimum, solve_optimum_fresh

    drone = PRESETS[preset]
    stored = optima_cache.lookup(drone, "optimum")
    assert stored is not None, f"{preset}'s Θ* and C are not cached: run tools/preset_optima.py"
    fresh = solve_optimum_fresh(drone)
    live = solve_optimum(drone)
    for name in OPTIMUM_FIELDS:
        assert _close(stored[name], getattr(fresh, name)), name
        assert _close(getattr(live, name), getattr(fresh, name)), name

"""Write the committed cache of the presets' optima (energy/data/preset_optima.json).

Run after any change of the physics or of a preset (bump
``energy.optima_cache.PHYSICS_VERSION`` first when the physics changed)::

    PYTHONPATH=$PWD .venv/bin/python tools/preset_optima.py          # rewrite it
    PYTHONPATH=$PWD .venv/bin/python tools/preset_optima.py --check  # exit 1 if stale

``tests/test_optima_cache.py`` fails while the file is stale (a preset not under today's
key) or wrong (a re-solve that differs).
"""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any

from energy.drone import Drone
from energy.errors import InfeasibleError
from energy.mass_optimum import solve_mass_optimum, solve_max_takeoff_mass_kg
from energy.optima_cache import CACHE_PATH, PHYSICS_VERSION, drone_key
from energy.optimum import OPTIMUM_FIELDS, solve_optimum_fresh
from energy.presets import PRESETS


def solve_entry(drone: Drone) -> dict[str, Any]:
    """Solve what the cache holds for ``drone`` (never reading the cache)."""
    entry: dict[str, Any] = {"mass_optimum": solve_mass_optimum(drone).to_json()}
    opt = solve_optimum_fresh(drone)
    entry["optimum"] = {k: getattr(opt, k) for k in OPTIMUM_FIELDS}
    try:
        entry["max_takeoff_mass_kg"] = solve_max_takeoff_mass_kg(drone)
    except InfeasibleError:
        pass  # not cached: every use solves again and raises with its own message
    return entry


def build() -> dict[str, Any]:
    """The whole cache document for today's presets and physics."""
    optima = {}
    for preset_id, drone in sorted(PRESETS.items()):
        optima[drone_key(drone)] = {"preset": preset_id, **solve_entry(drone)}
    return {"physics_version": PHYSICS_VERSION, "optima": optima}


def render(document: dict[str, Any]) -> str:
    """The file's text (stable, so that a rewrite of an unchanged cache is no diff)."""
    return json.dumps(document, indent=1, sort_keys=True, allow_nan=False) + "\n"


def main(argv: list[str] | None = None) -> int:
    """Rewrite the committed cache, or with ``--check`` exit 1 when it is stale."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--check", action="store_true", help="only check; exit 1 if stale")
    args = parser.parse_args(argv)
    text = render(build())
    if args.check:
        current = CACHE_PATH.read_text(encoding="utf-8") if CACHE_PATH.exists() else ""
        if current != text:
            print(f"{CACHE_PATH} is stale: run tools/preset_optima.py", file=sys.stderr)
            return 1
        return 0
    CACHE_PATH.write_text(text, encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""The presets' solved optima, committed beside the code so that answering one solves nothing.

A preset's optimum (its Θ*(m) series, :func:`energy.mass_optimum.mass_optimum`, and the
largest mass its cruise flies, :func:`energy.mass_optimum.max_takeoff_mass_kg`) takes a few
root-finds and, above all, ``scipy.optimize``'s import: most of what ``droneroute optimum``
on a preset used to spend (issue 18). ``energy/data/preset_optima.json`` holds those
results, keyed by :func:`drone_key`: a hash of every physical parameter of the drone (not
its label) and of :data:`PHYSICS_VERSION`. A drone whose key is not there (an inline drone,
a preset whose numbers changed, a code whose physics moved on) is solved as before, so the
cache can only be missed, never wrong in a way that goes unnoticed:
``tests/test_optima_cache.py`` re-solves every preset and compares (rtol 1e-9).

Floats go through JSON as their shortest repr, which reads back bit for bit, so an answer
from the cache is the very answer a fresh solve gives on this platform.

Regenerate after a physics change (bump :data:`PHYSICS_VERSION` first)::

    python -m energy.optima_cache          # rewrite energy/data/preset_optima.json
    python -m energy.optima_cache --check  # exit 1 if it is stale
"""

from __future__ import annotations

import argparse
import functools
import hashlib
import json
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from energy.drone import Drone

PHYSICS_VERSION = 1
"""Bumped by any change of the energy model or of the solvers that alters a solved optimum
(the re-solving test fails until it is, or until the cache is rewritten)."""

CACHE_PATH = Path(__file__).resolve().parent / "data" / "preset_optima.json"


def drone_key(drone: Drone) -> str:
    """The cache key of ``drone``: SHA-256 of its physical parameters and the physics version.

    The ``name`` is left out (a label changes no number), so an inline copy of a preset
    finds the preset's optimum too.
    """
    params = drone.model_dump_json(exclude={"name"})
    return hashlib.sha256(f"{PHYSICS_VERSION}\n{params}".encode()).hexdigest()


@functools.cache
def _table() -> dict[str, dict[str, Any]]:
    """The committed entries by key; empty when the file is missing or of another version."""
    try:
        data = json.loads(CACHE_PATH.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return {}
    if data.get("physics_version") != PHYSICS_VERSION:
        return {}
    return data.get("optima", {})


def lookup(drone: Drone, what: str) -> Any | None:
    """The cached ``what`` (``"mass_optimum"`` or ``"max_takeoff_mass_kg"``) of ``drone``,
    as stored (JSON), or None when the drone or that entry is not cached."""
    table = _table()
    if not table:
        return None
    entry = table.get(drone_key(drone))
    return None if entry is None else entry.get(what)


def solve_entry(drone: Drone) -> dict[str, Any]:
    """Solve what the cache holds for ``drone`` (without reading the cache)."""
    from energy.errors import InfeasibleError
    from energy.mass_optimum import solve_mass_optimum, solve_max_takeoff_mass_kg

    entry: dict[str, Any] = {"mass_optimum": solve_mass_optimum(drone).to_json()}
    try:
        entry["max_takeoff_mass_kg"] = solve_max_takeoff_mass_kg(drone)
    except InfeasibleError:
        pass  # not cached: every use solves again and raises with its own message
    return entry


def build() -> dict[str, Any]:
    """The whole cache document for today's presets and physics."""
    from energy.presets import PRESETS

    optima = {}
    for preset_id, drone in sorted(PRESETS.items()):
        optima[drone_key(drone)] = {"preset": preset_id, **solve_entry(drone)}
    return {"physics_version": PHYSICS_VERSION, "optima": optima}


def render(document: dict[str, Any]) -> str:
    """The file's text (stable, so that a rewrite of an unchanged cache is no diff)."""
    return json.dumps(document, indent=1, sort_keys=True, allow_nan=False) + "\n"


def main(argv: list[str] | None = None) -> int:
    """Rewrite the committed cache, or with ``--check`` exit 1 when it is stale."""
    parser = argparse.ArgumentParser(prog="python -m energy.optima_cache",
                                     description=__doc__.split("\n\n")[0])
    parser.add_argument("--check", action="store_true", help="only check; exit 1 if stale")
    args = parser.parse_args(argv)
    text = render(build())
    if args.check:
        current = CACHE_PATH.read_text(encoding="utf-8") if CACHE_PATH.exists() else ""
        if current != text:
            print(f"{CACHE_PATH} is stale: run python -m energy.optima_cache", file=sys.stderr)
            return 1
        return 0
    CACHE_PATH.write_text(text, encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main())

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

    PYTHONPATH=$PWD .venv/bin/python tools/preset_optima.py          # rewrite the file
    PYTHONPATH=$PWD .venv/bin/python tools/preset_optima.py --check  # exit 1 if stale

This module only reads; the writer lives in ``tools/`` so that the energy core never
imports its own solvers from here (mass_optimum reads this module).
"""

from __future__ import annotations

import functools
import hashlib
import json
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from energy.drone import Drone

PHYSICS_VERSION = 1
"""Bumped by any change of the energy model or of the solvers that alters a solved optimum
(the re-solving test fails until it is, or until the cache is rewritten)."""

CACHE_PATH = Path(__file__).resolve().parent / "data" / "preset_optima.json"


KEY_DIGITS = 12
"""Significant digits of each parameter in the key: a preset derived at import (its blade
twist goes through numpy's arctan, whose last bit may differ between CPUs) keeps its key."""


def _rounded(value: Any) -> Any:
    if isinstance(value, float):
        return float(f"{value:.{KEY_DIGITS}g}")
    if isinstance(value, dict):
        return {k: _rounded(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_rounded(v) for v in value]
    return value


def drone_key(drone: Drone) -> str:
    """The cache key of ``drone``: SHA-256 of its physical parameters (to
    :data:`KEY_DIGITS` significant digits) and the physics version.

    The ``name`` is left out (a label changes no number), so an inline copy of a preset
    finds the preset's optimum too.
    """
    params = json.dumps(_rounded(drone.model_dump(mode="json", exclude={"name"})),
                        sort_keys=True)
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

"""The committed validation results are what the current code computes.

The page is rendered from ``docs/validation/validation.json`` (tests/test_validation.py checks
that); this checks the JSON itself against a fresh full run, so a change to the model or a
preset cannot leave the published validation stale.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from validation.report import run_validation

COMMITTED = Path(__file__).resolve().parents[1] / "docs" / "validation" / "validation.json"
TIMING_KEYS = ("elapsed", "time_s", "runtime")


def differences(old, new, path="") -> list[str]:
    """Paths where two JSON trees differ, ignoring wall-clock fields."""
    if any(k in path.rsplit(".", 1)[-1] for k in TIMING_KEYS):
        return []
    if isinstance(old, dict) and isinstance(new, dict):
        out = [f"{path}: keys {sorted(set(old) ^ set(new))}"] if set(old) != set(new) else []
        for key in set(old) & set(new):
            out += differences(old[key], new[key], f"{path}.{key}")
        return out
    if isinstance(old, list) and isinstance(new, list):
        if len(old) != len(new):
            return [f"{path}: length {len(old)} != {len(new)}"]
        return [
            d
            for i, (a, b) in enumerate(zip(old, new, strict=True))
            for d in differences(a, b, f"{path}[{i}]")
        ]
    # Floats within rel 1e-6 / abs 1e-9: least-squares fits and BLAS sums differ at ~1e-7
    # between CPUs (issue 9), far below any digit the page prints.
    if isinstance(old, float | int) and isinstance(new, float | int) and not (
        isinstance(old, bool) or isinstance(new, bool)
    ) and (isinstance(old, float) or isinstance(new, float)):
        return (
            []
            if math.isclose(old, new, rel_tol=1e-6, abs_tol=1e-9)
            else [f"{path}: {old} != {new}"]
        )
    return [] if old == new else [f"{path}: {old!r} != {new!r}"]


@pytest.mark.slow
def test_committed_validation_matches_a_fresh_run(tmp_path):
    fresh = run_validation(tmp_path)
    committed = json.loads(COMMITTED.read_text())
    assert differences(committed, json.loads(json.dumps(fresh))) == []

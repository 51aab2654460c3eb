"""The energy package's lazy names (PEP 562) stay the functions they name."""

from __future__ import annotations

import subprocess
import sys


def test_a_function_named_like_its_submodule_survives_the_submodule_loading() -> None:
    # In a fresh interpreter: load the submodule first, as any module importing
    # ``from energy.flight_state import ...`` does, then ask the package for the function.
    code = (
        "import energy.flight_state\n"
        "from energy import flight_state, PRESETS\n"
        "assert callable(flight_state), type(flight_state)\n"
        "s = flight_state(PRESETS['octo-16'], 12.0, 0.2)\n"
        "assert s.rotor_speed_radps > 0\n"
    )
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert run.returncode == 0, run.stderr

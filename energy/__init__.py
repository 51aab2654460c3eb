"""droneroute's energy model: Θ* and C of a multirotor from blade-element momentum physics.

Patnaik, Michel & Lin: at the energy-optimal speed, EPM* = C·m, with a pitch Θ* that does
not depend on mass. Solve a drone once (:func:`solve_optimum`), then answer any payload.

The names below load on first use (PEP 562): ``import energy.errors`` or ``from energy
import Drone`` imports only the modules it needs, so a light command never pays for the
solvers (and scipy) it does not run.
"""

from __future__ import annotations

import importlib
import sys
import types
from typing import TYPE_CHECKING, Any

# Public name -> the module that defines it.
_WHERE: dict[str, str] = {
    "FlightConditions": "energy.conditions",
    "Wind": "energy.conditions",
    "CurvePoint": "energy.cruise",
    "MaxRange": "energy.cruise",
    "MissionEnergy": "energy.cruise",
    "epm_curve": "energy.cruise",
    "max_range": "energy.cruise",
    "mission_energy": "energy.cruise",
    "optimal_cruise": "energy.cruise",
    "CruiseTable": "energy.cruise_table",
    "BladeStation": "energy.drone",
    "Drone": "energy.drone",
    "InfeasibleError": "energy.errors",
    "FlightState": "energy.flight_state",
    "flight_state": "energy.flight_state",
    "pitch_for_speed": "energy.flight_state",
    "max_takeoff_mass_kg": "energy.mass_optimum",
    "optimum_at_mass": "energy.mass_optimum",
    "CruiseState": "energy.optimum",
    "Optimum": "energy.optimum",
    "optimal_pitch_rad": "energy.optimum",
    "solve_optimum": "energy.optimum",
    "PRESETS": "energy.presets",
    "get_drone": "energy.presets",
    "hover_power_w": "energy.vertical",
    "vertical_power_w": "energy.vertical",
    "WindCruise": "energy.wind",
    "cruise_in_wind": "energy.wind",
    "power_at_airspeed": "energy.wind",
}

__all__ = [
    "PRESETS",
    "BladeStation",
    "CruiseState",
    "CruiseTable",
    "CurvePoint",
    "Drone",
    "FlightConditions",
    "FlightState",
    "InfeasibleError",
    "MaxRange",
    "MissionEnergy",
    "Optimum",
    "Wind",
    "WindCruise",
    "cruise_in_wind",
    "epm_curve",
    "flight_state",
    "get_drone",
    "hover_power_w",
    "max_range",
    "max_takeoff_mass_kg",
    "mission_energy",
    "optimal_cruise",
    "optimal_pitch_rad",
    "optimum_at_mass",
    "pitch_for_speed",
    "power_at_airspeed",
    "solve_optimum",
    "vertical_power_w",
]


def __getattr__(name: str) -> Any:
    module = _WHERE.get(name)
    if module is None:
        raise AttributeError(f"module 'energy' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value  # later look-ups skip this function
    return value


def __dir__() -> list[str]:
    return sorted({*globals(), *_WHERE})


class _Package(types.ModuleType):
    """The package, keeping a public function where a submodule has the same name.

    ``energy.flight_state`` is both a submodule and the function it exports. Once the
    submodule loads, the import system binds it on the package, which would shadow the
    function for every later ``from energy import flight_state`` (the eager imports used to
    rebind the function over it). The function is kept instead.
    """

    def __setattr__(self, name: str, value: Any) -> None:
        if isinstance(value, types.ModuleType) and _WHERE.get(name) == value.__name__:
            value = getattr(value, name)
        super().__setattr__(name, value)


sys.modules[__name__].__class__ = _Package


if TYPE_CHECKING:  # the eager imports, for type checkers and IDEs only
    from energy.conditions import FlightConditions, Wind
    from energy.cruise import (
        CurvePoint,
        MaxRange,
        MissionEnergy,
        epm_curve,
        max_range,
        mission_energy,
        optimal_cruise,
    )
    from energy.cruise_table import CruiseTable
    from energy.drone import BladeStation, Drone
    from energy.errors import InfeasibleError
    from energy.flight_state import FlightState, flight_state, pitch_for_speed
    from energy.mass_optimum import max_takeoff_mass_kg, optimum_at_mass
    from energy.optimum import CruiseState, Optimum, optimal_pitch_rad, solve_optimum
    from energy.presets import PRESETS, get_drone
    from energy.vertical import hover_power_w, vertical_power_w
    from energy.wind import WindCruise, cruise_in_wind, power_at_airspeed

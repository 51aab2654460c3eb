"""The energy-optimal cruise of a drone: Θ* and C, solved once, then scaled to any mass.

At a fixed pitch every velocity of the model scales as √m, every force as m and power as
m^1.5, so EPM(Θ, m) = m·e(Θ). Hence Θ* = argmin e(Θ) is the same for all masses,
V*(m) = √(m g tan Θ* / C_BD) and EPM*(m) = C·m with C = e(Θ*) (paper Eqs. 26-32).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from energy import optima_cache
from energy.constants import STANDARD_GRAVITY_MPS2
from energy.drone import Drone
from energy.errors import InfeasibleError
from energy.flight_state import FlightState, flight_state

# The coarse scan only brackets the minimum; the root of dEPM/dΘ then fixes Θ* to ~1e-13.
_SCAN_LOWER_RAD = math.radians(0.05)
_SCAN_UPPER_RAD = math.radians(85.0)
_SCAN_POINTS = 96
_COMPLEX_STEP = 1e-30
PITCH_XTOL_RAD = 1e-12


@dataclass(frozen=True, slots=True)
class CruiseState:
    """Steady level flight at the energy-optimal speed for one total mass (SI units)."""

    total_mass_kg: float
    pitch_rad: float
    speed_mps: float
    power_w: float
    epm_j_per_m: float
    c_j_per_m_per_kg: float
    rotor_speed_radps: float
    induced_velocity_mps: float
    thrust_per_rotor_n: float

    @property
    def pitch_deg(self) -> float:
        return math.degrees(self.pitch_rad)


@dataclass(frozen=True, slots=True)
class Optimum:
    """A drone's mass-invariant optimum: Θ* and C, plus the √m coefficients of its state.

    Build it with :func:`solve_optimum`; then :meth:`at_mass` answers any mass without
    solving again.
    """

    drone: Drone
    pitch_rad: float
    c_j_per_m_per_kg: float
    speed_per_sqrt_kg: float  # V* / √m
    rotor_speed_per_sqrt_kg: float  # ω* / √m
    induced_velocity_per_sqrt_kg: float  # v_i* / √m
    thrust_per_kg: float  # T / m per rotor, N/kg
    max_cruise_mass_kg: float | None  # cruise rotor-speed margin at Θ*; None when unlimited

    @property
    def pitch_deg(self) -> float:
        return math.degrees(self.pitch_rad)

    def speed_mps(self, total_mass_kg: float) -> float:
        """Energy-optimal airspeed V*(m) (Eq. 32)."""
        return self.speed_per_sqrt_kg * math.sqrt(total_mass_kg)

    def epm_j_per_m(self, total_mass_kg: float) -> float:
        """Least energy per metre at total mass ``total_mass_kg``: C·m."""
        return self.c_j_per_m_per_kg * total_mass_kg

    def check_mass(self, total_mass_kg: float) -> None:
        """Raise :class:`InfeasibleError` if the rotors cannot fly ``total_mass_kg`` at Θ*."""
        if not total_mass_kg > 0:
            raise InfeasibleError(
                f"total mass must be positive, got {total_mass_kg} kg", field="payload_kg"
            )
        if self.max_cruise_mass_kg is not None and total_mass_kg > self.max_cruise_mass_kg:
            omega = self.rotor_speed_per_sqrt_kg * math.sqrt(total_mass_kg)
            raise InfeasibleError(
                f"total mass {total_mass_kg:.6g} kg needs rotor speed {omega:.6g} rad/s at the "
                f"optimal pitch, {omega / self.drone.max_rotor_speed_radps:.4g} of "
                f"max_rotor_speed_radps, above max_cruise_rotor_speed_fraction "
                f"{self.drone.max_cruise_rotor_speed_fraction:.4g}; the optimal cruise holds "
                f"at most {self.max_cruise_mass_kg:.6g} kg",
                field="max_cruise_rotor_speed_fraction",
            )

    def at_mass(self, total_mass_kg: float) -> CruiseState:
        """The optimal cruise for total mass ``total_mass_kg`` by the scaling laws."""
        self.check_mass(total_mass_kg)
        root_m = math.sqrt(total_mass_kg)
        speed = self.speed_per_sqrt_kg * root_m
        epm = self.c_j_per_m_per_kg * total_mass_kg
        return CruiseState(
            total_mass_kg=total_mass_kg,
            pitch_rad=self.pitch_rad,
            speed_mps=speed,
            power_w=epm * speed,
            epm_j_per_m=epm,
            c_j_per_m_per_kg=self.c_j_per_m_per_kg,
            rotor_speed_radps=self.rotor_speed_per_sqrt_kg * root_m,
            induced_velocity_mps=self.induced_velocity_per_sqrt_kg * root_m,
            thrust_per_rotor_n=self.thrust_per_kg * total_mass_kg,
        )


def _epm_slope(drone: Drone, total_mass_kg: float, pitch_rad: float) -> float:
    """dEPM/dΘ by complex-step differentiation: exact to rounding, unlike differences."""
    state = flight_state(drone, total_mass_kg, complex(pitch_rad, _COMPLEX_STEP))
    return float(np.imag(state.epm_j_per_m)) / _COMPLEX_STEP


def optimal_pitch_rad(drone: Drone, total_mass_kg: float) -> float:
    """Minimise EPM over pitch for one total mass, without using the scaling law.

    See :func:`optimal_state`, which also returns the flight state there.
    """
    return optimal_state(drone, total_mass_kg)[0]


def optimal_state(drone: Drone, total_mass_kg: float) -> tuple[float, FlightState]:
    """The EPM-minimising pitch for one total mass and the flight state there.

    A vectorised scan brackets the minimum; Brent's method then finds the root of the
    complex-step derivative. Function values alone cannot place a smooth minimum closer
    than ~√ε ≈ 1e-8 relative, the derivative's root can (to ``PITCH_XTOL_RAD``).

    Raises
    ------
    InfeasibleError
        If no pitch gives a feasible state, the minimum is not a feasible state, or it lies
        beyond ``max_pitch_deg``.
    """
    grid = np.linspace(_SCAN_LOWER_RAD, _SCAN_UPPER_RAD, _SCAN_POINTS)
    epm = flight_state(drone, total_mass_kg, grid).epm_j_per_m
    if not np.any(np.isfinite(epm)):
        raise InfeasibleError(
            "the blades produce no positive thrust at any pitch: check blade_stations "
            "twist_deg and zero_lift_angle_deg (the blade angle twist − α0 must be positive)",
            field="blade_stations",
        )
    i = int(np.argmin(epm))
    if i == 0 or i == grid.size - 1:
        raise InfeasibleError(
            f"EPM has no interior minimum in pitch (lowest at {math.degrees(grid[i]):.3g} deg):"
            " check body_drag_coefficient_kg_per_m and the blade geometry",
            field="body_drag_coefficient_kg_per_m",
        )
    if not (np.isfinite(epm[i - 1]) and np.isfinite(epm[i + 1])):
        # The minimum sits where the thrust equation stops having a positive root: edgewise
        # flow alone over-produces thrust (windmill state), which the model does not cover.
        raise InfeasibleError(
            f"the energy minimum lies at the model's limit near {math.degrees(grid[i]):.3g} deg "
            "pitch, where the blades cannot balance thrust in edgewise flow: the body drag "
            "(body_drag_coefficient_kg_per_m) is too small for this rotor to fly level there",
            field="body_drag_coefficient_kg_per_m",
        )
    lo, hi = float(grid[i - 1]), float(grid[i + 1])
    # scipy.optimize is imported only when a drone is really solved (seconds of imports
    # that a preset answered from its cache, or the command line's help, never needs).
    from scipy.optimize import brentq

    try:
        pitch = brentq(
            lambda t: _epm_slope(drone, total_mass_kg, t), lo, hi, xtol=PITCH_XTOL_RAD, rtol=1e-15
        )
    except ValueError:
        # The slope does not change sign across the scan's bracket: EPM is not smooth and
        # unimodal there (an extreme drone at the edge of the model's domain).
        raise InfeasibleError(
            f"EPM has no smooth minimum in pitch near {math.degrees(grid[i]):.3g} deg: check "
            "body_drag_coefficient_kg_per_m and the blade geometry",
            field="body_drag_coefficient_kg_per_m",
        ) from None
    state = flight_state(drone, total_mass_kg, pitch)
    if not (bool(state.feasible) and math.isfinite(float(np.real(state.epm_j_per_m)))):
        # The derivative's root sits on the edge of the model's domain (a state with no
        # positive rotor speed or power), not at a minimum the drone can fly.
        raise InfeasibleError(
            f"EPM has no feasible minimum in pitch (the root near {math.degrees(pitch):.3g} deg "
            "lies where the blades cannot make the thrust): check body_drag_coefficient_kg_per_m "
            "and the blade geometry",
            field="body_drag_coefficient_kg_per_m",
        )
    if pitch > drone.max_pitch_rad:
        raise InfeasibleError(
            f"energy-optimal pitch {math.degrees(pitch):.4g} deg exceeds max_pitch_deg "
            f"{drone.max_pitch_deg:.4g}: raise max_pitch_deg or increase "
            "body_drag_coefficient_kg_per_m",
            field="max_pitch_deg",
        )
    return float(pitch), state


OPTIMUM_FIELDS = (
    "pitch_rad", "c_j_per_m_per_kg", "speed_per_sqrt_kg", "rotor_speed_per_sqrt_kg",
    "induced_velocity_per_sqrt_kg", "thrust_per_kg", "max_cruise_mass_kg",
)
"""The numbers of an :class:`Optimum` beside its drone: what the presets' cache stores."""


@lru_cache(maxsize=1024)
def solve_optimum(drone: Drone) -> Optimum:
    """Solve ``drone``'s Θ* and C once (memoised per drone description).

    A preset's numbers come from the committed cache (:mod:`energy.optima_cache`), which
    spares a one-answer process the import of scipy's optimiser; any other drone is solved
    by :func:`solve_optimum_fresh`, which the cache's test compares it with.

    The solve is done at the empty mass; by the scaling law any other reference mass gives
    the same Θ* and C (the property tests check this by solving at many masses).

    This is the paper's model: exact for every mass only without avionics power. With
    ``avionics_power_w > 0`` the optimum depends on mass and the answer here is the optimum
    at the empty mass only; use :func:`energy.optimum_at_mass` (or a
    :class:`energy.CruiseTable`) for other masses.

    Raises
    ------
    InfeasibleError
        If the drone has no feasible optimum within its pitch limit.
    """
    stored = optima_cache.lookup(drone, "optimum")
    if stored is not None:
        return Optimum(drone=drone, **{k: stored[k] for k in OPTIMUM_FIELDS})
    return solve_optimum_fresh(drone)


def solve_optimum_fresh(drone: Drone) -> Optimum:
    """:func:`solve_optimum` without the presets' cache: always solves.

    Raises
    ------
    InfeasibleError
        If the drone has no feasible optimum within its pitch limit.
    """
    m_ref = drone.empty_mass_kg
    pitch, state = optimal_state(drone, m_ref)
    root_m = math.sqrt(m_ref)
    omega_coeff = float(state.rotor_speed_radps) / root_m
    max_mass = None
    limit = drone.cruise_rotor_speed_limit_radps
    if limit is not None:
        max_mass = (limit / omega_coeff) ** 2
    return Optimum(
        drone=drone,
        pitch_rad=pitch,
        c_j_per_m_per_kg=float(state.epm_j_per_m) / m_ref,
        speed_per_sqrt_kg=math.sqrt(
            STANDARD_GRAVITY_MPS2 * math.tan(pitch) / drone.body_drag_coefficient_kg_per_m
        ),
        rotor_speed_per_sqrt_kg=omega_coeff,
        induced_velocity_per_sqrt_kg=float(state.induced_velocity_mps) / root_m,
        thrust_per_kg=float(state.thrust_per_rotor_n) / m_ref,
        max_cruise_mass_kg=max_mass,
    )

"""The energy-optimal cruise at one total mass, with or without avionics power.

Paper mode (``avionics_power_w == 0``): the scaling law holds, Θ* does not depend on mass
and the answer is :meth:`energy.optimum.Optimum.at_mass` (EPM* = C·m), unchanged.

With avionics power P_av the optimum depends on mass. At fixed pitch the shaft part still
scales exactly (EPM_shaft = m·e(Θ), e computed once at a reference mass) and the avionics
part is P_av / V with V = √m·s(Θ), s = √(g tan Θ / C_BD). Setting dEPM/dΘ = 0 gives the mass
at which a pitch Θ is optimal in closed form:

    m(Θ)^1.5 = P_av / (e'(Θ) · s(Θ) · sin 2Θ),      (s' = s / sin 2Θ)

with e' by complex-step differentiation (exact to rounding). So no per-mass minimisation is
needed: :class:`MassOptimum` solves Θ* exactly at the two ends of the drone's mass range
[empty, empty + max payload], evaluates m(Θ) at Chebyshev nodes in Θ between them, and fits
Θ as a polynomial in m^-1.5 through those (m, Θ) pairs. It is checked at the midpoints between
the nodes, where m(Θ) is again exact, so the stated accuracy is measured, not assumed.
At fixed pitch the rest of the state scales exactly too: V = √m·s(Θ), ω = √m·w(Θ),
v_i = √m·u(Θ), thrust per rotor m·g / (N cos Θ) and electrical power m^1.5·p(Θ) + P_av. So
along the same nodes the build also fits w, u and p of the optimum as Chebyshev series in the
same variable (:class:`StateSeries`), checked at the same midpoints against the full model
(avionics included) to :data:`STATE_RTOL` relative. The series are short (their
coefficients fall by ~1e-2 a degree, so 6-8 terms reach rounding) and well conditioned in the
power basis, so a warm answer is one scalar Horner pass over four polynomials in pure Python
plus closed-form V and thrust, a few µs (numpy's per-call overhead on scalars would cost
more than the arithmetic). Where a check
fails, the mass range is a point, or the mass lies outside it, the answer evaluates the model
at the interpolated (or solved) Θ*(m) as before: power, speed and EPM are the model's values
at that pitch, and EPM, being stationary in Θ, is accurate to the square of the pitch error.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, fields, replace
from functools import lru_cache
from typing import Any

import numpy as np
from numpy.polynomial import chebyshev

from energy.constants import STANDARD_GRAVITY_MPS2
from energy.drone import Drone
from energy.errors import InfeasibleError
from energy.flight_state import flight_state
from energy.minimise import COMPLEX_STEP
from energy.optimum import CruiseState, optimal_pitch_rad, solve_optimum

PITCH_ATOL_RAD = 1e-11
"""Accepted interpolation error of Θ*(m) (rad), checked between the nodes at build time.

Relative errors that follow: pitch, speed, power and rotor speed ≲ 1e-10; EPM ≲ 1e-15."""

STATE_RTOL = 1e-10
"""Accepted relative error of the fast state series (rotor speed, induced velocity and
electrical power of the optimum at a mass), checked between the nodes at build time against
:func:`energy.flight_state` of the drone itself; the pitch series is held to
:data:`PITCH_ATOL_RAD`. Speed and thrust follow from the pitch in closed form."""

_NODE_COUNTS = (12, 24, 48)
_TAIL_RTOL = 1e-13  # trailing Chebyshev terms dropped while their |sum| stays below this


@lru_cache(maxsize=256)
def _unlimited_pitch(drone: Drone) -> Drone:
    """The same drone with the pitch limit lifted: Θ*(m) is solved free and the limit is
    checked per mass (with avionics power, light drones fly steeper than heavy ones)."""
    return drone.model_copy(update={"max_pitch_deg": 89.0})


@lru_cache(maxsize=256)
def _paper(drone: Drone) -> Drone:
    """The same drone without avionics power: its EPM is m·e(Θ) exactly."""
    return drone.model_copy(update={"avionics_power_w": 0.0})


def optimal_mass_for_pitch(drone: Drone, pitch_rad: np.ndarray) -> np.ndarray:
    """The total mass (kg) at which ``pitch_rad`` is the energy-optimal pitch (closed form,
    see the module docstring); NaN where no mass makes it optimal (e'(Θ) ≤ 0, i.e. at or
    below the paper-mode Θ*)."""
    theta = np.asarray(pitch_rad, float)
    m_ref = drone.empty_mass_kg
    epm = flight_state(_paper(drone), m_ref, theta + 1j * COMPLEX_STEP).epm_j_per_m
    de = np.imag(epm) / COMPLEX_STEP / m_ref
    s = np.sqrt(STANDARD_GRAVITY_MPS2 * np.tan(theta) / drone.body_drag_coefficient_kg_per_m)
    with np.errstate(divide="ignore", invalid="ignore"):
        m15 = drone.avionics_power_w / (de * s * np.sin(2.0 * theta))
    return np.where(m15 > 0, np.cbrt(m15) ** 2, np.nan)


def _unit(mass_kg: np.ndarray, lower_kg: float, upper_kg: float) -> np.ndarray:
    """Map mass to [-1, 1] through y = m^-1.5, the variable Θ* depends on (the avionics
    term is P_av m^-1.5 / s(Θ)); Θ* is nearly linear in it, so the polynomial is short."""
    y, y_lo, y_hi = mass_kg**-1.5, upper_kg**-1.5, lower_kg**-1.5
    return (2.0 * y - (y_lo + y_hi)) / (y_hi - y_lo)


_CONDITION_MAX = 1e3
"""Largest accepted Σ|a_k| / min|f| of a power-basis series on [-1, 1]. Horner's rounding
error is at most ~2·degree·ε·Σ|a_k| there, so this bounds it by ~3e-12 relative at every
mass, not only at the checked ones."""


def _horner4(
    x: float, rows: tuple[tuple[float, float, float, float], ...]
) -> tuple[float, float, float, float]:
    """Four polynomials at one scalar ``x`` in a single Horner pass over Python floats (on
    scalars several times cheaper than numpy). ``rows`` holds the power-basis coefficients
    of the four, highest degree first."""
    a = b = c = d = 0.0
    for ca, cb, cc, cd in rows:
        a = a * x + ca
        b = b * x + cb
        c = c * x + cc
        d = d * x + cd
    return a, b, c, d


@lru_cache(maxsize=16)
def _cheb_to_power(size: int) -> np.ndarray:
    """The matrix taking Chebyshev coefficients of degree < ``size`` to power-basis ones."""
    out = np.zeros((size, size))
    for k in range(size):
        out[: k + 1, k] = chebyshev.cheb2poly(np.eye(size)[k])[: k + 1]
    return out


def _trimmed(coef: np.ndarray) -> np.ndarray:
    """``coef`` without the trailing terms whose magnitudes sum below ``_TAIL_RTOL`` of the
    largest (each |T_k| ≤ 1 on [-1, 1], so that sum bounds the change); the build's check
    then measures the result."""
    tail = np.cumsum(np.abs(coef[::-1]))[::-1]
    keep = np.nonzero(tail > _TAIL_RTOL * np.max(np.abs(coef)))[0]
    return coef[: max(int(keep[-1]) + 1, 1) if keep.size else 1]


@dataclass(frozen=True, slots=True)
class StateSeries:
    """The optimum's state over the mass range, as polynomials in x = unit(m^-1.5).

    The four are Θ*(x), w = ω/√m, u = v_i/√m and p = (P − P_av)/m^1.5 (electrical power
    without avionics, W/kg^1.5), fitted as Chebyshev series and stored in the power basis as
    Python floats for :func:`_horner4`, with the drone constants a warm answer needs, so that
    it reads nothing from the pydantic model. Built by :func:`mass_optimum` and checked there
    to :data:`STATE_RTOL`.
    """

    lower_kg: float
    upper_kg: float
    x_scale: float  # x = x_scale · m^-1.5 + x_shift
    x_shift: float
    rows: tuple[tuple[float, float, float, float], ...]  # power basis, highest degree first
    speed2_per_kg: float  # V² / (m tan Θ) = g / C_BD
    thrust_per_kg: float  # T cos Θ / m per rotor = g / N
    avionics_power_w: float
    max_pitch_rad: float
    max_rotor_speed_radps: float  # +inf when unlimited
    max_relative_error: float  # of ω, v_i and P, measured between the nodes at build time

    @classmethod
    def fit(
        cls, drone: Drone, lower_kg: float, upper_kg: float, x: np.ndarray, theta: np.ndarray,
        mass: np.ndarray, pitch_coef: np.ndarray,
    ) -> StateSeries | None:
        """Fit w, u and p through the nodes ``(x, theta, mass)`` (Θ*'s own Chebyshev series
        is ``pitch_coef``); None when a node state is infeasible or a series is too badly
        conditioned in the power basis (:data:`_CONDITION_MAX`)."""
        state = flight_state(_paper(drone), mass, theta)
        if not np.all(state.feasible):
            return None
        root = np.sqrt(mass)
        values = (
            np.real(state.rotor_speed_radps) / root,
            np.real(state.induced_velocity_mps) / root,
            np.real(state.power_w) / (mass * root),
        )
        # n nodes, degree n - 1: interpolation, one square solve for the three at once
        # (numpy's chebfit and cheb2poly cost ~0.5 ms a call, most of a cold build).
        try:
            fitted = np.linalg.solve(chebyshev.chebvander(x, x.size - 1), np.column_stack(values))
        except np.linalg.LinAlgError:
            return None
        series = [_trimmed(pitch_coef)] + [_trimmed(c) for c in fitted.T]
        size = max(c.size for c in series)
        to_power = _cheb_to_power(size)
        table = np.zeros((4, size))
        for row, c, v in zip(table, series, (theta, *values), strict=True):
            row[:] = to_power[:, : c.size] @ c
            if not np.sum(np.abs(row)) <= _CONDITION_MAX * np.min(np.abs(v)):
                return None
        y_lo, y_hi = upper_kg**-1.5, lower_kg**-1.5
        limit = drone.cruise_rotor_speed_limit_radps
        return cls(
            lower_kg=lower_kg,
            upper_kg=upper_kg,
            x_scale=2.0 / (y_hi - y_lo),
            x_shift=-(y_lo + y_hi) / (y_hi - y_lo),
            rows=tuple(tuple(float(v) for v in col) for col in table[:, ::-1].T),
            speed2_per_kg=STANDARD_GRAVITY_MPS2 / drone.body_drag_coefficient_kg_per_m,
            thrust_per_kg=STANDARD_GRAVITY_MPS2 / drone.rotor_count,
            avionics_power_w=drone.avionics_power_w,
            max_pitch_rad=drone.max_pitch_rad,
            max_rotor_speed_radps=math.inf if limit is None else limit,
            max_relative_error=math.inf,
        )

    def evaluate(self, total_mass_kg: float) -> tuple[float, float, float, float, float, float]:
        """(pitch, speed, power, rotor speed, induced velocity, thrust per rotor) of the
        optimum at ``total_mass_kg`` (in the mass range), in SI units."""
        m = total_mass_kg
        root = math.sqrt(m)
        pitch, w, u, p = _horner4(self.x_scale / (m * root) + self.x_shift, self.rows)
        speed = math.sqrt(self.speed2_per_kg * m * math.tan(pitch))
        thrust = self.thrust_per_kg * m / math.cos(pitch)
        return pitch, speed, p * m * root + self.avionics_power_w, w * root, u * root, thrust

    def checked(self, drone: Drone, theta: np.ndarray, mass: np.ndarray) -> StateSeries | None:
        """This series with its error measured against the full model at the check points
        ``(theta, mass)``; None when it exceeds the stated tolerances."""
        exact = flight_state(drone, mass, theta)
        if not np.all(exact.feasible):
            return None
        fast = np.array([self.evaluate(float(m)) for m in mass]).T
        pitch_error = float(np.max(np.abs(fast[0] - theta)))
        rel = 0.0
        for i, field in ((2, exact.power_w), (3, exact.rotor_speed_radps),
                         (4, exact.induced_velocity_mps)):
            ref = np.real(field)
            rel = max(rel, float(np.max(np.abs(fast[i] - ref) / np.abs(ref))))
        if not (pitch_error <= PITCH_ATOL_RAD and rel <= STATE_RTOL):
            return None
        return replace(self, max_relative_error=rel)


@dataclass(frozen=True, slots=True)
class MassOptimum:
    """Θ*(m) of a drone with avionics power, as a checked polynomial in mass.

    Build with :func:`mass_optimum`. ``coefficients`` is None when the mass range is a single
    point (no payload) or the check failed; then, as for masses outside the range, each mass
    is solved exactly. ``series`` (the fast series of the whole state) is None when that or
    its own check failed; then answers evaluate the model at the interpolated pitch.
    """

    drone: Drone
    lower_kg: float
    upper_kg: float
    coefficients: np.ndarray | None
    max_pitch_error_rad: float  # measured between the nodes at build time
    series: StateSeries | None = None

    def to_json(self) -> dict[str, Any]:
        """The solved numbers as JSON (for :mod:`energy.optima_cache`), the drone left out."""
        series = None
        if self.series is not None:
            series = {f.name: getattr(self.series, f.name) for f in fields(StateSeries)}
            series["rows"] = [list(row) for row in self.series.rows]
            if math.isinf(series["max_rotor_speed_radps"]):
                series["max_rotor_speed_radps"] = None  # JSON has no infinity
        return {
            "lower_kg": self.lower_kg,
            "upper_kg": self.upper_kg,
            "coefficients": None if self.coefficients is None else self.coefficients.tolist(),
            "max_pitch_error_rad": self.max_pitch_error_rad,
            "series": series,
        }

    @classmethod
    def from_json(cls, drone: Drone, data: dict[str, Any]) -> MassOptimum:
        """Read back :meth:`to_json` for ``drone`` (the drone it was solved for)."""
        series = None
        if data["series"] is not None:
            values = dict(data["series"])
            values["rows"] = tuple(tuple(row) for row in values["rows"])
            if values["max_rotor_speed_radps"] is None:
                values["max_rotor_speed_radps"] = math.inf
            series = StateSeries(**values)
        coefficients = data["coefficients"]
        return cls(
            drone=drone,
            lower_kg=data["lower_kg"],
            upper_kg=data["upper_kg"],
            coefficients=None if coefficients is None else np.asarray(coefficients, float),
            max_pitch_error_rad=data["max_pitch_error_rad"],
            series=series,
        )

    def pitch_rad(self, total_mass_kg: np.ndarray | float) -> np.ndarray:
        """Θ*(m), interpolated inside the mass range and solved exactly outside it."""
        m = np.asarray(total_mass_kg, float)
        inside = (m >= self.lower_kg) & (m <= self.upper_kg)
        if self.coefficients is None:
            inside = np.zeros(m.shape, bool)
        if np.all(inside):
            return chebyshev.chebval(_unit(m, self.lower_kg, self.upper_kg), self.coefficients)
        out = np.empty(m.shape)
        if np.any(inside):
            out[inside] = self.pitch_rad(m[inside])
        free = _unlimited_pitch(self.drone)
        out[~inside] = [optimal_pitch_rad(free, float(v)) for v in m[~inside]]
        return out


@lru_cache(maxsize=256)
def mass_optimum(drone: Drone) -> MassOptimum:
    """The interpolant of Θ*(m) over [empty, empty + max payload], once per drone: a
    preset's from the committed cache (:mod:`energy.optima_cache`), any other solved.

    Raises
    ------
    InfeasibleError
        As :func:`energy.optimal_pitch_rad`, if the drone has no optimum at the range's ends.
    """
    from energy.optima_cache import lookup

    stored = lookup(drone, "mass_optimum")
    if stored is not None:
        return MassOptimum.from_json(drone, stored)
    return solve_mass_optimum(drone)


def solve_mass_optimum(drone: Drone) -> MassOptimum:
    """Build the interpolant of Θ*(m) (see :func:`mass_optimum`), never from the cache."""
    lo, hi = drone.empty_mass_kg, drone.max_total_mass_kg
    if not hi > lo * (1 + 1e-9):
        return MassOptimum(drone, lo, lo, None, 0.0)
    # Θ* falls with mass (the avionics share shrinks), from Θ*(lo) to Θ*(hi).
    free = _unlimited_pitch(drone)
    t_lo, t_hi = optimal_pitch_rad(free, lo), optimal_pitch_rad(free, hi)
    for n in _NODE_COUNTS:
        nodes = chebyshev.chebpts1(n)
        checks = 0.5 * (nodes[1:] + nodes[:-1])
        u = np.concatenate((nodes, checks))
        theta = 0.5 * (t_lo + t_hi) + 0.5 * (t_lo - t_hi) * u
        with np.errstate(all="ignore"):
            mass = optimal_mass_for_pitch(drone, theta)
        # The nodes lie between Θ*(lo) and Θ*(hi), so their masses must lie in [lo, hi]
        # (to rounding); otherwise m(Θ) is not the smooth monotone map assumed here.
        if not np.all((mass >= lo * (1 - 1e-6)) & (mass <= hi * (1 + 1e-6))):
            break
        x = _unit(mass, lo, hi)
        with warnings.catch_warnings():
            # Ill-conditioning (masses bunched in m^-1.5) shows up in the check below.
            warnings.simplefilter("ignore", np.exceptions.RankWarning)
            coef = chebyshev.chebfit(x[:n], theta[:n], n - 1)
        error = float(np.max(np.abs(chebyshev.chebval(x[n:], coef) - theta[n:])))
        if error <= PITCH_ATOL_RAD:
            series = StateSeries.fit(drone, lo, hi, x[:n], theta[:n], mass[:n], coef)
            if series is not None:
                series = series.checked(drone, theta[n:], mass[n:])
            return MassOptimum(drone, lo, hi, coef, error, series)
    return MassOptimum(drone, lo, hi, None, 0.0)


def _check_limits(drone: Drone, mass: float, pitch: float, omega: float) -> None:
    if pitch > drone.max_pitch_rad:
        raise InfeasibleError(
            f"energy-optimal pitch {math.degrees(pitch):.4g} deg at {mass:.6g} kg exceeds "
            f"max_pitch_deg {drone.max_pitch_deg:.4g}: raise max_pitch_deg or increase "
            "body_drag_coefficient_kg_per_m",
            field="max_pitch_deg",
        )
    limit = drone.cruise_rotor_speed_limit_radps
    if limit is not None and omega > limit:
        try:
            most = f"; the optimal cruise holds at most {max_takeoff_mass_kg(drone):.6g} kg"
        except InfeasibleError:
            most = ""
        raise InfeasibleError(
            f"total mass {mass:.6g} kg needs rotor speed {omega:.6g} rad/s at the optimal "
            f"pitch, {omega / drone.max_rotor_speed_radps:.4g} of max_rotor_speed_radps, above "
            f"max_cruise_rotor_speed_fraction {drone.max_cruise_rotor_speed_fraction:.4g}{most}",
            field="max_cruise_rotor_speed_fraction",
        )


def optimum_at_mass(drone: Drone, total_mass_kg: float) -> CruiseState:
    """The energy-optimal level cruise of ``drone`` at total mass ``total_mass_kg``.

    Paper mode (no avionics power): the scaling law of :func:`energy.solve_optimum`, exactly
    today's numbers. With avionics power, inside the mass range: the drone's checked
    :class:`StateSeries` (Θ* to :data:`PITCH_ATOL_RAD`, power, rotor speed and induced
    velocity to :data:`STATE_RTOL` relative; speed and thrust exact at that pitch), and
    ``c_j_per_m_per_kg`` = EPM/m at that mass. Without a checked series, or outside the
    range, the model evaluated at Θ*(m) (:func:`_exact_optimum_at_mass`).

    Raises
    ------
    InfeasibleError
        If the mass is not positive, the optimum breaks ``max_pitch_deg`` or
        ``max_rotor_speed_radps``, or the drone has no feasible optimum.
    """
    if drone.avionics_power_w == 0:
        return solve_optimum(drone).at_mass(total_mass_kg)
    if not (math.isfinite(total_mass_kg) and total_mass_kg > 0):
        raise InfeasibleError(
            f"total mass must be positive, got {total_mass_kg} kg", field="payload_kg"
        )
    fast = mass_optimum(drone).series
    if fast is None or not (fast.lower_kg <= total_mass_kg <= fast.upper_kg):
        return _exact_optimum_at_mass(drone, total_mass_kg)
    pitch, speed, power, omega, vi, thrust = fast.evaluate(total_mass_kg)
    if pitch > fast.max_pitch_rad or omega > fast.max_rotor_speed_radps:
        _check_limits(drone, total_mass_kg, pitch, omega)
    epm = power / speed
    return CruiseState(
        total_mass_kg=total_mass_kg,
        pitch_rad=pitch,
        speed_mps=speed,
        power_w=power,
        epm_j_per_m=epm,
        c_j_per_m_per_kg=epm / total_mass_kg,
        rotor_speed_radps=omega,
        induced_velocity_mps=vi,
        thrust_per_rotor_n=thrust,
    )


def _exact_optimum_at_mass(drone: Drone, total_mass_kg: float) -> CruiseState:
    """The avionics optimum with the model evaluated at the interpolated (or, outside the
    mass range, solved) Θ*(m): the fallback of :func:`optimum_at_mass`, and the reference
    its fast series is tested against."""
    pitch = float(mass_optimum(drone).pitch_rad(total_mass_kg))
    state = flight_state(drone, total_mass_kg, pitch)
    omega = float(state.rotor_speed_radps)
    _check_limits(drone, total_mass_kg, pitch, omega)
    epm = float(state.epm_j_per_m)
    return CruiseState(
        total_mass_kg=total_mass_kg,
        pitch_rad=pitch,
        speed_mps=float(state.speed_mps),
        power_w=float(state.power_w),
        epm_j_per_m=epm,
        c_j_per_m_per_kg=epm / total_mass_kg,
        rotor_speed_radps=omega,
        induced_velocity_mps=float(state.induced_velocity_mps),
        thrust_per_rotor_n=float(state.thrust_per_rotor_n),
    )


@lru_cache(maxsize=256)
def max_takeoff_mass_kg(drone: Drone) -> float | None:
    """:func:`solve_max_takeoff_mass_kg` of ``drone``, a preset's from the committed cache
    (:mod:`energy.optima_cache`)."""
    if drone.cruise_rotor_speed_limit_radps is not None and drone.avionics_power_w != 0:
        from energy.optima_cache import lookup

        stored = lookup(drone, "max_takeoff_mass_kg")
        if stored is not None:
            return float(stored)
    return solve_max_takeoff_mass_kg(drone)


def solve_max_takeoff_mass_kg(drone: Drone) -> float | None:
    """Largest total mass whose optimal cruise stays within the cruise rotor-speed margin
    (kg): ω ≤ ``max_cruise_rotor_speed_fraction`` · ``max_rotor_speed_radps``.

    This is the cruise half of the thrust-limited take-off mass
    (:func:`energy.margins.thrust_limited_takeoff_mass_kg`), not the manufacturer's MTOW
    (the drone field ``max_takeoff_mass_kg``). Paper mode: (ω_lim / k_ω)². With avionics
    power: along the optimal curve (m(Θ), Θ) the rotor speed is ω = √m(Θ)·w(Θ) (ω scales
    as √m at fixed pitch), so the limit is the root in Θ of √m(Θ)·w(Θ) = ω_lim, between
    the paper-mode Θ* (m → ∞) and Θ*(empty mass); None when the rotor speed is unlimited.
    """
    limit = drone.cruise_rotor_speed_limit_radps
    if limit is None:
        return None
    if drone.avionics_power_w == 0:
        return solve_optimum(drone).max_cruise_mass_kg
    m_ref = drone.empty_mass_kg
    paper = _paper(drone)

    def excess(theta: float) -> float:
        m = float(optimal_mass_for_pitch(drone, theta))
        w = float(flight_state(paper, m_ref, theta).rotor_speed_radps) / math.sqrt(m_ref)
        return math.sqrt(m) * w - limit

    t_inf = solve_optimum(paper).pitch_rad
    t_top = optimal_pitch_rad(_unlimited_pitch(drone), m_ref)
    if excess(t_top) >= 0:
        # Even the empty drone is over the limit: the largest mass lies below it.
        t_top = min(math.radians(85.0), t_top + 0.5)
        if excess(t_top) >= 0:
            raise InfeasibleError(
                "the optimal cruise exceeds max_cruise_rotor_speed_fraction at every mass",
                "max_cruise_rotor_speed_fraction",
            )
    # Near t_inf, m(Θ) → ∞ and so does the excess; step towards it until it is positive.
    t_low = t_top
    for _ in range(60):
        t_low = 0.5 * (t_low + t_inf)
        if excess(t_low) > 0:
            break
    else:
        raise InfeasibleError(
            "no mass reaches the cruise rotor-speed margin at the optimal pitch",
            "max_cruise_rotor_speed_fraction",
        )
    from scipy.optimize import brentq  # only when solving (see energy.optimum)

    try:
        theta = brentq(excess, t_low, t_top, xtol=1e-15, rtol=1e-15)
    except ValueError:
        raise InfeasibleError(
            "the largest mass within max_cruise_rotor_speed_fraction could not be bracketed",
            "max_cruise_rotor_speed_fraction",
        ) from None
    return float(optimal_mass_for_pitch(drone, theta))

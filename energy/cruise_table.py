"""A fast interpolant of :func:`energy.cruise_in_wind` over mass and track, for routing.

Along a track at angle φ to the direction the wind blows towards, the along- and cross-track
wind are W cos φ and ±W sin φ; the optimum depends on them only through W cos φ and
W² sin² φ = W²(1 − cos² φ), so it is an analytic function of c = cos φ on [−1, 1] (and of
mass). The table is a 2-D Chebyshev series in (mass, c) fitted at Chebyshev nodes of both;
the energy per ground metre and the ground speed are interpolated, and the airspeed and the
heading follow exactly from the ground speed and the wind triangle.

The pitch and rotor-speed limits would put a kink into the optimum where a strong headwind
pushes it onto a limit, and a polynomial cannot follow a kink. So the table interpolates the
optimum with the limits lifted (analytic everywhere), and applies the limits exactly when it
answers: where the interpolated optimum needs more pitch or rotor speed than allowed, the
cruise is flown at the limit, evaluated by the model, and a track that makes no headway even
there is refused (``flyable`` says which).

Accuracy is checked when the table is built: at 97 quasi-random points the table's answers
(limits included) are compared with exact constrained solves, and node counts grow until the
relative error of EPM and ground speed is at most :data:`TARGET_RELATIVE_ERROR`. If that
cannot be met, or the unconstrained optimum leaves the model's domain, the table answers by
exact solves instead (``exact`` is True): slower, never wrong. In calm air the table is the
optimum itself: C·m exactly in paper mode.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.polynomial import chebyshev

from energy.conditions import Wind
from energy.drone import Drone
from energy.errors import InfeasibleError
from energy.flight_state import flight_state, pitch_for_speed
from energy.mass_optimum import mass_optimum, max_takeoff_mass_kg
from energy.optimum import solve_optimum
from energy.wind import heading_from, no_headway, solve_in_wind, wind_components

TARGET_RELATIVE_ERROR = 1e-10
"""Largest relative error of the table's EPM and ground speed accepted at build time."""

Values = np.ndarray | float

_RELAXED_PITCH_DEG = 89.0
_MASS_NODES = (8, 12, 16, 24)
_DIRECTION_NODES = (24, 48, 96, 160)
_CHECKS = 97


def _halton(n: int, base: int) -> np.ndarray:
    out = np.empty(n)
    for i in range(n):
        f, r, k = 1.0, 0.0, i + 1
        while k:
            f /= base
            r += f * (k % base)
            k //= base
        out[i] = r
    return out


class CruiseTable:
    """Energy-minimising cruise of one drone in one wind, for any mass and track.

    Parameters
    ----------
    drone
        The drone; masses from its empty mass to empty + max payload are tabulated (others
        are solved exactly on demand).
    wind
        The steady wind (calm: the optimum, exact).

    Raises
    ------
    InfeasibleError
        If the drone has no feasible optimum (as :func:`energy.optimum_at_mass`).

    Notes
    -----
    Methods take arrays of mass (kg) and track (deg from north) and broadcast them. They raise
    ``InfeasibleError`` for a mass and track the drone cannot fly in this wind.
    ``max_relative_error`` is the largest relative error of EPM and ground speed measured at
    the build-time check points (0 where the answers are exact).
    """

    def __init__(self, drone: Drone, wind: Wind) -> None:
        self.drone = drone
        self.wind = wind
        self.lower_kg = drone.empty_mass_kg
        self.upper_kg = drone.max_total_mass_kg
        self.exact = False
        self.max_relative_error = 0.0
        self._coef: tuple[np.ndarray, np.ndarray] | None = None
        self._omega_checked = False
        if wind.speed_mps == 0:
            self._calm_setup()
        else:
            self._fit()

    # -- calm air ------------------------------------------------------------------------

    def _calm_setup(self) -> None:
        drone = self.drone
        if drone.avionics_power_w == 0:
            self._paper = solve_optimum(drone)
        else:
            self._paper = None
            self._mass_optimum = mass_optimum(drone)
            # A pitch error δΘ moves V ∝ √tan Θ by δΘ / sin 2Θ relative (EPM, stationary in
            # Θ, by far less); Θ* is lowest at the heaviest mass.
            low = float(self._mass_optimum.pitch_rad(self.upper_kg))
            self.max_relative_error = self._mass_optimum.max_pitch_error_rad / math.sin(2 * low)
        self._max_mass = max_takeoff_mass_kg(drone)

    def _calm(self, mass: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(epm, speed, pitch) of the calm optimum, vectorised."""
        if self._max_mass is not None and np.any(mass > self._max_mass):
            raise InfeasibleError(
                f"total mass {float(np.max(mass)):.6g} kg is above the {self._max_mass:.6g} kg "
                "that max_cruise_rotor_speed_fraction allows at the optimal pitch",
                field="max_cruise_rotor_speed_fraction",
            )
        if self._paper is not None:
            opt = self._paper
            return opt.c_j_per_m_per_kg * mass, opt.speed_per_sqrt_kg * np.sqrt(mass), np.full(
                mass.shape, opt.pitch_rad
            )
        pitch = self._mass_optimum.pitch_rad(mass)
        if np.any(pitch > self.drone.max_pitch_rad):
            raise InfeasibleError(
                f"energy-optimal pitch exceeds max_pitch_deg {self.drone.max_pitch_deg:.4g}",
                field="max_pitch_deg",
            )
        state = flight_state(self.drone, mass, pitch)
        return np.real(state.epm_j_per_m), np.real(state.speed_mps), pitch

    # -- wind ----------------------------------------------------------------------------

    def _to_angle(self, c: np.ndarray) -> np.ndarray:
        """Track (deg) at cosine ``c`` to the direction the wind blows towards."""
        return self.wind.from_deg + 180.0 + np.degrees(np.arccos(np.clip(c, -1.0, 1.0)))

    def _x(self, mass: np.ndarray) -> np.ndarray:
        return (2.0 * mass - (self.lower_kg + self.upper_kg)) / (self.upper_kg - self.lower_kg)

    def _mass(self, x: np.ndarray) -> np.ndarray:
        return 0.5 * (self.lower_kg + self.upper_kg) + 0.5 * (self.upper_kg - self.lower_kg) * x

    def _fit(self) -> None:
        drone = self.drone
        if not self.upper_kg > self.lower_kg * (1 + 1e-12):
            self.exact = True
            return
        # The table interpolates the optimum with the limits lifted, which is analytic over
        # the whole range; the limits are applied exactly when answering (a minimum beyond
        # them is flown at the limit), so no kink is ever interpolated.
        relaxed = drone.model_copy(
            update={"max_pitch_deg": _RELAXED_PITCH_DEG, "max_rotor_speed_radps": None}
        )
        cx = 2.0 * _halton(_CHECKS, 2) - 1.0
        cc = 2.0 * _halton(_CHECKS, 3) - 1.0
        check_mass, check_track = self._mass(cx), self._to_angle(cc)
        exact, flyable = solve_in_wind(drone, check_mass, check_track, self.wind)
        limit = drone.cruise_rotor_speed_limit_radps
        nm_i, nc_i = 0, 0
        while True:
            nm, nc = _MASS_NODES[nm_i], _DIRECTION_NODES[nc_i]
            xm, xc = chebyshev.chebpts1(nm), chebyshev.chebpts1(nc)
            mass = self._mass(xm)[:, None] * np.ones((1, nc))
            r, ok = solve_in_wind(relaxed, mass, self._to_angle(xc)[None, :], self.wind)
            if not np.all(ok) or np.any(r.at_limit):
                break  # the unconstrained optimum leaves the model's domain: answer exactly
            # Answers check the rotor speed only if the optimum comes near the limit anywhere
            # (5 % margin over the nodes' largest; the check points below would catch a miss).
            self._omega_checked = limit is not None and bool(
                np.max(r.rotor_speed_radps) > 0.95 * limit
            )
            self._coef = tuple(
                self._coefficients(v, xm, xc) for v in (r.epm_j_per_m, r.ground_speed_mps)
            )
            try:
                got, got_ok = self._wind(check_mass, check_track)
            except InfeasibleError:  # pragma: no cover - _wind reports, never raises
                break
            if np.any(got_ok != flyable):
                break
            err = max(
                float(np.max(np.abs(g[flyable] / e[flyable] - 1.0), initial=0.0))
                for g, e in (
                    (got["epm"], exact.epm_j_per_m),
                    (got["ground"], exact.ground_speed_mps),
                )
            )
            if err <= TARGET_RELATIVE_ERROR:
                self.max_relative_error = err
                return
            # Grow the dimension whose trailing coefficients are largest.
            c0 = self._coef[0]
            tail_m = float(np.max(np.abs(c0[-2:, :])))
            tail_c = float(np.max(np.abs(c0[:, -2:])))
            if tail_m >= tail_c and nm_i + 1 < len(_MASS_NODES):
                nm_i += 1
            elif nc_i + 1 < len(_DIRECTION_NODES):
                nc_i += 1
            elif nm_i + 1 < len(_MASS_NODES):
                nm_i += 1
            else:
                break
        self._coef = None
        self.exact = True
        self.max_relative_error = 0.0

    @staticmethod
    def _coefficients(values: np.ndarray, xm: np.ndarray, xc: np.ndarray) -> np.ndarray:
        vm = chebyshev.chebvander(xm, xm.size - 1)
        vc = chebyshev.chebvander(xc, xc.size - 1)
        # Chebyshev nodes of the first kind make both Vandermonde matrices well conditioned.
        return np.linalg.solve(vm, np.linalg.solve(vc, values.T).T)

    def _limit_pitch(self, mass: np.ndarray, above: np.ndarray) -> np.ndarray:
        """The highest pitch the limits allow at each mass: ``max_pitch_deg``, or lower where
        the rotor-speed limit binds first (bisection from the calm optimum's pitch, where
        the rotors are within their limit, to ``max_pitch_deg``)."""
        drone = self.drone
        top = np.full(mass.shape, drone.max_pitch_rad)
        limit = drone.cruise_rotor_speed_limit_radps
        if limit is None or mass.size == 0:
            return top
        over = np.real(flight_state(drone, mass, top).rotor_speed_radps) > limit
        if not over.any():
            return top
        m = mass[over]
        good = np.minimum(self._calm_pitch(m), above[over])
        bad = top[over]
        for _ in range(52):
            mid = 0.5 * (good + bad)
            ok = np.real(flight_state(drone, m, mid).rotor_speed_radps) <= limit
            good, bad = np.where(ok, mid, good), np.where(ok, bad, mid)
        top[over] = good
        return top

    def _calm_pitch(self, mass: np.ndarray) -> np.ndarray:
        if self.drone.avionics_power_w == 0:
            return np.full(mass.shape, solve_optimum(self.drone).pitch_rad)
        return mass_optimum(self.drone).pitch_rad(mass)

    def _wind(
        self, mass: np.ndarray, track: np.ndarray
    ) -> tuple[dict[str, np.ndarray], np.ndarray]:
        """Table answers in wind, and where the track is flyable."""
        drone = self.drone
        along, cross = wind_components(track, self.wind)
        epm = np.empty(mass.shape)
        ground = np.empty(mass.shape)
        flyable = np.ones(mass.shape, bool)
        tol = 1e-9 * self.upper_kg
        inside = (mass >= self.lower_kg - tol) & (mass <= self.upper_kg + tol)
        if self.exact or self._coef is None:
            inside[...] = False
        if inside.any():
            m_in, a_in, c_in = mass[inside], along[inside], cross[inside]
            x = np.clip(self._x(m_in), -1.0, 1.0)
            c = np.clip(a_in / self.wind.speed_mps, -1.0, 1.0)
            # Both series share the basis: T_i(x) and T_j(c) once, then BLAS.
            basis_m = chebyshev.chebvander(x, self._coef[0].shape[0] - 1)
            basis_c = chebyshev.chebvander(c, self._coef[0].shape[1] - 1)
            e_in = np.einsum("ij,ij->i", basis_m @ self._coef[0], basis_c)
            g_in = np.einsum("ij,ij->i", basis_m @ self._coef[1], basis_c)
            pitch = pitch_for_speed(drone, m_in, np.sqrt((g_in - a_in) ** 2 + c_in**2))
            # Beyond the pitch (or rotor-speed) limit the optimum is flown at the limit.
            if self._omega_checked:
                omega = np.real(flight_state(drone, m_in, pitch).rotor_speed_radps)
                limit = drone.cruise_rotor_speed_limit_radps
                beyond = (pitch > drone.max_pitch_rad) | (omega > limit)
            else:
                beyond = pitch > drone.max_pitch_rad
            if beyond.any():
                mb = m_in[beyond]
                theta = self._limit_pitch(mb, pitch[beyond])
                state = flight_state(drone, mb, theta)
                va2 = np.real(state.speed_mps) ** 2
                c2 = c_in[beyond] ** 2
                g_lim = a_in[beyond] + np.sqrt(np.maximum(va2 - c2, 0.0))
                ok = (va2 > c2) & (g_lim > 0) & state.feasible
                g_lim = np.where(ok, g_lim, 1.0)
                e_in[beyond] = np.real(state.power_w) / g_lim
                g_in[beyond] = g_lim
                fly_in = np.ones(m_in.shape, bool)
                fly_in[beyond] = ok
                flyable[inside] = fly_in
            epm[inside], ground[inside] = e_in, g_in
        if (~inside).any():
            r, ok = solve_in_wind(drone, mass[~inside], track[~inside], self.wind)
            epm[~inside], ground[~inside] = r.epm_j_per_m, r.ground_speed_mps
            flyable[~inside] = ok
        air = np.sqrt((ground - along) ** 2 + cross**2)
        return {
            "epm": epm,
            "ground": ground,
            "air": air,
            "heading": heading_from(track, ground, along, cross),
            "pitch": pitch_for_speed(drone, mass, air),
        }, flyable

    # -- queries -------------------------------------------------------------------------

    def _evaluate(self, total_mass_kg: Values, track_deg: Values) -> dict[str, np.ndarray]:
        mass, track = np.broadcast_arrays(
            np.asarray(total_mass_kg, float), np.asarray(track_deg, float)
        )
        if np.any(~np.isfinite(mass) | (mass <= 0)) or np.any(~np.isfinite(track)):
            raise InfeasibleError(
                "masses must be finite and > 0 kg and tracks finite", field="payload_kg"
            )
        if self.wind.speed_mps == 0:
            epm, speed, pitch = self._calm(mass)
            return {
                "epm": epm,
                "ground": speed,
                "air": speed,
                "heading": np.mod(track, 360.0),
                "pitch": pitch,
            }
        out, flyable = self._wind(mass, track)
        if not np.all(flyable):
            i = int(np.flatnonzero(~np.ravel(flyable))[0])
            raise no_headway(self.wind, float(np.ravel(track)[i]), float(np.ravel(mass)[i]))
        return out

    def flyable(self, total_mass_kg: Values, track_deg: Values) -> np.ndarray:
        """Where a mass and track can be flown in this wind (bool array); the other
        methods raise ``InfeasibleError`` for any other."""
        mass, track = np.broadcast_arrays(
            np.asarray(total_mass_kg, float), np.asarray(track_deg, float)
        )
        if self.wind.speed_mps == 0:
            limit = self._max_mass
            return np.ones(mass.shape, bool) if limit is None else mass <= limit
        return self._wind(mass, track)[1]

    def epm_j_per_m(self, total_mass_kg: Values, track_deg: Values) -> np.ndarray:
        """Electrical energy per metre of ground track at the optimum (J/m)."""
        return self._evaluate(total_mass_kg, track_deg)["epm"]

    def ground_speed_mps(
        self, total_mass_kg: Values, track_deg: Values
    ) -> np.ndarray:
        """Energy-minimising ground speed (m/s)."""
        return self._evaluate(total_mass_kg, track_deg)["ground"]

    def airspeed_mps(self, total_mass_kg: Values, track_deg: Values) -> np.ndarray:
        """Airspeed that ground speed needs (m/s)."""
        return self._evaluate(total_mass_kg, track_deg)["air"]

    def heading_deg(self, total_mass_kg: Values, track_deg: Values) -> np.ndarray:
        """Direction of the air velocity, degrees clockwise from north."""
        return self._evaluate(total_mass_kg, track_deg)["heading"]

    def pitch_rad(self, total_mass_kg: Values, track_deg: Values) -> np.ndarray:
        """Pitch of level flight at that airspeed (rad)."""
        return self._evaluate(total_mass_kg, track_deg)["pitch"]

    def cruise(
        self, total_mass_kg: Values, track_deg: Values
    ) -> dict[str, np.ndarray]:
        """All of the above in one evaluation: keys ``epm_j_per_m``, ``ground_speed_mps``,
        ``airspeed_mps``, ``heading_deg``, ``pitch_rad``."""
        r = self._evaluate(total_mass_kg, track_deg)
        return {
            "epm_j_per_m": r["epm"],
            "ground_speed_mps": r["ground"],
            "airspeed_mps": r["air"],
            "heading_deg": r["heading"],
            "pitch_rad": r["pitch"],
        }

    def __repr__(self) -> str:
        mode = "exact" if self.exact or self._coef is None else (
            f"{self._coef[0].shape[0]}x{self._coef[0].shape[1]} Chebyshev"
        )
        return (
            f"CruiseTable({self.drone.name!r}, wind={self.wind.speed_mps:g} m/s from "
            f"{self.wind.from_deg:g} deg, {mode}, max_relative_error={self.max_relative_error:.1e})"
        )


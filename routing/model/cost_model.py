"""The one price list of a routing problem: every leg, stop, take-off and landing.

:class:`CostModel` prices the leg i → j flown by vehicle type t with ``payload_kg`` on
board, in energy (J) and time (s), and every stop (descent, hover ``hover_s[j]``, climb
without parcel j), the take-off climb at the depot and the landing descent there. Every
solver, the evaluator, the bounds and the service's report price through it; nothing else
in ``routing`` or ``app`` computes an energy.

Two grades, one model:

* search grade (``leg_energy_j``, ``sortie_energy_j``, ``linearised``...): vectorised over
  arrays of i, j and payloads, from the energy core's :class:`energy.CruiseTable`
  interpolant (built once per drone type and wind, shared by every sub-problem);
* exact (:meth:`CostModel.price_sortie`): the energy core's own ``cruise_in_wind`` and
  ``energy.vertical.segment_power_w`` (hover, climb and descent, in wind too), the
  functions the mission endpoint uses; the evaluator and the service's report use it.

Paper mode (still air, no altitude, ``avionics_power_w`` 0, or no drone at all) needs no
table: a leg costs E = C·(m_v + q)·d and takes d / V*(m_v + q) (paper Eqs. 32, 35), and
both grades are the same formula, so plans are exactly what they were before wind existed.
"""

from __future__ import annotations

import contextlib
import math
from dataclasses import dataclass
from functools import lru_cache
from typing import Any, Protocol

import numpy as np

from energy.conditions import FlightConditions
from energy.constants import EARTH_RADIUS_M
from routing.model.fleet import VehicleType


class ProblemData(Protocol):
    """What the cost model reads of a problem (``routing.model.problem_data.ProblemData``).

    A protocol, not an import: the problem builds its cost model (``data.cost``), so the
    cost model must not import the problem's module back.
    """

    distance_m: np.ndarray
    payloads_kg: np.ndarray
    hover_s: np.ndarray
    conditions: FlightConditions
    track_deg: np.ndarray | None
    vehicle_types: tuple[VehicleType, ...]
    leg_segments: Any  # routing.model.segments.LegSegments | None: the bent legs

# Relative accuracy assumed for the search-grade table when the energy core states none;
# battery checks on search-grade energies keep this margin, so a sortie the solvers accept
# is never over the battery when priced exactly.
DEFAULT_TABLE_REL_TOL = 1e-6
# Exact prices remembered per cost model (a plan is priced by solve, evaluate and report).
_PRICE_CACHE_MAX = 50_000


# Node counts tried for the cost model's own mass series (per arc) and direction series;
# the first that reproduces its reference within SERIES_REL_TOL at check points is kept.
_MASS_NODES = (6, 8, 12, 16, 24)
_DIRECTION_NODES = (16, 32, 64, 128, 192)
SERIES_REL_TOL = 1e-10
_CHECKS = 61
# Per-arc mass series are materialised up to this many coefficients per array (~128 MB);
# beyond, legs are priced by the energy core's table directly.
_ARC_COEF_BUDGET = 16_000_000
# The bounds' lower lines on a leg's energy (``CostModel.lower_linear``): payload steps of
# the staircase below EPM (each gives away about slope × step: 0.2 % of the empty drone's
# EPM at 512 for the octo-16), per type in calm air; in wind per arc, as many as about
# LOWER_WIND_EVALS arc prices allow within the bounds (8 at the least); and a relative
# margin beside the table's own accuracy (the vertical phases' series state none).
LOWER_STEPS_CALM = 512
LOWER_STEPS_WIND = (8, 48)
LOWER_WIND_EVALS = 20_000_000
LOWER_MARGIN = 1e-6


def _radical_inverse(index: np.ndarray, base: int) -> np.ndarray:
    """Van der Corput's radical inverse of each ``index`` in ``base``: its digits mirrored
    behind the point (one coordinate of an unscrambled Halton sequence)."""
    out = np.zeros(index.shape)
    scale = 1.0 / base
    index = index.copy()
    while np.any(index > 0):
        out += scale * (index % base)
        index //= base
        scale /= base
    return out


def _check_points(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Two coordinates in [-1, 1) of an unscrambled Halton sequence (bases 2 and 3, its
    first point, the origin, skipped): check points between the Chebyshev nodes, the same
    on every run. Written out rather than taken from ``scipy.stats.qmc``, whose import
    alone costs a command-line plan a third of a second; the points are bit-identical."""
    index = np.arange(1, n + 1)
    return 2.0 * _radical_inverse(index, 2) - 1.0, 2.0 * _radical_inverse(index, 3) - 1.0


def _clenshaw(coef: np.ndarray, x):
    """Chebyshev series sum_k coef[..., k]·T_k(x), broadcasting x against coef[..., 0]."""
    b1 = b2 = 0.0
    x2 = 2.0 * x
    for k in range(coef.shape[-1] - 1, 0, -1):
        b1, b2 = coef[..., k] + x2 * b1 - b2, b1
    return coef[..., 0] + x * b1 - b2


def _cheb(coef: list[float], x: float) -> float:
    """Clenshaw's sum of a Chebyshev series at one point, in floats."""
    b1 = b2 = 0.0
    x2 = 2.0 * x
    for k in range(len(coef) - 1, 0, -1):
        b1, b2 = coef[k] + x2 * b1 - b2, b1
    return coef[0] + x * b1 - b2


def _scalar_power(series, mass: float) -> float | None:
    """A vertical series at one mass: inf above the ceiling, None outside the fit."""
    coef, lo, hi, top = series
    if mass > top * (1 + 1e-12):
        return math.inf
    x = (2.0 * mass - (lo + hi)) / (hi - lo)
    if not -1.0 - 1e-9 <= x <= 1.0 + 1e-9:
        return None
    return _cheb(coef, min(1.0, max(-1.0, x)))


class _MassAxis:
    """A series' mass interval [lo, hi] and its map to the Chebyshev variable x in [-1, 1]."""

    lo: float
    hi: float

    def mass(self, x):
        return 0.5 * (self.lo + self.hi) + 0.5 * (self.hi - self.lo) * x

    def x(self, mass):
        return (2.0 * mass - (self.lo + self.hi)) / (self.hi - self.lo)


class _MassSeries(_MassAxis):
    """A Chebyshev series in mass on [lo, hi] of one scalar function of mass."""

    def __init__(self, fn, lo: float, hi: float) -> None:
        from numpy.polynomial import chebyshev

        self.lo, self.hi = lo, hi
        self.coef = None
        self.rel_error = math.inf
        xs, _ = _check_points(_CHECKS)
        ref = np.asarray(fn(self.mass(xs)), dtype=float)
        for k in _MASS_NODES:
            nodes = chebyshev.chebpts1(k)
            coef = chebyshev.chebfit(nodes, np.asarray(fn(self.mass(nodes)), dtype=float), k - 1)
            err = float(np.max(np.abs(_clenshaw(coef, xs) / ref - 1.0)))
            if err <= SERIES_REL_TOL:
                self.coef, self.rel_error = coef, err
                return


class _CruiseSeries(_MassAxis):
    """The cruise table as a Chebyshev series in (mass, c), c = cos(track − wind's "to").

    The optimum along a track depends on the wind only through its along- and cross-track
    parts, W·c and W²(1 − c²), so it is a smooth function of c (and of mass). Fitted from the
    energy core's table and checked against it; evaluated per arc as a series in mass alone
    (one matrix product per problem), which keeps leg pricing a few multiply-adds per leg.
    """

    def __init__(self, table, lo: float, hi: float, wind) -> None:
        from numpy.polynomial import chebyshev

        self.lo, self.hi = lo, hi
        self.to_deg = wind.from_deg + 180.0
        self.calm = wind.speed_mps == 0
        self.coef: tuple[np.ndarray, np.ndarray] | None = None
        self.rel_error = math.inf
        xs, cs = _check_points(_CHECKS)
        if self.calm:
            cs = np.zeros_like(cs)
        ref = table.cruise(self.mass(xs), self.track(cs))
        ref = (np.asarray(ref["epm_j_per_m"]), np.asarray(ref["ground_speed_mps"]))
        for nc in (1,) if self.calm else _DIRECTION_NODES:
            for nm in _MASS_NODES:
                xm, xc = chebyshev.chebpts1(nm), chebyshev.chebpts1(nc)
                vals = table.cruise(self.mass(xm)[:, None], self.track(xc)[None, :])
                coef = tuple(
                    self._fit(np.asarray(vals[key], dtype=float), xm, xc)
                    for key in ("epm_j_per_m", "ground_speed_mps")
                )
                tc = chebyshev.chebvander(cs, nc - 1)
                err = max(
                    float(np.max(np.abs(_clenshaw(tc @ c.T, xs) / r - 1.0)))
                    for c, r in zip(coef, ref, strict=True)
                )
                if err <= SERIES_REL_TOL:
                    self.coef, self.rel_error = coef, err
                    return

    @staticmethod
    def _fit(values: np.ndarray, xm: np.ndarray, xc: np.ndarray) -> np.ndarray:
        from numpy.polynomial import chebyshev

        vm = chebyshev.chebvander(xm, xm.size - 1)
        vc = chebyshev.chebvander(xc, xc.size - 1)
        return np.linalg.solve(vm, np.linalg.solve(vc, values.T).T)

    def track(self, c):
        return self.to_deg + np.degrees(np.arccos(np.clip(c, -1.0, 1.0)))

    def arc_coefs(self, track_deg: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Per-arc mass series of EPM and ground speed: arrays of shape track.shape + (K,)."""
        from numpy.polynomial import chebyshev

        epm_c, gs_c = self.coef
        shape = np.shape(track_deg)
        if epm_c.shape[1] == 1 and gs_c.shape[1] == 1:
            # Still air: the series does not depend on the track, so every arc's is the same
            # K numbers; read-only views instead of (n+1)² × K arrays (96 MB a type at 1,000
            # deliveries, built in 0.6 s, and 4× that at 2,000).
            return (np.broadcast_to(epm_c[:, 0], (*shape, epm_c.shape[0])),
                    np.broadcast_to(gs_c[:, 0], (*shape, gs_c.shape[0])))
        flat = np.ravel(track_deg)
        out_e = np.empty((flat.size, epm_c.shape[0]))
        out_g = np.empty((flat.size, gs_c.shape[0]))
        c = np.cos(np.radians(flat - self.to_deg))
        step = 65_536
        for a in range(0, flat.size, step):
            tv = chebyshev.chebvander(c[a : a + step], epm_c.shape[1] - 1)
            out_e[a : a + step] = tv @ epm_c.T
            out_g[a : a + step] = tv @ gs_c.T
        return out_e.reshape(*shape, -1), out_g.reshape(*shape, -1)


def _sliced(arcs: np.ndarray, idx: list[int]) -> np.ndarray:
    """Per-arc series ``arcs`` (shape (n, n, K)) of the places ``idx``: a view again where
    every arc shares one series (still air), else the rows and columns copied."""
    if arcs.strides[0] == 0 and arcs.strides[1] == 0:
        return np.broadcast_to(arcs[0, 0], (len(idx), len(idx), arcs.shape[-1]))
    return arcs[np.ix_(idx, idx)]


# A bent leg's ground-speed series (a harmonic mean of its segments') is refitted on the
# mass nodes; beyond this error at the check points the energy core prices it instead.
_BENT_REL_TOL = 1e-9


def _bend_arcs(series: _CruiseSeries, track_deg: np.ndarray, segments):
    """The per-arc series, a bent leg's from its segments' (issue 20).

    EPM: the length-weighted sum of the segments' series, exact as the series are linear.
    Ground speed: length over the summed segment times, interpolated at the Chebyshev mass
    nodes and checked between them; ``None`` (no series) if some leg misses the tolerance.
    """
    from numpy.polynomial import chebyshev

    straight = segments.index < 0
    flat_e, flat_g = series.arc_coefs(track_deg[straight])
    epm = np.empty((*track_deg.shape, flat_e.shape[-1]))
    gs = np.empty((*track_deg.shape, flat_g.shape[-1]))
    epm[straight], gs[straight] = flat_e, flat_g
    seg_e, seg_g = series.arc_coefs(segments.track_deg)
    starts = segments.offsets[:-1]
    owner = np.repeat(np.arange(segments.count), np.diff(segments.offsets))
    total = np.add.reduceat(segments.length_m, starts)
    safe = np.where(total > 0, total, 1.0)
    weight = (segments.length_m / safe[owner])[:, None]
    rows = np.flatnonzero(segments.index.ravel() >= 0)
    bent = segments.index.ravel()[rows]
    k = seg_g.shape[-1]
    nodes = chebyshev.chebpts1(k)
    xs, _ = _check_points(4)

    def mean_gs(x: np.ndarray) -> np.ndarray:
        pace = weight / (seg_g @ chebyshev.chebvander(x, k - 1).T)
        return 1.0 / np.add.reduceat(pace, starts, axis=0)

    fit = np.linalg.solve(chebyshev.chebvander(nodes, k - 1), mean_gs(nodes).T).T
    err = np.abs((fit @ chebyshev.chebvander(xs, k - 1).T) / mean_gs(xs) - 1.0)
    if err.size and float(err.max()) > _BENT_REL_TOL:
        return None
    epm.reshape(-1, epm.shape[-1])[rows] = np.add.reduceat(weight * seg_e, starts, axis=0)[bent]
    gs.reshape(-1, k)[rows] = fit[bent]
    return epm, gs


def _heading(angle_deg: float) -> float:
    """An angle in [0, 360): the energy core's normalisation (never 360.0)."""
    from energy.wind import normalise_deg

    return float(normalise_deg(angle_deg))


def paper_sortie_energy_j(
    c_j_per_m_per_kg: float, empty_mass_kg: float, distance_m: np.ndarray, stops, payloads_kg
) -> float:
    """Energy of depot → stops → depot in the paper's model: C·Σ (m_v + q_on_board)·d."""
    if not len(stops):
        return 0.0
    load = float(sum(payloads_kg[s] for s in stops))
    prev, total = 0, 0.0
    for s in stops:
        total += (empty_mass_kg + load) * float(distance_m[prev, s])
        load -= float(payloads_kg[s])
        prev = s
    total += empty_mass_kg * float(distance_m[prev, 0])
    return c_j_per_m_per_kg * total


def great_circle_m(lat_a: Any, lon_a: Any, lat_b: Any, lon_b: Any) -> np.ndarray:
    """Great-circle (haversine) distance between a and b (m); the inputs broadcast.

    Parameters
    ----------
    lat_a, lon_a, lat_b, lon_b
        Degrees (scalars or arrays that broadcast against each other).

    Returns
    -------
    numpy.ndarray
        Distances on a sphere of radius ``EARTH_RADIUS_M``.
    """
    la, lb = np.radians(np.asarray(lat_a, dtype=float)), np.radians(np.asarray(lat_b, dtype=float))
    dlon = np.radians(np.asarray(lon_b, dtype=float) - np.asarray(lon_a, dtype=float))
    h = np.sin((lb - la) / 2) ** 2 + np.cos(la) * np.cos(lb) * np.sin(dlon / 2) ** 2
    return 2 * EARTH_RADIUS_M * np.arcsin(np.sqrt(np.clip(h, 0.0, 1.0)))


def track_deg_geo(lat_deg: np.ndarray, lon_deg: np.ndarray) -> np.ndarray:
    """Great-circle initial bearing of every pair i → j, degrees clockwise from north.

    Parameters
    ----------
    lat_deg, lon_deg
        Coordinates of the locations (degrees), depot first.

    Returns
    -------
    numpy.ndarray
        Square matrix in [0, 360); the diagonal (and coincident points) is 0.
    """
    lat = np.radians(np.asarray(lat_deg, dtype=float))
    lon = np.radians(np.asarray(lon_deg, dtype=float))
    dlon = lon[None, :] - lon[:, None]
    y = np.sin(dlon) * np.cos(lat)[None, :]
    x = np.cos(lat)[:, None] * np.sin(lat)[None, :] - np.sin(lat)[:, None] * np.cos(
        lat
    )[None, :] * np.cos(dlon)
    return np.mod(np.degrees(np.arctan2(y, x)), 360.0)


def track_deg_planar(x_m: np.ndarray, y_m: np.ndarray) -> np.ndarray:
    """Direction of every pair i → j in planar coordinates (x east, y north), degrees."""
    x = np.asarray(x_m, dtype=float)
    y = np.asarray(y_m, dtype=float)
    dx = x[None, :] - x[:, None]
    dy = y[None, :] - y[:, None]
    return np.mod(np.degrees(np.arctan2(dx, dy)), 360.0)


@dataclass(frozen=True, slots=True)
class LegPrice:
    """One leg flown, priced exactly (SI units; speeds None without a drone)."""

    start: int
    end: int
    distance_m: float
    payload_kg: float
    mass_kg: float
    energy_j: float
    time_s: float | None
    airspeed_mps: float | None
    ground_speed_mps: float | None
    heading_deg: float | None
    track_deg: float | None
    pitch_rad: float | None
    rotor_speed_radps: float | None = None
    rotor_speed_fraction: float | None = None  # of max_rotor_speed_radps (None: unlimited)

    @property
    def pitch_deg(self) -> float | None:
        return None if self.pitch_rad is None else math.degrees(self.pitch_rad)


@dataclass(frozen=True, slots=True)
class StopPrice:
    """Descent, hover and climb at one drop-off (J, s)."""

    index: int
    payload_before_kg: float
    descent_j: float
    hover_j: float
    climb_j: float
    time_s: float

    @property
    def energy_j(self) -> float:
        return self.descent_j + self.hover_j + self.climb_j


@dataclass(frozen=True, slots=True)
class SortiePrice:
    """A sortie depot → stops → depot priced exactly, leg by leg and stop by stop."""

    vehicle_type: int
    stops: tuple[int, ...]
    payload_kg: float
    distance_m: float
    energy_j: float
    time_s: float | None
    legs: tuple[LegPrice, ...]
    stop_prices: tuple[StopPrice, ...]
    takeoff_energy_j: float
    landing_energy_j: float
    energy_breakdown_j: dict[str, float]


class _TypeCost:
    """Everything one vehicle type needs to price legs and stops under one set of conditions."""

    def __init__(self, vt: VehicleType, conditions: FlightConditions) -> None:
        self.vt = vt
        self.drone = vt.drone
        self.empty_mass_kg = vt.empty_mass_kg
        self.c = vt.c_j_per_m_per_kg
        avionics = 0.0 if vt.drone is None else float(vt.drone.avionics_power_w)
        # Legs are exactly C·m·d in still air without avionics (the scaling law holds).
        self.linear_legs = conditions.calm and avionics == 0.0
        self.altitude_m = float(conditions.cruise_altitude_m or 0.0)
        self.climb_rate_mps = conditions.climb_rate_mps
        self.descent_rate_mps = conditions.descent_rate_mps
        self.wind = conditions.wind
        if vt.drone is None and not conditions.is_paper:
            raise ValueError(
                f"vehicle type {vt.name!r} has no drone (VehicleType.drone): only the "
                "paper's still, level air can be priced from C alone; give the drone or "
                "drop the conditions"
            )
        self.optimum = None
        self.table = None
        self.rel_tol = 0.0
        self._ceilings: dict[float, float] = {}
        if self.altitude_m > 0 and vt.drone is not None:
            # The empty drone must take off and land: refuse conditions it cannot fly now.
            self.vertical_ceiling_kg(hover=False)
        if vt.drone is not None and self.linear_legs:
            from energy import solve_optimum

            self.optimum = solve_optimum(vt.drone)
        elif vt.drone is not None:
            self.table = _cruise_table(vt.drone, conditions.wind)
            stated = getattr(self.table, "max_relative_error", None)
            self.rel_tol = max(float(stated), 1e-9) if stated is not None else DEFAULT_TABLE_REL_TOL
        self.series: _CruiseSeries | None = None
        self._cruise_ceiling: float | None = None
        # The series spans only the masses every track can be flown at within the margins
        # (pitch, cruise rotor speed): the planner caps the payload there (payload_ceiling_kg).
        top = min(self.empty_mass_kg + vt.max_payload_kg, self.cruise_ceiling_kg())
        if self.table is not None and top > self.empty_mass_kg + 1e-6:
            series = _CruiseSeries(self.table, self.empty_mass_kg, top, self.wind)
            if series.coef is not None:
                self.series = series
                self.rel_tol += series.rel_error
        self._vertical_series: dict[float, _MassSeries | None] = {}
        self._scalar: dict[float, tuple] = {}

    # -- level flight ---------------------------------------------------------------------
    def epm_j_per_m(self, mass_kg, track_deg, arc_coef=None):
        """EPM (J/m) at ``mass_kg`` along ``track_deg``; ``arc_coef`` the arcs' mass series."""
        if self.linear_legs:
            return self.c * mass_kg
        if arc_coef is not None:
            x = self.series.x(mass_kg)
            if np.all(np.abs(x) <= 1.0 + 1e-9):
                return _clenshaw(arc_coef, np.clip(x, -1.0, 1.0))
        return self.table.epm_j_per_m(mass_kg, track_deg)

    def ground_speed_mps(self, mass_kg, track_deg, arc_coef=None):
        if self.linear_legs:
            if self.optimum is None:
                raise ValueError(
                    f"vehicle type {self.vt.name!r} has no drone (VehicleType.drone), so "
                    "no speed: flight times need the drone"
                )
            return self.optimum.speed_per_sqrt_kg * np.sqrt(mass_kg)
        if arc_coef is not None:
            x = self.series.x(mass_kg)
            if np.all(np.abs(x) <= 1.0 + 1e-9):
                return _clenshaw(arc_coef, np.clip(x, -1.0, 1.0))
        return self.table.ground_speed_mps(mass_kg, track_deg)

    # -- vertical flight and hover (exact energy-core functions; vectorised over mass) ------
    def _need_drone(self, what: str) -> None:
        if self.drone is None:
            raise ValueError(
                f"vehicle type {self.vt.name!r} has no drone (VehicleType.drone): {what} "
                "needs the drone's rotor model"
            )

    def _vertical_w(self, mass_kg, rate_mps: float):
        """Power of axial flight at ``rate_mps``; inf above the mass the rotors can hold.

        The ceiling is found once per rate (bisection in mass), so the search never asks the
        energy core for a state it refuses; an empty drone that cannot do it is refused
        outright (the conditions cannot be flown).
        """
        top = self._ceilings.get(rate_mps)
        if top is None:
            top = self._ceilings[rate_mps] = self._ceiling_kg(rate_mps)
        if rate_mps not in self._vertical_series:
            fit = None
            if top > self.empty_mass_kg * (1 + 1e-9):
                fit = _MassSeries(lambda m: self._segment_w(m, rate_mps), self.empty_mass_kg, top)
                fit = fit if fit.coef is not None else None
            self._vertical_series[rate_mps] = fit
        mass = np.asarray(mass_kg, dtype=float)
        ok = mass <= top * (1 + 1e-12)
        fit = self._vertical_series[rate_mps]
        if fit is not None:
            x = fit.x(mass)
            if np.all(np.abs(x) <= 1.0 + 1e-9):
                return np.where(ok, _clenshaw(fit.coef, np.clip(x, -1.0, 1.0)), np.inf)
        power = self._segment_w(np.minimum(mass, top), rate_mps)
        return np.where(ok, power, np.inf)

    def _segment_w(self, mass_kg, rate_mps: float):
        """Hover or vertical flight at ``rate_mps`` in this wind: the energy core's one
        function for it (``energy.vertical.segment_power_w``), as the mission endpoint."""
        from energy.vertical import segment_power_w

        return segment_power_w(self.drone, mass_kg, rate_mps, self.wind.speed_mps)

    def _scalar_series(self, rate_mps: float):
        """(coefficients as floats, lo, hi, ceiling) of a vertical series, for scalar sums."""
        hit = self._scalar.get(rate_mps)
        if hit is None:
            fit = self._vertical_series[rate_mps]
            hit = self._scalar[rate_mps] = (
                fit.coef.tolist(), fit.lo, fit.hi, self._ceilings[rate_mps]
            )
        return hit

    def vertical_exact_w(self, mass_kg, rate_mps: float):
        """Power of hover or vertical flight by the energy core itself (exact pricing)."""
        self._need_drone("vertical flight")
        return self._segment_w(mass_kg, rate_mps)

    def _ceiling_kg(self, rate_mps: float) -> float:
        from energy import InfeasibleError

        lo = self.empty_mass_kg
        hi = lo + self.vt.max_payload_kg
        try:
            self._segment_w(hi, rate_mps)
            return hi
        except InfeasibleError:
            pass
        self._segment_w(lo, rate_mps)  # raises, naming the condition to change
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            try:
                self._segment_w(mid, rate_mps)
                lo = mid
            except InfeasibleError:
                hi = mid
        return lo

    def cruise_ceiling_kg(self) -> float:
        """Largest total mass that can cruise along every track in this wind within the
        drone's margins (kg): above it a headwind leg would need more pitch than
        ``max_pitch_deg`` or more rotor speed than ``max_cruise_rotor_speed_fraction``
        allows, so no solver may fly it (the planner caps the payload here). Inf in calm
        air, where the payload capacity already keeps the optimum within the margins.

        Raises
        ------
        InfeasibleError
            ``conditions.wind.speed_mps`` when even the empty drone cannot fly some track.
        """
        if self._cruise_ceiling is None:
            self._cruise_ceiling = self._find_cruise_ceiling()
        return self._cruise_ceiling

    def _find_cruise_ceiling(self) -> float:
        if self.drone is None or self.wind.speed_mps == 0:
            return math.inf
        from energy.wind import no_headway, solve_in_wind

        tracks = self.wind.from_deg + np.arange(0.0, 360.0, 5.0)

        def flyable(mass: float) -> np.ndarray:
            return solve_in_wind(
                self.drone, np.full(tracks.shape, mass), tracks, self.wind
            )[1]

        lo, hi = self.empty_mass_kg, self.empty_mass_kg + self.vt.max_payload_kg
        if np.all(flyable(hi)):
            return math.inf
        ok = flyable(lo)
        if not np.all(ok):
            raise no_headway(self.wind, float(tracks[np.flatnonzero(~ok)[0]] % 360.0), lo)
        for _ in range(50):
            mid = 0.5 * (lo + hi)
            if np.all(flyable(mid)):
                lo = mid
            else:
                hi = mid
        return lo

    def payload_ceiling_kg(self, hover: bool) -> float:
        """Largest payload this type can fly every phase of a sortie with (kg; may be inf);
        ``hover``: some drop-off hovers."""
        return min(self.vertical_ceiling_kg(hover), self.cruise_ceiling_kg()) - self.empty_mass_kg

    def vertical_ceiling_kg(self, hover: bool) -> float:
        """Largest total mass every vertical phase of a sortie can be flown at (kg)."""
        if self.drone is None:
            return math.inf
        rates = [0.0] if hover else []
        if self.altitude_m > 0:
            rates += [self.climb_rate_mps, -self.descent_rate_mps]
        tops = []
        for r in rates:
            if r not in self._ceilings:
                self._ceilings[r] = self._ceiling_kg(r)
            tops.append(self._ceilings[r])
        return min(tops, default=math.inf)

    def climb_power_w(self, mass_kg, exact: bool = False):
        self._need_drone("climbing")
        if exact:
            return self.vertical_exact_w(mass_kg, self.climb_rate_mps)
        return self._vertical_w(mass_kg, self.climb_rate_mps)

    def descent_power_w(self, mass_kg, exact: bool = False):
        self._need_drone("descending")
        if exact:
            return self.vertical_exact_w(mass_kg, -self.descent_rate_mps)
        return self._vertical_w(mass_kg, -self.descent_rate_mps)

    def hover_power_w(self, mass_kg, exact: bool = False):
        self._need_drone("hovering")
        if exact:
            return self.vertical_exact_w(mass_kg, 0.0)
        return self._vertical_w(mass_kg, 0.0)

    @property
    def climb_time_s(self) -> float:
        return self.altitude_m / self.climb_rate_mps

    @property
    def descent_time_s(self) -> float:
        return self.altitude_m / self.descent_rate_mps


@lru_cache(maxsize=64)
def _cruise_table(drone, wind):
    """The energy core's interpolant for one drone and wind, shared by every request."""
    from energy import CruiseTable

    return CruiseTable(drone, wind)


@lru_cache(maxsize=256)
def _type_cost(vt: VehicleType, conditions: FlightConditions) -> _TypeCost:
    return _TypeCost(vt, conditions)


def payload_ceiling_kg(vt: VehicleType, conditions: FlightConditions, hovers: bool) -> float:
    """Largest payload type ``vt`` can descend, hover (``hovers``: some drop-off does),
    climb and cruise along every track with in ``conditions`` (kg; may be inf).

    The same number as :meth:`CostModel.payload_ceiling_kg`, without a problem: a planner
    caps ``max_payload_kg`` with it before it builds the one :class:`ProblemData`.

    Raises
    ------
    InfeasibleError
        The empty drone cannot fly these conditions (``field`` names the one).
    """
    return _type_cost(vt, conditions).payload_ceiling_kg(hovers)


class CostModel:
    """Energy and time of every leg and stop of one :class:`ProblemData`.

    Build it through ``data.cost`` (cached per problem). Indices are locations (0 the
    depot), ``t`` a vehicle type index; every search-grade method broadcasts numpy arrays of
    indices and payloads.

    Parameters
    ----------
    data
        The problem.
    types
        Per-type pricing shared with another problem under the same conditions (used by
        :meth:`restricted`).
    """

    def __init__(
        self,
        data: ProblemData,
        types: tuple[_TypeCost, ...] | None = None,
        parent: CostModel | None = None,
        idx: list[int] | None = None,
    ) -> None:
        self.distance_m = data.distance_m
        self.payloads_kg = data.payloads_kg
        self.hover_s = data.hover_s
        self.conditions = data.conditions
        self.track_deg = (
            data.track_deg if data.track_deg is not None else np.zeros_like(data.distance_m)
        )
        self._has_tracks = data.track_deg is not None
        # Legs bent around no-fly zones: in wind each segment is priced on its own track.
        bends = getattr(data, "leg_segments", None)
        self.segments = bends if bends is not None and bends.count and self._has_tracks else None
        self._types = (
            types
            if types is not None
            else tuple(_type_cost(vt, data.conditions) for vt in data.vehicle_types)
        )
        self.altitude_m = float(data.conditions.cruise_altitude_m or 0.0)
        hovers = bool(np.any(self.hover_s > 0))
        for tc in self._types:
            if hovers and tc.drone is None:
                tc._need_drone("hovering at a drop-off (hover_s)")
        self.stops_free = self.altitude_m == 0.0 and not hovers
        self.is_linear = self.stops_free and all(tc.linear_legs for tc in self._types)
        self._linearised: dict[int, tuple[np.ndarray, np.ndarray]] = {}
        self._lower: dict[int, tuple[np.ndarray, np.ndarray]] = {}
        self._least_epm: dict = {}  # per type, and ("line", type)
        self._prices: dict[tuple[int, tuple[int, ...]], SortiePrice] = {}
        self._energies: dict[tuple[int, tuple[int, ...]], float] = {}
        # Search-grade (arrive, depart, landing) offsets per (type, stops): the schedule's.
        self._offsets: dict[tuple[int, tuple[int, ...]], tuple] = {}
        # Exact vertical power (W) per (type, rate, total mass): the energy core's rotor
        # solve is the dearest part of exact pricing, and sorties share their masses (the
        # empty landing, parcels of one weight). A sub-problem has the same types: it shares.
        self._vertical: dict[tuple[int, float, float], float] = (
            parent._vertical if parent is not None else {}
        )
        self._arcs: dict[int, tuple[np.ndarray, np.ndarray] | None] = {}
        if parent is not None:
            # A sub-problem slices its parent's per-arc series instead of refitting them.
            for t, arcs in parent._arcs.items():
                if arcs is None or idx is None:
                    self._arcs[t] = arcs
                else:
                    self._arcs[t] = (_sliced(arcs[0], idx), _sliced(arcs[1], idx))

    def restricted(self, data: ProblemData, idx: list[int] | None = None) -> CostModel:
        """The cost model of a sub-problem of this one (same types and conditions).

        ``idx`` are the sub-problem's locations in this one (None: the same locations).
        """
        return CostModel(data, self._types, parent=self, idx=idx)

    def _arc_coefs(self, t: int) -> tuple[np.ndarray, np.ndarray] | None:
        """Per-arc mass series (EPM, ground speed) of type ``t``, built on first use."""
        if t not in self._arcs:
            tc = self._types[t]
            arcs = None
            if tc.series is not None:
                k = max(c.shape[0] for c in tc.series.coef)
                # Still air's series are one shared view (no memory per arc), so they serve
                # any size; in wind the (n+1)² × K arrays must fit the budget.
                still = all(c.shape[1] == 1 for c in tc.series.coef)
                small = self.track_deg.size * k <= _ARC_COEF_BUDGET
                if (still or small) and self.segments is None:
                    arcs = tc.series.arc_coefs(self.track_deg)
                elif self.track_deg.size * k <= _ARC_COEF_BUDGET:
                    arcs = _bend_arcs(tc.series, self.track_deg, self.segments)
            self._arcs[t] = arcs
        return self._arcs[t]

    def payload_ceiling_kg(self, t: int) -> float:
        """Largest payload type ``t`` can descend, hover, climb and cruise along every track
        with here, within the drone's margins (kg; may be inf), so a planner can cap
        ``max_payload_kg`` where the rotors give out."""
        return self._types[t].payload_ceiling_kg(bool(np.any(self.hover_s > 0)))

    def within_battery(self, t: int, energy_j):
        """Whether a search-grade sortie energy fits type ``t``'s battery, with the margin.

        The margin is the table's accuracy, so that the exact price of every sortie the
        solvers accept is within the battery too.
        """
        return self._types[t].vt.within_battery(energy_j * (1.0 + self._types[t].rel_tol))

    # -- ranges: lower bounds on a sortie's energy, for caps and pruning --------------------
    def least_energy_per_m(self, t: int) -> float:
        """Least search-grade energy per metre of any leg of type ``t`` (J/m), any load.

        Exactly C·m_v with the paper's legs; otherwise the least over the arcs of the empty
        and the fully loaded drone (energy per metre is monotone in mass), a shade lower so
        that rounding never makes it exceed a leg's own price. Every sortie of length L
        spends at least this times L on its legs.
        """
        tc = self._types[t]
        if tc.linear_legs:
            return tc.c * tc.empty_mass_kg
        if t not in self._least_epm:
            fixed, per_kg = self.linearised(t)
            d = self.distance_m
            arc = d > 0
            q_max = max(tc.vt.max_payload_kg, 1e-3)
            full = fixed + per_kg * q_max
            # The secant was clipped at 0 where the loaded drone is the cheaper: price it.
            clipped = arc & (per_kg <= 0.0)
            if np.any(clipped):
                i, j = np.nonzero(clipped)
                full = full.copy()
                full[i, j] = self.leg_energy_j(t, i, j, q_max)
            per_m = np.minimum(fixed[arc], full[arc]) / d[arc]
            # Every place at the depot's own coordinates: no leg has a length, and C·m_v
            # (finite, positive) stands in for a minimum over no arcs.
            least = float(per_m.min()) if per_m.size else tc.c * tc.empty_mass_kg
            self._least_epm[t] = least * (1.0 - 1e-9)
        return self._least_epm[t]

    def least_energy_per_m_per_kg(self, t: int) -> float:
        """Least extra energy per metre per kg of payload on board (J/(m·kg)) of type ``t``.

        C with the paper's legs; 0 otherwise (no lower bound on the load's share is known).
        """
        tc = self._types[t]
        return tc.c if tc.linear_legs else 0.0

    def fixed_sortie_energy_j(self, t: int) -> float:
        """Least energy of type ``t``'s sortie off its legs: the empty take-off and the
        landing (J; 0 at zero cruise altitude). Stops cost at least nothing more."""
        return float(self.takeoff_energy_j(t, 0.0)) + self.landing_energy_j(t)

    def range_m(self, t: int) -> float:
        """Longest sortie type ``t``'s battery might fly (m): a necessary battery condition.

        ``(usable - take-off - landing) / least_energy_per_m``; E/(C·m_v) in paper mode.
        """
        spare = self._types[t].vt.usable_energy_j - self.fixed_sortie_energy_j(t)
        return max(0.0, spare) / self.least_energy_per_m(t)

    # -- legs -------------------------------------------------------------------------------
    def leg_energy_j(self, t: int, i, j, payload_kg):
        """Energy (J) of leg i → j with ``payload_kg`` on board (search grade; broadcasts)."""
        tc = self._types[t]
        d = self.distance_m[i, j]
        mass = tc.empty_mass_kg + np.asarray(payload_kg)
        if tc.linear_legs:
            return tc.c * mass * d
        return self._level(t, i, j, mass, 0) * d

    def leg_time_s(self, t: int, i, j, payload_kg):
        """Time (s) of leg i → j with ``payload_kg`` on board: length / ground speed."""
        tc = self._types[t]
        mass = tc.empty_mass_kg + np.asarray(payload_kg)
        if tc.linear_legs:
            return self.distance_m[i, j] / tc.ground_speed_mps(mass, None)
        return self.distance_m[i, j] / self._level(t, i, j, mass, 1)

    def _level(self, t: int, i, j, mass, which: int):
        """EPM (``which`` 0, J/m) or ground speed (1, m/s) of legs i → j at ``mass``.

        A bent leg's are its effective ones: energy over length, length over time, summed
        over its segments each on its own track. The per-arc series hold them; without a
        series (or outside its masses) the energy core's table prices segment by segment.
        """
        tc = self._types[t]
        arcs = self._arc_coefs(t)
        if arcs is not None:
            x = tc.series.x(mass)
            if np.all(np.abs(x) <= 1.0 + 1e-9):
                return _clenshaw(arcs[which][i, j], np.clip(x, -1.0, 1.0))
        fn = tc.table.epm_j_per_m if which == 0 else tc.table.ground_speed_mps
        if self.segments is None:
            return fn(mass, self.track_deg[i, j])
        shape = np.broadcast(i, j, mass).shape
        ii, jj, mm = (np.broadcast_to(v, shape).ravel() for v in (i, j, mass))
        owner, length, track = self.segments.expand(ii, jj, self.distance_m, self.track_deg)
        value = np.asarray(fn(mm[owner], track), dtype=float) + np.zeros(len(owner))
        total = np.bincount(owner, length, minlength=len(ii))
        part = length / value if which else length * value
        summed = np.bincount(owner, part, minlength=len(ii))
        first = value[np.searchsorted(owner, np.arange(len(ii)))]  # a zero-length leg's
        ok = (total > 0) & (summed > 0)
        mean = np.where(ok, total / np.where(ok, summed, 1.0), first) if which else np.where(
            ok, summed / np.where(ok, total, 1.0), first)
        return mean.reshape(shape)

    def linearised(self, t: int) -> tuple[np.ndarray, np.ndarray]:
        """(fixed_j, per_kg_j): leg energy ≈ fixed + per_kg·payload on every arc.

        Exact in paper mode (C·m_v·d and C·d). Otherwise the secant between the empty and
        the fully loaded drone, clipped at 0 so that a load-weighted cost never pays for
        carrying more; solvers that use it re-price their plans.
        """
        if t not in self._linearised:
            tc = self._types[t]
            n1 = self.distance_m.shape[0]
            if tc.linear_legs:
                fixed = tc.c * tc.empty_mass_kg * self.distance_m
                per_kg = tc.c * self.distance_m
            else:
                i, j = np.indices((n1, n1))
                q_max = max(tc.vt.max_payload_kg, 1e-3)
                fixed = self.leg_energy_j(t, i, j, 0.0)
                full = self.leg_energy_j(t, i, j, q_max)
                per_kg = np.maximum((full - fixed) / q_max, 0.0)
            fixed = np.array(fixed, dtype=float)
            per_kg = np.array(per_kg, dtype=float)
            fixed.setflags(write=False)
            per_kg.setflags(write=False)
            self._linearised[t] = (fixed, per_kg)
        return self._linearised[t]

    def lower_linear(self, t: int) -> tuple[np.ndarray, np.ndarray]:
        """(fixed_j, per_kg_j) lower bounds: every sortie of type ``t`` spends at least
        Σ over its arcs of ``fixed + per_kg·payload on board`` (per_kg ≥ 0), at both grades.

        The bounds' arc costs (``routing.bounds``). Exactly :meth:`linearised` in paper mode.
        Otherwise each arc's leg is bounded by :meth:`_leg_lower_line`; arc i → j also
        carries the least stop at j (arriving with at least parcel j, leaving with at
        least nothing: power grows with mass), and each arc from the depot the empty
        take-off and the landing (one of each per sortie).
        """
        if t not in self._lower:
            tc = self._types[t]
            if self.is_linear:
                self._lower[t] = self.linearised(t)
                return self._lower[t]
            fixed, per_kg = self._leg_lower_line(t)
            n1 = self.distance_m.shape[0]
            margin = 1.0 - 2.0 * tc.rel_tol - LOWER_MARGIN
            if not self.stops_free and n1 > 1:
                j = np.arange(1, n1)
                stops = np.asarray(self.stop_energy_j(t, j, self.payloads_kg[j]), dtype=float)
                fixed[:, 1:] += margin * np.where(np.isfinite(stops), stops, 0.0)
            ends = margin * self.fixed_sortie_energy_j(t)
            if math.isfinite(ends) and n1 > 1:
                fixed[0, 1:] += ends
            fixed.setflags(write=False)
            per_kg.setflags(write=False)
            self._lower[t] = (fixed, per_kg)
        return self._lower[t]

    def least_line_per_m(self, t: int) -> tuple[float, float]:
        """(a J/m, b J/(m·kg)): every leg of type ``t`` of length L carrying q kg spends at
        least ``L·(a + b·q)`` (the least over arcs of :meth:`_leg_lower_line` per metre).

        C·m_v and C in paper mode. Without any arc of positive length, C·m_v and 0.
        """
        tc = self._types[t]
        if tc.linear_legs:
            return tc.c * tc.empty_mass_kg, tc.c
        if ("line", t) not in self._least_epm:
            fixed, per_kg = self._leg_lower_line(t)
            arc = self.distance_m > 0
            if np.any(arc):
                d = self.distance_m[arc]
                line = (float(np.min(fixed[arc] / d)), float(np.min(per_kg[arc] / d)))
            else:
                line = (tc.c * tc.empty_mass_kg, 0.0)
            self._least_epm[("line", t)] = line
        return self._least_epm[("line", t)]

    def _leg_lower_line(self, t: int) -> tuple[np.ndarray, np.ndarray]:
        """Per arc, a + b·q (b ≥ 0) at most the leg's energy at every payload q in [0, Q].

        EPM is nondecreasing in mass, so on [q_k, q_k+1] the leg costs at least its price
        at q_k; a line with b ≥ 0 that is at most that price at q_k+1 (for every step k of
        a grid of the payload limit) is then a lower bound everywhere, whatever the
        curvature. Of the slopes of consecutive grid points the one highest at half load is
        kept. In calm air EPM does not depend on the track: one grid per type serves every
        arc; in wind, a coarser grid per arc.
        """
        tc = self._types[t]
        d = self.distance_m
        q_max = max(tc.vt.max_payload_kg, 1e-3)
        lo_steps, hi_steps = LOWER_STEPS_WIND
        steps = LOWER_STEPS_CALM if self.conditions.calm else int(
            np.clip(LOWER_WIND_EVALS // max(d.size, 1), lo_steps, hi_steps))
        q = np.linspace(0.0, q_max, steps + 1)
        if self.conditions.calm:
            epm = np.asarray(tc.epm_j_per_m(tc.empty_mass_kg + q, 0.0), dtype=float)
            epm = epm.reshape(-1, 1, 1)
        else:
            i, j = np.indices(d.shape)
            epm = np.stack([np.asarray(self._level(t, i, j, tc.empty_mass_kg + qk, 0),
                                       dtype=float) for qk in q])
        # Energy is never negative: a price the table cannot give bounds nothing.
        epm = np.where(np.isfinite(epm), epm, 0.0) * (1.0 - 2.0 * tc.rel_tol - LOWER_MARGIN)
        lo, at = epm[:-1], q[1:].reshape(-1, 1, 1)  # price at q_k must cover the line at q_k+1
        slopes = np.maximum(np.diff(lo, axis=0) / np.diff(q[1:]).reshape(-1, 1, 1), 0.0)
        if not self.conditions.calm:
            # Per arc, only the likeliest best: the slopes beside half load and the chord
            # (each candidate costs a pass over every arc and step).
            mid = max(0, min(len(slopes) - 2, len(slopes) // 2 - 1))
            chord = np.maximum((lo[-1] - lo[0]) / (q[-1] - q[1]), 0.0)
            slopes = np.stack([slopes[mid], slopes[mid + 1], chord]) if len(slopes) > 1 else slopes
        slopes = np.concatenate([np.zeros((1, *lo.shape[1:])), slopes])
        best_a = np.full(lo.shape[1:], -np.inf)
        best_b = np.zeros(lo.shape[1:])
        best_v = np.full(lo.shape[1:], -np.inf)
        for b in slopes:
            a = np.min(lo - b * at, axis=0)
            v = a + b * 0.5 * q_max
            better = v > best_v
            best_a, best_b, best_v = (np.where(better, a, best_a), np.where(better, b, best_b),
                                      np.where(better, v, best_v))
        a = np.maximum(best_a, 0.0)
        return np.broadcast_to(a * d, d.shape).copy(), np.broadcast_to(best_b * d, d.shape).copy()

    # -- stops, take-off, landing ------------------------------------------------------------
    def _stop_parts(self, t: int, j, payload_before_kg, exact: bool = False):
        """(descent, hover, climb) energies (J) at drop-off j; broadcasts."""
        tc = self._types[t]
        j = np.asarray(j)
        before = np.asarray(payload_before_kg, dtype=float)
        zero = np.zeros(np.broadcast(j, before).shape)
        if self.stops_free:
            return zero, zero, zero
        m_before = tc.empty_mass_kg + before
        hover_s = self.hover_s[j]
        hover = zero
        if np.any(hover_s > 0):
            # Only where it hovers: a mass the rotors cannot hover (inf) costs nothing at a
            # stop without a hover, rather than 0·inf.
            hovering = (hover_s > 0) + zero.astype(bool)
            power = np.where(hovering, self._power_w(t, np.where(hovering, m_before,
                                                                 tc.empty_mass_kg), 0.0, exact),
                             0.0)
            hover = np.where(hovering, hover_s * power, 0.0) + zero
        if self.altitude_m == 0.0:
            return zero, hover, zero
        m_after = np.maximum(m_before - self.payloads_kg[j], tc.empty_mass_kg)
        descent = tc.descent_time_s * self._power_w(t, m_before, -tc.descent_rate_mps,
                                                    exact) + zero
        climb = tc.climb_time_s * self._power_w(t, m_after, tc.climb_rate_mps, exact) + zero
        return descent, hover, climb

    def _power_w(self, t: int, mass_kg, rate_mps: float, exact: bool):
        """Hover (``rate_mps`` 0), climb (> 0) or descent (< 0) power of type ``t`` (W):
        the search grade's series, or (``exact``) the energy core's, remembered per
        (type, rate, mass) so each distinct one is solved once per problem."""
        tc = self._types[t]
        what = "hovering" if rate_mps == 0 else "climbing" if rate_mps > 0 else "descending"
        tc._need_drone(what)
        if not exact:
            return tc._vertical_w(mass_kg, rate_mps)
        mass = np.asarray(mass_kg, dtype=float)
        flat = mass.ravel().tolist()
        memo = self._vertical
        # First-seen order: an infeasible mass is named as the energy core names it.
        missing = list(dict.fromkeys(m for m in flat if (t, rate_mps, m) not in memo))
        found: dict[float, float] = {}
        if missing:
            power = np.asarray(tc.vertical_exact_w(np.array(missing), rate_mps), dtype=float)
            found = dict(zip(missing, (power + np.zeros(len(missing))).tolist(), strict=True))
            if len(memo) < _PRICE_CACHE_MAX:
                memo.update({(t, rate_mps, m): w for m, w in found.items()})
        out = [found[m] if m in found else memo[(t, rate_mps, m)] for m in flat]
        return np.array(out).reshape(mass.shape) if mass.shape else out[0]

    def stop_energy_j(self, t: int, j, payload_before_kg):
        """Descent, hover and climb at drop-off j, arriving with ``payload_before_kg``.

        The climb carries the payload without parcel j. Broadcasts over ``j`` and payloads.
        """
        descent, hover, climb = self._stop_parts(t, j, payload_before_kg)
        return descent + hover + climb

    def stop_time_s(self, t: int, j):
        """Time (s) at drop-off j: descent, hover ``hover_s[j]``, climb."""
        tc = self._types[t]
        return tc.descent_time_s + self.hover_s[np.asarray(j)] + tc.climb_time_s

    def takeoff_energy_j(self, t: int, payload_kg, exact: bool = False):
        """Climb to cruise altitude at the depot with ``payload_kg`` on board (J)."""
        tc = self._types[t]
        q = np.asarray(payload_kg, dtype=float)
        if self.altitude_m == 0.0:
            return np.zeros(q.shape) if q.shape else 0.0
        return tc.climb_time_s * self._power_w(t, tc.empty_mass_kg + q, tc.climb_rate_mps, exact)

    def takeoff_time_s(self, t: int) -> float:
        return self._types[t].climb_time_s

    def landing_energy_j(self, t: int, exact: bool = False) -> float:
        """Descent from cruise altitude at the depot, empty (J)."""
        tc = self._types[t]
        if self.altitude_m == 0.0:
            return 0.0
        return float(tc.descent_time_s * self._power_w(t, tc.empty_mass_kg,
                                                       -tc.descent_rate_mps, exact))

    def landing_time_s(self, t: int) -> float:
        return self._types[t].descent_time_s

    def hover_power_w(self, t: int, payload_kg):
        """Electrical power (W) of hovering with ``payload_kg`` on board (waiting)."""
        tc = self._types[t]
        return tc.hover_power_w(tc.empty_mass_kg + np.asarray(payload_kg, dtype=float))

    # -- sorties ----------------------------------------------------------------------------
    def _onboard(self, stops) -> np.ndarray:
        """Payload on board on each leg of depot → stops → depot (suffix sums, exact zeros)."""
        q = self.payloads_kg[np.asarray(stops, dtype=np.int64)]
        return np.concatenate([np.cumsum(q[::-1])[::-1], [0.0]])

    def sortie_energy_j(self, t: int, stops) -> float:
        """Energy (J) of depot → stops → depot: take-off, legs, stops, landing (search grade)."""
        if not len(stops):
            return 0.0
        key = (t, tuple(stops))
        hit = self._energies.get(key)
        if hit is None:
            if self.is_linear:
                tc = self._types[t]
                hit = paper_sortie_energy_j(
                    tc.c, tc.empty_mass_kg, self.distance_m, stops, self.payloads_kg
                )
            else:
                hit = self._sortie_energy_j(t, stops)
            if len(self._energies) < _PRICE_CACHE_MAX:
                self._energies[key] = hit
        return hit

    def _sortie_energy_j(self, t: int, stops) -> float:
        fast = self._scalar_sortie_energy_j(t, stops)
        if fast is not None:
            return fast
        return float(self.paths_energy_j(t, stops))

    def paths_energy_j(self, t: int, nodes) -> np.ndarray:
        """Energy (J) of depot → ``nodes[..., :]`` → depot for every row of ``nodes``.

        The batch form of :meth:`sortie_energy_j` (search grade, any leading shape), for
        solvers that price many orders at once.
        """
        nodes = np.asarray(nodes, dtype=np.int64)
        shape = nodes.shape[:-1]
        depot = np.zeros((*shape, 1), dtype=np.int64)
        path = np.concatenate([depot, nodes, depot], axis=-1)
        q = self.payloads_kg[nodes]
        # Payload on board on each leg: suffix sums, exact zeros on the way home.
        onboard = np.concatenate(
            [np.cumsum(q[..., ::-1], axis=-1)[..., ::-1], np.zeros((*shape, 1))], axis=-1
        )
        total = np.sum(self.leg_energy_j(t, path[..., :-1], path[..., 1:], onboard), axis=-1)
        total = total + (self.takeoff_energy_j(t, onboard[..., 0]) + self.landing_energy_j(t))
        if not self.stops_free:
            total = total + np.sum(self.stop_energy_j(t, nodes, onboard[..., :-1]), axis=-1)
        return total

    def _scalar_sortie_energy_j(self, t: int, stops) -> float | None:
        """The same sum in plain floats (numpy's per-call cost dominates short sorties).

        None when some part has no series (the vectorised path then prices it).
        """
        tc = self._types[t]
        arcs = self._arc_coefs(t)
        if arcs is None:
            return None
        rates = []
        if not self.stops_free and any(self.hover_s[s] > 0 for s in stops):
            rates.append(0.0)
        if self.altitude_m > 0:
            rates += [tc.climb_rate_mps, -tc.descent_rate_mps]
        for r in rates:
            if r not in tc._vertical_series:
                tc._vertical_w(tc.empty_mass_kg, r)  # fits the series on first use
            fit = tc._vertical_series.get(r)
            if fit is None:
                return None
        series = {r: tc._scalar_series(r) for r in rates}
        lo, span = tc.series.lo, tc.series.hi - tc.series.lo
        m_empty = tc.empty_mass_kg
        q = self.payloads_kg
        load = float(sum(q[s] for s in stops))
        d = self.distance_m
        coef = arcs[0]
        total = 0.0
        prev = 0
        climb = series.get(tc.climb_rate_mps)
        descent = series.get(-tc.descent_rate_mps)
        hover = series.get(0.0)
        if self.altitude_m > 0:
            e = _scalar_power(climb, m_empty + load)
            if e is None:
                return None
            total += e * tc.climb_time_s
        for stop in [*stops, 0]:
            mass = m_empty + load
            x = (2.0 * (mass - lo) - span) / span
            if not -1.0 - 1e-9 <= x <= 1.0 + 1e-9:
                return None
            total += _cheb(coef[prev, stop].tolist(), min(1.0, max(-1.0, x))) * float(
                d[prev, stop]
            )
            if stop:
                hs = float(self.hover_s[stop])
                after = mass - float(q[stop])
                if hs > 0:
                    e = _scalar_power(hover, mass)
                    if e is None:
                        return None
                    total += hs * e
                if self.altitude_m > 0:
                    down = _scalar_power(descent, mass)
                    up = _scalar_power(climb, max(after, m_empty))
                    if down is None or up is None:
                        return None
                    total += down * tc.descent_time_s + up * tc.climb_time_s
                load -= float(q[stop])
            prev = stop
        if self.altitude_m > 0:
            e = _scalar_power(descent, m_empty)
            if e is None:
                return None
            total += e * tc.descent_time_s
        return total

    def sortie_offsets_s(self, t: int, stops) -> tuple[np.ndarray, np.ndarray]:
        """(arrive_s, depart_s) at each stop, relative to take-off, without waiting.

        Arrival is over the drop-off at cruise altitude (end of the leg); departure is
        after the descent, the hover and the climb back. Remembered per sortie.
        """
        if not len(stops):
            return np.zeros(0), np.zeros(0)
        arrive, depart, _ = self._timing(t, stops)
        return np.array(arrive), np.array(depart)

    def sortie_time_s(self, t: int, stops) -> float:
        """Flight time (s) of depot → stops → depot, take-off to landing, without waiting."""
        if not len(stops):
            return 0.0
        return self._timing(t, stops)[2]

    def _timing(self, t: int, stops, legs: np.ndarray | None = None) -> tuple:
        """(arrive offsets, depart offsets, landing offset) of a sortie (search grade),
        from its leg times ``legs`` (depot → stops → depot) when given, else priced now."""
        key = (int(t), tuple(int(s) for s in stops))
        hit = self._offsets.get(key)
        if hit is not None:
            return hit
        path = np.array([0, *key[1], 0], dtype=np.int64)
        if legs is None:
            onboard = self._onboard(key[1])
            legs = np.asarray(self.leg_time_s(t, path[:-1], path[1:], onboard), dtype=float)
        m = len(key[1])
        at_stop = (np.asarray(self.stop_time_s(t, path[1:-1]), dtype=float) + np.zeros(m)).tolist()
        legs_s = legs.tolist()
        arrive, depart = [0.0] * m, [0.0] * m
        clock = self.takeoff_time_s(t)
        for k in range(m):
            clock += legs_s[k]
            arrive[k] = clock
            clock += at_stop[k]
            depart[k] = clock
        hit = (tuple(arrive), tuple(depart), clock + legs_s[m] + self.landing_time_s(t))
        if len(self._offsets) < _PRICE_CACHE_MAX:
            self._offsets[key] = hit
        return hit

    def prepare_sorties(self, sorties) -> None:
        """Search-grade times and energies of many sorties in vectorised passes, into the
        caches :meth:`sortie_offsets_s`, :meth:`sortie_time_s` and :meth:`sortie_energy_j`
        read (a schedule of thousands of given sorties). ``sorties``: ``(vehicle type,
        stops)`` pairs. Where a batch cannot be priced (some leg cannot be flown), nothing
        of it is cached: sortie by sortie then raises as before.
        """
        from energy import InfeasibleError

        todo: dict[int, dict[tuple, None]] = {}
        for t, stops in sorties:
            key = (int(t), tuple(int(s) for s in stops))
            if key[1]:
                todo.setdefault(key[0], {})[key] = None
        for t, found in todo.items():
            keys = list(found)
            with contextlib.suppress(InfeasibleError):
                self._prepare_times(t, [k for k in keys if k not in self._offsets])
            if not (self.is_linear or self._arc_coefs(t) is not None):
                # Without per-arc series each sortie's energy is a vectorised pass of its
                # own (paths_energy_j): one pass per sortie length instead.
                with contextlib.suppress(InfeasibleError):
                    self._prepare_energies(t, [k for k in keys if k not in self._energies])

    def _prepare_times(self, t: int, keys: list) -> None:
        if not keys:
            return
        paths = [np.array([0, *stops, 0], dtype=np.int64) for _, stops in keys]
        a = np.concatenate([p[:-1] for p in paths])
        b = np.concatenate([p[1:] for p in paths])
        onboard = np.concatenate([self._onboard(stops) for _, stops in keys])
        legs = np.asarray(self.leg_time_s(t, a, b, onboard), dtype=float) + np.zeros(len(a))
        start = 0
        for key, path in zip(keys, paths, strict=True):
            self._timing(t, key[1], legs[start:start + len(path) - 1])
            start += len(path) - 1

    def _prepare_energies(self, t: int, keys: list) -> None:
        by_len: dict[int, list] = {}
        for key in keys:
            by_len.setdefault(len(key[1]), []).append(key)
        for same in by_len.values():
            total = np.asarray(self.paths_energy_j(t, [stops for _, stops in same]), dtype=float)
            for key, e in zip(same, total.tolist(), strict=True):
                if len(self._energies) < _PRICE_CACHE_MAX:
                    self._energies[key] = e

    def fixed_airspeed_sortie_energy_j(
        self, t: int, stops, airspeed_mps: float
    ) -> float | None:
        """Energy (J) of the sortie with every leg flown at one airspeed (a baseline).

        Stops, take-off and landing are priced as usual. ``None`` when the type has no drone,
        or the airspeed cannot be flown at some leg's mass or makes no headway in the wind.
        """
        from energy import InfeasibleError, power_at_airspeed

        tc = self._types[t]
        if tc.drone is None or not len(stops):
            return None if tc.drone is None else 0.0
        path = np.array([0, *stops, 0], dtype=np.int64)
        onboard = self._onboard(stops)
        a, b = path[:-1], path[1:]
        owner, length = np.arange(len(a)), self.distance_m[a, b]
        track = self.track_deg[a, b]
        if self.segments is not None:  # a bent leg: each segment on its own track
            owner, length, track = self.segments.expand(a, b, self.distance_m, self.track_deg)
        track = np.radians(track)
        wind_e, wind_n = tc.wind.velocity_en_mps
        along = wind_e * np.sin(track) + wind_n * np.cos(track)
        cross2 = np.maximum(tc.wind.speed_mps**2 - along**2, 0.0)
        if np.any(cross2 >= airspeed_mps**2):
            return None
        ground = along + np.sqrt(airspeed_mps**2 - cross2)
        if np.any(ground <= 0):
            return None
        try:
            power = power_at_airspeed(tc.drone, tc.empty_mass_kg + onboard, airspeed_mps)
        except InfeasibleError:
            return None
        power = (np.asarray(power, dtype=float) + np.zeros(len(a)))[owner]
        cruise = float(np.sum(power * length / ground))
        price = self.price_sortie(t, stops)
        return cruise + price.energy_j - price.energy_breakdown_j["cruise"]

    # -- exact pricing ----------------------------------------------------------------------
    def price_sorties(self, sorties) -> None:
        """Price many sorties exactly at once, into the cache ``price_sortie`` reads.

        The legs of each type's sorties go through the energy core's wind cruise in one
        vectorised call, instead of one call per sortie (evaluating thousands of given
        sorties in wind). ``sorties``: ``(vehicle type, stops)`` pairs. Raises
        ``InfeasibleError`` as :meth:`price_sortie` would when some leg cannot be flown;
        then nothing more is cached, and pricing sortie by sortie tells which.
        """
        todo: dict[int, dict[tuple, None]] = {}
        for t, stops in sorties:
            key = (int(t), tuple(int(s) for s in stops))
            if key[1] and key not in self._prices and not self._types[key[0]].linear_legs:
                todo.setdefault(key[0], {})[key] = None
        if not todo:
            return
        for t, keys in todo.items():
            tc = self._types[t]
            paths = [[0, *stops, 0] for _, stops in keys]
            a = np.concatenate([np.array(p[:-1], dtype=np.int64) for p in paths])
            b = np.concatenate([np.array(p[1:], dtype=np.int64) for p in paths])
            onboard = np.concatenate([self._onboard(stops) for _, stops in keys])
            fields = self._exact_cruise(tc, tc.empty_mass_kg + onboard, a, b)
            ends = np.cumsum([len(p) - 1 for p in paths])
            # The vertical parts of every stop, take-off and landing in one energy-core
            # call per rate (into the memo each sortie's price then reads).
            at_stop = np.ones(len(a), dtype=bool)
            at_stop[ends - 1] = False
            self._stop_parts(t, b[at_stop], onboard[at_stop], exact=True)
            self.takeoff_energy_j(t, onboard[np.append(0, ends[:-1])], exact=True)
            self.landing_energy_j(t, exact=True)
            start = 0
            for key, end in zip(keys, ends.tolist(), strict=True):
                cruise = tuple(f[start:end] for f in fields)
                start = end
                if len(self._prices) < _PRICE_CACHE_MAX:
                    self._prices[key] = self._price(*key, cruise=cruise)

    def _exact_cruise(self, tc: _TypeCost, mass: np.ndarray, a: np.ndarray, b: np.ndarray):
        """Legs a[k] → b[k] at ``mass[k]`` by the energy core's ``cruise_in_wind``.

        Returns per leg (energy J, time s, airspeed, ground speed, heading, pitch, rotor
        speed, track). A bent leg sums its segments, each on its own track: it reports its
        mean airspeed (air distance over time) and ground speed (length over time), its
        first segment's heading and track (where it sets off), and its largest pitch and
        rotor speed (the margins' worst).
        """
        from energy import cruise_in_wind

        dist = self.distance_m[a, b]
        if self.segments is None:
            owner, length, track = np.arange(len(a)), dist, self.track_deg[a, b]
        else:
            owner, length, track = self.segments.expand(a, b, self.distance_m, self.track_deg)
        wc = cruise_in_wind(tc.drone, mass[owner], track, tc.wind)
        zero = np.zeros(len(owner))
        epm, air, gs, head, pitch, omega = (np.asarray(x, dtype=float) + zero for x in (
            wc.epm_j_per_m, wc.airspeed_mps, wc.ground_speed_mps, wc.heading_deg,
            wc.pitch_rad, wc.rotor_speed_radps))  # fmt: skip
        if self.segments is None:
            return epm * dist, dist / gs, air, gs, head, pitch, omega, track
        n = len(a)
        first = np.searchsorted(owner, np.arange(n))
        one = np.diff(np.append(first, len(owner))) == 1  # straight: exactly as above
        seg_s = length / gs
        time = np.bincount(owner, seg_s, minlength=n)
        moving = ~one & (time > 0)
        per_s = np.where(moving, time, 1.0)
        ground = np.where(moving, dist / per_s, gs[first])
        airspeed = np.where(moving, np.bincount(owner, air * seg_s, minlength=n) / per_s,
                            air[first])  # fmt: skip
        return (np.bincount(owner, epm * length, minlength=n), time, airspeed, ground,
                head[first], np.maximum.reduceat(pitch, first),
                np.maximum.reduceat(omega, first), track[first])  # fmt: skip

    def price_sortie(self, t: int, stops) -> SortiePrice:
        """Price depot → stops → depot exactly, every leg and stop detailed.

        Uses the energy core's exact functions (those of the mission endpoint); in paper mode
        the same C·m·d as the search grade. Results are remembered per sortie.
        """
        key = (int(t), tuple(int(s) for s in stops))
        hit = self._prices.get(key)
        if hit is not None:
            return hit
        price = self._price(*key)
        if len(self._prices) < _PRICE_CACHE_MAX:
            self._prices[key] = price
        return price

    def _price(self, t: int, stops: tuple[int, ...], cruise=None) -> SortiePrice:
        """The exact price of one sortie: every leg, stop, take-off and landing, and the sum.

        Long on purpose: the legs, the stops and the total are built together so that the
        report's sum order stays the paper's (bit for bit in paper mode), and issue 19 adds
        per-leg margin checks here this session; split it once those have landed.
        """
        tc = self._types[t]
        path = [0, *stops, 0]
        onboard = self._onboard(stops) if stops else np.zeros(1)
        a = np.array(path[:-1], dtype=np.int64)
        b = np.array(path[1:], dtype=np.int64)
        dist = self.distance_m[a, b]
        mass = tc.empty_mass_kg + onboard
        track = self.track_deg[a, b]
        has_drone = tc.drone is not None
        if not stops:
            return SortiePrice(t, (), 0.0, 0.0, 0.0, 0.0 if has_drone else None, (), (), 0.0,
                               0.0, {"cruise": 0.0, "climb": 0.0, "descent": 0.0, "hover": 0.0})
        if tc.linear_legs:
            energy = tc.c * mass * dist
            if has_drone:
                airspeed = tc.optimum.speed_per_sqrt_kg * np.sqrt(mass)
                ground, heading = airspeed, track
                pitch = np.full(mass.shape, tc.optimum.pitch_rad)
                omega = tc.optimum.rotor_speed_per_sqrt_kg * np.sqrt(mass)
                times = dist / ground
        else:  # this sortie's slice of a price_sorties batch, or priced now
            cruise = cruise if cruise is not None else self._exact_cruise(tc, mass, a, b)
            energy, times, airspeed, ground, heading, pitch, omega, track = cruise
        limit = tc.drone.max_rotor_speed_radps if has_drone else None
        legs = []
        for k in range(len(path) - 1):
            legs.append(
                LegPrice(
                    start=path[k],
                    end=path[k + 1],
                    distance_m=float(dist[k]),
                    payload_kg=float(onboard[k]),
                    mass_kg=float(mass[k]),
                    energy_j=float(energy[k]),
                    time_s=float(times[k]) if has_drone else None,
                    airspeed_mps=float(airspeed[k]) if has_drone else None,
                    ground_speed_mps=float(ground[k]) if has_drone else None,
                    heading_deg=_heading(float(heading[k]))
                    if has_drone and self._has_tracks
                    else None,
                    track_deg=float(track[k]) if self._has_tracks else None,
                    pitch_rad=float(pitch[k]) if has_drone else None,
                    rotor_speed_radps=float(omega[k]) if has_drone else None,
                    rotor_speed_fraction=float(omega[k]) / limit if limit else None,
                )
            )
        descent, hover, climb = self._stop_parts(t, b[:-1], onboard[:-1], exact=True)
        stop_times = np.asarray(self.stop_time_s(t, b[:-1]), dtype=float) + np.zeros(len(stops))
        stop_prices = tuple(
            StopPrice(int(b[k]), float(onboard[k]), float(descent[k]), float(hover[k]),
                      float(climb[k]), float(stop_times[k]))
            for k in range(len(stops))
        )
        takeoff = float(self.takeoff_energy_j(t, onboard[0], exact=True))
        landing = self.landing_energy_j(t, exact=True)
        breakdown = {
            "cruise": float(sum(leg.energy_j for leg in legs)),
            "climb": takeoff + float(np.sum(climb)),
            "descent": landing + float(np.sum(descent)),
            "hover": float(np.sum(hover)),
        }
        total = breakdown["cruise"] + breakdown["climb"] + breakdown["descent"] + breakdown["hover"]
        if self.is_linear:
            # The paper's sum order, so the exact price is bit-for-bit the search price.
            total = paper_sortie_energy_j(
                tc.c, tc.empty_mass_kg, self.distance_m, stops, self.payloads_kg
            )
        time_s = None
        if has_drone:
            time_s = (
                sum(leg.time_s for leg in legs)
                + float(np.sum(stop_times))
                + tc.climb_time_s
                + tc.descent_time_s
            )
        return SortiePrice(
            vehicle_type=t,
            stops=stops,
            payload_kg=float(onboard[0]),
            distance_m=float(sum(leg.distance_m for leg in legs)),
            energy_j=float(total),
            time_s=time_s,
            legs=tuple(legs),
            stop_prices=stop_prices,
            takeoff_energy_j=takeoff,
            landing_energy_j=landing,
            energy_breakdown_j=breakdown,
        )

"""Legs bent around no-fly zones, priced in wind segment by segment (issue 20).

The plan's energy must be what ``evaluate`` finds and what the energy core's mission gives
summed over every straight segment of every leg, each on its own track; the paths must keep
``buffer_m`` from the zones and be as short as an independent visibility graph's.
"""

from __future__ import annotations

import dataclasses
import heapq
import itertools
import math

import numpy as np
import pytest
import shapely

from energy import mission_energy
from energy.conditions import FlightConditions, Wind
from routing import ProblemData, evaluate, solve
from routing.check.schedule import evaluate_schedule
from routing.model.airspace import leg_table
from routing.model.cost_model import track_deg_planar
from routing.time.schedule import build_schedule
from tests.routing.factories import paper_drone, vehicle

BUFFER_M = 30.0
ZONES = [
    ("A", shapely.Polygon([(400, -250), (650, -250), (650, 250), (400, 250)])),
    ("B", shapely.Polygon([(-250, 700), (250, 700), (0, 1000)])),  # a triangle: bitangents
    ("C", shapely.Polygon([(-900, -600), (-600, -600), (-600, -300), (-750, -450),
                           (-900, -300)])),  # concave
]
PLACES = np.array([[0, 0], [1100, 60], [900, -400], [80, 1400], [-350, 1250],
                   [-1200, -700], [-700, -900], [300, -800]], dtype=float)  # fmt: skip
PAYLOADS = np.array([0.0, 1.2, 0.4, 0.9, 0.6, 1.5, 0.3, 0.8])
WINDY = FlightConditions(wind=Wind(7.0, 300.0))


def _problem(conditions: FlightConditions, bent: bool = True) -> tuple[ProblemData, object]:
    table = leg_table(PLACES, ZONES, BUFFER_M)
    assert not table.inside and np.all(np.isfinite(table.distance_m))
    track = track_deg_planar(PLACES[:, 0], PLACES[:, 1])
    data = ProblemData(table.distance_m, PAYLOADS, (vehicle(paper_drone(), count=2),),
                       conditions=conditions, track_deg=track,
                       leg_segments=table.segments() if bent else None)  # fmt: skip
    return data, table


def _reference(points: np.ndarray) -> np.ndarray:
    """Shortest lengths outside the zones grown by BUFFER_M: every pair of places and grown
    vertices joined when the segment stays out of the grown zone's interior (shrunk 1e-6 m
    for the boundary), then plain Dijkstra from each place."""
    grown = [shapely.buffer(g, BUFFER_M, join_style="mitre", mitre_limit=10.0) for _, g in ZONES]
    inner = shapely.union_all([shapely.buffer(g, -1e-6) for g in grown])
    verts = [c for g in grown for c in list(g.exterior.coords)[:-1]]
    allv = [tuple(p) for p in points] + verts
    n, m = len(points), len(allv)
    ok = [[a == b or not shapely.LineString([allv[a], allv[b]]).intersects(inner)
           for b in range(m)] for a in range(m)]  # fmt: skip
    out = np.zeros((n, n))
    for s in range(n):
        dist = [math.inf] * m
        dist[s] = 0.0
        heap = [(0.0, s)]
        while heap:
            d, u = heapq.heappop(heap)
            if d > dist[u]:
                continue
            for v in range(m):
                nd = d + math.dist(allv[u], allv[v])
                if ok[u][v] and nd < dist[v]:
                    dist[v] = nd
                    heapq.heappush(heap, (nd, v))
        out[s] = dist[:n]
    return out


def test_paths_are_the_shortest_clear_of_the_buffer() -> None:
    data, table = _problem(WINDY)
    np.testing.assert_allclose(table.distance_m, _reference(PLACES), rtol=0, atol=1e-6)
    bends = 0
    for i in range(len(PLACES)):
        for j in range(len(PLACES)):
            line = table.path(i, j)
            bends += len(line) > 2
            assert sum(math.dist(a, b) for a, b in itertools.pairwise(line)) == (
                pytest.approx(data.distance_m[i, j], rel=1e-12, abs=1e-9))
            for _, zone in ZONES:
                assert zone.distance(shapely.LineString(line)) >= BUFFER_M - 1e-6
            lengths, tracks = data.leg_segments.of_leg(i, j, data.distance_m[i, j], 0.0)
            if len(line) > 2:  # the cost model's segments are the drawn polyline's
                step = np.diff(np.asarray(line), axis=0)
                np.testing.assert_allclose(lengths, np.hypot(*step.T), rtol=1e-12)
                want = np.degrees(np.arctan2(step[:, 0], step[:, 1]))
                turn = (tracks - want + 180.0) % 360.0 - 180.0  # wrap-aware difference
                np.testing.assert_allclose(turn, 0.0, atol=1e-9)
    assert bends >= 10


def test_plan_energy_is_evaluate_and_the_missions_of_its_segments_in_wind() -> None:
    data, table = _problem(WINDY)
    result = solve(data, "exact", 3.0)
    assert not result.unserved
    ev = evaluate(data, result.sorties)
    assert not ev.violations
    assert ev.total_energy_j == pytest.approx(result.objective, rel=1e-9)
    drone = data.vehicle_types[0].drone
    total = bent_legs = 0
    for s in result.sorties:
        path = [0, *s.stops, 0]
        load = float(sum(PAYLOADS[k] for k in s.stops))
        for a, b in itertools.pairwise(path):
            line = table.path(a, b)
            bent_legs += len(line) > 2
            for p, r in itertools.pairwise(line):
                track = math.degrees(math.atan2(r[0] - p[0], r[1] - p[1])) % 360.0
                total += mission_energy(drone, load, math.dist(p, r), WINDY, track).energy_j
            load -= float(PAYLOADS[b])
    assert bent_legs >= 1
    assert result.objective == pytest.approx(total, rel=1e-9)


def test_each_segment_has_its_own_heading_in_wind_and_search_grade_agrees() -> None:
    data, _ = _problem(WINDY)
    straight, _ = _problem(WINDY, bent=False)  # the same lengths, one track per leg
    cost = data.cost
    i, j = np.nonzero(data.leg_segments.index >= 0)
    for t_i, t_j in zip(i[:12], j[:12], strict=True):
        sortie = (int(t_i),) if t_j == 0 else None
        if sortie is None:
            continue
        exact = cost.price_sortie(0, sortie)
        assert cost.sortie_energy_j(0, sortie) == pytest.approx(exact.energy_j, rel=1e-8)
        times = cost.sortie_time_s(0, sortie)
        assert times == pytest.approx(exact.time_s, rel=1e-8)
    e_bent = [cost.leg_energy_j(0, a, b, 0.5) for a, b in zip(i, j, strict=True)]
    e_flat = [straight.cost.leg_energy_j(0, a, b, 0.5) for a, b in zip(i, j, strict=True)]
    # In wind a bent leg is not its length flown on the straight track.
    assert max(abs(x / y - 1.0) for x, y in zip(e_bent, e_flat, strict=True)) > 1e-3


def test_schedule_check_flies_each_segment_on_its_own_heading() -> None:
    base, _ = _problem(WINDY)
    n1 = len(PLACES)
    data = dataclasses.replace(base, earliest_s=np.r_[0.0, 400.0, np.zeros(n1 - 2)],
                               latest_s=np.r_[1e9, 3000.0, 3000.0, np.full(n1 - 3, 1e9)])
    result = solve(data, "exact", 3.0)
    sched = result.schedule if result.schedule is not None else build_schedule(
        data, result.sorties)
    # The checker re-flies every segment by the energy core; the plan's times must agree.
    assert evaluate_schedule(data, sched).violations == ()
    legs = [(a, b) for s in result.sorties for a, b in zip((0, *s.stops), (*s.stops, 0),
                                                           strict=True)]  # fmt: skip
    assert any(data.leg_segments.index[a, b] >= 0 for a, b in legs)
    # Times from one track per leg (the straight one) are caught by the checker.
    flat = dataclasses.replace(data, leg_segments=None)
    assert evaluate_schedule(data, build_schedule(flat, result.sorties)).violations


def test_calm_air_is_unchanged_by_the_segments() -> None:
    calm = FlightConditions()
    data, _ = _problem(calm)
    flat, _ = _problem(calm, bent=False)
    sorties = [(k,) for k in range(1, len(PLACES))]
    for s in sorties:
        assert data.cost.price_sortie(0, s).energy_j == pytest.approx(
            flat.cost.price_sortie(0, s).energy_j, rel=1e-12)


def test_the_blocking_pre_test_decides_as_the_exact_one() -> None:
    from routing.model.airspace import _Blocker

    rng = np.random.default_rng(7)
    zones = shapely.union_all([z for _, z in ZONES] + [
        shapely.Point(rng.uniform(-3000, 3000, 2)).buffer(rng.uniform(50, 400), 3)
        for _ in range(12)])  # fmt: skip
    blocker = _Blocker(shapely.union_all(zones))
    # Random segments, and segments ending on (or a hair off) the zones' vertices.
    verts = np.concatenate([np.asarray(g.exterior.coords) for g in zones.geoms])
    a = np.concatenate([rng.uniform(-4000, 4000, (20000, 2)), verts + 1e-7])
    b = np.concatenate([rng.uniform(-4000, 4000, (20000, 2)), rng.permutation(verts)])
    exact = ~shapely.intersects(zones, shapely.linestrings(np.stack([a, b], axis=1)))
    fast = blocker.clear(a, b)
    assert 0.2 < exact.mean() < 0.8
    np.testing.assert_array_equal(fast, exact)

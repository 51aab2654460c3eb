"""Several hubs read their legs around the zones off one table (issue 20).

A planar request's hubs share one leg table over ``[*hubs, *deliveries]``
(:func:`app.services.hubs.hub_problems`); each hub's slice must be bit for bit the table it
would build on its own, so plans and evaluates answer exactly as with a table per hub.
"""

from __future__ import annotations

import copy
import functools
import math

import numpy as np
import pytest
import shapely

import app.services.hubs as hubs_service
import app.services.hubs_evaluate as hubs_evaluate
from app.schemas.routes import EvaluateRequest, PlanRequest
from app.services.evaluate import evaluate
from app.services.plan import plan
from routing import ProblemData
from routing.model.airspace import leg_table
from routing.model.cost_model import track_deg_planar
from routing.model.segments import LegSegments
from tests.routing.factories import paper_drone, vehicle

WIND = {"wind": {"speed_mps": 6.0, "from_deg": 250}}
HUBS = [{"id": "west", "x_m": -2500, "y_m": 0}, {"id": "east", "x_m": 2500, "y_m": 300},
        {"id": "north", "x_m": 0, "y_m": 2600}]  # fmt: skip
BOX = [[-1700, -600], [-1300, -600], [-1300, 600], [-1700, 600]]
WALL = [[-700, 900], [300, 900], [300, 1300], [-700, 1300]]
# A ring around "east": what lies inside is reached from "east" only.
RING = {"type": "Polygon", "coordinates": [
    [[1900, -300], [3100, -300], [3100, 900], [1900, 900], [1900, -300]],
    [[2000, -200], [3000, -200], [3000, 800], [2000, 800], [2000, -200]]]}  # fmt: skip
SPOTS = [(-3000, 800, 1.0), (-1500, 0, 0.5), (2800, 600, 1.2), (-800, 100, 0.8),
         (0, 1800, 0.4), (-500, 1500, 0.9), (1000, -400, 0.7), (2300, 100, 0.6)]  # fmt: skip


def _body(**extra) -> dict:
    return {
        "depots": copy.deepcopy(HUBS),
        "deliveries": [{"id": f"d{k}", "x_m": x, "y_m": y, "payload_kg": q}
                       for k, (x, y, q) in enumerate(SPOTS)],
        "fleet": [{"drone": "octo-16", "count": 1, "depot": "west"},
                  {"drone": "m100", "count": 1, "depot": "east"},
                  {"drone": "octo-16", "count": 1, "depot": "north"}],
        "airspace": {"buffer_m": 30.0, "no_fly_zones": [
            {"id": "A", "polygon": BOX}, {"id": "B", "polygon": WALL},
            {"id": "R", "polygon": RING}]},
        "solver": {"method": "exact", "time_limit_s": 5},
        **extra,
    }  # fmt: skip


def test_a_restricted_table_is_the_table_built_on_its_places() -> None:
    rng = np.random.default_rng(7)
    zones = [(f"z{k}", shapely.make_valid(shapely.Polygon(
        np.asarray(c) + 300 * np.array([[np.cos(a), np.sin(a)] for a in np.linspace(0, 6, 7)]))))
        for k, c in enumerate(rng.uniform(-1500, 1500, (4, 2)))]  # fmt: skip
    points = rng.uniform(-2000, 2000, (40, 2))
    points[5] = np.asarray(zones[0][1].centroid.coords[0])  # one place inside a zone
    whole = leg_table(points, zones, 25.0)
    idx = [2, 5, *range(9, 40)]
    own, part = leg_table(points[idx], zones, 25.0), whole.restricted(idx)
    assert part.inside == own.inside and 1 in part.inside
    for name in ("points", "distance_m", "_straight", "_to_node", "_via", "_reach", "_last"):
        assert np.array_equal(getattr(part, name), getattr(own, name)), name
    assert not np.all(part._straight)  # some legs bend: the slice is tested on them
    for i in range(len(idx)):
        for j in range(len(idx)):
            assert part.path(i, j) == own.path(i, j)
    a, b = part.segments(skip={3}), own.segments(skip={3})
    for name in ("index", "offsets", "length_m", "track_deg"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name
    with pytest.raises(ValueError, match="increasing"):
        whole.restricted([3, 2])


@pytest.mark.parametrize("conditions", [None, WIND], ids=["calm", "wind"])
def test_each_hub_share_is_its_own_table(conditions) -> None:
    req = PlanRequest.model_validate(_body(conditions=conditions))
    shared, requests, _, _ = hubs_service.hub_problems(req)
    own, own_requests, _, _ = hubs_service.hub_problems(
        PlanRequest.model_validate(_body(conditions=conditions)), share_legs=False)
    # d1 is inside box A; the ring walls d2 and d7 in with "east": each hub names its own.
    assert set(requests[0]._airspace_legs.reasons) == {2, 3, 8}
    assert set(requests[1]._airspace_legs.reasons) == {1, 2, 4, 5, 6, 7}
    for h in range(len(HUBS)):
        p, q = shared.problems[h], own.problems[h]
        assert np.array_equal(p.distance_m, q.distance_m)
        assert np.array_equal(p.track_deg, q.track_deg)
        assert (p.leg_segments is None) == (conditions is None)
        if p.leg_segments is not None:
            for name in ("index", "offsets", "length_m", "track_deg"):
                assert np.array_equal(getattr(p.leg_segments, name),
                                      getattr(q.leg_segments, name)), name  # fmt: skip
        a, b = requests[h]._airspace_legs, own_requests[h]._airspace_legs
        assert a.reasons == b.reasons
        for i in range(len(SPOTS) + 1):
            for j in range(len(SPOTS) + 1):
                assert a.path(i, j) == b.path(i, j)


def _per_hub_tables(monkeypatch) -> None:
    """Plan and evaluate with a table built per hub (the reference)."""
    own = functools.partial(hubs_service.hub_problems, share_legs=False)
    monkeypatch.setattr(hubs_service, "hub_problems", own)
    monkeypatch.setattr(hubs_evaluate, "hub_problems", own)


def _answers(resp) -> list:
    return [(s.depot, s.drone, s.stops, s.energy_j, [leg.path for leg in s.legs])
            for s in resp.sorties]  # fmt: skip


@pytest.mark.parametrize("conditions", [None, WIND], ids=["calm", "wind"])
def test_plans_and_evaluates_answer_as_with_a_table_per_hub(monkeypatch, conditions) -> None:
    body = _body(conditions=conditions)
    mine = plan(PlanRequest.model_validate(body))
    given = copy.deepcopy(body)
    given["sorties"] = [{"drone": s.drone, "depot": s.depot, "stops": s.stops}
                        for s in mine.sorties]  # fmt: skip
    mine_ev = evaluate(EvaluateRequest.model_validate(given))
    _per_hub_tables(monkeypatch)
    ref = plan(PlanRequest.model_validate(body))
    ref_ev = evaluate(EvaluateRequest.model_validate(given))
    assert mine.status == ref.status == "optimal"
    assert sorted(u.id for u in mine.unserved) == sorted(u.id for u in ref.unserved)
    for got, want in zip(_answers(mine), _answers(ref), strict=True):
        assert got[:3] == want[:3] and got[4] == want[4]  # the same sorties, the same paths
        assert math.isclose(got[3], want[3], rel_tol=1e-12)
    for resp, other in ((mine, ref), (mine_ev, ref_ev)):
        assert math.isclose(resp.total_energy_j, other.total_energy_j, rel_tol=1e-12)
    assert math.isclose(mine_ev.total_energy_j, mine.total_energy_j, rel_tol=1e-9)
    assert any(len(leg.path) > 2 for s in mine.sorties for leg in s.legs)  # legs that bend


def test_leg_segments_that_miss_their_distance_are_refused() -> None:
    # The check reads each bent row's total once (rows other hubs share included).
    table = leg_table(np.array([[0.0, 0.0], [1000.0, 0.0], [0.0, 900.0]]),
                      [("A", shapely.box(400, -100, 600, 100))], 20.0)  # fmt: skip
    seg = table.segments()
    assert seg.count == 2  # 0 -> 1 and back bend around A
    track = track_deg_planar(table.points[:, 0], table.points[:, 1])
    args = (np.array([0.0, 1.0, 1.0]), (vehicle(paper_drone()),))
    ProblemData(table.distance_m, *args, track_deg=track, leg_segments=seg)
    short = table.distance_m.copy()
    short[1, 0] -= 1.0  # the way back no longer adds up
    with pytest.raises(ValueError, match="sum to its distance_m"):
        ProblemData(short, *args, track_deg=track, leg_segments=seg)
    beyond = LegSegments(np.where(seg.index >= 0, seg.index + 5, -1), seg.offsets,
                         seg.length_m, seg.track_deg)  # fmt: skip
    with pytest.raises(ValueError, match="beyond offsets"):
        ProblemData(table.distance_m, *args, track_deg=track, leg_segments=beyond)

"""Plans for the renderer tests: real small plans, and large synthetic ones built fast.

The synthetic plans cut the deliveries into sorties of ``per_sortie`` consecutive stops;
their legs and totals are self-consistent (lengths from the request's own distances) but
not optimised: the renderers only read structure, ids and the sortie figures.
"""

from __future__ import annotations

import itertools
import json
from functools import cache

from app.render.samples import city_request
from app.schemas.routes import LegOut, PlanRequest, PlanResponse, SortieOut, UnservedOut
from app.services.plan import plan
from app.services.problem import distance_matrix_m


@cache
def _planned(body_json: str) -> tuple[PlanRequest, PlanResponse]:
    req = PlanRequest.model_validate(json.loads(body_json))
    return req, plan(req)


def planned(body: dict) -> tuple[PlanRequest, PlanResponse]:
    """The request and the real planner's answer (cached per body)."""
    return _planned(json.dumps(body, sort_keys=True))


def city(n: int, seed: int = 1) -> dict:
    """A lat/lon city plan request of ``n`` deliveries with a short time limit."""
    return city_request(n, seed=seed, time_limit_s=2.0)


def planar_body(n: int) -> dict:
    body = city(n)
    body["depot"] = {"id": "hub", "x_m": 0.0, "y_m": 0.0}
    for i, d in enumerate(body["deliveries"]):
        d.pop("lat"), d.pop("lon")
        d["x_m"], d["y_m"] = 900.0 * ((i % 4) - 1.5), 700.0 * ((i // 4) - 1.0)
    return body


def matrix_body() -> dict:
    """Three deliveries given only by a distance matrix (like examples/plan_matrix.json)."""
    return {
        "depot": {"id": "hub"},
        "deliveries": [
            {"id": "a", "payload_kg": 2.0},
            {"id": "b", "payload_kg": 1.0},
            {"id": "c", "payload_kg": 3.5},
        ],
        "distance_matrix_m": [
            [0, 2000, 3500, 1800],
            [2000, 0, 1600, 2900],
            [3500, 1600, 0, 3100],
            [1800, 2900, 3100, 0],
        ],
        "fleet": [{"drone": "octo-16", "count": 1}],
        "solver": {"method": "auto", "time_limit_s": 2},
    }


def synthetic(body: dict, per_sortie: int = 5, times: bool = False) -> tuple[PlanRequest,
                                                                             PlanResponse]:
    """A plan of consecutive chunks; the last delivery (too heavy) is unserved."""
    req = PlanRequest.model_validate(body)
    dist = distance_matrix_m(req)
    ids = [req.depot.id, *(d.id for d in req.deliveries)]
    index = {k: i for i, k in enumerate(ids)}
    payload = {d.id: d.payload_kg for d in req.deliveries}
    served = [d.id for d in req.deliveries[:-1]]
    sorties = []
    clock_s = 0.0
    for k in range(0, len(served), per_sortie):
        stops = served[k : k + per_sortie]
        path = [req.depot.id, *stops, req.depot.id]
        load = sum(payload[s] for s in stops)
        legs = []
        start = clock_s
        for a, b in itertools.pairwise(path):
            d_m = float(dist[index[a], index[b]])
            leg_t = d_m / 12.0
            legs.append(
                LegOut(
                    **{"from": a}, to=b, distance_m=d_m, mass_kg=10.0 + load, payload_kg=load,
                    speed_mps=12.0, pitch_deg=15.0, energy_j=7.6 * (10.0 + load) * d_m,
                    time_s=leg_t,
                    depart_s=clock_s if times else None,
                    arrive_s=clock_s + leg_t if times else None,
                )
            )
            clock_s += leg_t
            load -= payload.get(b, 0.0)
        energy = sum(leg.energy_j for leg in legs)
        sorties.append(
            SortieOut(
                drone="octo-16", fleet_index=0, vehicle=len(sorties) % 2,
                sortie_of_vehicle=len(sorties) // 2, stops=stops,
                payload_kg=sum(payload[s] for s in stops), energy_j=energy,
                distance_m=sum(leg.distance_m for leg in legs),
                flight_time_s=sum(leg.time_s for leg in legs),
                battery_fraction=energy / 2.88e6, legs=legs,
                start_s=start if times else None, end_s=clock_s if times else None,
            )
        )
    last = req.deliveries[-1].id
    resp = PlanResponse(
        status="infeasible", objective="energy",
        total_energy_j=sum(s.energy_j for s in sorties),
        total_distance_m=sum(s.distance_m for s in sorties),
        total_flight_time_s=sum(s.flight_time_s for s in sorties),
        method="heuristic", method_reason="synthetic test plan", runtime_s=0.0,
        makespan_s=clock_s if times else None, sorties=sorties,
        unserved=[UnservedOut(id=last, reason="payload 12 kg exceeds max_payload_kg 9.1")],
        baselines={},
    )  # fmt: skip
    return req, resp

"""A timed plan of a mixed fleet never prices a light type with a parcel it cannot carry.

The ruin-and-recreate step offered every removed delivery a solo sortie of every type: a
3 kg parcel to the 1 kg m100 made the energy core refuse the mass, and the whole request
came back as a 422 naming max_cruise_rotor_speed_fraction.
"""

from __future__ import annotations

import numpy as np

from app.schemas.routes import PlanRequest
from app.services.plan import plan


def test_windows_with_a_mixed_fleet_and_heavy_parcels_give_a_plan() -> None:
    rng = np.random.default_rng(17)
    deliveries = []
    for i in range(24):
        d = {"id": f"p{i}", "x_m": float(rng.uniform(-2500, 2500)),
             "y_m": float(rng.uniform(-2500, 2500)),
             # Every other parcel too heavy for the m100 (max payload 1 kg).
             "payload_kg": 2.8 if i % 2 else 0.4}
        if i % 3 == 0:
            start = float(rng.uniform(0, 3600))
            d["time_window"] = {"earliest_s": start, "latest_s": start + 3600}
        deliveries.append(d)
    req = PlanRequest.model_validate({
        "depot": {"id": "hub", "x_m": 0, "y_m": 0}, "deliveries": deliveries,
        "fleet": [{"drone": "octo-16", "count": 2}, {"drone": "m100", "count": 2}],
        "solver": {"method": "heuristic", "time_limit_s": 3, "seed": 0},
    })
    out = plan(req)
    assert out.status in ("feasible", "optimal") and not out.violations
    heavy = {f"p{i}" for i in range(1, 24, 2)}
    for s in out.sorties:
        if s.drone == "m100":
            assert not heavy & set(s.stops)

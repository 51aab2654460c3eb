"""Deliveries no drone of the fleet can fly at all, and why, in planner's units.

Every planner (untimed and timed) filters these out first and reports them as unserved.
"""

from __future__ import annotations

import numpy as np

from routing.model.problem_data import ProblemData


def unserved_reasons(data: ProblemData) -> list[tuple[int, str]]:
    """Deliveries no drone type can fly, with the reason (payload or solo battery)."""
    out = []
    q = data.payloads_kg
    for i in range(1, data.num_deliveries + 1):
        carriers = [vt for vt in data.vehicle_types if vt.carries(q[i])]
        if not carriers:
            limit = max(vt.max_payload_kg for vt in data.vehicle_types)
            out.append(
                (i, f"payload {q[i]:.6g} kg exceeds max_payload_kg {limit:.6g} of every drone")
            )
            continue
        needs = [
            data.cost.sortie_energy_j(t, [i])
            for t, vt in enumerate(data.vehicle_types)
            if vt.carries(q[i])
        ]
        if not any(vt.within_battery(e) for e, vt in zip(needs, carriers, strict=True)):
            k = int(
                np.argmin([e / vt.usable_energy_j for e, vt in zip(needs, carriers, strict=True)])
            )
            # In planner's units (Wh, km beyond range), for the type that comes closest.
            types = [t for t, vt in enumerate(data.vehicle_types) if vt.carries(q[i])]
            out.append((i, solo_battery_reason(data, i, types[k])))
    return out


def solo_battery_reason(data: ProblemData, j: int, t: int) -> str:
    """The battery limit of delivery ``j`` flown alone by type ``t``, in Wh and km.

    The distance beyond range is the excess energy at the sortie's mean cruise energy per
    metre (cost model legs out loaded and back empty).
    """
    cost = data.cost
    vt = data.vehicle_types[t]
    need = float(cost.sortie_energy_j(t, [j]))
    q = float(data.payloads_kg[j])
    cruise = float(cost.leg_energy_j(t, 0, j, q)) + float(cost.leg_energy_j(t, j, 0, 0.0))
    length = float(data.distance_m[0, j] + data.distance_m[j, 0])
    over = need - vt.usable_energy_j
    text = (
        f"a solo sortie needs {need / 3600:.1f} Wh, {over / 3600:.1f} Wh over the "
        f"{vt.usable_energy_j / 3600:.1f} Wh usable battery of {vt.name}"
    )
    if cruise > 0 and length > 0:
        text += f" ({over / (cruise / length) / 1000:.1f} km beyond range)"
    return text

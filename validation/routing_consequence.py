"""What a simpler energy model costs in routing: plan with it, re-score with ours.

``routing`` optimises the linear cost Σ C·(m_v + payload on board)·L (paper Eq. 35) with a
constant C per drone type, so each model is given the C it implies:

- ours: C from :func:`energy.solve_optimum` (exact at the optimal speed V*(m)).
- D'Andrea, r(V) from our model at the empty mass: linear in mass at a fixed speed,
  C = g / (η r(V_D)) at its best speed V_D; that is our C exactly, so it routes like ours
  but flies every leg at V_D whatever the load.
- D'Andrea's own constants (r = 3, η = 0.5): C = g / 1.5 for every drone, at any speed.
- Dorling: EPM ∝ m^1.5 at a fixed speed, not linear; it is linearised by the secant
  C = EPM_Dorling(V_G, m̄) / m̄ at the mid-payload mass m̄ = m_v + max_payload/2, at the
  speed V_G it flies (the fastest our model allows at every load, empty to full: its EPM
  falls as 1/V, so it would fly as fast as allowed).

Every plan is then re-scored with ours twice: (a) flown at our optimal speed on each leg,
through ``routing.evaluate`` with our C (the cost of the routing decisions alone, and
whether the plan still fits the battery); (b) flown at the speed its model recommends,
leg by leg with our full model at the mass on board (the whole cost of using that model).

The drones are the presets in paper mode (no avionics power, η kept): the linear cost is
exact only there.
"""

from __future__ import annotations

import time

import numpy as np

from energy import Drone, flight_state, get_drone, pitch_for_speed, solve_optimum
from energy.baselines import DAndreaModel, DorlingModel
from routing import ProblemData, Sortie, VehicleType, evaluate, solve
from validation.literature import paper_mode

FLEET = ("m100", "alta8")
INSTANCES = 20
DELIVERIES = 10
HALF_SIDE_M = 2500.0
PAYLOAD_RANGE_KG = (0.1, 1.0)
SEED = 20240601
TIME_LIMIT_S = 5.0
QUICK_INSTANCES = 3
QUICK_DELIVERIES = 6


def _fastest_speed_mps(drone: Drone, mass_kg: float) -> float:
    # Local import keeps this module's dependency on literature's helper explicit.
    from validation.literature import fastest_speed_mps

    return fastest_speed_mps(drone, mass_kg)



def _model_speeds_and_cs(drones: list[Drone]) -> dict[str, dict]:
    """Per model: each drone type's planning C (J/m/kg) and flown speed rule."""
    models: dict[str, dict] = {"ours": {"c": [], "speed": []}}
    models["dandrea_fitted"] = {"c": [], "speed": []}
    models["dandrea_constant"] = {"c": [], "speed": []}
    models["dorling"] = {"c": [], "speed": []}
    const = DAndreaModel.constant()
    for d in drones:
        opt = solve_optimum(d)
        models["ours"]["c"].append(opt.c_j_per_m_per_kg)
        models["ours"]["speed"].append(None)  # V*(m) on every leg
        dan = DAndreaModel.from_drone(d)
        v_d = dan.optimal_speed_mps()
        models["dandrea_fitted"]["c"].append(dan.c_j_per_m_per_kg(v_d))
        models["dandrea_fitted"]["speed"].append(v_d)
        models["dandrea_constant"]["c"].append(const.c_j_per_m_per_kg(1.0))
        models["dandrea_constant"]["speed"].append(None)  # no speed preference: fly at V*
        dor = DorlingModel.from_drone(d)
        # Fastest speed within the limits at every load: the lower of empty and full.
        v_g = min(
            _fastest_speed_mps(d, d.empty_mass_kg), _fastest_speed_mps(d, d.max_total_mass_kg)
        )
        m_mid = d.empty_mass_kg + 0.5 * d.max_payload_kg
        models["dorling"]["c"].append(float(dor.epm_j_per_m(m_mid, v_g)) / m_mid)
        models["dorling"]["speed"].append(v_g)
    return models


def _instance(rng: np.random.Generator, n: int) -> tuple[np.ndarray, np.ndarray]:
    xy = np.vstack([[0.0, 0.0], rng.uniform(-HALF_SIDE_M, HALF_SIDE_M, size=(n, 2))])
    dist = np.hypot(*(xy[:, None, :] - xy[None, :, :]).transpose(2, 0, 1))
    payload = np.concatenate([[0.0], rng.uniform(*PAYLOAD_RANGE_KG, size=n)])
    return dist, np.round(payload, 3)


def _problem(dist: np.ndarray, q: np.ndarray, drones: list[Drone], cs: list[float]):
    return ProblemData(
        distance_m=dist,
        payloads_kg=q,
        vehicle_types=tuple(
            VehicleType(
                name=d.name,
                c_j_per_m_per_kg=c,
                empty_mass_kg=d.empty_mass_kg,
                max_payload_kg=d.max_payload_kg,
                usable_energy_j=d.usable_energy_j,
            )
            for d, c in zip(drones, cs, strict=True)
        ),
    )


def _energy_at_speeds(
    dist: np.ndarray,
    q: np.ndarray,
    drones: list[Drone],
    sorties: tuple[Sortie, ...],
    speeds: list[float | None],
) -> tuple[float, bool]:
    """Our model's energy of the plan flown at each type's fixed speed (None: V*(m)).

    Returns the energy (J) and whether every leg is within the drone's limits at that speed.
    """
    total, ok = 0.0, True
    for s in sorties:
        d, v = drones[s.vehicle_type], speeds[s.vehicle_type]
        on_board = float(sum(q[i] for i in s.stops))
        here = 0
        for there in (*s.stops, 0):
            m = d.empty_mass_kg + on_board
            if v is None:
                epm = solve_optimum(d).c_j_per_m_per_kg * m
            else:
                pitch = pitch_for_speed(d, m, np.array([v]))
                st = flight_state(d, m, pitch)
                epm = float(np.real(st.epm_j_per_m[0]))
                limit = d.max_rotor_speed_radps
                if (
                    not st.feasible[0]
                    or pitch[0] > d.max_pitch_rad
                    or (limit is not None and float(st.rotor_speed_radps[0]) > limit)
                ):
                    ok = False
            total += epm * float(dist[here, there])
            if there != 0:
                on_board -= float(q[there])
            here = there
    return total, ok


def compare_routing(quick: bool = False) -> dict:
    """Plan 20 random instances (3 with ``quick``) with each model; re-score with ours."""
    t0 = time.perf_counter()
    # Paper mode (no avionics): routing's linear C·m·L is exact only there.
    drones = [paper_mode(get_drone(p)) for p in FLEET]
    models = _model_speeds_and_cs(drones)
    n_inst = QUICK_INSTANCES if quick else INSTANCES
    n_del = QUICK_DELIVERIES if quick else DELIVERIES
    rng = np.random.default_rng(SEED)
    waste: dict[str, list[dict]] = {k: [] for k in models if k != "ours"}
    ours_rows = []
    for k in range(n_inst):
        dist, q = _instance(rng, n_del)
        ours_data = _problem(dist, q, drones, models["ours"]["c"])
        ours_plan = solve(ours_data, time_limit_s=TIME_LIMIT_S, seed=0)
        ours_e = evaluate(ours_data, ours_plan.sorties).total_energy_j
        ours_rows.append(
            {
                "instance": k,
                "energy_j": ours_e,
                "status": ours_plan.status,
                "method": ours_plan.method,
                "sorties": len(ours_plan.sorties),
                "unserved": len(ours_plan.unserved),
            }
        )
        for name in waste:
            spec = models[name]
            plan = solve(_problem(dist, q, drones, spec["c"]), time_limit_s=TIME_LIMIT_S, seed=0)
            served = {i for s in plan.sorties for i in s.stops}
            ev = evaluate(ours_data, plan.sorties, served=served)
            flown_e, flown_ok = _energy_at_speeds(dist, q, drones, plan.sorties, spec["speed"])
            same = sorted(plan.sorties, key=lambda s: s.stops) == sorted(
                ours_plan.sorties, key=lambda s: s.stops
            )
            waste[name].append(
                {
                    "instance": k,
                    "unserved": len(plan.unserved),
                    "same_plan_as_ours": bool(same),
                    "energy_at_our_speed_j": ev.total_energy_j,
                    "waste_fraction": ev.total_energy_j / ours_e - 1.0,
                    "feasible_in_our_model": ev.feasible,
                    "battery_violations": sum("usable battery" in v for v in ev.violations),
                    "energy_at_its_speed_j": flown_e,
                    "waste_fraction_at_its_speed": flown_e / ours_e - 1.0,
                    "within_limits_at_its_speed": flown_ok,
                }
            )

    def stats(rows: list[dict], key: str) -> dict[str, float]:
        x = np.array([r[key] for r in rows])
        return {"mean": float(x.mean()), "median": float(np.median(x)), "max": float(x.max())}

    summary = {
        name: {
            "waste_fraction": stats(rows, "waste_fraction"),
            "waste_fraction_at_its_speed": stats(rows, "waste_fraction_at_its_speed"),
            "instances_same_plan": sum(r["same_plan_as_ours"] for r in rows),
            "instances_over_battery_in_our_model": sum(
                not r["feasible_in_our_model"] for r in rows
            ),
            "instances_beyond_limits_at_its_speed": sum(
                not r["within_limits_at_its_speed"] for r in rows
            ),
            "instances_with_unserved": sum(r["unserved"] > 0 for r in rows),
        }
        for name, rows in waste.items()
    }
    return {
        "status": "ok",
        "paper_mode": True,
        "fleet": list(FLEET),
        "instances": n_inst,
        "deliveries_per_instance": n_del,
        "area_half_side_m": HALF_SIDE_M,
        "payload_range_kg": list(PAYLOAD_RANGE_KG),
        "seed": SEED,
        "time_limit_s": TIME_LIMIT_S,
        "planning_c_j_per_m_per_kg": {k: v["c"] for k, v in models.items()},
        "flown_speed_mps": {
            k: [None if s is None else float(s) for s in v["speed"]] for k, v in models.items()
        },
        "ours": ours_rows,
        "waste_by_model": waste,
        "summary": summary,
        "elapsed_s": time.perf_counter() - t0,
        "notes": "speed None means the drone flies our V*(m) on every leg",
        "all_ours_optimal": all(r["status"] == "optimal" for r in ours_rows),
        "ours_mean_energy_j": float(np.mean([r["energy_j"] for r in ours_rows])),
        "ours_mean_energy_wh": float(np.mean([r["energy_j"] for r in ours_rows]) / 3600.0),
    }

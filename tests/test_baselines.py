"""The literature baselines (paper Eqs. 36-37) against their defining properties."""

from __future__ import annotations

import math

import numpy as np
import pytest

from energy import flight_state, get_drone, pitch_for_speed, solve_optimum
from energy.baselines import DAndreaModel, DorlingModel
from energy.constants import STANDARD_GRAVITY_MPS2

DRONE = get_drone("alta8")
MASSES_KG = (6.2, 9.0, 12.0, 15.3)
SPEEDS_MPS = np.array([4.0, 8.0, 12.0])


def test_dandrea_epm_per_mass_is_constant_at_fixed_speed() -> None:
    model = DAndreaModel.from_drone(DRONE)
    per_kg = np.array([model.epm_j_per_m(m, SPEEDS_MPS) / m for m in MASSES_KG])
    spread = per_kg.max(axis=0) / per_kg.min(axis=0) - 1
    assert np.all(spread < 1e-9)


def test_dorling_epm_per_mass_to_1_5_is_constant_at_fixed_speed() -> None:
    model = DorlingModel.from_drone(DRONE)
    per = np.array([model.epm_j_per_m(m, SPEEDS_MPS) / m**1.5 for m in MASSES_KG])
    spread = per.max(axis=0) / per.min(axis=0) - 1
    assert np.all(spread < 1e-9)


def test_ours_epm_per_mass_varies_at_fixed_speed() -> None:
    # The contrast the paper draws (Fig. 6): at a fixed speed our EPM/m is not constant.
    per_kg = []
    for m in MASSES_KG:
        state = flight_state(DRONE, m, pitch_for_speed(DRONE, m, SPEEDS_MPS))
        per_kg.append(state.epm_j_per_m / m)
    per_kg = np.array(per_kg)
    spread = per_kg.max(axis=0) / per_kg.min(axis=0) - 1
    assert np.all(spread > 0.01)


def test_dandrea_from_drone_matches_ours_at_reference_mass() -> None:
    model = DAndreaModel.from_drone(DRONE)
    m = DRONE.empty_mass_kg
    state = flight_state(DRONE, m, pitch_for_speed(DRONE, m, SPEEDS_MPS))
    assert np.allclose(model.epm_j_per_m(m, SPEEDS_MPS), state.epm_j_per_m, rtol=1e-3)
    # Its best speed is ours at the reference mass, and the same for every mass.
    v_star = solve_optimum(DRONE).speed_mps(m)
    assert model.optimal_speed_mps(15.3) == pytest.approx(v_star, rel=1e-12)


def test_dorling_power_is_ideal_hover_power() -> None:
    model = DorlingModel.from_drone(DRONE)
    m = 10.0
    thrust_per_rotor = m * STANDARD_GRAVITY_MPS2 / DRONE.rotor_count
    area = math.pi * DRONE.rotor_radius_m**2
    vi = math.sqrt(thrust_per_rotor / (2 * DRONE.air_density_kg_per_m3 * area))
    # Ideal (momentum-theory) hover power through the drone's drivetrain efficiency.
    ideal = DRONE.rotor_count * thrust_per_rotor * vi
    assert model.power_w(m) == pytest.approx(ideal / DRONE.drivetrain_efficiency, rel=1e-12)
    # No interior optimum: EPM strictly falls with speed.
    assert np.all(np.diff(model.epm_j_per_m(m, np.linspace(1, 30, 50))) < 0)


def test_dandrea_constant_form_and_errors() -> None:
    model = DAndreaModel.constant()
    assert model.epm_j_per_m(2.0, 10.0) == pytest.approx(2.0 * STANDARD_GRAVITY_MPS2 / 1.5)
    with pytest.raises(ValueError):
        DAndreaModel.from_drone(DRONE).epm_j_per_m(6.2, 1000.0)
    with pytest.raises(ValueError):
        DorlingModel.from_drone(DRONE).epm_j_per_m(-1.0, 5.0)


def test_the_baseline_is_partitioned_from_the_plans_own_pool():
    # The energy plan's whole budget goes to its solve; the shortest-distance baseline is
    # the distance partition of its candidate sorties, which include the plan's own, so it
    # is never longer than the plan.
    import routing
    from app.schemas.routes import PlanRequest
    from app.services.plan import plan
    from app.services.problem import build_problem
    from tests.routing.solve.test_plan import planar_request

    body = planar_request(20, seed=4, solver={"method": "heuristic", "time_limit_s": 1.0})
    req = PlanRequest.model_validate(body)
    assert routing.keeps_candidates(build_problem(req)[0])
    resp = plan(req)
    b = resp.baselines
    assert "candidate sorties" in b.note
    assert b.shortest_distance_m <= resp.total_distance_m * (1 + 1e-9)
    assert b.saving_vs_shortest_fraction is not None

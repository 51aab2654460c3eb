"""Heuristic plans re-checked by the evaluator; unserved reasons; the request contract."""

from __future__ import annotations

import json
import subprocess
import sys
import time

import numpy as np
import pytest
from pydantic import ValidationError

from app.problems import problem_for_exception
from app.schemas.routes import EXAMPLE_REQUEST, PlanRequest
from app.services.plan import plan
from routing import ProblemData, VehicleType, evaluate, solve


def planar_request(n: int, seed: int = 0, **extra) -> dict:
    rng = np.random.default_rng(seed)
    pts = rng.uniform(-3000, 3000, size=(n, 2))
    body = {
        "depot": {"id": "hub", "x_m": 0.0, "y_m": 0.0},
        "deliveries": [
            {"id": f"p{i}", "x_m": float(x), "y_m": float(y), "payload_kg": float(q)}
            for i, ((x, y), q) in enumerate(zip(pts, rng.uniform(0.3, 3.0, n), strict=True))
        ],
        "fleet": [{"drone": "octo-16", "count": 2}],
        "solver": {"method": "auto", "time_limit_s": 2},
    }
    body.update(extra)
    return body


def test_heuristic_plans_pass_the_independent_check():
    rng = np.random.default_rng(7)
    for _ in range(3):
        n = 25
        pts = rng.uniform(-8000, 8000, size=(n + 1, 2))
        pts[0] = 0
        d = np.sqrt(((pts[:, None] - pts[None]) ** 2).sum(axis=2))
        q = np.r_[0.0, rng.uniform(0.2, 4.0, n)]
        # A small battery so that the range dimension alone does not guarantee feasibility.
        vt = VehicleType("t", 6.9, 10.0, 8.0, 1.6e6)
        data = ProblemData(d, q, (vt,))
        res = solve(data, "heuristic", 1.5)
        served = set(range(1, n + 1)) - {i for i, _ in res.unserved}
        ev = evaluate(data, res.sorties, served=served)
        assert ev.feasible, ev.violations
        assert all(c.energy_j <= vt.usable_energy_j for c in ev.sorties)
        assert res.objective == pytest.approx(ev.objective)
        assert res.lower_bound is not None and res.lower_bound <= res.objective


@pytest.mark.slow
def test_heuristic_matches_exact_on_small_instances():
    rng = np.random.default_rng(11)
    worst = 0.0
    for _ in range(3):
        n = 9
        pts = rng.uniform(-4000, 4000, size=(n + 1, 2))
        pts[0] = 0
        d = np.sqrt(((pts[:, None] - pts[None]) ** 2).sum(axis=2))
        q = np.r_[0.0, rng.uniform(0.2, 3.0, n)]
        data = ProblemData(d, q, (VehicleType("t", 6.9, 10.0, 8.0, 2.88e6),))
        ex = solve(data, "exact", 10)
        he = solve(data, "heuristic", 1.0)
        assert ex.status == "optimal"
        assert he.objective >= ex.objective * (1 - 1e-9)  # nothing beats a proven optimum
        worst = max(worst, he.objective / ex.objective - 1)
    assert worst < 0.02


@pytest.mark.slow
def test_same_input_same_plan(monkeypatch):
    # Plan a tenth of the usual work for the budget, so the deterministic work limit, not the
    # wall clock, ends both searches even on a loaded machine (a factor of about 8 in hand).
    from routing.model.budget import SHARES
    monkeypatch.setitem(SHARES, "search_rounds", 0.1)
    data_body = planar_request(20, seed=3, solver={"method": "heuristic", "time_limit_s": 30})
    a = plan(PlanRequest.model_validate(data_body))
    b = plan(PlanRequest.model_validate(data_body))
    if not all("deterministic work limit" in r.method_reason for r in (a, b)):
        pytest.skip("the wall clock, not the work limit, ended a run (loaded machine)")
    assert [s.stops for s in a.sorties] == [s.stops for s in b.sorties]


def test_time_limit_is_honoured():
    body = planar_request(80, seed=1, solver={"method": "exact", "time_limit_s": 1.5})
    t = time.perf_counter()
    resp = plan(PlanRequest.model_validate(body))
    assert time.perf_counter() - t < 1.5 + 1.0
    assert resp.status in ("optimal", "feasible")
    assert resp.lower_bound_j is not None and resp.lower_bound_j <= resp.total_energy_j


def test_unserved_payload_and_battery_reasons():
    body = planar_request(5, seed=2)
    body["deliveries"][1]["payload_kg"] = 9.5  # octo-16 carries 8 kg
    body["deliveries"][3]["x_m"] = 400_000.0  # far beyond any battery
    resp = plan(PlanRequest.model_validate(body))
    reasons = {u.id: u.reason for u in resp.unserved}
    assert set(reasons) == {"p1", "p3"}
    assert "max_payload_kg" in reasons["p1"]
    assert "battery" in reasons["p3"]
    served = sorted(s for so in resp.sorties for s in so.stops)
    assert served == ["p0", "p2", "p4"]
    # The status rule: any unserved delivery makes the plan infeasible (CLI exit 3).
    assert resp.status == "infeasible"


def test_all_unserved_is_infeasible_and_cli_exits_3(tmp_path):
    body = planar_request(2, seed=2)
    for d in body["deliveries"]:
        d["payload_kg"] = 50.0
    resp = plan(PlanRequest.model_validate(body))
    assert resp.status == "infeasible" and len(resp.unserved) == 2
    path = tmp_path / "req.json"
    path.write_text(json.dumps(body))
    run = subprocess.run(
        [sys.executable, "-m", "app.cli.main", "plan", str(path)], capture_output=True, text=True
    )
    assert run.returncode == 3, run.stderr


def test_cli_plan_writes_png(tmp_path):
    path = tmp_path / "req.json"
    path.write_text(json.dumps(EXAMPLE_REQUEST))
    png = tmp_path / "plan.png"
    run = subprocess.run(
        [sys.executable, "-m", "app.cli.main", "plan", str(path), "--png", str(png)],
        capture_output=True,
        text=True,
    )
    assert run.returncode == 0, run.stderr
    out = json.loads(run.stdout)
    assert out["sorties"][0]["legs"][0]["from"] == "hub"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_sortie_limit_leaves_deliveries_unserved():
    body = planar_request(6, seed=4, max_sorties_per_drone=1)
    body["fleet"] = [{"drone": "m100", "count": 1}]  # 1 kg payload, one sortie
    for d in body["deliveries"]:
        d["payload_kg"] = 0.6  # two never fit together
    resp = plan(PlanRequest.model_validate(body))
    assert len(resp.sorties) == 1
    assert len(resp.unserved) == 5
    assert resp.status == "infeasible"


@pytest.mark.parametrize(
    ("mutate", "loc"),
    [
        (lambda b: b["deliveries"].append(dict(b["deliveries"][0])), ["deliveries", 5, "id"]),
        (lambda b: b.update(distance_matrix_m=[[0, 1], [1, 0]]), ["distance_matrix_m"]),
        (
            lambda b: b.update(distance_matrix_m=[[0.0] * 6] * 5 + [[0.0] * 5]),
            ["distance_matrix_m", 5],
        ),
        (lambda b: b["fleet"][0].update(drone="nope"), ["fleet", 0, "drone"]),
        (lambda b: b["deliveries"][2].pop("x_m"), ["deliveries", 2]),
        (lambda b: b["deliveries"][2].update(x_m=None, y_m=None), ["deliveries", 2]),
        (lambda b: b["deliveries"][0].update(payload_kg=-1), ["deliveries", 0, "payload_kg"]),
        (lambda b: b["deliveries"][0].update(payload_kg=float("nan")), ["deliveries", 0]),
        (lambda b: b["solver"].update(time_limit_s=0), ["solver", "time_limit_s"]),
        (lambda b: b["fleet"][0].update(count=0), ["fleet", 0, "count"]),
        (lambda b: b.update(fleet=[]), ["fleet"]),
    ],
)
def test_bad_input_names_the_field(mutate, loc):
    body = planar_request(5)
    mutate(body)
    with pytest.raises(ValidationError) as info:
        PlanRequest.model_validate(body)
    problem = problem_for_exception(info.value)
    assert problem is not None and problem["status"] == 422
    got = problem["errors"][0]["loc"]
    assert got[: len(loc)] == loc


def test_distance_matrix_request_and_baselines():
    n = 6
    rng = np.random.default_rng(5)
    pts = rng.uniform(-3000, 3000, size=(n + 1, 2))
    pts[0] = 0
    d = np.sqrt(((pts[:, None] - pts[None]) ** 2).sum(axis=2))
    body = {
        "depot": {"id": "hub"},
        "deliveries": [{"id": f"p{i}", "payload_kg": 1.5} for i in range(n)],
        "fleet": [{"drone": "octo-16"}],
        "distance_matrix_m": d.tolist(),
        "solver": {"method": "exact", "time_limit_s": 5},
    }
    resp = plan(PlanRequest.model_validate(body))
    assert resp.status == "optimal"
    b = resp.baselines
    # The shortest-distance plan cannot use less energy than the energy optimum.
    assert b.shortest_distance_energy_j >= resp.total_energy_j * (1 - 1e-9)
    assert b.shortest_distance_m <= resp.total_distance_m * (1 + 1e-9)
    assert b.fixed_speed_energy_j is not None and b.fixed_speed_energy_j > 0
    assert b.fixed_speed_mps is not None and b.fixed_speed_mps > 0
    # Every leg is flown at V*(m), the energy core's optimum for the mass on board.
    from energy import get_drone, optimum_at_mass

    drone = get_drone("octo-16")
    for s in resp.sorties:
        for leg in s.legs:
            want = optimum_at_mass(drone, leg.mass_kg).speed_mps
            assert leg.speed_mps == pytest.approx(want, rel=1e-6)

"""``bench/peers.py --only hubs``: peer-E with start and end depots gives a plan the
several-depot evaluator accepts (every delivery once, each sortie from its own hub), and
the bench prints one JSON line {"name", "value", "unit", ...} per size and limit."""

from __future__ import annotations

import json

import pytest

from routing.multi_depot import evaluate_hubs

# As bench/anytime.py imports it: bench/ itself must never be on sys.path, where its
# http.py would shadow the standard library's http for every process started later
# (Dask's spawned workers failed on "No module named 'http.client'").
peers = pytest.importorskip("bench.peers")
pytest.importorskip("pyvrp")


def test_peer_e_over_hubs_is_a_checked_plan_from_every_hub() -> None:
    hubs = peers.hubs_instance(18, seed=2)
    plan, facts = peers.peer_e_hubs_plan(hubs, 0.5, seed=0)
    ev = evaluate_hubs(hubs, plan)
    assert ev.violations == ()
    assert {i for s in plan for i in s.stops} == set(range(1, 19))
    assert facts["peer_feasible_pyvrp"]
    # Each hub's own types fly from it: no route is flown from a hub its type is not at.
    assert {hubs.home[s.vehicle_type] for s in plan} == {0, 1, 2}


def test_the_hubs_bench_prints_json_lines(capsys) -> None:
    peers.bench_hubs([12], [0.5])
    lines = [json.loads(x) for x in capsys.readouterr().out.splitlines()]
    assert [x["name"] for x in lines] == ["hubs_12_0.5s_ratio_to_peer_e"]
    row = lines[0]
    assert row["unit"] == "ratio" and 0.0 < row["value"] < 2.0
    assert row["comparable"] and row["droneroute_feasible"] and row["peer_e_feasible"]

"""The decomposed (sector) bound: valid for any duals, per sector too; the blend."""

from __future__ import annotations

import importlib
import math
import time

import numpy as np
import pytest

from routing import ProblemData, VehicleType, solve
from routing.bounds import sector as sector_bound
from routing.bounds.capacity import capacity_bound
from routing.bounds.colgen import pricing_tables
from routing.model.budget import SHARES
from routing.search import decompose
from routing.search.decompose import sectors
from routing.search.pool import SortiePool
from tests.routing import factories


def instance(n: int, seed: int, side_m: float = 4000.0):
    return factories.instance(n, seed, 1.5e6, side_m=side_m)

solve_module = importlib.import_module("routing.untimed")


@pytest.mark.parametrize("seed", [1, 2, 3])
@pytest.mark.slow
def test_lagrangian_bound_is_valid_for_any_duals(seed):
    data = instance(12, seed)
    opt = solve(data, "exact", 60.0)
    assert opt.status == "optimal"
    tables = pricing_tables(data, 400)
    rng = np.random.default_rng(seed)
    lin = tables[0][0]
    for scale in (0.5, 1.0, 2.0, 4.0):
        pi = scale * rng.uniform(0.5, 1.5, 12) * lin.cost_fixed[0, 1:]
        for groups in (None, sectors(data, size=4)):
            value, _ = sector_bound.lagrangian(data, tables, 400, pi, 1, groups)
            assert math.isfinite(value)
            assert value <= opt.objective * (1 + 1e-9)


def sector_columns(data: ProblemData, parts: list[list[int]]):
    """Each sector's solos and pairs (whole-problem numbering), as a search pool gives."""
    out = []
    for part in parts:
        pool = SortiePool(data)
        pool.add_many([(i,) for i in part])
        pool.add_many([(i, j) for i in part for j in part if i < j])
        out.append(pool.columns())
    return out


@pytest.mark.slow
def test_blended_sector_bound_stays_below_the_proven_optimum(monkeypatch):
    monkeypatch.setattr(sector_bound, "SEAM_SIDE", 4)
    data = instance(14, 4)
    opt = solve(data, "exact", 60.0)
    assert opt.status == "optimal"
    parts = sectors(data, size=7)
    assert len(parts) == 2
    bound = sector_bound.SectorBound(data, grid=200)
    for k, cols in enumerate(sector_columns(data, parts)):
        bound.add(k, parts, cols)
    bound.compute(time.perf_counter() + 30.0)
    got = bound.result()
    assert got is not None and got.sub_problems == 4
    assert 0 < got.bound <= opt.objective * (1 + 1e-9)


def test_blended_sector_bound_beats_the_capacity_bound(monkeypatch):
    monkeypatch.setattr(sector_bound, "SEAM_SIDE", 10)
    data = instance(90, 5, side_m=8000.0)
    parts = sectors(data, size=30)
    bound = sector_bound.SectorBound(data)
    for k, cols in enumerate(sector_columns(data, parts)):
        bound.add(k, parts, cols)
    bound.compute(time.perf_counter() + 60.0)
    got = bound.result()
    assert got is not None and got.converged == got.sub_problems == 6
    assert got.bound > capacity_bound(data)


def test_no_bound_with_sortie_limits():
    data = instance(10, 6)
    limited = ProblemData(data.distance_m, data.payloads_kg,
                          (VehicleType("t", 7.0, 10.0, 5.0, 1.5e6, count=1,
                                       max_sorties=20),))
    assert not sector_bound.bound_applies(limited)
    assert not sector_bound.fits(limited, 1e6)
    # 5,000 deliveries do not fit two minutes: they keep the capacity bound.
    assert sector_bound.estimate_bound_s(5000) > SHARES["sector_bound_max"] * 120.0


@pytest.mark.slow
def test_decomposed_solve_reports_the_sector_bound(monkeypatch):
    monkeypatch.setattr(solve_module, "DECOMPOSE_MIN", 40)
    monkeypatch.setattr(decompose, "SECTOR_SIZE", 30)
    monkeypatch.setattr(sector_bound, "SEAM_SIDE", 10)
    monkeypatch.setitem(SHARES, "sector_bound_max", 1.0)
    data = instance(60, 7, side_m=8000.0)
    r = solve(data, "heuristic", 12.0)
    assert not r.unserved
    assert r.bound_kind == sector_bound.KIND
    assert r.lower_bound is not None and r.lower_bound <= r.objective
    assert r.lower_bound > capacity_bound(data)

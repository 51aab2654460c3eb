"""The timed bounds of ``routing.time.tighten`` (timed sortie costs, priced lazily) and of
``routing.time.bound``'s seeded sector bound: never above a brute-force or labelling
optimum, never above a plan found with ten times the limit, and at least the untimed LP.
"""

from __future__ import annotations

import time

import pytest

from routing.bounds.capacity import capacity_bound
from routing.time import bound as timed_bounds
from routing.time import tighten
from routing.time.bound import seeded_sector_bound, timed_bound, untimed
from routing.time.schedule import build_schedule
from routing.time.timed import exact_timed, solve_timed
from tests.routing.time.test_timed_exact import Brute, instance, vehicle

REL = 1e-9


def _bound(data, deadline_s: float = 30.0):
    n = data.num_deliveries
    keep = list(range(1, n + 1))
    return tighten.timed_partition_bound(data, untimed(data).subset([0, *keep]), keep,
                                         time.perf_counter() + deadline_s)


@pytest.mark.parametrize("seed", range(4))
def test_timed_partition_bound_below_brute_force(seed):
    types = [vehicle("octo-16", 4.0, 2, swap_s=300.0, shift_s=2400.0)]
    data = instance(5, seed, types, windows=4)
    served, optimum = Brute(data).best(data)
    if len(served) < data.num_deliveries:
        pytest.skip("not every delivery fits this seed's fleet day")
    got = _bound(data)
    assert got is not None and got.converged
    assert 0 < got.bound <= optimum * (1 + REL)


@pytest.mark.parametrize("seed", range(2))
def test_timed_partition_bound_below_labelling_at_seven(seed):
    """Seven deliveries in a small square, all windowed: the exact labelling's optimum."""
    types = [vehicle("octo-16", 4.0, 2, swap_s=120.0, shift_s=4000.0)]
    data = instance(7, seed, types, windows=7, side_m=2000.0)
    sorties, drones = exact_timed(data, list(range(1, 8)))
    best = build_schedule(data, sorties, drones)
    if best.unserved:
        pytest.skip("not every delivery fits this seed's fleet day")
    got = _bound(data)
    assert got is not None and got.converged
    assert got.bound <= best.energy_j * (1 + REL)


def test_timed_costs_raise_the_bound_above_the_untimed_lp(monkeypatch):
    """Every set at its untimed cost (no pricing in time) is the untimed LP; windows that
    force hovering or split sorties can only raise it, and here they do."""
    types = [vehicle("octo-16", 4.0, 2, swap_s=120.0)]
    data = instance(9, 3, types, windows=9, side_m=2000.0)
    timed = _bound(data)
    monkeypatch.setattr(tighten, "PRICE_PER_ROUND", 0)
    plain = _bound(data, 2.0)
    assert timed is not None and plain is not None
    assert timed.priced > 0 and plain.priced == 0
    assert timed.bound >= plain.bound * (1 - REL)
    assert timed.bound > plain.bound * (1 + 1e-6)


@pytest.mark.parametrize("seed", range(2))
def test_timed_plan_reports_the_timed_bound(seed):
    types = [vehicle("octo-16", 4.0, 2, swap_s=120.0, shift_s=4000.0)]
    data = instance(7, seed, types, windows=7, side_m=2000.0)
    res = solve_timed(data, "heuristic", 3.0)
    assert res.lower_bound is not None and 0 < res.lower_bound <= res.objective * (1 + REL)
    if not res.unserved:
        assert res.bound_kind.startswith(tighten.KIND)


@pytest.mark.parametrize("seed", range(2))
def test_seeded_sector_bound_below_labelling(seed):
    """The sector bound from a few sets, on sectors of three deliveries (seams and the
    whole-problem pricing all used), is below the timed optimum (windows relaxed)."""
    types = [vehicle("octo-16", 4.0, 2, swap_s=120.0)]
    data = instance(7, seed, types, windows=4, side_m=3000.0)
    sorties, drones = exact_timed(data, list(range(1, 8)))
    best = build_schedule(data, sorties, drones)
    keep = list(range(1, 8))
    sub = untimed(data).subset([0, *keep])
    seeds = [s.stops for s in sorties]
    # Sectors of three: duals blended across seams, a valid bound however weak (it may be
    # negative: timed_bound keeps the capacity bound then).
    cut = seeded_sector_bound(sub, keep, seeds, time.perf_counter() + 30.0, size=3)
    assert cut is not None and cut <= best.energy_j * (1 + REL)
    # One sector: the whole problem's column generation, a useful bound.
    whole = seeded_sector_bound(sub, keep, seeds, time.perf_counter() + 30.0)
    assert whole is not None and 0 < whole <= best.energy_j * (1 + REL)


def test_sector_bound_runs_only_where_it_fits(monkeypatch):
    types = [vehicle("octo-16", 4.0, 6, swap_s=120.0)]
    data = instance(40, 0, types, windows=20, side_m=4000.0)
    assert not timed_bounds.sector_applies(data, 40, 30.0)  # below CG_MAX: not this bound
    assert timed_bounds.sector_applies(data, 1000, 1e4)
    assert not timed_bounds.sector_applies(data, 1000, 1.0)
    assert timed_bounds.reserve_s(data, 1000, 1.0) == 0.0  # capacity bound only: instant
    assert timed_bounds.reserve_s(data, 1000, 1e4) > 0
    # Through timed_bound, with the size thresholds lowered so 40 deliveries take it.
    monkeypatch.setattr(timed_bounds, "CG_MAX", 10)
    monkeypatch.setattr(timed_bounds, "UNTIMED_SOLVE_MAX", 10)
    res = solve_timed(data, "heuristic", 2.0)
    flown = sorted(i for s in res.sorties for i in s.stops)
    value, kind = timed_bound(data, flown, time.perf_counter() + 30.0,
                              [s.stops for s in res.sorties], limit_s=1e4)
    sub = untimed(data).subset([0, *flown])
    assert capacity_bound(sub) * (1 - REL) <= value <= res.objective * (1 + REL)
    assert kind.startswith(timed_bounds.PREFIX)


@pytest.mark.slow
def test_timed_bound_below_a_plan_with_ten_times_the_limit():
    """30 windowed deliveries: the bound of a 3 s plan is below the plan of 30 s."""
    types = [vehicle("octo-16", 4.0, 3, swap_s=120.0, shift_s=6000.0)]
    data = instance(30, 5, types, windows=30, side_m=2000.0)
    short = solve_timed(data, "heuristic", 3.0)
    long = solve_timed(data, "heuristic", 30.0)
    assert short.lower_bound is not None
    if not short.unserved and not long.unserved:
        assert short.lower_bound <= long.objective * (1 + REL)
        assert long.lower_bound <= long.objective * (1 + REL)


@pytest.mark.parametrize("seed", range(2))
def test_timed_partition_bound_cut_short_is_still_valid(seed, monkeypatch):
    """Few sets priced a round and a master started from few sets: the Lagrangian of an
    early round is below the optimum too (valid for any duals)."""
    monkeypatch.setattr(tighten, "PRICE_PER_ROUND", 1)
    monkeypatch.setattr(tighten, "MASTER_START", 1)
    monkeypatch.setattr(tighten, "ENTER_PER_ROUND", 1)
    types = [vehicle("octo-16", 4.0, 2, swap_s=300.0, shift_s=2400.0)]
    data = instance(5, seed, types, windows=4)
    served, optimum = Brute(data).best(data)
    if len(served) < data.num_deliveries:
        pytest.skip("not every delivery fits this seed's fleet day")
    keep = list(range(1, 6))
    sub = untimed(data).subset([0, *keep])
    values = []
    real = tighten._Lazy.round

    def watched(self, deadline):
        got = real(self, deadline)
        if got is not None:
            values.append(got[0])
        return got

    monkeypatch.setattr(tighten._Lazy, "round", watched)
    tighten.timed_partition_bound(data, sub, keep, time.perf_counter() + 30.0)
    assert len(values) > 1
    assert all(v <= optimum * (1 + REL) for v in values)

"""Exact with long sorties: the battery-closed enumeration against the full one, and proofs.

The enumeration of ``routing.exact.columns`` extends only battery-feasible sets when dropping a
delivery never raises a sortie's least energy (paper mode, metric distances). These tests
check that it yields exactly the columns of the enumeration over every payload-feasible
set, that it is not used where the premise fails, and that it proves instances the full
enumeration cannot.
"""

from __future__ import annotations

import math
import time

import numpy as np
import pytest

from routing import ProblemData, VehicleType, evaluate, solve
from routing.exact import columns as exact
from routing.exact import pricing as exact_pricing
from routing.exact.partition import partition_pool


def _instance(seed: int, n: int, q=(0.2, 1.0), side_m: float = 10_000.0):
    rng = np.random.default_rng(seed)
    pts = rng.uniform(0.0, side_m, size=(n + 1, 2))
    pts[0] = side_m / 2
    d = np.sqrt(((pts[:, None] - pts[None]) ** 2).sum(axis=2))
    return d, np.concatenate([[0.0], rng.uniform(q[0], q[1], n)])


def _columns(data: ProblemData, closed: bool, monkeypatch) -> dict:
    with monkeypatch.context() as m:
        m.setattr(exact, "battery_closed", lambda _data: closed)
        cols = exact.enumerate_columns(data, math.inf)
    return {
        (int(t), int(mk)): (float(c), o)
        for t, mk, c, o in zip(cols.types, cols.masks, cols.costs, cols.orders, strict=True)
    }


@pytest.mark.parametrize(
    ("seed", "objective", "two_types"),
    [(0, "energy", False), (1, "energy", True), (2, "distance", False), (3, "distance", True)],
)
def test_battery_closed_enumeration_gives_the_full_columns(seed, objective, two_types, monkeypatch):
    d, q = _instance(seed, 12)
    types = [VehicleType("big", 9.9, 10.0, 5.0, 6e5)]
    if two_types:
        types.append(VehicleType("small", 7.0, 4.0, 2.0, 2.5e5))
    data = ProblemData(d, q, tuple(types), objective=objective)
    assert exact.battery_closed(data)
    full = _columns(data, False, monkeypatch)
    closed = _columns(data, True, monkeypatch)
    # The battery binds: most payload-feasible sets are not columns, so the test means it.
    assert 0 < len(full) < 2**12 / 4
    assert closed.keys() == full.keys()
    for k, (c, order) in full.items():
        assert closed[k][0] == pytest.approx(c, rel=1e-9)
        assert sorted(closed[k][1]) == sorted(order)


def test_non_metric_distances_use_the_full_enumeration(monkeypatch):
    """A detour shorter than the direct leg breaks the premise: no set may be skipped.

    Delivery 2 is far on the way out (0 → 2) but near over 1 (0 → 1 → 2 → 0), so {1, 2}
    fits the battery while {2} alone does not.
    """
    d = np.array([[0.0, 1000.0, 9000.0], [1000.0, 0.0, 1000.0], [1000.0, 1000.0, 0.0]])
    q = np.array([0.0, 0.5, 0.5])
    vt = VehicleType("t", 6.9, 10.0, 3.0, 3e5)
    data = ProblemData(d, q, (vt,))
    assert not exact.battery_closed(data)
    assert (0, 0b11) in _columns(data, False, monkeypatch)
    assert (0, 0b10) not in _columns(data, False, monkeypatch)
    # Where the premise held, {1, 2} would be skipped with {2}: the check matters.
    assert (0, 0b11) not in _columns(data, True, monkeypatch)
    cols = exact.enumerate_columns(data, math.inf)
    energy = 6.9 * ((10.0 + 1.0) * 1000.0 + 10.5 * 1000.0 + 10.0 * 1000.0)
    k = int(np.flatnonzero(cols.masks == 0b11)[0])
    assert cols.costs[k] == pytest.approx(energy, rel=1e-9)
    assert cols.orders[k] == (1, 2)


def _issue11_long(n: int) -> ProblemData:
    """``bench/peers.py``'s energy instance with long sorties (payloads 0.2-1 kg, Q 5 kg)."""
    from energy import get_drone, solve_optimum

    c = solve_optimum(get_drone("octo-16")).c_j_per_m_per_kg
    d, q = _instance(1, n)
    return ProblemData(d, q, (VehicleType("octo-16 Q5", c, 10.0, 5.0, 1.6e6),))


@pytest.mark.slow
def test_25_long_sorties_are_proven_optimal():
    data = _issue11_long(25)
    levels, _ = exact.payload_levels(data.payloads_kg[1:], 5.0, math.inf, 1 << 25)
    # Far more payload-feasible sets than the full enumeration may price.
    assert sum(level.size for level in levels) > exact.MAX_COLUMNS
    res = solve(data, "exact", 60.0)
    assert res.status == "optimal"
    assert res.lower_bound == pytest.approx(res.objective, rel=1e-9)
    ev = evaluate(data, res.sorties)
    assert ev.feasible and ev.objective == pytest.approx(res.objective, rel=1e-9)
    heur = solve(data, "heuristic", 2.0)
    assert heur.objective >= res.objective * (1 - 1e-9)


@pytest.mark.slow
def test_auto_proves_25_long_sorties_within_a_short_budget():
    data = _issue11_long(25)
    t0 = time.perf_counter()
    res = solve(data, "auto", 10.0)
    assert time.perf_counter() - t0 < 10.0 + 2.0
    assert res.method == "exact" and res.status == "optimal"


def _long_columns(seed: int, n: int):
    d, q = _instance(seed, n)
    data = ProblemData(d, q, (VehicleType("big", 9.9, 10.0, 5.0, 1.6e6),))
    cols = exact.enumerate_columns(data, math.inf)
    dp = exact.partition_dp(data, cols, math.inf)
    assert dp is not None and dp.proven
    chosen = []
    for s in dp.sorties:
        mask = sum(1 << (i - 1) for i in s.stops)
        chosen.append(int(np.flatnonzero(cols.masks == mask)[0]))
    return data, cols, dp.objective, chosen


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_lagrangian_bound_and_fixing_hold_for_any_duals(seed):
    """For any π the bound is below the optimum and fixing at UB = optimum keeps its columns."""
    data, cols, opt, chosen = _long_columns(seed, 12)
    rng = np.random.default_rng(seed)
    scale = opt / data.num_deliveries
    for _ in range(20):
        pi = rng.normal(scale, scale, data.num_deliveries)
        bound, rc = exact_pricing.lagrangian_bound(cols, pi, data.num_deliveries)
        assert bound <= opt * (1 + 1e-12)
        mask = int(cols.masks[chosen[0]])
        own = sum(pi[i] for i in range(data.num_deliveries) if mask >> i & 1)
        assert rc[chosen[0]] == pytest.approx(cols.costs[chosen[0]] - own, rel=1e-9, abs=1e-6)
        kept = set(exact_pricing.fixed_columns(cols, pi, data.num_deliveries, opt).tolist())
        assert set(chosen) <= kept


@pytest.mark.parametrize("seed", [0, 1, 2, 3, 4, 5])
@pytest.mark.slow
def test_price_and_fix_proves_the_subset_dp_optimum(seed):
    data, cols, opt, _ = _long_columns(seed, 12)
    out = exact_pricing.price_and_fix(data, cols, time.perf_counter() + 30.0)
    assert out is not None and out.proven
    assert out.objective == pytest.approx(opt, rel=1e-9)
    assert out.lower_bound == pytest.approx(opt, rel=1e-9)
    assert evaluate(data, out.sorties).objective == pytest.approx(opt, rel=1e-9)


@pytest.mark.slow
def test_many_columns_are_proven_by_pricing_and_fixing():
    """30 long sorties: more columns than one MILP takes; same optimum as that MILP."""
    data = _issue11_long(30)
    cols = exact.enumerate_columns(data, math.inf)
    assert cols.masks.size > exact_pricing.MIN_COLUMNS
    res = solve(data, "exact", 60.0)
    assert res.status == "optimal" and "reduced-cost fixing" in res.method_reason
    columns = list(zip(cols.types.tolist(), cols.orders, cols.costs.tolist(), strict=True))
    _, full = partition_pool(data, columns, 60.0)
    assert full is not None and full.optimal
    assert res.objective == pytest.approx(full.objective, rel=1e-9)


@pytest.mark.slow
def test_non_binding_battery_many_columns_match_the_subset_dp():
    """18 deliveries, battery ample: ~10^5 columns, read lazily; the proof equals the DP's."""
    d, q = _instance(7, 18, side_m=4000.0)
    data = ProblemData(d, q, (VehicleType("big", 9.9, 10.0, 5.0, 1e9),))
    cols = exact.enumerate_columns(data, math.inf, exact.max_sets_priced(18))
    assert cols.masks.size > exact.MAX_COLUMNS // 8
    dp = exact.partition_dp(data, cols, math.inf)
    out = exact_pricing.price_and_fix(data, cols, time.perf_counter() + 60.0)
    assert dp is not None and out is not None and out.proven
    assert out.objective == pytest.approx(dp.objective, rel=1e-9)
    ev = evaluate(data, out.sorties)
    assert ev.feasible and ev.objective == pytest.approx(dp.objective, rel=1e-9)


def test_lazy_orders_read_like_a_tuple():
    d, q = _instance(5, 10)
    data = ProblemData(d, q, (VehicleType("big", 9.9, 10.0, 5.0, 8e5),))
    cols = exact.enumerate_columns(data, math.inf)
    every = list(cols.orders)
    assert len(every) == len(cols.orders) == cols.masks.size > 10
    assert [cols.orders[k] for k in range(len(every))] == every
    assert cols.orders[-1] == every[-1] and cols.orders[2:5] == every[2:5]
    for mask, order in zip(cols.masks, every, strict=True):
        assert int(mask) == sum(1 << (i - 1) for i in order)
    with pytest.raises(IndexError):
        cols.orders[len(every)]


def test_set_cap_and_pace_stop_before_the_work():
    d, q = _instance(6, 20)
    data = ProblemData(d, q, (VehicleType("big", 9.9, 10.0, 5.0, 1e9),))
    with pytest.raises(exact.TooLarge):
        exact.enumerate_columns(data, math.inf, max_sets=5_000)
    pace = exact._Pace(time.perf_counter() + 1000.0)
    pace.check(10**9)  # no rate yet: no prediction
    pace.rate_s = 1e-6
    pace.check(10**8)  # 100 s predicted, 1000 s left
    with pytest.raises(TimeoutError):
        pace.check(10**10)


def test_orders_taken_together_are_the_orders_read_one_by_one() -> None:
    # A small exact plan reads a thousand columns' orders for its baseline: ``take`` walks
    # each block once; any index order, repeats included, gives what indexing gives.
    d, q = _instance(3, 9)
    vt = VehicleType("t", 7.0, 10.0, 4.0, 1e9, count=2)
    cols = exact.enumerate_columns(ProblemData(d, q, (vt,)), math.inf)
    n = len(cols.orders)
    assert n > 50
    picks = np.random.default_rng(0).permutation(n)[:200]
    picks = np.concatenate([picks, picks[:5], [n - 1, 0]])
    assert cols.orders.take(picks) == [cols.orders[int(c)] for c in picks]
    assert cols.orders.take([]) == []
    with pytest.raises(IndexError):
        cols.orders.take([n])


@pytest.mark.parametrize("seed", range(3))
def test_the_subset_dp_is_the_milp_optimum(seed: int) -> None:
    # The compiled DP against HiGHS over the same columns: the same least cost.
    d, q = _instance(seed, 8)
    vt = VehicleType("t", 7.0, 10.0, 3.0, 1e9, count=2)
    data = ProblemData(d, q, (vt,))
    cols = exact.enumerate_columns(data, math.inf)
    dp = exact.partition_dp(data, cols, math.inf)
    columns = [(int(t), tuple(o), float(c))
               for t, o, c in zip(cols.types, cols.orders, cols.costs, strict=True)]
    _, milp = partition_pool(data, columns, 5.0)
    assert dp is not None and milp is not None and milp.optimal
    assert dp.objective == pytest.approx(milp.objective, rel=1e-9)
    assert sorted(i for s in dp.sorties for i in s.stops) == list(range(1, 9))
    assert sum(c for t, o, c in columns for s in dp.sorties
               if (t, o) == (s.vehicle_type, s.stops)) == pytest.approx(dp.objective)


@pytest.mark.parametrize("seed", range(4))
def test_compiled_and_numpy_subset_dps_agree_ties_included(seed: int) -> None:
    # A process that has not loaded numba runs the numpy DP; both must give the same
    # values and the same choices, also where many partitions tie (integer costs).
    rng = np.random.default_rng(seed)
    n = 9
    full = (1 << n) - 1
    masks = np.unique(rng.integers(1, full + 1, 300)).astype(np.int64)
    masks = np.concatenate([1 << np.arange(n, dtype=np.int64), masks])
    masks = np.unique(masks)
    costs = rng.integers(1, 4, masks.size).astype(float)
    ids = np.arange(masks.size, dtype=np.int64)
    low = np.floor(np.log2((masks & -masks).astype(np.float64))).astype(np.int64)
    order = np.argsort(low, kind="stable")
    starts = np.searchsorted(low[order], np.arange(n + 1)).astype(np.int64)
    out = []
    for kernel in (exact._subset_dp, exact._subset_dp_numpy):
        f, choice = np.full(full + 1, np.inf), np.full(full + 1, -1, dtype=np.int64)
        f[0] = 0.0
        for first in range(0, full, 100):  # in chunks, as partition_dp runs it
            kernel(first, min(first + 100, full), full, starts, masks[order], costs[order],
                   ids[order], f, choice)
        out.append((f, choice))
    np.testing.assert_array_equal(out[0][0], out[1][0])
    np.testing.assert_array_equal(out[0][1], out[1][1])

"""The sectors' seams (routing.search.decompose) build their whole-problem pool only when
it fits before the deadline: off paper mode it linearises every arc (about 30 s at 5,000
deliveries), so a plan whose wedges used the budget answers with the wedges' plans."""

from __future__ import annotations

import time

import pytest

import routing.search.decompose as decompose
import routing.search.pool as pool_mod
from energy import get_drone
from routing import evaluate
from tests.routing.factories import problem, scatter

# A cap only, far enough that the clock never cuts a wedge: its work limits end it.
FAR_S = 600.0
# The wedges' work is sized for this many seconds of an unloaded core.
WORK_S = 0.5


@pytest.fixture(scope="module")
def data():
    xy, q = scatter(30, 5, 3000.0)
    return problem(xy, q, get_drone("octo-16"))  # avionics: off paper mode


def _solve(data, monkeypatch, per_delivery2: float):
    """solve_by_sectors with ``per_delivery2`` as the seams' pool estimate; (outcome,
    whole-problem pools built)."""
    built = []
    orig = pool_mod.SortiePool.__init__

    def counting(self, d, *a, **k):
        if d is data:  # the wedges' pools are of their sub-problems
            built.append(1)
        orig(self, d, *a, **k)

    monkeypatch.setattr(pool_mod.SortiePool, "__init__", counting)
    monkeypatch.setattr(decompose, "SEAM_POOL_S_PER_DELIVERY2", per_delivery2)
    out = decompose.solve_by_sectors(data, time.perf_counter() + FAR_S, WORK_S, seed=0,
                                     deterministic=True)
    return out, len(built)


def test_seams_skipped_when_their_pool_would_overrun_the_deadline(data, monkeypatch) -> None:
    assert decompose.seam_pool_s(data) > 0.0
    out, built = _solve(data, monkeypatch, 1.0)  # 900 s estimated: past the deadline
    assert built == 0
    assert out.stop_reason == "time limit"
    ev = evaluate(data, out.sorties)
    assert ev.feasible
    assert sorted(i for s in out.sorties for i in s.stops) == list(range(1, 31))


def test_seams_run_when_their_pool_fits(data, monkeypatch) -> None:
    out, built = _solve(data, monkeypatch, 0.0)
    assert built == 1
    assert evaluate(data, out.sorties).feasible

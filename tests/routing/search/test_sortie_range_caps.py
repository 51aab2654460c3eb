"""Sortie range caps come from the cost model in every mode (paper, climbs, avionics, wind).

PyVRP's ``max_distance`` and the short-sortie enumeration's radial filter used C·M from the
vehicle type, valid only in paper mode; they now use ``data.cost``'s lower bounds on a
sortie's energy, which are C·M and E/(C·M) exactly in paper mode.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from routing.search.neighbourhood import enumerate_all, radial_bound_rates
from routing.search.pyvrp_search import PyVRPSearch
from tests.routing.factories import MODES, paper_drone, problem, scatter


def test_paper_mode_caps_are_the_paper_formula():
    xy, q = scatter(8, 3, 4000.0)
    data = problem(xy, q, paper_drone())
    vt = data.vehicle_types[0]
    assert data.cost.is_linear
    cm = vt.c_j_per_m_per_kg * vt.empty_mass_kg
    assert data.cost.least_energy_per_m(0) == pytest.approx(cm, rel=1e-12)
    assert data.cost.range_m(0) == pytest.approx(vt.usable_energy_j / cm, rel=1e-12)
    rates = radial_bound_rates(data)
    assert rates[0] == pytest.approx(cm / vt.usable_energy_j, rel=1e-12)
    assert rates[1] == pytest.approx(vt.c_j_per_m_per_kg / vt.usable_energy_j, rel=1e-12)
    search = PyVRPSearch(data)
    reach = vt.usable_energy_j / cm * search.dist_scale
    assert abs(search.model.vehicle_type(0).max_distance - reach) <= 1.0


@pytest.mark.parametrize("mode", sorted(MODES))
def test_least_energy_per_metre_bounds_every_leg(mode):
    make, conditions = MODES[mode]
    xy, q = scatter(8, 5, 4000.0)
    data = problem(xy, q, make(), conditions)
    cost = data.cost
    assert not cost.is_linear
    bound = cost.least_energy_per_m(0)
    assert math.isfinite(bound) and bound > 0
    i, j = np.nonzero(data.distance_m > 0)
    for load in np.linspace(0.0, data.vehicle_types[0].max_payload_kg, 7):
        per_m = cost.leg_energy_j(0, i, j, load) / data.distance_m[i, j]
        assert np.all(per_m >= bound * (1 - 1e-12))
    # A sortie's energy is at least take-off, landing and its length times the bound.
    for stops in ([1], [2, 3], [4, 5, 6]):
        length = sum(data.distance_m[a, b] for a, b in itertools.pairwise([0, *stops, 0]))
        low = cost.fixed_sortie_energy_j(0) + bound * length
        assert cost.sortie_energy_j(0, stops) >= low * (1 - 1e-9)


@pytest.mark.parametrize("mode", ["climb", "avionics+climb"])
def test_climb_caps_are_tighter_and_drop_a_sortie_over_the_battery(mode):
    make, conditions = MODES[mode]
    xy, q = scatter(5, 7, 2000.0)
    data = problem(xy, q, make(), conditions)
    vt = data.vehicle_types[0]
    old_reach = vt.usable_energy_j / (vt.c_j_per_m_per_kg * vt.empty_mass_kg)
    reach = data.cost.range_m(0)
    assert reach < old_reach * (1 - 1e-3)
    # A delivery whose round trip lies between the two caps: the paper formula let it in.
    far = 0.5 * (reach + old_reach) / 2
    xy[5] = (far, 0.0)
    q[5] = 0.2
    data = problem(xy, q, make(), conditions)
    assert 2 * far < old_reach
    assert not data.can_fly(0, [5])
    search = PyVRPSearch(data)
    assert search.model.vehicle_type(0).max_distance < 2 * far * search.dist_scale
    sets = enumerate_all(data, 10_000, math.inf)
    assert sets is not None
    assert all(5 not in s for s in sets)
    # ... and the filter keeps every set that some order can fly.
    for r in range(1, 5):
        for combo in itertools.combinations(range(1, 5), r):
            if any(data.can_fly(0, list(p)) for p in itertools.permutations(combo)):
                assert tuple(sorted(combo)) in {tuple(sorted(s)) for s in sets}

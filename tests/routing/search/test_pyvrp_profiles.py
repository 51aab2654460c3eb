"""Mixed fleets in PyVRP: each type its own capacity and its own (peer-E) arc weights."""

from __future__ import annotations

import itertools

import numpy as np

from routing.search.pyvrp_search import PyVRPSearch, energy_weights
from tests.routing.factories import mixed_fleet_instance


def test_no_type_is_offered_more_than_it_carries():
    data = mixed_fleet_instance(30, seed=3)
    q = data.payloads_kg
    search = PyVRPSearch(data)
    caps = [vt.capacity[0] for vt in search.model.vehicle_types()]
    # The quad carries 1 kg, the octocopter 8 kg: their PyVRP capacities differ.
    assert caps[1] < caps[0]
    routes = search.run(200, seed=1, max_runtime_s=None)
    assert {i for _, s in routes for i in s} == set(range(1, data.num_deliveries + 1))
    for t, stops in routes:
        assert sum(q[i] for i in stops) <= data.vehicle_types[t].max_payload_kg + 1e-9


def test_peer_e_weights_are_a_lower_bound_on_the_legs_energy():
    data = mixed_fleet_instance(12, seed=5)
    rng = np.random.default_rng(0)
    for t in range(len(data.vehicle_types)):
        w = energy_weights(data, t)
        for _ in range(20):
            stops = [int(i) for i in rng.permutation(np.arange(1, 13))[:3]]
            path = [0, *stops, 0]
            bound = sum(w[a, b] for a, b in itertools.pairwise(path))
            # Paper mode: Σ C·(M + on board)·d over the legs, the sortie's energy.
            assert bound <= data.cost.sortie_energy_j(t, stops) * (1 + 1e-9)

"""The sectors' plan of a large instance is never dearer than the greedy construction."""

from __future__ import annotations

from routing.check.evaluate import evaluate
from routing.model.result import Sortie
from routing.search.construct import greedy_sorties
from routing.untimed import _not_below_greedy
from tests.routing.factories import instance


def test_a_plan_dearer_than_the_greedy_one_gives_way_to_it_and_a_cheaper_one_stays():
    data = instance(40, 3, q=(0.2, 1.0))
    greedy = greedy_sorties(data)
    solo = [Sortie(0, (i,)) for i in range(1, data.num_deliveries + 1)]
    served = set(range(1, data.num_deliveries + 1))
    assert evaluate(data, tuple(greedy), served=served).objective < evaluate(
        data, tuple(solo), served=served).objective  # the premise: solo sorties cost more
    notes: list[str] = []
    assert _not_below_greedy(data, solo, greedy, notes) == greedy
    assert notes and "greedy" in notes[0]
    assert _not_below_greedy(data, greedy, solo, []) == greedy  # the cheaper plan stays
    assert _not_below_greedy(data, solo, None, []) == solo  # no floor (sortie limits)
    # A floor that serves other deliveries is not comparable: the plan stays.
    assert _not_below_greedy(data, solo, greedy[1:], []) == solo

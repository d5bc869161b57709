"""The crossing watch: vehicles given green across a crossing people are still on, counted
on the states SUMO shows (hand-made '+' intersection: crosswalk c0 is crossed by vehicle
links 0, 1, 2, 3, 7 and 11; its own signal link is 12)."""

from __future__ import annotations

import dataclasses

from _hand_made import plus_intersection

from crosslight.control.crossing_watch import CrossingWatch
from crosslight.model.topology import NetworkModel

C = plus_intersection()
ALL_RED = "r" * C.n_links


def _state(**letters: str) -> str:
    """All red but the given links (``l3="G"``: link 3 green)."""
    chars = list(ALL_RED)
    for key, letter in letters.items():
        chars[int(key[1:])] = letter
    return "".join(chars)


def _watch(states: list[str], people: list[int], crossing: str = ":C_c0") -> CrossingWatch:
    watch = CrossingWatch(NetworkModel("hand-made", {"C": C}))
    for state, n in zip(states, people, strict=True):
        watch.step({"C": state}, {crossing: tuple(f"p{k}" for k in range(n))})
    return watch


def test_a_priority_green_across_an_occupied_crossing_is_a_cut_off() -> None:
    watch = _watch([ALL_RED, _state(l3="G")], [2, 2])
    assert watch.events == 1 and watch.persons == 2
    assert watch.summary()["by_intersection"] == {"C": 1}


def test_nobody_on_the_crossing_or_a_link_that_does_not_cross_it_is_no_cut_off() -> None:
    assert _watch([ALL_RED, _state(l3="G")], [0, 0]).events == 0
    assert _watch([ALL_RED, _state(l5="G")], [3, 3]).events == 0  # link 5 does not cross c0
    # people on another crossing than the one the green crosses
    assert _watch([ALL_RED, _state(l3="G")], [3, 3], crossing=":C_c2").events == 0


def test_only_a_change_counts_and_only_once() -> None:
    watch = _watch([ALL_RED, _state(l3="G"), _state(l3="G"), _state(l3="G")], [1, 1, 1, 1])
    assert watch.events == 1  # the green went on once; it running on is no new cut-off


def test_permissive_green_counts_from_red_not_from_green() -> None:
    assert _watch([ALL_RED, _state(l3="g")], [1, 1]).events == 1  # g from red: a cut-off
    assert _watch([_state(l3="G"), _state(l3="g")], [1, 1]).events == 0  # G to g: less, not more
    assert _watch([_state(l3="g"), _state(l3="G")], [1, 1]).events == 1  # g to G: priority


def test_a_crossing_that_shows_green_itself_is_not_cut_off() -> None:
    # WALK with a permissive turn beside it: the turners yield (no cut-off)
    assert _watch([ALL_RED, _state(l3="g", l12="G")], [1, 1]).events == 0


def test_a_network_without_crosswalks_is_not_watched() -> None:
    from _hand_made import t_intersection

    no_walks = dataclasses.replace(t_intersection(), crosswalks=())
    assert not CrossingWatch(NetworkModel("bare", {"T": no_walks})).active
    assert CrossingWatch(NetworkModel("hand-made", {"C": C})).active

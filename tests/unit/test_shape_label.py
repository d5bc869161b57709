"""``scenario show`` labels a junction whose roads share a compass side with its road count:
+ and T are read from the sides, so a five-leg junction would read as + (or T) alone."""

from __future__ import annotations

import dataclasses

from _hand_made import five_leg, one_way_plus, plus_intersection, t_intersection

from crosslight.cli import shape_label
from crosslight.model.topology import Shape


def test_two_roads_from_one_side_are_counted_in_the_label() -> None:
    five = five_leg()  # legs every 72°: two of its five roads come from the south
    assert shape_label(five) == "other (5 roads in)"
    assert shape_label(dataclasses.replace(five, shape=Shape.PLUS)) == "+ (5 roads in)"


def test_one_road_a_side_keeps_the_plain_shape() -> None:
    assert shape_label(plus_intersection()) == "+"
    assert shape_label(t_intersection()) == "T"
    assert shape_label(one_way_plus()) == "+"  # three roads in, a one-way leg out

"""SUMO's link directions, as the model groups them."""

from __future__ import annotations

import pytest

from crosslight.model.topology import TURNAROUNDS, Turn


@pytest.mark.parametrize(
    ("direction", "turn"),
    [
        ("s", Turn.STRAIGHT),
        ("r", Turn.RIGHT),
        ("R", Turn.RIGHT),
        ("l", Turn.LEFT),
        ("L", Turn.LEFT),
        ("t", Turn.UTURN),
        ("T", Turn.UTURN),  # the turnaround of a left-hand network
        ("invalid", Turn.STRAIGHT),
    ],
)
def test_sumo_directions(direction: str, turn: Turn) -> None:
    assert Turn.from_sumo(direction) is turn


def test_every_turnaround_direction_is_a_u_turn() -> None:
    assert {Turn.from_sumo(d) for d in TURNAROUNDS} == {Turn.UTURN}

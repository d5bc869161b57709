"""Left-hand traffic: SUMO writes a turnaround there as ``dir="T"``, not ``"t"``.

Read as a straight movement, the turnarounds of a left-hand grid made every interior
intersection's NEMA sets "not applicable" (the turnaround of one approach and the through
of the opposite one looked like two conflicting straights), and the dead ends' turnarounds
hid every entry from the random demand's size (0 entries against 12)."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import pytest
from _small_nets import netgenerate_grid

from crosslight.control.actions import build_action_set
from crosslight.model.build import build_network_model
from crosslight.model.topology import Turn
from crosslight.scenarios.netfile import fringe_entries

_GRID = ("--sidewalks.guess", "--crossings.guess")


@pytest.fixture(scope="module")
def grids(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    """A 3x3 grid with crosswalks, driving on the right and on the left."""
    folder = tmp_path_factory.mktemp("hands")
    right = netgenerate_grid(folder / "right.net.xml", 3, *_GRID)
    left = netgenerate_grid(folder / "left.net.xml", 3, *_GRID, "--lefthand", "true")
    return right, left


def _directions(net: Path) -> set[str]:
    return {c.get("dir", "") for c in ET.parse(net).getroot().iter("connection")}


def test_a_left_hand_turnaround_is_a_u_turn(grids: tuple[Path, Path]) -> None:
    right, left = grids
    assert "T" in _directions(left) and "t" not in _directions(left)  # what SUMO writes
    assert "t" in _directions(right)
    for net in grids:
        model = build_network_model(net)
        uturns = [link for i in model.ids for link in model[i].links if link.turn is Turn.UTURN]
        # every turnaround: the 12 dead ends' own and one per approach of the 9 junctions
        assert len(uturns) == 12 + 9 * 4, net.name


def test_the_left_hand_grid_has_the_right_hand_grids_entries_and_action_sets(
    grids: tuple[Path, Path],
) -> None:
    right, left = grids
    assert fringe_entries(right) == fringe_entries(left) == 12
    models = [build_network_model(net) for net in grids]
    for tls_id in models[0].ids:
        sets = [build_action_set(model[tls_id], 4) for model in models]
        assert sets[1].name == sets[0].name, (tls_id, sets[1].note)
        assert len(sets[1].actions) == len(sets[0].actions)
    assert sum(build_action_set(models[1][i], 4).name == "nema-4" for i in models[1].ids) == 9

"""The intersection model of the built-in grid, checked against the real network and SUMO."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from crosslight.model.topology import NetworkModel, Shape, Turn
from crosslight.scenarios.base import Scenario
from crosslight.sim.simulation import SimConfig, Simulation

pytestmark = pytest.mark.integration


def test_grid_has_nine_four_way_intersections(grid_model: NetworkModel) -> None:
    assert len(grid_model) == 9
    for inter in grid_model.intersections.values():
        assert inter.shape is Shape.PLUS
        assert inter.degree == 4
        assert len(inter.approaches) == 4
        assert sorted(a.compass for a in inter.approaches) == ["E", "N", "S", "W"]
        assert len(inter.crosswalks) == 4


def test_every_approach_has_two_through_lanes_and_a_left_turn_lane(
    grid_model: NetworkModel,
) -> None:
    for inter in grid_model.intersections.values():
        for approach in inter.approaches:
            assert len(approach.lanes) == 3
            assert set(approach.turns) == {Turn.RIGHT, Turn.STRAIGHT, Turn.LEFT}
            assert approach.speed_mps == pytest.approx(13.89)
            # the left-turn bay is a separate 80 m edge: detection goes back past it
            assert len(approach.detector_lanes) > len(approach.lanes)


@pytest.mark.parametrize(
    ("tls_id", "expected"),
    [("A0", 2), ("C2", 2), ("A2", 2), ("C0", 2), ("B0", 3), ("A1", 3), ("C1", 3), ("B2", 3),
     ("B1", 4)],
)  # fmt: skip
def test_neighbours_corner_edge_centre(
    grid_model: NetworkModel, tls_id: str, expected: int
) -> None:
    inter = grid_model[tls_id]
    assert len(inter.neighbours) == expected
    for other in inter.neighbours:
        assert tls_id in grid_model[other].neighbours  # symmetric


def test_upstream_follows_the_road_through_unsignalised_junctions(
    grid_model: NetworkModel,
) -> None:
    centre = grid_model["B1"]
    upstream = {a.compass: a.upstream for a in centre.approaches}
    assert upstream == {"N": "B2", "S": "B0", "E": "C1", "W": "A1"}
    corner = grid_model["A0"]
    assert {a.compass: a.upstream for a in corner.approaches} == {
        "N": "A1", "E": "B0", "S": None, "W": None,
    }  # fmt: skip


def test_crosswalks_cross_one_leg_each_with_two_ends(grid_model: NetworkModel) -> None:
    inter = grid_model["B1"]
    legs = {cw.approach for cw in inter.crosswalks}
    assert legs == {0, 1, 2, 3}
    for cw in inter.crosswalks:
        assert cw.left_area and cw.right_area and cw.left_area != cw.right_area
        assert cw.length_m > 10
        assert len(cw.links) == 1
        assert inter.links[cw.links[0]].crosswalk == cw.index


def test_link_indices_match_sumo_controlled_links(
    grid_model: NetworkModel, grid_short: Scenario
) -> None:
    config = SimConfig(grid_short.net_file, begin_s=0, end_s=10)
    with Simulation(config) as sim:
        for tls_id in grid_model.ids:
            sumo_links = sim.controlled_links(tls_id)
            inter = grid_model[tls_id]
            assert len(sumo_links) == inter.n_links
            for link, controlled in zip(inter.links, sumo_links, strict=True):
                assert (link.from_lane, link.to_lane) == controlled[0][:2]


def test_conflict_matrix_is_symmetric_and_knows_crossings(grid_model: NetworkModel) -> None:
    inter = grid_model["B1"]
    n = inter.n_links
    for i in range(n):
        assert not inter.foes[i][i]
        for j in range(n):
            assert inter.foes[i][j] == inter.foes[j][i]
    by_key = {(lk.approach, lk.turn): lk.index for lk in inter.links if lk.turn is not None}
    compass = {a.compass: a.index for a in inter.approaches}
    north_left = by_key[(compass["N"], Turn.LEFT)]
    south_straight = by_key[(compass["S"], Turn.STRAIGHT)]
    east_straight = by_key[(compass["E"], Turn.STRAIGHT)]
    north_right = by_key[(compass["N"], Turn.RIGHT)]
    assert inter.foes[north_left][south_straight]  # left turn across opposing through
    assert inter.foes[north_left][east_straight]  # crossing streams
    assert not inter.foes[north_right][south_straight]
    # a right turn conflicts with the crosswalk it turns across
    assert any(inter.foes[north_right][lk] for cw in inter.crosswalks for lk in cw.links)
    # the network's own program never shows two conflicting priority greens
    for phase in inter.program:
        greens = [i for i, c in enumerate(phase.state) if c == "G"]
        assert not any(inter.foes[i][j] for i in greens for j in greens)


def test_a_right_turner_waiting_for_pedestrians_stands_clear_of_the_crosswalk_behind_it(
    grid_net: Path,
) -> None:
    """The grid's corner radius (issue 14): the internal lane piece before a right turn's
    waiting point holds a whole car beyond the crosswalk it has just crossed (with 4 m it was
    4.75 m long and the waiting car stood on that crosswalk)."""
    root = ET.parse(grid_net).getroot()
    lanes = {lane.get("id"): lane for lane in root.iter("lane")}
    crossing_w = max(
        float(lane.get("width", "0"))
        for edge in root.iter("edge")
        if edge.get("function") == "crossing"
        for lane in edge.iter("lane")
    )
    internal_junctions = {
        j.get("incLanes") for j in root.iter("junction") if j.get("type") == "internal"
    }
    rights = [c for c in root.iter("connection") if c.get("tl") and c.get("dir") == "r"]
    assert len(rights) == 36
    for c in rights:
        via = c.get("via", "")
        assert via in internal_junctions  # it waits inside the junction, at the far crosswalk
        assert float(lanes[via].get("length", "0")) >= crossing_w + 5.0 + 1.0, via

"""The state S_i (section IV-B): binning, approach and movement layouts, pedestrians."""

from __future__ import annotations

import dataclasses

import pytest
from _hand_made import plus_intersection, snapshot_for, t_intersection
from hypothesis import given
from hypothesis import strategies as st

from crosslight.control.state import (
    DEFAULT_BIN_EDGES,
    QueueGrouping,
    StateEncoder,
    discretise,
    movement_groups,
    parse_bin_edges,
)
from crosslight.errors import ConfigError
from crosslight.model.topology import SignalLink, Turn

PLUS = plus_intersection()
T = t_intersection()


@pytest.mark.parametrize(
    ("queue", "bin_index"),
    [(0, 0), (1, 1), (2, 1), (3, 2), (5, 2), (6, 3), (9, 3), (10, 4), (250, 4)],
)
def test_default_bins(queue: int, bin_index: int) -> None:
    assert discretise(queue, DEFAULT_BIN_EDGES) == bin_index


def test_approach_state_with_pedestrians_and_action() -> None:
    snapshot = snapshot_for(
        PLUS, veh_queue=(0, 2, 7, 12), ped_waiting=((0, 1), (3, 10), (0, 0), (6, 2))
    )
    state = StateEncoder().encode(PLUS, snapshot, action=3)
    assert state == (0, 1, 3, 4, 0, 1, 2, 4, 0, 0, 3, 1, 3)


def test_pedestrians_and_action_can_be_left_out() -> None:
    snapshot = snapshot_for(T, veh_queue=(1, 3, 6), ped_waiting=((9, 9), (9, 9), (9, 9)))
    encoder = StateEncoder(pedestrians=False, include_action=False)
    assert encoder.encode(T, snapshot, action=None) == (1, 2, 3)
    with pytest.raises(ValueError, match="action"):
        StateEncoder().encode(T, snapshot, action=None)


def test_movement_state_groups_links_by_approach_and_turn() -> None:
    lanes = {"N2C_0": 4, "N2C_1": 1, "E2C_0": 0, "E2C_1": 12, "S2C_0": 7, "W2C_1": 3}
    snapshot = snapshot_for(PLUS, lane_queues=lanes)
    encoder = StateEncoder(grouping=QueueGrouping.MOVEMENT, pedestrians=False, include_action=False)
    # Per approach N, E, S, W: right and straight share lane _0, left uses lane _1.
    assert encoder.vehicle_queues(PLUS, snapshot) == (4, 4, 1, 0, 0, 12, 7, 7, 0, 0, 0, 3)
    assert encoder.encode(PLUS, snapshot, None) == (2, 2, 1, 0, 0, 4, 3, 3, 0, 0, 0, 2)


def test_movement_groups_skip_missing_turns_on_a_t() -> None:
    groups = [(approach, turn) for approach, turn, _ in movement_groups(T)]
    assert groups == [
        (0, Turn.RIGHT), (0, Turn.STRAIGHT), (1, Turn.STRAIGHT), (1, Turn.LEFT),
        (2, Turn.RIGHT), (2, Turn.LEFT),
    ]  # fmt: skip


def test_a_lane_feeding_two_links_of_one_movement_is_counted_once() -> None:
    extra = SignalLink(
        index=PLUS.n_links,
        from_lane="N2C_0",
        to_lane="C2S_1",
        via_lane=":C_x_0",
        turn=Turn.STRAIGHT,
        approach=0,
        crosswalk=None,
    )
    row = (False,) * (PLUS.n_links + 1)
    bigger = dataclasses.replace(
        PLUS,
        links=(*PLUS.links, extra),
        foes=(*((*r, False) for r in PLUS.foes), row),
    )
    snapshot = snapshot_for(bigger, lane_queues={"N2C_0": 5})
    encoder = StateEncoder(grouping=QueueGrouping.MOVEMENT, pedestrians=False, include_action=False)
    assert encoder.vehicle_queues(bigger, snapshot)[:3] == (5, 5, 0)


def test_snapshot_shapes_must_match_the_intersection() -> None:
    with pytest.raises(ValueError, match="approach"):
        StateEncoder().encode(PLUS, snapshot_for(T), action=0)


def test_bin_edges_are_validated_and_parsed() -> None:
    assert parse_bin_edges("0, 2,4") == (0.0, 2.0, 4.0)
    for bad in ("1,2,3", "0,3,3", "0,x", ""):
        with pytest.raises(ConfigError, match="bin edges"):
            parse_bin_edges(bad)
    with pytest.raises(ConfigError, match="vehicle bin edges"):
        StateEncoder(vehicle_bins=(0.0, -1.0))


def test_settings_round_trip_and_state_count() -> None:
    encoder = StateEncoder(vehicle_bins=(0, 2, 5), grouping=QueueGrouping.MOVEMENT)
    assert StateEncoder.from_dict(encoder.to_dict()) == encoder
    # 12 movements with 3 bins, 8 crosswalk ends with 5 bins, 4 actions
    assert encoder.n_states(PLUS, 4) == 3**12 * 5**8 * 4
    with pytest.raises(ConfigError, match="state encoder"):
        StateEncoder.from_dict({"grouping": "approach"})


@given(st.lists(st.integers(0, 40), min_size=3, max_size=3), st.integers(0, 2), st.integers(1, 5))
def test_bins_are_in_range_and_monotone(veh: list[int], approach: int, extra: int) -> None:
    encoder = StateEncoder(pedestrians=False, include_action=False)
    state = encoder.encode(T, snapshot_for(T, veh_queue=veh), None)
    assert all(0 <= b < len(DEFAULT_BIN_EDGES) for b in state)
    veh[approach] += extra
    more = encoder.encode(T, snapshot_for(T, veh_queue=veh), None)
    assert more[approach] >= state[approach]

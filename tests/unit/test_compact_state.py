"""The compact learner state, its canonical frame (rotation), messages and the fallback."""

from __future__ import annotations

from dataclasses import replace

import pytest
from _hand_made import as_present, green_status, plus_intersection, snapshot_for

from crosslight.comm.bus import NeighbourMessage
from crosslight.control.actions import build_action_set
from crosslight.control.base import Observation
from crosslight.control.compact_state import (
    CompactStateSettings,
    GreenClock,
    automorphisms,
    canonical_frame,
    downstream_from_messages,
    encode_compact,
    invert,
    lane_loads,
    long_wait,
    max_pressure_choice,
    phase_pressures,
    share_key,
    signed_bin,
    waiting_for_next,
)
from crosslight.control.maxpressure import MaxPressure, MaxPressureSettings
from crosslight.errors import ConfigError
from crosslight.model.topology import NetworkModel

NS_LEFTS, NS_THROUGH, EW_LEFTS, EW_THROUGH = range(4)


def test_nema4_symmetry_is_the_90_degree_rotation() -> None:
    aset = build_action_set(plus_intersection(), 4)
    perms = automorphisms(aset.allowed)
    assert perms == ((0, 1, 2, 3), (2, 3, 0, 1))
    # an EW green reads as the NS green of the same kind, NS stays as it is
    assert canonical_frame(aset, EW_THROUGH) == (2, 3, 0, 1)
    assert canonical_frame(aset, EW_THROUGH)[EW_THROUGH] == NS_THROUGH
    assert canonical_frame(aset, NS_LEFTS) == (0, 1, 2, 3)
    frame = canonical_frame(aset, EW_LEFTS)
    assert invert(frame) == (2, 3, 0, 1) and invert(frame)[frame[3]] == 3


def test_frame_maps_legal_successors_onto_legal_successors() -> None:
    aset = build_action_set(plus_intersection(), 4)
    for a in range(4):
        frame = canonical_frame(aset, a)
        mapped = sorted(frame[b] for b in aset.successors(a))
        assert mapped == sorted(aset.successors(frame[a]))


def test_rotated_situations_share_one_state() -> None:
    inter = plus_intersection()
    aset = build_action_set(inter, 4)
    settings = CompactStateSettings()
    # NS through green with 5 waiting on E; and the mirror: EW through green, 5 waiting on N
    ns = as_present(inter, snapshot_for(inter, lane_queues={"N2C_0": 2, "E2C_0": 5}))
    ew = as_present(inter, snapshot_for(inter, lane_queues={"E2C_0": 2, "N2C_0": 5}))
    d_ns = encode_compact(settings, inter, aset, ns, green_status(NS_THROUGH, (1, 2, 3)))
    d_ew = encode_compact(settings, inter, aset, ew, green_status(EW_THROUGH, (3, 0, 1)))
    assert d_ns.state == d_ew.state
    assert d_ns.legal == d_ew.legal == (1, 2, 3)
    # each fallback is the real action max-pressure picks: the other through
    assert d_ns.fallback == EW_THROUGH and d_ew.fallback == NS_THROUGH


def test_state_features_and_bins() -> None:
    inter = plus_intersection()
    aset = build_action_set(inter, 4)
    settings = CompactStateSettings(long_wait_s=0.0)
    snap = snapshot_for(
        inter,
        lane_queues={"N2C_0": 9, "E2C_0": 4},
        ped_waiting=((2, 1), (0, 0), (0, 0), (0, 0)),  # over the N leg: WALK with EW through
    )
    d = encode_compact(
        settings, inter, aset, as_present(inter, snap), green_status(NS_THROUGH, (1, 2, 3))
    )
    c, served, red, ped, dp, el = d.state
    assert c == NS_THROUGH
    assert served == 2  # 9 halting on the served N lane: bin 8+
    assert red == 1  # 4 halting on the red E lane: bin 3-7
    assert ped == 1  # 3 persons wait for the EW WALK: bin 1-5
    assert dp == signed_bin(4 - 9, settings.pressure_edges) == 0  # staying presses harder
    assert el == 1  # 12 s of green: bin 10-29


def test_marl_state_has_no_pedestrian_feature() -> None:
    inter = plus_intersection()
    aset = build_action_set(inter, 4)
    snap = as_present(inter, snapshot_for(inter))
    full = encode_compact(CompactStateSettings(), inter, aset, snap, green_status(1, (1, 2, 3)))
    vehicles = CompactStateSettings(pedestrians=False)
    assert len(encode_compact(vehicles, inter, aset, snap, green_status(1, (1, 2, 3))).state) == (
        len(full.state) - 1
    )


def test_signed_bins_put_zero_with_the_nonpositive_side() -> None:
    edges = (-4.0, 0.0, 4.0, 10.0)
    assert [signed_bin(x, edges) for x in (-9, -4, -1, 0, 0.5, 4, 7, 10, 11)] == [
        0, 0, 1, 1, 2, 2, 3, 3, 4,
    ]  # fmt: skip
    with pytest.raises(ConfigError):
        CompactStateSettings(pressure_edges=(1.0, 0.0))


def test_fallback_is_max_pressures_choice() -> None:
    inter = plus_intersection()
    aset = build_action_set(inter, 4)
    snap = as_present(inter, snapshot_for(inter, lane_queues={"E2C_0": 9, "W2C_0": 5, "N2C_0": 1}))
    status = green_status(NS_THROUGH, aset.successors(NS_THROUGH))
    mp = MaxPressure()
    mp.reset(NetworkModel("hand", {inter.id: inter}), {inter.id: aset}, seed=0)
    expected = mp.decide(12.0, {inter.id: Observation(snap, status)})[inter.id]
    d = encode_compact(CompactStateSettings(), inter, aset, snap, status)
    assert d.fallback == expected == EW_THROUGH
    # ties keep the current green
    pressures = dict.fromkeys(range(4), 1.0)
    assert max_pressure_choice(NS_THROUGH, (1, 2, 3), pressures, 4) == NS_THROUGH
    pressures = phase_pressures(inter, aset, snap, range(4), MaxPressureSettings())
    assert max(pressures, key=lambda b: pressures[b]) == EW_THROUGH


def test_downstream_comes_from_the_neighbours_messages() -> None:
    inter = plus_intersection("C", neighbours=("n",))
    lane = inter.outgoing_lanes[0]
    snap = replace(snapshot_for(inter), downstream_present=(7,) * len(inter.outgoing_lanes))
    message = NeighbourMessage("n", 0.0, 1.0, 0, ((lane, 2.4),))
    stranger = NeighbourMessage("x", 0.0, 1.0, 0, ((inter.outgoing_lanes[1], 0.0),))
    down = downstream_from_messages(inter, snap, [message, stranger])
    assert down[0] == 2  # from the neighbour's message
    assert down[1:] == (7,) * (len(down) - 1)  # no message for these: the local detector
    loads = dict(
        lane_loads(inter, as_present(inter, snapshot_for(inter, lane_queues={"N2C_0": 3})))
    )
    assert loads["N2C_0"] == pytest.approx(3.0)


def test_pedestrians_waiting_for_a_next_phase() -> None:
    inter = plus_intersection()
    aset = build_action_set(inter, 4)
    snap = snapshot_for(inter, ped_waiting=((1, 0), (2, 2), (0, 0), (0, 0)))
    # crosswalk k crosses approach k's leg; WALK runs parallel to the through, so NS-through
    # serves the crosswalks over the E and W legs (4 waiting), EW-through those over N, S (1)
    served_now = waiting_for_next(inter, snap, aset, NS_THROUGH, (NS_THROUGH,))
    assert served_now == 0  # no other legal phase
    from_ew = waiting_for_next(inter, snap, aset, EW_THROUGH, aset.successors(EW_THROUGH))
    from_ns = waiting_for_next(inter, snap, aset, NS_THROUGH, aset.successors(NS_THROUGH))
    assert (from_ns, from_ew) == (1, 4)


def test_long_wait_flag_and_green_clock() -> None:
    inter = plus_intersection()
    clock = GreenClock(inter.n_links)
    clock.update(0.0, "r" * inter.n_links)
    green = ["r"] * inter.n_links
    green[1] = "G"
    clock.update(70.0, "".join(green))
    snap = snapshot_for(inter, lane_queues={"E2C_0": 3}, time=70.0)
    assert long_wait(inter, snap, 70.0, clock.last_green, 60.0, pedestrians=True)
    assert not long_wait(inter, snap, 50.0, clock.last_green, 60.0, pedestrians=True)
    assert not long_wait(inter, snap, 70.0, clock.last_green, 0.0, pedestrians=True)
    quiet = snapshot_for(inter, time=70.0)
    assert not long_wait(inter, quiet, 70.0, clock.last_green, 60.0, pedestrians=True)


def test_intersections_of_one_shape_and_action_set_share() -> None:
    a, b = plus_intersection("A"), plus_intersection("B")
    assert share_key(a, build_action_set(a, 4)) == share_key(b, build_action_set(b, 4))
    assert share_key(a, build_action_set(a, 4)) != share_key(a, build_action_set(a, 8))

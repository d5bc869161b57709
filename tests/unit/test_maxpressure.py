"""Max-pressure: the pressure of an action on constructed snapshots, and the choice."""

from __future__ import annotations

from dataclasses import replace

import pytest
from _hand_made import plus_intersection, snapshot_for

from crosslight.control.actions import build_action_set
from crosslight.control.base import Observation, SignalStatus, Stage
from crosslight.control.maxpressure import (
    PERMISSIVE_WEIGHT,
    MaxPressure,
    MaxPressureSettings,
    lane_upstream_queues,
    pressure,
)
from crosslight.errors import ConfigError
from crosslight.model.snapshot import IntersectionSnapshot
from crosslight.model.topology import NetworkModel

NS_LEFTS, NS_THROUGH, EW_LEFTS, EW_THROUGH = range(4)


def _with_downstream(snap, inter, **lanes: int):  # type: ignore[no-untyped-def]
    down = tuple(lanes.get(ln, 0) for ln in inter.outgoing_lanes)
    return replace(snap, downstream_queue=down, downstream_present=down)


def test_pressure_counts_each_green_lane_once_minus_its_downstream() -> None:
    inter = plus_intersection()
    aset = build_action_set(inter, 4)
    # N approach: 6 halting on the right+straight lane, 2 in the left bay; E: 9 on through
    snap = snapshot_for(inter, lane_queues={"N2C_0": 6, "N2C_1": 2, "E2C_0": 9})
    snap = _with_downstream(snap, inter, C2S_0=4)
    # NS-through: N2C_0 (straight G, right g) -> downstream mean of C2W_0 (0) and C2S_0 (4)
    # plus the permissive N left lane at half weight; S has no queue.
    ns = pressure(inter, snap, aset.actions[NS_THROUGH])
    # S approach lanes: S2C_0 -> right C2E_0 (0), straight C2N_0 (0); left lane S2C_1 -> C2W_0
    expected = (6 - (0 + 4) / 2) + PERMISSIVE_WEIGHT * (2 - 0)
    assert ns == pytest.approx(expected)
    # EW-through: E2C_0 (9) leads N and W (0); W2C_0 (0) leads S (4) and E; the permissive
    # E left lane (0) leads S (4), the W left lane (0) leads N (0)
    ew = pressure(inter, snap, aset.actions[EW_THROUGH])
    assert ew == pytest.approx(9 + (0 - 4 / 2) + PERMISSIVE_WEIGHT * (0 - 4) + 0)
    lefts = pressure(inter, snap, aset.actions[NS_LEFTS])
    assert lefts == pytest.approx(2.0)  # the protected left: full weight


def test_upstream_queue_beyond_the_stop_line_lanes_is_shared_out() -> None:
    inter = plus_intersection()
    # the approach counts 10 along its detector lanes, 4 of them on stop-line lanes
    snap = snapshot_for(inter, lane_queues={"N2C_0": 4})
    snap = replace(snap, veh_queue=(10, 0, 0, 0))
    up = lane_upstream_queues(inter, snap, upstream="share")
    assert up["N2C_0"] == pytest.approx(4 + 3)
    assert up["N2C_1"] == pytest.approx(3)
    assert up["E2C_0"] == 0


def test_max_pressure_picks_the_legal_action_with_the_highest_pressure() -> None:
    inter = plus_intersection()
    aset = build_action_set(inter, 4)
    network = NetworkModel("hand", {inter.id: inter})
    ctrl = MaxPressure()
    ctrl.reset(network, {inter.id: aset}, seed=0)
    snap = snapshot_for(inter, lane_queues={"E2C_0": 9, "W2C_0": 5, "N2C_0": 1})
    pressures = [pressure(inter, snap, a) for a in aset.actions]
    assert max(range(4), key=lambda k: pressures[k]) == EW_THROUGH
    status = SignalStatus(NS_THROUGH, Stage.GREEN, 12.0, True, aset.successors(NS_THROUGH))
    assert ctrl.decide(12.0, {inter.id: Observation(snap, status)}) == {inter.id: EW_THROUGH}
    # before the minimum phase time, or when the shield says no, nothing is proposed
    young = replace(status, green_elapsed_s=4.0)
    assert ctrl.decide(4.0, {inter.id: Observation(snap, young)}) == {}
    held = replace(status, may_switch=False)
    assert ctrl.decide(13.0, {inter.id: Observation(snap, held)}) == {}
    # from NS-lefts only NS-through is legal, even though EW-through presses harder
    lefts = SignalStatus(NS_LEFTS, Stage.GREEN, 12.0, True, aset.successors(NS_LEFTS))
    assert ctrl.decide(14.0, {inter.id: Observation(snap, lefts)}) == {inter.id: NS_THROUGH}


def test_ties_keep_the_current_green() -> None:
    inter = plus_intersection()
    aset = build_action_set(inter, 4)
    ctrl = MaxPressure()
    ctrl.reset(NetworkModel("hand", {inter.id: inter}), {inter.id: aset}, seed=0)
    empty = snapshot_for(inter)
    status = SignalStatus(NS_THROUGH, Stage.GREEN, 30.0, True, aset.successors(NS_THROUGH))
    assert ctrl.decide(30.0, {inter.id: Observation(empty, status)}) == {}


def test_an_empty_green_gives_way_to_demand_beyond_its_successors() -> None:
    """From NS-lefts only NS-through may follow: with one car waiting on the EW through and
    nobody for either NS phase, both press 0, and a tie kept the empty lefts for their
    maximum green. An empty green gives way; a green serving somebody keeps the tie."""
    inter = plus_intersection()
    aset = build_action_set(inter, 4)
    ctrl = MaxPressure()
    ctrl.reset(NetworkModel("hand", {inter.id: inter}), {inter.id: aset}, seed=0)
    lefts = SignalStatus(NS_LEFTS, Stage.GREEN, 12.0, True, aset.successors(NS_LEFTS))

    def decide(t: float, snap: IntersectionSnapshot) -> dict[str, int]:
        status = replace(lefts, green_elapsed_s=t)  # each call its own decision epoch
        return dict(ctrl.decide(t, {inter.id: Observation(snap, status)}))

    lone = snapshot_for(inter, lane_queues={"E2C_0": 1})
    assert pressure(inter, lone, aset.actions[NS_THROUGH]) == 0.0
    assert pressure(inter, lone, aset.actions[NS_LEFTS]) == 0.0
    assert decide(10.0, lone) == {inter.id: NS_THROUGH}
    # a car in the north left bay: the lefts serve it, and keep the green on a tie
    served = snapshot_for(inter, lane_queues={"E2C_0": 1, "N2C_1": 1})
    assert decide(15.0, served) == {}
    # nobody anywhere: nothing to give way to
    assert decide(20.0, snapshot_for(inter)) == {}
    # nobody in a vehicle, one person waiting at a crosswalk the lefts do not walk
    walks = set(inter.movements(aset.actions[NS_LEFTS].green).walk_crosswalks)
    other = next(c for c in range(len(inter.crosswalks)) if c not in walks)
    waiting = [(0, 0)] * len(inter.crosswalks)
    waiting[other] = (1, 0)
    assert decide(25.0, snapshot_for(inter, ped_waiting=waiting)) == {inter.id: NS_THROUGH}


def test_upstream_lanes_add_what_feeds_each_stop_line_lane() -> None:
    inter = plus_intersection()
    snap = snapshot_for(inter, lane_queues={"N2C_0": 4, "N2C_1": 1})
    feeding = tuple(3 if lk.from_lane == "N2C_0" else 0 for lk in inter.links)
    snap = replace(snap, veh_upstream_by_link=feeding)
    up = lane_upstream_queues(inter, snap, count="present", upstream="lanes")
    assert up["N2C_0"] == 4 + 3 and up["N2C_1"] == 1 and up["E2C_0"] == 0
    # halting counts have no per-lane upstream measurement: the approach share is used
    halting = lane_upstream_queues(inter, replace(snap, veh_queue=(9, 0, 0, 0)), upstream="lanes")
    assert halting["N2C_0"] == pytest.approx(4 + 2)


def test_present_vehicles_count_moving_ones_too() -> None:
    inter = plus_intersection()
    snap = snapshot_for(inter, lane_queues={"E2C_0": 2})
    by_link = tuple(8 if lk.from_lane == "E2C_0" else 0 for lk in inter.links)
    snap = replace(snap, veh_present_by_link=by_link)  # 8 on the lane, 2 of them halting
    assert lane_upstream_queues(inter, snap, count="present")["E2C_0"] == 8
    assert lane_upstream_queues(inter, snap, count="halting")["E2C_0"] == 2


def test_decisions_fall_at_min_green_then_every_interval() -> None:
    inter = plus_intersection()
    aset = build_action_set(inter, 4)
    ctrl = MaxPressure(MaxPressureSettings(min_green_s=10, decision_interval_s=5))
    ctrl.reset(NetworkModel("hand", {inter.id: inter}), {inter.id: aset}, seed=0)
    snap = snapshot_for(inter, lane_queues={"E2C_0": 9})
    start = 100.0  # the NS-through green began here

    def decide(t: float, may_switch: bool = True) -> dict[str, int]:
        status = SignalStatus(
            NS_THROUGH, Stage.GREEN, t - start, may_switch, aset.successors(NS_THROUGH)
        )
        return dict(ctrl.decide(t, {inter.id: Observation(snap, status)}))

    assert decide(109.0) == {}  # before the minimum green
    assert decide(110.0) == {inter.id: EW_THROUGH}  # epoch 0
    assert decide(111.0) == {}  # the same epoch is not decided twice
    assert decide(115.0, may_switch=False) == {}  # epoch 1, but the shield holds the green
    assert decide(116.0) == {inter.id: EW_THROUGH}  # ... so it stays due
    assert decide(117.0) == {}
    assert decide(120.0) == {inter.id: EW_THROUGH}  # epoch 2


def test_settings_are_validated() -> None:
    with pytest.raises(ConfigError):
        MaxPressureSettings(min_green_s=0.5)
    with pytest.raises(ConfigError):
        MaxPressureSettings(decision_interval_s=0)


def test_per_movement_pressure_counts_a_lane_once_per_green_movement() -> None:
    inter = plus_intersection()
    aset = build_action_set(inter, 4)
    snap = snapshot_for(inter, lane_queues={"N2C_0": 6})
    snap = _with_downstream(snap, inter, C2S_0=4)
    through = aset.actions[NS_THROUGH]
    per_lane = pressure(inter, snap, through, count="present", upstream_share="none")
    per_move = pressure(
        inter, snap, through, count="present", upstream_share="none", per_movement=True
    )
    # N2C_0 carries right (to W, 0 downstream) and straight (to S, 4 downstream)
    assert per_lane == pytest.approx(6 - (0 + 4) / 2)
    assert per_move == pytest.approx((6 - 0) + (6 - 4))

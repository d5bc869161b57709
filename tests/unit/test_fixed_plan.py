"""Fixed-time plans: Webster's cycle, proportional splits, minimums, the cycle itself."""

from __future__ import annotations

import itertools
import math

import pytest
from _hand_made import plus_intersection, snapshot_for
from _shield_fixtures import plus

from crosslight.control.actions import Action, ActionSet, build_action_set
from crosslight.control.base import Observation, Stage
from crosslight.control.fixed import (
    FixedTime,
    FixedTimeSettings,
    change_lost_time_s,
    default_sequence,
    phase_lane_flows,
    split_greens,
    webster_cycle_s,
    webster_plan,
)
from crosslight.control.shield import Shield
from crosslight.control.timing import change_interval, signal_timing
from crosslight.model.topology import NetworkModel


def test_webster_formula() -> None:
    # Webster (1958): L = 16 s, Y = 0.5 -> C0 = (24 + 5) / 0.5 = 58 s
    assert webster_cycle_s(16.0, 0.5) == pytest.approx(58.0)
    assert webster_cycle_s(10.0, 1.0) == math.inf


def test_split_is_proportional_and_respects_minimums() -> None:
    assert split_greens(60.0, [0.1, 0.2, 0.3], [5, 5, 5]) == pytest.approx([10, 20, 30])
    # the first phase is held at its minimum, the rest of the green splits 2:3
    greens = split_greens(60.0, [0.01, 0.2, 0.3], [15, 5, 5])
    assert greens == pytest.approx([15, 18, 27])
    assert split_greens(10.0, [0.1, 0.1], [8, 8]) == [8, 8]  # all at minimum: the cycle grows


def test_default_sequence_of_nema_4_is_the_ring_order() -> None:
    assert default_sequence(build_action_set(plus_intersection(), 4)) == (0, 1, 2, 3)


def test_webster_plan_on_a_plus() -> None:
    inter = plus_intersection()
    aset = build_action_set(inter, 4)
    heavy_ew = {f"{leg}2C_0": 600.0 for leg in "EW"}
    settings = FixedTimeSettings(lane_flow_vph=90.0, lane_flows_vph=heavy_ew)
    plan = webster_plan(inter, aset, settings)
    assert plan.sequence == (0, 1, 2, 3)
    y = [90 / 1800, 90 / 1800, 90 / 1800, 600 / 1800]
    assert plan.flow_ratios == pytest.approx(y)
    c0 = webster_cycle_s(plan.lost_time_s, sum(y))
    assert plan.webster_cycle_s == pytest.approx(min(120.0, max(60.0, c0)))
    walk_min = 7 + math.ceil(12.8 / 1.07)  # WALK + clearance of the 12.8 m crosswalks
    assert plan.greens_s[1] >= walk_min and plan.greens_s[3] >= walk_min
    assert plan.greens_s[3] > plan.greens_s[1]  # the heavy through gets the larger share
    assert plan.greens_s[0] >= 5 and plan.greens_s[2] >= 5
    assert plan.cycle_s == pytest.approx(sum(plan.greens_s) + plan.lost_time_s)


def _drive(inter, aset, ctrl, steps: int) -> list[tuple[int, Stage]]:  # type: ignore[no-untyped-def]
    shield = Shield(inter, aset)
    ctrl.reset(NetworkModel("hand", {inter.id: inter}), {inter.id: aset}, seed=1)
    out = []
    for t in range(steps):
        snap = snapshot_for(inter, time=float(t))
        status = shield.status(float(t))
        proposal = ctrl.decide(float(t), {inter.id: Observation(snap, status)}).get(inter.id)
        shield.step(float(t), proposal, snap)
        after = shield.status(float(t))
        out.append((after.action, after.stage))
    return out


def test_fixed_time_repeats_its_cycle_exactly_through_the_shield() -> None:
    inter = plus()
    aset = build_action_set(inter, 4)
    ctrl = FixedTime()
    trace = _drive(inter, aset, ctrl, 900)
    plan = ctrl.plans[inter.id]
    # every green run (start-up and the cut-off last one aside) is its planned split
    runs: list[tuple[int, int]] = []
    prev_green = False
    for action, stage in trace:
        is_green = stage is Stage.GREEN
        if is_green and prev_green and runs and runs[-1][0] == action:
            runs[-1] = (action, runs[-1][1] + 1)
        elif is_green:
            runs.append((action, 1))
        prev_green = is_green
    full = runs[1:-1]  # the first green starts at start-up, the last is cut by the end
    assert [a for a, _ in full[:8]] == [1, 2, 3, 0, 1, 2, 3, 0]
    for action, seconds in full:
        assert seconds == plan.green_of(action), (action, seconds)
    # and every cycle has the same length, changes included
    starts = [t for t in range(1, len(trace)) if trace[t][1] is Stage.GREEN
              and trace[t - 1][1] is not Stage.GREEN and trace[t][0] == 1]  # fmt: skip
    lengths = {b - a for a, b in itertools.pairwise(starts)}
    assert len(lengths) == 1


def test_lost_time_is_the_change_intervals_the_shield_shows() -> None:
    inter = plus_intersection()
    aset = build_action_set(inter, 4)
    cfg = FixedTimeSettings().shield
    timing = signal_timing(inter, cfg)
    sequence = default_sequence(aset)
    expected = 0.0
    for a, b in itertools.pairwise((*sequence, sequence[0])):
        change = change_interval(inter, aset.actions[a].green, aset.actions[b].green, timing, cfg)
        assert change.yellow_s > 0  # every change of NEMA-4 ends some green
        expected += cfg.steps(change.yellow_s) + cfg.steps(change.all_red_s)
    assert change_lost_time_s(inter, aset, sequence, timing, cfg) == pytest.approx(expected)
    assert webster_plan(inter, aset, FixedTimeSettings()).lost_time_s == pytest.approx(expected)
    # a change that ends no green shows no yellow and costs nothing; one phase, no change
    assert change_lost_time_s(inter, aset, (1, 1), timing, cfg) == 0.0
    assert change_lost_time_s(inter, aset, (1,), timing, cfg) == 0.0


def test_a_phase_without_vehicle_flow_counts_as_lost_time() -> None:
    """Only the east-west through carries vehicles: the other three phases' greens are time
    no vehicle can use, so Webster's cycle counts them with the changes."""
    inter = plus_intersection()
    aset = build_action_set(inter, 4)
    heavy_ew = {f"{leg}2C_0": 900.0 for leg in "EW"}
    plan = webster_plan(inter, aset, FixedTimeSettings(lane_flow_vph=0.0, lane_flows_vph=heavy_ew))
    assert plan.flow_ratios == pytest.approx([0.0, 0.0, 0.0, 0.5])
    idle = sum(plan.greens_s[:3])  # the three phases without flow, at their minimums
    expected = webster_cycle_s(plan.lost_time_s + idle, 0.5)
    assert plan.webster_cycle_s == pytest.approx(min(120.0, max(60.0, expected)))
    assert plan.webster_cycle_s > webster_cycle_s(plan.lost_time_s, 0.5)
    rest = round(plan.webster_cycle_s - plan.lost_time_s - idle)  # the through gets the rest
    assert plan.greens_s[3] == pytest.approx(min(FixedTimeSettings().shield.max_green_s, rest))


def test_a_lane_asks_its_flow_of_the_phases_that_give_it_priority() -> None:
    """NEMA-4's left lane is protected in the lefts phase and permissive beside the through:
    the protected phase is sized for it, the through phase for the through lane alone."""
    inter = plus_intersection()
    aset = build_action_set(inter, 4)
    flows = {"N2C_1": 500.0, "N2C_0": 100.0, "S2C_1": 500.0, "S2C_0": 100.0}
    settings = FixedTimeSettings(lane_flow_vph=50.0, lane_flows_vph=flows)
    sequence = default_sequence(aset)
    names = [aset.actions[a].name for a in sequence]
    asked = dict(zip(names, phase_lane_flows(inter, aset, sequence, settings), strict=True))
    assert asked["NS-lefts"] == {"N2C_1": 500.0, "S2C_1": 500.0}
    assert asked["NS-through"] == {"N2C_0": 100.0, "S2C_0": 100.0}  # the lefts only permissive
    plan = webster_plan(inter, aset, settings)
    y = dict(zip(names, plan.flow_ratios, strict=True))
    assert y["NS-lefts"] == pytest.approx(500 / 1800)
    assert y["NS-through"] == pytest.approx(100 / 1800)


def test_a_lane_kept_green_across_two_phases_splits_its_flow_between_them() -> None:
    """A program whose first two phases both give the west approach's lanes priority (the
    west road runs on while the east one stops): the west lanes' flow is served over both,
    so each phase is sized for half of it, not the whole of it twice."""
    inter = plus_intersection()
    west = {k.index for k in inter.links if k.from_lane.startswith("W2C")}
    east = {k.index for k in inter.links if k.from_lane.startswith("E2C")}
    north = {k.index for k in inter.links if k.from_lane.startswith(("N2C", "S2C"))}

    def state(priority: set[int]) -> str:
        return "".join("G" if i in priority else "r" for i in range(inter.n_links))

    actions = (
        Action("EW", state(west | east)),
        Action("W-only", state(west)),
        Action("NS", state(north)),
    )
    allowed = tuple(tuple(b == a or b == (a + 1) % 3 for b in range(3)) for a in range(3))
    aset = ActionSet("program", actions, allowed)
    settings = FixedTimeSettings(
        lane_flow_vph=0.0, lane_flows_vph={"W2C_0": 600.0, "E2C_0": 200.0, "N2C_0": 300.0}
    )
    asked = phase_lane_flows(inter, aset, (0, 1, 2), settings)
    assert asked[0]["W2C_0"] == asked[1]["W2C_0"] == pytest.approx(300.0)
    assert asked[0]["E2C_0"] == pytest.approx(200.0) and asked[2]["N2C_0"] == pytest.approx(300)
    plan = webster_plan(inter, aset, settings)
    assert plan.flow_ratios == pytest.approx([300 / 1800, 300 / 1800, 300 / 1800])

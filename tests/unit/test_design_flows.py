"""Design flows of the fixed-time plan: stop-line counts read back, busiest hour per
intersection, in veh/h."""

from __future__ import annotations

from pathlib import Path

import pytest
from _hand_made import plus_intersection, t_intersection

from crosslight.experiment.design_flows import (
    LaneCount,
    busiest_hour_flows,
    design_flows,
    read_stop_line_counts,
)
from crosslight.experiment.intersections import detector_id, stop_line_lanes
from crosslight.model.topology import NetworkModel


def _counts(lane_counts: dict[str, list[int]], interval: float = 900.0) -> list[LaneCount]:
    return [
        LaneCount(lane, k * interval, (k + 1) * interval, n)
        for lane, series in lane_counts.items()
        for k, n in enumerate(series)
    ]


def test_the_busiest_hour_of_the_intersection_sets_every_lane_s_flow() -> None:
    # 6 quarter hours; the intersection's busiest hour is quarters 1-4 (10+60+50+40 = 160
    # vehicles on "a", 5+5+5+5 on "b"); "b" alone peaks earlier, which does not count
    counts = _counts({"a": [0, 10, 60, 50, 40, 0], "b": [30, 5, 5, 5, 5, 0]})
    flows = busiest_hour_flows(counts)
    assert flows == pytest.approx({"a": 160.0, "b": 20.0})


def test_a_day_shorter_than_an_hour_is_its_own_peak() -> None:
    counts = [LaneCount("a", 0.0, 600.0, 50), LaneCount("b", 0.0, 600.0, 0)]
    assert busiest_hour_flows(counts) == pytest.approx({"a": 300.0, "b": 0.0})


def test_equal_hours_take_the_first_and_no_counts_give_no_flows() -> None:
    counts = _counts({"a": [10, 10, 10, 10, 10]})
    assert busiest_hour_flows(counts) == pytest.approx({"a": 40.0})
    assert busiest_hour_flows([]) == {}


def test_counts_are_read_per_lane_from_sumo_s_detector_output(tmp_path: Path) -> None:
    plus, tee = plus_intersection("P"), t_intersection("T")
    network = NetworkModel("hand", {"P": plus, "T": tee})
    p_lanes, t_lanes = stop_line_lanes(plus), stop_line_lanes(tee)
    rows = [
        (detector_id("veh", "P", 0), 0, 900, 12),
        (detector_id("veh", "P", 0), 900, 1800, 30),
        (detector_id("veh", "P", 1), 900, 1800, 6),
        (detector_id("veh", "T", len(t_lanes) - 1), 0, 900, 9),
        (detector_id("ped", "P", 0), 0, 900, 99),  # a crosswalk counter: not a lane
        ("someone.else", 0, 900, 77),
    ]
    (tmp_path / "detectors.xml").write_text(
        "<detector>\n"
        + "".join(
            f'  <interval begin="{b:.2f}" end="{e:.2f}" id="{i}" nVehContrib="{n}" '
            f'flow="0" occupancy="0"/>\n'
            for i, b, e, n in rows
        )
        + "</detector>\n",
        encoding="utf-8",
    )
    counts = read_stop_line_counts(tmp_path / "detectors.xml", network)
    assert sorted((c.lane, c.begin_s, c.vehicles) for c in counts["P"]) == sorted(
        [(p_lanes[0], 0.0, 12), (p_lanes[0], 900.0, 30), (p_lanes[1], 900.0, 6)]
    )
    assert [(c.lane, c.vehicles) for c in counts["T"]] == [(t_lanes[-1], 9)]
    flows = design_flows(tmp_path / "detectors.xml", network)
    # P's day is half an hour: its whole day, 42 and 6 vehicles in 1,800 s
    assert flows[p_lanes[0]] == pytest.approx(84.0)
    assert flows[p_lanes[1]] == pytest.approx(12.0)
    assert flows[t_lanes[-1]] == pytest.approx(36.0)

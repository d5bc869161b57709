"""The signal monitor's rules on a hand-made right-of-way table (no SUMO).

Three links at one junction: 0 a through, 1 the opposing left turn (a foe of 0 that must give
way to it), 2 a crossing road's through (a foe of both that gives way to neither).
"""

from __future__ import annotations

from pathlib import Path

import pytest

from crosslight.control.signal_monitor import (
    LatchMode,
    MonitorConfig,
    MonitorKind,
    SignalHeadMonitor,
    SignalMonitor,
)
from crosslight.errors import ConfigError, NetworkError
from crosslight.model.right_of_way import (
    JunctionRequest,
    LinkRow,
    SignalRightOfWay,
    read_right_of_way,
)


def _row(foes: list[int], yields_to: list[int], n: int = 3) -> tuple[str, str]:
    def bits(ones: list[int]) -> str:
        return "".join("1" if j in ones else "0" for j in reversed(range(n)))

    return bits(foes), bits(yields_to)


def _right_of_way(unknown: tuple[int, ...] = (), pedestrian: int | None = None) -> SignalRightOfWay:
    table = [_row([1, 2], []), _row([0, 2], [0]), _row([0, 1], [])]
    request = JunctionRequest(tuple(f for f, _ in table), tuple(r for _, r in table))
    rows = tuple(() if i in unknown else (LinkRow("J", i),) for i in range(3))
    ped = tuple(i == pedestrian for i in range(3))
    return SignalRightOfWay("T", 3, rows, ped, {"J": request}, shortest_yellow_s=4.0)


def _head(config: MonitorConfig | None = None, **kw: object) -> SignalHeadMonitor:
    head = SignalHeadMonitor(_right_of_way(**kw), config or MonitorConfig())  # type: ignore[arg-type]
    assert head.check(0.0, "rrr") == []
    return head


def test_the_request_bits_read_right_to_left() -> None:
    request = JunctionRequest(("010", "001"), ("000", "001"))
    assert request.is_foe(0, 1) and request.is_foe(1, 0) and not request.is_foe(0, 2)
    assert request.yields(1, 0) and not request.yields(0, 1)


@pytest.mark.parametrize(
    ("state", "kind"),
    [
        ("GGr", MonitorKind.CONFLICT),  # the left turn has priority too: nobody gives way
        ("GrG", MonitorKind.CONFLICT),  # crossing throughs
        ("grg", MonitorKind.CONFLICT),  # permissive, but neither yields to the other
        ("yrG", MonitorKind.CONFLICT),  # clearing into a crossing green
        ("Gx", MonitorKind.INVALID),
    ],
)
def test_conflicts_are_caught_and_latch(state: str, kind: MonitorKind) -> None:
    head = _head()
    events = head.check(1.0, state)
    assert [e.kind for e in events] == [kind] and head.latched and head.latched_at == 1.0
    assert events[0].previous == "rrr" and events[0].state == state
    assert head.check(2.0, "rrr") == []  # latched: no more checking


@pytest.mark.parametrize("state", ["Ggr", "Gyr", "rgr", "Grr"])
def test_a_foe_that_gives_way_in_a_permissive_state_is_compatible(state: str) -> None:
    assert _head().check(1.0, state) == []


def test_every_green_ends_through_a_long_enough_yellow() -> None:
    head = _head()
    assert head.check(1.0, "Grr") == []
    events = head.check(2.0, "rrr")
    assert [e.kind for e in events] == [MonitorKind.SKIPPED_YELLOW] and events[0].links == (0,)
    head = _head()
    head.check(1.0, "Grr")
    head.check(5.0, "yrr")
    events = head.check(7.0, "rrr")  # 2 s of yellow < 2.7 s
    assert [e.kind for e in events] == [MonitorKind.SHORT_YELLOW]
    head = _head()
    for t, s in ((1.0, "Grr"), (5.0, "yrr"), (8.0, "rrr"), (10.0, "rrG")):
        assert head.check(t, s) == [], (t, s)


def test_a_change_seen_before_is_judged_again_by_its_own_yellow_time() -> None:
    """The monitor remembers what each change means (a program repeats its cycle); the
    yellow's duration is still measured every time."""
    head = _head()
    cycle = ((1.0, "Grr"), (5.0, "yrr"), (8.0, "rrr"))  # 3 s of yellow
    for t0 in (0.0, 10.0, 20.0):
        for t, s in cycle:
            assert head.check(t0 + t, s) == [], (t0 + t, s)
    assert head.check(31.0, "Grr") == [] and head.check(35.0, "yrr") == []
    events = head.check(37.0, "rrr")  # the same change after 2 s of yellow
    assert [(e.kind, e.links, e.previous) for e in events] == [
        (MonitorKind.SHORT_YELLOW, (0,), "yrr")
    ]
    assert head.latched_at == 37.0


def test_a_program_with_a_shorter_yellow_lowers_the_floor() -> None:
    row = _right_of_way()
    short = SignalRightOfWay(row.tls_id, 3, row.rows, row.pedestrian, row.requests, 2.0)
    head = SignalHeadMonitor(short, MonitorConfig())
    assert head.min_yellow_s == 2.0
    for t, s in ((0.0, "rrr"), (1.0, "Grr"), (5.0, "yrr"), (7.0, "rrr")):
        assert head.check(t, s) == []


def test_a_crossing_link_needs_no_yellow() -> None:
    head = _head(pedestrian=2)
    assert head.check(1.0, "rrG") == [] and head.check(2.0, "rrr") == []


def test_an_unknown_link_conflicts_with_every_active_link() -> None:
    head = _head(unknown=(2,))
    assert head.check(1.0, "rrG") == []  # alone it conflicts with nothing
    events = head.check(2.0, "grG")
    assert [e.kind for e in events] == [MonitorKind.UNKNOWN_LINK] and events[0].links == (0, 2)


def test_latch_states_flash_or_all_red() -> None:
    head = _head()
    head.check(1.0, "GGr")
    assert head.latch_state(1.0) == "ooo" and head.latch_state(500.0) == "ooo"
    head = _head(MonitorConfig(latch=LatchMode.ALL_RED))
    head.check(1.0, "GGr")
    assert head.latch_state(1.0) == "yyr" and head.latch_state(3.5) == "yyr"
    assert head.latch_state(4.0) == "rrr" and head.latch_state(900.0) == "rrr"


class _Display:
    def __init__(self, states: dict[str, str]) -> None:
        self.states = states
        self.sets: list[tuple[str, str]] = []

    def signal_state(self, tls_id: str) -> str:
        return self.states[tls_id]

    def set_signal_state(self, tls_id: str, state: str) -> None:
        self.sets.append((tls_id, state))
        self.states[tls_id] = state


def test_the_network_monitor_drives_a_latched_signal_and_summarises() -> None:
    monitor = SignalMonitor({"T": _right_of_way()}, ["T"])
    display = _Display({"T": "rrr"})
    assert monitor.start(display, 0.0) == []
    display.states["T"] = "GGr"
    events = monitor.step(display, 1.0)
    assert [e.kind for e in events] == [MonitorKind.CONFLICT] and monitor.latched("T")
    assert display.sets == [("T", "ooo")]
    display.states["T"] = "Grr"  # somebody sends again: the monitor puts it back
    assert monitor.step(display, 2.0) == [] and display.states["T"] == "ooo"
    summary = monitor.summary()
    assert summary["latches"][0]["tls_id"] == "T" and summary["latches"][0]["time"] == 1.0
    assert summary["latches"][0]["events"][0]["kind"] == "conflicting_greens"
    assert summary["violations_by_kind"] == {"conflicting_greens": 1}


def test_bad_input_is_one_clear_error(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="no traffic light 'X'"):
        SignalMonitor({"T": _right_of_way()}, ["X"])
    bad = tmp_path / "bad.net.xml"
    bad.write_text("<net><junction")
    with pytest.raises(NetworkError, match="right-of-way"):
        read_right_of_way(bad)


@pytest.mark.parametrize("state", ["Gg", "gG", "gg"])
def test_foes_that_each_give_way_to_the_other_cannot_share_a_green(state: str) -> None:
    # netconvert makes both brake where its program never greens them together (split
    # phases): SUMO has no rule for which goes first, and lets both go (a Sunnyvale crash)
    request = JunctionRequest(*zip(_row([1], [1], 2), _row([0], [0], 2), strict=True))
    rows = ((LinkRow("J", 0),), (LinkRow("J", 1),))
    table = SignalRightOfWay("T", 2, rows, (False, False), {"J": request}, 4.0)
    head = SignalHeadMonitor(table, MonitorConfig())
    assert head.check(0.0, "rr") == []
    assert [e.kind for e in head.check(1.0, state)] == [MonitorKind.CONFLICT]
    # a stop first ('s', netconvert's right turn on red) sorts them out: compatible
    stop = SignalHeadMonitor(table, MonitorConfig())
    assert stop.check(0.0, "rr") == [] and stop.check(1.0, "Gs") == []


def _one_sided_head() -> SignalHeadMonitor:
    """Two links where only link 0's row marks link 1 as a foe and neither must give way by
    ``response``: netconvert's table for a bicycle's left turn from the outer lane against
    the opposing left turn, which its own programs show together."""
    request = JunctionRequest(("10", "00"), ("00", "00"))
    rows = ((LinkRow("J", 0),), (LinkRow("J", 1),))
    right_of_way = SignalRightOfWay("T", 2, rows, (False, False), {"J": request}, 4.0)
    head = SignalHeadMonitor(right_of_way, MonitorConfig())
    assert head.check(0.0, "rr") == []
    return head


def test_the_side_that_looks_out_for_a_foe_gives_way_to_it() -> None:
    request = JunctionRequest(("10", "00"), ("00", "00"))
    assert request.watches(0, 1) and not request.watches(1, 0)
    both = JunctionRequest(("10", "01"), ("00", "00"))  # each marks the other: nobody watches
    assert not both.watches(0, 1) and not both.watches(1, 0)
    ruled = JunctionRequest(("10", "00"), ("00", "01"))  # response decides: not a watch
    assert not ruled.watches(0, 1)


@pytest.mark.parametrize(("state", "latches"), [("gg", False), ("gG", False), ("Gg", True),
                                                ("GG", True), ("yG", False)])  # fmt: skip
def test_a_one_sided_foe_is_compatible_only_while_the_watching_side_is_permissive(
    state: str, latches: bool
) -> None:
    head = _one_sided_head()
    events = head.check(1.0, state)
    assert head.latched is latches
    assert [e.kind for e in events] == ([MonitorKind.CONFLICT] if latches else [])

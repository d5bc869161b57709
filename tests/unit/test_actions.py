"""Action sets: NEMA structure, the documented transition tables, program sets, the check."""

from __future__ import annotations

import re
from dataclasses import replace
from pathlib import Path

import pytest
from _hand_made import five_leg, one_way_plus, shared_lane_plus
from _shield_fixtures import plus, tee

from crosslight.control.actions import (
    NEMA_NAMES,
    Action,
    ActionSet,
    build_action_set,
    check_action_set,
    is_yellow_trap,
    partial_lanes,
    program_action_set,
    shared_left_lanes,
)
from crosslight.errors import ConfigError
from crosslight.model.topology import Intersection, ProgramPhase, Turn

DOC = Path(__file__).resolve().parents[2] / "docs" / "transitions.md"


def _documented_tables() -> dict[str, list[tuple[str, list[bool]]]]:
    tables: dict[str, list[tuple[str, list[bool]]]] = {}
    current = None
    for line in DOC.read_text().splitlines():
        heading = re.match(r"^## (nema-\d)\s*$", line)
        if heading:
            current = heading.group(1)
            tables[current] = []
            continue
        if line.startswith("## "):
            current = None
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if current and line.startswith("| a") and all(c in "x." for c in cells[1:]):
            tables[current].append((cells[0], [c == "x" for c in cells[1:]]))
    return tables


@pytest.mark.parametrize("n", [4, 6, 8])
def test_code_table_equals_documented_table(n: int) -> None:
    documented = _documented_tables()[f"nema-{n}"]
    action_set = build_action_set(plus(), n)
    assert action_set.name == f"nema-{n}"
    assert [row for _, row in documented] == [list(r) for r in action_set.allowed]
    assert [label for label, _ in documented] == [
        f"a{k + 1} {name}" for k, name in enumerate(NEMA_NAMES[n])
    ]


def test_paper_constraints_hold_in_nema_8() -> None:
    allowed = build_action_set(plus(), 8).allowed

    def forbidden(a: int, *bs: int) -> bool:  # the paper's 1-based numbering
        return all(not allowed[a - 1][b - 1] for b in bs)

    assert forbidden(1, 5, 6, 7, 8)
    assert forbidden(5, 1, 2, 3, 4)
    assert forbidden(2, 5) and forbidden(3, 5)
    assert forbidden(5, 1) and forbidden(7, 1)


@pytest.mark.parametrize("n", [4, 6, 8, None])
def test_hand_made_plus_sets_pass_the_check(n: int | None) -> None:
    inter = plus()
    action_set = build_action_set(inter, n)
    assert check_action_set(inter, action_set) == []
    assert action_set.note == ""


def test_nema_4_movements_and_walks() -> None:
    inter = plus()  # links per approach N, E, S, W: right, straight, left; crosswalks 12..15
    s = build_action_set(inter, 4)
    ns_through = s.actions[s.index("NS-through")].green
    # straights priority, rights and lefts permissive, crosswalks over E and W legs WALK
    assert ns_through == "gGg" + "rrr" + "gGg" + "rrr" + "rGrG"
    assert s.actions[s.index("NS-lefts")].green == "rrGrrrrrGrrrrrrr"
    ew_through = s.actions[s.index("EW-through")].green
    assert ew_through[12:] == "GrGr"  # people crossing the N and S legs walk east-west


def test_nema_8_single_approach_phase_walks_only_where_no_priority_crosses() -> None:
    s = build_action_set(plus(), 8)
    green = s.actions[s.index("N-left+through")].green
    assert green[:3] == "gGG" and set(green[3:12]) == {"r"}
    assert green[12:] == "rrrG"  # only the W leg: the N left crosses the E leg


def test_every_nema_table_is_free_of_yellow_traps_and_connected() -> None:
    inter = plus()
    for n in (4, 6, 8):
        s = build_action_set(inter, n)
        for a in range(n):
            for b in s.successors(a):
                assert not (
                    b != a and is_yellow_trap(inter, s.actions[a].green, s.actions[b].green)
                )


def test_yellow_trap_is_detected() -> None:
    inter = plus()
    s = build_action_set(inter, 8)
    ns = s.actions[s.index("NS-through")].green  # S left permissive against N through
    n_only = s.actions[s.index("N-left+through")].green
    assert is_yellow_trap(inter, ns, n_only)
    assert not s.allowed[s.index("NS-through")][s.index("N-left+through")]


def test_t_intersection_uses_its_program() -> None:
    inter = tee()
    s = build_action_set(inter, 8)
    assert s.name == "program" and "'+'" in s.note
    assert len(s) == 4  # through, lefts per axis; the crossing-clearance phase merges
    assert check_action_set(inter, s) == []


def test_program_merges_walk_and_clearance_phases() -> None:
    inter = plus()
    s = program_action_set(inter)
    assert s.actions[0].green == inter.program[0].state  # WALK kept from the first phase
    assert all(row == (True,) * len(s) for row in s.allowed)


def test_program_conflicting_priority_greens_are_made_permissive() -> None:
    inter = plus()
    bad = "G" * 12 + "rrrr"
    s = program_action_set(replace(inter, program=(ProgramPhase(bad, 10),)))
    assert "permissive" in s.note
    assert not [p for p in check_action_set(inter, s) if "conflicting" in p]


def test_no_green_phase_is_an_error() -> None:
    inter = replace(plus(), program=(ProgramPhase("y" * 16, 3),))
    with pytest.raises(ConfigError):
        build_action_set(inter, None)


def test_check_reports_conflicts_and_missing_links() -> None:
    inter = plus()
    s = ActionSet(
        "bad",
        (Action("x", "GGGGGGrrrrrrrrrr"), Action("y", "rrrrrrrrrrrrrrrr")),
        ((True, True), (True, True)),
    )
    problems = check_action_set(inter, s)
    assert any("conflicting priority greens" in p for p in problems)
    fine = ActionSet("fine", (Action("x", "rrGrrrrrGrrrrrrr"),), ((True,),))
    problems = check_action_set(inter, fine)
    assert "vehicle link 0 is green in no action" in problems
    assert "crossing link 12 is green in no action" in problems
    part = ActionSet("part", (Action("x", "rGrrrrrrrrrrrrrr"),), ((True,),))
    assert any("greens only part of lane N2P_0" in p for p in check_action_set(inter, part))


def test_check_reports_unreachable_actions() -> None:
    inter = plus()
    s = build_action_set(inter, 4)
    one_way = tuple(tuple(a == b for b in range(4)) for a in range(4))
    assert "some action cannot be reached from some other" in check_action_set(
        inter, replace(s, allowed=one_way)
    )


def test_action_set_validation_and_helpers() -> None:
    with pytest.raises(ConfigError):
        ActionSet("x", (Action("a", "G"),), ((False,),))
    with pytest.raises(ConfigError):
        Action("a", "Gy")
    with pytest.raises(ConfigError):
        build_action_set(plus(), 5)
    s = build_action_set(plus(), 4)
    assert s.successors(0) == (0, 1)
    assert s.successors(3) == (0, 1, 3)


# --- lane-aware sets on hand-made junctions -------------------------------------------------


def _walks(inter: Intersection, state: str) -> str:
    """``state`` with WALK on every crosswalk no priority green conflicts with."""
    chars = list(state)
    for cw in inter.crosswalks:
        if all(
            not (state[v] == "G" and inter.foes[p][v]) for p in cw.links for v in range(len(state))
        ):
            for p in cw.links:
                chars[p] = "G"
    return "".join(chars)


def _with_program(inter: Intersection, *states: str) -> Intersection:
    phases = []
    for state in (_walks(inter, s) for s in states):
        phases += [ProgramPhase(state, 30), ProgramPhase(state.replace("G", "y"), 3)]
    return replace(inter, program=tuple(phases))


def _assert_lane_complete(inter: Intersection, action_set: ActionSet) -> None:
    assert check_action_set(inter, action_set) == []
    for action in action_set.actions:
        assert partial_lanes(inter, action.green) == [], action


def test_exclusive_left_lanes_keep_the_protected_left_phases() -> None:
    inter = plus()
    assert shared_left_lanes(inter) == {}
    for n in (4, 8):
        action_set = build_action_set(inter, n)
        assert "NS-lefts" in [a.name for a in action_set.actions]
        _assert_lane_complete(inter, action_set)


@pytest.mark.parametrize("n", [4, 6, 8])
def test_shared_left_through_lanes_run_lefts_permissive(n: int) -> None:
    inter = shared_lane_plus()
    assert sorted(shared_left_lanes(inter)) == [0, 1, 2, 3]
    action_set = build_action_set(inter, n)
    names = [a.name for a in action_set.actions]
    assert action_set.name == f"nema-{n}"
    assert "NS-lefts" not in names and "EW-lefts" not in names
    assert "NS-through" in names and "EW-through" in names
    through = action_set.actions[action_set.index("NS-through")].green
    lefts = [lk.index for lk in inter.links if lk.turn is Turn.LEFT]
    ns = {"N", "S"}
    assert all(
        through[i] == "g"
        for i in lefts
        if inter.approaches[inter.links[i].approach or 0].compass in ns
    )
    _assert_lane_complete(inter, action_set)
    if n == 4:
        assert len(action_set) == 2
        assert "share a lane" in action_set.note
        assert action_set.successors(0) == (0, 1) and action_set.successors(1) == (0, 1)


def test_program_left_clearance_over_a_shared_lane_is_dropped() -> None:
    inter = shared_lane_plus()
    through_ns = "".join(
        ("G" if lk.turn is Turn.STRAIGHT else "g")
        if not lk.is_pedestrian and inter.approaches[lk.approach or 0].compass in "NS"
        else "r"
        for lk in inter.links
    )
    through_ew = "".join(
        ("G" if lk.turn is Turn.STRAIGHT else "g")
        if not lk.is_pedestrian and inter.approaches[lk.approach or 0].compass in "EW"
        else "r"
        for lk in inter.links
    )
    # netconvert's short protected-left phase after each through: lefts only of shared lanes
    lefts_ns = "".join(
        "G" if lk.turn is Turn.LEFT and c != "r" else "r"
        for lk, c in zip(inter.links, through_ns, strict=True)
    )
    inter = _with_program(inter, through_ns, lefts_ns, through_ew)
    action_set = program_action_set(inter)
    greens = [a.green for a in action_set.actions]
    assert lefts_ns not in greens
    _assert_lane_complete(inter, action_set)


def test_partly_green_lane_is_completed_when_nothing_conflicts() -> None:
    inter = shared_lane_plus()
    north = [lk.index for lk in inter.links if not lk.is_pedestrian and lk.approach == 0]
    # a phase for the north approach that forgot its right turn: nothing else is green
    state = "".join("G" if i in north[1:] else "r" for i in range(inter.n_links))
    inter = _with_program(inter, state)
    action_set = program_action_set(inter)
    first = action_set.actions[0].green
    assert first[north[0]] == "g"
    assert "lanes completed" in action_set.note
    _assert_lane_complete(inter, action_set)


def test_t_junction_program_set_is_lane_complete() -> None:
    inter = tee()
    action_set = build_action_set(inter, 4)
    assert action_set.name == "program"
    _assert_lane_complete(inter, action_set)


def test_one_way_plus_falls_back_to_a_lane_complete_program_set() -> None:
    inter = one_way_plus()
    assert {a.compass for a in inter.approaches} == {"N", "S", "W"}
    ns = "".join(
        ("G" if lk.turn is Turn.STRAIGHT else "g")
        if not lk.is_pedestrian and inter.approaches[lk.approach or 0].compass in "NS"
        else "r"
        for lk in inter.links
    )
    w = "".join(
        "G" if not lk.is_pedestrian and inter.approaches[lk.approach or 0].compass == "W" else "r"
        for lk in inter.links
    )
    inter = _with_program(inter, ns, w)
    action_set = build_action_set(inter, 4)
    assert action_set.name == "program"
    assert "need N, E, S and W" in action_set.note
    _assert_lane_complete(inter, action_set)


def test_five_leg_cluster_gets_split_phases_for_unserved_approaches() -> None:
    inter = five_leg()
    first = inter.approaches[0].index
    # a program that serves only the first approach: every other one needs a split phase
    state = "".join(
        "G" if not lk.is_pedestrian and lk.approach == first else "r" for lk in inter.links
    )
    inter = _with_program(inter, state)
    action_set = build_action_set(inter, 4)
    assert action_set.name == "program"
    assert action_set.note.count("split phase added") == 4
    # every crosswalk is crossed by some priority green of each split phase: a WALK-only phase
    assert len(action_set) == 6
    assert "pedestrian-only phase" in action_set.note
    _assert_lane_complete(inter, action_set)


def test_a_stop_first_turn_beside_a_green_without_priority_is_left_red() -> None:
    """netconvert may show 's' (go after stopping) beside a green where each gives way to
    the other; an action set serves 's' as a plain green without the stop, so it stays red
    in that action (and is served in its own phase)."""
    from _hand_made import plus_intersection

    inter = plus_intersection("C", neighbours=())
    n = inter.n_links
    yields = tuple(tuple((i, j) in ((1, 10), (10, 1)) for j in range(n)) for i in range(n))
    ns = "gGGrrrgGGrrr" + "rrrr"
    ew = "rrrgGGrrrgGG" + "rrrr"
    ns_with_stop = ns[:10] + "s" + ns[11:]
    inter = replace(inter, yields=yields, program=(ProgramPhase(ns_with_stop, 30.0),
                                                   ProgramPhase(ew, 30.0)))  # fmt: skip
    assert inter.neither_has_priority(1, 10)
    action_set = program_action_set(inter)
    served = [a.green[10] for a in action_set.actions]
    assert served[0] == "r" and any(c in "Gg" for c in served[1:])
    assert "left red where they and a green each give way" in action_set.note
    assert check_action_set(inter, action_set) == []

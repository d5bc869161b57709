"""A NEMA dual-ring program joined into the cycle of states it shows (no SUMO)."""

from __future__ import annotations

from crosslight.model.nema import CROSSING_CLEARANCE_S, RingPhase, nema_cycle

# Eight links: 0 NB left, 1 SB through, 2 SB left, 3 NB through, 4 EB left, 5 WB through,
# 6 WB left, 7 EB through; NEMA phases 1-8 on them as usual (1+5 lefts, 2+6 throughs, ...).
_LINK_OF = {1: 0, 6: 1, 5: 2, 2: 3, 3: 4, 8: 5, 7: 6, 4: 7}
PARAMS = {"ring1": "1,2,3,4", "ring2": "5,6,7,8", "barrier2Phases": "2,6", "barrierPhases": "4,8"}


def _phase(name: int, yellow: float = 3.0, red: float = 2.0, extra: str = "") -> RingPhase:
    state = ["r"] * 8
    state[_LINK_OF[name]] = "G"
    return RingPhase(name, "".join(state) + extra, 20.0 + name, yellow, red)


def test_the_rings_run_side_by_side_between_barriers() -> None:
    cycle = nema_cycle([_phase(n) for n in range(1, 9)], PARAMS)
    assert cycle is not None
    greens = [p.state for p in cycle if "y" not in p.state and "G" in p.state]
    # 1+5, 2+6 | 3+7, 4+8
    assert greens == ["GrGrrrrr", "rGrGrrrr", "rrrrGrGr", "rrrrrGrG"]
    assert [p.duration_s for p in cycle if p.state in greens] == [25.0, 26.0, 27.0, 28.0]
    # every change clears: yellow for the ending phases' longest yellow, then their red
    first = [(p.state, p.duration_s) for p in cycle[:3]]
    assert first == [("GrGrrrrr", 25.0), ("yryrrrrr", 3.0), ("rrrrrrrr", 2.0)]
    assert len(cycle) == 12


def test_a_ring_without_a_phase_keeps_its_last_and_the_longest_clearance_counts() -> None:
    phases = [_phase(2, yellow=4.0), _phase(5), _phase(6, red=3.0)]
    phases += [_phase(n) for n in (3, 4, 7, 8)]
    params = {**PARAMS, "ring1": "0,2,3,4"}  # no phase 1: phase 2 runs beside 5, then 6
    cycle = nema_cycle(phases, params)
    assert cycle is not None
    assert [(p.state, p.duration_s) for p in cycle[:7]] == [
        ("rrGGrrrr", 25.0),  # 2+5
        ("rryGrrrr", 3.0),  # 5 ends: its yellow; 2 runs on
        ("rrrGrrrr", 2.0),  # 5's red
        ("rGrGrrrr", 26.0),  # 2+6
        ("ryryrrrr", 4.0),  # both end at the barrier: the longer yellow (2's)
        ("rrrrrrrr", 3.0),  # and the longer red (6's)
        ("rrrrGrGr", 27.0),  # 3+7
    ]


def test_a_protected_turn_that_becomes_permissive_clears_first() -> None:
    left = RingPhase(1, "Gr", 10.0)  # protected left
    through = RingPhase(2, "gG", 30.0)  # the left permissive beside the through
    cycle = nema_cycle(
        [left, through, RingPhase(5, "rr", 1.0), RingPhase(6, "rr", 1.0)],
        {"ring1": "1,2", "ring2": "5,6", "barrier2Phases": "2,6"},
    )
    assert cycle is not None
    assert [p.state for p in cycle][:3] == ["Gr", "yr", "rr"]


def test_a_walk_clears_before_the_vehicles_yellow() -> None:
    phases = [_phase(n, extra="G" if n == 2 else "r") for n in range(1, 9)]
    cycle = nema_cycle(phases, PARAMS, pedestrian=frozenset({8}))
    assert cycle is not None
    states = [(p.state, p.duration_s) for p in cycle]
    walk = states.index(("rGrGrrrrG", 26.0))
    assert states[walk + 1] == ("rGrGrrrrr", CROSSING_CLEARANCE_S)  # WALK off, greens on
    assert states[walk + 2][0] == "ryryrrrrr"  # then the vehicles' yellow


def test_rings_that_cannot_be_read_give_none() -> None:
    phases = [_phase(n) for n in range(1, 9)]
    assert nema_cycle(phases, {}) is None
    assert nema_cycle(phases, {**PARAMS, "ring1": "1,2,9,4"}) is None  # no phase 9
    assert nema_cycle(phases, {**PARAMS, "ring2": "5,x"}) is None

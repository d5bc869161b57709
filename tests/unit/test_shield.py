"""The shield's timing rules and its self-check, step by step on hand-made intersections."""

from __future__ import annotations

import json
from dataclasses import replace

import pytest
from _shield_fixtures import plus, snapshot

from crosslight.control.actions import build_action_set
from crosslight.control.base import Observation, Stage
from crosslight.control.shield import (
    Shield,
    ShieldCheck,
    ShieldConfig,
    TimingProfile,
    ViolationKind,
    intersection_width_m,
    ite_all_red_s,
    ite_yellow_s,
    parse_timing,
    program_change_intervals,
    signal_timing,
)
from crosslight.errors import ConfigError
from crosslight.model.topology import Intersection, ProgramPhase

NS_LEFTS, NS_THROUGH, EW_LEFTS, EW_THROUGH = range(4)


def _short_crosswalks(inter: Intersection, length: float = 3.0) -> Intersection:
    return replace(inter, crosswalks=tuple(replace(c, length_m=length) for c in inter.crosswalks))


def _run(shield: Shield, inter: Intersection, steps: int, start: int = 0) -> list[str]:
    return [shield.step(float(t), None, snapshot(inter, t)) for t in range(start, start + steps)]


def test_timing_formulas() -> None:
    assert ite_yellow_s(13.9) == pytest.approx(1 + 13.9 / 6.1)
    assert ite_yellow_s(5.0) == 3.0 and ite_yellow_s(40.0) == 6.0
    assert ite_all_red_s(12.8, 13.9) == pytest.approx((12.8 + 6.1) / 13.9)
    assert ite_all_red_s(0.0, 30.0) == 1.0 and ite_all_red_s(60.0, 5.0) == 6.0
    assert intersection_width_m(plus()) == pytest.approx(12.8)


@pytest.mark.parametrize(
    "bad",
    [
        {"min_green_s": 0.5},
        {"max_green_s": 3.0},
        {"yellow_s": 2.0},
        {"all_red_s": 7.0},
        {"min_walk_s": 3.0},
        {"ped_clearance_speed_mps": 2.0},
        {"illegal": "ignore"},
        {"step_length_s": 0.0},
    ],
)
def test_config_rejects_bad_values(bad: dict[str, object]) -> None:
    with pytest.raises(ConfigError):
        ShieldConfig(**bad)  # type: ignore[arg-type]


def test_startup_all_red_then_initial_green() -> None:
    inter = plus()
    shield = Shield(inter, build_action_set(inter, 4), initial_action=NS_LEFTS)
    states = _run(shield, inter, 3)
    assert states[0] == states[1] == "r" * 16  # R = (12.8 + 6.1)/13.9 -> 2 steps
    assert states[2] == "rrGrrrrrGrrrrrrr"
    status = shield.status(3.0)
    assert status.stage is Stage.GREEN and status.action == NS_LEFTS
    assert status.legal_next == (0, 1)


def test_min_green_then_yellow_then_all_red_then_green() -> None:
    inter = plus()
    shield = Shield(inter, build_action_set(inter, 4), initial_action=NS_LEFTS)
    _run(shield, inter, 2)
    shown = []
    for t in range(2, 20):
        shown.append(shield.step(float(t), NS_THROUGH, snapshot(inter, t)))
    # t = 2 still ends the start-up all-red (a change interval), t = 3..6: green 1..4 s
    assert shield.audit.overrides["min_green"] == 4
    assert shield.audit.overrides["change_interval"] == 1
    # green 2..6 (5 s), yellow 7..10 (ceil 3.28 = 4 s), all-red 11..12, NS through from 13
    assert shown[4] == "rrGrrrrrGrrrrrrr"
    # lefts lose priority to the opposing throughs: yellow, red, then permissive
    assert shown[5] == shown[8] == "rrygrrrrygrrrrrr".replace("g", "r")
    assert shown[9] == shown[10] == "r" * 16
    assert shown[11] == "gGgrrrgGgrrrrGrG"
    assert shield.status(14.0).action == NS_THROUGH


def test_walk_and_clearance_hold_the_green() -> None:
    inter = plus()  # crosswalks 12.8 m: clearance ceil(11.96) = 12 s
    shield = Shield(inter, build_action_set(inter, 4), initial_action=NS_THROUGH)
    _run(shield, inter, 2)
    walk = [shield.step(float(t), EW_LEFTS, snapshot(inter, t)) for t in range(2, 40)]
    assert [s[13] for s in walk[:8]] == ["G"] * 7 + ["r"]  # WALK exactly 7 s
    # clearance 12 s after the WALK: the change starts at 2 + 7 + 12 = 21
    assert "y" not in walk[18] and "y" in walk[19]
    assert shield.audit.overrides["pedestrian_walk_or_clearance"] == 19 - 5


def test_may_switch_reflects_min_green_and_pedestrians() -> None:
    inter = plus()
    shield = Shield(inter, build_action_set(inter, 4), initial_action=NS_THROUGH)
    _run(shield, inter, 2)
    _run(shield, inter, 10, start=2)
    assert not shield.status(12.0).may_switch  # clearance running
    _run(shield, inter, 9, start=12)
    assert shield.status(21.0).may_switch
    crossing = snapshot(inter, 21, crossing=(0, 1, 0, 0))
    assert not shield.status(21.0, crossing).may_switch


def test_person_on_crosswalk_holds_until_gone() -> None:
    inter = plus()
    shield = Shield(inter, build_action_set(inter, 4), initial_action=NS_THROUGH)
    _run(shield, inter, 21)
    on = [
        shield.step(float(t), EW_LEFTS, snapshot(inter, t, crossing=(0, 1, 0, 0)))
        for t in range(21, 26)
    ]
    assert all("y" not in s for s in on)
    assert shield.audit.overrides["pedestrian_on_crosswalk"] == 5
    assert "y" in shield.step(26.0, EW_LEFTS, snapshot(inter, 26))


def test_stuck_person_hold_is_capped_and_counted() -> None:
    inter = plus()
    config = ShieldConfig(max_ped_hold_s=5.0)
    shield = Shield(inter, build_action_set(inter, 4), config, initial_action=NS_THROUGH)
    _run(shield, inter, 21)
    out = [
        shield.step(float(t), EW_LEFTS, snapshot(inter, t, crossing=(0, 1, 0, 0)))
        for t in range(21, 28)
    ]
    assert "y" in out[5] and shield.audit.ped_hold_caps == 1


def test_request_gives_13_s_of_walk_plus_clearance() -> None:
    inter = _short_crosswalks(plus())  # clearance ceil(3/1.07) = 3 s
    shield = Shield(inter, build_action_set(inter, 4), initial_action=EW_LEFTS)
    _run(shield, inter, 2)
    waiting = ((0, 0), (1, 0), (0, 0), (0, 0))  # someone waits at the red E-leg crosswalk
    shield.step(2.0, None, snapshot(inter, 2, waiting=waiting))
    out = [
        shield.step(float(t), EW_THROUGH if t < 20 else NS_THROUGH, snapshot(inter, t))
        for t in range(3, 60)
    ]
    walk_links = [s[13] for s in out]
    start = walk_links.index("G")
    walk = walk_links[start:].index("r")
    assert walk == 10  # max(7, 13 - 3): 13 s of WALK + clearance
    # without the request: the minimum WALK
    later = [s[13] for s in out[start + walk :]]
    if "G" in later:
        second = later[later.index("G") :]
        assert second.index("r") == 7


def test_actuated_walk_only_on_request_and_recycle() -> None:
    inter = plus()
    config = ShieldConfig(ped_recall=False)
    shield = Shield(inter, build_action_set(inter, 4), config, initial_action=NS_THROUGH)
    out = _run(shield, inter, 10)
    assert all(s[12:] == "rrrr" for s in out)  # nobody asked: no WALK, free to switch
    assert shield.status(7.0).may_switch
    shield.step(10.0, None, snapshot(inter, 10, waiting=((0, 0), (0, 2), (0, 0), (0, 0))))
    assert shield.step(11.0, None, snapshot(inter, 11))[13] == "G"  # recycled
    assert shield.audit.ped_recycles == 1


def test_illegal_proposal_repick_and_penalise() -> None:
    inter = plus()
    s = build_action_set(inter, 4)
    repick = Shield(inter, s, ShieldConfig(ped_recall=False), initial_action=NS_LEFTS)
    _run(repick, inter, 8)
    repick.step(8.0, EW_THROUGH, snapshot(inter, 8))  # NS-lefts -> EW-through: illegal
    assert repick.last_proposal_illegal and repick.penalty
    assert repick.status(8.5).action == NS_THROUGH  # the only legal successor
    assert repick.audit.overrides["illegal_transition"] == 1

    penalise = Shield(inter, s, ShieldConfig(illegal="penalise"), initial_action=NS_LEFTS)
    _run(penalise, inter, 8)
    penalise.step(8.0, EW_THROUGH, snapshot(inter, 8))
    assert penalise.last_proposal_illegal
    assert penalise.status(8.5).stage is Stage.GREEN and penalise.status(8.5).action == NS_LEFTS
    penalise.step(9.0, NS_LEFTS, snapshot(inter, 9))
    assert not penalise.last_proposal_illegal


def test_max_green_forces_a_switch_only_with_demand_elsewhere() -> None:
    inter = plus()
    config = ShieldConfig(max_green_s=20.0, ped_recall=False)
    shield = Shield(inter, build_action_set(inter, 4), config, initial_action=NS_LEFTS)
    _run(shield, inter, 40)  # no demand: the green rests
    assert shield.status(40.0).action == NS_LEFTS and shield.status(40.0).stage is Stage.GREEN
    shield.step(40.0, NS_LEFTS, snapshot(inter, 40, queue=3))
    assert shield.status(40.5).stage is Stage.YELLOW
    assert shield.status(40.5).action == NS_THROUGH
    assert shield.audit.forced_by_max_green == 1
    assert shield.audit.overrides["max_green"] == 1


def test_proposals_during_change_are_overridden() -> None:
    inter = plus()
    shield = Shield(inter, build_action_set(inter, 4), ShieldConfig(ped_recall=False))
    _run(shield, inter, 8)
    shield.step(8.0, NS_THROUGH, snapshot(inter, 8))
    shield.step(9.0, NS_LEFTS, snapshot(inter, 9))
    assert shield.audit.overrides["change_interval"] == 1
    assert shield.status(9.5).legal_next == (NS_THROUGH,)


def test_time_must_advance_and_proposals_exist() -> None:
    inter = plus()
    shield = Shield(inter, build_action_set(inter, 4))
    shield.step(0.0, None, snapshot(inter))
    with pytest.raises(ValueError):
        shield.step(0.0, None, snapshot(inter))
    with pytest.raises(ValueError):
        shield.step(1.0, 9, snapshot(inter))


def test_audit_is_json() -> None:
    inter = plus()
    shield = Shield(inter, build_action_set(inter, 8))
    for t in range(50):
        shield.step(float(t), t % 8, snapshot(inter, t, queue=1))
    data = json.loads(json.dumps(shield.audit.as_dict()))
    assert data["tls_id"] == "P" and data["proposals"] == 50
    assert sum(data["overrides"].values()) > 0 and data["violations"] == {}


# ------------------------------------------------------------------ monitor


def test_monitor_finds_each_kind() -> None:
    inter = plus()
    ns = "gGgrrrgGgrrrrGrG"

    def fresh() -> ShieldCheck:
        m = ShieldCheck(inter)
        m.check(0.0, ns)
        return m

    m = fresh()
    m.check(1.0, "GGGGGGrrrrrrrrrr")
    assert m.counts.get("conflicting_greens")
    m = fresh()
    m.check(1.0, "r" * 16)
    assert m.counts.get("skipped_yellow")
    m = fresh()
    m.check(1.0, "yyyrrryyyrrrrrrr")
    m.check(3.0, "r" * 16)
    assert m.counts.get("short_yellow")
    m = fresh()
    m.check(1.0, "yyyrrryyyrrrrrrr")
    m.check(5.0, "r" * 16)
    m.check(5.5, "rrrgGgrrrgGgGrGr")  # half a step of all-red is not enough
    assert m.counts.get("no_all_red")
    m = fresh()
    m.check(1.0, "o" * 16)
    assert m.counts.get("dark")
    m = fresh()
    m.check(1.0, "Gx")
    assert m.counts.get("invalid_state")


def test_monitor_accepts_a_clean_change_and_counts_cut_off() -> None:
    inter = plus()
    m = ShieldCheck(inter)
    m.check(0.0, "gGgrrrgGgrrrrGrG")
    m.check(1.0, "gGgrrrgGgrrrrrrr")
    m.check(20.0, "yyyrrryyyrrrrrrr")
    m.check(24.0, "r" * 16)
    assert m.total == 0
    m.check(26.0, "rrrgGgrrrgGgGrGr", (0, 1, 0, 0))  # someone still on the E-leg crosswalk
    assert m.counts == {ViolationKind.PED_CUT_OFF.value: 1}


def test_shield_counts_its_own_violation_and_stops_when_the_signal_monitor_latches() -> None:
    inter = plus()
    shield = Shield(inter, build_action_set(inter, 4))
    _run(shield, inter, 10)
    shield._shown = "GGGGGGrrrrrrrrrr"  # simulate a shield bug
    sent = shield.step(10.0, None, snapshot(inter, 10))
    assert sent == "GGGGGGrrrrrrrrrr"  # the shield only counts: latching is the monitor's
    assert shield.audit.violations["conflicting_greens"] >= 1 and not shield.audit.latched
    shield.latch(10.0)  # what the runner does when the signal monitor latches
    status = shield.status(11.0)
    assert status.stage is Stage.FALLBACK and status.legal_next == ()
    assert shield.action == -1 and shield.audit.latched
    shield.step(11.0, 1, snapshot(inter, 11))
    assert shield.audit.overrides["fallback"] == 1 and shield.audit.fallback_steps == 1


# --- timing profiles ------------------------------------------------------------------------


def _program_with(inter: Intersection, yellow_s: float, all_red_s: float) -> Intersection:
    """The fixture's program with its yellows set to ``yellow_s`` and an all-red after each."""
    phases = []
    for phase in inter.program:
        if "y" in phase.state:
            phases.append(replace(phase, duration_s=yellow_s))
            if all_red_s:
                phases.append(ProgramPhase("r" * inter.n_links, all_red_s))
        else:
            phases.append(phase)
    return replace(inter, program=tuple(phases))


def test_program_profile_copies_the_programs_yellow_and_all_red() -> None:
    inter = _program_with(plus(), yellow_s=4.0, all_red_s=2.0)
    copied = program_change_intervals(inter)
    assert copied is not None
    yellow, all_red = copied
    vehicle = [lk.index for lk in inter.links if not lk.is_pedestrian]
    assert {yellow[i] for i in vehicle} == {4.0}
    assert {all_red[i] for i in vehicle} == {2.0}
    program = signal_timing(inter, ShieldConfig(timing=TimingProfile.PROGRAM))
    mutcd = signal_timing(inter, ShieldConfig())
    assert program.yellow_s[vehicle[0]] == 4.0 and program.all_red_s[vehicle[0]] == 2.0
    assert mutcd.yellow_s[vehicle[0]] == pytest.approx(ite_yellow_s(13.9))
    # a program without yellow has nothing to copy: the profile falls back to ITE/MUTCD
    no_yellow = replace(inter, program=tuple(p for p in inter.program if "y" not in p.state))
    assert program_change_intervals(no_yellow) is None
    fallback = signal_timing(no_yellow, ShieldConfig(timing=TimingProfile.PROGRAM))
    assert fallback.yellow_s == mutcd.yellow_s


def test_program_profile_switches_with_the_programs_short_yellow_and_the_monitor_agrees() -> None:
    inter = _program_with(plus(), yellow_s=2.0, all_red_s=0.0)
    config = ShieldConfig(timing=TimingProfile.PROGRAM)
    shield = Shield(inter, build_action_set(inter, 4), config, initial_action=NS_THROUGH)
    monitor = ShieldCheck(inter, config)
    strict = ShieldCheck(inter)  # the MUTCD profile's monitor: 2.7 s MMU floor
    shown = []
    for t in range(60):
        proposal = EW_THROUGH if t >= 30 else None
        state = shield.step(float(t), proposal, snapshot(inter, t))
        shown.append(state)
        monitor.check(float(t), state)
        strict.check(float(t), state)
    change = [t for t in range(1, 60) if "y" in shown[t] and "y" not in shown[t - 1]]
    assert change, "no change happened"
    first = change[-1]
    assert "y" in shown[first + 1] and "y" not in shown[first + 2]  # 2 s of yellow
    assert "G" in shown[first + 2]  # no all-red: the new green at once
    assert monitor.total == 0
    assert strict.counts.get(ViolationKind.SHORT_YELLOW.value, 0) > 0


def test_timing_profile_parses_and_rejects() -> None:
    assert parse_timing(" Program ") is TimingProfile.PROGRAM
    with pytest.raises(ConfigError, match="--timing must be one of mutcd, program"):
        parse_timing("fast")


def test_a_deferred_observation_reads_the_status_before_the_step_and_never_after() -> None:
    inter = plus()
    shield = Shield(inter, build_action_set(inter, 4), ShieldConfig())
    crossing = snapshot(inter, 0.0, crossing=(1, 0, 0, 0))
    for t in range(40):  # through a green and a change, with someone on a crossing
        now, snap = float(t), (crossing if t % 7 == 0 else snapshot(inter, t))
        deferred = Observation.deferred(snap, shield, now)
        eager = Observation(snap, shield.status(now, snap))
        assert deferred.action == eager.action == eager.signal.action
        assert deferred.signal == eager.signal and deferred == eager
        late = Observation.deferred(snap, shield, now)
        shield.step(now, EW_THROUGH if t == 12 else None, snap)
        assert deferred.signal == eager.signal  # read before the step: kept
        with pytest.raises(RuntimeError, match="after the shield stepped"):
            _ = late.signal
    shield.latch(40.0)  # the signal monitor drives it now: the status's action is kept
    snap = snapshot(inter, 41)
    latched = Observation.deferred(snap, shield, 41.0)
    assert latched.signal.stage is Stage.FALLBACK
    assert latched.action == latched.signal.action == shield.status(41.0, snap).action

"""I4 for pedestrians: a request that has waited ``max_ped_wait_s`` is served whatever the
controller proposes (hand-made intersections, no SUMO)."""

from __future__ import annotations

import pytest
from _shield_fixtures import plus, snapshot

from crosslight.control.actions import Action, ActionSet, build_action_set
from crosslight.control.shield import Shield, ShieldConfig
from crosslight.errors import ConfigError
from crosslight.model.topology import Intersection

NS, EW, PED = range(3)
WAITING_AT_0 = ((1, 0), (0, 0), (0, 0), (0, 0))  # somebody at the first crosswalk


def _exclusive_pedestrian_set(inter: Intersection) -> ActionSet:
    """NS and EW vehicle greens without WALK, and a green serving only the crosswalks (the
    exclusive pedestrian phase netconvert builds where crossings cannot run beside traffic):
    NS -> EW -> PED -> NS, so from NS the way to the crosswalks passes EW."""
    nema = build_action_set(inter, 4)
    vehicles_only = [
        "".join(
            "r" if link.is_pedestrian else c for c, link in zip(a.green, inter.links, strict=True)
        )
        for a in (nema.actions[1], nema.actions[3])  # NS-through, EW-through
    ]
    walk_only = "".join("G" if link.is_pedestrian else "r" for link in inter.links)
    actions = (
        Action("NS", vehicles_only[0]),
        Action("EW", vehicles_only[1]),
        Action("PED", walk_only),
    )
    allowed = (
        (True, True, False),
        (True, True, True),
        (True, False, True),
    )
    return ActionSet("exclusive-ped", actions, allowed)


def _walk_links(inter: Intersection, crosswalk: int) -> tuple[int, ...]:
    return inter.crosswalks[crosswalk].links


def _run_vehicle_minded(shield: Shield, inter: Intersection, until: int) -> list[str]:
    """A controller that asks for the vehicle greens only (as max-pressure does when no
    vehicle waits for the pedestrian green), one person waiting at crosswalk 0 until its
    WALK shows."""
    shown: list[str] = []
    walked = False
    for t in range(until):
        waiting = WAITING_AT_0 if t >= 5 and not walked else None
        proposal = NS if (t // 20) % 2 == 0 else EW
        state = shield.step(float(t), proposal, snapshot(inter, t, waiting=waiting))
        walked = walked or all(state[p] == "G" for p in _walk_links(inter, 0))
        shown.append(state)
    return shown


def test_a_request_beyond_the_bound_is_served_over_the_controllers_proposals() -> None:
    inter = plus()
    shield = Shield(inter, _exclusive_pedestrian_set(inter), ShieldConfig(max_ped_wait_s=60.0))
    shown = _run_vehicle_minded(shield, inter, 200)
    links = _walk_links(inter, 0)
    first_walk = next(t for t, s in enumerate(shown) if all(s[p] == "G" for p in links))
    # the request came at t = 5; at t = 65 it is overdue and the shield leaves for EW, then PED
    # (min green, yellow and all-red on the way): WALK well before the controller would ever
    # have asked for it, and not before the bound
    assert 65 <= first_walk <= 65 + 2 * (5 + 6 + 6)
    audit = shield.audit
    assert audit.forced_by_ped_wait >= 1
    assert audit.overrides.get("pedestrian_max_wait", 0) >= 1
    vehicle_chars = [
        c for c, link in zip(shown[first_walk], inter.links, strict=True) if not link.is_pedestrian
    ]
    assert set(vehicle_chars) == {"r"}  # the pedestrian green itself
    assert audit.violations == {}


def test_without_a_bound_a_vehicle_minded_controller_never_serves_the_crosswalk() -> None:
    inter = plus()
    shield = Shield(inter, _exclusive_pedestrian_set(inter), ShieldConfig(max_ped_wait_s=None))
    shown = _run_vehicle_minded(shield, inter, 400)
    assert not any(s[p] == "G" for s in shown for p in _walk_links(inter, 0))
    assert shield.audit.forced_by_ped_wait == 0


def test_an_overdue_request_reopens_the_walk_of_the_green_being_shown() -> None:
    # actuated push-button operation (no recall, no recycle): a request made during the
    # green waits for the next green serving it; past the bound it re-opens the WALK now
    inter = plus()
    nema = build_action_set(inter, 4)
    through = 1  # NS-through: its green serves the crosswalks parallel to it
    served = Shield(inter, nema).served_crosswalks[through]
    assert served
    c = served[0]
    config = ShieldConfig(ped_recall=False, ped_recycle=False, max_ped_wait_s=30.0)
    shield = Shield(inter, nema, config, initial_action=through)
    waiting = tuple((1, 0) if k == c else (0, 0) for k in range(len(inter.crosswalks)))
    shown = [
        shield.step(float(t), through, snapshot(inter, t, waiting=waiting if t >= 10 else None))
        for t in range(60)
    ]
    links = inter.crosswalks[c].links
    walk = [t for t, s in enumerate(shown) if all(s[p] == "G" for p in links)]
    assert walk and walk[0] == 40  # requested at 10, overdue at 40: WALK from then
    assert shield.audit.ped_recycles == 1


def test_the_bound_is_checked() -> None:
    with pytest.raises(ConfigError, match="max_ped_wait_s"):
        ShieldConfig(max_ped_wait_s=2.0)  # below min green
    assert ShieldConfig().max_ped_wait_s == 120.0

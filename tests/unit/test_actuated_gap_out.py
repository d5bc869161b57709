"""actuated's gap-out judges the movements the change to the next green would stop (no SUMO).

On a "+" with nema-8, ``N-left+through`` → ``NS-through`` stops only the protected north left
(the north through runs on): the green ends once no left-turner waits, while the north through
still flows; it would have run to max green when every movement of the green counted."""

from __future__ import annotations

from _hand_made import plus_intersection, snapshot_for

from crosslight.control.actions import build_action_set
from crosslight.control.actuated import Actuated, MovementIndex
from crosslight.control.base import Observation, SignalStatus, Stage
from crosslight.model.topology import NetworkModel, Turn

NORTH_THROUGH, NORTH_LEFT, SOUTH_THROUGH = "N2C_0", "N2C_1", "S2C_0"


def test_a_protected_left_turning_permissive_is_what_the_change_stops() -> None:
    inter = plus_intersection("C", neighbours=())
    action_set = build_action_set(inter, 8)
    index = MovementIndex.build(inter, action_set)
    a, b = action_set.index("N-left+through"), action_set.index("NS-through")
    assert [inter.links[i].turn for i in index.stopped_links[a][b]] == [Turn.LEFT]
    assert index.stopped_approaches[a][b] == ()  # the north approach runs on
    lefts = action_set.index("EW-lefts")
    assert set(index.stopped_approaches[b][lefts]) == {0, 2}  # north and south stop


def test_the_left_turn_phase_ends_when_its_queue_clears_though_the_through_flows() -> None:
    inter = plus_intersection("C", neighbours=())
    network = NetworkModel("hand.net.xml", {"C": inter})
    action_set = build_action_set(inter, 8)
    controller = Actuated(8)
    controller.reset(network, {"C": action_set}, seed=1)
    a, b = action_set.index("N-left+through"), action_set.index("NS-through")
    legal = tuple(i for i, ok in enumerate(action_set.allowed[a]) if ok)
    proposals = []
    for t in range(30):
        # the north through always has a queue, the south through waits (demand for NS-through),
        # the north left has turners for the first 6 s only
        queues = {NORTH_THROUGH: 3, SOUTH_THROUGH: 4, NORTH_LEFT: 2 if t < 6 else 0}
        snap = snapshot_for(inter, lane_queues=queues, time=float(t))
        status = SignalStatus(a, Stage.GREEN, float(t), t >= 5, legal)
        decided = controller.decide(float(t), {"C": Observation(snap, status)})
        proposals.append(decided.get("C"))
        if decided.get("C") is not None:
            break
    assert proposals[-1] == b  # to NS-through ...
    assert len(proposals) - 1 == 5 + 3  # ... 3 s (the gap) after the last left-turner at 5 s

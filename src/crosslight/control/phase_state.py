"""The phase-competition state: one small feature vector per *candidate* phase, one value each.

The compact state (:mod:`crosslight.control.compact_state`) describes the intersection
relative to the current phase only: "the largest queue on red" says that some phase should
come, not which. Where an intersection has several legal successors (a NEMA-4 junction's
protected lefts, the irregular programs of real maps) a table keyed on it can only learn a
fixed order of phases, and max-pressure, which picks the successor by its pressure, wins
(docs/results.md, resco:cologne8).

Here the learner scores each legal candidate b on features of b itself, in the spirit of
FRAP's phase competition (Zheng et al., CIKM 2019), kept tabular:

- ``keep``: 1 when b is the current phase (an extension), 0 for a change;
- ``adv``: b's pressure minus the largest pressure among the other candidates (max-pressure's
  own statistic, binned so that 0 is a bin edge: max-pressure picks the only b with adv > 0),
  the downstream load taken from the neighbours' messages;
- ``served``: the largest halting lane queue b gives green to;
- ``ped``: people waiting at crosswalks b shows WALK on (pedestrian variant only);
- ``long``: somebody on a link b serves has waited ``long_wait_s`` or more since its last green;
- ``el``: the current green's elapsed time, binned (the same for every candidate of one
  decision; with ``keep`` it lets an extension's value fall as the green ages).

Q(s, b) = V(σ) + A(k_b): a value of the *situation* σ (how loaded the intersection is: its
largest and total halting queue, and for maql the people waiting) plus a value of the
candidate's key k_b. Both are lookup tables, learned together by the same temporal-difference
error (linear Q-learning on one-hot features); the choice among candidates depends on A
alone. Without V, a key's value would mostly say how congested the junctions were where it
occurred (a candidate serving a long queue appears in bad situations), and the greedy choice
would shy away from long queues: measured on resco:cologne8, docs/results.md. Every candidate
of every decision at every intersection of a shared table lands in two small tables
(2 × 4 × 4 × 4 × 2 × 4 = 1,024 keys and 80 situations for maql), so each entry is met hundreds
of times a day, and a greedy policy can represent max-pressure exactly (an A that grows with
``adv``) as well as depart from it where switching costs or pedestrians say so. The target is
the reward of eq. (1) over the committed interval plus the discounted best Q at the next
decision.

Everything here is a pure function of a snapshot, a signal status and received messages.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from typing import Any

from crosslight.comm.bus import NeighbourMessage
from crosslight.control.actions import ActionSet
from crosslight.control.base import SignalStatus
from crosslight.control.compact_state import (
    check_pressure_edges,
    check_wait_and_weight,
    downstream_from_messages,
    long_wait,
    max_pressure_choice,
    phase_pressures,
    signed_bin,
)
from crosslight.control.maxpressure import (
    DEFAULT_MAX_PRESSURE,
    MaxPressureSettings,
    lane_upstream_queues,
)
from crosslight.control.state import check_bin_edges, discretise
from crosslight.model.snapshot import IntersectionSnapshot
from crosslight.model.topology import Intersection

Key = tuple[int, ...]


@dataclass(frozen=True)
class PhaseStateSettings:
    """Which candidate features there are, and their bins (module docstring)."""

    pedestrians: bool = True
    advantage_edges: tuple[float, ...] = (-4.0, 0.0, 4.0)
    queue_bins: tuple[float, ...] = (0.0, 3.0, 8.0)
    ped_bins: tuple[float, ...] = (0.0, 1.0, 6.0)
    long_wait_s: float = 60.0  # 0: no long-wait feature
    elapsed_bins: tuple[float, ...] = (0.0, 10.0, 30.0)  # (): no elapsed-green feature
    neighbour_downstream: bool = True
    # each waiting person adds this much to the pressure of a phase showing WALK to them
    ped_pressure: float = 0.0
    total_bins: tuple[float, ...] = (0.0, 5.0, 15.0, 30.0)  # the situation's total queue

    def __post_init__(self) -> None:
        object.__setattr__(self, "queue_bins", check_bin_edges(self.queue_bins, "queue bins"))
        object.__setattr__(self, "ped_bins", check_bin_edges(self.ped_bins, "pedestrian bins"))
        object.__setattr__(self, "total_bins", check_bin_edges(self.total_bins, "total bins"))
        if self.elapsed_bins:
            object.__setattr__(
                self, "elapsed_bins", check_bin_edges(self.elapsed_bins, "elapsed-green bins")
            )
        edges = check_pressure_edges(self.advantage_edges)
        object.__setattr__(self, "advantage_edges", edges)
        check_wait_and_weight(self.long_wait_s, self.ped_pressure)

    def to_dict(self) -> dict[str, Any]:
        return {
            "kind": "phase",
            "pedestrians": self.pedestrians,
            "advantage_edges": list(self.advantage_edges),
            "queue_bins": list(self.queue_bins),
            "ped_bins": list(self.ped_bins),
            "long_wait_s": self.long_wait_s,
            "elapsed_bins": list(self.elapsed_bins),
            "neighbour_downstream": self.neighbour_downstream,
            "ped_pressure": self.ped_pressure,
            "total_bins": list(self.total_bins),
        }


@dataclass(frozen=True)
class PhaseChoices:
    """One decision point: every legal candidate's key, and max-pressure's choice."""

    candidates: tuple[int, ...]  # real action indices, sorted
    keys: tuple[Key, ...]  # keys[i] describes candidates[i]
    fallback: int  # max-pressure's choice (real index)
    situation: Key = ()  # σ: the key of V
    pressures: tuple[float, ...] = ()  # pressures[i]: candidates[i]'s pressure

    def max_pressure_among(self, positions: Sequence[int], current: int, n_actions: int) -> int:
        """The position, among ``positions``, of the candidate max-pressure's rule picks from
        them (the current action on a tie, then cyclic order after it): how a frozen policy
        breaks a tie between candidates its tables value the same (e.g. the same key)."""
        if len(positions) == 1:
            return positions[0]
        pressures = {self.candidates[i]: self.pressures[i] for i in positions}
        return self.candidates.index(
            max_pressure_choice(current, list(pressures), pressures, n_actions)
        )

    def key_of(self, action: int) -> Key:
        return self.keys[self.candidates.index(action)]


def advantages(pressures: Sequence[float]) -> tuple[float, ...]:
    """Each candidate's pressure minus the largest of the others' (0 for a lone candidate)."""
    result = []
    for i, p in enumerate(pressures):
        others = [q for j, q in enumerate(pressures) if j != i]
        result.append(p - max(others) if others else 0.0)
    return tuple(result)


def served_queue(queues: dict[str, float], intersection: Intersection, green: str) -> float:
    """The largest halting queue on a lane that ``green`` lets move."""
    return max(
        (queues[lane] for lane in intersection.movements(green).served if lane in queues),
        default=0.0,
    )


def waiting_at_walk(intersection: Intersection, snapshot: IntersectionSnapshot, green: str) -> int:
    """People waiting at the crosswalks ``green`` shows WALK on."""
    waiting = snapshot.ped_waiting
    total = 0
    for c in intersection.movements(green).walk_crosswalks:
        if c < len(waiting):
            total += sum(waiting[c])
    return total


def situation_key(
    settings: PhaseStateSettings,
    intersection: Intersection,
    snapshot: IntersectionSnapshot,
    queues: dict[str, float],
) -> Key:
    """σ: the largest and the total halting lane queue, binned, and (maql) the people waiting."""
    largest = max(queues.values(), default=0.0)
    key = [
        discretise(largest, settings.queue_bins),
        discretise(sum(queues.values()), settings.total_bins),
    ]
    if settings.pedestrians:
        waiting = sum(sum(ends) for ends in snapshot.ped_waiting)
        key.append(discretise(waiting, settings.ped_bins))
    return tuple(key)


def encode_choices(
    settings: PhaseStateSettings,
    intersection: Intersection,
    action_set: ActionSet,
    snapshot: IntersectionSnapshot,
    signal: SignalStatus,
    *,
    messages: Iterable[NeighbourMessage] = (),
    last_green: Sequence[float] = (),
    mp_settings: MaxPressureSettings | None = None,
    neighbour_loads: Callable[[], tuple[int, ...] | None] | None = None,
) -> PhaseChoices:
    """Every legal candidate's key at a decision point (module docstring), and the fallback.
    ``neighbour_loads``: what :func:`downstream_from_messages` would make of the messages,
    worked out by the caller (:class:`~crosslight.control.compact_state.DownstreamPlan`);
    ``messages`` are then not read."""
    mp = mp_settings or DEFAULT_MAX_PRESSURE
    current = signal.action
    candidates = tuple(sorted(set(signal.legal_next) or {current}))
    downstream: tuple[int, ...] | None = None
    if settings.neighbour_downstream:
        if neighbour_loads is not None:
            downstream = neighbour_loads()
        else:
            messages = tuple(messages)
            if messages:
                downstream = downstream_from_messages(intersection, snapshot, messages)
    pressures = phase_pressures(
        intersection, action_set, snapshot, candidates, mp,
        settings.ped_pressure if settings.pedestrians else 0.0, downstream_present=downstream,
    )  # fmt: skip
    advantage = advantages([pressures[b] for b in candidates])
    queues = lane_upstream_queues(intersection, snapshot, "halting")
    elapsed = (
        (discretise(signal.green_elapsed_s, settings.elapsed_bins),)
        if settings.elapsed_bins
        else ()
    )
    keys: list[Key] = []
    for b, adv in zip(candidates, advantage, strict=True):
        green = action_set.actions[b].green
        key = [
            int(b == current),
            signed_bin(adv, settings.advantage_edges),
            discretise(served_queue(queues, intersection, green), settings.queue_bins),
        ]
        if settings.pedestrians:
            waiting = waiting_at_walk(intersection, snapshot, green)
            key.append(discretise(waiting, settings.ped_bins))
        if settings.long_wait_s > 0:
            flag = long_wait(
                intersection, snapshot, snapshot.time, last_green, settings.long_wait_s,
                settings.pedestrians, serving=green,
            )  # fmt: skip
            key.append(int(flag))
        keys.append((*key, *elapsed))
    fallback = max_pressure_choice(current, candidates, pressures, len(action_set))
    situation = situation_key(settings, intersection, snapshot, queues)
    return PhaseChoices(
        candidates, tuple(keys), fallback, situation, tuple(pressures[b] for b in candidates)
    )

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

from collections.abc import Iterable, Sequence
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
    """Each candidate's pressure minus the largest of the others' (0 for a lone candidate).

    The largest of the others is the largest of all, but for the (first) candidate that has
    it, whose others' largest is the second largest: one pass, not one per candidate."""
    n = len(pressures)
    if n < 2:
        return (0.0,) * n
    first = max(range(n), key=pressures.__getitem__)
    top = pressures[first]
    second = max(p for j, p in enumerate(pressures) if j != first)
    return tuple(p - (second if i == first else top) for i, p in enumerate(pressures))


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
) -> PhaseChoices:
    """Every legal candidate's key at a decision point (module docstring), and the fallback."""
    downstream: tuple[int, ...] | None = None
    if settings.neighbour_downstream:
        messages = tuple(messages)
        if messages:
            downstream = downstream_from_messages(intersection, snapshot, messages)
    return choices_with_loads(
        settings, intersection, action_set, snapshot, signal,
        downstream=downstream, last_green=last_green, mp_settings=mp_settings,
    )  # fmt: skip


def choices_with_loads(
    settings: PhaseStateSettings,
    intersection: Intersection,
    action_set: ActionSet,
    snapshot: IntersectionSnapshot,
    signal: SignalStatus,
    *,
    downstream: tuple[int, ...] | None,
    last_green: Sequence[float] = (),
    mp_settings: MaxPressureSettings | None = None,
) -> PhaseChoices:
    """:func:`encode_choices` with the outgoing lanes' loads already worked out: what
    :func:`downstream_from_messages` makes of the messages (e.g. by a
    :class:`~crosslight.control.compact_state.DownstreamPlan`), None for the snapshot's own."""
    mp = mp_settings or DEFAULT_MAX_PRESSURE
    current = signal.action
    candidates = tuple(sorted(set(signal.legal_next) or {current}))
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


# (upstream link or -1, the outgoing positions of its green links' to-lanes, the weight)
_PressureTerm = tuple[int, tuple[int | None, ...], float]


class PhaseEncoder:
    """:func:`encode_choices` for one intersection and action set, with everything that
    depends on them alone worked out once: per action the pressure's terms by link index,
    the lanes it serves, the links and crosswalks it greens. The same choices, float for
    float (a test compares them on real runs); a snapshot it was not made for (counts of
    other lengths) or settings it does not cover go to :func:`choices_with_loads`."""

    def __init__(
        self,
        settings: PhaseStateSettings,
        intersection: Intersection,
        action_set: ActionSet,
        mp_settings: MaxPressureSettings | None = None,
    ) -> None:
        self.settings, self.intersection, self.action_set = settings, intersection, action_set
        self.mp = mp = mp_settings or DEFAULT_MAX_PRESSURE
        inter = intersection
        self._n_links = inter.n_links
        # what the fast path covers: max-pressure's default count, no person in a pressure
        # (phase_pressures counts a lane once, whatever mp.per_movement says)
        self._covered = (
            mp.count == "present"
            and mp.upstream == "lanes"
            and not (settings.pedestrians and settings.ped_pressure > 0.0)
        )
        last_link = dict(inter.vehicle_links)  # lane_upstream_queues: a lane's last link
        # the halting queues' lanes, in the order lane_upstream_queues' dict holds them
        order = list(dict.fromkeys(lane for _, lanes in inter.stop_lanes for lane, _ in lanes))
        at = {lane: k for k, lane in enumerate(order)}
        self._queue_lanes = len(order)
        self._stop_groups = tuple(
            (ap_index, tuple(k for _, k in lanes), tuple(at[lane] for lane, _ in lanes))
            for ap_index, lanes in inter.stop_lanes
        )
        pw = mp.permissive_weight
        terms: list[tuple[_PressureTerm, ...]] = []
        served: list[tuple[int, ...]] = []
        waits: list[tuple[tuple[int, int], ...]] = []
        walks: list[tuple[int, ...]] = []
        for action in action_set.actions:
            moves = inter.movements(action.green)
            terms.append(
                tuple(
                    (last_link.get(lane, -1), downs, 1.0 if priority else pw)
                    for lane, downs, priority in moves.lanes
                )
            )
            served.append(tuple(at[lane] for lane in order if lane in moves.served))
            waits.append(
                tuple(
                    (inter.links[i].index, -1 if (c := inter.links[i].crosswalk) is None else c)
                    for i in moves.links
                )
            )
            walks.append(moves.walk_crosswalks)
        self._terms, self._served = tuple(terms), tuple(served)
        self._waits, self._walks = tuple(waits), tuple(walks)

    def encode(
        self,
        snapshot: IntersectionSnapshot,
        signal: SignalStatus,
        *,
        downstream: tuple[int, ...] | None,
        last_green: Sequence[float] = (),
    ) -> PhaseChoices:
        """:func:`choices_with_loads`, with what depends on the intersection alone worked
        out once."""
        s, n = self.settings, self._n_links
        present, feeding = snapshot.veh_present_by_link, snapshot.veh_upstream_by_link
        by_link = snapshot.veh_queue_by_link
        if not self._covered or len(present) != n or len(feeding) != n or len(by_link) != n:
            return choices_with_loads(
                s, self.intersection, self.action_set, snapshot, signal,
                downstream=downstream, last_green=last_green, mp_settings=self.mp,
            )  # fmt: skip
        current = signal.action
        candidates = tuple(sorted(set(signal.legal_next) or {current}))
        down = snapshot.downstream_present if downstream is None else downstream
        n_down = len(down)
        pressures: dict[int, float] = {}
        for b in candidates:
            total = 0.0
            for k, downs, weight in self._terms[b]:
                up = float(present[k] + feeding[k]) if k >= 0 else 0.0
                if len(downs) == 1:  # the usual lane: one to-lane, its count is the mean
                    d = downs[0]
                    mean = float(down[d]) if d is not None and d < n_down else 0.0
                else:
                    floats = [
                        float(down[x]) if x is not None and x < n_down else 0.0 for x in downs
                    ]
                    mean = sum(floats) / len(floats)
                total += weight * (up - mean)  # once per lane
            pressures[b] = total
        advantage = advantages([pressures[b] for b in candidates])
        queues = [0.0] * self._queue_lanes  # lane_upstream_queues(..., "halting")'s values
        approach = snapshot.veh_queue
        for ap_index, links, at in self._stop_groups:
            values = [float(by_link[k]) for k in links]
            total = float(approach[ap_index]) if ap_index < len(approach) else 0.0
            share = max(0.0, total - sum(values)) / len(links)
            for i, q in zip(at, values, strict=True):
                queues[i] = q + share
        elapsed = (discretise(signal.green_elapsed_s, s.elapsed_bins),) if s.elapsed_bins else ()
        long_check = s.long_wait_s > 0 and len(last_green) == n  # else long_wait is False
        waiting = snapshot.ped_waiting
        time, threshold = snapshot.time, s.long_wait_s
        keys: list[Key] = []
        for b, adv in zip(candidates, advantage, strict=True):
            served = max((queues[i] for i in self._served[b]), default=0.0)
            key = [int(b == current), signed_bin(adv, s.advantage_edges),
                   discretise(served, s.queue_bins)]  # fmt: skip
            if s.pedestrians:
                people = 0
                for c in self._walks[b]:
                    if c < len(waiting):
                        people += sum(waiting[c])
                key.append(discretise(people, s.ped_bins))
            if s.long_wait_s > 0:
                flag = long_check and self._long_wait(
                    b, time, last_green, threshold, by_link, waiting
                )
                key.append(int(flag))
            keys.append((*key, *elapsed))
        fallback = max_pressure_choice(current, candidates, pressures, len(self.action_set))
        situation = [
            discretise(max(queues, default=0.0), s.queue_bins),
            discretise(sum(queues), s.total_bins),
        ]
        if s.pedestrians:
            situation.append(discretise(sum(sum(ends) for ends in waiting), s.ped_bins))
        return PhaseChoices(
            candidates, tuple(keys), fallback, tuple(situation),
            tuple(pressures[b] for b in candidates),
        )  # fmt: skip

    def _long_wait(
        self,
        b: int,
        time: float,
        last_green: Sequence[float],
        threshold: float,
        by_link: Sequence[int],
        waiting: Sequence[tuple[int, int]],
    ) -> bool:
        """:func:`long_wait` on the links action ``b`` greens."""
        pedestrians = self.settings.pedestrians
        for index, crosswalk in self._waits[b]:
            if time - last_green[index] < threshold:
                continue
            if crosswalk >= 0:
                if pedestrians and crosswalk < len(waiting):
                    left, right = waiting[crosswalk]
                    if left + right > 0:
                        return True
            elif index < len(by_link) and by_link[index] > 0:
                return True
        return False

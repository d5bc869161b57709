"""A compact, phase-relative learner state, shared tables by symmetry, and the max-pressure
fallback: what lets a tabular agent per intersection see each state tens of times a day.

The paper's S_i (section IV-B) is one binned queue per approach and per crosswalk end plus
the action; on the grid that left ~840 states after 4 days with a median of one visit each
(docs/results.md). The paper itself shortens the state for large intersections (IV-B). This
state keeps the paper's ingredients — vehicle and pedestrian queues, the current action, the
neighbours' broadcast — but describes them *relative to the current phase*:

- ``c``: the current action, in the canonical frame of the action set (below);
- ``served``: the largest lane queue served by the current green (halting vehicles);
- ``red``: the largest lane queue on red;
- ``ped``: pedestrians waiting at crosswalks that a legal next phase serves and the current
  one does not (pedestrian variant only);
- ``long``: 1 when a lane or crosswalk with somebody waiting has had no green for
  ``long_wait_s`` seconds;
- ``dp``: the best legal successor's pressure minus the current phase's (max-pressure's own
  statistic, Varaiya 2013, binned so that 0 is a bin edge: Δ ≤ 0 is "max-pressure would
  stay"), with the downstream lanes' load taken from the neighbours' messages;
- ``el``: the elapsed green, binned.

(``dp`` and ``el`` are options, off in ``maql``/``marl`` by default: docs/results.md.)

**Shared tables.** Intersections with the same shape and action set learn into one Q-table;
each still decides on its own observation. For that, "the phase being served" must mean the
same everywhere: every state is expressed in a canonical frame, a relabelling of the actions
by an automorphism of the transition table (a permutation that maps legal successors onto
legal successors) chosen so the current action gets the smallest label in its orbit. On a
NEMA-4 "+" the table's symmetry swaps the NS and EW pairs — a 90° rotation — so an EW green
reads as an NS green. The state features are phase-relative, so they are unchanged by it.

Everything here is a pure function of a snapshot, a signal status and received messages.
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from functools import cache
from typing import Any

from crosslight.comm.bus import LaneLoads, LaneLoadSource, NeighbourMessage
from crosslight.control.actions import ActionSet
from crosslight.control.base import SignalStatus
from crosslight.control.maxpressure import (
    DEFAULT_MAX_PRESSURE,
    MaxPressureSettings,
    lane_upstream_queues,
    pressure,
    stop_lane_loads,
)
from crosslight.control.maxpressure_ped import pedestrian_pressure
from crosslight.control.state import check_bin_edges, discretise
from crosslight.errors import ConfigError
from crosslight.model.snapshot import IntersectionSnapshot
from crosslight.model.topology import Intersection

Permutation = tuple[int, ...]


# -- symmetry ---------------------------------------------------------------------------------
@cache
def automorphisms(allowed: tuple[tuple[bool, ...], ...]) -> tuple[Permutation, ...]:
    """Every permutation σ of the actions with allowed[a][b] == allowed[σa][σb] (backtracking).

    The identity comes first; the list is sorted, so choices made from it are deterministic.
    """
    n = len(allowed)
    found: list[Permutation] = []

    def extend(partial: list[int], used: set[int]) -> None:
        k = len(partial)
        if k == n:
            found.append(tuple(partial))
            return
        for image in range(n):
            if image in used:
                continue
            if (
                all(
                    allowed[k][j] == allowed[image][partial[j]]
                    and allowed[j][k] == allowed[partial[j]][image]
                    for j in range(k)
                )
                and allowed[k][k] == allowed[image][image]
            ):
                partial.append(image)
                used.add(image)
                extend(partial, used)
                partial.pop()
                used.discard(image)

    extend([], set())
    return tuple(sorted(found))


def canonical_frame(action_set: ActionSet, current: int) -> Permutation:
    """σ mapping real action indices to canonical ones: σ(current) as small as possible."""
    perms = automorphisms(action_set.allowed)
    return min(perms, key=lambda p: (p[current], p))


def invert(perm: Permutation) -> Permutation:
    inverse = [0] * len(perm)
    for real, canon in enumerate(perm):
        inverse[canon] = real
    return tuple(inverse)


def share_key(intersection: Intersection, action_set: ActionSet) -> str:
    """Intersections with the same key learn into one table: same shape, action-set name,
    number of actions and transition table (so the canonical frames agree)."""
    table = "".join("1" if ok else "0" for row in action_set.allowed for ok in row)
    return f"{intersection.shape.value}|{action_set.name}|{len(action_set)}|{table}"


# -- messages ---------------------------------------------------------------------------------
def lane_loads(
    intersection: Intersection, snapshot: IntersectionSnapshot
) -> tuple[tuple[str, float], ...]:
    """Vehicles per incoming lane, for the neighbours' pressure: every stop-line lane its own
    vehicles plus its share of the approach upstream of it; every upstream detector lane the
    approach's mean per stop-line lane."""
    per_lane = lane_upstream_queues(intersection, snapshot, "present")
    loads = dict(per_lane)
    counts = snapshot.veh_approaching
    for ap in intersection.approaches:
        total = float(counts[ap.index]) if ap.index < len(counts) else 0.0
        mean = total / max(1, len(ap.lanes))
        for lane in ap.detector_lanes:
            loads.setdefault(lane, mean)
    return tuple(sorted(loads.items()))


class SenderLoads(LaneLoadSource):
    """:func:`lane_loads` of one sender's snapshot, worked out when read: all of them, or only
    the lanes asked for (the same values: a test compares them)."""

    __slots__ = ("intersection", "snapshot")

    def __init__(self, intersection: Intersection, snapshot: IntersectionSnapshot) -> None:
        self.intersection = intersection
        self.snapshot = snapshot

    def all(self) -> LaneLoads:
        return lane_loads(self.intersection, self.snapshot)

    def some(self, lanes: Iterable[str]) -> dict[str, float]:
        inter, snap = self.intersection, self.snapshot
        incoming = inter.incoming_lanes
        stops: dict[int, list[float]] = {}
        found: dict[str, float] = {}
        for lane in lanes:
            where = incoming.get(lane)
            if where is not None:
                found[lane] = _incoming_lane_load(inter, snap, where, stops)
        return found


def _incoming_lane_load(
    sender: Intersection,
    snapshot: IntersectionSnapshot,
    where: tuple[int, int, int],
    stops: dict[int, list[float]],
) -> float:
    """The load :func:`lane_loads` gives the sender's incoming lane at ``where`` (an entry of
    ``Intersection.incoming_lanes``); ``stops`` keeps each stop-line group's loads once
    worked out, for the other lanes of the same snapshot."""
    k, i, n_lanes = where
    if k < 0:  # an upstream detector lane: the approach's mean per lane
        counts = snapshot.veh_approaching
        total = float(counts[i]) if i < len(counts) else 0.0
        return total / max(1, n_lanes)
    # a stop-line lane: as lane_upstream_queues(..., "present") counts it
    values = stops.get(k)
    if values is None:
        by_link = snapshot.veh_present_by_link
        if len(by_link) != sender.n_links:
            by_link = (0,) * sender.n_links
        ap_index, stop = sender.stop_lanes[k]
        values = stops[k] = stop_lane_loads(by_link, snapshot.veh_approaching, ap_index, stop)
    return values[i]


def downstream_from_messages(
    intersection: Intersection,
    snapshot: IntersectionSnapshot,
    messages: Iterable[NeighbourMessage],
) -> tuple[int, ...]:
    """Vehicles on each outgoing lane: from the neighbour that reports the lane as one of its
    incoming lanes (the last such message), else (no message, border, unmatched lane) the
    local detector's count."""
    neighbours, outgoing = intersection.neighbours, intersection.outgoing_lanes
    reported: dict[str, float] = {}
    for message in messages:
        if message.sender in neighbours:
            reported.update(message.loads_of(outgoing))
    local = snapshot.downstream_present
    result = []
    for k, lane in enumerate(outgoing):
        if lane in reported:
            result.append(round(reported[lane]))
        else:
            result.append(local[k] if k < len(local) else 0)
    return tuple(result)


# (sender position, where the lane is among the sender's incoming lanes: its entry of
# Intersection.incoming_lanes): one sender counting one of the receiver's outgoing lanes
_Report = tuple[int, tuple[int, int, int]]


@dataclass(frozen=True)
class DownstreamPlan:
    """:func:`downstream_from_messages` for one receiver, worked out once: for each of its
    outgoing lanes, the senders that report it (in the order of the receiver's inbox) and
    where the lane sits among each one's incoming lanes. Read from the senders' snapshots
    directly: the same values as their messages' :class:`SenderLoads` (a test compares them),
    without a message per sender and decision."""

    senders: tuple[str, ...]  # the inbox's senders, in its order
    reports: tuple[tuple[int, tuple[_Report, ...]], ...]  # (outgoing lane k, its reports)
    sender_inters: tuple[Intersection, ...]
    n_outgoing: int

    @classmethod
    def build(cls, receiver: Intersection, senders: Sequence[Intersection]) -> DownstreamPlan:
        reports: list[tuple[int, tuple[_Report, ...]]] = []
        for k, lane in enumerate(receiver.outgoing_lanes):
            found: list[_Report] = []
            for s, sender in enumerate(senders):
                where = sender.incoming_lanes.get(lane)
                if sender.id in receiver.neighbours and where is not None:
                    found.append((s, where))
            if found:
                reports.append((k, tuple(found)))
        return cls(
            tuple(s.id for s in senders), tuple(reports), tuple(senders),
            len(receiver.outgoing_lanes),
        )  # fmt: skip

    def downstream(
        self,
        snapshot: IntersectionSnapshot,
        fresh: Sequence[IntersectionSnapshot | None],
    ) -> tuple[int, ...] | None:
        """Vehicles on each outgoing lane, as :func:`downstream_from_messages` counts them from
        the messages of the senders whose snapshot is in ``fresh`` (None: no message, too old);
        None when no sender's message arrived (as with no messages at all)."""
        if not any(snap is not None for snap in fresh):
            return None
        local = snapshot.downstream_present
        n_local = len(local)
        result = [local[k] if k < n_local else 0 for k in range(self.n_outgoing)]
        stops: dict[int, dict[int, list[float]]] = {}  # per sender, its stop groups' loads
        for k, found in self.reports:
            for s, where in reversed(found):  # the last message reporting it wins
                snap = fresh[s]
                if snap is not None:
                    load = _incoming_lane_load(
                        self.sender_inters[s], snap, where, stops.setdefault(s, {})
                    )
                    result[k] = round(load)
                    break
        return tuple(result)


# -- max-pressure, the fallback ---------------------------------------------------------------
def phase_pressures(
    intersection: Intersection,
    action_set: ActionSet,
    snapshot: IntersectionSnapshot,
    actions: Sequence[int],
    settings: MaxPressureSettings,
    ped_weight: float = 0.0,
    *,
    downstream_present: Sequence[int] | None = None,
) -> dict[int, float]:
    """Max-pressure's pressure of each action; with ``ped_weight`` > 0, max-pressure-ped's
    (each person waiting at a crosswalk the action shows WALK on adds ``ped_weight``);
    ``downstream_present`` in place of the snapshot's (the neighbours' reports)."""
    result = {}
    upstream = lane_upstream_queues(intersection, snapshot, settings.count, settings.upstream)
    for b in actions:
        action = action_set.actions[b]
        p = pressure(
            intersection,
            snapshot,
            action,
            settings.count,
            settings.permissive_weight,
            settings.upstream,
            upstream=upstream,  # the same for every action: computed once
            downstream_present=downstream_present,
        )
        if ped_weight > 0.0:
            p += ped_weight * pedestrian_pressure(intersection, snapshot, action)
        result[b] = p
    return result


def max_pressure_choice(
    current: int, legal: Sequence[int], pressures: Mapping[int, float], n_actions: int
) -> int:
    """Max-pressure's rule (control/maxpressure.py): the legal action of largest pressure,
    the current one on a tie, other ties in cyclic order after the current."""
    best, best_p = current, -math.inf
    for b in sorted(legal, key=lambda b: (b - current) % n_actions):
        p = pressures[b]
        if p > best_p + 1e-9:
            best, best_p = b, p
    return best


def signed_bin(value: float, edges: Sequence[float]) -> int:
    """How many edges lie strictly below ``value``: bins (-inf, e0], (e0, e1], ..., (e_last, inf).

    With 0 among the edges, "≤ 0" and "> 0" always fall in different bins.
    """
    return bisect.bisect_left(edges, value)


# -- the state --------------------------------------------------------------------------------
def check_pressure_edges(edges: Sequence[float]) -> tuple[float, ...]:
    """Bin edges of a pressure difference as floats; they must be finite and increase."""
    result = tuple(float(e) for e in edges)
    if list(result) != sorted(set(result)) or not all(math.isfinite(e) for e in result):
        raise ConfigError(f"pressure edges {tuple(edges)} must increase strictly")
    return result


def check_wait_and_weight(long_wait_s: float, ped_pressure: float) -> None:
    """The long-wait threshold and the pedestrian weight in the pressure must be >= 0."""
    if long_wait_s < 0:
        raise ConfigError("the long-wait threshold must be >= 0 s")
    if not ped_pressure >= 0.0:
        raise ConfigError("the pedestrian weight in the pressure must be >= 0")


def served_lanes(intersection: Intersection, green: str) -> set[str]:
    """The incoming lanes ``green`` lets move (a green or permissive-green vehicle link)."""
    return set(intersection.movements(green).served)


@dataclass(frozen=True)
class CompactStateSettings:
    """Which features the compact state has, and their bins (module docstring)."""

    queues: bool = True  # served / red largest lane queues
    queue_bins: tuple[float, ...] = (0.0, 3.0, 8.0)
    pedestrians: bool = True
    ped_bins: tuple[float, ...] = (0.0, 1.0, 6.0)
    long_wait_s: float = 60.0  # 0: no long-wait flag
    pressure: bool = True
    pressure_edges: tuple[float, ...] = (-4.0, 0.0, 4.0, 10.0)
    elapsed_bins: tuple[float, ...] = (0.0, 10.0, 30.0)  # () : no elapsed-green feature
    neighbour_downstream: bool = True  # downstream load from the neighbours' messages
    # Per waiting person at a crosswalk a phase serves, added to that phase's pressure in the
    # pressure feature and the fallback (max-pressure-ped's rule); 0: vehicles only.
    ped_pressure: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "queue_bins", check_bin_edges(self.queue_bins, "queue bins"))
        object.__setattr__(self, "ped_bins", check_bin_edges(self.ped_bins, "pedestrian bins"))
        if self.elapsed_bins:
            object.__setattr__(
                self, "elapsed_bins", check_bin_edges(self.elapsed_bins, "elapsed-green bins")
            )
        object.__setattr__(self, "pressure_edges", check_pressure_edges(self.pressure_edges))
        check_wait_and_weight(self.long_wait_s, self.ped_pressure)

    def to_dict(self) -> dict[str, Any]:
        return {
            "kind": "compact",
            "queues": self.queues,
            "queue_bins": list(self.queue_bins),
            "pedestrians": self.pedestrians,
            "ped_bins": list(self.ped_bins),
            "long_wait_s": self.long_wait_s,
            "pressure": self.pressure,
            "pressure_edges": list(self.pressure_edges),
            "elapsed_bins": list(self.elapsed_bins),
            "neighbour_downstream": self.neighbour_downstream,
            "ped_pressure": self.ped_pressure,
        }


class GreenClock:
    """When each signal link was last green (or WALK), from the states shown; for ``long``."""

    def __init__(self, n_links: int) -> None:
        self._last_green = [0.0] * n_links
        self._started = False
        # The state shown since the last change and the last update's time: its greens are
        # written into _last_green when it changes or is read (it is read only at decisions,
        # while every step updates it).
        self._state: str | None = None
        self._time = 0.0

    def update(self, time: float, signal_state: str) -> None:
        if not self._started:  # a day starts with every link "just served"
            self._last_green = [time] * len(self._last_green)
            self._started = True
        elif signal_state != self._state:
            self._flush()
        self._state, self._time = signal_state, time

    @property
    def last_green(self) -> list[float]:
        self._flush()
        return self._last_green

    def _flush(self) -> None:
        if self._state is None:
            return
        last, time = self._last_green, self._time
        for i, c in enumerate(self._state[: len(last)]):
            if c in "Gg":
                last[i] = time


def long_wait(
    intersection: Intersection,
    snapshot: IntersectionSnapshot,
    time: float,
    last_green: Sequence[float],
    threshold_s: float,
    pedestrians: bool,
    serving: str | None = None,
) -> bool:
    """Somebody waits on a link that has not been green for ``threshold_s`` seconds; with
    ``serving`` (a signal state), only on the links that state gives green or WALK."""
    if threshold_s <= 0 or len(last_green) != intersection.n_links:
        return False
    by_link = snapshot.veh_queue_by_link
    links = intersection.links
    indices = intersection.movements(serving).links if serving is not None else range(len(links))
    for index in indices:
        link = links[index]
        if time - last_green[link.index] < threshold_s:
            continue
        if link.crosswalk is not None:
            if pedestrians and link.crosswalk < len(snapshot.ped_waiting):
                left, right = snapshot.ped_waiting[link.crosswalk]
                if left + right > 0:
                    return True
        elif link.index < len(by_link) and by_link[link.index] > 0:
            return True
    return False


@dataclass(frozen=True)
class Decision:
    """What the learner needs at one decision point: state and frame, legal actions in it,
    and what max-pressure would do (the fallback)."""

    state: tuple[int, ...]
    frame: Permutation  # real action -> canonical
    legal: tuple[int, ...]  # canonical legal actions
    fallback: int  # max-pressure's choice, real index


def lane_queue_extremes(
    intersection: Intersection, snapshot: IntersectionSnapshot, green: str
) -> tuple[float, float]:
    """(largest halting queue on a lane the green serves, largest on a lane it does not)."""
    queues = lane_upstream_queues(intersection, snapshot, "halting")
    lanes = served_lanes(intersection, green)
    served = [q for lane, q in queues.items() if lane in lanes]
    red = [q for lane, q in queues.items() if lane not in lanes]
    return (max(served, default=0.0), max(red, default=0.0))


def waiting_for_next(
    intersection: Intersection,
    snapshot: IntersectionSnapshot,
    action_set: ActionSet,
    current: int,
    legal: Sequence[int],
) -> int:
    """The most pedestrians waiting at crosswalks one legal next phase serves (WALK) and the
    current phase does not."""
    now = action_set.actions[current].green
    best = 0
    for b in legal:
        if b == current:
            continue
        green = action_set.actions[b].green
        total = 0
        for cw in intersection.crosswalks:
            if cw.index >= len(snapshot.ped_waiting):
                continue
            walk_next = any(green[i] == "G" for i in cw.links)
            walk_now = any(now[i] == "G" for i in cw.links)
            if walk_next and not walk_now:
                total += sum(snapshot.ped_waiting[cw.index])
        best = max(best, total)
    return best


def encode_compact(
    settings: CompactStateSettings,
    intersection: Intersection,
    action_set: ActionSet,
    snapshot: IntersectionSnapshot,
    signal: SignalStatus,
    *,
    messages: Iterable[NeighbourMessage] = (),
    last_green: Sequence[float] = (),
    mp_settings: MaxPressureSettings | None = None,
) -> Decision:
    """The compact state at a decision point (module docstring), its frame and the fallback."""
    mp = mp_settings or DEFAULT_MAX_PRESSURE
    a = signal.action
    legal_real = tuple(signal.legal_next) or (a,)
    frame = canonical_frame(action_set, a)
    features: list[int] = [frame[a]]
    if settings.queues:
        served, red = lane_queue_extremes(intersection, snapshot, action_set.actions[a].green)
        features += [discretise(served, settings.queue_bins), discretise(red, settings.queue_bins)]
    if settings.pedestrians:
        waiting = waiting_for_next(intersection, snapshot, action_set, a, legal_real)
        features.append(discretise(waiting, settings.ped_bins))
    if settings.long_wait_s > 0:
        flag = long_wait(
            intersection, snapshot, signal_time(snapshot), last_green, settings.long_wait_s,
            settings.pedestrians,
        )  # fmt: skip
        features.append(int(flag))
    downstream: tuple[int, ...] | None = None
    if settings.neighbour_downstream:
        messages = tuple(messages)
        if messages:
            downstream = downstream_from_messages(intersection, snapshot, messages)
    pressures = phase_pressures(
        intersection, action_set, snapshot, sorted({a, *legal_real}), mp,
        settings.ped_pressure if settings.pedestrians else 0.0, downstream_present=downstream,
    )  # fmt: skip
    if settings.pressure:
        others = [pressures[b] for b in legal_real if b != a]
        delta = max(others) - pressures[a] if others else 0.0
        features.append(signed_bin(delta, settings.pressure_edges))
    if settings.elapsed_bins:
        features.append(discretise(signal.green_elapsed_s, settings.elapsed_bins))
    fallback = max_pressure_choice(a, legal_real, pressures, len(action_set))
    legal = tuple(sorted(frame[b] for b in legal_real))
    return Decision(tuple(features), frame, legal, fallback)


def signal_time(snapshot: IntersectionSnapshot) -> float:
    return snapshot.time

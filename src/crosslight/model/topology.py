"""Plain, immutable objects describing every signalised intersection of a network.

Built once, offline, from the ``.net.xml`` (see :mod:`crosslight.model.build`); nothing here
talks to a running simulation.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from enum import StrEnum
from functools import cached_property
from typing import Final

# SUMO's ``dir`` of a turnaround: ``t``, and ``T`` in a left-hand network (where the
# turnaround goes round to the right)
TURNAROUNDS: Final = frozenset({"t", "T"})

# What a "vehicle lane" is, for every layer (the model's approaches and queues, the OSM
# build's timings and demand): a lane cars or buses may use. Sidewalks, bike lanes, rails
# and tram tracks are not.
VEHICLE_CLASSES: Final[tuple[str, ...]] = ("passenger", "bus")


def is_vehicle_lane(allows: Callable[[str], bool]) -> bool:
    """Whether a lane is a vehicle lane, given its ``allows(vclass)`` test (sumolib's
    ``Lane.allows``, or one reading a net file's ``allow``/``disallow``)."""
    return any(allows(vclass) for vclass in VEHICLE_CLASSES)


class Turn(StrEnum):
    """What a vehicle movement does at the intersection (SUMO's link directions, grouped)."""

    RIGHT = "right"
    STRAIGHT = "straight"
    LEFT = "left"
    UTURN = "uturn"

    @classmethod
    def from_sumo(cls, direction: str) -> Turn:
        """SUMO's ``dir`` attribute: s, r, l, t (turnaround), T (turnaround in left-hand
        traffic, :data:`TURNAROUNDS`), R/L (partly), invalid."""
        return {
            "s": cls.STRAIGHT,
            "r": cls.RIGHT,
            "R": cls.RIGHT,
            "l": cls.LEFT,
            "L": cls.LEFT,
            "t": cls.UTURN,
            "T": cls.UTURN,
        }.get(direction, cls.STRAIGHT)


class Shape(StrEnum):
    """The intersection's shape; the paper's ``|N_i|`` follows from it (4 for +, 3 for T)."""

    PLUS = "+"
    T = "T"
    OTHER = "other"


@dataclass(frozen=True)
class SignalLink:
    """One index of the signal state string: a vehicle movement or a pedestrian crossing."""

    index: int
    from_lane: str
    to_lane: str
    via_lane: str
    turn: Turn | None  # None for a pedestrian crossing link
    approach: int | None  # index into Intersection.approaches (vehicle links)
    crosswalk: int | None  # index into Intersection.crosswalks (crossing links)

    @property
    def is_pedestrian(self) -> bool:
        return self.crosswalk is not None


@dataclass(frozen=True)
class Approach:
    """Incoming road from one direction, aggregated back from the stop line.

    ``lanes`` are the stop-line lanes; ``detector_lanes`` add the lanes that feed them back to
    the detection range (on joined junction clusters the stop-line lane may be under a metre
    long, so a queue must be counted along the approach, not on the last lane piece;
    docs/benchmarks.md, RESCO maps).
    """

    index: int
    edge: str
    lanes: tuple[str, ...]
    detector_lanes: tuple[str, ...]
    heading_deg: float  # direction of travel towards the intersection, 0 = north, clockwise
    turns: tuple[Turn, ...]
    upstream: str | None  # the nearest signalised intersection upstream, None at the border
    speed_mps: float
    width_m: float
    # per stop-line lane (same order as ``lanes``): the lanes feeding it back to the detection
    # range, itself excluded; a lane feeding two stop-line lanes is listed for both
    feeders: tuple[tuple[str, ...], ...] = ()

    @property
    def compass(self) -> str:
        """Where the approach comes *from*: N, E, S or W (vehicles from N travel south)."""
        origin = (self.heading_deg + 180.0) % 360.0
        return "NESW"[int(((origin + 45.0) % 360.0) // 90.0)]


@dataclass(frozen=True)
class Crosswalk:
    """A signalised pedestrian crossing over one leg of the intersection.

    ``left`` and ``right`` are the walking areas at its two ends, as seen from the centre of
    the intersection looking out along the leg: the paper's ``m_L`` and ``m_R``.
    """

    index: int
    edge: str  # the crossing's internal edge id (":J_c0")
    crossed_edges: tuple[str, ...]
    approach: int | None  # the approach whose leg it crosses, if the leg has an incoming road
    length_m: float
    width_m: float
    left_area: str  # walking-area edge id at the left end
    right_area: str  # walking-area edge id at the right end
    links: tuple[int, ...]  # signal link indices that control it


@dataclass(frozen=True)
class ProgramPhase:
    """One phase of the network's own (static) signal program for an intersection."""

    state: str
    duration_s: float

    @property
    def is_green(self) -> bool:
        """A phase that gives some movement green and is no transition (no yellow)."""
        return ("G" in self.state or "g" in self.state) and "y" not in self.state.lower()


@dataclass(frozen=True)
class Intersection:
    """One traffic-light-controlled intersection (possibly a joined cluster of junctions)."""

    id: str  # the traffic light id
    junctions: tuple[str, ...]
    x: float
    y: float
    approaches: tuple[Approach, ...]
    crosswalks: tuple[Crosswalk, ...]
    links: tuple[SignalLink, ...]
    foes: tuple[tuple[bool, ...], ...]  # foes[i][j]: links i and j conflict
    neighbours: tuple[str, ...]  # signalised intersections one road link away
    shape: Shape
    outgoing_lanes: tuple[str, ...] = ()
    program: tuple[ProgramPhase, ...] = ()  # the network's own static program
    program_id: str = "0"
    lefthand: bool = False  # left-hand traffic: the right turn crosses the oncoming traffic
    # yields[i][j]: link i gives way to link j where they conflict (the junction's
    # ``response``); () when not read. Conflicting links that each give way to the other are
    # never green together in the network's own program (netconvert makes both brake).
    yields: tuple[tuple[bool, ...], ...] = ()

    @property
    def far_turn(self) -> Turn:
        """The turn across the oncoming traffic: left, or right in left-hand traffic (the
        one NEMA's protected "left" phases protect)."""
        return Turn.RIGHT if self.lefthand else Turn.LEFT

    @property
    def near_turn(self) -> Turn:
        """The turn to the kerb side, which crosses no oncoming traffic."""
        return Turn.LEFT if self.lefthand else Turn.RIGHT

    @property
    def n_links(self) -> int:
        return len(self.links)

    def neither_has_priority(self, i: int, j: int) -> bool:
        """Links ``i`` and ``j`` conflict, do not just merge onto one road, and each must give
        way to the other: SUMO has no rule for which goes first, so they cannot share a green
        (permissive or not)."""
        y = self.yields
        if not y or not self.foes[i][j] or not (y[i][j] and y[j][i]):
            return False
        a, b = self.links[i], self.links[j]
        return a.to_lane.rsplit("_", 1)[0] != b.to_lane.rsplit("_", 1)[0]

    # cached_property (the instance is frozen, not slotted): these are read every step
    @cached_property
    def degree(self) -> int:
        """``|N_i|`` of equation (1): the number of legs (4 for +, 3 for T)."""
        legs = {"+": 4, "T": 3}.get(self.shape.value)
        return legs if legs is not None else max(1, len(self.approaches))

    @cached_property
    def crossing_vehicle_links(self) -> tuple[tuple[int, ...], ...]:
        """Per crosswalk (in ``crosswalks`` order), the vehicle links that cross it: foes of
        one of its signal links, in link order."""
        links = self.links
        return tuple(
            tuple(
                j
                for j, link in enumerate(links)
                if not link.is_pedestrian and any(self.foes[j][p] for p in cw.links)
            )
            for cw in self.crosswalks
        )

    @cached_property
    def outgoing_index(self) -> dict[str, int]:
        """Position of each outgoing lane in ``outgoing_lanes`` (do not modify)."""
        return {lane: k for k, lane in enumerate(self.outgoing_lanes)}

    @cached_property
    def vehicle_links(self) -> tuple[tuple[str, int], ...]:
        """(from-lane, link index) of every vehicle link, in link order."""
        return tuple((ln.from_lane, ln.index) for ln in self.links if ln.turn is not None)

    @cached_property
    def stop_lanes(self) -> tuple[tuple[int, tuple[tuple[str, int], ...]], ...]:
        """Per approach with vehicle links (approach order): its index and its stop-line
        lanes in link order, each with one vehicle link leaving it (the link's per-lane
        counts are the lane's)."""
        result = []
        for ap in self.approaches:
            lanes: dict[str, int] = {}
            for link in self.links:
                if link.approach == ap.index and link.turn is not None:
                    lanes[link.from_lane] = link.index
            if lanes:
                result.append((ap.index, tuple(lanes.items())))
        return tuple(result)

    @cached_property
    def incoming_lanes(self) -> dict[str, tuple[int, int, int]]:
        """Every lane the approaches count, and where: ``(k, i, 0)`` for lane ``i`` of
        ``stop_lanes[k]`` (a stop-line lane; where a lane is in two, the later), else
        ``(-1, approach index, its number of lanes)`` for an upstream detector lane (the first
        approach listing it). Do not modify."""
        found: dict[str, tuple[int, int, int]] = {}
        for k, (_, lanes) in enumerate(self.stop_lanes):
            for i, (lane, _) in enumerate(lanes):
                found[lane] = (k, i, 0)
        for ap in self.approaches:
            for lane in ap.detector_lanes:
                found.setdefault(lane, (-1, ap.index, len(ap.lanes)))
        return found

    def conflicts(self, i: int, j: int) -> bool:
        return self.foes[i][j]

    def movements(self, green: str) -> GreenMovements:
        """What the signal state ``green`` lets move here (worked out once per state: the
        controllers ask at every decision, for the few states of their action set)."""
        known = self._movements
        found = known.get(green)
        if found is None:
            found = known[green] = GreenMovements.of(self, green)
        return found

    @cached_property
    def _movements(self) -> dict[str, GreenMovements]:
        return {}


@dataclass(frozen=True)
class GreenMovements:
    """The vehicle lanes and crosswalks one signal state serves at one intersection.

    - ``lanes``: per incoming lane with a green (``G``) or permissive green (``g``) vehicle
      link, in the order of its first such link: the lane, the position in
      ``outgoing_lanes`` of each such link's to-lane (``None`` if it is not one), and whether
      one of them is a priority green;
    - ``served``: those lanes, as a set;
    - ``links``: every link, vehicle or pedestrian, showing ``G`` or ``g``;
    - ``walk_crosswalks``: the crosswalks with ``G`` (WALK) on one of their links.
    """

    lanes: tuple[tuple[str, tuple[int | None, ...], bool], ...]
    served: frozenset[str]
    links: tuple[int, ...]
    walk_crosswalks: tuple[int, ...]

    @classmethod
    def of(cls, intersection: Intersection, green: str) -> GreenMovements:
        inter = intersection
        down_index = inter.outgoing_index
        by_lane: dict[str, list[int]] = {}
        for link in inter.links:
            if link.turn is not None and green[link.index] in "Gg":
                by_lane.setdefault(link.from_lane, []).append(link.index)
        lanes = tuple(
            (
                lane,
                tuple(down_index.get(inter.links[i].to_lane) for i in links),
                any(green[i] == "G" for i in links),
            )
            for lane, links in by_lane.items()
        )
        return cls(
            lanes=lanes,
            served=frozenset(by_lane),
            links=tuple(link.index for link in inter.links if green[link.index] in "Gg"),
            walk_crosswalks=tuple(
                cw.index for cw in inter.crosswalks if any(green[i] == "G" for i in cw.links)
            ),
        )


@dataclass(frozen=True)
class NetworkModel:
    """All signalised intersections of a network, keyed by traffic light id."""

    net_file: str
    intersections: dict[str, Intersection]

    @property
    def ids(self) -> tuple[str, ...]:
        return tuple(sorted(self.intersections))

    def __getitem__(self, tls_id: str) -> Intersection:
        return self.intersections[tls_id]

    def __len__(self) -> int:
        return len(self.intersections)

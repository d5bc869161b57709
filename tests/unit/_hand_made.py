"""Hand-made intersections and snapshots for unit tests (no network file, no SUMO).

- :func:`plus_intersection`: a "+" with approaches N, E, S, W (in that index order), each
  with lane ``_0`` serving right + straight and lane ``_1`` serving left, and one crosswalk
  over every leg. Vehicle links are 0..11 (per approach: right, straight, left), crossing
  links 12..15 (crosswalk k crosses the leg of approach k).
- :func:`t_intersection`: a "T" with approaches W, E, S (no north leg), the same lane rule
  for the turns that exist, and three crosswalks.

Conflicts (``foes``) come from a simple geometric rule, good enough for tests: legs sit on a
circle, right-hand traffic enters a leg 10° anticlockwise of its axis and leaves 10°
clockwise of it, a crosswalk spans ±20° over its leg; two movements conflict when their
chords cross or they end on the same leg (a merge), never when they start on the same leg.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import replace

from crosslight.control.actions import build_action_set
from crosslight.control.base import Controller, SignalStatus, Stage
from crosslight.model.right_of_way import JunctionRequest, LinkRow, SignalRightOfWay
from crosslight.model.snapshot import IntersectionSnapshot
from crosslight.model.topology import (
    Approach,
    Crosswalk,
    Intersection,
    NetworkModel,
    Shape,
    SignalLink,
    Turn,
)

_ANGLE = {"N": 0, "E": 90, "S": 180, "W": 270}


def _between(x: float, a: float, b: float) -> bool:
    """x strictly inside the clockwise arc from a to b."""
    return 0 < (x - a) % 360 < (b - a) % 360


def _chords_cross(p: tuple[float, float], q: tuple[float, float]) -> bool:
    return _between(q[0], *p) != _between(q[1], *p)


def _turn(from_angle: float, to_angle: float) -> Turn:
    """Right-hand traffic entering at ``from_angle`` and leaving at ``to_angle``."""
    rel = (to_angle - from_angle) % 360
    if rel < 135:
        return Turn.LEFT
    if rel <= 225:
        return Turn.STRAIGHT
    return Turn.RIGHT


def _build(
    tls_id: str,
    legs: Sequence[str],
    neighbours: Sequence[str],
    shape: Shape,
    *,
    angles: Mapping[str, float] | None = None,
    incoming: Sequence[str] | None = None,
    shared: bool = False,
) -> Intersection:
    """``angles``: leg positions (default N/E/S/W); ``incoming``: legs with an approach (the
    others are one-way out); ``shared``: one lane per approach carrying every turn."""
    angle = dict(angles) if angles is not None else {leg: float(_ANGLE[leg]) for leg in legs}
    approaches: list[Approach] = []
    links: list[SignalLink] = []
    chords: list[tuple[tuple[float, float], str, str]] = []  # chord, start leg, exit leg
    order = {Turn.RIGHT: 0, Turn.STRAIGHT: 1, Turn.LEFT: 2}
    for leg in incoming if incoming is not None else legs:
        a_index = len(approaches)
        edge = f"{leg}2{tls_id}"
        exits = sorted(
            (e for e in legs if e != leg),
            key=lambda e: (order[_turn(angle[leg], angle[e])], (angle[e] - angle[leg]) % 360),
        )
        turns: list[Turn] = []
        for exit_leg in exits:
            turn = _turn(angle[leg], angle[exit_leg])
            turns.append(turn)
            lane = f"{edge}_1" if turn is Turn.LEFT and not shared else f"{edge}_0"
            links.append(
                SignalLink(
                    index=len(links),
                    from_lane=lane,
                    to_lane=f"{tls_id}2{exit_leg}_0",
                    via_lane=f":{tls_id}_{len(links)}_0",
                    turn=turn,
                    approach=a_index,
                    crosswalk=None,
                )
            )
            chord = (angle[leg] - 10.0, angle[exit_leg] + 10.0)
            chords.append((chord, leg, exit_leg))
        lanes = (f"{edge}_0",) if shared else (f"{edge}_0", f"{edge}_1")
        approaches.append(
            Approach(
                index=a_index,
                edge=edge,
                lanes=lanes,
                detector_lanes=lanes,
                heading_deg=float((angle[leg] + 180) % 360),
                turns=tuple(turns),
                upstream=neighbours[a_index] if a_index < len(neighbours) else None,
                speed_mps=13.9,
                width_m=6.4,
            )
        )
    crosswalks: list[Crosswalk] = []
    for c_index, leg in enumerate(legs):
        link_index = len(links)
        links.append(
            SignalLink(
                index=link_index,
                from_lane=f":{tls_id}_w{c_index}_0",
                to_lane=f":{tls_id}_w{(c_index + 1) % len(legs)}_0",
                via_lane=f":{tls_id}_c{c_index}_0",
                turn=None,
                approach=None,
                crosswalk=c_index,
            )
        )
        chords.append(((angle[leg] - 20.0, angle[leg] + 20.0), leg, ""))
        crosswalks.append(
            Crosswalk(
                index=c_index,
                edge=f":{tls_id}_c{c_index}",
                crossed_edges=(f"{leg}2{tls_id}", f"{tls_id}2{leg}"),
                approach=next((a.index for a in approaches if a.edge == f"{leg}2{tls_id}"), None),
                length_m=12.8,
                width_m=4.0,
                left_area=f":{tls_id}_w{c_index}",
                right_area=f":{tls_id}_w{(c_index + 1) % len(legs)}",
                links=(link_index,),
            )
        )
    foes = tuple(
        tuple(_conflict(chords[i], chords[j]) if i != j else False for j in range(len(links)))
        for i in range(len(links))
    )
    return Intersection(
        id=tls_id,
        junctions=(tls_id,),
        x=0.0,
        y=0.0,
        approaches=tuple(approaches),
        crosswalks=tuple(crosswalks),
        links=tuple(links),
        foes=foes,
        neighbours=tuple(neighbours),
        shape=shape,
        outgoing_lanes=tuple(f"{tls_id}2{leg}_0" for leg in legs),
    )


def _conflict(
    a: tuple[tuple[float, float], str, str], b: tuple[tuple[float, float], str, str]
) -> bool:
    (chord_a, start_a, exit_a), (chord_b, start_b, exit_b) = a, b
    is_crossing_a, is_crossing_b = exit_a == "", exit_b == ""
    if is_crossing_a and is_crossing_b:
        return False
    if not (is_crossing_a or is_crossing_b):
        if start_a == start_b:
            return False
        if exit_a == exit_b:
            return True
    return _chords_cross(chord_a, chord_b)


def plus_intersection(
    tls_id: str = "C", neighbours: Sequence[str] = ("n", "e", "s", "w")
) -> Intersection:
    """A "+" intersection (|N_i| = 4) with 12 vehicle links and 4 crosswalks."""
    return _build(tls_id, ("N", "E", "S", "W"), neighbours, Shape.PLUS)


def t_intersection(tls_id: str = "T", neighbours: Sequence[str] = ("w", "e", "s")) -> Intersection:
    """A "T" intersection (|N_i| = 3) without a north leg: 6 vehicle links, 3 crosswalks."""
    return _build(tls_id, ("W", "E", "S"), neighbours, Shape.T)


def shared_lane_plus(tls_id: str = "S") -> Intersection:
    """A "+" whose approaches have one lane each, carrying right, straight and left."""
    return _build(tls_id, ("N", "E", "S", "W"), ("n", "e", "s", "w"), Shape.PLUS, shared=True)


def one_way_plus(tls_id: str = "O") -> Intersection:
    """A "+" where the east-west road is one-way eastbound: approaches N, S and W only."""
    return _build(
        tls_id, ("N", "E", "S", "W"), ("n", "s", "w"), Shape.PLUS, incoming=("N", "S", "W")
    )


def five_leg(tls_id: str = "F") -> Intersection:
    """A five-leg junction (legs every 72°, shared single lanes), as joined OSM clusters are."""
    legs = ("A", "B", "C", "D", "E")
    angles = {leg: 72.0 * k for k, leg in enumerate(legs)}
    return _build(tls_id, legs, ("a", "b", "c", "d", "e"), Shape.OTHER, angles=angles, shared=True)


def snapshot_for(
    intersection: Intersection,
    *,
    veh_queue: Sequence[int] | None = None,
    lane_queues: Mapping[str, int] | None = None,
    ped_waiting: Sequence[tuple[int, int]] | None = None,
    ped_crossing: Sequence[int] | None = None,
    time: float = 0.0,
) -> IntersectionSnapshot:
    """A snapshot with consistent shapes; queues from ``lane_queues`` (per lane id) if given.

    With ``lane_queues``, approach queues are the sums over each approach's lanes and each
    vehicle link shows its from-lane's queue. With only ``veh_queue``, link queues are 0.
    """
    lanes = dict(lane_queues or {})
    if lane_queues is not None:
        approach_queues = tuple(
            sum(lanes.get(ln, 0) for ln in a.lanes) for a in intersection.approaches
        )
    else:
        approach_queues = tuple(veh_queue or (0,) * len(intersection.approaches))
    by_link = tuple(
        0 if link.is_pedestrian else lanes.get(link.from_lane, 0) for link in intersection.links
    )
    n_cross = len(intersection.crosswalks)
    return IntersectionSnapshot(
        time=time,
        tls_id=intersection.id,
        veh_queue=approach_queues,
        veh_approaching=approach_queues,
        veh_queue_by_link=by_link,
        veh_present_by_link=by_link,
        veh_upstream_by_link=(0,) * intersection.n_links,
        downstream_present=(0,) * len(intersection.outgoing_lanes),
        ped_waiting=tuple(ped_waiting or ((0, 0),) * n_cross),
        ped_crossing=tuple(ped_crossing or (0,) * n_cross),
        signal_state="r" * intersection.n_links,
    )


def right_of_way_of(network: NetworkModel) -> dict[str, SignalRightOfWay]:
    """Right-of-way data for the signal monitor from hand-made intersections (they have no
    network file): one junction per intersection, the model's foes, and of two foes one gives
    way to the other, as netconvert decides it for links that may be green together: a turn
    to a through, a left to a right, a vehicle to a crossing (equal kinds: the higher index)."""
    out: dict[str, SignalRightOfWay] = {}
    rank = {None: 0, Turn.STRAIGHT: 1, Turn.RIGHT: 2, Turn.LEFT: 3, Turn.UTURN: 4}
    for tls_id in network.ids:
        inter = network[tls_id]
        n = inter.n_links
        order = [(rank[link.turn], link.index) for link in inter.links]
        columns = list(reversed(range(n)))  # the bits read right to left
        rows = tuple(
            "".join("1" if inter.foes[i][j] else "0" for j in reversed(range(n))) for i in range(n)
        )
        yields = tuple(
            "".join("1" if inter.foes[i][j] and order[i] > order[j] else "0" for j in columns)
            for i in range(n)
        )
        out[tls_id] = SignalRightOfWay(
            tls_id,
            n,
            tuple((LinkRow(tls_id, i),) for i in range(n)),
            tuple(link.is_pedestrian for link in inter.links),
            {tls_id: JunctionRequest(rows, yields)},
            None,
            tuple(frozenset({link.to_lane.rsplit("_", 1)[0]}) for link in inter.links),
        )
    return out


def as_present(intersection: Intersection, snapshot: IntersectionSnapshot) -> IntersectionSnapshot:
    """``snapshot`` with the vehicles present = the halting ones and no downstream load (what
    the pressure-based features read; :func:`snapshot_for` fills only the queues)."""
    return replace(
        snapshot,
        veh_present_by_link=snapshot.veh_queue_by_link,
        downstream_present=(0,) * len(intersection.outgoing_lanes),
    )


def green_status(action: int, legal: tuple[int, ...], elapsed: float = 12.0) -> SignalStatus:
    """A green that may end now, ``elapsed`` s old, with the given legal successors."""
    return SignalStatus(action, Stage.GREEN, elapsed, True, legal)


def plus_pair() -> NetworkModel:
    """Two "+" intersections A and B, each the other's neighbour."""
    a = plus_intersection("A", neighbours=("B",))
    b = plus_intersection("B", neighbours=("A",))
    return NetworkModel("hand-made", {"A": a, "B": b})


def reset_on_plus_pair(controller: Controller, seed: int = 1) -> NetworkModel:
    """Reset ``controller`` on :func:`plus_pair` with NEMA-4 action sets; return the network."""
    network = plus_pair()
    sets = {tls: build_action_set(network[tls], 4) for tls in network.ids}
    controller.reset(network, sets, seed)
    return network

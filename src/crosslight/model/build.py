"""Build the intersection model once, offline, from a ``.net.xml`` (via sumolib).

For every traffic light: its approaches (incoming edges, lanes, movements, detector lanes back
to a detection range, the upstream signalised intersection), its crosswalks (with their left and
right walking areas), its signal links and their conflict matrix (from the net's
``<request foes=...>``), its neighbours and its shape.
"""

from __future__ import annotations

import hashlib
import math
import os
import pickle
import xml.etree.ElementTree as ET
from collections import defaultdict, deque
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from crosslight.errors import NetworkError
from crosslight.model.topology import (
    Approach,
    Crosswalk,
    Intersection,
    NetworkModel,
    ProgramPhase,
    Shape,
    SignalLink,
    Turn,
    is_vehicle_lane,
)

# the modules the model is built with besides this one: their source is in the cache key
_BUILT_FROM = ("topology.py", "nema.py")
DETECTION_RANGE_M = 200.0  # count queues 200 m back along the approach (docs/benchmarks.md)
UPSTREAM_SEARCH_M = 2000.0  # how far back to look for the upstream signalised intersection

_NO_TLS_HINT = (
    "crosslight controls signalised intersections; add signals with netconvert -s NET -o NEW "
    "and --tls.set J1,J2 (those junctions) or --tls.guess --tls.guess.threshold 0 (netconvert "
    "picks the junctions, small roads included), or tag them highway=traffic_signals in "
    "OpenStreetMap, or pick another network"
)


def read_net(net_file: Path) -> Any:
    """Read a network with internal lanes, pedestrian connections and programs."""
    import sumolib

    path = Path(net_file)
    if not path.is_file():
        raise NetworkError(f"network file {path} not found: check the path or rebuild the scenario")
    try:
        ET.parse(path)  # sumolib's SAX reader reports malformed XML obscurely; check first
    except ET.ParseError as exc:
        raise NetworkError(f"network file {path} is not valid XML ({exc}): rebuild it") from None
    try:
        return sumolib.net.readNet(
            str(path), withInternal=True, withPedestrianConnections=True, withPrograms=True
        )
    except Exception as exc:  # sumolib raises bare exceptions on semantic problems
        raise NetworkError(
            f"network file {path} could not be read as a SUMO network: {exc}"
        ) from None


def cached_network_model(
    net_file: Path, cache_dir: Path, *, detection_range_m: float = DETECTION_RANGE_M
) -> NetworkModel:
    """:func:`build_network_model`, kept as a pickle in ``cache_dir``.

    Keyed by the network file (path, size, modification time), the detection range and the
    source of the code that builds the model, so an edited network or a changed builder is
    built again. Reading the pickle spares a run importing sumolib and parsing the network
    (0.3-0.6 s and tens of MiB on the RESCO maps, docs/benchmarks.md). A cache that cannot be
    read or written is ignored: the model is built as without it.
    """
    path = Path(net_file)
    try:
        stat = path.resolve().stat()
    except OSError:
        return build_network_model(path, detection_range_m=detection_range_m)  # its error
    digest = hashlib.sha256()
    for part in (str(path.resolve()), str(stat.st_size), str(stat.st_mtime_ns),
                 repr(detection_range_m)):  # fmt: skip
        digest.update(part.encode() + b"\0")
    for module in (Path(__file__), *(Path(__file__).with_name(m) for m in _BUILT_FROM)):
        digest.update(module.read_bytes())
    cached = cache_dir / f"{digest.hexdigest()[:24]}.pickle"
    try:
        model = pickle.loads(cached.read_bytes())
        if isinstance(model, NetworkModel):
            return model
    except (OSError, pickle.UnpicklingError, EOFError, AttributeError, ImportError, TypeError):
        pass
    model = build_network_model(path, detection_range_m=detection_range_m)
    try:
        cache_dir.mkdir(parents=True, exist_ok=True)
        tmp = cached.with_name(f"{cached.name}.{os.getpid()}.tmp")  # private: parallel runs
        tmp.write_bytes(pickle.dumps(model, protocol=pickle.HIGHEST_PROTOCOL))
        tmp.replace(cached)
    except OSError:
        pass
    return model


def build_network_model(
    net_file: Path, *, detection_range_m: float = DETECTION_RANGE_M
) -> NetworkModel:
    """The :class:`NetworkModel` of every traffic light in ``net_file``."""
    net = read_net(net_file)
    tls_list = drivable_signals(net)
    if not tls_list:
        rail = len(net.getTrafficLights())
        what = f" (only {rail} rail signals or level crossings, which SUMO drives)" if rail else ""
        raise NetworkError(
            f"network {Path(net_file).name} has no traffic lights{what}: {_NO_TLS_HINT}"
        )
    node_tls = _node_to_tls(tls_list)
    _refuse_unregulated(net, node_tls, Path(net_file).name)
    lefthand = _is_lefthand(Path(net_file))
    nema = _nema_clearances(Path(net_file)) if _has_nema(tls_list) else {}
    partial = {
        tls.getID(): _build_intersection(
            net, tls, node_tls, detection_range_m, lefthand, nema.get(tls.getID(), {})
        )
        for tls in tls_list
    }
    partial = {k: v for k, v in partial.items() if v.links}
    if not partial:
        raise NetworkError(f"network {Path(net_file).name} has no controlled links: {_NO_TLS_HINT}")
    # Neighbours in either direction: j upstream of i, or i upstream of j.
    adjacency: dict[str, set[str]] = defaultdict(set)
    for tls_id, inter in partial.items():
        for approach in inter.approaches:
            if approach.upstream and approach.upstream != tls_id and approach.upstream in partial:
                adjacency[tls_id].add(approach.upstream)
                adjacency[approach.upstream].add(tls_id)
    intersections = {
        tls_id: _replace_neighbours(inter, tuple(sorted(adjacency[tls_id])))
        for tls_id, inter in sorted(partial.items())
    }
    return NetworkModel(net_file=str(net_file), intersections=intersections)


def _refuse_unregulated(net: Any, node_tls: Mapping[str, str], name: str) -> None:
    """A signalised junction of type ``traffic_light_unregulated`` has no right of way in
    the network (no ``<request>``): SUMO's vehicles and people there heed only the signal,
    and nothing tells which movements conflict. The action sets, the shield and the signal
    monitor would take every movement for compatible: greens across each other's paths and
    WALK beside turning traffic, with collisions and waits that mean nothing."""
    unregulated = sorted(
        node for node in node_tls if net.getNode(node).getType() == "traffic_light_unregulated"
    )
    if unregulated:
        shown = ", ".join(repr(n) for n in unregulated[:3])
        more = f" and {len(unregulated) - 3} more" if len(unregulated) > 3 else ""
        which = f"junctions {shown}{more} are" if len(unregulated) > 1 else f"junction {shown} is"
        raise NetworkError(
            f"network {name}: {which} traffic_light_unregulated, so the network says nothing "
            "about which movements conflict there and no signal plan can be checked; build "
            "it with junction type traffic_light (netconvert or "
            'netgenerate -j traffic_light, or type="traffic_light" in the node file)'
        )


def _replace_neighbours(inter: Intersection, neighbours: tuple[str, ...]) -> Intersection:
    return replace(inter, neighbours=neighbours)


@dataclass(frozen=True)
class NetworkFeatures:
    """What a network has that changes how crosslight reads it (``scenario show``)."""

    rail_lights: int  # rail signals and level crossings: SUMO drives them, crosslight not
    nema_programs: int  # traffic lights whose program is NEMA dual-ring logic
    internal_links: bool  # False: built with netconvert --no-internal-links


def network_features(net_file: Path) -> NetworkFeatures:
    """The :class:`NetworkFeatures` of ``net_file``, in one reading of it."""
    rail = nema = signals = with_internal = 0
    for _event, elem in ET.iterparse(net_file):
        tag = elem.tag
        if tag == "junction":
            kind = elem.get("type", "")
            if kind in ("rail_signal", "rail_crossing"):
                rail += 1
            elif kind.startswith("traffic_light"):
                signals += 1
                with_internal += bool((elem.get("intLanes") or "").strip())
        elif tag == "tlLogic" and elem.get("type") == "NEMA":
            nema += 1
        if tag in ("edge", "junction", "tlLogic", "connection"):
            elem.clear()
    return NetworkFeatures(rail, nema, signals == 0 or with_internal > 0)


def _is_lefthand(net_file: Path) -> bool:
    """Whether the network drives on the left (``<net lefthand="true">``, netconvert's
    ``--lefthand``), read from the root element alone."""
    for _event, elem in ET.iterparse(net_file, events=("start",)):
        return elem.get("lefthand", "false").lower() in ("true", "1")
    return False


def drivable_signals(net: Any) -> list[Any]:
    """The network's traffic lights with a signal program (``<tlLogic>``): the ones a
    controller may drive. sumolib also lists rail signals and level crossings (the
    ``tl`` of their connections), which have no program: SUMO drives them from the trains
    themselves, and a state set from outside would cut across that."""
    return [tls for tls in net.getTrafficLights() if tls.getPrograms()]


def _node_to_tls(tls_list: list[Any]) -> dict[str, str]:
    """Which traffic light controls each junction (joined clusters map several to one)."""
    result: dict[str, str] = {}
    for tls in tls_list:
        for in_lane, _out, _idx in tls.getConnections():
            result[in_lane.getEdge().getToNode().getID()] = tls.getID()
    return result


def _heading_deg(shape: list[tuple[float, float]]) -> float:
    """Compass heading (0 = north, clockwise) of travel along the last segment of a shape."""
    (x0, y0), (x1, y1) = shape[-2][:2], shape[-1][:2]
    return math.degrees(math.atan2(x1 - x0, y1 - y0)) % 360.0


def _build_intersection(
    net: Any,
    tls: Any,
    node_tls: dict[str, str],
    detection_range_m: float,
    lefthand: bool,
    nema: Mapping[str, Mapping[int, tuple[float, float]]],
) -> Intersection:
    tls_id: str = tls.getID()
    by_index: dict[int, tuple[Any, Any]] = {}
    for in_lane, out_lane, idx in tls.getConnections():
        by_index.setdefault(int(idx), (in_lane, out_lane))
    if not by_index:
        return _empty_intersection(tls_id)
    n_links = max(by_index) + 1

    nodes = sorted({in_lane.getEdge().getToNode().getID() for in_lane, _ in by_index.values()})
    cx = sum(net.getNode(n).getCoord()[0] for n in nodes) / len(nodes)
    cy = sum(net.getNode(n).getCoord()[1] for n in nodes) / len(nodes)

    # Approaches: one per incoming (non-internal) edge with vehicle links.
    approach_edges: list[str] = []
    crossing_edges: list[str] = []
    link_info: dict[int, tuple[str, str, str, Turn | None]] = {}
    for idx in range(n_links):
        if idx not in by_index:
            continue
        in_lane, out_lane = by_index[idx]
        out_edge = out_lane.getEdge()
        if out_edge.getFunction() == "crossing":
            if out_edge.getID() not in crossing_edges:
                crossing_edges.append(out_edge.getID())
            link_info[idx] = (in_lane.getID(), out_lane.getID(), "", None)
            continue
        conn = _find_connection(in_lane, out_lane, idx)
        turn = Turn.from_sumo(conn.getDirection()) if conn is not None else Turn.STRAIGHT
        via = conn.getViaLaneID() if conn is not None else ""
        link_info[idx] = (in_lane.getID(), out_lane.getID(), via or "", turn)
        edge_id = in_lane.getEdge().getID()
        if edge_id not in approach_edges:
            approach_edges.append(edge_id)

    approach_edges.sort(key=lambda e: _heading_deg(net.getEdge(e).getLanes()[0].getShape()))
    approaches = tuple(
        _build_approach(net, i, edge_id, by_index, link_info, node_tls, tls_id, detection_range_m)
        for i, edge_id in enumerate(approach_edges)
    )
    approach_of_edge = {a.edge: a.index for a in approaches}

    crosswalks = tuple(
        _build_crosswalk(net, i, edge_id, by_index, approach_of_edge, (cx, cy))
        for i, edge_id in enumerate(crossing_edges)
    )
    crosswalk_of_edge = {c.edge: c.index for c in crosswalks}

    links: list[SignalLink] = []
    for idx in range(n_links):
        if idx not in link_info:  # an unused index: keep positions aligned with the state string
            links.append(SignalLink(idx, "", "", "", None, None, None))
            continue
        from_lane, to_lane, via, link_turn = link_info[idx]
        if link_turn is None:
            cw = crosswalk_of_edge[net.getLane(to_lane).getEdge().getID()]
            links.append(SignalLink(idx, from_lane, to_lane, via, None, None, cw))
        else:
            ap = approach_of_edge[net.getLane(from_lane).getEdge().getID()]
            links.append(SignalLink(idx, from_lane, to_lane, via, link_turn, ap, None))

    foes, yields = _conflict_matrix(net, by_index, n_links)
    outgoing = tuple(sorted({lk.to_lane for lk in links if lk.turn is not None and lk.to_lane}))
    program_id, phases = _program(
        tls, frozenset(lk.index for lk in links if lk.is_pedestrian), nema
    )
    return Intersection(
        id=tls_id,
        junctions=tuple(nodes),
        x=cx,
        y=cy,
        approaches=approaches,
        crosswalks=crosswalks,
        links=tuple(links),
        foes=foes,
        neighbours=(),
        shape=_shape(net, nodes, approaches),
        outgoing_lanes=outgoing,
        program=phases,
        program_id=program_id,
        lefthand=lefthand,
        yields=yields,
    )


def _empty_intersection(tls_id: str) -> Intersection:
    return Intersection(tls_id, (), 0.0, 0.0, (), (), (), (), (), Shape.OTHER)


def _find_connection(in_lane: Any, out_lane: Any, idx: int) -> Any:
    candidates = [c for c in in_lane.getOutgoing() if c.getToLane() is out_lane]
    for conn in candidates:
        if conn.getTLLinkIndex() == idx:
            return conn
    return candidates[0] if candidates else None


def _build_approach(
    net: Any,
    index: int,
    edge_id: str,
    by_index: dict[int, tuple[Any, Any]],
    link_info: dict[int, tuple[str, str, str, Turn | None]],
    node_tls: dict[str, str],
    tls_id: str,
    detection_range_m: float,
) -> Approach:
    edge = net.getEdge(edge_id)
    lanes = tuple(lane.getID() for lane in _vehicle_lanes(edge))
    turns = tuple(
        sorted(
            {
                info[3]
                for i, info in link_info.items()
                if info[3] is not None and by_index[i][0].getEdge().getID() == edge_id
            },
            key=list(Turn).index,
        )
    )
    width = sum(lane.getWidth() for lane in edge.getLanes())
    return Approach(
        index=index,
        edge=edge_id,
        lanes=lanes,
        detector_lanes=_detector_lanes(net, edge, detection_range_m, node_tls),
        feeders=tuple(
            _detector_lanes(net, edge, detection_range_m, node_tls, start=[lane])[1:]
            for lane in (net.getLane(lane_id) for lane_id in lanes)
        ),
        heading_deg=_heading_deg(edge.getLanes()[0].getShape()),
        turns=turns,
        upstream=_upstream_tls(net, edge, node_tls, tls_id),
        speed_mps=float(edge.getSpeed()),
        width_m=float(width),
    )


def _vehicle_lanes(edge: Any) -> list[Any]:
    return [lane for lane in edge.getLanes() if is_vehicle_lane(lane.allows)]


def _detector_lanes(
    net: Any,
    edge: Any,
    range_m: float,
    node_tls: dict[str, str],
    start: list[Any] | None = None,
) -> tuple[str, ...]:
    """Lanes of ``edge`` (or just ``start``) plus the lanes feeding them back to ``range_m``
    from the stop line.

    The walk stops at signalised junctions: their queues belong to that intersection.
    """
    result: list[str] = []
    seen: set[str] = set()
    first = start if start is not None else _vehicle_lanes(edge)
    queue: deque[tuple[Any, float]] = deque((lane, 0.0) for lane in first)
    while queue:
        lane, covered = queue.popleft()
        if lane.getID() in seen:
            continue
        seen.add(lane.getID())
        result.append(lane.getID())
        covered += lane.getLength()
        if covered >= range_m:
            continue
        from_node = lane.getEdge().getFromNode()
        if from_node.getID() in node_tls:
            continue
        for pred in _predecessor_lanes(lane):
            queue.append((pred, covered))
    return tuple(result)


def _predecessor_lanes(lane: Any) -> list[Any]:
    preds = []
    for edge in lane.getEdge().getIncoming():
        if edge.getFunction():  # internal, walking area, crossing
            continue
        for pred_lane in _vehicle_lanes(edge):
            if any(c.getToLane() is lane for c in pred_lane.getOutgoing()):
                preds.append(pred_lane)
    return preds


def _upstream_tls(net: Any, edge: Any, node_tls: dict[str, str], tls_id: str) -> str | None:
    """The nearest signalised intersection reached by following the road backwards."""
    start = edge.getFromNode()
    frontier: deque[tuple[Any, Any, float]] = deque([(start, edge, 0.0)])
    visited: set[str] = set()
    while frontier:
        node, via_edge, dist = frontier.popleft()
        if node.getID() in visited:
            continue
        visited.add(node.getID())
        owner = node_tls.get(node.getID())
        if owner is not None and owner != tls_id:
            return owner
        if owner == tls_id and dist > 0:
            continue  # looped back to ourselves (inner edge of a joined cluster)
        if dist > UPSTREAM_SEARCH_M:
            continue
        for incoming in node.getIncoming():
            if incoming.getFunction() or not _vehicle_lanes(incoming):
                continue
            if incoming.getFromNode() is via_edge.getToNode():
                continue  # the opposite carriageway of the road we came along
            frontier.append((incoming.getFromNode(), incoming, dist + incoming.getLength()))
    return None


def _build_crosswalk(
    net: Any,
    index: int,
    edge_id: str,
    by_index: dict[int, tuple[Any, Any]],
    approach_of_edge: dict[str, int],
    centre: tuple[float, float],
) -> Crosswalk:
    edge = net.getEdge(edge_id)
    lane = edge.getLanes()[0]
    shape = lane.getShape()
    crossed = tuple(e.getID() for e in edge.getCrossingEdges())
    approach = next((approach_of_edge[e] for e in crossed if e in approach_of_edge), None)
    links = tuple(
        sorted(i for i, (_in, out) in by_index.items() if out.getEdge().getID() == edge_id)
    )
    start_area = _adjacent_walking_area(lane, incoming=True)
    end_area = _adjacent_walking_area(lane, incoming=False)
    # Looking out from the centre along the leg: the end on the left has a positive cross
    # product of (leg direction) x (end - midpoint).
    (sx, sy), (ex, ey) = shape[0][:2], shape[-1][:2]
    mx, my = (sx + ex) / 2, (sy + ey) / 2
    lx, ly = mx - centre[0], my - centre[1]
    start_is_left = lx * (sy - my) - ly * (sx - mx) > 0
    left, right = (start_area, end_area) if start_is_left else (end_area, start_area)
    return Crosswalk(
        index=index,
        edge=edge_id,
        crossed_edges=crossed,
        approach=approach,
        length_m=float(lane.getLength()),
        width_m=float(lane.getWidth()),
        left_area=left,
        right_area=right,
        links=links,
    )


def _adjacent_walking_area(crossing_lane: Any, *, incoming: bool) -> str:
    """The walking area a crossing starts from (``incoming``) or leads to."""
    edge = crossing_lane.getEdge()
    if incoming:
        for pred in edge.getIncoming():
            if pred.getFunction() == "walkingarea":
                return str(pred.getID())
    else:
        for succ in edge.getOutgoing():
            if succ.getFunction() == "walkingarea":
                return str(succ.getID())
    return ""


def _junction_link_order(net: Any, node: Any) -> dict[tuple[str, str], int]:
    """(from lane, to lane) -> the junction's request index, in SUMO's own numbering.

    SUMO numbers a junction's links by its incoming lanes in ``incLanes`` order, each lane's
    connections in order, skipping connections into walking areas; crossings come after.
    """
    order: dict[tuple[str, str], int] = {}
    k = 0
    for lane_id in node._incLanes:
        try:
            lane = net.getLane(lane_id)
        except KeyError:
            continue
        for conn in lane.getOutgoing():
            from_fn = conn.getFromLane().getEdge().getFunction()
            to_fn = conn.getToLane().getEdge().getFunction()
            if to_fn == "walkingarea" or (from_fn == "walkingarea" and to_fn != "crossing"):
                continue
            order.setdefault((conn.getFromLane().getID(), conn.getToLane().getID()), k)
            k += 1
    return order


Matrix = tuple[tuple[bool, ...], ...]


def _conflict_matrix(
    net: Any, by_index: dict[int, tuple[Any, Any]], n_links: int
) -> tuple[Matrix, Matrix]:
    """foes[i][j] over signal link indices, from each junction's ``<request foes=...>``, and
    yields[i][j]: link i gives way to link j there (``response``)."""
    junction_of: dict[int, tuple[Any, int]] = {}
    orders: dict[str, dict[tuple[str, str], int]] = {}
    for idx, (in_lane, out_lane) in by_index.items():
        node = _node_of_link(in_lane, out_lane)
        if node.getID() not in orders:
            orders[node.getID()] = _junction_link_order(net, node)
        j = orders[node.getID()].get((in_lane.getID(), out_lane.getID()))
        if j is not None:
            junction_of[idx] = (node, j)
    rows: list[tuple[bool, ...]] = []
    yield_rows: list[tuple[bool, ...]] = []
    for i in range(n_links):
        row, yields = [], []
        for j in range(n_links):
            a, b = junction_of.get(i), junction_of.get(j)
            foe = gives_way = False
            if a is not None and b is not None and a[0] is b[0] and i != j:
                node = a[0]
                foe = _are_foes(node, a[1], b[1]) or _are_foes(node, b[1], a[1])
                gives_way = foe and _bit(node._prohibits, a[1], b[1])
            row.append(foe)
            yields.append(gives_way)
        rows.append(tuple(row))
        yield_rows.append(tuple(yields))
    return tuple(rows), tuple(yield_rows)


def _are_foes(node: Any, i: int, j: int) -> bool:
    return _bit(node._foes, i, j)


def _bit(rows: dict[int, str], i: int, j: int) -> bool:
    """Bit ``j`` of request row ``i`` (the strings are read right to left: link 0 last)."""
    bits = rows.get(i)
    if bits is None or j >= len(bits):
        return False
    return bool(bits[len(bits) - j - 1] == "1")


def _node_of_link(in_lane: Any, out_lane: Any) -> Any:
    edge = in_lane.getEdge()
    if edge.getFunction() == "walkingarea":
        return out_lane.getEdge().getToNode()
    return edge.getToNode()


def _program(
    tls: Any,
    pedestrian: frozenset[int],
    nema: Mapping[str, Mapping[int, tuple[float, float]]],
) -> tuple[str, tuple[ProgramPhase, ...]]:
    """The network's own program as the cycle of states it shows: a NEMA program's ring
    phases joined into that cycle (:mod:`crosslight.model.nema`). Of several programs, the
    one SUMO runs: the last in the file (each program SUMO loads becomes the light's
    default; sumolib keeps them in file order)."""
    programs = tls.getPrograms()
    if not programs:
        return "0", ()
    program_id = list(programs)[-1]
    program = programs[program_id]
    if program.getType() == "NEMA":
        cycle = _nema_program(program, pedestrian, nema.get(program_id, {}))
        if cycle is not None:
            return program_id, cycle
    phases = tuple(
        ProgramPhase(state=p.state, duration_s=float(p.duration)) for p in program.getPhases()
    )
    return program_id, phases


def _nema_program(
    program: Any, pedestrian: frozenset[int], clearances: Mapping[int, tuple[float, float]]
) -> tuple[ProgramPhase, ...] | None:
    from crosslight.model.nema import DEFAULT_RED_S, DEFAULT_YELLOW_S, RingPhase, nema_cycle

    phases = []
    for p in program.getPhases():
        try:
            name = int(p.name)
        except (TypeError, ValueError):
            return None
        longest = float(p.duration)  # a phase without maxDur runs for its duration at most
        if p.maxDur is not None and float(p.maxDur) > 0:
            longest = float(p.maxDur)
        yellow, red = clearances.get(name, (DEFAULT_YELLOW_S, DEFAULT_RED_S))
        phases.append(RingPhase(name, p.state, min(float(p.duration), longest), yellow, red))
    return nema_cycle(phases, program.getParams(), pedestrian)


def _has_nema(tls_list: Iterable[Any]) -> bool:
    return any(p.getType() == "NEMA" for tls in tls_list for p in tls.getPrograms().values())


def _nema_clearances(net_file: Path) -> dict[str, dict[str, dict[int, tuple[float, float]]]]:
    """Per traffic light and program, each NEMA phase's ``yellow`` and ``red`` (sumolib does
    not keep them), read from the network file's ``<tlLogic type="NEMA">`` elements."""
    from crosslight.model.nema import DEFAULT_RED_S, DEFAULT_YELLOW_S

    found: dict[str, dict[str, dict[int, tuple[float, float]]]] = {}
    for _event, elem in ET.iterparse(net_file):
        if elem.tag == "tlLogic":
            if elem.get("type") == "NEMA":
                times = found.setdefault(elem.get("id", ""), {}).setdefault(
                    elem.get("programID", "0"), {}
                )
                for phase in elem.iter("phase"):
                    try:
                        times[int(phase.get("name", ""))] = (
                            float(phase.get("yellow", DEFAULT_YELLOW_S)),
                            float(phase.get("red", DEFAULT_RED_S)),
                        )
                    except ValueError:
                        continue
            elem.clear()
        elif elem.tag in ("edge", "junction"):
            elem.clear()
    return found


def _shape(net: Any, nodes: Iterable[str], approaches: tuple[Approach, ...]) -> Shape:
    """+ for four legs, T for three: legs are the compass directions roads meet from."""
    legs: set[str] = {a.compass for a in approaches}
    node_ids = set(nodes)
    for node_id in node_ids:
        for edge in net.getNode(node_id).getOutgoing():
            if edge.getFunction() or not _vehicle_lanes(edge):
                continue
            if edge.getToNode().getID() in node_ids:
                continue
            heading = _heading_deg(edge.getLanes()[0].getShape()[:2])
            legs.add("NESW"[int(((heading + 45.0) % 360.0) // 90.0)])
    if len(legs) == 4:
        return Shape.PLUS
    if len(legs) == 3:
        return Shape.T
    return Shape.OTHER

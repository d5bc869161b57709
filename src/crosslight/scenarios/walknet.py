"""The walk network of a SUMO net: which sidewalks, walking areas and crosswalks connect.

netconvert's ``--crossings.guess`` builds no crosswalk at an unsignalised junction across a
road faster than ``--crossings.guess.speed-threshold`` (13.89 m/s). Where a sidewalk meets a
fast ramp that leaves it cut off: in north-east Sunnyvale two signalised junctions on Lawrence
Expressway, with 16 crosswalks, sat in such islands and never saw a pedestrian. The OSM build
finds the junctions where separate parts of the walk network meet and asks netconvert for the
crosswalks it would guess there without the speed limit (see ``osm.py``).

Everything here reads the net XML with ElementTree; nothing runs SUMO.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

PEDESTRIAN = "pedestrian"


@dataclass(frozen=True)
class WalkParts:
    """The connected parts of a walk network, largest first, as sets of edge ids."""

    parts: tuple[frozenset[str], ...]
    part_of: dict[str, int]  # edge id → index into ``parts``

    @property
    def islands(self) -> tuple[frozenset[str], ...]:
        return self.parts[1:]

    def sidewalk_edges_outside_main(self) -> int:
        return sum(1 for part in self.islands for edge in part if not edge.startswith(":"))


def lane_allows(lane: ET.Element, vclass: str) -> bool:
    """Whether a net XML ``<lane>`` lets ``vclass`` use it (its ``allow`` / ``disallow``)."""
    allow = lane.get("allow")
    if allow is not None:
        return not {vclass, "all"}.isdisjoint(allow.split())
    return {vclass, "all"}.isdisjoint((lane.get("disallow") or "").split())


def signal_junctions(root: ET.Element) -> dict[str, ET.Element]:
    """The net's traffic-light junctions by id."""
    return {
        j.get("id", ""): j
        for j in root.iter("junction")
        if (j.get("type") or "").startswith("traffic_light")
    }


def _junction_of(internal_edge: str) -> str:
    """``:J_w0`` / ``:J_c1`` → ``J``."""
    return internal_edge[1:].rsplit("_", 1)[0]


def walk_parts(root: ET.Element) -> WalkParts:
    """Connected parts of the pedestrian lanes joined by the net's connections."""
    walk_lanes: set[tuple[str, str]] = set()
    for edge in root.iter("edge"):
        function = edge.get("function")
        if function == "internal":
            continue
        for lane in edge.iter("lane"):
            if function in ("crossing", "walkingarea") or lane_allows(lane, PEDESTRIAN):
                walk_lanes.add((edge.get("id", ""), lane.get("index", "0")))
    parent: dict[str, str] = {edge: edge for edge, _ in walk_lanes}

    def find(x: str) -> str:
        while parent[x] != x:
            parent[x] = parent[parent[x]]
            x = parent[x]
        return x

    for conn in root.iter("connection"):
        a = (conn.get("from", ""), conn.get("fromLane", "0"))
        b = (conn.get("to", ""), conn.get("toLane", "0"))
        if a in walk_lanes and b in walk_lanes:
            parent[find(a[0])] = find(b[0])
    groups: dict[str, set[str]] = {}
    for edge_id in parent:
        groups.setdefault(find(edge_id), set()).add(edge_id)
    parts = tuple(frozenset(g) for g in sorted(groups.values(), key=lambda g: (-len(g), min(g))))
    return WalkParts(parts, {edge: i for i, part in enumerate(parts) for edge in part})


def junctions_joining_parts(root: ET.Element, parts: WalkParts) -> set[str]:
    """Unsignalised junctions where two or more parts of the walk network meet."""
    signals = signal_junctions(root)
    meeting: dict[str, set[int]] = {}
    for edge in root.iter("edge"):
        edge_id = edge.get("id", "")
        if edge_id not in parts.part_of:
            continue
        if edge.get("function") == "walkingarea":
            ends = [_junction_of(edge_id)]
        elif edge.get("function") is None:
            ends = [edge.get("from", ""), edge.get("to", "")]
        else:
            continue
        for junction in ends:
            meeting.setdefault(junction, set()).add(parts.part_of[edge_id])
    return {j for j, seen in meeting.items() if len(seen) > 1 and j not in signals}


def crossings_at(root: ET.Element, junctions: set[str]) -> list[tuple[str, str]]:
    """``(junction, crossed edges)`` of every crosswalk of ``root`` at ``junctions``."""
    found = []
    for edge in root.iter("edge"):
        if edge.get("function") != "crossing":
            continue
        junction = _junction_of(edge.get("id", ""))
        if junction in junctions:
            found.append((junction, edge.get("crossingEdges", "")))
    return sorted(found)


def write_crossings(path: Path, crossings: list[tuple[str, str]]) -> Path:
    """A netconvert connection file declaring ``crossings`` (vehicles keep the right of way)."""
    root = ET.Element("connections")
    for node, edges in crossings:
        ET.SubElement(root, "crossing", node=node, edges=edges, priority="false")
    ET.indent(root)
    ET.ElementTree(root).write(path, encoding="utf-8", xml_declaration=True)
    return path

"""The walk network's parts, and where cut-off parts meet (pure XML, no SUMO)."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

from crosslight.scenarios.walknet import (
    crossings_at,
    junctions_joining_parts,
    walk_parts,
    write_crossings,
)

# Sidewalk edges a, b meet at priority junction J with no crosswalk across the fast ramp r:
# a's walking area and b's are not connected. Junction T (a signal) joins b and c by a crosswalk.
NET = """<net>
  <edge id=":J_w0" function="walkingarea"><lane id=":J_w0_0" index="0"/></edge>
  <edge id=":J_w1" function="walkingarea"><lane id=":J_w1_0" index="0"/></edge>
  <edge id=":T_w0" function="walkingarea"><lane id=":T_w0_0" index="0"/></edge>
  <edge id=":T_w1" function="walkingarea"><lane id=":T_w1_0" index="0"/></edge>
  <edge id=":T_c0" function="crossing" crossingEdges="m -m"><lane id=":T_c0_0" index="0"/></edge>
  <edge id=":J_0" function="internal"><lane id=":J_0_0" index="0"/></edge>
  <edge id="a" from="X" to="J"><lane id="a_0" index="0" allow="pedestrian"/>
    <lane id="a_1" index="1" disallow="pedestrian"/></edge>
  <edge id="b" from="J" to="T"><lane id="b_0" index="0" allow="pedestrian"/></edge>
  <edge id="c" from="T" to="Y"><lane id="c_0" index="0" allow="pedestrian"/></edge>
  <edge id="r" from="Z" to="J"><lane id="r_0" index="0" disallow="pedestrian bicycle"/></edge>
  <junction id="J" type="priority"/>
  <junction id="T" type="traffic_light"/>
  <connection from="a" to=":J_w0" fromLane="0" toLane="0"/>
  <connection from=":J_w1" to="b" fromLane="0" toLane="0"/>
  <connection from="b" to=":T_w0" fromLane="0" toLane="0"/>
  <connection from=":T_w0" to=":T_c0" fromLane="0" toLane="0"/>
  <connection from=":T_c0" to=":T_w1" fromLane="0" toLane="0"/>
  <connection from=":T_w1" to="c" fromLane="0" toLane="0"/>
  <connection from="a" to="b" fromLane="1" toLane="0"/>
  <connection from="r" to="b" fromLane="0" toLane="0"/>
</net>
"""


def test_parts_follow_pedestrian_connections_only() -> None:
    parts = walk_parts(ET.fromstring(NET))
    assert [sorted(p) for p in parts.parts] == [
        [":J_w1", ":T_c0", ":T_w0", ":T_w1", "b", "c"],
        [":J_w0", "a"],
    ]
    assert parts.sidewalk_edges_outside_main() == 1  # a
    assert "r" not in parts.part_of and ":J_0" not in parts.part_of


def test_the_unsignalised_junction_where_parts_meet_is_found() -> None:
    root = ET.fromstring(NET)
    assert junctions_joining_parts(root, walk_parts(root)) == {"J"}


def test_crossings_round_trip_to_a_connection_file(tmp_path: Path) -> None:
    root = ET.fromstring(NET)
    assert crossings_at(root, {"T"}) == [("T", "m -m")]
    assert crossings_at(root, {"J"}) == []
    path = write_crossings(tmp_path / "walk.con.xml", [("J", "r")])
    written = ET.parse(path).getroot()
    assert [c.attrib for c in written] == [{"node": "J", "edges": "r", "priority": "false"}]

"""Vehicle–pedestrian collision records: a moving vehicle's hits are told from walk-throughs."""

from __future__ import annotations

from pathlib import Path

from crosslight.experiment.metrics import read_collision_count, read_pedestrian_hits

RECORDS = """<?xml version="1.0" encoding="UTF-8"?>
<collisions>
  <collision time="696.00" type="crossing" lane=":j_8_0" collider="veh342" victim="ped383"
      colliderSpeed="4.22" victimSpeed="1.40"/>
  <collision time="700.00" type="crossing" lane=":j_8_0" collider="veh7" victim="ped9"
      colliderSpeed="0.00" victimSpeed="1.37"/>
  <collision time="701.00" type="walkingarea" lane=":j_w0_0" collider="veh8" victim="ped10"
      colliderSpeed="0.10" victimSpeed="1.10"/>
  <collision time="702.00" type="collision" lane="e_0" collider="veh1" victim="veh2"
      colliderSpeed="5.00" victimSpeed="0.00"/>
  <collision time="703.00" type="crossing" lane=":j_8_0" collider="veh3" victim="ped4"
      colliderSpeed="0.09" victimSpeed="1.20"/>
  <collision time="704.00" type="junctionPedestrian" lane=":j_2_0" collider="veh5"
      victim="ped6" colliderSpeed="8.31" victimSpeed="1.25"/>
  <collision time="705.00" type="junction" lane=":j_2_0" collider="veh11" victim="veh12"
      colliderSpeed="6.00" victimSpeed="3.00"/>
</collisions>
"""


def test_only_moving_vehicles_hitting_pedestrians_count(tmp_path: Path) -> None:
    path = tmp_path / "collisions.xml"
    path.write_text(RECORDS, encoding="utf-8")
    assert read_collision_count(path) == 7
    # 4.22 and 0.10 m/s on a crossing / walking area, 8.31 m/s elsewhere in a junction; not
    # the standing cars, not car-car (on a lane or in a junction).
    assert read_pedestrian_hits(path) == 3


def test_no_records_no_hits(tmp_path: Path) -> None:
    path = tmp_path / "collisions.xml"
    path.write_text("<collisions/>\n", encoding="utf-8")
    assert read_pedestrian_hits(path) == 0

"""A person's waiting on foot (no SUMO): the walks' waits, not the wait for a ride."""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET

from crosslight.experiment.metrics import person_on_foot

RIDER = """<personinfo id="rider" depart="10.00" duration="337.00" waitingTime="56.00"
    timeLoss="47.29">
  <walk depart="10.00" duration="32.00" routeLength="40.00" timeLoss="3.64" waitingTime="0.00"/>
  <ride waitingTime="40.00" vehicle="line7.1" depart="82.00" duration="28.00" timeLoss="3.66"/>
  <walk depart="110.00" duration="237.00" routeLength="277.91" timeLoss="39.98"
      waitingTime="16.00"/>
</personinfo>"""  # SUMO 1.28's tripinfo for a person who walks, rides line 7, walks


def _on_foot(personinfo: ET.Element, name: str) -> float:
    """As the metrics call it: with the personinfo's own total."""
    return person_on_foot(personinfo, name, float(personinfo.get(name, "nan")))


def test_a_rider_waits_on_foot_only_at_the_walks() -> None:
    rider = ET.fromstring(RIDER)
    assert _on_foot(rider, "waitingTime") == 16.0  # not 56: 40 s were for the bus
    assert math.isclose(_on_foot(rider, "timeLoss"), 3.64 + 39.98)


def test_a_walker_keeps_the_personinfo_total() -> None:
    walker = ET.fromstring(
        '<personinfo id="p" waitingTime="12.50" timeLoss="20.00">'
        '<walk waitingTime="12.00" timeLoss="19.90"/></personinfo>'
    )
    assert _on_foot(walker, "waitingTime") == 12.5  # SUMO's own total, unchanged
    assert _on_foot(walker, "timeLoss") == 20.0


def test_a_walk_not_begun_by_the_end_counts_nothing() -> None:
    rider = ET.fromstring(
        '<personinfo id="r" waitingTime="70.00"><walk waitingTime="5.00"/>'
        '<ride waitingTime="65.00"/><walk/></personinfo>'
    )
    assert _on_foot(rider, "waitingTime") == 5.0

"""One definition of a vehicle lane, used by the intersection model and the OSM build."""

from __future__ import annotations

import xml.etree.ElementTree as ET

import pytest

from crosslight.model.topology import is_vehicle_lane
from crosslight.scenarios.osm import _is_vehicle_lane
from crosslight.scenarios.walknet import lane_allows


@pytest.mark.parametrize(
    ("attributes", "expected"),
    [
        ("", True),  # no restriction: everybody
        ('allow="pedestrian"', False),  # a sidewalk
        ('allow="bicycle"', False),
        ('allow="bus"', True),  # a bus lane queues at the signal too
        ('allow="passenger bus"', True),
        ('disallow="passenger bus taxi"', False),
        ('disallow="pedestrian bicycle"', True),
        ('allow="tram rail"', False),
    ],
)
def test_osm_build_and_model_agree_on_vehicle_lanes(attributes: str, expected: bool) -> None:
    lane = ET.fromstring(f'<lane id="e_0" {attributes}/>')
    assert _is_vehicle_lane(lane) is expected
    assert is_vehicle_lane(lambda vclass: lane_allows(lane, vclass)) is expected

"""Counting the demand in SUMO route files: vehicles or persons departing in a window.

``run.json`` records ``veh_loaded`` / ``ped_loaded`` from these counts (the metrics divide
by them: vehicles never inserted still count).
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Final

VEHICLE_TAGS: Final = ("vehicle", "trip", "flow")
PERSON_TAGS: Final = ("person", "personFlow")


def count_departures(route_files: tuple[Path, ...], end_s: float) -> tuple[int, int]:
    """Vehicles and persons in the route files departing before ``end_s``, flows expanded,
    counted in one reading of the files."""
    vehicles = persons = 0
    for path in route_files:
        for _event, elem in ET.iterparse(path):
            tag = elem.tag
            if tag in VEHICLE_TAGS:
                vehicles += _departures_of(elem, end_s)
            elif tag in PERSON_TAGS:
                persons += _departures_of(elem, end_s)
            elif tag not in ("route", "walk", "personTrip"):
                continue
            elem.clear()
    return vehicles, persons


def _departures_of(elem: ET.Element, end_s: float) -> int:
    if not elem.tag.endswith(("flow", "Flow")):
        depart = elem.get("depart", "0")
        try:
            return 1 if float(depart) < end_s else 0
        except ValueError:  # "triggered" and friends: counted, they are part of the demand
            return 1
    begin = float(elem.get("begin", "0"))
    end = min(float(elem.get("end", str(end_s))), end_s)
    if elem.get("number") is not None:
        return int(elem.get("number", "0"))
    for key, per_s in (("vehsPerHour", 1 / 3600), ("personsPerHour", 1 / 3600),
                       ("perHour", 1 / 3600)):  # fmt: skip
        if elem.get(key) is not None:
            return round(max(0.0, end - begin) * float(elem.get(key, "0")) * per_s)
    if elem.get("period") is not None:
        return int(max(0.0, end - begin) // float(elem.get("period", "1")))
    if elem.get("probability") is not None:
        return round(max(0.0, end - begin) * float(elem.get("probability", "0")))
    return 0

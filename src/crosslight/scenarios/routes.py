"""Counting the demand in SUMO route files: vehicles or persons departing in a window.

``run.json`` records ``veh_loaded`` / ``ped_loaded`` from these counts (the metrics divide
by them: vehicles never inserted still count).
"""

from __future__ import annotations

import gzip
import io
import xml.etree.ElementTree as ET
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Final

VEHICLE_TAGS: Final = ("vehicle", "trip", "flow")
PERSON_TAGS: Final = ("person", "personFlow")


_GZIP_MAGIC: Final = b"\x1f\x8b"


@contextmanager
def open_route_file(path: Path) -> Iterator[io.BufferedIOBase]:
    """A route file's XML as bytes, gzip-compressed or not (SUMO reads both, whatever the
    file's name: RESCO's and TAPAS Cologne's demand comes as ``.rou.xml.gz``/``.rou.gz``)."""
    with path.open("rb") as raw:
        compressed = raw.read(2) == _GZIP_MAGIC
        raw.seek(0)
        if not compressed:
            yield raw
            return
        with gzip.open(raw) as unpacked:
            yield unpacked


def count_departures(
    route_files: tuple[Path, ...], begin_s: float, end_s: float
) -> tuple[int, int]:
    """Vehicles and persons in the route files departing in ``[begin_s, end_s)``, flows
    expanded, counted in one reading of the files. SUMO discards what departs before the
    simulation's begin (a route file may start before the day's window: RESCO's cologne3
    holds 1,638 vehicles before its 07:00)."""
    vehicles = persons = 0
    for path in route_files:
        with open_route_file(path) as xml:
            for _event, elem in ET.iterparse(xml):
                tag = elem.tag
                if tag in VEHICLE_TAGS:
                    vehicles += _departures_of(elem, begin_s, end_s)
                elif tag in PERSON_TAGS:
                    persons += _departures_of(elem, begin_s, end_s)
                elif tag not in ("route", "walk", "personTrip"):
                    continue
                elem.clear()
    return vehicles, persons


def _departures_of(elem: ET.Element, begin_s: float, end_s: float) -> int:
    times = departure_times(elem)
    if times is None:  # "triggered" and friends: counted, they are part of the demand
        return 1
    return sum(1 for t in times if begin_s <= t < end_s)


def departure_times(elem: ET.Element) -> list[float] | None:
    """When a vehicle, person or flow element departs: its ``depart``, or a flow's
    departures (:func:`flow_departures`); ``None`` for a departure at no time of its own
    (``triggered``, ``containerTriggered``, ...)."""
    if elem.tag.endswith(("flow", "Flow")):
        return flow_departures(elem)
    try:
        return [sumo_seconds(elem.get("depart", "0"))]
    except ValueError:
        return None


# a flow without an end runs for a day (SUMO's default); its departures are listed up to a
# week (a flow ending later counts as one ending then: the window is what is read)
_FLOW_DEFAULT_S: Final = 86_400.0
_FLOW_HORIZON_S: Final = 7 * 86_400.0


def sumo_seconds(text: str) -> float:
    """A SUMO time attribute in seconds: a number, or ``H:M:S`` / ``D:H:M:S`` as SUMO reads
    them (``07:00:00`` is 25,200). A ``ValueError`` for anything else."""
    parts = text.strip().split(":")
    if len(parts) == 1:
        return float(parts[0])
    if len(parts) not in (3, 4):
        raise ValueError(f"not a SUMO time: {text!r}")
    scale = (86_400.0, 3_600.0, 60.0, 1.0)[-len(parts) :]
    return sum(float(part) * unit for part, unit in zip(parts, scale, strict=True))


def flow_departures(elem: ET.Element) -> list[float]:
    """The departures of one ``<flow>`` (or ``<personFlow>``), spread evenly over its
    interval: a fixed ``number``, a ``period`` (or ``exp(rate)``, Poisson arrivals), a
    per-hour rate or a per-second ``probability``, each at its expected count (SUMO draws
    the random ones at run time). A flow SUMO could not read has none (SUMO refuses the
    file itself, with its own message)."""
    try:
        begin = sumo_seconds(elem.get("begin", "0"))
        end = sumo_seconds(elem.get("end", str(begin + _FLOW_DEFAULT_S)))
    except ValueError:
        return []
    span = max(0.0, min(end, begin + _FLOW_HORIZON_S) - begin)
    n = _flow_count(elem, span)
    if n <= 0:
        return []
    step = span / n
    return [begin + k * step for k in range(n)]


def _flow_count(elem: ET.Element, span: float) -> int:
    """How many departures a flow of ``span`` seconds makes (its expected count)."""
    try:
        if (number := elem.get("number")) is not None:
            return int(float(number))
        if (period := elem.get("period")) is not None:
            text = period.strip()
            if text.startswith("exp(") and text.endswith(")"):  # Poisson: rate per second
                return round(span * float(text[4:-1]))
            seconds = float(text)
            return int(span // seconds) if seconds > 0 else 0
        if (probability := elem.get("probability")) is not None:  # per second (1 s steps)
            return round(span * min(1.0, float(probability)))
        for key in ("vehsPerHour", "personsPerHour", "perHour"):
            if (value := elem.get(key)) is not None:
                return round(span * float(value) / 3600)
    except ValueError:
        return 0
    return 0

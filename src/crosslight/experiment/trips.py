"""Per-trip rows from SUMO's ``tripinfo.xml`` (vehicles and persons), for data frames."""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Any

import pandas as pd

from crosslight.errors import CrosslightError
from crosslight.experiment.metrics import person_on_foot

TRIP_COLUMNS = (
    "kind", "id", "type", "depart_s", "arrival_s", "duration_s", "waiting_s", "time_loss_s",
    "depart_delay_s", "route_length_m", "finished", "co2_mg", "fuel_mg",
)  # fmt: skip


def _num(elem: ET.Element, name: str) -> float:
    value = elem.get(name)
    try:
        return float(value) if value is not None else math.nan
    except ValueError:
        return math.nan


def read_trips(tripinfo: Path, end_s: float | None = None) -> pd.DataFrame:
    """One row per vehicle (``kind`` ``vehicle``) and person (``person``) in ``tripinfo``.

    Unfinished trips (SUMO's ``--tripinfo-output.write-unfinished``) have ``finished``
    False and ``arrival_s`` NaN, and ``duration_s`` the time from their departure to the
    run's end: SUMO's for a vehicle; for a person (SUMO writes -1) ``end_s`` less the
    departure, as ``summary.csv`` counts it, NaN without ``end_s``; persons' ``waiting_s`` /
    ``time_loss_s`` / ``route_length_m``
    sum their walks (``time_loss_s`` NaN where SUMO writes none); emissions are vehicles' only.
    """
    if not tripinfo.is_file():
        raise CrosslightError(f"{tripinfo} not found: is this a finished run folder?")
    rows: list[dict[str, Any]] = []
    for _event, elem in ET.iterparse(tripinfo):
        if elem.tag == "tripinfo":
            arrival = _num(elem, "arrival")
            emissions = elem.find("emissions")
            finished = arrival >= 0
            rows.append({
                "kind": "vehicle", "id": elem.get("id", ""), "type": elem.get("vType", ""),
                "depart_s": _num(elem, "depart"), "arrival_s": arrival if finished else math.nan,
                "duration_s": _num(elem, "duration"), "waiting_s": _num(elem, "waitingTime"),
                "time_loss_s": _num(elem, "timeLoss"),
                "depart_delay_s": _num(elem, "departDelay"),
                "route_length_m": _num(elem, "routeLength"), "finished": finished,
                "co2_mg": _num(emissions, "CO2_abs") if emissions is not None else math.nan,
                "fuel_mg": _num(emissions, "fuel_abs") if emissions is not None else math.nan,
            })  # fmt: skip
            elem.clear()
        elif elem.tag == "personinfo":
            walks = list(elem)
            duration = _num(elem, "duration")
            finished = duration >= 0
            depart = _num(elem, "depart")
            lengths = [_num(w, "routeLength") for w in walks]
            rows.append({
                "kind": "person", "id": elem.get("id", ""), "type": elem.get("type", ""),
                "depart_s": depart,
                "arrival_s": depart + duration if finished else math.nan,
                "duration_s": duration if finished else (
                    end_s - depart if end_s is not None else math.nan
                ),
                "waiting_s": person_on_foot(elem, "waitingTime", _num(elem, "waitingTime")),
                "time_loss_s": person_on_foot(elem, "timeLoss", _num(elem, "timeLoss")),
                "depart_delay_s": math.nan,
                "route_length_m": sum(lengths) if lengths and min(lengths) >= 0 else math.nan,
                "finished": finished, "co2_mg": math.nan, "fuel_mg": math.nan,
            })  # fmt: skip
            elem.clear()
    return pd.DataFrame(rows, columns=list(TRIP_COLUMNS))

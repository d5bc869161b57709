"""Per-intersection control delay and the HCM level of service, from a run's stored outputs.

The runner places SUMO induction loops (E1 detectors, one aggregation interval over the whole
measured day) on every lane entering a signalised intersection, 0.5 m before the stop line,
and in the middle of every signalised crosswalk (``detectPersons="walk"``); SUMO writes their
counts to ``detectors.xml``. Together with ``timeseries.parquet`` that gives, per intersection:

Vehicle delay (s per vehicle)
    Σ over steps of ``veh_queue`` (halting vehicles, speed < 0.1 m/s, on the approaches up to
    200 m back) × step length, divided by the vehicles that crossed the stop lines. This is the
    time-in-queue estimate of the HCM's field method for control delay (HCM 6th ed., ch. 31,
    "vehicle-in-queue counts"), sampled every step, so without the method's 0.9 correction
    for 10-20 s sampling; it leaves out the HCM's acceleration-deceleration correction, so it
    is a lower bound of control delay.

Pedestrian delay (s per pedestrian)
    Σ over steps of ``ped_waiting`` (persons standing at a crosswalk end waiting to cross) ×
    step length, divided by the persons counted crossing.

Level of service: vehicles by the HCM signalised-intersection thresholds on control delay per
vehicle (A ≤ 10 s, B ≤ 20, C ≤ 35, D ≤ 55, E ≤ 80, F > 80 s); pedestrians by the HCM 2000
pedestrian-delay thresholds at signalised crossings (Exhibit 18-14: A < 10 s, B ≤ 20, C ≤ 30,
D ≤ 40, E ≤ 60, F > 60 s; later editions score pedestrian LOS from delay and other factors).
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path
from typing import Final

import numpy as np

from crosslight.experiment import store
from crosslight.model.topology import Intersection, NetworkModel

DETECTORS_XML: Final = store.DETECTORS_XML
DETECTORS_ADD: Final = "detectors.add.xml"
_PREFIX: Final = "crosslight"
STOPLINE_OFFSET_M: Final = 0.5

# Upper bounds (s) of LOS A..E; above the last bound is F.
VEHICLE_LOS_BOUNDS_S: Final[tuple[float, ...]] = (10.0, 20.0, 35.0, 55.0, 80.0)
PEDESTRIAN_LOS_BOUNDS_S: Final[tuple[float, ...]] = (10.0, 20.0, 30.0, 40.0, 60.0)
LOS_GRADES: Final[tuple[str, ...]] = ("A", "B", "C", "D", "E", "F")


def level_of_service(delay_s: float, bounds: tuple[float, ...] = VEHICLE_LOS_BOUNDS_S) -> str:
    """The grade A-F of ``delay_s`` under ``bounds`` (upper bounds of A..E); "–" for NaN."""
    if math.isnan(delay_s):
        return "–"
    for grade, bound in zip(LOS_GRADES, bounds, strict=False):
        if delay_s <= bound:
            return grade
    return LOS_GRADES[-1]


def vehicle_los(delay_s: float) -> str:
    return level_of_service(delay_s, VEHICLE_LOS_BOUNDS_S)


def pedestrian_los(delay_s: float) -> str:
    return level_of_service(delay_s, PEDESTRIAN_LOS_BOUNDS_S)


def detector_id(kind: str, tls_id: str, index: int) -> str:
    """``crosslight.<veh|ped>.<index>.<tls id>``: the tls id last, so it may hold dots."""
    return f"{_PREFIX}.{kind}.{index}.{tls_id}"


def parse_detector_id(text: str) -> tuple[str, int, str] | None:
    """The kind (``veh`` or ``ped``), index and tls id of a :func:`detector_id`; None for
    any other id."""
    parts = text.split(".", 3)
    if len(parts) != 4 or parts[0] != _PREFIX or parts[1] not in ("veh", "ped"):
        return None
    return (parts[1], int(parts[2]), parts[3]) if parts[2].isdigit() else None


def stop_line_lanes(intersection: Intersection) -> tuple[str, ...]:
    """The lanes entering ``intersection`` at its stop lines, in its links' order: one
    counter each (:func:`write_detectors` numbers them in this order)."""
    links = intersection.links
    return tuple(dict.fromkeys(lk.from_lane for lk in links if lk.turn is not None))


def write_detectors(
    out_dir: Path,
    network: NetworkModel,
    begin_s: int,
    end_s: int,
    *,
    period_s: int | None = None,
    persons: bool = True,
) -> Path:
    """The additional file of the stop-line and crosswalk counters; returns its path.
    ``period_s``: their aggregation interval (None: the whole day in one); ``persons``:
    the crosswalk counters too."""
    lines = ["<additional>"]
    period = max(1, period_s if period_s is not None else end_s - begin_s)

    def loop(det: str, lane: str, pos: float, extra: str = "") -> str:
        return (
            f'    <inductionLoop id="{_xml(det)}" lane="{_xml(lane)}" pos="{pos:g}" '
            f'friendlyPos="true" begin="{begin_s}" period="{period}" '
            f'file="{DETECTORS_XML}"{extra}/>'
        )

    for tls_id in network.ids:
        inter = network[tls_id]
        for k, lane in enumerate(stop_line_lanes(inter)):
            lines.append(loop(detector_id("veh", tls_id, k), lane, -STOPLINE_OFFSET_M))
        for k, crosswalk in enumerate(inter.crosswalks if persons else ()):
            lines.append(
                loop(
                    detector_id("ped", tls_id, k),
                    f"{crosswalk.edge}_0",
                    max(0.1, crosswalk.length_m / 2),
                    ' detectPersons="walk"',
                )
            )
    lines.append("</additional>")
    path = out_dir / DETECTORS_ADD
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


def read_served(path: Path) -> dict[str, tuple[int, int]]:
    """Vehicles and persons counted per intersection in ``detectors.xml``."""
    served: dict[str, list[int]] = {}
    for _event, elem in ET.iterparse(path):
        if elem.tag != "interval":
            continue
        found = parse_detector_id(elem.get("id", ""))
        if found is not None:
            kind, _index, tls_id = found
            counts = served.setdefault(tls_id, [0, 0])
            counts[0 if kind == "veh" else 1] += int(float(elem.get("nVehContrib", "0")))
        elem.clear()
    return {tls: (veh, ped) for tls, (veh, ped) in served.items()}


@dataclass(frozen=True, slots=True)
class IntersectionDelay:
    tls_id: str
    veh_served: int
    ped_served: int
    veh_delay_s: float
    ped_delay_s: float


def intersection_delays(run_dir: Path) -> list[IntersectionDelay]:
    """Delay per vehicle and per pedestrian at each intersection of one stored run.

    Empty if the run has no ``detectors.xml`` (runs made before it was written).
    """
    detectors = run_dir / DETECTORS_XML
    series_path = run_dir / store.TIMESERIES_PARQUET
    if not detectors.is_file() or not series_path.is_file():
        return []
    served = read_served(detectors)
    series = store.read_parquet(series_path, ["time", "tls_id", "veh_queue", "ped_waiting"])
    times = np.unique(series["time"].to_numpy(dtype=float))
    step = float(np.median(np.diff(times))) if times.size > 1 else 1.0
    totals = series.groupby("tls_id", observed=True)[["veh_queue", "ped_waiting"]].sum()
    out: list[IntersectionDelay] = []
    for tls_id, row in totals.iterrows():
        veh, ped = served.get(str(tls_id), (0, 0))
        out.append(
            IntersectionDelay(
                tls_id=str(tls_id),
                veh_served=veh,
                ped_served=ped,
                veh_delay_s=float(row["veh_queue"]) * step / veh if veh else math.nan,
                ped_delay_s=float(row["ped_waiting"]) * step / ped if ped else math.nan,
            )
        )
    return out


def _xml(text: str) -> str:
    return text.replace("&", "&amp;").replace('"', "&quot;").replace("<", "&lt;")

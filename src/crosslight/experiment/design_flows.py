"""Design flows for a fixed-time plan: vehicles counted at every stop line, busiest hour.

A traffic engineer times a fixed-time plan from counts: each lane's flow in the intersection's
peak hour. Here the counts come from a simulation of the day's own demand under the network's
own programs (the runner's counting day): the stop-line counters of
:func:`~crosslight.experiment.intersections.write_detectors`, aggregated every
:data:`COUNT_INTERVAL_S` (15 min, the Highway Capacity Manual's analysis period), and per
intersection the hour (four consecutive intervals, or the whole day if shorter) in which its
stop lines counted the most vehicles. A lane's design flow is its count in that hour, in
veh/h.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path
from typing import Final

from crosslight.experiment.intersections import parse_detector_id, stop_line_lanes
from crosslight.model.topology import NetworkModel

COUNT_INTERVAL_S: Final = 900
PEAK_S: Final = 3600


@dataclass(frozen=True, slots=True)
class LaneCount:
    """Vehicles one stop-line counter counted in one interval."""

    lane: str
    begin_s: float
    end_s: float
    vehicles: int


def read_stop_line_counts(path: Path, network: NetworkModel) -> dict[str, list[LaneCount]]:
    """Per intersection, its stop-line counts by interval, from SUMO's detector output."""
    lanes = {tls: stop_line_lanes(network[tls]) for tls in network.ids}
    counts: dict[str, list[LaneCount]] = {tls: [] for tls in network.ids}
    for _event, elem in ET.iterparse(path):
        found = parse_detector_id(elem.get("id", "")) if elem.tag == "interval" else None
        if found is not None:
            kind, k, tls = found
            if kind == "veh" and tls in lanes and k < len(lanes[tls]):
                counts[tls].append(
                    LaneCount(
                        lanes[tls][k],
                        float(elem.get("begin", "0")),
                        float(elem.get("end", "0")),
                        int(float(elem.get("nVehContrib", "0"))),
                    )
                )
        elem.clear()
    return counts


def busiest_hour_flows(
    counts: list[LaneCount], interval_s: float = COUNT_INTERVAL_S, peak_s: float = PEAK_S
) -> dict[str, float]:
    """Each lane's flow (veh/h) in the busiest ``peak_s`` of one intersection's counts: the
    window of consecutive intervals with the most vehicles over all its lanes (the first of
    equal ones; the whole day when it is shorter than ``peak_s``)."""
    begins = sorted({c.begin_s for c in counts})
    if not begins:
        return {}
    ends = {c.begin_s: c.end_s for c in counts}
    span = max(1, math.ceil(peak_s / interval_s - 1e-9))
    totals = {b: 0 for b in begins}
    for c in counts:
        totals[c.begin_s] += c.vehicles
    starts = range(max(1, len(begins) - span + 1))
    best = max(starts, key=lambda i: (sum(totals[b] for b in begins[i : i + span]), -i))
    window = set(begins[best : best + span])
    seconds = sum(ends[b] - b for b in window)
    flows = {c.lane: 0.0 for c in counts}
    if seconds <= 0:
        return flows
    for c in counts:
        if c.begin_s in window:
            flows[c.lane] += c.vehicles * 3600.0 / seconds
    return flows


def design_flows(path: Path, network: NetworkModel) -> dict[str, float]:
    """Every stop-line lane's design flow (veh/h) from a counting day's detector output."""
    flows: dict[str, float] = {}
    for counts in read_stop_line_counts(path, network).values():
        flows.update(busiest_hour_flows(counts))
    return flows

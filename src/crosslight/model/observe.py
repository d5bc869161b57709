"""Turn a running simulation into one :class:`IntersectionSnapshot` per intersection per step.

All lanes and edges are declared once (so the traci backend can subscribe to them); each step
costs one getter per watched lane and per watched pedestrian edge, plus one call per person
standing on a walking area (to see which crossing it waits for).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from crosslight.model.snapshot import IntersectionSnapshot
from crosslight.model.topology import Intersection, NetworkModel, SignalLink
from crosslight.sim.port import SimulatorPort

HALTING_SPEED_MPS = 0.1  # SUMO's own halting threshold for lanes (getLastStepHaltingNumber)


@dataclass(frozen=True)
class _Plan:
    """Precomputed index arrays of one intersection, in snapshot order."""

    inter: Intersection
    approaches: slice  # its rows in the per-step approach-queue array
    link_lanes: npt.NDArray[np.int64]  # lane index per signal link, -1 for crossing links
    feeder_links: npt.NDArray[np.int64]  # (link, feeder lane) pairs: the link's position
    feeder_lanes: npt.NDArray[np.int64]  # ... and the feeder's lane index
    outgoing: npt.NDArray[np.int64]
    crossings: tuple[str, ...]
    ends: tuple[tuple[str, str], ...]  # (left area, right area) per crosswalk


def _link_lane(link: SignalLink, index: Callable[[str], int]) -> int:
    return index(link.from_lane) if link.turn is not None and link.from_lane else -1


class Observer:
    """Measures every intersection of ``network`` in ``sim`` (any simulator port) each step.

    Lane counts are read once per step into arrays and summed per approach with
    ``numpy.bincount``: the per-step cost is one getter per distinct lane, not per use.
    """

    def __init__(self, sim: SimulatorPort, network: NetworkModel) -> None:
        self._sim = sim
        lanes: dict[str, int] = {}

        def index(lane: str) -> int:
            return lanes.setdefault(lane, len(lanes))

        group_of: list[int] = []
        lane_of: list[int] = []
        plans: list[_Plan] = []
        edges: list[str] = []
        group = 0
        for inter in (network[i] for i in network.ids):
            feeders_of = {
                lane: feeders
                for approach in inter.approaches
                for lane, feeders in zip(approach.lanes, approach.feeders, strict=False)
            }
            pairs = [
                (link.index, index(feeder))
                for link in inter.links
                if link.turn is not None
                for feeder in feeders_of.get(link.from_lane, ())
            ]
            first = group
            for approach in inter.approaches:
                for lane in approach.detector_lanes:
                    group_of.append(group)
                    lane_of.append(index(lane))
                group += 1
            plans.append(
                _Plan(
                    inter=inter,
                    approaches=slice(first, group),
                    link_lanes=np.array([_link_lane(lk, index) for lk in inter.links], np.int64),
                    feeder_links=np.array([p[0] for p in pairs], dtype=np.int64),
                    feeder_lanes=np.array([p[1] for p in pairs], dtype=np.int64),
                    outgoing=np.array([index(ln) for ln in inter.outgoing_lanes], dtype=np.int64),
                    crossings=tuple(c.edge for c in inter.crosswalks),
                    ends=tuple((c.left_area, c.right_area) for c in inter.crosswalks),
                )
            )
            for c in inter.crosswalks:
                edges.append(c.edge)
                edges.extend(e for e in (c.left_area, c.right_area) if e)
        self._plans = tuple(plans)
        self._groups = np.array(group_of, dtype=np.int64)
        self._group_lanes = np.array(lane_of, dtype=np.int64)
        self._n_groups = group
        self._walking_areas = tuple(e for e in dict.fromkeys(edges) if "_w" in e)
        sim.watch(list(lanes), edges)

    def observe(self) -> dict[str, IntersectionSnapshot]:
        sim = self._sim
        now = sim.time
        halting, vehicles = sim.lane_counts()
        queue = np.bincount(
            self._groups, weights=halting[self._group_lanes], minlength=self._n_groups
        ).astype(np.int64)
        present = np.bincount(
            self._groups, weights=vehicles[self._group_lanes], minlength=self._n_groups
        ).astype(np.int64)
        padded = np.append(halting, 0)  # index -1 (crossing links) reads the trailing 0
        padded_present = np.append(vehicles, 0)
        persons = sim.edge_persons()
        # Which crossing each standing person on a walking area waits for.
        waiting_for: dict[str, dict[str, int]] = {}
        for edge in self._walking_areas:
            ids = persons.get(edge, ())
            if not ids:
                continue
            counts: dict[str, int] = {}
            for pid in ids:
                if sim.person_speed(pid) < HALTING_SPEED_MPS:
                    nxt = sim.person_next_edge(pid)
                    counts[nxt] = counts.get(nxt, 0) + 1
            waiting_for[edge] = counts
        queue_list, present_list = queue.tolist(), present.tolist()
        result: dict[str, IntersectionSnapshot] = {}
        for plan in self._plans:
            ped_waiting = tuple(
                (
                    waiting_for.get(left, {}).get(crossing, 0),
                    waiting_for.get(right, {}).get(crossing, 0),
                )
                for crossing, (left, right) in zip(plan.crossings, plan.ends, strict=True)
            )
            result[plan.inter.id] = IntersectionSnapshot(
                time=now,
                tls_id=plan.inter.id,
                veh_queue=tuple(queue_list[plan.approaches]),
                veh_approaching=tuple(present_list[plan.approaches]),
                veh_queue_by_link=tuple(padded[plan.link_lanes].tolist()),
                ped_waiting=ped_waiting,
                ped_crossing=tuple(len(persons.get(c, ())) for c in plan.crossings),
                signal_state=sim.signal_state(plan.inter.id),
                downstream_queue=tuple(halting[plan.outgoing].tolist()),
                veh_present_by_link=tuple(padded_present[plan.link_lanes].tolist()),
                veh_upstream_by_link=tuple(
                    np.bincount(
                        plan.feeder_links,
                        weights=vehicles[plan.feeder_lanes],
                        minlength=len(plan.link_lanes),
                    )
                    .astype(np.int64)
                    .tolist()
                ),
                downstream_present=tuple(vehicles[plan.outgoing].tolist()),
            )
        return result

"""Turn a running simulation into one :class:`IntersectionSnapshot` per intersection per step.

All lanes and edges are declared once (so the traci backend can subscribe to them); each step
costs one getter per watched lane and per watched pedestrian edge, plus one call per person
standing on a walking area (to see which crossing it waits for).
"""

from __future__ import annotations

import itertools
from collections.abc import Callable, Mapping
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from crosslight.model.snapshot import IntersectionSnapshot, LinkCounts
from crosslight.model.topology import Intersection, NetworkModel, SignalLink
from crosslight.sim.port import SimulatorPort

HALTING_SPEED_MPS = 0.1  # SUMO's own halting threshold for lanes (getLastStepHaltingNumber)


# one step's joined per-approach, per-link and per-outgoing-lane lists (Observer.link_lists)
_LinkLists = tuple[list[int], list[int], list[int], list[int], list[int], list[int]]


@dataclass(frozen=True)
class NetworkTotals:
    """Per-intersection totals of one step, in network order: what the time series keeps.

    A controller that does not drive the signals (SUMO runs its programs) needs no snapshot:
    the runner reads only these, which costs a fraction of building every snapshot.
    """

    veh_queue: list[int]  # halting vehicles on the approaches (snapshot.total_veh_queue)
    ped_waiting: list[int]  # persons waiting at its crosswalk ends (total_ped_waiting)
    ped_crossing: list[int]  # persons on its crossings (sum(snapshot.ped_crossing))


@dataclass(frozen=True)
class _Plan:
    """Precomputed index arrays of one intersection, in snapshot order."""

    inter: Intersection
    approaches: tuple[int, int]  # its rows (start, stop) in the per-step approach-queue array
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
        inter_of: list[int] = []  # intersection index of each (group, lane) entry
        plans: list[_Plan] = []
        edges: list[str] = []
        group = 0
        for position, inter in enumerate(network[i] for i in network.ids):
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
                    inter_of.append(position)
                group += 1
            plans.append(
                _Plan(
                    inter=inter,
                    approaches=(first, group),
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
        self._groups = np.array(group_of, dtype=np.int64)
        self._group_lanes = np.array(lane_of, dtype=np.int64)
        self._n_groups = group
        self._walking_areas = tuple(e for e in dict.fromkeys(edges) if "_w" in e)
        # For the totals: per intersection, the lanes its approaches' queues count (a lane
        # once per approach that counts it), as the snapshot's veh_queue sums them
        names = list(lanes)
        self._queue_lanes = tuple(
            tuple(names[j] for j, k in zip(lane_of, inter_of, strict=True) if k == position)
            for position in range(len(plans))
        )
        self._n_inters = len(plans)
        # (crossing, left area, right area) per crosswalk, per intersection
        self._crosswalks = tuple(
            tuple((c, left, right) for c, (left, right) in zip(p.crossings, p.ends, strict=True))
            for p in plans
        )
        self._has_crosswalks = any(self._crosswalks)
        # each intersection's rows in the per-step approach arrays
        self._approach_slices = tuple(slice(*p.approaches) for p in plans)
        # what observe() reads of each plan every step, in one tuple
        self._step_plans = tuple(
            (p.inter.id, rows, crosswalks)
            for p, rows, crosswalks in zip(
                plans, self._approach_slices, self._crosswalks, strict=True
            )
        )
        # Every intersection's per-link and per-outgoing-lane index arrays joined into one,
        # so a step gathers each quantity with one numpy call, not one per intersection;
        # each snapshot takes its slice of the lists.
        n_lanes = len(lanes)
        link_starts = np.cumsum([0, *(len(p.link_lanes) for p in plans)])
        out_starts = np.cumsum([0, *(len(p.outgoing) for p in plans)])
        self._link_slices = tuple(slice(int(a), int(b)) for a, b in itertools.pairwise(link_starts))
        self._out_slices = tuple(slice(int(a), int(b)) for a, b in itertools.pairwise(out_starts))
        self._n_links = int(link_starts[-1])
        empty = np.zeros(0, dtype=np.int64)
        link_lanes = np.concatenate([empty, *(p.link_lanes for p in plans)])  # -1: crossing
        outgoing = np.concatenate([empty, *(p.outgoing for p in plans)])
        starts = link_starts[:-1]
        feeder_links = np.concatenate(
            [empty, *(p.feeder_links + int(a) for p, a in zip(plans, starts, strict=True))]
        )
        feeder_lanes = np.concatenate([empty, *(p.feeder_lanes for p in plans)])
        # link_lists reads a step's counts in two gathers from [halting, vehicles, 0]: the
        # per-link and per-outgoing-lane counts at once (a crossing link reads the 0), and
        # the sums (vehicles per approach, upstream of each link) with one bincount
        zero = 2 * n_lanes
        self._gather = np.concatenate(
            [
                np.where(link_lanes < 0, zero, link_lanes),  # halting on each link's from-lane
                outgoing,
                np.where(link_lanes < 0, zero, link_lanes + n_lanes),  # vehicles on it
                outgoing + n_lanes,
            ]
        )
        n_out = len(outgoing)
        self._gather_ends = tuple(
            int(e) for e in np.cumsum([self._n_links, n_out, self._n_links, n_out])
        )
        self._sum_bins = np.concatenate([self._groups, feeder_links + self._n_groups])
        self._sum_lanes = np.concatenate([self._group_lanes, feeder_lanes])
        # For the totals: which intersections a person standing on a walking area and bound
        # for a crossing waits at (once per crosswalk end it is), and whose crossing is which.
        self._end_owners: dict[tuple[str, str], list[int]] = {}
        self._crossing_owners: list[tuple[int, str]] = []
        for position, crosswalks in enumerate(self._crosswalks):
            for crossing, left, right in crosswalks:
                for area in (left, right):
                    self._end_owners.setdefault((area, crossing), []).append(position)
                self._crossing_owners.append((position, crossing))
        self._step_totals: NetworkTotals | None = None
        self._persons: Mapping[str, tuple[str, ...]] = {}  # this step's, per watched edge
        sim.watch(list(lanes), edges)

    def totals(self) -> NetworkTotals:
        """Only the per-intersection totals of this step (no snapshots, no signal states)."""
        queue = self._sim.halting_sums(self._queue_lanes)
        n = self._n_inters
        if not self._has_crosswalks:
            return NetworkTotals(queue, [0] * n, [0] * n)
        sim = self._sim
        persons = self._persons = sim.edge_persons()
        # only the persons standing on walking areas are visited, not every crosswalk end
        ped_waiting = [0] * n
        owners = self._end_owners
        for edge in self._walking_areas:
            for pid in persons.get(edge, ()):
                if sim.person_speed(pid) < HALTING_SPEED_MPS:
                    for k in owners.get((edge, sim.person_next_edge(pid)), ()):
                        ped_waiting[k] += 1
        ped_crossing = [0] * n
        for k, crossing in self._crossing_owners:
            ped_crossing[k] += len(persons.get(crossing, ()))
        return NetworkTotals(queue, ped_waiting, ped_crossing)

    def _waiting_for(self, persons: dict[str, tuple[str, ...]]) -> dict[str, dict[str, int]]:
        """Per walking area, how many standing persons wait for each crossing."""
        sim = self._sim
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
        return waiting_for

    def observe(self) -> dict[str, IntersectionSnapshot]:
        """Every intersection's snapshot of this step. The counts are read now; the per-link
        tuples of a snapshot are made when first read (:meth:`IntersectionSnapshot.from_step`)."""
        sim = self._sim
        now = sim.time
        halting, vehicles = sim.lane_counts()
        queue_list = (
            np.bincount(self._groups, weights=halting[self._group_lanes], minlength=self._n_groups)
            .astype(np.int64)
            .tolist()
        )
        if self._has_crosswalks:
            persons = self._persons = sim.edge_persons()
            waiting_for = self._waiting_for(persons)
        links = _StepLinks(self, halting, vehicles)
        result: dict[str, IntersectionSnapshot] = {}
        make, signal_state = IntersectionSnapshot.from_step, sim.signal_state
        veh_totals: list[int] = []
        ped_totals = [0] * self._n_inters
        crossing_totals = [0] * self._n_inters
        for position, (tls_id, approaches, crosswalks) in enumerate(self._step_plans):
            if crosswalks:
                ped_waiting = tuple(
                    (
                        waiting_for.get(left, {}).get(crossing, 0),
                        waiting_for.get(right, {}).get(crossing, 0),
                    )
                    for crossing, left, right in crosswalks
                )
                ped_crossing = tuple(len(persons.get(c, ())) for c, _, _ in crosswalks)
                ped_totals[position] = sum(left + right for left, right in ped_waiting)
                crossing_totals[position] = sum(ped_crossing)
            else:  # no crosswalk: nobody waits or crosses (what the two tuples would be)
                ped_waiting = ped_crossing = ()
            queue = tuple(queue_list[approaches])
            veh_totals.append(sum(queue))
            result[tls_id] = make(
                now, tls_id, queue, ped_waiting, ped_crossing, signal_state(tls_id), links, position
            )
        self._step_totals = NetworkTotals(veh_totals, ped_totals, crossing_totals)
        return result

    @property
    def persons_on_edges(self) -> Mapping[str, tuple[str, ...]]:
        """The persons on every watched walking area and crossing, as this step's
        :meth:`observe` or :meth:`totals` read them (empty without crosswalks)."""
        return self._persons

    @property
    def step_totals(self) -> NetworkTotals:
        """The last :meth:`observe`'s per-intersection totals, in network order: the sums
        of its snapshots' ``total_veh_queue``, ``total_ped_waiting`` and ``ped_crossing``,
        worked out while they were made."""
        if self._step_totals is None:
            raise RuntimeError("step_totals before the first observe()")
        return self._step_totals

    def link_lists(
        self, halting: npt.NDArray[np.int64], vehicles: npt.NDArray[np.int64]
    ) -> _LinkLists:
        """One step's per-approach vehicles, per-link halting, present and upstream counts,
        and per-outgoing-lane halting and present counts of every intersection, joined (each
        with one numpy call; a snapshot takes its slices)."""
        n_groups = self._n_groups
        weights = vehicles[self._sum_lanes]
        sums = (
            np.bincount(self._sum_bins, weights=weights, minlength=n_groups + self._n_links)
            .astype(np.int64)
            .tolist()
        )
        counts = np.concatenate((halting, vehicles, (0,)))[self._gather].tolist()
        a, b, c, _ = self._gather_ends
        return (
            sums[:n_groups],
            counts[:a],
            counts[b:c],
            sums[n_groups:],
            counts[a:b],
            counts[c:],
        )

    def link_counts_of(
        self,
        position: int,
        lists: _LinkLists,
    ) -> LinkCounts:
        """The intersection at ``position``'s slices of :meth:`link_lists`, as
        :data:`~crosslight.model.snapshot.LINK_FIELDS` orders them."""
        present, queue_by_link, present_by_link, upstream_by_link, down_queue, down_present = lists
        at_approaches, at_links, at_out = (
            self._approach_slices[position],
            self._link_slices[position],
            self._out_slices[position],
        )
        return (
            tuple(present[at_approaches]),
            tuple(queue_by_link[at_links]),
            tuple(down_queue[at_out]),
            tuple(present_by_link[at_links]),
            tuple(down_present[at_out]),
            tuple(upstream_by_link[at_links]),
        )


class _StepLinks:
    """One step's lane counts, captured when observed; the joined per-link lists are made
    once, when the first snapshot of the step reads its per-link fields."""

    __slots__ = ("_halting", "_lists", "_observer", "_vehicles")

    def __init__(
        self,
        observer: Observer,
        halting: npt.NDArray[np.int64],
        vehicles: npt.NDArray[np.int64],
    ) -> None:
        self._observer = observer
        self._halting, self._vehicles = halting, vehicles
        self._lists: _LinkLists | None = None

    def link_counts(self, position: int) -> LinkCounts:
        lists = self._lists
        if lists is None:
            lists = self._lists = self._observer.link_lists(self._halting, self._vehicles)
        return self._observer.link_counts_of(position, lists)

"""Detector faults: a pure transformation of the snapshots controllers see.

Each detector fault picks its approaches once per day (``share`` of the approaches in its
scope, drawn from the run's seed through ``numpy.random.SeedSequence``), then, while it is
active, rewrites each picked approach's readings: its halting and presence counts and the
per-link counts of the links it feeds (``veh_queue_by_link``, ``veh_present_by_link``,
``veh_upstream_by_link``). Counts a neighbour takes of the same lanes (``downstream_*``) and
pedestrian counts stay true. The simulation itself never sees a fault: metrics are measured
on the true snapshots.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from crosslight.faults.plan import Fault, FaultKind
from crosslight.model.snapshot import IntersectionSnapshot
from crosslight.model.topology import NetworkModel

STUCK_ON_PER_LANE = 20  # a full 150 m lane at 7.5 m per vehicle
_STUCK_OFF = Fault(kind=FaultKind.STUCK_OFF)  # what a dropped-out reading shows


@dataclass(frozen=True)
class FaultyApproach:
    tls_id: str
    approach: int
    edge: str
    lanes: int
    links: tuple[int, ...]


def pick_approaches(
    network: NetworkModel, fault: Fault, rng: np.random.Generator
) -> tuple[FaultyApproach, ...]:
    """``fault.share`` of the approaches of ``fault.at`` (all intersections if empty)."""
    scope = fault.at or network.ids
    pool = [
        FaultyApproach(
            tls,
            ap.index,
            ap.edge,
            max(1, len(ap.lanes)),
            tuple(k.index for k in network[tls].links if k.approach == ap.index),
        )
        for tls in scope
        for ap in network[tls].approaches
    ]
    n = min(len(pool), max(1, round(fault.share * len(pool)))) if pool else 0
    chosen = sorted(rng.choice(len(pool), size=n, replace=False).tolist()) if n else []
    return tuple(pool[i] for i in chosen)


class DetectorFaults:
    """The day's detector faults; :meth:`apply` maps a true snapshot to what detectors say."""

    def __init__(
        self,
        network: NetworkModel,
        faults: Sequence[Fault],
        seed: np.random.SeedSequence,
        begin_s: float,
    ) -> None:
        self.begin_s = begin_s
        children = seed.spawn(2 * len(faults))
        self._faults: list[tuple[Fault, np.random.Generator]] = []
        self._targets: dict[str, list[tuple[int, FaultyApproach]]] = {}
        self.picked: list[tuple[Fault, tuple[FaultyApproach, ...]]] = []
        for i, fault in enumerate(faults):
            chosen = pick_approaches(network, fault, np.random.default_rng(children[2 * i]))
            self.picked.append((fault, chosen))
            self._faults.append((fault, np.random.default_rng(children[2 * i + 1])))
            for ap in chosen:
                self._targets.setdefault(ap.tls_id, []).append((i, ap))

    def apply(self, snap: IntersectionSnapshot) -> IntersectionSnapshot:
        targets = self._targets.get(snap.tls_id)
        if not targets:
            return snap
        t = snap.time - self.begin_s
        fields: dict[str, list[int]] = {}
        for i, ap in targets:
            fault, rng = self._faults[i]
            if not fault.active(t):
                continue
            if fault.kind is FaultKind.DROPOUT:  # the whole reading of the step is lost, or not
                if rng.random() >= fault.detector_rate:
                    continue
                fault = _STUCK_OFF
            for name in ("veh_queue", "veh_approaching"):
                values = fields.setdefault(name, list(getattr(snap, name)))
                if ap.approach < len(values):
                    values[ap.approach] = _reading(fault, values[ap.approach], ap.lanes, rng)
            for name in ("veh_queue_by_link", "veh_present_by_link", "veh_upstream_by_link"):
                values = fields.setdefault(name, list(getattr(snap, name)))
                for link in ap.links:
                    if link < len(values):
                        values[link] = _reading(fault, values[link], 1, rng)
        if not fields:
            return snap
        changed: dict[str, Any] = {k: tuple(v) for k, v in fields.items()}
        return replace(snap, **changed)

    def describe(self) -> list[dict[str, Any]]:
        """Which approaches each fault hit (for ``run.json``)."""
        return [
            {
                "fault": fault.label,
                "approaches": [
                    {"tls_id": a.tls_id, "approach": a.approach, "edge": a.edge} for a in chosen
                ],
            }
            for fault, chosen in self.picked
        ]


def _reading(fault: Fault, true: int, lanes: int, rng: np.random.Generator) -> int:
    kind = fault.kind
    if kind is FaultKind.STUCK_ON:
        return STUCK_ON_PER_LANE * lanes
    if kind is FaultKind.STUCK_OFF:
        return 0
    rate = fault.detector_rate  # NOISE
    return max(0, true + int(rng.poisson(rate)) - int(rng.poisson(rate)))

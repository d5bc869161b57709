"""Detector diagnostics in the style of NTCIP 1202 (§2.3.2.8–10), and the fail-safe call.

A detector here is one approach's detection zone: its halting count (``veh_queue``), its
presence count (``veh_approaching``) and the per-link counts of the links it feeds. Each
step, per detector:

- **no activity**: nothing present for ``no_activity_s`` (a loop stuck off, or a camera
  that went dark). NTCIP sets this limit in minutes; on the built-in grid the longest
  empty stretch a healthy approach shows in a 900 s day is far below the default
  (docs/safety.md, "Faults and fail-safe operation");
- **max presence**: the same non-zero reading for ``max_presence_s`` (a loop stuck on:
  real counts of a 200 m zone change every few seconds, even behind a red);
- **erratic counts**: the reading changes by more than ``erratic_changes_per_min``
  vehicles per minute (a chattering detector), measured over a sliding minute.

A detector that trips a limit is *failed* for the rest of the day (NTCIP: until reset) and
places a **constant call** on its phase: its readings are replaced, on the approach and on
each link it feeds, by what the intersection's healthy detectors read on average per lane,
and never less than one vehicle per lane, so the controller keeps serving it. Pure: the
diagnostics see only snapshots.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field, replace
from typing import Any

from crosslight.errors import ConfigError
from crosslight.model.snapshot import IntersectionSnapshot
from crosslight.model.topology import Intersection, NetworkModel


@dataclass(frozen=True)
class DiagnosticLimits:
    """Per-detector limits; ``0`` switches a check off."""

    no_activity_s: float = 300.0
    max_presence_s: float = 120.0
    erratic_changes_per_min: float = 120.0

    def __post_init__(self) -> None:
        if min(self.no_activity_s, self.max_presence_s, self.erratic_changes_per_min) < 0:
            raise ConfigError("detector diagnostic limits must be >= 0 (0: check off)")


@dataclass
class _Detector:
    """The running state of one approach's detector."""

    links: tuple[int, ...]
    lanes: int
    last_active: float | None = None
    last_value: int | None = None
    same_since: float | None = None
    changes: deque[tuple[float, int]] = field(default_factory=deque)
    change_sum: int = 0
    failed_at: float | None = None
    reason: str = ""


class DetectorDiagnostics:
    """Watches every detector of a network and conditions the snapshots controllers see."""

    def __init__(self, network: NetworkModel, limits: DiagnosticLimits | None = None) -> None:
        self.limits = limits or DiagnosticLimits()
        self.network = network
        self._detectors: dict[str, list[_Detector]] = {}
        for tls_id in network.ids:
            inter = network[tls_id]
            self._detectors[tls_id] = [
                _Detector(_links_of(inter, ap.index), max(1, len(ap.lanes)))
                for ap in inter.approaches
            ]

    def condition(self, snapshot: IntersectionSnapshot) -> IntersectionSnapshot:
        """Update the diagnostics with this step's readings; return the snapshot with a
        constant call in place of every failed detector's readings."""
        detectors = self._detectors.get(snapshot.tls_id)
        if not detectors or len(snapshot.veh_approaching) != len(detectors):
            return snapshot
        now = snapshot.time
        for k, det in enumerate(detectors):
            if det.failed_at is None:
                self._check(det, now, snapshot.veh_approaching[k])
        failed = [k for k, det in enumerate(detectors) if det.failed_at is not None]
        if not failed:
            return snapshot
        return _constant_call(snapshot, detectors, failed)

    def _check(self, det: _Detector, now: float, value: int) -> None:
        lim = self.limits
        if det.last_active is None:
            det.last_active = now
        if value > 0:
            det.last_active = now
        if det.last_value is None or value != det.last_value or value == 0:
            det.same_since = now
        if det.last_value is not None and value != det.last_value:
            delta = abs(value - det.last_value)
            det.changes.append((now, delta))
            det.change_sum += delta
        while det.changes and det.changes[0][0] <= now - 60.0:
            det.change_sum -= det.changes.popleft()[1]
        det.last_value = value
        if lim.no_activity_s > 0 and now - det.last_active >= lim.no_activity_s:
            self._fail(det, now, "no_activity")
        elif (
            lim.max_presence_s > 0
            and det.same_since is not None
            and now - det.same_since >= lim.max_presence_s
        ):
            self._fail(det, now, "max_presence")
        elif lim.erratic_changes_per_min > 0 and det.change_sum > lim.erratic_changes_per_min:
            self._fail(det, now, "erratic_counts")

    @staticmethod
    def _fail(det: _Detector, now: float, reason: str) -> None:
        det.failed_at, det.reason = now, reason

    def failed(self) -> dict[str, dict[int, str]]:
        """Failed detectors: intersection → approach index → reason."""
        return {
            tls: {k: d.reason for k, d in enumerate(dets) if d.failed_at is not None}
            for tls, dets in self._detectors.items()
            if any(d.failed_at is not None for d in dets)
        }

    def summary(self) -> dict[str, Any]:
        """What ``run.json`` records under ``failsafe.detectors``."""
        events = [
            {
                "tls_id": tls,
                "approach": k,
                "edge": self.network[tls].approaches[k].edge,
                "time": round(d.failed_at, 3),
                "reason": d.reason,
            }
            for tls, dets in self._detectors.items()
            for k, d in enumerate(dets)
            if d.failed_at is not None
        ]
        by_reason: dict[str, int] = {}
        for e in events:
            by_reason[str(e["reason"])] = by_reason.get(str(e["reason"]), 0) + 1
        return {
            "limits": vars(self.limits),
            "failed": len(events),
            "by_reason": by_reason,
            "events": sorted(events, key=lambda e: (e["time"], e["tls_id"], e["approach"])),
        }


def _links_of(inter: Intersection, approach: int) -> tuple[int, ...]:
    return tuple(k.index for k in inter.links if k.approach == approach and not k.is_pedestrian)


def _constant_call(
    snap: IntersectionSnapshot, detectors: list[_Detector], failed: list[int]
) -> IntersectionSnapshot:
    bad = set(failed)
    healthy = [k for k in range(len(detectors)) if k not in bad]
    lanes_ok = sum(detectors[k].lanes for k in healthy)
    per_lane_queue = sum(snap.veh_queue[k] for k in healthy) / lanes_ok if lanes_ok else 0.0
    per_lane_present = sum(snap.veh_approaching[k] for k in healthy) / lanes_ok if lanes_ok else 0
    veh_queue = list(snap.veh_queue)
    approaching = list(snap.veh_approaching)
    for k in failed:
        lanes = detectors[k].lanes
        veh_queue[k] = max(lanes, round(per_lane_queue * lanes))
        approaching[k] = max(lanes, round(per_lane_present * lanes))
    fields: dict[str, Any] = {"veh_queue": tuple(veh_queue), "veh_approaching": tuple(approaching)}
    call_links = {i for k in failed for i in detectors[k].links}
    ok_links = [i for k in healthy for i in detectors[k].links]
    for name in ("veh_queue_by_link", "veh_present_by_link", "veh_upstream_by_link"):
        values = getattr(snap, name)
        if not values:
            continue
        usable = [values[i] for i in ok_links if i < len(values)]
        call = max(1, round(sum(usable) / len(usable))) if usable else 1
        fields[name] = tuple(call if i in call_links else v for i, v in enumerate(values))
    return replace(snap, **fields)

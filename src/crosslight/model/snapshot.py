"""Per-step measurements of one intersection: the only input pure control code sees."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True, slots=True)
class IntersectionSnapshot:
    """What the intersection's cameras and detectors see at one simulation step.

    - ``veh_queue``: halting vehicles per approach (same order as ``Intersection.approaches``),
      counted along the approach's detector lanes; the paper's ``q_ji``.
    - ``veh_queue_by_link``: halting vehicles on each vehicle link's from-lane (0 for crossing
      links); lets controllers compute per-movement queues and pressures.
    - ``ped_waiting``: per crosswalk, (left end, right end) persons waiting to cross; the
      paper's ``m_ji,L`` and ``m_ji,R``.
    - ``ped_crossing``: per crosswalk, persons currently on it.
    - ``veh_approaching``: vehicles (moving or not) on each approach's detector lanes.
    - ``downstream_queue``: halting vehicles per outgoing lane (for max-pressure).
    - ``veh_present_by_link`` / ``downstream_present``: the same two, counting every vehicle
      on the lane, moving or not (max-pressure's queue: what is there to be served).
    - ``veh_upstream_by_link``: vehicles on the lanes feeding each vehicle link's from-lane,
      back to the detection range (``Approach.feeders``).
    """

    time: float
    tls_id: str
    veh_queue: tuple[int, ...]
    veh_approaching: tuple[int, ...]
    veh_queue_by_link: tuple[int, ...]
    ped_waiting: tuple[tuple[int, int], ...]
    ped_crossing: tuple[int, ...]
    signal_state: str
    downstream_queue: tuple[int, ...] = ()
    veh_present_by_link: tuple[int, ...] = ()
    downstream_present: tuple[int, ...] = ()
    veh_upstream_by_link: tuple[int, ...] = ()

    @property
    def total_veh_queue(self) -> int:
        return sum(self.veh_queue)

    @property
    def total_ped_waiting(self) -> int:
        return sum(left + right for left, right in self.ped_waiting)

    @property
    def any_ped_crossing(self) -> bool:
        return any(self.ped_crossing)

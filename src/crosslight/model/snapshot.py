"""Per-step measurements of one intersection: the only input pure control code sees."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Protocol

LinkCounts = tuple[
    tuple[int, ...], tuple[int, ...], tuple[int, ...], tuple[int, ...], tuple[int, ...],
    tuple[int, ...],
]  # fmt: skip
# The fields an observer may leave to be filled from its step's counts when first read, in
# the order LinkSource.link_counts returns them.
LINK_FIELDS = (
    "veh_approaching",
    "veh_queue_by_link",
    "downstream_queue",
    "veh_present_by_link",
    "downstream_present",
    "veh_upstream_by_link",
)
_LINK_FIELD_SET = frozenset(LINK_FIELDS)


class LinkSource(Protocol):
    """One step's per-link and per-lane counts of the intersections an observer measured."""

    def link_counts(self, position: int) -> LinkCounts:
        """The :data:`LINK_FIELDS` of the intersection at ``position``, in that order."""
        ...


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
    # (source, position) while the LINK_FIELDS are still to be read from the source (the
    # counts of the step observed, captured then): see :meth:`from_step`
    _links: tuple[LinkSource, int] | None = field(default=None, repr=False, compare=False)

    @classmethod
    def from_step(
        cls,
        time: float,
        tls_id: str,
        veh_queue: tuple[int, ...],
        ped_waiting: tuple[tuple[int, int], ...],
        ped_crossing: tuple[int, ...],
        signal_state: str,
        links: LinkSource,
        position: int,
    ) -> IntersectionSnapshot:
        """A snapshot whose :data:`LINK_FIELDS` are filled from ``links`` when first read.

        Every step a controller reads the queues, people and state of every intersection,
        but the per-link counts only where it decides: building their tuples for every
        intersection every step cost more than the rest of the snapshot. ``links`` holds
        the step's counts, so the values are those of the step observed whenever read.
        """
        snapshot = object.__new__(cls)
        put = object.__setattr__
        put(snapshot, "time", time)
        put(snapshot, "tls_id", tls_id)
        put(snapshot, "veh_queue", veh_queue)
        put(snapshot, "ped_waiting", ped_waiting)
        put(snapshot, "ped_crossing", ped_crossing)
        put(snapshot, "signal_state", signal_state)
        put(snapshot, "_links", (links, position))
        return snapshot

    if not TYPE_CHECKING:  # (a __getattr__ would let mypy accept any attribute)

        def __getattr__(self, name: str) -> Any:
            # called only for a slot not set: a LINK_FIELD of a snapshot made by from_step
            if name in _LINK_FIELD_SET:
                links = object.__getattribute__(self, "_links")
                if links is not None:
                    source, position = links
                    put = object.__setattr__
                    for field_name, value in zip(
                        LINK_FIELDS, source.link_counts(position), strict=True
                    ):
                        put(self, field_name, value)
                    return object.__getattribute__(self, name)
            raise AttributeError(f"{type(self).__name__!r} object has no attribute {name!r}")

    @property
    def total_veh_queue(self) -> int:
        return sum(self.veh_queue)

    @property
    def total_ped_waiting(self) -> int:
        return sum(left + right for left, right in self.ped_waiting)

    @property
    def any_ped_crossing(self) -> bool:
        return any(self.ped_crossing)

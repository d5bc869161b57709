"""Pedestrians cut off, counted on what SUMO shows, for every controller.

The shield's own check (:mod:`crosslight.control.shield_check`, docs/safety.md I6) counts a
pedestrian cut off when a state it *sent* gives vehicles green across a crosswalk that people
are still on. A signal monitor unit cannot see people, and SUMO's own programs
(``sumo-static``, ``sumo-actuated``, ``sumo-delay``) pass no shield, so nothing measured that
for them. :class:`CrossingWatch` applies the same test to the state SUMO *shows* at every
intersection with crosswalks, whoever drives it: an event is a step on which a vehicle link
that crosses a crosswalk gains priority green (``G``), or gains permissive green (``g``) from
yellow or red, while persons are on that crossing and it shows no green itself. Each event
counts once per crosswalk, with the persons on it. It only counts; it never acts.

Programs netconvert generates end a crossing's green with the phase and start conflicting
greens after the vehicle yellow alone, so they cut people off wherever a crossing takes
longer than that; under the shield such an event is a hold that reached its cap
(``max_ped_hold_s``).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

from crosslight.control.shield_check import gains_green
from crosslight.model.topology import Intersection, NetworkModel

_GREEN = frozenset("Gg")


@dataclass(frozen=True, slots=True)
class _Crossing:
    edge: str  # the crossing's SUMO edge: the persons on it
    links: tuple[int, ...]  # its own signal links
    foes: tuple[int, ...]  # the vehicle links that cross it


def _crossings(inter: Intersection) -> tuple[_Crossing, ...]:
    return tuple(
        _Crossing(c.edge, c.links, crossers)
        for c, crossers in zip(inter.crosswalks, inter.crossing_vehicle_links, strict=True)
    )


class CrossingWatch:
    """Counts pedestrians cut off at every intersection with crosswalks (module docstring)."""

    def __init__(self, network: NetworkModel) -> None:
        self._plans: dict[str, tuple[_Crossing, ...]] = {
            tls_id: found
            for tls_id in network.ids
            if (found := _crossings(network[tls_id])) and any(c.foes for c in found)
        }
        self._last: dict[str, str] = {}
        self.events = 0
        self.persons = 0
        self.by_intersection: dict[str, int] = {}

    @property
    def active(self) -> bool:
        """Whether any intersection has a crosswalk that vehicles cross."""
        return bool(self._plans)

    def step(self, shown: Mapping[str, str], persons: Mapping[str, tuple[str, ...]]) -> None:
        """One step: the state SUMO shows at each intersection (as the signal monitor read
        it back, :attr:`SignalMonitor.shown`) and the persons on every crossing edge."""
        last = self._last
        for tls_id, crossings in self._plans.items():
            state = shown[tls_id]
            before = last.get(tls_id)
            last[tls_id] = state
            if before is None or before == state:
                continue
            for crossing in crossings:
                people = len(persons.get(crossing.edge, ()))
                if people and _cuts_off(crossing, before, state):
                    self.events += 1
                    self.persons += people
                    self.by_intersection[tls_id] = self.by_intersection.get(tls_id, 0) + 1

    def summary(self) -> dict[str, object]:
        """``run.json`` → ``crossing_watch``."""
        return {
            "pedestrian_cut_offs": self.events,
            "persons_cut_off": self.persons,
            "by_intersection": dict(sorted(self.by_intersection.items())),
            "intersections_watched": len(self._plans),
        }


def _cuts_off(crossing: _Crossing, before: str, state: str) -> bool:
    """Whether the change from ``before`` to ``state`` gives vehicles green across the
    crossing while it shows no green (the shield check's I6 test)."""
    n = len(state)
    if any(p < n and state[p] in _GREEN for p in crossing.links):
        return False
    return any(gains_green(before[j], state[j]) for j in crossing.foes if j < n and j < len(before))

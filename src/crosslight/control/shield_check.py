"""The shield's check of its own output (docs/safety.md I1–I3, I6, I8): its audit's violations.

:class:`ShieldCheck` looks only at state strings, against the intersection model's conflict
table and the timing profile's own intervals (so it also checks all-red clearance and, with
the snapshot's crosswalk occupancy, pedestrians cut off, which the signal monitor cannot
see). It counts; it does not act: latching an intersection is the job of the independent
:mod:`crosslight.control.signal_monitor`, which checks what SUMO actually shows.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from enum import StrEnum

from crosslight.control.timing import (
    EPS,
    ShieldConfig,
    SignalTiming,
    TimingProfile,
    signal_timing,
)
from crosslight.model.topology import Intersection
from crosslight.model.traffic_engineering import MMU_MIN_YELLOW_S

_MAX_STATES = 4096  # distinct states whose foe pairs are remembered per shield


class ViolationKind(StrEnum):
    """What the shield's check found in a state it sent (docs/safety.md numbers)."""

    CONFLICT = "conflicting_greens"  # I1: two conflicting priority greens / WALK
    YELLOW_CONFLICT = "yellow_against_green"  # I1: a clearing movement against a green
    SKIPPED_YELLOW = "skipped_yellow"  # I2
    SHORT_YELLOW = "short_yellow"  # I2
    NO_ALL_RED = "no_all_red"  # I3
    DARK = "dark"  # I8
    INVALID = "invalid_state"
    PED_CUT_OFF = "pedestrian_cut_off"  # I6 (an MMU sees no people)


def gains_green(was: str, now: str) -> bool:
    """Whether a vehicle link's change of letter lets it go on: priority green from anything
    else, or permissive green from yellow or red (the cut-off test of I6: people still on a
    crossing it crosses are cut off)."""
    return (now == "G" and was != "G") or (now == "g" and was not in "Gg")


@dataclass(frozen=True, slots=True)
class Violation:
    time: float
    kind: ViolationKind
    links: tuple[int, ...]


class ShieldCheck:
    """Checks every state one shield sends (I1–I3, I6, I8) and counts what it finds.

    A violating state is recorded, not trusted: later changes are checked against the last
    good state.
    """

    def __init__(
        self,
        intersection: Intersection,
        config: ShieldConfig | None = None,
        timing: SignalTiming | None = None,
    ) -> None:
        self.intersection = inter = intersection
        self.config = cfg = config if config is not None else ShieldConfig()
        self.timing = timing if timing is not None else signal_timing(inter, cfg)
        n = inter.n_links
        self._n = n
        self._ped = tuple(link.is_pedestrian for link in inter.links)
        self._foes_of = tuple(
            tuple(j for j in range(n) if j != i and inter.foes[i][j]) for i in range(n)
        )
        self._pairs = tuple((i, j) for i in range(n) for j in self._foes_of[i] if j > i)
        # The MMU's short-yellow floor applies to the MUTCD profile; the program profile
        # promises the program's own yellow and is checked against exactly that.
        floor = MMU_MIN_YELLOW_S if cfg.timing is TimingProfile.MUTCD else 0.0
        self._min_yellow = tuple(
            0.0 if self._ped[i] else max(floor, self.timing.yellow_s[i]) - EPS for i in range(n)
        )
        self._min_all_red = tuple(min(self.timing.all_red_s[i], 1.0) - EPS for i in range(n))
        # per vehicle link: crosswalks it crosses, with their links
        across = tuple(zip(inter.crosswalks, inter.crossing_vehicle_links, strict=True))
        self._crosswalks_of = tuple(
            tuple(c.index for c, crossers in across if i in crossers) for i in range(n)
        )
        self._cw_links = tuple(c.links for c in inter.crosswalks)
        self.counts: dict[str, int] = {}
        self.violations: list[Violation] = []  # the first 1000, for reports
        self._prev: str | None = None
        self._yellow_since = [-math.inf] * n
        self._yellow_from = ["r"] * n
        self._red_since = [-math.inf] * n
        self._green_foes_of: dict[str, tuple[tuple[int, int], ...]] = {}
        self._changed_of: dict[tuple[str, str], tuple[int, ...]] = {}

    # -- checking
    def check(
        self, time: float, state: str, ped_crossing: Sequence[int] = ()
    ) -> tuple[Violation, ...]:
        """Check one sent state; returns the violations found (also counted)."""
        prev = self._prev
        if state == prev:
            return ()
        found: list[Violation] = []
        if len(state) != self._n or set(state) - set("GgyrsuoO"):
            found.append(Violation(time, ViolationKind.INVALID, ()))
            return self._record(time, found, state)
        if "o" in state or "O" in state:
            found.append(
                Violation(
                    time, ViolationKind.DARK, tuple(i for i, c in enumerate(state) if c in "oO")
                )
            )
        state = state.replace("s", "g").replace("u", "r")
        ped = self._ped
        for y, g in self._green_foes(state):
            if y < 0:  # two conflicting priority greens: (-1 - i, j)
                found.append(Violation(time, ViolationKind.CONFLICT, (-1 - y, g)))
            # a permissive movement may stop beside a WALK; anything else is a conflict
            # (a priority one clearing against a green, or a yellow trap)
            elif not (self._yellow_from_at(y, prev) == "g" and ped[g]):
                found.append(Violation(time, ViolationKind.YELLOW_CONFLICT, (y, g)))
        if prev is not None:
            self._check_changes(time, prev, state, ped_crossing, found)
        return self._record(time, found, state)

    def _green_foes(self, state: str) -> tuple[tuple[int, int], ...]:
        """The foe pairs of ``state`` with a priority green, in pair order: ``(-1 - i, j)``
        for two priority greens, ``(y, g)`` for a yellow against a green. A pure function of
        the state, so worked out once per state (a shield sends a few dozen)."""
        pairs = self._green_foes_of.get(state)
        if pairs is None:
            found: list[tuple[int, int]] = []
            for i, j in self._pairs:
                a, b = state[i], state[j]
                if a == "G" and b == "G":
                    found.append((-1 - i, j))
                elif (a == "y" and b == "G") or (b == "y" and a == "G"):
                    found.append((i, j) if a == "y" else (j, i))
            pairs = tuple(found)
            if len(self._green_foes_of) < _MAX_STATES:
                self._green_foes_of[state] = pairs
        return pairs

    def _changed(self, prev: str, state: str) -> tuple[int, ...]:
        """The links whose letter differs between the two states, in link order (worked out
        once per pair of states)."""
        key = (prev, state)
        changed = self._changed_of.get(key)
        if changed is None:
            changed = tuple(j for j in range(self._n) if prev[j] != state[j])
            if len(self._changed_of) < _MAX_STATES:
                self._changed_of[key] = changed
        return changed

    def _yellow_from_at(self, i: int, prev: str | None) -> str:
        if prev is not None and prev[i] != "y":
            return prev[i]
        return self._yellow_from[i]

    def _check_changes(
        self, time: float, prev: str, state: str, occupied: Sequence[int], found: list[Violation]
    ) -> None:
        ped = self._ped
        n_cw = len(self._cw_links)
        occ = occupied if len(occupied) == n_cw else ()
        cut: set[int] = set()
        for j in self._changed(prev, state):
            p, s = prev[j], state[j]
            if not ped[j]:
                if s == "r" and p in "Gg":
                    found.append(Violation(time, ViolationKind.SKIPPED_YELLOW, (j,)))
                elif s == "r" and p == "y" and time - self._yellow_since[j] < self._min_yellow[j]:
                    found.append(Violation(time, ViolationKind.SHORT_YELLOW, (j,)))
            if s in "Gg" and p not in "Gg":  # j gains green: what it conflicts with is clear
                for i in self._foes_of[j]:
                    o = state[i]
                    if o == "y" or (o == "r" and time - self._red_since[i] < self._min_all_red[i]):
                        found.append(Violation(time, ViolationKind.NO_ALL_RED, (i, j)))
            if s == "G" and p != "G":  # priority handed over without clearance
                for i in self._foes_of[j]:
                    if prev[i] == "G" and state[i] == "g":
                        found.append(Violation(time, ViolationKind.NO_ALL_RED, (i, j)))
            if occ and not ped[j] and gains_green(p, s):
                for c in self._crosswalks_of[j]:
                    if occ[c] > 0 and not any(state[q] in "Gg" for q in self._cw_links[c]):
                        cut.add(c)
        for c in sorted(cut):
            found.append(Violation(time, ViolationKind.PED_CUT_OFF, self._cw_links[c]))

    def _record(self, time: float, found: list[Violation], state: str) -> tuple[Violation, ...]:
        for v in found:
            self.counts[v.kind.value] = self.counts.get(v.kind.value, 0) + 1
            if len(self.violations) < 1000:
                self.violations.append(v)
        if found and any(v.kind is not ViolationKind.PED_CUT_OFF for v in found):
            return tuple(found)
        prev = self._prev
        if len(state) == self._n:
            for i, s in enumerate(state):
                p = prev[i] if prev is not None else "r"
                if s == "y" and (prev is None or p != "y"):
                    self._yellow_since[i] = time
                    self._yellow_from[i] = p if prev is not None else "G"
                if s in "ru" and (prev is None or p not in "ru"):
                    self._red_since[i] = time if prev is not None else -math.inf
        self._prev = state
        return tuple(found)

    @property
    def last_state(self) -> str | None:
        """The last state checked without a violation that stops the check (the one a repeat
        of it is compared with)."""
        return self._prev

    @property
    def total(self) -> int:
        return sum(self.counts.values())

"""The shield's own check of every state it sends (docs/safety.md I1–I3, I6, I8).

:class:`IntersectionMonitor` looks only at state strings, against the intersection model's
conflict table and the timing profile's intervals, like a NEMA TS2 MMU would; the shield runs
one on its own output and counts what it finds in its audit.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from enum import StrEnum

from crosslight.control.actions import safe_program_phases
from crosslight.control.timing import (
    EPS,
    ShieldConfig,
    SignalTiming,
    TimingProfile,
    change_interval,
    signal_timing,
)
from crosslight.model.snapshot import IntersectionSnapshot
from crosslight.model.topology import Intersection, NetworkModel
from crosslight.model.traffic_engineering import MMU_MIN_YELLOW_S


class ViolationKind(StrEnum):
    """What the conflict monitor found in a state actually sent (docs/safety.md numbers)."""

    CONFLICT = "conflicting_greens"  # I1: two conflicting priority greens / WALK
    YELLOW_CONFLICT = "yellow_against_green"  # I1: a clearing movement against a green
    SKIPPED_YELLOW = "skipped_yellow"  # I2
    SHORT_YELLOW = "short_yellow"  # I2
    NO_ALL_RED = "no_all_red"  # I3
    DARK = "dark"  # I8
    INVALID = "invalid_state"
    PED_CUT_OFF = "pedestrian_cut_off"  # I6: counted, never latched (an MMU sees no people)


LATCHING = frozenset(ViolationKind) - {ViolationKind.PED_CUT_OFF}


@dataclass(frozen=True, slots=True)
class Violation:
    time: float
    kind: ViolationKind
    links: tuple[int, ...]


class IntersectionMonitor:
    """Checks every state sent to one intersection, like a NEMA TS2 MMU (I1–I3, I6, I8, I9).

    On a latching violation the intersection is latched to a safe fixed program (I9):
    yellow for whatever was green, all-red, then the network's own static program's greens
    with proper yellow and all-red between them, until :meth:`clear_latch`. Fallback states
    are not checked (the MMU is in flash). The violating state is recorded, not trusted:
    the fallback starts from the last good state.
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
        self._crosswalks_of = tuple(
            tuple(
                c.index
                for c in inter.crosswalks
                if not self._ped[i] and any(inter.foes[i][p] for p in c.links)
            )
            for i in range(n)
        )
        self._cw_links = tuple(c.links for c in inter.crosswalks)
        self.counts: dict[str, int] = {}
        self.violations: list[Violation] = []  # the first 1000, for reports
        self.latched = False
        self.latched_at: float | None = None
        self._cycle = self._fallback_cycle()
        self._entry: tuple[tuple[str, float], ...] = ()
        self._prev: str | None = None
        self._yellow_since = [-math.inf] * n
        self._yellow_from = ["r"] * n
        self._red_since = [-math.inf] * n

    # -- checking
    def check(
        self, time: float, state: str, ped_crossing: Sequence[int] = ()
    ) -> tuple[Violation, ...]:
        """Check one sent state; returns the violations found (also counted)."""
        if self.latched:
            return ()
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
        for i, j in self._pairs:
            a, b = state[i], state[j]
            if a == "G" and b == "G":
                found.append(Violation(time, ViolationKind.CONFLICT, (i, j)))
            elif (a == "y" and b == "G") or (b == "y" and a == "G"):
                y, g = (i, j) if a == "y" else (j, i)
                # a permissive movement may stop beside a WALK; anything else is a conflict
                # (a priority one clearing against a green, or a yellow trap)
                if not (self._yellow_from_at(y, prev) == "g" and ped[g]):
                    found.append(Violation(time, ViolationKind.YELLOW_CONFLICT, (y, g)))
        if prev is not None:
            self._check_changes(time, prev, state, ped_crossing, found)
        return self._record(time, found, state)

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
        for j in range(self._n):
            p, s = prev[j], state[j]
            if p == s:
                continue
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
            if occ and not ped[j] and (s == "G" or (s == "g" and p not in "Gg")):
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
        if any(v.kind in LATCHING for v in found):
            self._latch(time)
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
    def total(self) -> int:
        return sum(self.counts.values())

    # -- fallback (I9)
    def _fallback_cycle(self) -> tuple[tuple[str, float], ...]:
        inter, cfg = self.intersection, self.config
        all_red = "r" * self._n
        greens = safe_program_phases(inter)
        if not greens:
            return ((all_red, math.inf),)
        cycle: list[tuple[str, float]] = []
        for k, (state, duration) in enumerate(greens):
            cycle.append((state, cfg.steps(max(duration, cfg.step_length_s))))
            nxt = greens[(k + 1) % len(greens)][0]
            if nxt != state:
                change = change_interval(inter, state, nxt, self.timing, cfg)
                if change.yellow_s > 0:
                    cycle.append((change.yellow, change.yellow_s))
                if change.all_red_s > 0:
                    cycle.append((change.all_red, change.all_red_s))
        return tuple(cycle)

    def _latch(self, time: float) -> None:
        self.latched = True
        self.latched_at = time
        cfg, t = self.config, self.timing
        last = self._prev if self._prev is not None else "r" * self._n
        yellow = "".join("r" if self._ped[i] or c in "ru" else "y" for i, c in enumerate(last))
        entry: list[tuple[str, float]] = []
        if "y" in yellow:
            entry.append((yellow, cfg.steps(max([MMU_MIN_YELLOW_S, *t.yellow_s]))))
        entry.append(("r" * self._n, cfg.steps(max([1.0, *t.all_red_s]))))
        self._entry = tuple(entry)

    def fallback_state(self, time: float) -> str:
        """The state to show while latched (all-red if not latched yet)."""
        if not self.latched or self.latched_at is None:
            return "r" * self._n
        offset = time - self.latched_at
        for state, duration in self._entry:
            if offset < duration - EPS:
                return state
            offset -= duration
        period = sum(d for _, d in self._cycle)
        if math.isinf(period):
            return self._cycle[0][0]
        offset %= period
        for state, duration in self._cycle:
            if offset < duration - EPS:
                return state
            offset -= duration
        return self._cycle[-1][0]

    def clear_latch(self) -> None:
        """Manual reset: checking restarts as at power-up."""
        self.latched = False
        self.latched_at = None
        self._prev = None


class ConflictMonitor:
    """One :class:`IntersectionMonitor` per traffic light of a network."""

    def __init__(
        self,
        network: NetworkModel | Mapping[str, Intersection] | Intersection,
        config: ShieldConfig | None = None,
    ) -> None:
        if isinstance(network, Intersection):
            inters: Mapping[str, Intersection] = {network.id: network}
        elif isinstance(network, NetworkModel):
            inters = network.intersections
        else:
            inters = network
        self.monitors = {tls: IntersectionMonitor(i, config) for tls, i in inters.items()}

    def __getitem__(self, tls_id: str) -> IntersectionMonitor:
        return self.monitors[tls_id]

    def check(
        self, tls_id: str, time: float, state: str, snapshot: IntersectionSnapshot | None = None
    ) -> str:
        """Check a state about to be sent; returns what to send (the fallback if latched)."""
        monitor = self.monitors[tls_id]
        monitor.check(time, state, snapshot.ped_crossing if snapshot is not None else ())
        return monitor.fallback_state(time) if monitor.latched else state

    def latched(self, tls_id: str) -> bool:
        return self.monitors[tls_id].latched

    def total_violations(self) -> int:
        return sum(m.total for m in self.monitors.values())

    def violations_by_kind(self) -> dict[str, int]:
        out: dict[str, int] = {}
        for m in self.monitors.values():
            for kind, count in m.counts.items():
                out[kind] = out.get(kind, 0) + count
        return out

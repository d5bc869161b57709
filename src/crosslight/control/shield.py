"""The safety shield between every controller and the signal, and a conflict monitor behind it.

A controller only *proposes* an action; :class:`Shield` decides what is shown, one state
string per simulated step, and guarantees docs/safety.md's invariants by construction:

- I1 only conflict-free greens (the action set is checked; changes never overlap greens);
- I2 every green that ends goes through yellow ``Y = 1 + v/(2·3.05)`` (ITE, clamped 3–6 s);
- I3 all-red ``R = (W + 6.1)/v`` (clamped 1–6 s) when a gaining green conflicts with one
  that just ended;
- I4 min green ≤ green ≤ max green (max green forces the next action of the default
  sequence when demand waits elsewhere, never while pedestrians are being protected);
- I5/I6 WALK ≥ 7 s, then clearance = length / 1.07 m/s; the green serving a crosswalk does
  not end before its clearance is over and nobody is on it (hold capped, caps counted);
  a person waiting at a red crosswalk is a request: the next WALK for it gives ≥ 13 s of
  WALK + clearance (the paper's section IV-E.2);
- I7 only legal successors (the action set's transition table, the paper's IV-E.1), an
  illegal proposal is either re-picked or kept-and-penalised (the paper's two options);
- I8 no dark states; I9 an embedded :class:`IntersectionMonitor` checks every state before it
  is returned and on a violation latches the intersection to a safe fixed program.

Pedestrian phases rest in DON'T WALK: a served crosswalk shows WALK at the start of each
green (``ped_recall``; or only on request), then clearance, then red until the next green
serving it, or until a new request re-opens it while the green continues (``ped_recycle``).
So a green with pedestrians lasts at least WALK + clearance, and the shield never has to
cut a WALK short when a controller asks to switch.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field
from enum import StrEnum
from typing import Any, Literal

from crosslight.control.actions import ActionSet, safe_program_phases
from crosslight.control.base import SignalStatus, Stage
from crosslight.errors import ConfigError
from crosslight.model.snapshot import IntersectionSnapshot
from crosslight.model.topology import Intersection, NetworkModel

PERCEPTION_REACTION_S = 1.0  # ITE kinematic yellow: t
DECELERATION_MPS2 = 3.05  # ITE kinematic yellow: a (10 ft/s²)
VEHICLE_LENGTH_M = 6.1  # ITE all-red: L (20 ft)
MMU_MIN_YELLOW_S = 2.7  # NEMA TS2 MMU short-yellow check
_EPS = 1e-6
GREEN_CHARS = "GgsOo"  # SUMO state letters that let vehicles go

_OFF, _WALK, _CLEAR, _REST = 0, 1, 2, 3  # a crosswalk's pedestrian interval


class TimingProfile(StrEnum):
    """Where the change intervals (yellow, all-red) come from.

    ``mutcd``: ITE's kinematic yellow and red clearance from each approach's speed and the
    intersection's width, within MUTCD's limits (the default for real-world use).
    ``program``: the yellow and all-red the network's own static program shows for each link,
    as SUMO runs it, so results compare with peers that switch the same way. Both keep every
    invariant the shield and the monitor check except the durations themselves.
    """

    MUTCD = "mutcd"
    PROGRAM = "program"


def parse_timing(text: str) -> TimingProfile:
    """``--timing``: ``mutcd`` or ``program``."""
    try:
        return TimingProfile(text.strip().lower())
    except ValueError:
        raise ConfigError(
            f"--timing must be one of {', '.join(TimingProfile)}, not {text!r}"
        ) from None


class OverrideReason(StrEnum):
    """Why the shield did not show what the controller proposed."""

    MIN_GREEN = "min_green"
    PED_WALK = "pedestrian_walk_or_clearance"
    PED_OCCUPIED = "pedestrian_on_crosswalk"
    ILLEGAL = "illegal_transition"
    MAX_GREEN = "max_green"
    CHANGE = "change_interval"  # yellow or all-red in progress
    FALLBACK = "fallback"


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


@dataclass(frozen=True)
class ShieldConfig:
    """Signal timing rules of the shield; validated once, here.

    ``min_green_s`` 5 s: netconvert's default minimum duration and the low end of the
    FHWA Signal Timing Manual's minimum greens (a phase without pedestrians); with 1 s
    decisions it keeps a learner from flickering. ``max_green_s`` 60 s (netconvert uses 50,
    actuated controllers 30–60). ``yellow_s`` / ``all_red_s`` ``None`` = from each approach's
    speed and the intersection width (ITE, see module docstring). ``max_ped_hold_s``: how
    long after clearance a person still on a crosswalk may hold a change (a walker at
    1.07 m/s has long finished; whoever is still there is stuck or jammed).
    """

    min_green_s: float = 5.0
    max_green_s: float = 60.0
    yellow_s: float | None = None
    all_red_s: float | None = None
    min_walk_s: float = 7.0
    ped_clearance_speed_mps: float = 1.07
    ped_request_green_s: float = 13.0
    ped_recall: bool = True
    ped_recycle: bool = True
    max_ped_hold_s: float = 30.0
    illegal: Literal["repick", "penalise"] = "repick"
    step_length_s: float = 1.0
    timing: TimingProfile = TimingProfile.MUTCD

    def __post_init__(self) -> None:
        def need(ok: bool, what: str) -> None:
            if not ok:
                raise ConfigError(f"shield: {what}")

        need(self.step_length_s > 0, f"step_length_s must be > 0, not {self.step_length_s}")
        need(self.min_green_s >= self.step_length_s, "min_green_s must be at least one step")
        need(self.max_green_s >= self.min_green_s, "max_green_s must be >= min_green_s")
        if self.yellow_s is not None:
            need(3.0 <= self.yellow_s <= 6.0, "yellow_s must be 3–6 s (MUTCD)")
        if self.all_red_s is not None:
            need(1.0 <= self.all_red_s <= 6.0, "all_red_s must be 1–6 s (MUTCD, I3)")
        need(self.min_walk_s >= 4.0, "min_walk_s must be >= 4 s (MUTCD §4E.06)")
        need(
            0 < self.ped_clearance_speed_mps <= 1.22,
            "ped_clearance_speed_mps must be in (0, 1.22] m/s (MUTCD: 3.5 ft/s, at most 4)",
        )
        need(self.ped_request_green_s >= 0, "ped_request_green_s must be >= 0")
        need(self.max_ped_hold_s >= 0, "max_ped_hold_s must be >= 0")
        need(self.illegal in ("repick", "penalise"), "illegal must be 'repick' or 'penalise'")
        need(
            self.timing in tuple(TimingProfile),
            f"timing must be one of {', '.join(TimingProfile)}, not {self.timing!r}",
        )

    def steps(self, seconds: float) -> float:
        """``seconds`` rounded *up* to whole steps: a shown interval is never shorter."""
        k = math.ceil(seconds / self.step_length_s - _EPS)
        return max(k, 0) * self.step_length_s


def ite_yellow_s(speed_mps: float) -> float:
    """ITE kinematic change interval ``Y = t + v/(2a)`` (no grade), clamped to 3–6 s."""
    return min(6.0, max(3.0, PERCEPTION_REACTION_S + speed_mps / (2 * DECELERATION_MPS2)))


def ite_all_red_s(width_m: float, speed_mps: float) -> float:
    """ITE red clearance ``R = (W + L)/v``, clamped to [1, 6] s (MUTCD ≤ 6 s)."""
    return min(6.0, max(1.0, (width_m + VEHICLE_LENGTH_M) / max(speed_mps, 0.1)))


def intersection_width_m(intersection: Intersection) -> float:
    """Distance a vehicle crosses to clear the intersection, from the topology.

    The widest of: two opposite approaches side by side (the crossed road), the longest
    crosswalk (it spans a whole leg), twice the widest approach (a T without an opposite).
    """
    widths: dict[str, float] = {}
    for a in intersection.approaches:
        widths[a.compass] = max(widths.get(a.compass, 0.0), a.width_m)
    pairs = [
        widths[x] + widths[y] for x, y in (("N", "S"), ("E", "W")) if x in widths and y in widths
    ]
    candidates = [*pairs, *(c.length_m for c in intersection.crosswalks)]
    if not pairs and widths:
        candidates.append(2 * max(widths.values()))
    return max(candidates, default=10.0)


@dataclass(frozen=True)
class SignalTiming:
    """Per-link and per-crosswalk intervals of one intersection (unrounded requirements)."""

    yellow_s: tuple[float, ...]  # per link; 0 for crossing links
    all_red_s: tuple[float, ...]  # per link; one step for crossing links
    clearance_s: tuple[float, ...]  # per crosswalk
    width_m: float


def program_change_intervals(
    intersection: Intersection,
) -> tuple[tuple[float, ...], tuple[float, ...]] | None:
    """Per link, the yellow and the red clearance the network's own program shows.

    Yellow: the longest run of phases in which the link shows 'y'. Red clearance: after such
    a run, how long no vehicle movement at all has green (the program's all-red). A link the
    program never shows yellow takes the program's longest yellow. ``None`` when the program
    has no yellow at all (then nothing can be copied).
    """
    inter = intersection
    phases = [p for p in inter.program if len(p.state) == inter.n_links]
    n, m = inter.n_links, len(phases)
    if not phases:
        return None
    yellow = [0.0] * n
    all_red = [0.0] * n
    vehicle = [j for j in range(n) if not inter.links[j].is_pedestrian]
    for i in range(n):
        if inter.links[i].is_pedestrian:
            continue
        for k in range(m):
            shows = phases[k].state[i] in "yY"
            if not shows or phases[k - 1].state[i] in "yY":
                continue  # not the start of a yellow run
            run, e = 0.0, k
            while phases[e % m].state[i] in "yY" and e < k + m:
                run += phases[e % m].duration_s
                e += 1
            yellow[i] = max(yellow[i], run)
            red = 0.0
            for f in range(e, e + m):
                state = phases[f % m].state
                if state[i] not in "ru" or any(state[j] in GREEN_CHARS for j in vehicle):
                    break
                red += phases[f % m].duration_s
            all_red[i] = max(all_red[i], min(red, 6.0))
    longest = max(yellow)
    if longest <= 0:
        return None
    for i in range(n):
        if not inter.links[i].is_pedestrian and yellow[i] <= 0:
            yellow[i] = longest
    return tuple(yellow), tuple(all_red)


def signal_timing(intersection: Intersection, config: ShieldConfig) -> SignalTiming:
    inter = intersection
    width = intersection_width_m(inter)
    copied = program_change_intervals(inter) if config.timing is TimingProfile.PROGRAM else None
    speeds = [a.speed_mps for a in inter.approaches] or [13.89]
    yellow, all_red = [], []
    for link in inter.links:
        if link.is_pedestrian:
            yellow.append(0.0)
            all_red.append(config.step_length_s)
            continue
        v = inter.approaches[link.approach].speed_mps if link.approach is not None else max(speeds)
        if copied is not None:  # the program's own change intervals
            yellow.append(copied[0][link.index])
            all_red.append(copied[1][link.index])
            continue
        yellow.append(config.yellow_s if config.yellow_s is not None else ite_yellow_s(v))
        all_red.append(
            config.all_red_s if config.all_red_s is not None else ite_all_red_s(width, v)
        )
    clearance = tuple(c.length_m / config.ped_clearance_speed_mps for c in inter.crosswalks)
    return SignalTiming(tuple(yellow), tuple(all_red), clearance, width)


# ----------------------------------------------------------------------------- changes


@dataclass(frozen=True, slots=True)
class _Change:
    """How to go from one green state to another (crossing links taken as red before)."""

    yellow: str
    all_red: str
    yellow_s: float  # 0: nothing loses green, the new green can start at once
    all_red_s: float  # 0: no gaining green conflicts with one that ended
    ending: tuple[int, ...]  # links that show yellow (losing green, or losing priority)


def _change(
    inter: Intersection, before: str, after: str, timing: SignalTiming, config: ShieldConfig
) -> _Change:
    """Yellow and all-red states between two greens (I2, I3).

    A vehicle link losing green shows yellow. So does one that keeps a permissive green but
    loses priority to a conflicting link that gains it (a protected left turning permissive:
    MUTCD's yellow arrow), which then goes red and back to 'g'. Links gaining green stay
    red until the new green. A WALK kept in both stays WALK (callers overlay it).
    """
    n = inter.n_links
    ped = [link.is_pedestrian for link in inter.links]
    walk_before = [ped[i] and before[i] == "G" for i in range(n)]
    gains_priority = [after[i] == "G" and before[i] != "G" for i in range(n)]
    losing = [not ped[i] and before[i] in "Gg" and after[i] == "r" for i in range(n)]
    demoted = [
        not ped[i]
        and before[i] == "G"
        and after[i] == "g"
        and any(gains_priority[j] and inter.foes[i][j] for j in range(n))
        for i in range(n)
    ]
    ending = [losing[i] or demoted[i] for i in range(n)]
    gaining = [
        demoted[i]
        or (after[i] in "Gg" and before[i] not in "Gg")
        or (ped[i] and after[i] == "G" and not walk_before[i])
        for i in range(n)
    ]
    yellow, all_red = [], []
    for i in range(n):
        if ped[i]:
            c = "G" if walk_before[i] and after[i] == "G" else "r"
            yellow.append(c)
            all_red.append(c)
        elif ending[i]:
            yellow.append("y")
            all_red.append("r")
        elif before[i] in "Gg" and after[i] in "Gg":
            c = "G" if before[i] == "G" and after[i] == "G" else "g"
            yellow.append(c)
            all_red.append(c)
        else:
            yellow.append("r")
            all_red.append("r")
    cleared = [ending[i] or (walk_before[i] and after[i] != "G") for i in range(n)]
    conflicting = [
        i for i in range(n) if cleared[i] and any(gaining[j] and inter.foes[i][j] for j in range(n))
    ]
    ends = tuple(i for i in range(n) if ending[i])
    y = max((timing.yellow_s[i] for i in ends), default=0.0)
    r = max((timing.all_red_s[i] for i in conflicting), default=0.0)
    return _Change(
        "".join(yellow),
        "".join(all_red),
        config.steps(y),
        config.steps(r) if conflicting else 0.0,
        ends,
    )


# ----------------------------------------------------------------------------- monitor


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
            0.0 if self._ped[i] else max(floor, self.timing.yellow_s[i]) - _EPS for i in range(n)
        )
        self._min_all_red = tuple(min(self.timing.all_red_s[i], 1.0) - _EPS for i in range(n))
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
                change = _change(inter, state, nxt, self.timing, cfg)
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
            if offset < duration - _EPS:
                return state
            offset -= duration
        period = sum(d for _, d in self._cycle)
        if math.isinf(period):
            return self._cycle[0][0]
        offset %= period
        for state, duration in self._cycle:
            if offset < duration - _EPS:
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


# ----------------------------------------------------------------------------- audit


@dataclass
class ShieldAudit:
    """What one shield did: plain data, ``as_dict()`` is JSON-ready."""

    tls_id: str
    action_set: str
    proposals: int = 0
    overrides: dict[str, int] = field(default_factory=dict)  # OverrideReason -> count
    illegal_proposals: int = 0
    switches: int = 0
    forced_by_max_green: int = 0
    ped_hold_caps: int = 0
    ped_recycles: int = 0
    all_red_extensions: int = 0
    fallback_steps: int = 0
    violations: dict[str, int] = field(default_factory=dict)  # ViolationKind -> count
    latched: bool = False

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)

    @property
    def total_overrides(self) -> int:
        return sum(self.overrides.values())


# ----------------------------------------------------------------------------- shield


@dataclass(frozen=True, slots=True)
class _Pair:
    change: _Change
    lose_service: tuple[int, ...]  # crosswalks served by a, not by b
    guard_always: tuple[int, ...]  # occupied -> hold (a gain of priority across it, or lost WALK)
    guard_unless_walk: tuple[int, ...]  # occupied -> hold unless it is in WALK (permissive gains)
    walk_needs_all_red: tuple[int, ...]  # crosswalks of b conflicting with a link that ends


class Shield:
    """The safety shield of one intersection (see the module docstring)."""

    def __init__(
        self,
        intersection: Intersection,
        action_set: ActionSet,
        config: ShieldConfig | None = None,
        initial_action: int = 0,
    ) -> None:
        self.intersection = inter = intersection
        self.action_set = action_set
        self.config = cfg = config if config is not None else ShieldConfig()
        if len(action_set.actions[0].green) != inter.n_links:
            raise ConfigError(f"{inter.id}: action set {action_set.name!r} does not fit its links")
        self.timing = signal_timing(inter, cfg)
        self.monitor = IntersectionMonitor(inter, cfg, self.timing)
        n_a, n_cw = len(action_set), len(inter.crosswalks)
        self._n_a, self._n_cw = n_a, n_cw
        self._allowed = action_set.allowed
        self._successors = tuple(action_set.successors(a) for a in range(n_a))
        self._cw_links = tuple(c.links for c in inter.crosswalks)
        self._served = tuple(
            tuple(c.index for c in inter.crosswalks if all(a.green[p] == "G" for p in c.links))
            for a in action_set.actions
        )
        # the vehicle part of each green, crossings red: WALKs are overlaid while shown
        self._template = tuple(
            "".join("r" if link.is_pedestrian else a.green[link.index] for link in inter.links)
            for a in action_set.actions
        )
        self._veh_green = tuple(
            tuple(i for i, c in enumerate(t) if c in "Gg") for t in self._template
        )
        self._veh_red = tuple(
            tuple(
                link.index
                for link in inter.links
                if not link.is_pedestrian and t[link.index] == "r"
            )
            for t in self._template
        )
        self._approach_of = tuple(link.approach for link in inter.links)
        self._pairs = {
            (a, b): self._pair(self._template[a], self._template[b], a, b)
            for a in range(n_a)
            for b in range(n_a)
            if a != b
        }
        self._startup = tuple(
            self._pair("r" * inter.n_links, self._template[b], None, b) for b in range(n_a)
        )
        # per action: union over its legal successors, for status().may_switch
        self._lose_any = tuple(
            frozenset(
                c for b in self._successors[a] if b != a for c in self._pairs[a, b].lose_service
            )
            for a in range(n_a)
        )
        self._guard_any = tuple(
            frozenset(
                c for b in self._successors[a] if b != a for c in self._pairs[a, b].guard_always
            )
            for a in range(n_a)
        )
        self._guard_walk_any = tuple(
            frozenset(
                c
                for b in self._successors[a]
                if b != a
                for c in self._pairs[a, b].guard_unless_walk
            )
            for a in range(n_a)
        )
        self._clearance = tuple(cfg.steps(s) for s in self.timing.clearance_s)
        self._startup_all_red = cfg.steps(max([1.0, *self.timing.all_red_s]))
        self._min_green = cfg.min_green_s - _EPS
        self._max_green = cfg.max_green_s - _EPS
        self._audit = ShieldAudit(inter.id, action_set.name)
        self.reset(initial_action)

    def _pair(self, before: str, after: str, a: int | None, b: int) -> _Pair:
        inter = self.intersection
        change = _change(inter, before, self.action_set.actions[b].green, self.timing, self.config)
        served_a = set(self._served[a]) if a is not None else set()
        served_b = set(self._served[b])
        lose = tuple(sorted(served_a - served_b))
        guard_always, guard_walk = set(lose), set()
        for cw in inter.crosswalks:
            for j, link in enumerate(inter.links):
                if link.is_pedestrian or not any(inter.foes[j][p] for p in cw.links):
                    continue
                gains_g = after[j] == "G" and before[j] != "G"
                gains_p = (after[j] == "g" and before[j] == "r") or (
                    j in change.ending and after[j] == "g"
                )
                if gains_g or (gains_p and cw.index not in served_b):
                    guard_always.add(cw.index)
                elif gains_p:
                    guard_walk.add(cw.index)
        walk_ar = tuple(
            c
            for c in sorted(served_b)
            if any(inter.foes[p][i] for p in inter.crosswalks[c].links for i in change.ending)
        )
        return _Pair(change, lose, tuple(sorted(guard_always)), tuple(sorted(guard_walk)), walk_ar)

    # ------------------------------------------------------------------ public
    def reset(self, initial_action: int = 0) -> None:
        """Start (again) with a start-up all-red, then ``initial_action``'s green."""
        if not 0 <= initial_action < self._n_a:
            raise ConfigError(f"{self.intersection.id}: no action {initial_action}")
        n_cw = self._n_cw
        self._stage = Stage.ALL_RED
        self._current = initial_action
        self._target = initial_action
        self._from: int | None = None  # the action being left (None at start-up)
        self._green_start = 0.0
        self._change_start = 0.0
        self._yellow_dur = 0.0
        self._all_red_dur = self._startup_all_red
        self._yellow_state = self._all_red_state = self._shown = "r" * self.intersection.n_links
        self._started = False
        self._pending: int | None = None
        self._hold_s = 0.0
        self._capped = False
        self._extended = False
        self._cw_phase = [_OFF] * n_cw
        self._cw_start = [0.0] * n_cw
        self._cw_walk = [0.0] * n_cw
        self._request = [False] * n_cw
        self._occ: Sequence[int] = (0,) * n_cw
        self._last_time: float | None = None
        self.last_proposal_illegal = False
        self.last_override: OverrideReason | None = None

    @property
    def audit(self) -> ShieldAudit:
        a = self._audit
        return ShieldAudit(
            **{
                **asdict(a),
                "violations": dict(self.monitor.counts),
                "latched": self.monitor.latched,
            }
        )

    @property
    def penalty(self) -> bool:
        """The last proposal was an illegal transition (for ``illegal="penalise"``)."""
        return self.last_proposal_illegal

    @property
    def action(self) -> int:
        """The action shown or being changed to (``status(...).action``), -1 while latched.

        Cheap: the runner records it every step and needs none of ``status``'s checks.
        """
        if self.monitor.latched:
            return -1
        return self._current if self._stage is Stage.GREEN else self._target

    def status(self, time: float, snapshot: IntersectionSnapshot | None = None) -> SignalStatus:
        """What a controller may know before proposing at ``time``."""
        if self.monitor.latched:
            return SignalStatus(self._current, Stage.FALLBACK, 0.0, False, ())
        if self._stage is not Stage.GREEN:
            return SignalStatus(self._target, self._stage, 0.0, False, (self._target,))
        a = self._current
        elapsed = time - self._green_start
        occ = self._occupancy(snapshot) if snapshot is not None else self._occ
        may = elapsed >= self._min_green and self._free_to_leave(a, time, occ)
        return SignalStatus(a, Stage.GREEN, elapsed, may, self._successors[a])

    def step(self, time: float, proposal: int | None, snapshot: IntersectionSnapshot) -> str:
        """Take a proposal (``None``: no new wish) and return the state to show from ``time``."""
        if self._last_time is not None and time <= self._last_time + _EPS:
            raise ValueError(f"{self.intersection.id}: time {time} after {self._last_time}")
        if proposal is not None and not 0 <= proposal < self._n_a:
            raise ValueError(f"{self.intersection.id}: no action {proposal}")
        self._last_time = time
        self._occ = occ = self._occupancy(snapshot)
        self.last_proposal_illegal = False
        self.last_override = None
        waiting = snapshot.ped_waiting
        if len(waiting) == self._n_cw:
            for c, (left, right) in enumerate(waiting):
                if left + right > 0 and self._cw_phase[c] != _WALK:
                    self._request[c] = True  # waiting at a red crosswalk (IV-E.2)
        if self.monitor.latched:
            self._audit.fallback_steps += 1
            if proposal is not None:
                self._count(proposal_made=True, reason=OverrideReason.FALLBACK)
            return self.monitor.fallback_state(time)
        if not self._started:
            self._started = True
            self._change_start = time
        if self._stage is Stage.GREEN:
            self._green_step(time, proposal, snapshot)
        else:
            if proposal is not None:
                reason = OverrideReason.CHANGE if proposal != self._target else None
                self._count(proposal_made=True, reason=reason)
            self._change_step(time)
        state = self._shown
        self.monitor.check(time, state, occ)
        if self.monitor.latched:
            return self.monitor.fallback_state(time)
        return state

    # ------------------------------------------------------------------ green
    def _green_step(self, t: float, proposal: int | None, snap: IntersectionSnapshot) -> None:
        a = self._current
        dirty = self._advance_crosswalks(t)
        reason: OverrideReason | None = None
        if proposal is not None:
            if proposal == a:
                self._pending = None
            elif self._allowed[a][proposal]:
                self._pending = proposal
            else:
                self.last_proposal_illegal = True
                self._audit.illegal_proposals += 1
                reason = OverrideReason.ILLEGAL
                self._pending = (
                    self._repick(a, proposal) if self.config.illegal == "repick" else None
                )
        elapsed = t - self._green_start
        forced = False
        if self._pending is None and elapsed >= self._max_green and self._demand_elsewhere(a, snap):
            self._pending = self._default_next(a, snap)
            forced = True
            if proposal is not None and reason is None:
                reason = OverrideReason.MAX_GREEN
        if self._pending is not None:
            blocker = self._gate(a, self._pending, t)
            if blocker is None:
                if forced:
                    self._audit.forced_by_max_green += 1
                self._start_change(t, a, self._pending)
            elif proposal is not None and proposal != a and reason is None:
                reason = blocker
        if self._stage is Stage.GREEN:
            dirty |= self._recycle(t, a, elapsed)
            if dirty:
                self._shown = self._green_state(a)
        if proposal is not None:
            self._count(proposal_made=True, reason=reason)

    def _advance_crosswalks(self, t: float) -> bool:
        dirty = False
        for c in self._served[self._current]:
            phase = self._cw_phase[c]
            if phase == _WALK and t - self._cw_start[c] >= self._cw_walk[c] - _EPS:
                self._cw_phase[c] = _CLEAR
                self._cw_start[c] = t
                dirty = True
            elif phase == _CLEAR and t - self._cw_start[c] >= self._clearance[c] - _EPS:
                self._cw_phase[c] = _REST
        return dirty

    def _recycle(self, t: float, a: int, elapsed: float) -> bool:
        if not self.config.ped_recycle or self._pending is not None or elapsed >= self._max_green:
            return False
        dirty = False
        for c in self._served[a]:
            if self._cw_phase[c] == _REST and self._request[c]:
                self._start_walk(c, t)
                self._audit.ped_recycles += 1
                dirty = True
        return dirty

    def _start_walk(self, c: int, t: float) -> None:
        cfg = self.config
        walk = cfg.steps(cfg.min_walk_s)
        if self._request[c]:  # ≥ 13 s of WALK + clearance after a request (IV-E.2)
            walk = max(walk, cfg.steps(cfg.ped_request_green_s - self._clearance[c]))
        self._request[c] = False
        self._cw_phase[c] = _WALK
        self._cw_start[c] = t
        self._cw_walk[c] = walk

    def _green_state(self, a: int) -> str:
        walking = [c for c in self._served[a] if self._cw_phase[c] == _WALK]
        return self._overlay(self._template[a], walking)

    def _overlay(self, template: str, walking: Sequence[int]) -> str:
        if not walking:
            return template
        chars = list(template)
        for c in walking:
            for p in self._cw_links[c]:
                chars[p] = "G"
        return "".join(chars)

    # ------------------------------------------------------------------ gates
    def _gate(self, a: int, b: int, t: float) -> OverrideReason | None:
        if t - self._green_start < self._min_green:
            return OverrideReason.MIN_GREEN
        served_b = self._served[b]
        for c in self._served[a]:
            phase = self._cw_phase[c]
            if phase == _CLEAR or (phase == _WALK and c not in served_b):
                return OverrideReason.PED_WALK  # I5: WALK and clearance run to their end
        return self._occupancy_gate(self._pairs[a, b])

    def _occupancy_gate(self, pair: _Pair) -> OverrideReason | None:
        occ = self._occ
        blocked = any(occ[c] for c in pair.guard_always) or any(
            occ[c] and self._cw_phase[c] != _WALK for c in pair.guard_unless_walk
        )
        if not blocked or self._capped:
            return None
        if self._hold_s >= self.config.max_ped_hold_s - _EPS:
            self._capped = True  # a stuck person cannot hold the signal forever
            self._audit.ped_hold_caps += 1
            return None
        self._hold_s += self.config.step_length_s
        return OverrideReason.PED_OCCUPIED  # I6

    def _free_to_leave(self, a: int, t: float, occ: Sequence[int]) -> bool:
        for c in self._served[a]:
            phase, start = self._cw_phase[c], self._cw_start[c]
            if phase == _WALK and t - start >= self._cw_walk[c] - _EPS:
                phase, start = _CLEAR, start + self._cw_walk[c]
            if phase == _CLEAR and t - start < self._clearance[c] - _EPS:
                return False
            if phase == _WALK and c in self._lose_any[a]:
                return False
        if self._capped:
            return True
        return not any(occ[c] for c in self._guard_any[a]) and not any(
            occ[c] and self._cw_phase[c] != _WALK for c in self._guard_walk_any[a]
        )

    # ------------------------------------------------------------------ changes
    def _start_change(self, t: float, a: int, b: int) -> None:
        pair = self._pairs[a, b]
        self._audit.switches += 1
        self._from, self._target = a, b
        walking = [c for c in self._served[a] if self._cw_phase[c] == _WALK]
        change = pair.change
        if change.yellow_s == 0:
            self._begin_green(t, b)
            return
        self._yellow_state = self._overlay(change.yellow, walking)
        self._all_red_state = self._overlay(change.all_red, walking)
        needs_all_red = change.all_red_s > 0 or any(
            self._cw_phase[c] != _WALK for c in pair.walk_needs_all_red
        )
        all_red = max([change.all_red_s, *(self.timing.all_red_s[i] for i in change.ending)])
        self._all_red_dur = self.config.steps(all_red) if needs_all_red else 0.0
        self._yellow_dur = change.yellow_s
        self._stage = Stage.YELLOW
        self._change_start = t
        self._shown = self._yellow_state

    def _change_step(self, t: float) -> None:
        if self._stage is Stage.YELLOW:
            if t - self._change_start < self._yellow_dur - _EPS:
                return
            if self._all_red_dur > 0:
                self._stage = Stage.ALL_RED
                self._change_start = t
                self._shown = self._all_red_state
                return
        elif t - self._change_start < self._all_red_dur - _EPS:
            return
        pair = (
            self._pairs[self._from, self._target]
            if self._from is not None
            else self._startup[self._target]
        )
        if self._occupancy_gate(pair) is not None:  # someone stepped on: hold the all-red
            if not self._extended:
                self._extended = True
                self._audit.all_red_extensions += 1
            if self._stage is Stage.YELLOW:
                self._stage = Stage.ALL_RED
                self._change_start = t
                self._shown = self._all_red_state
            return
        self._begin_green(t, self._target)

    def _begin_green(self, t: float, b: int) -> None:
        served_b = self._served[b]
        for c in range(self._n_cw):
            if c in served_b:
                if self._cw_phase[c] not in (_WALK, _CLEAR):
                    if self.config.ped_recall or self._request[c]:
                        self._start_walk(c, t)
                    else:
                        self._cw_phase[c] = _REST
            else:
                self._cw_phase[c] = _OFF
        self._stage = Stage.GREEN
        self._current = self._target = b
        self._from = None
        self._green_start = t
        self._pending = None
        self._hold_s = 0.0
        self._capped = self._extended = False
        self._shown = self._green_state(b)

    # ------------------------------------------------------------------ choices
    def _repick(self, a: int, proposal: int) -> int | None:
        """The legal successor most like the (illegal) proposal: most links green in both."""
        wanted = set(self._veh_green[proposal]) | set(self._served[proposal])
        best, best_score = None, -1
        for k in range(1, self._n_a):
            b = (a + k) % self._n_a
            if not self._allowed[a][b]:
                continue
            score = len(wanted & (set(self._veh_green[b]) | set(self._served[b])))
            if score > best_score:
                best, best_score = b, score
        return best

    def _link_demand(self, snap: IntersectionSnapshot) -> list[bool]:
        n = self.intersection.n_links
        if len(snap.veh_queue_by_link) == n:
            return [q > 0 for q in snap.veh_queue_by_link]
        queues = snap.veh_queue
        return [ap is not None and ap < len(queues) and queues[ap] > 0 for ap in self._approach_of]

    def _demand_elsewhere(self, a: int, snap: IntersectionSnapshot) -> bool:
        demand = self._link_demand(snap)
        if any(demand[j] for j in self._veh_red[a]):
            return True
        waiting = snap.ped_waiting
        served = self._served[a]
        return len(waiting) == self._n_cw and any(
            sum(waiting[c]) > 0 for c in range(self._n_cw) if c not in served
        )

    def _default_next(self, a: int, snap: IntersectionSnapshot) -> int | None:
        """The default sequence: the next legal action (cyclic order) serving waiting demand."""
        demand = self._link_demand(snap)
        waiting = snap.ped_waiting if len(snap.ped_waiting) == self._n_cw else ()
        red = set(self._veh_red[a])
        first = None
        for k in range(1, self._n_a):
            b = (a + k) % self._n_a
            if not self._allowed[a][b]:
                continue
            if first is None:
                first = b
            if any(demand[j] for j in self._veh_green[b] if j in red):
                return b
            if waiting and any(
                sum(waiting[c]) > 0 for c in self._served[b] if c not in self._served[a]
            ):
                return b
        return first

    # ------------------------------------------------------------------ helpers
    def _occupancy(self, snap: IntersectionSnapshot | None) -> Sequence[int]:
        if snap is None or len(snap.ped_crossing) != self._n_cw:
            return (0,) * self._n_cw
        return snap.ped_crossing

    def _count(self, *, proposal_made: bool, reason: OverrideReason | None) -> None:
        if proposal_made:
            self._audit.proposals += 1
        if reason is not None:
            self.last_override = reason
            o = self._audit.overrides
            o[reason.value] = o.get(reason.value, 0) + 1

    # exposed for tests and reports
    @property
    def served_crosswalks(self) -> tuple[tuple[int, ...], ...]:
        """Per action, the crosswalks that get WALK with it."""
        return self._served

    def pedestrians_protected(self) -> bool:
        """A served crosswalk is in WALK or clearance, or a hold for a person is running."""
        return self._hold_s > 0 or any(
            self._cw_phase[c] in (_WALK, _CLEAR) for c in self._served[self._current]
        )

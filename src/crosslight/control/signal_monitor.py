"""The signal monitor: an independent check of what SUMO actually shows (docs/safety.md I1, I2, I9).

A real signal cabinet does not trust its controller: a separate monitor unit (the NEMA TS2
Malfunction Management Unit) watches the signal heads, treats any pair of channels not
programmed as compatible as a conflict, and on a failure puts the intersection into flash until
a technician resets it. :class:`SignalMonitor` is that unit for every traffic light of a run,
whoever drives it (the shield, or SUMO's own static, actuated and delay-based programs):

- every step it reads back the state SUMO shows (one getter per traffic light; a state is
  checked only when it changed);
- compatibility comes from SUMO's own right-of-way data for the junction, read from the
  network file (:mod:`crosslight.model.right_of_way`), not from the shield's tables: two links
  that are foes may be active (green or yellow) together only if one of them shows a
  non-priority state (``g``, ``y``, ``s``) and must yield to the other by the junction's
  ``response`` bits while the other need not yield to it (where each must yield to the
  other, netconvert's program shows them together only with one of them at ``s``, stop
  first; as green or permissive green SUMO, with no rule for which goes first, lets both
  go: they collide), or if they only merge onto the same road (SUMO, like drivers at a lane
  drop, keeps merging vehicles apart by car-following; RESCO's maps run double left-turn
  lanes into one lane this way; the shield's own, stricter check still rules merges out);
  a link with no right-of-way row (*unknown*) conflicts with every link;
- every vehicle green ends through yellow, and no yellow is shorter than the MMU's 2.7 s
  (or, where the network's own program shows a shorter one, that program's shortest yellow);
- on a violation the intersection is latched for the rest of the run: to flash as SUMO can
  show it (every link ``o``, "off, blinking": everybody yields by the junction's right of way)
  or to all-red (yellow for what was moving, then red), and the event (time, kind, links,
  the state shown and the one before) is logged and recorded for ``run.json``.
"""

from __future__ import annotations

import functools
import logging
import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from enum import StrEnum
from pathlib import Path
from types import MappingProxyType
from typing import Any, Protocol

from crosslight.errors import ConfigError
from crosslight.model.right_of_way import JunctionRequest, SignalRightOfWay, read_right_of_way
from crosslight.model.traffic_engineering import MMU_MIN_YELLOW_S, YELLOW_RANGE_S

log = logging.getLogger(__name__)

_EPS = 1e-6
_STATE_CHARS = frozenset("rRyYgGsuoO")
_ACTIVE = frozenset("GgyYs")  # a vehicle (or person) may enter on it
_MINOR = frozenset("gys")  # it must give way to foes it yields to
_MOVING = frozenset("Gg")  # a green: it must end through yellow ('s' stops anyway)
_STOP = frozenset("ru")


class LatchMode(StrEnum):
    """What a latched intersection shows for the rest of the run."""

    FLASH = "flash"
    ALL_RED = "all-red"


class MonitorKind(StrEnum):
    """What the signal monitor found in a state SUMO showed."""

    CONFLICT = "conflicting_greens"  # two foes active, neither giving way (I1)
    UNKNOWN_LINK = "unknown_link"  # a link without right-of-way data active with another
    SKIPPED_YELLOW = "skipped_yellow"  # green straight to red (I2)
    SHORT_YELLOW = "short_yellow"  # yellow shorter than the minimum (I2)
    INVALID = "invalid_state"  # wrong length or letters


@dataclass(frozen=True)
class MonitorConfig:
    """``latch``: flash (SUMO's ``o``) or all-red; ``min_yellow_s``: the short-yellow floor."""

    latch: LatchMode = LatchMode.FLASH
    min_yellow_s: float = MMU_MIN_YELLOW_S
    entry_yellow_s: float = YELLOW_RANGE_S[0]  # all-red latch: yellow for what was moving

    def __post_init__(self) -> None:
        if self.latch not in tuple(LatchMode):
            raise ConfigError(f"monitor latch must be one of {', '.join(LatchMode)}")
        if self.min_yellow_s < 0 or self.entry_yellow_s < 0:
            raise ConfigError("monitor: yellow times must be >= 0")


@dataclass(frozen=True)
class MonitorEvent:
    """One violation: when, where, which links, and the states shown."""

    time: float
    tls_id: str
    kind: MonitorKind
    links: tuple[int, ...]
    state: str
    previous: str | None

    def as_dict(self) -> dict[str, Any]:
        return {
            "time": self.time,
            "tls_id": self.tls_id,
            "kind": self.kind.value,
            "links": list(self.links),
            "state": self.state,
            "previous_state": self.previous,
        }


class SignalDisplay(Protocol):
    """What the monitor needs of a running simulation: read and set a signal's state."""

    def signal_state(self, tls_id: str) -> str: ...

    def set_signal_state(self, tls_id: str, state: str) -> None: ...


@dataclass(frozen=True, slots=True)
class _FoePair:
    i: int
    j: int
    i_gives_way: bool  # i yields to j wherever they meet (on every row pair that are foes)
    j_gives_way: bool
    unknown: bool


@dataclass(frozen=True, slots=True)
class _Change:
    """What one change of the state shown means, whenever it happens (the short-yellow check
    is the one that also depends on the time: how long the yellows that end have shown)."""

    found: tuple[tuple[MonitorKind, tuple[int, ...]], ...]  # violations, in report order
    yellow_ends: tuple[int, ...]  # vehicle links going from yellow to a stop
    yellow_starts: tuple[int, ...]  # vehicle links turning yellow


# Changes remembered per signal: a program's cycle has a few dozen; a controller choosing
# freely among its greens, a few hundred. Beyond this they are classified every time.
_MAX_CHANGES = 4096


class SignalHeadMonitor:
    """The monitor of one traffic light (see the module docstring)."""

    def __init__(self, right_of_way: SignalRightOfWay, config: MonitorConfig) -> None:
        self.tls_id = right_of_way.tls_id
        self.config = config
        self.right_of_way = row = right_of_way
        self._n = row.n_links
        self._pedestrian = row.pedestrian
        pairs = _foe_pairs(row)
        # per link, the pairs it is in: a pair whose two letters did not change was checked
        self._pairs_of = tuple(tuple(q for q in pairs if i in (q.i, q.j)) for i in range(self._n))
        shortest = row.shortest_yellow_s
        floor = config.min_yellow_s
        self.min_yellow_s = min(floor, shortest) if shortest is not None else floor
        self._vehicle = tuple(i for i in range(self._n) if not self._pedestrian[i])
        self._yellow_since = [-math.inf] * self._n
        self._prev: str | None = None
        self.events: list[MonitorEvent] = []
        self.latched_at: float | None = None
        self._entry = ""
        self._changes: dict[tuple[str | None, str], _Change] = {}

    @property
    def latched(self) -> bool:
        return self.latched_at is not None

    @property
    def last_state(self) -> str | None:
        """The last good state checked (``None`` before the first)."""
        return self._prev

    def check(self, time: float, state: str) -> list[MonitorEvent]:
        """Check one shown state; on a violation latch and return its events."""
        if self.latched_at is not None or state == self._prev:
            return []
        prev = self._prev
        change = self._change(prev, state)
        tls_id = self.tls_id
        found = [MonitorEvent(time, tls_id, kind, ln, state, prev) for kind, ln in change.found]
        since, floor = self._yellow_since, self.min_yellow_s - _EPS
        short = [i for i in change.yellow_ends if time - since[i] < floor]
        if short:
            found.append(
                MonitorEvent(time, tls_id, MonitorKind.SHORT_YELLOW, tuple(short), state, prev)
            )
        if found:
            self.events.extend(found)
            self._latch(time, state)
            return found
        for i in change.yellow_starts:
            # a yellow already showing when monitoring starts has an unknown start
            since[i] = time if prev is not None else -math.inf
        self._prev = state
        return []

    def _change(self, prev: str | None, state: str) -> _Change:
        """What a change from ``prev`` to ``state`` means, from the cache: a signal shows a
        few states in a few orders (a program's cycle), so most changes were seen before."""
        key = (prev, state)
        change = self._changes.get(key)
        if change is None:
            change = self._classify(prev, state)
            if len(self._changes) < _MAX_CHANGES:
                self._changes[key] = change
        return change

    def _classify(self, prev: str | None, state: str) -> _Change:
        def links(found: Iterable[int]) -> tuple[int, ...]:
            return tuple(sorted(set(found)))

        if len(state) != self._n or not _STATE_CHARS.issuperset(state):
            return _Change(((MonitorKind.INVALID, ()),), (), ())
        found: list[tuple[MonitorKind, tuple[int, ...]]] = []
        conflict: list[int] = []
        unknown: list[int] = []
        changed = (
            range(self._n) if prev is None else [i for i in range(self._n) if prev[i] != state[i]]
        )
        pairs = {q for i in changed if state[i] in _ACTIVE for q in self._pairs_of[i]}
        for p in sorted(pairs, key=lambda q: (q.i, q.j)):
            a, b = state[p.i], state[p.j]
            if a not in _ACTIVE or b not in _ACTIVE:
                continue
            if p.unknown:
                unknown += (p.i, p.j)
            elif not (
                (p.i_gives_way and a in _MINOR and (not p.j_gives_way or a == "s"))
                or (p.j_gives_way and b in _MINOR and (not p.i_gives_way or b == "s"))
            ):
                conflict += (p.i, p.j)
        if conflict:
            found.append((MonitorKind.CONFLICT, links(conflict)))
        if unknown:
            found.append((MonitorKind.UNKNOWN_LINK, links(unknown)))
        yellow_ends: tuple[int, ...] = ()
        if prev is not None:
            skipped = [i for i in self._vehicle if prev[i] in _MOVING and state[i] in _STOP]
            if skipped:
                found.append((MonitorKind.SKIPPED_YELLOW, links(skipped)))
            yellow_ends = links(i for i in self._vehicle if prev[i] in "yY" and state[i] in _STOP)
        yellow_starts = tuple(
            i for i in self._vehicle if state[i] in "yY" and (prev is None or prev[i] not in "yY")
        )
        return _Change(tuple(found), yellow_ends, yellow_starts)

    def _latch(self, time: float, shown: str) -> None:
        self.latched_at = time
        for e in self.events:
            log.warning(
                "signal monitor: %s latched at t=%g s (%s, links %s): %r after %r",
                e.tls_id, e.time, e.kind.value, list(e.links), e.state, e.previous,
            )  # fmt: skip
        if len(shown) == self._n:
            ped = self._pedestrian
            self._entry = "".join(
                "y" if not ped[i] and c in _ACTIVE else "r" for i, c in enumerate(shown)
            )
        else:
            self._entry = "r" * self._n

    def latch_state(self, time: float) -> str:
        """What the latched intersection shows at ``time``."""
        if self.config.latch is LatchMode.FLASH:
            return "o" * self._n
        start = self.latched_at if self.latched_at is not None else time
        if "y" in self._entry and time - start < self.config.entry_yellow_s - _EPS:
            return self._entry
        return "r" * self._n


def _foe_pairs(row: SignalRightOfWay) -> tuple[_FoePair, ...]:
    n = row.n_links
    used = [i for i in range(n) if not row.is_unused(i)]
    pairs: list[_FoePair] = []
    for i in used:
        for j in used:
            if j <= i:
                continue
            if not row.rows[i] or not row.rows[j]:
                pairs.append(_FoePair(i, j, False, False, True))
                continue
            if row.to_edges and row.to_edges[i] & row.to_edges[j]:
                continue  # a merge onto one road: SUMO keeps them apart by car-following
            meets = [
                (a, b)
                for a in row.rows[i]
                for b in row.rows[j]
                if a.junction == b.junction and row.requests[a.junction].is_foe(a.row, b.row)
            ]
            if not meets:
                continue
            i_yields = all(_gives_way(row.requests[a.junction], a.row, b.row) for a, b in meets)
            j_yields = all(_gives_way(row.requests[a.junction], b.row, a.row) for a, b in meets)
            pairs.append(_FoePair(i, j, i_yields, j_yields, False))
    return tuple(pairs)


def _gives_way(request: JunctionRequest, i: int, j: int) -> bool:
    """Row ``i`` gives way to row ``j``: by ``response``, or by looking out for it where
    ``j`` does not look out for ``i`` (:meth:`JunctionRequest.watches`)."""
    return request.yields(i, j) or request.watches(i, j)


@functools.lru_cache(maxsize=4)
def _right_of_way(net_file: str, mtime_ns: int, size: int) -> Mapping[str, SignalRightOfWay]:
    del mtime_ns, size  # part of the cache key only
    return MappingProxyType(read_right_of_way(Path(net_file)))


class SignalMonitor:
    """The signal monitor of every traffic light of a run: the one owner of conflict monitoring.

    :meth:`start` reads the states shown before the first step, :meth:`step` every step after
    the controller (or SUMO's program) has set them; a latched intersection is driven by the
    monitor from then on (callers ask :meth:`latched` before sending a state).
    """

    def __init__(
        self,
        right_of_way: Mapping[str, SignalRightOfWay],
        tls_ids: Iterable[str],
        config: MonitorConfig | None = None,
    ) -> None:
        self.config = cfg = config if config is not None else MonitorConfig()
        heads: dict[str, SignalHeadMonitor] = {}
        for tls_id in tls_ids:
            if tls_id not in right_of_way:
                raise ConfigError(f"signal monitor: no traffic light {tls_id!r} in the network")
            heads[tls_id] = SignalHeadMonitor(right_of_way[tls_id], cfg)
        self.heads = heads
        self._latched: dict[str, SignalHeadMonitor] = {}
        self.checked = 0  # states checked (changes)
        self.steps = 0
        # the state each signal showed when last read back, by tls id (the crossing watch
        # counts on it too: one read of SUMO per signal and step)
        self.shown: dict[str, str] = {}

    @classmethod
    def for_network(
        cls, net_file: Path, tls_ids: Iterable[str], config: MonitorConfig | None = None
    ) -> SignalMonitor:
        stat = net_file.stat()  # training days re-read the same file: read it once
        return cls(_right_of_way(str(net_file), stat.st_mtime_ns, stat.st_size), tls_ids, config)

    def __getitem__(self, tls_id: str) -> SignalHeadMonitor:
        return self.heads[tls_id]

    def latched(self, tls_id: str) -> bool:
        return tls_id in self._latched

    def start(self, display: SignalDisplay, time: float) -> list[MonitorEvent]:
        """Read the states shown before the first step (no change to check yet, only states)."""
        return self._read(display, time)

    def step(self, display: SignalDisplay, time: float) -> list[MonitorEvent]:
        """Read back and check every traffic light; drive the latched ones. Returns new events."""
        self.steps += 1
        return self._read(display, time)

    def _read(self, display: SignalDisplay, time: float) -> list[MonitorEvent]:
        new: list[MonitorEvent] = []
        latched = self._latched
        states = self.shown
        for tls_id, head in self.heads.items():
            shown = states[tls_id] = display.signal_state(tls_id)
            if tls_id not in latched:
                if shown == head.last_state:
                    continue
                self.checked += 1
                found = head.check(time, shown)
                if not found:
                    continue
                new.extend(found)
                latched[tls_id] = head
            wanted = head.latch_state(time)
            if shown != wanted:
                display.set_signal_state(tls_id, wanted)
        return new

    @property
    def events(self) -> list[MonitorEvent]:
        return [e for head in self.heads.values() for e in head.events]

    def violations_by_kind(self) -> dict[str, int]:
        out: dict[str, int] = {}
        for e in self.events:
            out[e.kind.value] = out.get(e.kind.value, 0) + 1
        return out

    def summary(self) -> dict[str, Any]:
        """``run.json`` → ``monitor``: every latch with the events that caused it."""
        latches = []
        for tls_id, head in self.heads.items():
            if head.latched_at is None:
                continue
            latches.append(
                {
                    "tls_id": tls_id,
                    "time": head.latched_at,
                    "mode": self.config.latch.value,
                    "events": [e.as_dict() for e in head.events],
                }
            )
        return {
            "latches": latches,
            "violations_by_kind": self.violations_by_kind(),
            "latch_mode": self.config.latch.value,
            "unknown_links": {
                tls: list(head.right_of_way.unknown_links)
                for tls, head in self.heads.items()
                if head.right_of_way.unknown_links
            },
            "min_yellow_s": min((h.min_yellow_s for h in self.heads.values()), default=None),
            "steps": self.steps,
            "states_checked": self.checked,
        }

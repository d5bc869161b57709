"""The safety shield between every controller and the signal.

A controller only *proposes* an action; :class:`Shield` decides what is shown, one state
string per simulated step, and guarantees docs/safety.md's invariants by construction:

- I1 only conflict-free greens (the action set is checked; changes never overlap greens);
- I2 every green that ends goes through yellow ``Y = 1 + v/(2·3.05)`` (ITE, clamped 3–6 s);
- I3 all-red ``R = (W + 6.1)/v`` (clamped 1–6 s) when a gaining green conflicts with one
  that just ended;
- I4 min green ≤ green ≤ max green (max green forces the next action of the default
  sequence when demand waits elsewhere, never while pedestrians are being protected); a
  pedestrian request that has waited ``max_ped_wait_s`` is served first: the shield
  changes, over legal successors, toward a green serving its crosswalk (or re-opens its
  WALK in the green being shown), whatever the controller proposes;
- I5/I6 WALK ≥ 7 s, then clearance = length / 1.07 m/s; the green serving a crosswalk does
  not end before its clearance is over and nobody is on it (hold capped, caps counted);
  a person waiting at a red crosswalk is a request: the next WALK for it gives ≥ 13 s of
  WALK + clearance (the paper's section IV-E.2);
- I7 only legal successors (the action set's transition table, the paper's IV-E.1), an
  illegal proposal is either re-picked or kept-and-penalised (the paper's two options);
- I8 no dark states. The shield checks its own output (:class:`ShieldCheck`, counted in its
  audit); I9, latching an intersection on a violation, belongs to the independent signal
  monitor (:mod:`crosslight.control.signal_monitor`), which tells the shield through
  :meth:`Shield.latch` and drives the signal from then on.

The parts live in their own modules: timing rules and change intervals in
:mod:`~crosslight.control.timing`, the self-check in :mod:`~crosslight.control.shield_check`,
the audit in :mod:`~crosslight.control.audit`; this module is the state machine.

Pedestrian phases rest in DON'T WALK: a served crosswalk shows WALK at the start of each
green (``ped_recall``; or only on request), then clearance, then red until the next green
serving it, or until a new request re-opens it while the green continues (``ped_recycle``).
So a green with pedestrians lasts at least WALK + clearance, and the shield never has to
cut a WALK short when a controller asks to switch.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict, dataclass
from typing import ClassVar

from crosslight.control.actions import ActionSet
from crosslight.control.audit import OverrideReason, ShieldAudit
from crosslight.control.base import SignalStatus, Stage
from crosslight.control.shield_check import ShieldCheck, Violation, ViolationKind
from crosslight.control.timing import (
    EPS,
    ChangeInterval,
    ShieldConfig,
    SignalTiming,
    TimingProfile,
    change_interval,
    intersection_width_m,
    parse_timing,
    program_change_intervals,
    signal_timing,
)
from crosslight.errors import ConfigError
from crosslight.model.snapshot import IntersectionSnapshot
from crosslight.model.topology import Intersection
from crosslight.model.traffic_engineering import ite_all_red_s, ite_yellow_s

# The shield's former parts, importable from here as before (timing, audit, self-check).
__all__ = [
    "OverrideReason",
    "Shield",
    "ShieldAudit",
    "ShieldCheck",
    "ShieldConfig",
    "SignalTiming",
    "TimingProfile",
    "Violation",
    "ViolationKind",
    "intersection_width_m",
    "ite_all_red_s",
    "ite_yellow_s",
    "parse_timing",
    "program_change_intervals",
    "signal_timing",
]

_OFF, _WALK, _CLEAR, _REST = 0, 1, 2, 3  # a crosswalk's pedestrian interval


@dataclass(frozen=True, slots=True)
class _Pair:
    change: ChangeInterval
    lose_service: tuple[int, ...]  # crosswalks served by a, not by b
    guard_always: tuple[int, ...]  # occupied -> hold (a gain of priority across it, or lost WALK)
    guard_unless_walk: tuple[int, ...]  # occupied -> hold unless it is in WALK (permissive gains)
    walk_needs_all_red: tuple[int, ...]  # crosswalks of b conflicting with a link that ends


class Shield:
    """The safety shield of one intersection (see the module docstring)."""

    # step()'s short way for a green running on at an intersection without crosswalks (False:
    # always the whole step, for the test that compares the two)
    short_quiet_steps: ClassVar[bool] = True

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
        self.self_check = ShieldCheck(inter, cfg, self.timing)
        n_a, n_cw = len(action_set), len(inter.crosswalks)
        self._n_a, self._n_cw = n_a, n_cw
        # without crosswalks a green that runs on changes nothing but the time: step() then
        # takes a short way (a test compares it with the whole step)
        self.quiet_steps = n_cw == 0 and self.short_quiet_steps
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
        self._toward = self._paths_to_service()
        self._max_wait = cfg.max_ped_wait_s - EPS if cfg.max_ped_wait_s is not None else None
        self._startup_all_red = cfg.steps(max([1.0, *self.timing.all_red_s]))
        self._min_green = cfg.min_green_s - EPS
        self._max_green = cfg.max_green_s - EPS
        self._audit = ShieldAudit(inter.id, action_set.name)
        self.reset(initial_action)

    def _pair(self, before: str, after: str, a: int | None, b: int) -> _Pair:
        inter = self.intersection
        change = change_interval(
            inter, before, self.action_set.actions[b].green, self.timing, self.config
        )
        served_a = set(self._served[a]) if a is not None else set()
        served_b = set(self._served[b])
        lose = tuple(sorted(served_a - served_b))
        guard_always, guard_walk = set(lose), set()
        for cw, crossers in zip(inter.crosswalks, inter.crossing_vehicle_links, strict=True):
            for j in crossers:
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

    def _paths_to_service(self) -> tuple[tuple[int | None, ...], ...]:
        """Per action a and crosswalk c: the legal successor of a on a shortest way (in legal
        changes) to a green serving c, the default sequence's order breaking ties; None
        where a serves c or no way leads there."""
        n_a = self._n_a
        toward: list[tuple[int | None, ...]] = []
        for a in range(n_a):
            first_hop: dict[int, int] = {}  # action reached -> the successor of a leading there
            frontier = [a]
            seen = {a}
            while frontier:
                nxt: list[int] = []
                for x in frontier:
                    for k in range(1, n_a):
                        b = (x + k) % n_a
                        if b in seen or not self._allowed[x][b]:
                            continue
                        seen.add(b)
                        first_hop[b] = b if x == a else first_hop[x]
                        nxt.append(b)
                frontier = nxt
            row: list[int | None] = []
            for c in range(self._n_cw):
                hop = None
                if c not in self._served[a]:
                    # the nearest action serving c: BFS order is insertion order of first_hop
                    for b, first in first_hop.items():
                        if c in self._served[b]:
                            hop = first
                            break
                row.append(hop)
            toward.append(tuple(row))
        return tuple(toward)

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
        self._request_since = [0.0] * n_cw  # when each standing request was made
        self._occ: Sequence[int] = (0,) * n_cw
        self._last_time: float | None = None
        self.last_proposal_illegal = False
        self.last_override: OverrideReason | None = None
        self._latched_at: float | None = None

    def latch(self, time: float) -> None:
        """The signal monitor latched this intersection: propose nothing more until reset."""
        if self._latched_at is None:
            self._latched_at = time

    @property
    def latched(self) -> bool:
        return self._latched_at is not None

    @property
    def start_state(self) -> str:
        """The state to show before the first step (the start-up all-red)."""
        return "r" * self.intersection.n_links

    @property
    def audit(self) -> ShieldAudit:
        a = self._audit
        return ShieldAudit(
            **{
                **asdict(a),
                "violations": dict(self.self_check.counts),
                "latched": self._latched_at is not None,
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
        if self._latched_at is not None:
            return -1
        return self.status_action

    @property
    def status_action(self) -> int:
        """``status(...).action``, without the rest of the status (latched: the action
        shown before, where :attr:`action` records -1)."""
        if self._latched_at is not None or self._stage is Stage.GREEN:
            return self._current
        return self._target

    def status_before_step(self, time: float, snapshot: IntersectionSnapshot) -> SignalStatus:
        """:meth:`status` at ``time``, which must come before the step at ``time``."""
        if self._stepped_at(time):
            raise RuntimeError(
                f"{self.intersection.id}: the status of {time} read after the shield stepped"
            )
        return self.status(time, snapshot)

    def status(self, time: float, snapshot: IntersectionSnapshot | None = None) -> SignalStatus:
        """What a controller may know before proposing at ``time``."""
        if self._latched_at is not None:
            return SignalStatus(self._current, Stage.FALLBACK, 0.0, False, ())
        if self._stage is not Stage.GREEN:
            return SignalStatus(self._target, self._stage, 0.0, False, (self._target,))
        a = self._current
        elapsed = time - self._green_start
        may = elapsed >= self._min_green and self._free_to_leave(
            a, time, self._occupancy(snapshot) if snapshot is not None else self._occ
        )  # the crossings' occupancy read only once min green is over
        return SignalStatus(a, Stage.GREEN, elapsed, may, self._successors[a])

    def step(self, time: float, proposal: int | None, snapshot: IntersectionSnapshot) -> str:
        """Take a proposal (``None``: no new wish) and return the state to show from ``time``."""
        if self._stepped_at(time):
            raise ValueError(f"{self.intersection.id}: time {time} after {self._last_time}")
        if proposal is None and self.quiet_steps and self._nothing_due(time):
            # Nothing asked at an intersection without crosswalks (quiet_steps), and no timer
            # ends: what the whole step below does then, without its checks that find nothing
            # (no request, no change, the state already checked)
            self._last_time = time
            self.last_proposal_illegal = False
            self.last_override = None
            return self._shown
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
                    if not self._request[c]:
                        self._request_since[c] = time
                    self._request[c] = True  # waiting at a red crosswalk (IV-E.2)
        if self._latched_at is not None:  # the signal monitor drives the signal now
            self._audit.fallback_steps += 1
            if proposal is not None:
                self._count(proposal_made=True, reason=OverrideReason.FALLBACK)
            return "r" * self.intersection.n_links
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
        self.self_check.check(time, state, occ)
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
        overdue_hop = self._toward_overdue(a, t)
        if overdue_hop is not None and self._pending != overdue_hop:
            if proposal is not None and proposal != overdue_hop and reason is None:
                reason = OverrideReason.PED_MAX_WAIT
            self._pending = overdue_hop
        elif (
            self._pending is None and elapsed >= self._max_green and self._demand_elsewhere(a, snap)
        ):
            self._pending = self._default_next(a, snap)
            forced = True
            if proposal is not None and reason is None:
                reason = OverrideReason.MAX_GREEN
        if self._pending is not None:
            blocker = self._gate(a, self._pending, t)
            if blocker is None:
                if forced:
                    self._audit.forced_by_max_green += 1
                elif overdue_hop is not None:
                    self._audit.forced_by_ped_wait += 1
                self._startchange_interval(t, a, self._pending)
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
            if phase == _WALK and t - self._cw_start[c] >= self._cw_walk[c] - EPS:
                self._cw_phase[c] = _CLEAR
                self._cw_start[c] = t
                dirty = True
            elif phase == _CLEAR and t - self._cw_start[c] >= self._clearance[c] - EPS:
                self._cw_phase[c] = _REST
        return dirty

    def _toward_overdue(self, a: int, t: float) -> int | None:
        """The change to make for the request that has waited longest, once it has waited
        ``max_ped_wait_s`` (I4): the pending change when it serves that crosswalk (the
        controller's own), else the legal successor on the way to a green serving it. None:
        no request is overdue, or every overdue one is served by ``a`` or out of reach."""
        if self._max_wait is None:
            return None
        toward, since = self._toward[a], self._request_since
        oldest: int | None = None
        for c in range(self._n_cw):
            reachable = toward[c] is not None and self._overdue(c, t)
            if reachable and (oldest is None or since[c] < since[oldest]):
                oldest = c
        if oldest is None:
            return None
        pending = self._pending
        if pending is not None and oldest in self._served[pending]:
            return pending
        return toward[oldest]

    def _overdue(self, c: int, t: float) -> bool:
        max_wait = self._max_wait
        return max_wait is not None and self._request[c] and t - self._request_since[c] >= max_wait

    def _recycle(self, t: float, a: int, elapsed: float) -> bool:
        # an ordinary recycle: no change pending and below max green; an overdue request
        # re-opens its WALK in any case (I4)
        ordinary = self.config.ped_recycle and self._pending is None and elapsed < self._max_green
        dirty = False
        for c in self._served[a]:
            if (
                self._cw_phase[c] == _REST
                and self._request[c]
                and (ordinary or self._overdue(c, t))
            ):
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
        if self._hold_s >= self.config.max_ped_hold_s - EPS:
            self._capped = True  # a stuck person cannot hold the signal forever
            self._audit.ped_hold_caps += 1
            return None
        self._hold_s += self.config.step_length_s
        return OverrideReason.PED_OCCUPIED  # I6

    def _free_to_leave(self, a: int, t: float, occ: Sequence[int]) -> bool:
        for c in self._served[a]:
            phase, start = self._cw_phase[c], self._cw_start[c]
            if phase == _WALK and t - start >= self._cw_walk[c] - EPS:
                phase, start = _CLEAR, start + self._cw_walk[c]
            if phase == _CLEAR and t - start < self._clearance[c] - EPS:
                return False
            if phase == _WALK and c in self._lose_any[a]:
                return False
        if self._capped:
            return True
        guard, guard_walk = self._guard_any[a], self._guard_walk_any[a]
        if guard and any(occ[c] for c in guard):
            return False
        return not guard_walk or not any(occ[c] and self._cw_phase[c] != _WALK for c in guard_walk)

    # ------------------------------------------------------------------ changes
    def _startchange_interval(self, t: float, a: int, b: int) -> None:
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

    def _nothing_due(self, time: float) -> bool:
        """Whether a step at ``time`` without a proposal and without crosswalks (no request
        can come) has nothing to do: the signal not latched, the state shown already
        checked, and a green below max green with nothing pending, or a yellow or all-red
        whose time is not over (as :meth:`_change_step` reads it)."""
        if self._latched_at is not None or self._shown != self.self_check.last_state:
            return False
        if self._stage is Stage.GREEN:
            return self._pending is None and time - self._green_start < self._max_green
        return self._started and self._change_running(time)

    def _stepped_at(self, time: float) -> bool:
        """The shield has already stepped at ``time`` (or later)."""
        return self._last_time is not None and time <= self._last_time + EPS

    def _change_running(self, t: float) -> bool:
        """The yellow or all-red being shown has time left at ``t``."""
        duration = self._yellow_dur if self._stage is Stage.YELLOW else self._all_red_dur
        return t - self._change_start < duration - EPS

    def _enter_all_red(self, t: float) -> None:
        self._stage = Stage.ALL_RED
        self._change_start = t
        self._shown = self._all_red_state

    def _change_step(self, t: float) -> None:
        if self._change_running(t):
            return
        if self._stage is Stage.YELLOW and self._all_red_dur > 0:
            self._enter_all_red(t)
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
                self._enter_all_red(t)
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

"""``actuated-4/6/8``: the paper's sensor-based "dynamic control" baselines (section V).

As the paper describes them: detectors see vehicles; with no pedestrian pushing the button,
a green may end when no vehicle waits or approaches in the green direction, and the signal
turns green for a direction where at least one vehicle waits; when every direction waits the
phases follow the default sequence (the action set's state diagram, ``docs/transitions.md``).

- **Detection.** A green *direction* is active while a vehicle halts on the stop-line lane of
  one of its green movements, or any vehicle (moving or not) is on the detector lanes of an
  approach whose movements are all green (the snapshot's per-approach count; a partly green
  approach, e.g. a protected-left phase, only counts its own stop-line lanes).
- **Gap-out.** After ``min_green_s`` the green ends once the movements the change would stop
  have been inactive for ``gap_s`` and some other direction has demand; it ends at
  ``max_green_s`` (max-out) if demand elsewhere keeps waiting. With no demand elsewhere the
  green rests. The movements a change *stops* are those green now that the next green does
  not serve as well (a protected green turning permissive, or any green turning red): going
  from ``N-left+through`` to ``NS-through`` stops only the protected north left, since the
  north through runs on. So a green with a protected turn ends when that turn's queue has
  cleared, as a dual-ring controller's left-turn phase gaps out on its own detector, not
  when the whole approach is empty (which, under steady through traffic, held such a phase
  as long as the full through phases and starved the opposing through: 6 and 8 actions
  then waited twice as long as 4). Measured before and after, one 1,800 s run each:
  docs/results.md, "Actuated control: what a change stops".
- **Next green.** The first legal successor in cyclic order that serves waiting demand, else
  the first legal successor: with demand everywhere that *is* the default sequence. The
  gap-out is judged on what the change to that green would stop. (Judging each successor
  and taking the first that had gapped out jumped to whichever phase overlapped most with
  the current one: on ``resco:ingolstadt7``'s program phases vehicles waited 17 % longer.)
- **Push buttons.** A person standing at a crosswalk that does not show WALK presses its
  button (a latched request, the paper's "pedestrians need to manually press a button"; the
  queue behind the button is not counted). The request is demand for the actions serving
  that crosswalk, and the shield (``ped_recall=False``, ``ped_recycle=False``) shows WALK
  only at the start of a green that follows a request: the request is served in a following
  cycle, with the paper's ≥ 13 s of WALK + clearance (IV-E.2).

A vehicle waiting on a stop-line lane is seen by the lane's halting count; when an approach's
stop-line lanes show nothing but its detector lanes hold halting vehicles (a very short last
lane piece, docs/benchmarks.md), the approach's queue is demand for all of its movements.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

from crosslight.control.actions import ActionSet
from crosslight.control.base import Observation, Stage
from crosslight.errors import ConfigError
from crosslight.model.snapshot import IntersectionSnapshot
from crosslight.model.topology import Intersection, NetworkModel


@dataclass(frozen=True)
class ActuatedSettings:
    """Timing of the sensor-based controller; FHWA Signal Timing Manual ranges."""

    min_green_s: float = 5.0
    gap_s: float = 3.0  # passage time / unit extension
    max_green_s: float = 45.0

    def __post_init__(self) -> None:
        if self.min_green_s < 1 or self.gap_s < 0 or self.max_green_s < self.min_green_s:
            raise ConfigError("actuated: need min_green_s >= 1, gap_s >= 0, max >= min green")


@dataclass(frozen=True)
class MovementIndex:
    """Per action of one intersection: which links, approaches and crosswalks it serves."""

    green_links: tuple[tuple[int, ...], ...]  # vehicle links 'G' or 'g'
    full_approaches: tuple[tuple[int, ...], ...]  # approaches with every vehicle link green
    crosswalks: tuple[tuple[int, ...], ...]  # crosswalks with WALK ('G' on all their links)
    approach_links: tuple[tuple[int, ...], ...]  # per approach, its vehicle links
    # per (action a, action b): the green links of a that b stops (not 'G' in b, nor 'g' in
    # both), and the full approaches of a all of whose links b stops (module docstring)
    stopped_links: tuple[tuple[tuple[int, ...], ...], ...] = ()
    stopped_approaches: tuple[tuple[tuple[int, ...], ...], ...] = ()

    @classmethod
    def build(cls, intersection: Intersection, action_set: ActionSet) -> MovementIndex:
        inter = intersection
        approach_links = tuple(
            tuple(k.index for k in inter.links if k.approach == ap.index) for ap in inter.approaches
        )
        green, full, walks = [], [], []
        for action in action_set.actions:
            g = action.green
            green.append(
                tuple(k.index for k in inter.links if not k.is_pedestrian and g[k.index] in "Gg")
            )
            full.append(
                tuple(
                    ap
                    for ap, links in enumerate(approach_links)
                    if links and all(g[i] in "Gg" for i in links)
                )
            )
            walks.append(
                tuple(c.index for c in inter.crosswalks if all(g[p] == "G" for p in c.links))
            )
        states = [action.green for action in action_set.actions]
        stopped = tuple(
            tuple(
                tuple(i for i in green[a] if not _still_served(states[a][i], states[b][i]))
                for b in range(len(states))
            )
            for a in range(len(states))
        )
        stopped_approaches = tuple(
            tuple(
                tuple(ap for ap in full[a] if set(approach_links[ap]) <= set(stopped[a][b]))
                for b in range(len(states))
            )
            for a in range(len(states))
        )
        return cls(tuple(green), tuple(full), tuple(walks), approach_links, stopped,
                   stopped_approaches)  # fmt: skip


def _still_served(now: str, then: str) -> bool:
    """A link green now (``now`` 'G' or 'g') that the next green serves as well: priority
    there, or permissive in both."""
    return then == "G" or (now == "g" and then == "g")


def waiting_links(intersection: Intersection, snapshot: IntersectionSnapshot) -> list[bool]:
    """Per link: a vehicle waits for it (module docstring: stop-line lane, else approach)."""
    n = intersection.n_links
    by_link = snapshot.veh_queue_by_link if len(snapshot.veh_queue_by_link) == n else (0,) * n
    waiting = [q > 0 for q in by_link]
    queues = snapshot.veh_queue
    for ap in intersection.approaches:
        links = [k.index for k in intersection.links if k.approach == ap.index]
        if ap.index < len(queues) and queues[ap.index] > 0 and not any(waiting[i] for i in links):
            for i in links:
                waiting[i] = True
    return waiting


def _note_activity(
    sig: _Signal, action: int, snapshot: IntersectionSnapshot, waiting: list[bool], time: float
) -> None:
    """Record when each green movement was last active: a vehicle waits on the link, or is on
    an approach that is all green (its detector lanes, moving or not)."""
    index = sig.index
    for i in index.green_links[action]:
        if waiting[i]:
            sig.link_active[i] = time
    present = snapshot.veh_approaching
    for ap in index.full_approaches[action]:
        if ap < len(present) and present[ap] > 0:
            sig.approach_active[ap] = time


def _last_active_before(sig: _Signal, a: int, b: int) -> float:
    """When a movement that a change from green ``a`` to ``b`` would stop was last active
    (the start of the green if none has been)."""
    index = sig.index
    since = sig.green_since
    links, active = index.stopped_links[a][b], sig.link_active
    times = [active[i] for i in links if i in active]
    approaches, present = index.stopped_approaches[a][b], sig.approach_active
    times.extend(present[ap] for ap in approaches if ap in present)
    return max(times, default=since)


@dataclass
class _Signal:
    index: MovementIndex
    action_set: ActionSet
    requests: set[int] = field(default_factory=set)  # crosswalks whose button was pressed
    green_action: int = -1
    green_since: float = 0.0
    link_active: dict[int, float] = field(default_factory=dict)  # this green's, per link
    approach_active: dict[int, float] = field(default_factory=dict)  # ... per full approach


class Actuated:
    """Sensor-based dynamic control with push-button pedestrians (module docstring)."""

    drives_signals = True

    def __init__(self, n_actions: int, settings: ActuatedSettings | None = None) -> None:
        self.n_actions = n_actions
        self.name = f"actuated-{n_actions}"
        self.settings = settings or ActuatedSettings()
        # push buttons: WALK only after a request, and only at the start of a green
        self.shield_options: dict[str, object] = {
            "ped_recall": False,
            "ped_recycle": False,
            "min_green_s": self.settings.min_green_s,
        }
        self._signals: dict[str, _Signal] = {}
        self._network: NetworkModel | None = None

    def reset(self, network: NetworkModel, action_sets: Mapping[str, ActionSet], seed: int) -> None:
        del seed  # nothing random
        self._network = network
        self._signals = {
            tls: _Signal(MovementIndex.build(network[tls], aset), aset)
            for tls, aset in action_sets.items()
        }

    def decide(self, time: float, observations: Mapping[str, Observation]) -> Mapping[str, int]:
        proposals: dict[str, int] = {}
        if self._network is None:
            return proposals
        for tls, obs in observations.items():
            sig = self._signals.get(tls)
            if sig is None:
                continue
            choice = self._decide_one(self._network[tls], sig, time, obs)
            if choice is not None:
                proposals[tls] = choice
        return proposals

    def _decide_one(
        self, inter: Intersection, sig: _Signal, time: float, obs: Observation
    ) -> int | None:
        snap, signal = obs.snapshot, obs.signal
        self._press_buttons(inter, sig, snap)
        if signal.stage is not Stage.GREEN:
            return None
        a = signal.action
        if a != sig.green_action or signal.green_elapsed_s < 1e-6:
            sig.green_action = a
            sig.green_since = time - signal.green_elapsed_s
            sig.link_active.clear()
            sig.approach_active.clear()
        waiting = waiting_links(inter, snap)
        _note_activity(sig, a, snap, waiting, time)
        if not signal.may_switch:
            return None
        s = self.settings
        elapsed = signal.green_elapsed_s
        maxed = elapsed >= s.max_green_s - 1e-6
        if elapsed < s.min_green_s - 1e-6 and not maxed:
            return None
        demand = self._demand(sig, a, waiting)
        # a button pressed at a crosswalk of this green waits for its next start: elsewhere too
        own_request = any(c in sig.requests for c in sig.index.crosswalks[a])
        if not own_request and not any(demand[b] for b in range(len(demand)) if b != a):
            return None  # nobody waits elsewhere: the green rests
        order = [
            (a + k) % len(demand)
            for k in range(1, len(demand))
            if (a + k) % len(demand) in signal.legal_next
        ]
        if not order:
            return None
        b = next((b for b in order if demand[b]), order[0])
        if maxed or time - _last_active_before(sig, a, b) >= s.gap_s - 1e-6:
            return b
        return None

    def _press_buttons(self, inter: Intersection, sig: _Signal, snap: IntersectionSnapshot) -> None:
        state = snap.signal_state
        for cw in inter.crosswalks:
            walk = len(state) == inter.n_links and all(state[p] == "G" for p in cw.links)
            if walk:
                sig.requests.discard(cw.index)  # served: the button resets
            elif cw.index < len(snap.ped_waiting) and sum(snap.ped_waiting[cw.index]) > 0:
                sig.requests.add(cw.index)

    def _demand(self, sig: _Signal, a: int, waiting: list[bool]) -> list[bool]:
        """Per action: vehicles wait on its movements that are red now, or its button rang."""
        index = sig.index
        current = set(index.green_links[a])
        result = []
        for b in range(len(sig.action_set)):
            vehicles = any(waiting[i] for i in index.green_links[b] if i not in current)
            result.append(vehicles or any(c in sig.requests for c in index.crosswalks[b]))
        return result

    def end_day(self) -> None:
        return None

"""``actuated-4/6/8``: the paper's sensor-based "dynamic control" baselines (section V).

As the paper describes them: detectors see vehicles; with no pedestrian pushing the button,
a green may end when no vehicle waits or approaches in the green direction, and the signal
turns green for a direction where at least one vehicle waits; when every direction waits the
phases follow the default sequence (the action set's state diagram, ``docs/transitions.md``).

- **Detection.** A green *direction* is active while a vehicle halts on the stop-line lane of
  one of its green movements, or any vehicle (moving or not) is on the detector lanes of an
  approach whose movements are all green (the snapshot's per-approach count; a partly green
  approach, e.g. a protected-left phase, only counts its own stop-line lanes).
- **Gap-out.** After ``min_green_s`` the green ends once its direction has been inactive for
  ``gap_s`` and some other direction has demand; it ends at ``max_green_s`` (max-out) if
  demand elsewhere keeps waiting. With no demand elsewhere the green rests.
- **Next green.** The first legal successor in cyclic order that serves waiting demand, else
  the first legal successor: with demand everywhere that *is* the default sequence.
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
        return cls(tuple(green), tuple(full), tuple(walks), approach_links)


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


def green_direction_active(
    index: MovementIndex, action: int, snapshot: IntersectionSnapshot, waiting: list[bool]
) -> bool:
    """A vehicle waits on a green movement or is on an approach that is all green."""
    if any(waiting[i] for i in index.green_links[action]):
        return True
    present = snapshot.veh_approaching
    return any(ap < len(present) and present[ap] > 0 for ap in index.full_approaches[action])


@dataclass
class _Signal:
    index: MovementIndex
    action_set: ActionSet
    requests: set[int] = field(default_factory=set)  # crosswalks whose button was pressed
    green_action: int = -1
    green_since: float = 0.0
    last_active: float = 0.0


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
            sig.last_active = sig.green_since
        waiting = waiting_links(inter, snap)
        if green_direction_active(sig.index, a, snap, waiting):
            sig.last_active = time
        if not signal.may_switch:
            return None
        s = self.settings
        elapsed = signal.green_elapsed_s
        gapped = elapsed >= s.min_green_s - 1e-6 and time - sig.last_active >= s.gap_s - 1e-6
        maxed = elapsed >= s.max_green_s - 1e-6
        if not (gapped or maxed):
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
        return next((b for b in order if demand[b]), order[0])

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

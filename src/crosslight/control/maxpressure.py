"""``max-pressure``: Varaiya's max-pressure control (P. Varaiya, "Max pressure control of a
network of signalized intersections", Transportation Research Part C 36, 2013).

At each decision the legal action with the largest pressure is chosen; the pressure of an
action is the sum over its green movements of (upstream queue - downstream queue), eq. (4)
of the paper with unit saturation flows and, lacking turning ratios, equal shares:

- **upstream**: per incoming stop-line lane, its halting vehicles plus an equal share of the
  approach's queue upstream of the stop-line lanes (the snapshot's approach queue counts the
  detector lanes back to 200 m; docs/benchmarks.md: counting only the last lane piece starves
  approaches on joined clusters). Each lane counts once per action, however many of its
  links are green, since a lane discharges at one saturation flow.
- **downstream**: the mean halting count of the outgoing lanes its green links lead to.
- A lane whose green links are all permissive ('g': yielding lefts, rights yielding to the
  parallel WALK) counts with weight ``PERMISSIVE_WEIGHT``: it discharges only in gaps.

A green lasts at least ``min_phase_s`` (and the shield's minimum and pedestrian intervals);
ties keep the current green, then follow cyclic order. Pedestrians are not in the pressure:
the shield shows WALK with every green serving a crosswalk (``ped_recall``) and its maximum
green serves a crosswalk or movement with nobody else choosing it (I4).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

from crosslight.control.actions import Action, ActionSet
from crosslight.control.base import Observation, Stage
from crosslight.errors import ConfigError
from crosslight.model.snapshot import IntersectionSnapshot
from crosslight.model.topology import Intersection, NetworkModel

PERMISSIVE_WEIGHT = 0.5


def lane_upstream_queues(
    intersection: Intersection, snapshot: IntersectionSnapshot
) -> dict[str, float]:
    """Per incoming stop-line lane: its halting count plus its share of the approach queue
    standing upstream of the stop-line lanes."""
    inter = intersection
    n = inter.n_links
    by_link = snapshot.veh_queue_by_link if len(snapshot.veh_queue_by_link) == n else (0,) * n
    queues = snapshot.veh_queue
    result: dict[str, float] = {}
    for ap in inter.approaches:
        lanes: dict[str, float] = {}
        for link in inter.links:
            if link.approach == ap.index and link.turn is not None:
                lanes[link.from_lane] = float(by_link[link.index])
        if not lanes:
            continue
        total = float(queues[ap.index]) if ap.index < len(queues) else 0.0
        upstream = max(0.0, total - sum(lanes.values())) / len(lanes)
        for lane, q in lanes.items():
            result[lane] = q + upstream
    return result


def pressure(intersection: Intersection, snapshot: IntersectionSnapshot, action: Action) -> float:
    """Pressure of ``action`` on this snapshot (module docstring)."""
    inter = intersection
    green = action.green
    upstream = lane_upstream_queues(inter, snapshot)
    down_index = {lane: k for k, lane in enumerate(inter.outgoing_lanes)}
    downstream = snapshot.downstream_queue
    lanes: dict[str, list[int]] = {}
    for link in inter.links:
        if link.turn is not None and green[link.index] in "Gg":
            lanes.setdefault(link.from_lane, []).append(link.index)
    total = 0.0
    for lane, links in lanes.items():
        downs = []
        for i in links:
            k = down_index.get(inter.links[i].to_lane)
            downs.append(float(downstream[k]) if k is not None and k < len(downstream) else 0.0)
        weight = 1.0 if any(green[i] == "G" for i in links) else PERMISSIVE_WEIGHT
        total += weight * (upstream.get(lane, 0.0) - sum(downs) / len(downs))
    return total


@dataclass(frozen=True)
class MaxPressureSettings:
    min_phase_s: float = 10.0

    def __post_init__(self) -> None:
        if self.min_phase_s < 1:
            raise ConfigError("max-pressure: min_phase_s must be at least 1 s")


class MaxPressure:
    """Max-pressure over the legal successors, each green at least ``min_phase_s``."""

    name = "max-pressure"
    drives_signals = True

    def __init__(self, settings: MaxPressureSettings | None = None, n_actions: int | None = None):
        self.settings = settings or MaxPressureSettings()
        self.n_actions = n_actions  # None: the run's --actions
        self.shield_options: dict[str, object] = {}
        self._network: NetworkModel | None = None
        self._action_sets: dict[str, ActionSet] = {}

    def reset(self, network: NetworkModel, action_sets: Mapping[str, ActionSet], seed: int) -> None:
        del seed
        self._network = network
        self._action_sets = dict(action_sets)

    def decide(self, time: float, observations: Mapping[str, Observation]) -> Mapping[str, int]:
        del time
        proposals: dict[str, int] = {}
        if self._network is None:
            return proposals
        for tls, obs in observations.items():
            aset = self._action_sets.get(tls)
            signal = obs.signal
            if (
                aset is None
                or signal.stage is not Stage.GREEN
                or not signal.may_switch
                or signal.green_elapsed_s < self.settings.min_phase_s - 1e-6
            ):
                continue
            inter = self._network[tls]
            a, n = signal.action, len(aset)
            candidates = sorted(signal.legal_next, key=lambda b: (b - a) % n)  # current first
            best, best_p = a, -float("inf")
            for b in candidates:
                p = pressure(inter, obs.snapshot, aset.actions[b])
                if p > best_p + 1e-9:
                    best, best_p = b, p
            if best != a:
                proposals[tls] = best
        return proposals

    def end_day(self) -> None:
        return None

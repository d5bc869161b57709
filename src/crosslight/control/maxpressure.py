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

Decisions follow the literature's loop (Varaiya 2013; the fixed-interval form used by RESCO
and sumo-rl): a green runs at least ``min_green_s``, then every ``decision_interval_s`` the
legal phase with the largest pressure is chosen, keeping the current one on a tie (ties
between others follow cyclic order). Varaiya's controller may pick any phase; the shield's
phases follow a ring order, so the phase with demand may be two changes away. A green that
serves nobody (no vehicle on or feeding a lane it greens, nobody at a crosswalk it shows
WALK on) while somebody waits elsewhere therefore gives way at its decision to the best of
its successors, as an actuated controller's green gaps out with a call on another phase;
otherwise a lone vehicle behind an empty dual-left phase would wait for its maximum green.
The shield's own minimum and pedestrian intervals still apply. Action sets are lane-aware
(:mod:`crosslight.control.actions`), so every lane a phase greens can discharge: a protected
left over a lane shared with the through, which would count the lane's whole queue and move
nothing, is not offered. Pedestrians are not in the pressure: the shield shows WALK with
every green serving a crosswalk (``ped_recall``) and its maximum green serves a crosswalk or
movement with nobody else choosing it (I4).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Literal

from crosslight.control.actions import Action, ActionSet
from crosslight.control.base import Observation, Stage
from crosslight.errors import ConfigError
from crosslight.model.snapshot import IntersectionSnapshot
from crosslight.model.topology import Intersection, NetworkModel

PERMISSIVE_WEIGHT = 0.5


Count = Literal["halting", "present"]
Upstream = Literal["lanes", "share", "none"]


def lane_upstream_queues(
    intersection: Intersection,
    snapshot: IntersectionSnapshot,
    count: Count = "halting",
    upstream: Upstream = "share",
) -> dict[str, float]:
    """Per incoming stop-line lane: its vehicles (halting ones, or all present) plus those
    upstream of it: ``lanes`` the vehicles on the lanes feeding it back to the detection range
    (present vehicles only), ``share`` an equal share of the approach's vehicles upstream of
    its stop-line lanes, ``none`` nothing."""
    inter = intersection
    n = inter.n_links
    feeding = snapshot.veh_upstream_by_link
    if upstream == "lanes" and count == "present" and len(feeding) == n:
        present = snapshot.veh_present_by_link
        return {
            lane: float(present[k] + feeding[k])
            for lane, k in inter.vehicle_links
            if k < len(present)
        }
    if count == "present":
        by_link, queues = snapshot.veh_present_by_link, snapshot.veh_approaching
    else:
        by_link, queues = snapshot.veh_queue_by_link, snapshot.veh_queue
    if len(by_link) != n:
        by_link = (0,) * n
    result: dict[str, float] = {}
    shared = upstream != "none"
    for ap_index, lanes in inter.stop_lanes:  # precomputed: this runs every step
        loads = stop_lane_loads(by_link, queues, ap_index, lanes, shared)
        for (lane, _), load in zip(lanes, loads, strict=True):
            result[lane] = load
    return result


def stop_lane_loads(
    by_link: Sequence[int],
    approach_counts: Sequence[int],
    ap_index: int,
    lanes: Sequence[tuple[str, int]],
    shared: bool = True,
) -> list[float]:
    """Per stop-line lane of one approach (``lanes``: (lane, one link leaving it), as
    ``Intersection.stop_lanes``): the link's count plus, when ``shared``, an equal share of the
    approach's count upstream of its stop-line lanes."""
    values = [float(by_link[k]) for _, k in lanes]
    total = float(approach_counts[ap_index]) if ap_index < len(approach_counts) else 0.0
    share = max(0.0, total - sum(values)) / len(lanes) if shared else 0.0
    return [q + share for q in values]


def pressure(
    intersection: Intersection,
    snapshot: IntersectionSnapshot,
    action: Action,
    count: Count = "halting",
    permissive_weight: float = PERMISSIVE_WEIGHT,
    upstream_share: Upstream = "share",
    per_movement: bool = False,
    *,
    upstream: Mapping[str, float] | None = None,
    downstream_present: Sequence[int] | None = None,
) -> float:
    """Pressure of ``action`` on this snapshot (module docstring). ``per_movement``: sum over
    green movements (Varaiya's (l, m) pairs, a lane counted once per green movement)
    instead of once per lane. ``upstream``: :func:`lane_upstream_queues` of this snapshot
    with ``count`` and ``upstream_share``, when the caller ranks several actions on it.
    ``downstream_present``: the vehicles on each outgoing lane to count instead of the
    snapshot's (e.g. as the neighbours report them)."""
    inter = intersection
    if upstream is None:
        upstream = lane_upstream_queues(inter, snapshot, count, upstream_share)
    if count == "present":
        downstream = (
            snapshot.downstream_present if downstream_present is None else downstream_present
        )
    else:
        downstream = snapshot.downstream_queue
    n_down = len(downstream)
    total = 0.0
    for lane, down_at, priority in inter.movements(action.green).lanes:
        downs = [float(downstream[k]) if k is not None and k < n_down else 0.0 for k in down_at]
        weight = 1.0 if priority else permissive_weight
        if per_movement:
            total += weight * sum(upstream.get(lane, 0.0) - d for d in downs)
        else:
            total += weight * (upstream.get(lane, 0.0) - sum(downs) / len(downs))
    return total


@dataclass(frozen=True)
class MaxPressureSettings:
    """How max-pressure decides (defaults chosen on validation seeds, docs/results.md).

    ``min_green_s``: the first decision falls this long into a green (8 s: with 5 s, greens
    on single-lane approaches with permissive lefts end before a left turner at the head of
    the lane finds a gap); ``decision_interval_s``: then one decision every so often;
    ``count``: the queue is every vehicle on the lane (``present``, Varaiya's x(l)) or only the
    halting ones; ``upstream``: add the vehicles on the lanes feeding each stop-line lane back
    to the detection range (``lanes``), an equal share of the approach's (``share``) or none;
    ``permissive_weight``: weight of a lane all of whose green movements must yield;
    ``per_movement``: a lane counts once per green movement it feeds (Varaiya's pressure
    sums over movements (l, m)) rather than once."""

    min_green_s: float = 8.0
    decision_interval_s: float = 5.0
    count: Count = "present"
    permissive_weight: float = PERMISSIVE_WEIGHT
    upstream: Upstream = "lanes"
    per_movement: bool = True

    def __post_init__(self) -> None:
        if self.min_green_s < 1:
            raise ConfigError("max-pressure: min_green_s must be at least 1 s")
        if self.decision_interval_s < 1:
            raise ConfigError("max-pressure: decision_interval_s must be at least 1 s")


DEFAULT_MAX_PRESSURE = MaxPressureSettings()  # frozen: one shared default


class MaxPressure:
    """Max-pressure over the legal successors, decided at fixed intervals after a minimum green."""

    name = "max-pressure"
    drives_signals = True

    def __init__(self, settings: MaxPressureSettings | None = None, n_actions: int | None = None):
        self.settings = settings or MaxPressureSettings()
        self.n_actions = n_actions  # None: the run's --actions
        self.shield_options: dict[str, object] = {}
        self._network: NetworkModel | None = None
        self._action_sets: dict[str, ActionSet] = {}
        self._decided: dict[str, tuple[float, int]] = {}  # tls -> (green start, epoch) done

    def reset(self, network: NetworkModel, action_sets: Mapping[str, ActionSet], seed: int) -> None:
        del seed
        self._network = network
        self._action_sets = dict(action_sets)
        self._decided = {}

    def _due(self, tls: str, time: float, elapsed: float) -> tuple[float, int] | None:
        """The decision epoch (green start, k) due now, or None: epochs fall at min green and
        then every decision interval; one the shield did not allow yet stays due."""
        cfg = self.settings
        if elapsed < cfg.min_green_s - 1e-6:
            return None
        epoch = (
            round(time - elapsed, 6),
            int((elapsed - cfg.min_green_s) // cfg.decision_interval_s + 1e-9),
        )
        return None if self._decided.get(tls) == epoch else epoch

    def decide(self, time: float, observations: Mapping[str, Observation]) -> Mapping[str, int]:
        proposals: dict[str, int] = {}
        if self._network is None:
            return proposals
        for tls, obs in observations.items():
            aset = self._action_sets.get(tls)
            signal = obs.signal
            if aset is None or signal.stage is not Stage.GREEN or not signal.may_switch:
                continue
            epoch = self._due(tls, time, signal.green_elapsed_s)
            if epoch is None:
                continue
            self._decided[tls] = epoch
            inter = self._network[tls]
            a, n = signal.action, len(aset)
            candidates = sorted(signal.legal_next, key=lambda b: (b - a) % n)  # current first
            if len(candidates) > 1 and self._waits_elsewhere(inter, obs.snapshot, aset, a):
                candidates.remove(a)  # an empty green gives way (module docstring)
            best, best_p = candidates[0], -float("inf")
            for b in candidates:
                p = self.action_pressure(inter, obs.snapshot, aset.actions[b])
                if p > best_p + 1e-9:
                    best, best_p = b, p
            if best != a:
                proposals[tls] = best
        return proposals

    def _waits_elsewhere(
        self, intersection: Intersection, snapshot: IntersectionSnapshot, aset: ActionSet, a: int
    ) -> bool:
        """Whether action ``a``'s green serves nobody while somebody waits for another: no
        vehicle on (or feeding) a lane it greens and no person at a crosswalk it shows WALK
        on, but a vehicle on another incoming lane or a person at another crosswalk."""
        upstream = lane_upstream_queues(intersection, snapshot, "present", "lanes")
        moves = intersection.movements(aset.actions[a].green)
        served = {lane for lane, _, _ in moves.lanes}
        walk = set(moves.walk_crosswalks)
        vehicles_served = any(load > 0 for lane, load in upstream.items() if lane in served)
        people = [sum(ends) > 0 for ends in snapshot.ped_waiting]
        if vehicles_served or any(w for c, w in enumerate(people) if c in walk):
            return False
        vehicles_elsewhere = any(load > 0 for lane, load in upstream.items() if lane not in served)
        return vehicles_elsewhere or any(w for c, w in enumerate(people) if c not in walk)

    def action_pressure(
        self, intersection: Intersection, snapshot: IntersectionSnapshot, action: Action
    ) -> float:
        """The pressure an action is ranked by (a subclass may add to it)."""
        cfg = self.settings
        return pressure(
            intersection,
            snapshot,
            action,
            cfg.count,
            cfg.permissive_weight,
            cfg.upstream,
            cfg.per_movement,
        )

    def end_day(self) -> None:
        return None

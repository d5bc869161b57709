"""``fixed-4``: fixed-time control over the 4-action set, the paper's first baseline (section V).

A fixed cycle through the action set's *default sequence* (for NEMA-4: NS-lefts, NS-through,
EW-lefts, EW-through; ``docs/transitions.md``) with fixed green splits. The shield adds the
yellow and all-red between greens, and the WALK with every green serving a crosswalk
(``ped_recall``: fixed-time signals show WALK every cycle).

Default plan: **Webster's optimal cycle** (F. V. Webster, *Traffic Signal Settings*, Road
Research Technical Paper 39, 1958)::

    C0 = (1.5 L + 5) / (1 - Y),    Y = sum_i y_i,    y_i = max over lanes of phase i of q_i / s

clamped to ``[min_cycle_s, max_cycle_s]`` (60-120 s), with the vehicles' effective green split
in proportion to each phase's critical flow ratio ``y_i``. ``L`` is the time per cycle no
vehicle phase can use: the change intervals of the cycle, each the yellow plus all-red the
shield shows for that change (:func:`~crosslight.control.timing.change_interval`, rounded up to
whole steps; a change that stops no movement, e.g. a protected left going on as a permissive
one beside the through, costs its yellow arrow only, and one that stops nothing costs nothing),
plus the green of every phase that carries no vehicle flow (a pedestrian-only phase: Webster's
lost time, as an all-pedestrian phase is in the Highway Capacity Manual). Design flows ``q``
are per stop-line lane, in veh/h: **counted from the day's own demand** when the controller
runs through ``crosslight run`` or ``compare`` (:meth:`FixedTime.use_design_flows`: the runner
first simulates the day under the network's own programs and counts the vehicles crossing each
stop line in each intersection's busiest hour), else a uniform ``lane_flow_vph`` (default 200
veh/h/lane) or per-lane values ``lane_flows_vph``; saturation flow ``s`` 1800 veh/h/lane.
``q_i`` is the flow a lane asks of phase ``i`` (:func:`phase_lane_flows`): a lane with a
priority green in several phases of the cycle splits its flow equally among them, a lane with a
priority green somewhere asks nothing of the phases where it is only permissive (a
protected-permissive left is sized by its protected phase), and a lane that is only ever
permissive asks its whole flow of each phase it is green in. Each green is at least
``min_green_s`` and, when it serves a crosswalk, at least WALK + pedestrian clearance (MUTCD
§4E.06: the shield would hold the green that long anyway), and at most the shield's maximum
green. A phase held at its minimum gives up its proportional share, which the others split (so
minimums do not lengthen the cycle while the others can absorb them); the cycle grows only when
every phase is at its minimum.

A green is ended when it has lasted its split and the shield allows it (``may_switch``):
without pedestrians on the crosswalks the cycle repeats exactly; a person still crossing
holds a change (I6) and delays the rest of the cycle by as much.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING

from crosslight.control.base import Observation, Stage
from crosslight.control.timing import (
    ShieldConfig,
    SignalTiming,
    change_interval,
    signal_timing,
)
from crosslight.errors import ConfigError
from crosslight.model.topology import Intersection, NetworkModel

if TYPE_CHECKING:
    from crosslight.control.actions import ActionSet

SATURATION_FLOW_VPH = 1800.0  # per lane; HCM base 1900 pc/h/ln less the usual adjustments


@dataclass(frozen=True)
class FixedTimeSettings:
    """The fixed-time plan's inputs (see the module docstring)."""

    lane_flow_vph: float = 200.0
    lane_flows_vph: Mapping[str, float] = field(default_factory=dict)  # per from-lane id
    saturation_flow_vph: float = SATURATION_FLOW_VPH
    min_cycle_s: float = 60.0
    max_cycle_s: float = 120.0
    min_green_s: float = 5.0
    shield: ShieldConfig = field(default_factory=ShieldConfig)

    def __post_init__(self) -> None:
        if self.lane_flow_vph < 0 or any(v < 0 for v in self.lane_flows_vph.values()):
            raise ConfigError("fixed-time design flows must not be negative")
        if self.saturation_flow_vph <= 0:
            raise ConfigError("saturation flow must be positive")
        if not 0 < self.min_cycle_s <= self.max_cycle_s:
            raise ConfigError("fixed-time cycle bounds: need 0 < min_cycle_s <= max_cycle_s")
        if self.min_green_s < self.shield.min_green_s:
            raise ConfigError("fixed-time min_green_s must not be below the shield's min green")


@dataclass(frozen=True)
class FixedPlan:
    """One intersection's fixed-time plan: the action sequence and each action's green (s)."""

    sequence: tuple[int, ...]
    greens_s: tuple[float, ...]  # same order as ``sequence``
    webster_cycle_s: float  # C0 after clamping (the target the greens are sized for)
    lost_time_s: float  # L
    flow_ratios: tuple[float, ...]  # y_i, same order as ``sequence``

    @property
    def cycle_s(self) -> float:
        """Greens plus the lost time: the cycle the signal runs without pedestrian holds."""
        return sum(self.greens_s) + self.lost_time_s

    def green_of(self, action: int) -> float | None:
        for a, g in zip(self.sequence, self.greens_s, strict=True):
            if a == action:
                return g
        return None

    def next_after(self, action: int) -> int:
        if action not in self.sequence:
            return self.sequence[0]
        return self.sequence[(self.sequence.index(action) + 1) % len(self.sequence)]


def default_sequence(action_set: ActionSet, start: int = 0) -> tuple[int, ...]:
    """The cycle the default sequence runs: from ``start`` always the first legal successor in
    cyclic index order (``docs/transitions.md``), until an action repeats."""
    n = len(action_set)
    order = [start]
    while True:
        a = order[-1]
        nxt = next((a + k) % n for k in range(1, n + 1) if action_set.allowed[a][(a + k) % n])
        if nxt in order:
            return tuple(order[order.index(nxt) :])
        order.append(nxt)


def webster_cycle_s(lost_time_s: float, flow_ratio_sum: float) -> float:
    """Webster's optimal cycle ``C0 = (1.5 L + 5) / (1 - Y)``; infinite when ``Y >= 1``."""
    if flow_ratio_sum >= 1.0:
        return math.inf
    return (1.5 * lost_time_s + 5.0) / (1.0 - flow_ratio_sum)


def split_greens(
    effective_green_s: float, ratios: Sequence[float], minimums: Sequence[float]
) -> list[float]:
    """Green per phase in proportion to ``ratios``, none below its minimum.

    Phases whose share falls below their minimum get the minimum; the rest of the green is
    split again among the others (repeated until stable). Equal shares when all ratios are 0.
    """
    n = len(ratios)
    weights = list(ratios) if sum(ratios) > 0 else [1.0] * n
    fixed: dict[int, float] = {}
    while True:
        free = [i for i in range(n) if i not in fixed]
        left = effective_green_s - sum(fixed.values())
        total = sum(weights[i] for i in free)
        greens = {i: left * weights[i] / total if total > 0 else 0.0 for i in free}
        short = [i for i in free if greens[i] < minimums[i]]
        if not short:
            break
        for i in short:
            fixed[i] = minimums[i]
        if len(fixed) == n:
            break
    return [fixed[i] if i in fixed else greens[i] for i in range(n)]


def webster_plan(
    intersection: Intersection, action_set: ActionSet, settings: FixedTimeSettings
) -> FixedPlan:
    """The default fixed-time plan of one intersection (module docstring)."""
    inter = intersection
    cfg = settings.shield
    sequence = default_sequence(action_set)
    timing = signal_timing(inter, cfg)
    lost = change_lost_time_s(inter, action_set, sequence, timing, cfg)
    shares = phase_lane_flows(inter, action_set, sequence, settings)
    ratios = []
    minimums = []
    for a, flows in zip(sequence, shares, strict=True):
        green = action_set.actions[a].green
        ratios.append(max(flows.values(), default=0.0) / settings.saturation_flow_vph)
        ped_min = 0.0
        for cw in inter.crosswalks:
            if all(green[p] == "G" for p in cw.links):
                clearance = cfg.steps(timing.clearance_s[cw.index])
                ped_min = max(ped_min, cfg.steps(cfg.min_walk_s) + clearance)
        minimums.append(min(cfg.max_green_s, max(settings.min_green_s, ped_min)))
    # a phase without vehicle flow is lost time to the vehicles, as the changes are
    no_flow = sum(m for m, y in zip(minimums, ratios, strict=True) if y == 0.0)
    c0 = webster_cycle_s(lost + no_flow if any(ratios) else lost, sum(ratios))
    cycle = min(settings.max_cycle_s, max(settings.min_cycle_s, c0))
    greens = split_greens(cycle - lost, ratios, minimums)
    rounded = tuple(
        float(min(cfg.max_green_s, max(m, round(g)))) for g, m in zip(greens, minimums, strict=True)
    )
    return FixedPlan(sequence, rounded, cycle, lost, tuple(ratios))


def phase_lane_flows(
    intersection: Intersection,
    action_set: ActionSet,
    sequence: Sequence[int],
    settings: FixedTimeSettings,
) -> list[dict[str, float]]:
    """Per phase of ``sequence``, the flow (veh/h) each of its green lanes asks of it.

    A lane with a priority green ('G') in several phases of the cycle is served in all of
    them, so its flow is split equally among them (counted whole in each, a movement kept
    green across two phases would be sized twice and take two shares of the cycle). A lane
    with a priority green somewhere asks nothing of the phases where it is only permissive
    ('g': a protected-permissive left is sized by its protected phase); a lane that is only
    ever permissive asks its whole flow of each phase it is green in."""
    vehicle = [link for link in intersection.links if not link.is_pedestrian]
    greens = [action_set.actions[a].green for a in sequence]
    priority: dict[str, list[int]] = {}
    for i, green in enumerate(greens):
        for lane in dict.fromkeys(k.from_lane for k in vehicle if green[k.index] == "G"):
            priority.setdefault(lane, []).append(i)
    shares: list[dict[str, float]] = []
    for i, green in enumerate(greens):
        asked: dict[str, float] = {}
        for lane in dict.fromkeys(k.from_lane for k in vehicle if green[k.index] in "Gg"):
            flow = settings.lane_flows_vph.get(lane, settings.lane_flow_vph)
            served_in = priority.get(lane)
            if served_in is None:
                asked[lane] = flow
            elif i in served_in:
                asked[lane] = flow / len(served_in)
        shares.append(asked)
    return shares


def change_lost_time_s(
    intersection: Intersection,
    action_set: ActionSet,
    sequence: Sequence[int],
    timing: SignalTiming,
    cfg: ShieldConfig,
) -> float:
    """The change intervals of one cycle through ``sequence``: per change, the yellow and
    all-red the shield shows for it (whole steps, from the intersection's ``timing``),
    nothing for a change that ends no green."""
    if len(sequence) < 2:
        return 0.0
    lost = 0.0
    for a, b in zip(sequence, (*sequence[1:], sequence[0]), strict=True):
        before, after = action_set.actions[a].green, action_set.actions[b].green
        change = change_interval(intersection, before, after, timing, cfg)
        if change.yellow_s > 0:
            lost += cfg.steps(change.yellow_s) + cfg.steps(change.all_red_s)
    return lost


class FixedTime:
    """Fixed-time control: each action of the default sequence for its planned green."""

    drives_signals = True

    def __init__(
        self,
        settings: FixedTimeSettings | None = None,
        n_actions: int = 4,
        plans: Mapping[str, FixedPlan] | None = None,
    ) -> None:
        self.settings = settings or FixedTimeSettings()
        self.n_actions = n_actions
        self.name = f"fixed-{n_actions}"
        self.shield_options: dict[str, object] = {}  # the shield's defaults, WALK every cycle
        self._given_plans = dict(plans or {})
        self.plans: dict[str, FixedPlan] = {}
        self.design_flows_counted = False  # lane flows from a counting run (use_design_flows)

    def use_design_flows(self, flows_vph: Mapping[str, float]) -> None:
        """Time the next day's plans for these stop-line lane flows (veh/h), counted from
        the day's demand; a lane left out keeps the uniform ``lane_flow_vph``."""
        self.settings = replace(self.settings, lane_flows_vph=dict(flows_vph))
        self.design_flows_counted = True

    def reset(self, network: NetworkModel, action_sets: Mapping[str, ActionSet], seed: int) -> None:
        del seed  # nothing random
        self.plans = {
            tls: self._given_plans.get(tls) or webster_plan(network[tls], aset, self.settings)
            for tls, aset in action_sets.items()
        }

    def decide(self, time: float, observations: Mapping[str, Observation]) -> Mapping[str, int]:
        del time
        proposals: dict[str, int] = {}
        for tls, obs in observations.items():
            plan = self.plans.get(tls)
            signal = obs.signal
            if plan is None or signal.stage is not Stage.GREEN or not signal.may_switch:
                continue
            green = plan.green_of(signal.action)
            if green is None or signal.green_elapsed_s >= green - 1e-6:
                nxt = plan.next_after(signal.action)
                if nxt in signal.legal_next:
                    proposals[tls] = nxt
        return proposals

    def end_day(self) -> None:
        return None

    def stats(self) -> dict[str, object]:
        """The plans the day ran (``run.json``'s ``controller_stats``) and where their design
        flows came from."""
        flows = self.settings.lane_flows_vph
        return {
            "design_flows": (
                "counted: vehicles crossing each stop line in each intersection's busiest "
                "hour of the day under the network's own programs"
                if self.design_flows_counted
                else f"uniform {self.settings.lane_flow_vph:g} veh/h per lane"
                + (f", {len(flows)} lanes given" if flows else "")
            ),
            "lane_flows_vph": {lane: round(q, 1) for lane, q in sorted(flows.items())},
            "plans": {
                tls: {
                    "sequence": list(plan.sequence),
                    "greens_s": list(plan.greens_s),
                    "cycle_s": plan.cycle_s,
                    "flow_ratios": [round(y, 4) for y in plan.flow_ratios],
                }
                for tls, plan in self.plans.items()
            },
        }

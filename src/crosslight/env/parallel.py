"""A PettingZoo ``ParallelEnv`` over a crosslight scenario: one agent per signalised
intersection, the same simulation, observer, action sets and shield as ``crosslight run``.

Each :meth:`CrosslightParallelEnv.step` holds the agents' chosen actions for
``decision_interval_s`` simulated seconds. An action is a *wish*: the shield still decides
what the signal shows (yellow, all-red, minimum green, pedestrian intervals, legal
successors). A wish the transition table forbids is replaced by a legal one (``repick``) or
held, and counted in the shield audit (:meth:`CrosslightParallelEnv.shield_summary`); it is
never shown. ``infos[agent]["action_mask"]`` marks the actions the shield would take now:
sample from it and no proposal is illegal.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Final

import numpy as np
import numpy.typing as npt
from gymnasium import spaces
from pettingzoo import ParallelEnv

from crosslight.comm.bus import mean_incoming_queue
from crosslight.control.actions import ActionSet, build_action_set
from crosslight.control.base import Controller, Observation, SignalStatus, Stage
from crosslight.control.maxpressure import lane_upstream_queues
from crosslight.control.options import ControllerOptions, parse_actions
from crosslight.control.registry import make_controller
from crosslight.control.reward import RewardWeights, equation_1, vehicle_queue_reward
from crosslight.control.timing import parse_timing
from crosslight.errors import ConfigError
from crosslight.experiment.checks import ped_rate_for
from crosslight.experiment.runner import Day, RunSettings
from crosslight.model.build import build_network_model
from crosslight.model.observe import Observer
from crosslight.model.snapshot import IntersectionSnapshot
from crosslight.model.topology import Intersection, NetworkModel
from crosslight.scenarios.base import DemandSpec, PedRate, ScenarioSource
from crosslight.scenarios.registry import get_source
from crosslight.scenarios.user_demand import UserDemandSource
from crosslight.sim.simulation import Backend, Simulation


@dataclass(frozen=True, slots=True)
class RewardContext:
    """What a reward function sees at one step: one intersection, its snapshot, and every
    intersection's snapshot and model (for neighbour terms)."""

    intersection: Intersection
    snapshot: IntersectionSnapshot
    snapshots: Mapping[str, IntersectionSnapshot]
    network: NetworkModel


RewardFn = Callable[[RewardContext], float]
"""A reward of one step; the env averages it over each decision interval."""

REWARDS: Final = ("eq1", "queue", "pressure", "waiting")
RENDER_MODES: Final = ("human",)


def reward_function(name: str, weights: RewardWeights | None = None) -> RewardFn:
    """A named per-step reward (the env averages it over each decision interval).

    - ``eq1``: the paper's equation (1) (:func:`crosslight.control.reward.equation_1`): own
      queue, the neighbours' broadcast mean queues ``T_j`` of the same step, waiting
      pedestrians at both crosswalk ends;
    - ``queue``: the vehicle-only MARL reward ``−Σ q / |N_i|``;
    - ``pressure``: ``−(vehicles on the incoming lanes and those feeding them − halting
      vehicles on the outgoing lanes)``, max-pressure's queues
      (:func:`crosslight.control.maxpressure.lane_upstream_queues`);
    - ``waiting``: ``−(halting vehicles + waiting persons)``: summed over steps, minus the
      waiting seconds spent at this intersection.
    """
    w = weights or RewardWeights()
    if name == "eq1":

        def eq1(ctx: RewardContext) -> float:
            inter, snap, snaps = ctx.intersection, ctx.snapshot, ctx.snapshots
            means = [
                mean_incoming_queue(snaps[j], ctx.network[j].degree)
                for j in inter.neighbours
                if j in snaps
            ]
            return equation_1(inter.degree, snap.veh_queue, means, snap.ped_waiting, w)

        return eq1
    if name == "queue":
        return lambda ctx: vehicle_queue_reward(ctx.intersection, ctx.snapshot)
    if name == "pressure":

        def press(ctx: RewardContext) -> float:
            queues = lane_upstream_queues(ctx.intersection, ctx.snapshot, "present", "lanes")
            return -(sum(queues.values()) - float(sum(ctx.snapshot.downstream_queue)))

        return press
    if name == "waiting":
        return lambda ctx: -float(ctx.snapshot.total_veh_queue + ctx.snapshot.total_ped_waiting)
    raise ConfigError(f"unknown reward {name!r}: use one of {', '.join(REWARDS)} or a function")


def observation_size(intersection: Intersection, action_set: ActionSet) -> int:
    """Length of an agent's observation vector (see :class:`CrosslightParallelEnv`)."""
    return len(intersection.approaches) + 2 * len(intersection.crosswalks) + len(action_set) + 1


MAX_COUNT: Final = 10_000.0  # the bound of a queue or a waiting count in the observation space


def observation_high(
    intersection: Intersection, action_set: ActionSet, duration_s: float
) -> npt.NDArray[np.float32]:
    """Upper bounds of the observation vector: counts ``MAX_COUNT``, the one-hot 1, the
    green's age the episode's length."""
    high = np.full(observation_size(intersection, action_set), MAX_COUNT, dtype=np.float32)
    n = len(intersection.approaches) + 2 * len(intersection.crosswalks)
    high[n : n + len(action_set)] = 1.0
    high[-1] = max(1.0, float(duration_s))
    return high


def features(
    intersection: Intersection,
    action_set: ActionSet,
    snapshot: IntersectionSnapshot,
    signal: SignalStatus,
) -> npt.NDArray[np.float32]:
    """The observation vector: vehicle queue per approach, persons waiting at the left and
    right end of each crosswalk, the current action one-hot, seconds of green so far."""
    n_ap, n_cw = len(intersection.approaches), len(intersection.crosswalks)
    out = np.zeros(observation_size(intersection, action_set), dtype=np.float32)
    out[:n_ap] = snapshot.veh_queue
    if n_cw:
        out[n_ap : n_ap + 2 * n_cw] = np.asarray(snapshot.ped_waiting, dtype=np.float32).ravel()
    if 0 <= signal.action < len(action_set):
        out[n_ap + 2 * n_cw + signal.action] = 1.0
    out[-1] = signal.green_elapsed_s
    return out


def action_mask(n_actions: int, signal: SignalStatus) -> npt.NDArray[np.int8]:
    """1 for each action the shield takes at once: the legal successors (the current action
    included) when the green may end, else only the current action."""
    mask = np.zeros(n_actions, dtype=np.int8)
    allowed = signal.legal_next if signal.stage is Stage.GREEN and signal.may_switch else ()
    for a in allowed or (signal.action,):
        if 0 <= a < n_actions:
            mask[a] = 1
    return mask


class _AgentsController:
    """The env's controller: the agents' wishes for its agents, a baseline for the rest.

    A wish stands for the whole decision interval while the intersection still shows (or
    moves to) the action it had when the wish was made or the wish itself; once the shield
    moved elsewhere on its own (max green) the stale wish is dropped, so a wish taken from
    the mask is never an illegal transition.
    """

    name = "env"
    drives_signals = True

    def __init__(self, agents: Sequence[str], background: Controller | None) -> None:
        self.agents = tuple(agents)
        self.background = background
        self.n_actions: int | None = None
        self.shield_options: dict[str, object] = {}
        self.wishes: dict[str, int] = {}
        self.since: dict[str, int] = {}

    def reset(self, network: NetworkModel, action_sets: Mapping[str, ActionSet], seed: int) -> None:
        self.wishes, self.since = {}, {}
        if self.background is not None:
            rest = {k: v for k, v in action_sets.items() if k not in self.agents}
            self.background.reset(network, rest, seed)

    def decide(self, time: float, observations: Mapping[str, Observation]) -> Mapping[str, int]:
        proposals: dict[str, int] = {}
        if self.background is not None:
            rest = {k: v for k, v in observations.items() if k not in self.agents}
            if rest:
                proposals.update(self.background.decide(time, rest))
        for tls, wish in self.wishes.items():
            obs = observations.get(tls)
            if obs is not None and obs.signal.action in (self.since.get(tls), wish):
                proposals[tls] = wish
        return proposals

    def end_day(self) -> None:
        if self.background is not None:
            self.background.end_day()


class CrosslightParallelEnv(ParallelEnv[str, npt.NDArray[np.float32], int]):  # type: ignore[misc]
    """Traffic-light control of a crosslight scenario as a PettingZoo ``ParallelEnv``.

    - **agents**: one per signalised intersection (its traffic-light id), or those in
      ``agents``; the other intersections run the ``background`` controller (default
      ``max-pressure``) through the same shield.
    - **observation** (``Box(0, observation_high(...), float32)``): vehicle queue per
      approach (halting vehicles on its detector lanes, the order of
      ``Intersection.approaches``), persons waiting at the left and right end of each
      crosswalk (``m_L, m_R``), the current action one-hot, seconds of green so far.
    - **action** (``Discrete(len(action_set))``): an index into the intersection's action set
      (``crosslight scenario show NAME --actions N`` lists them); held for
      ``decision_interval_s`` simulated seconds, through the shield.
    - **infos[agent]**: ``action_mask`` (int8, 1 = the shield takes it now), ``stage``,
      ``may_switch``, ``legal_next``, ``time``.
    - **reward**: the mean per-step reward over the interval: ``eq1``, ``queue``,
      ``pressure``, ``waiting`` (:func:`reward_function`) or your own
      ``Callable[[RewardContext], float]``.
    - **episode**: ``duration_s`` simulated seconds of the scenario's demand for
      ``ped_rate`` (default ``high``, ``none`` on vehicle-only maps) and the seed; it
      ends with every agent *truncated* (a time limit).
      ``reset(seed=s)`` uses demand seed ``s``; ``reset()`` continues with fresh seeds
      ``1000·(s+1)+k`` (the runner's training days).
    - **render**: ``render_mode="human"`` opens sumo-gui (traci; needs a display).

    With libsumo (the default) one process holds one simulation: use ``backend="traci"``
    to keep several environments open at once.
    """

    metadata: dict[str, Any] = {  # noqa: RUF012 (PettingZoo's documented class attribute)
        "name": "crosslight_v0",
        "render_modes": list(RENDER_MODES),
        "is_parallelizable": True,
    }

    def __init__(
        self,
        scenario: str | ScenarioSource = "grid",
        ped_rate: str | PedRate | None = None,
        duration_s: int = 3600,
        seed: int = 1,
        *,
        reward: str | RewardFn = "eq1",
        weights: str = "1/3,1/3,1/3",
        actions: str | int = 4,
        timing: str = "mutcd",
        decision_interval_s: int = 5,
        demand_scale: float = 1.0,
        agents: Sequence[str] | None = None,
        background: str = "max-pressure",
        backend: str = "libsumo",
        render_mode: str | None = None,
        gui_delay_ms: float = 100.0,
        time_to_teleport_s: int = 300,
    ) -> None:
        if render_mode is not None and render_mode not in RENDER_MODES:
            raise ConfigError(
                f"unknown render_mode {render_mode!r}: use {', '.join(RENDER_MODES)} or None"
            )
        if decision_interval_s < 1:
            raise ConfigError(f"decision_interval_s must be 1 or more, not {decision_interval_s}")
        try:
            backend_value = Backend(backend)
        except ValueError:
            raise ConfigError(f"unknown backend {backend!r}: use libsumo or traci") from None
        self.render_mode = render_mode
        self.source = get_source(scenario) if isinstance(scenario, str) else scenario
        self.network = build_network_model(self.source.network())
        # high; none on vehicle-only maps, files where the user's route files hold persons
        user = self.source.demand if isinstance(self.source, UserDemandSource) else None
        rate = ped_rate_for(self.source.name, ped_rate, user)
        options = ControllerOptions(actions=parse_actions(actions))
        self.settings = RunSettings(
            scenario=self.source.name,
            controller="env",
            ped_rate=rate,
            seed=seed,
            duration_s=duration_s,
            demand_scale=demand_scale,
            options=options,
            backend=backend_value,
            gui=render_mode == "human",
            gui_delay_ms=gui_delay_ms,
            time_to_teleport_s=time_to_teleport_s,
            timing=parse_timing(timing),
        )
        self.reward_fn = (
            reward if callable(reward) else reward_function(reward, RewardWeights.parse(weights))
        )
        self.decision_interval_s = decision_interval_s
        chosen = tuple(self.network.ids if agents is None else agents)
        unknown = [a for a in chosen if a not in self.network.ids]
        if unknown or not chosen:
            raise ConfigError(
                f"agents {unknown or '[]'} are not signalised intersections of "
                f"{self.source.name}: choose among {', '.join(self.network.ids)}"
            )
        self.possible_agents: list[str] = list(chosen)
        self.agents: list[str] = []
        # The same builder the runner's Day uses at reset: the spaces match its action sets.
        self.action_sets = {
            tls: build_action_set(self.network[tls], options.actions) for tls in self.network.ids
        }
        self._observation_spaces = {
            a: spaces.Box(
                np.zeros(observation_size(self.network[a], self.action_sets[a]), np.float32),
                observation_high(self.network[a], self.action_sets[a], duration_s),
                dtype=np.float32,
            )
            for a in chosen
        }
        self._action_spaces = {a: spaces.Discrete(len(self.action_sets[a])) for a in chosen}
        rest = len(chosen) < len(self.network)
        self._controller = _AgentsController(
            chosen, make_controller(background, options) if rest else None
        )
        self._seed = seed
        self._episode = 0
        self._sim: Simulation | None = None
        self._day: Day | None = None
        self._observer: Observer | None = None
        self._last_state: dict[str, str] = {}
        self._snaps: dict[str, IntersectionSnapshot] = {}

    # --- spaces ------------------------------------------------------------------------
    def observation_space(self, agent: str) -> spaces.Box:
        """The agent's observation space (the same object every call, as PettingZoo asks)."""
        return self._observation_spaces[agent]

    def action_space(self, agent: str) -> spaces.Discrete:
        """``Discrete(len(action set))``: the same object every call."""
        return self._action_spaces[agent]

    # --- episode -------------------------------------------------------------------------
    def reset(
        self, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, npt.NDArray[np.float32]], dict[str, dict[str, Any]]]:
        """Start an episode (closing a running one); ``seed`` fixes demand, SUMO and spaces."""
        del options
        self._close_sim()
        if seed is not None:
            self._seed, self._episode = seed, 0
        demand_seed = self._seed if self._episode == 0 else 1000 * (self._seed + 1) + self._episode
        if seed is not None:
            for k, agent in enumerate(self.possible_agents):
                self.action_space(agent).seed(seed + k)
                self.observation_space(agent).seed(seed + k)
        s = self.settings
        scenario = self.source.materialise(
            DemandSpec(s.ped_rate, demand_seed, s.duration_s, s.demand_scale)
        )
        day = Day(scenario, self.network, self._controller, s, day=self._episode, out_dir=None)
        self._episode += 1
        sim = Simulation(day.sim_config())
        sim.start()
        self._sim, self._day = sim, day
        self._observer = Observer(sim, self.network)
        day.start_signals(sim)
        self._last_state = {}
        self.agents = list(self.possible_agents)
        self._advance(1)
        return self._observations(), self._infos()

    def step(self, actions: Mapping[str, int]) -> tuple[
        dict[str, npt.NDArray[np.float32]],
        dict[str, float],
        dict[str, bool],
        dict[str, bool],
        dict[str, dict[str, Any]],
    ]:  # fmt: skip
        """Hold ``actions`` for one decision interval; agents left out keep their wish."""
        if self._day is None or not self.agents:
            raise ConfigError("call reset() before step() (and again after the episode ends)")
        shields = self._day.shields
        for agent, action in actions.items():
            if agent not in self.agents:
                raise ConfigError(f"no live agent {agent!r}")
            a = int(action)
            if not 0 <= a < len(self.action_sets[agent]):
                raise ConfigError(f"{agent}: no action {a} (0..{len(self.action_sets[agent]) - 1})")
            self._controller.wishes[agent] = a
            self._controller.since[agent] = shields[agent].action
        totals = self._advance(self.decision_interval_s)
        done = self._sim is None or self._sim.is_done()
        obs, infos = self._observations(), self._infos()
        rewards = {agent: totals.get(agent, 0.0) for agent in self.agents}
        terminations = dict.fromkeys(self.agents, False)
        truncations = dict.fromkeys(self.agents, done)
        if done:
            self._close_sim(keep_day=True)
            self.agents = []
        return obs, rewards, terminations, truncations, infos

    def _advance(self, steps: int) -> dict[str, float]:
        """Up to ``steps`` simulation steps through the shields; mean reward per agent."""
        assert self._sim is not None and self._day is not None and self._observer is not None
        sim, day, network = self._sim, self._day, self.network
        totals = dict.fromkeys(self.possible_agents, 0.0)
        done = 0
        for _ in range(steps):
            if sim.is_done():
                break
            sim.step()
            snaps = self._observer.observe()
            day.control_step(sim, sim.time, snaps, self._last_state)
            for agent in self.possible_agents:
                ctx = RewardContext(network[agent], snaps[agent], snaps, network)
                value = float(self.reward_fn(ctx))
                if not math.isfinite(value):  # a learner fed NaN learns nothing, silently
                    raise ConfigError(
                        f"the reward function returned {value} for {agent} at t={sim.time:g} s: "
                        "it must return a finite number"
                    )
                totals[agent] += value
            self._snaps = snaps
            done += 1
        return {agent: total / max(done, 1) for agent, total in totals.items()}

    def _status(self, agent: str) -> SignalStatus:
        assert self._day is not None
        snap = self._snaps[agent]
        status: SignalStatus = self._day.shields[agent].status(snap.time, snap)
        return status

    def _observations(self) -> dict[str, npt.NDArray[np.float32]]:
        net, sets, snaps = self.network, self.action_sets, self._snaps
        return {a: features(net[a], sets[a], snaps[a], self._status(a)) for a in self.agents}

    def _infos(self) -> dict[str, dict[str, Any]]:
        infos: dict[str, dict[str, Any]] = {}
        for agent in self.agents:
            signal = self._status(agent)
            infos[agent] = {
                "action_mask": action_mask(len(self.action_sets[agent]), signal),
                "stage": signal.stage.value,
                "may_switch": signal.may_switch,
                "legal_next": signal.legal_next,
                "time": self._snaps[agent].time,
            }
        return infos

    def shield_summary(self) -> dict[str, Any]:
        """The shield audit of the current (or last) episode, as ``run.json`` stores it:
        ``overrides``, ``violations``, ``by_reason``, ``by_intersection`` (with each
        intersection's ``illegal_proposals``)."""
        if self._day is None:
            return {"overrides": 0, "violations": 0, "by_reason": {}, "by_intersection": {}}
        return self._day.shield_summary()

    def render(self) -> None:
        """Nothing to draw: with ``render_mode="human"`` sumo-gui shows every step itself."""
        return None

    def _close_sim(self, keep_day: bool = False) -> None:
        if self._sim is not None:
            self._sim.close()
            self._sim = None
            if self._day is not None:
                self._controller.end_day()
        if not keep_day:
            self._day = None

    def close(self) -> None:
        """Close the simulation (SUMO's outputs are written)."""
        self._close_sim(keep_day=True)
        self.agents = []


def parallel_env(
    scenario: str | ScenarioSource = "grid",
    ped_rate: str | PedRate | None = None,
    duration_s: int = 3600,
    seed: int = 1,
    **kwargs: Any,
) -> CrosslightParallelEnv:
    """A :class:`CrosslightParallelEnv` (PettingZoo's ``parallel_env`` naming)."""
    return CrosslightParallelEnv(scenario, ped_rate, duration_s, seed, **kwargs)

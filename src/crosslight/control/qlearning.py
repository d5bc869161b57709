"""The learning controllers: ``maql`` (the paper's method) and ``marl`` (its baseline [8]).

One tabular Q-learning agent per intersection (Algorithm 1). Each step every intersection j
broadcasts ``T_j`` (its mean incoming queue) and its action to its neighbours; an agent reads
only its own snapshot and the messages it received. A new action is chosen only at a decision
point when the shield says the phase may end and no pedestrian is crossing; the choice is among
the legal successors only (the paper's "greedily choose another action" option, IV-E.1).

Two forms, chosen by ``QLearningSettings.state``:

- ``queues`` (the paper, ``--paper-literal``): S_i of section IV-B (binned queues per approach
  and crosswalk, plus the action); the Q update between two decision points uses the mean of
  the per-step rewards of eq. (1) over the interval and γ per decision.
- ``compact`` (the default, beyond the paper's literal settings but within its section IV-B
  allowance of shortened states): the phase-relative state of
  :mod:`crosslight.control.compact_state`, one table shared by the intersections of the same
  shape and action set (decisions stay local), the semi-MDP target with γ per second
  (:mod:`crosslight.learn.semi_mdp`), α with a floor, ε decaying over the training days, and
  max-pressure's choice where a state has been seen fewer than ``fallback_visits`` times.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from crosslight.comm.bus import InProcessBus, MessageBus, NeighbourMessage
from crosslight.control.actions import ActionSet, network_signature
from crosslight.control.base import Observation
from crosslight.control.compact_state import (
    CompactStateSettings,
    Decision,
    DownstreamPlan,
    GreenClock,
    SenderLoads,
    downstream_from_messages,
    encode_compact,
    invert,
    share_key,
)
from crosslight.control.options import STATE_KINDS, ControllerOptions
from crosslight.control.phase_state import PhaseChoices, PhaseEncoder, PhaseStateSettings
from crosslight.control.reward import (
    RewardWeights,
    pedestrian_aware_reward,
    vehicle_queue_reward,
)
from crosslight.control.state import StateEncoder, parse_bin_edges
from crosslight.errors import ConfigError
from crosslight.learn.agent import QAgent, spawn_rngs
from crosslight.learn.exploration import (
    EpsilonGreedy,
    Exploration,
    make_exploration,
    uniform_pick,
)
from crosslight.learn.policy import load_policy, save_policy
from crosslight.learn.qtable import QTable
from crosslight.learn.schedules import day_epsilon, make_learning_rate
from crosslight.learn.semi_mdp import DiscountedSum
from crosslight.model.snapshot import IntersectionSnapshot
from crosslight.model.topology import Intersection, NetworkModel


@dataclass(frozen=True)
class QLearningSettings:
    """Settings of one learning controller; defaults are the paper's (section V).

    The ``compact`` machinery (``state="compact"`` and the fields after ``backoff_visits``) is
    what ``maql``/``marl`` use by default (:func:`from_options`); the paper's literal
    settings are these defaults with ``state="queues"``.
    """

    pedestrians: bool = True  # pedestrian queues in state and reward (maql) or not (marl)
    neighbours: bool = True  # the neighbour term of equation (1) and message exchange
    weights: RewardWeights = field(default_factory=RewardWeights)
    exploration: str = "eps"
    epsilon: float = 0.3
    alpha0: float = 0.5
    alpha_schedule: str = "power"  # α0·n^-ω per (s,a) visit: "gradually decreases" (sec. V)
    gamma: float = 0.5
    decision_interval_s: int = 5
    greedy: bool = False  # evaluate without exploring or learning
    message_delay_s: float = 0.0
    message_loss: float = 0.0
    # A neighbour's message older than this many decision intervals no longer counts: the
    # reward then uses the local terms only (counted in stats()). 0: messages never age out.
    message_max_age_periods: int = 3
    vehicle_bins: tuple[float, ...] = (0.0, 3.0, 8.0)
    pedestrian_bins: tuple[float, ...] = (0.0, 1.0)
    pedestrian_ends: bool = False
    # Back-off (beyond the paper): while a full state has been visited fewer than this many
    # times, act on a vehicle-only table learned from the same transitions. 0 = off.
    backoff_visits: int = 0
    # -- beyond the paper's literal settings (docs/results.md, "A learner that wins") -------
    state: str = "queues"  # "compact": control/compact_state.py; "queues": S_i of IV-B
    compact: CompactStateSettings = field(default_factory=CompactStateSettings)
    phase: PhaseStateSettings = field(default_factory=PhaseStateSettings)
    share: bool = False  # one table per (shape, action set), compact state only
    semi_mdp: bool = False  # rewards summed over the committed interval, γ per second
    alpha_floor: float = 0.0
    epsilon_final: float | None = None  # ε decays linearly to this over epsilon_decay_days
    epsilon_decay_days: int = 4
    scaled_exploration: bool = False  # Boltzmann τ / UCB c relative to the Q spread
    temperature: float = 1.0
    ucb_c: float = 1.0
    fallback_visits: int = 0  # act as max-pressure in states seen fewer times (compact only)
    per_person: bool = False  # eq. (1) with a waiting person weighing a queued vehicle

    def __post_init__(self) -> None:
        if self.decision_interval_s < 1:
            raise ConfigError("--decision-interval must be at least 1 s")
        if not 0.0 <= self.gamma < 1.0:
            raise ConfigError(f"gamma must be in [0, 1), not {self.gamma}")
        if self.state not in STATE_KINDS:
            raise ConfigError(f"learner state must be one of {', '.join(STATE_KINDS)}")
        if self.message_max_age_periods < 0:
            raise ConfigError("--message-max-age must be 0 (never) or more decision intervals")
        if self.fallback_visits < 0 or self.epsilon_decay_days < 0:
            raise ConfigError("--fallback-visits and --epsilon-decay-days must be >= 0")
        if self.epsilon_final is not None and not 0.0 <= self.epsilon_final <= 1.0:
            raise ConfigError(f"final ε must be in [0, 1], not {self.epsilon_final}")

    def epsilon_on_day(self, day: int) -> float:
        if self.epsilon_final is None:
            return self.epsilon
        return day_epsilon(self.epsilon, self.epsilon_final, self.epsilon_decay_days, day)

    def coarse_encoder(self) -> StateEncoder:
        """The vehicle-only state the back-off table is keyed on."""
        return StateEncoder(vehicle_bins=self.vehicle_bins, pedestrians=False)

    def encoder(self) -> StateEncoder:
        return StateEncoder(
            vehicle_bins=self.vehicle_bins,
            pedestrian_bins=self.pedestrian_bins,
            pedestrians=self.pedestrians,
            pedestrian_ends=self.pedestrian_ends,
        )


@dataclass
class _AgentRun:
    """Per-intersection bookkeeping between decision points."""

    agent: QAgent
    intersection: Intersection
    coarse: QAgent | None = None
    coarse_state: tuple[int, ...] | None = None
    situation: QAgent | None = None  # V(σ) of the phase state
    situation_key: tuple[int, ...] | None = None
    state: tuple[int, ...] | None = None
    action: int = 0  # in the state's canonical frame for the compact state
    reward_sum: float = 0.0
    reward_steps: int = 0
    last_decision: float = -1e9
    discounted: DiscountedSum = field(default_factory=lambda: DiscountedSum(0.5))
    clock: GreenClock | None = None
    action_set: ActionSet | None = None
    group: str = ""
    phase_encoder: PhaseEncoder | None = None  # the phase state's, worked out once


class QLearningController:
    """Distributed multi-agent tabular Q-learning behind the shield."""

    drives_signals = True
    # read the neighbours' status in place where the bus would only pass it on (no delay,
    # loss or faults); False: always through the bus (a test compares the two)
    direct_messages = True

    def __init__(self, name: str, settings: QLearningSettings) -> None:
        self.name = name
        self.settings = settings
        self.encoder = settings.encoder()
        self._coarse_encoder = settings.coarse_encoder()
        self._agents: dict[str, _AgentRun] = {}
        self._action_set_name = ""
        self._bus: MessageBus | None = None
        # set by the runner before reset to put message faults in front of the bus
        self.bus_wrapper: Callable[[MessageBus], MessageBus] | None = None
        self._bus_rng: np.random.Generator | None = None
        self._pending_policy: Path | None = None
        self._day_reward = 0.0
        self._day_steps = 0
        self.days_completed = 0
        self._counts: dict[str, int] = {}
        self._explore_rng: np.random.Generator | None = None
        # Algorithm 1's broadcast without a bus where the bus would only pass it on (no
        # delay, no loss, no faults): each intersection's latest status, read in place
        self._board: dict[str, _Status] | None = None
        self._senders_to: dict[str, tuple[str, ...]] = {}
        # per receiver, its senders that are its neighbours (whose T_j eq. (1) counts)
        self._neighbour_senders: dict[str, tuple[str, ...]] = {}
        # direct messages, phase state: each receiver's neighbour loads, worked out once
        self._downstream: dict[str, DownstreamPlan] = {}
        self._max_age_s = math.inf

    # -- Controller protocol -----------------------------------------------------------------
    def reset(self, network: NetworkModel, action_sets: Mapping[str, ActionSet], seed: int) -> None:
        if not self._agents:
            self._create_agents(network, action_sets, seed)
        s = self.settings
        epsilon = s.epsilon_on_day(self.days_completed)
        for run in self._agents.values():
            run.state, run.reward_sum, run.reward_steps = None, 0.0, 0
            run.situation_key = None
            run.last_decision = -1e9
            run.discounted = DiscountedSum(s.gamma)
            run.clock = GreenClock(run.intersection.n_links)
            run.agent.exploration = self._exploration(epsilon)
        self._epsilon_today = epsilon
        self._explore_rng = np.random.default_rng(np.random.SeedSequence([seed, 11]))
        self._counts = {
            "decisions": 0, "unfamiliar": 0, "fallback": 0, "explored": 0,
            "neighbour_steps": 0, "stale_neighbour_steps": 0, "local_only_steps": 0,
        }  # fmt: skip
        if self.settings.neighbours:
            rng = np.random.default_rng(np.random.SeedSequence([seed, 7]))
            periods = s.message_max_age_periods
            max_age_s = periods * s.decision_interval_s if periods else math.inf
            bus: MessageBus = InProcessBus(
                delay_s=s.message_delay_s, loss=s.message_loss, rng=rng, max_age_s=max_age_s
            )
            self._bus = self.bus_wrapper(bus) if self.bus_wrapper is not None else bus
            direct = self.bus_wrapper is None and s.message_delay_s == 0 and s.message_loss == 0
            self._board = {} if direct and self.direct_messages else None
            self._max_age_s = max_age_s
            self._senders_to = _senders_to(network)
            self._neighbour_senders = {
                tls_id: tuple(
                    k for k in self._senders_to.get(tls_id, ()) if k in network[tls_id].neighbours
                )
                for tls_id in network.ids
            }
            if self._board is not None and s.state == "phase" and s.phase.neighbour_downstream:
                self._downstream = {
                    tls_id: DownstreamPlan.build(
                        network[tls_id], [network[k] for k in self._senders_to.get(tls_id, ())]
                    )
                    for tls_id in network.ids
                }
        self._day_reward, self._day_steps = 0.0, 0

    def decide(self, time: float, observations: Mapping[str, Observation]) -> Mapping[str, int]:
        if self._board is not None:
            return self._decide_direct(time, observations)
        bus = self._bus
        compact = self.settings.state != "queues"
        if bus is not None:
            for tls_id, obs in observations.items():
                inter = self._agents[tls_id].intersection
                loads = SenderLoads(inter, obs.snapshot) if compact else ()
                message = NeighbourMessage.from_snapshot(
                    obs.snapshot, inter.degree, obs.action, loads
                )
                bus.publish(message, inter.neighbours)
        proposals: dict[str, int] = {}
        for tls_id, obs in observations.items():
            run = self._agents[tls_id]
            messages = self._bus.inbox(tls_id, time) if self._bus is not None else ()
            if self._bus is not None and run.intersection.neighbours:
                self._count_fresh(run.intersection, messages)
            reward = self._reward(run.intersection, obs, messages)
            if self._record_step(run, obs, time, reward):
                proposals[tls_id] = self._decide_now(run, obs, messages, time)
        return proposals

    def _record_step(self, run: _AgentRun, obs: Observation, time: float, reward: float) -> bool:
        """One step's reward into the interval's sums and the day's, the green clock; whether
        the agent decides now (Algorithm 1: when the phase may end and nobody is crossing,
        at most every decision interval)."""
        run.reward_sum += reward
        run.reward_steps += 1
        run.discounted.add(reward)
        self._day_reward += reward
        self._day_steps += 1
        if run.clock is not None:
            run.clock.update(time, obs.snapshot.signal_state)
        interval = self.settings.decision_interval_s
        return time - run.last_decision >= interval and obs.signal.may_switch

    def _decide_now(
        self,
        run: _AgentRun,
        obs: Observation,
        messages: tuple[NeighbourMessage, ...],
        time: float,
        plan: DownstreamPlan | None = None,
    ) -> int:
        """The action chosen at a decision point (the learning update included); a new interval
        starts. ``plan``: the phase state's loads from the neighbours are read in place by it
        (direct messages) instead of from ``messages``."""
        state = self.settings.state
        if state == "phase":
            action = self._decide_phase(run, obs, messages, time, plan)
        elif state != "queues":
            action = self._decide_compact(run, obs, messages)
        else:
            action = self._decide_queues(run, obs)
        run.reward_sum, run.reward_steps = 0.0, 0
        run.discounted.clear()
        run.last_decision = time
        return action

    def _decide_direct(
        self, time: float, observations: Mapping[str, Observation]
    ) -> Mapping[str, int]:
        """:meth:`decide` where the bus has no delay, loss or faults: the same messages,
        rewards and counts as publishing to and reading from it (a test runs both), but a
        step reads each neighbour's latest status in place, and the messages themselves are
        made only for an intersection that decides.

        Every intersection-step passes here, so the step's work is written out in one loop:
        equation (1) as :func:`~crosslight.control.reward.equation_1` computes it (the same
        operations in the same order: the same floats), :meth:`_record_step`'s bookkeeping,
        the neighbour-step counts of :meth:`_count_neighbour_step`."""
        board = self._board
        assert board is not None
        agents = self._agents
        local_queues: list[int] = []  # Σ_j q_ji of each intersection, in observation order
        for tls_id, obs in observations.items():
            snap = obs.snapshot
            inter = agents[tls_id].intersection
            local = sum(snap.veh_queue)
            local_queues.append(local)
            # T_j = (1/|N_j|) Σ_k q_kj, as mean_incoming_queue computes it; the intersection's
            # entry renewed in place (what a new _Status would hold)
            status = board.get(tls_id)
            if status is None:
                board[tls_id] = _Status(snap.time, local / inter.degree, obs.action, snap, inter)
            else:
                status.sent_at, status.mean_queue = snap.time, local / inter.degree
                status.action, status.snapshot, status._message = obs.action, snap, None
        s = self.settings
        w1, w2, w3 = s.weights.w1, s.weights.w2, s.weights.w3
        pedestrians, per_person = s.pedestrians, s.per_person
        interval = s.decision_interval_s
        max_age = self._max_age_s
        neighbour_senders = self._neighbour_senders
        neighbour_steps = stale_steps = local_only_steps = 0
        day_reward, day_steps = self._day_reward, self._day_steps
        proposals: dict[str, int] = {}
        try:  # what the loop counted stays counted if a decision raises (the watchdog goes on)
            for (tls_id, obs), local in zip(observations.items(), local_queues, strict=True):
                run = agents[tls_id]
                inter = run.intersection
                degree = inter.degree
                fresh, queues = 0, 0.0  # how many neighbours' T_j arrived, and their sum
                senders = neighbour_senders[tls_id]
                for sender in senders:
                    status = board.get(sender)
                    if status is None or time - status.sent_at > max_age:  # _fresh, inline: hot
                        continue
                    fresh += 1
                    queues += status.mean_queue
                if inter.neighbours:  # _count_neighbour_step
                    neighbour_steps += 1
                    if fresh < len(inter.neighbours):
                        stale_steps += 1
                        if fresh == 0:
                            local_only_steps += 1
                snap = obs.snapshot
                waiting = snap.ped_waiting  # () at an intersection without crosswalks
                people = (
                    sum(left + right for left, right in waiting) if waiting and pedestrians else 0
                )
                ped_divisor = degree if per_person else 2 * degree
                reward = -(w1 * local / degree + w2 * queues / degree + w3 * people / ped_divisor)
                # _record_step
                run.reward_sum += reward
                run.reward_steps += 1
                run.discounted.add(reward)
                day_reward += reward
                day_steps += 1
                if run.clock is not None:
                    run.clock.update(time, snap.signal_state)
                if time - run.last_decision >= interval and obs.signal.may_switch:
                    plan = self._downstream.get(tls_id)
                    messages = self._inbox(tls_id, time) if plan is None else ()
                    proposals[tls_id] = self._decide_now(run, obs, messages, time, plan)
        finally:
            self._day_reward, self._day_steps = day_reward, day_steps
            counts = self._counts
            counts["neighbour_steps"] += neighbour_steps
            counts["stale_neighbour_steps"] += stale_steps
            counts["local_only_steps"] += local_only_steps
        return proposals

    def _neighbour_loads(
        self, plan: DownstreamPlan, snapshot: IntersectionSnapshot, time: float
    ) -> tuple[int, ...] | None:
        """What the phase state would read from :meth:`_inbox`'s messages, in place."""
        fresh = [self._fresh(sender, time) for sender in plan.senders]
        return plan.downstream(snapshot, [s.snapshot if s is not None else None for s in fresh])

    def _fresh(self, sender: str, time: float) -> _Status | None:
        """``sender``'s latest status on the board, unless older than the messages' max age."""
        assert self._board is not None
        status = self._board.get(sender)
        return status if status is not None and time - status.sent_at <= self._max_age_s else None

    def _inbox(self, tls_id: str, time: float) -> tuple[NeighbourMessage, ...]:
        """What the bus's inbox would hold for ``tls_id``: the latest message of every
        intersection that sends to it, by sender, if not too old."""
        compact = self.settings.state != "queues"
        fresh = (self._fresh(sender, time) for sender in self._senders_to.get(tls_id, ()))
        return tuple(status.message(compact) for status in fresh if status is not None)

    def _count_fresh(self, inter: Intersection, messages: tuple[NeighbourMessage, ...]) -> None:
        self._count_neighbour_step(
            inter, len({m.sender for m in messages if m.sender in inter.neighbours})
        )

    def _count_neighbour_step(self, inter: Intersection, fresh: int) -> None:
        """Steps on which some neighbour's message had aged out, or every one had (the
        reward's neighbour term then has nothing: local terms only); ``fresh``: how many
        neighbours' messages arrived in time."""
        counts = self._counts
        counts["neighbour_steps"] += 1
        if fresh < len(inter.neighbours):
            counts["stale_neighbour_steps"] += 1
            if fresh == 0:
                counts["local_only_steps"] += 1

    def _decide_queues(self, run: _AgentRun, obs: Observation) -> int:
        """The paper's form: S_i of IV-B, mean reward over the interval, γ per decision."""
        state = self.encoder.encode(run.intersection, obs.snapshot, obs.signal.action)
        legal = obs.signal.legal_next or (obs.signal.action,)
        coarse_state = self._coarse_state(run, obs)
        if run.state is not None and not self.settings.greedy:
            mean_reward = run.reward_sum / max(1, run.reward_steps)
            run.agent.learn(run.state, run.action, mean_reward, state, legal)
            if run.coarse is not None and run.coarse_state is not None and coarse_state is not None:
                run.coarse.learn(run.coarse_state, run.action, mean_reward, coarse_state, legal)
        actor, actor_state = run.agent, state
        if (
            run.coarse is not None
            and coarse_state is not None
            and (run.agent.table.state_visits(state) < self.settings.backoff_visits)
        ):
            actor, actor_state = run.coarse, coarse_state
        action = actor.act(
            actor_state, legal, explore=not self.settings.greedy, unseen_default=obs.signal.action
        )
        self._counts["decisions"] = self._counts.get("decisions", 0) + 1
        run.state, run.action, run.coarse_state = state, action, coarse_state
        return action

    def _decide_compact(
        self, run: _AgentRun, obs: Observation, messages: tuple[NeighbourMessage, ...]
    ) -> int:
        """Compact state, semi-MDP update, max-pressure where the state is unfamiliar."""
        s = self.settings
        assert run.action_set is not None and run.clock is not None
        decision: Decision = encode_compact(
            s.compact, run.intersection, run.action_set, obs.snapshot, obs.signal,
            messages=messages, last_green=run.clock.last_green,
        )  # fmt: skip
        agent = run.agent
        if run.state is not None and not s.greedy:
            reward, discount = self._interval_return(run)
            agent.learn(run.state, run.action, reward, decision.state, decision.legal,
                        discount=discount)  # fmt: skip
        counts = self._counts
        counts["decisions"] += 1
        visits = agent.table.visits(decision.state)
        real_of = invert(decision.frame)
        canonical: int | None = None
        if int(visits.sum()) < s.fallback_visits:
            canonical = self._explore_unfamiliar(decision.legal)
        elif s.greedy:
            tried = [b for b in decision.legal if visits[b] > 0]
            if tried:  # never pick an action this state has not tried: its Q is a guess
                canonical = agent.act(decision.state, tried, explore=False)
        else:
            canonical = agent.act(decision.state, decision.legal, explore=True)
        if canonical is None:
            counts["fallback"] += 1
            action = decision.fallback
            canonical = decision.frame[action]
        else:
            action = real_of[canonical]
        run.state, run.action = decision.state, canonical
        return action

    def _decide_phase(
        self,
        run: _AgentRun,
        obs: Observation,
        messages: tuple[NeighbourMessage, ...],
        time: float,
        plan: DownstreamPlan | None = None,
    ) -> int:
        """Phase-competition state (control/phase_state.py): Q(s, b) = V(σ) + A(k_b)."""
        s = self.settings
        assert run.phase_encoder is not None and run.clock is not None
        assert run.action_set is not None
        assert run.situation is not None
        downstream: tuple[int, ...] | None = None  # the outgoing lanes' loads, as reported
        if s.phase.neighbour_downstream:
            if plan is not None:
                downstream = self._neighbour_loads(plan, obs.snapshot, time)
            elif messages:
                downstream = downstream_from_messages(run.intersection, obs.snapshot, messages)
        choices: PhaseChoices = run.phase_encoder.encode(
            obs.snapshot, obs.signal, downstream=downstream, last_green=run.clock.last_green
        )
        agent, table, v_table = run.agent, run.agent.table, run.situation.table
        # plain lists: a handful of values, read at every decision (numpy only to choose)
        values = [table.value(k, 0) for k in choices.keys]
        if run.state is not None and run.situation_key is not None and not s.greedy:
            reward, discount = self._interval_return(run)
            best_next = v_table.value(choices.situation, 0) + max(values)
            previous_a = table.value(run.state, 0)
            previous_v = v_table.value(run.situation_key, 0)
            error = reward + discount * best_next - (previous_v + previous_a)
            agent.learn_toward(run.state, 0, previous_a + error)
            run.situation.learn_toward(run.situation_key, 0, previous_v + error)
            values = [table.value(k, 0) for k in choices.keys]
        counts = self._counts
        counts["decisions"] += 1
        visits = [table.visit_count(k, 0) for k in choices.keys]
        chosen: int | None = None  # position in choices.candidates
        positions = list(range(len(choices.candidates)))
        if min(visits) < s.fallback_visits:
            chosen = self._explore_unfamiliar(positions)
        elif s.greedy:
            tried = [i for i in positions if visits[i] > 0]
            if tried:  # the best valued; among equals (the same key) max-pressure's pick
                top = max(values[i] for i in tried)
                best = [i for i in tried if values[i] == top]
                chosen = choices.max_pressure_among(best, obs.signal.action, len(run.action_set))
        else:
            exploration = agent.exploration
            if isinstance(exploration, EpsilonGreedy):  # the default: no arrays to make
                chosen = exploration.choose_among(values, agent.decisions, agent.rng)
            else:
                chosen = exploration.choose(
                    np.array(values), np.array(visits, dtype=np.int64), positions,
                    agent.decisions, agent.rng,
                )  # fmt: skip
            agent.decisions += 1
        if chosen is None:
            counts["fallback"] += 1
            chosen = choices.candidates.index(choices.fallback)
        run.state, run.action, run.situation_key = choices.keys[chosen], 0, choices.situation
        return choices.candidates[chosen]

    def _interval_return(self, run: _AgentRun) -> tuple[float, float]:
        """(reward, discount of the next value) for the interval since the last decision:
        the semi-MDP's discounted sum and γ^τ, or the mean reward and γ per decision."""
        s = self.settings
        if s.semi_mdp:
            return run.discounted.total, s.gamma**run.discounted.steps
        return run.discounted.mean(), s.gamma

    def _explore_unfamiliar(self, options: Sequence[int]) -> int | None:
        """At an unfamiliar decision (counted): while training, with probability ε one of
        ``options`` at random (counted); otherwise None, i.e. the max-pressure fallback."""
        self._counts["unfamiliar"] += 1
        rng = self._explore_rng
        if not self.settings.greedy and rng is not None and rng.random() < self._epsilon_today:
            self._counts["explored"] += 1
            return uniform_pick(options, rng)
        return None

    def end_day(self) -> None:
        self.days_completed += 1

    def start_at_day(self, day: int) -> None:
        """The next day simulated is training day ``day`` (0-based): its ε."""
        self.days_completed = day

    # -- learning curve and persistence ------------------------------------------------------
    def stats(self) -> dict[str, object]:
        """Decisions of the day just simulated, the share taken in unfamiliar states and by
        the max-pressure fallback, and how the tables are visited (for run.json)."""
        counts = dict(self._counts)
        n = max(1, counts.get("decisions", 0))
        tables = {id(run.agent.table): run.agent.table for run in self._agents.values()}
        visits = [
            table.state_visits(state) for table in tables.values() for state in table.states()
        ]
        return {
            **counts,
            "unfamiliar_share": round(counts.get("unfamiliar", 0) / n, 4),
            "fallback_share": round(counts.get("fallback", 0) / n, 4),
            "local_only_share": round(
                counts.get("local_only_steps", 0) / max(1, counts.get("neighbour_steps", 0)), 4
            ),
            "epsilon": 0.0 if self.settings.greedy else self._epsilon_today,
            "tables": len(tables),
            "states": len(visits),
            "median_state_visits": float(np.median(visits)) if visits else 0.0,
            "mean_state_visits": round(float(np.mean(visits)), 2) if visits else 0.0,
        }

    def mean_reward(self) -> float:
        """Mean per-step, per-intersection reward of the day just simulated."""
        return self._day_reward / self._day_steps if self._day_steps else float("nan")

    def _policy_agents(self) -> dict[str, QAgent]:
        agents = {tls_id: run.agent for tls_id, run in self._agents.items()}
        for tls_id, run in self._agents.items():
            if run.coarse is not None:
                agents[f"{tls_id}#coarse"] = run.coarse
            if run.situation is not None:
                agents[f"{tls_id}#situation"] = run.situation
        return agents

    def _policy_encoder(self) -> dict[str, object]:
        if self.settings.state == "phase":
            return {**self.settings.phase.to_dict(), "share": self.settings.share}
        if self.settings.state == "compact":
            return {**self.settings.compact.to_dict(), "share": self.settings.share}
        return {**self.encoder.to_dict(), "backoff_visits": self.settings.backoff_visits}

    def save_policy(self, path: Path) -> None:
        save_policy(
            path,
            self._policy_agents(),
            action_set=self._action_set_name,
            state_encoder=self._policy_encoder(),
            extra={
                "controller": self.name,
                "days": self.days_completed,
                "network": self._network_signatures(),
            },
        )

    def _network_signatures(self) -> dict[str, str]:
        """Per intersection, a digest of what its agent's values mean: its signal links and
        its action set's greens (a policy is refused on a network where they differ)."""
        return {
            tls_id: network_signature(run.intersection, run.action_set)
            for tls_id, run in self._agents.items()
            if run.action_set is not None
        }

    def load_policy(self, path: Path) -> None:
        """Start from a saved policy (checked against this run when the agents exist)."""
        load_policy(path)  # fail early on a missing or malformed file
        self._pending_policy = Path(path)

    # -- internals ---------------------------------------------------------------------------
    def _create_agents(
        self, network: NetworkModel, action_sets: Mapping[str, ActionSet], seed: int
    ) -> None:
        s = self.settings
        rngs = spawn_rngs(seed, network.ids)
        coarse_rngs = spawn_rngs(seed + 1_000_003, network.ids)

        shared: dict[str, QTable] = {}

        def new_agent(n_actions: int, rng: np.random.Generator, group: str = "") -> QAgent:
            table = None
            if group:
                table = shared.setdefault(group, QTable(n_actions))
            return QAgent(
                n_actions,
                exploration=self._exploration(s.epsilon_on_day(0)),
                rng=rng,
                learning_rate=make_learning_rate(
                    s.alpha_schedule, alpha0=s.alpha0, floor=s.alpha_floor
                ),
                gamma=s.gamma,
                table=table,
            )

        compact = s.state != "queues"
        for tls_id in network.ids:
            n = len(action_sets[tls_id])
            group = share_key(network[tls_id], action_sets[tls_id]) if compact and s.share else ""
            situation = None
            if s.state == "phase":  # one value per candidate key, whatever the junction
                n, group = 1, "phase" if s.share else ""
                situation = new_agent(1, coarse_rngs[tls_id], f"{group}#situation" if group else "")
            coarse = (
                new_agent(n, coarse_rngs[tls_id]) if s.backoff_visits > 0 and not compact else None
            )
            self._agents[tls_id] = _AgentRun(
                agent=new_agent(n, rngs[tls_id], group),
                intersection=network[tls_id],
                coarse=coarse,
                situation=situation,
                action_set=action_sets[tls_id],
                group=group,
                phase_encoder=(
                    PhaseEncoder(s.phase, network[tls_id], action_sets[tls_id])
                    if s.state == "phase"
                    else None
                ),
            )
        names = sorted({a.name for a in action_sets.values()})
        self._action_set_name = "+".join(names)
        if self._pending_policy is not None:
            policy = load_policy(self._pending_policy)
            policy.require_network(self._network_signatures())
            policy.require(self._action_set_name, self._policy_encoder())
            policy.install(self._policy_agents())
            self._pending_policy = None
            self._relink_shared_tables()

    def _relink_shared_tables(self) -> None:
        """A policy file stores a shared table once per member: make them one again."""
        first: dict[str, QTable] = {}
        for run in self._agents.values():
            if run.group:
                run.agent.table = first.setdefault(run.group, run.agent.table)
                if run.situation is not None:
                    key = f"{run.group}#situation"
                    run.situation.table = first.setdefault(key, run.situation.table)

    def _exploration(self, epsilon: float) -> Exploration:
        s = self.settings
        return make_exploration(
            s.exploration, epsilon=epsilon, temperature=s.temperature, ucb_c=s.ucb_c,
            scaled=s.scaled_exploration,
        )  # fmt: skip

    def _coarse_state(self, run: _AgentRun, obs: Observation) -> tuple[int, ...] | None:
        if run.coarse is None:
            return None
        return self._coarse_encoder.encode(run.intersection, obs.snapshot, obs.signal.action)

    def _reward(
        self, inter: Intersection, obs: Observation, messages: tuple[NeighbourMessage, ...]
    ) -> float:
        if not self.settings.pedestrians and not self.settings.neighbours:
            return vehicle_queue_reward(inter, obs.snapshot)
        snapshot = obs.snapshot
        if not self.settings.pedestrians:
            snapshot = _without_pedestrians(snapshot)
        return pedestrian_aware_reward(
            inter, snapshot, messages, self.settings.weights, per_person=self.settings.per_person
        )


@dataclass(slots=True)
class _Status:
    """One intersection's latest status (Algorithm 1's broadcast), as a message would carry
    it; the message is made when a neighbour first reads it."""

    sent_at: float
    mean_queue: float  # T_j
    action: int
    snapshot: IntersectionSnapshot
    intersection: Intersection
    _message: NeighbourMessage | None = None

    def message(self, with_loads: bool) -> NeighbourMessage:
        if self._message is None:
            loads = SenderLoads(self.intersection, self.snapshot) if with_loads else ()
            self._message = NeighbourMessage(
                self.snapshot.tls_id, self.sent_at, self.mean_queue, self.action, loads
            )
        return self._message


def _senders_to(network: NetworkModel) -> dict[str, tuple[str, ...]]:
    """Per intersection, the intersections that send it their status (those that list it as
    a neighbour), sorted: the order the bus's inbox returns their messages in."""
    senders: dict[str, set[str]] = {}
    for tls_id in network.ids:
        for neighbour in network[tls_id].neighbours:
            if neighbour != tls_id:
                senders.setdefault(neighbour, set()).add(tls_id)
    return {tls_id: tuple(sorted(found)) for tls_id, found in senders.items()}


def _without_pedestrians(snapshot: IntersectionSnapshot) -> IntersectionSnapshot:
    return replace(snapshot, ped_waiting=tuple((0, 0) for _ in snapshot.ped_waiting))


PAPER_BINS = "0,1,3,6,10"


def from_options(options: ControllerOptions, *, pedestrians: bool) -> QLearningSettings:
    """The settings of ``maql`` (pedestrians) or ``marl`` from the command-line options.

    ``options.paper_literal`` gives the paper's own settings (section V): its S_i with five
    bins per queue and both crosswalk ends, γ = 0.5 per decision, ε = 0.3 throughout, α0 = 0.5
    decaying per visit, no sharing and no fallback.
    """
    weights = options.reward_weights
    if options.paper_literal:
        return QLearningSettings(
            pedestrians=pedestrians,
            neighbours=pedestrians,
            weights=weights,
            exploration=options.exploration,
            epsilon=0.3,
            decision_interval_s=options.decision_interval_s,
            greedy=options.greedy,
            message_max_age_periods=options.message_max_age,
            vehicle_bins=parse_bin_edges(PAPER_BINS),
            pedestrian_bins=parse_bin_edges(PAPER_BINS),
            pedestrian_ends=True,
            state="queues",
        )
    semi_mdp = options.semi_mdp
    gamma = options.gamma if options.gamma is not None else (0.95 if semi_mdp else 0.5)
    phase = PhaseStateSettings(
        pedestrians=pedestrians,
        advantage_edges=(-4.0, 0.0, 4.0),
        long_wait_s=options.long_wait_s,
        elapsed_bins=(0.0, 10.0, 30.0),
        neighbour_downstream=pedestrians,
        ped_pressure=options.ped_pressure if pedestrians else 0.0,
    )
    compact = CompactStateSettings(
        pedestrians=pedestrians,
        pressure=options.pressure_state,
        pressure_edges=options.pressure_bin_edges,
        long_wait_s=options.long_wait_s,
        elapsed_bins=(0.0, 10.0, 30.0) if options.elapsed_state else (),
        neighbour_downstream=pedestrians,  # marl has no messages: its local detector's count
        ped_pressure=options.ped_pressure if pedestrians else 0.0,
    )
    return QLearningSettings(
        pedestrians=pedestrians,
        neighbours=pedestrians,
        weights=weights,
        exploration=options.exploration,
        epsilon=options.epsilon,
        decision_interval_s=options.decision_interval_s,
        greedy=options.greedy,
        message_max_age_periods=options.message_max_age,
        vehicle_bins=options.vehicle_bins,
        pedestrian_bins=options.pedestrian_bins,
        pedestrian_ends=options.ped_ends,
        backoff_visits=options.backoff_visits if pedestrians else 0,
        gamma=gamma,
        state=options.learner_state,
        compact=compact,
        phase=phase,
        share=options.share,
        semi_mdp=semi_mdp,
        alpha_floor=options.alpha_floor,
        epsilon_final=options.epsilon_final,
        epsilon_decay_days=options.epsilon_decay_days,
        scaled_exploration=options.scaled_exploration,
        temperature=options.temperature,
        ucb_c=options.ucb_c,
        fallback_visits=options.fallback_visits,
        per_person=options.per_person and pedestrians,
    )


def maql(options: ControllerOptions) -> QLearningController:
    """The paper's method: pedestrians and neighbours, equation (1)."""
    return QLearningController("maql", from_options(options, pedestrians=True))


def marl(options: ControllerOptions) -> QLearningController:
    """The paper's baseline [8]: independent, vehicle-only Q-learning (same shield)."""
    return QLearningController("marl", from_options(options, pedestrians=False))

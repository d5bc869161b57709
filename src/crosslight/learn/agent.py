"""One tabular Q-learning agent per intersection (Algorithm 1), with its own random stream."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from crosslight.learn.exploration import Exploration, Greedy
from crosslight.learn.qtable import QTable, State
from crosslight.learn.schedules import ConstantRate, LearningRate

DEFAULT_GAMMA = 0.5  # section V


def spawn_rngs(seed: int, ids: Sequence[str]) -> dict[str, np.random.Generator]:
    """An independent generator per id, from ``SeedSequence(seed).spawn`` in sorted-id order.

    Sorting makes each intersection's stream depend only on the seed and the set of ids, not
    on the order the network happened to list them in.
    """
    ordered = sorted(set(ids))
    children = np.random.SeedSequence(seed).spawn(len(ordered))
    return {
        tls_id: np.random.Generator(np.random.PCG64(child))
        for tls_id, child in zip(ordered, children, strict=True)
    }


class QAgent:
    """Q-table, exploration, α schedule, γ and random stream of one intersection.

    ``decisions`` counts calls to :meth:`act` (it drives ε/temperature schedules) and
    ``updates`` counts calls to :meth:`learn` (it drives time-decayed α).
    """

    def __init__(
        self,
        n_actions: int,
        *,
        exploration: Exploration,
        rng: np.random.Generator,
        learning_rate: LearningRate | None = None,
        gamma: float = DEFAULT_GAMMA,
        table: QTable | None = None,
    ) -> None:
        if not 0.0 <= gamma < 1.0:
            raise ValueError(f"discount γ must be in [0, 1), got {gamma}")
        if table is not None and table.n_actions != n_actions:
            raise ValueError(f"table has {table.n_actions} actions, agent {n_actions}")
        self.n_actions = n_actions
        self.exploration = exploration
        self.rng = rng
        self.learning_rate: LearningRate = learning_rate or ConstantRate(0.5)
        self.gamma = gamma
        self.table = table if table is not None else QTable(n_actions)
        self.decisions = 0
        self.updates = 0
        self._greedy = Greedy()

    def act(
        self,
        state: State,
        legal: Sequence[int],
        *,
        explore: bool = True,
        unseen_default: int | None = None,
    ) -> int:
        """An action among ``legal`` for ``state``.

        With ``explore=False`` the choice is greedy; if the state was never learned and
        ``unseen_default`` is legal, that is returned instead of a random pick among the
        all-zero row (e.g. keep the current green rather than jump at random:
        docs/benchmarks.md, RESCO maps).
        """
        if (
            not explore
            and unseen_default is not None
            and unseen_default in legal
            and state not in self.table
        ):
            return unseen_default
        strategy = self.exploration if explore else self._greedy
        action = strategy.choose(
            self.table.values(state), self.table.visits(state), legal, self.decisions, self.rng
        )
        if explore:
            self.decisions += 1
        return action

    def learn(
        self,
        state: State,
        action: int,
        reward: float,
        next_state: State,
        legal_next: Sequence[int] | None = None,
        *,
        discount: float | None = None,
    ) -> None:
        """Q(s,a) ← (1−α)Q(s,a) + α(R + γ·max_{a'∈legal_next} Q(s',a')) (section III).

        The max runs over the actions the shield will allow next, when given: an action that
        can never follow is no part of the value of ``next_state``. ``discount`` replaces γ
        for this update (the semi-MDP's γ^τ, :mod:`crosslight.learn.semi_mdp`).
        """
        if not math.isfinite(reward):
            raise ValueError(f"reward must be finite, got {reward}")
        factor = self.gamma if discount is None else discount
        if not 0.0 <= factor < 1.0:
            raise ValueError(f"discount must be in [0, 1), got {factor}")
        target = reward + factor * self.table.max_value(next_state, legal_next)
        visits = self.table.visit_count(state, action) + 1
        # ``step`` counts earlier updates, so a time-decayed α starts exactly at α0.
        alpha = self.learning_rate(visits, self.updates)
        self.table.update(state, action, target, alpha)
        self.updates += 1

    def learn_toward(self, state: State, action: int, target: float) -> None:
        """Q(s,a) ← (1−α)Q(s,a) + α·target, for a target the caller built (the phase state's
        best next candidate lives under other keys: control/phase_state.py)."""
        if not math.isfinite(target):
            raise ValueError(f"target must be finite, got {target}")
        visits = self.table.visit_count(state, action) + 1
        alpha = self.learning_rate(visits, self.updates)
        self.table.update(state, action, target, alpha)
        self.updates += 1

    def counters(self) -> dict[str, int]:
        return {"decisions": self.decisions, "updates": self.updates}

    def rng_state(self) -> dict[str, Any]:
        """The generator's state (JSON-friendly), so a saved run can continue reproducibly."""
        return dict(self.rng.bit_generator.state)

    def restore(
        self,
        table: QTable,
        decisions: int,
        updates: int,
        rng_state: dict[str, Any] | None = None,
    ) -> None:
        """Continue from a saved table and counters (and random stream, when given)."""
        if table.n_actions != self.n_actions:
            raise ValueError(f"table has {table.n_actions} actions, agent {self.n_actions}")
        self.table = table
        self.decisions = decisions
        self.updates = updates
        if rng_state is not None:
            self.rng.bit_generator.state = rng_state

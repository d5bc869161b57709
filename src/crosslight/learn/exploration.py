"""The three exploration strategies of section III, plus greedy for evaluation.

Each chooses only among the ``legal`` actions it is given: the shield's legal successors
(section IV-E.1) are applied *before* choosing, so the paper's "do … while the action
constraint is not met" loop of Algorithm 1 never has to repeat. Every choice draws from the
caller's ``numpy.random.Generator``; nothing uses global random state.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from functools import partial
from typing import Protocol

import numpy as np
import numpy.typing as npt

from crosslight.errors import ConfigError
from crosslight.learn.schedules import Constant, LinearDecay, Schedule

IntArray = npt.NDArray[np.int64]


def _legal_index(legal: Sequence[int], n_actions: int) -> IntArray:
    """:func:`_legal_list` as an array, for the strategies that compute on it."""
    return np.asarray(_legal_list(legal, n_actions), dtype=np.int64)


def _argmax_random_tie(
    scores: npt.NDArray[np.float64], legal: IntArray, rng: np.random.Generator
) -> int:
    """The legal action with the highest score; ties broken uniformly at random.

    Random tie-breaking matters: an all-zero row (an unseen state) would otherwise always map
    to the lowest action index and starve the others (docs/benchmarks.md, RESCO maps).
    """
    best = np.flatnonzero(scores == scores.max())
    return int(legal[best[0] if best.size == 1 else rng.choice(best)])


def uniform_pick(options: Sequence[int], rng: np.random.Generator) -> int:
    """One of ``options`` uniformly at random: ``int(rng.choice(options))``, the same value and
    the same draw from ``rng`` (a test checks both), without ``choice``'s conversion of the
    options to an array (about 5 µs against 1 µs: a learner draws thousands of times a
    simulated hour)."""
    return int(options[int(rng.integers(0, len(options)))])


def _legal_list(legal: Sequence[int], n_actions: int) -> list[int]:
    """The legal actions, checked: none is an error, as is one outside 0..n_actions-1."""
    if len(legal) == 0:
        raise ValueError("no legal action to choose from")
    index = [int(a) for a in legal]
    if min(index) < 0 or max(index) >= n_actions:
        raise ValueError(f"legal actions {tuple(legal)} outside 0..{n_actions - 1}")
    return index


def _best_of(q_values: npt.NDArray[np.float64], legal: list[int], rng: np.random.Generator) -> int:
    """:func:`_argmax_random_tie` over ``q_values[legal]`` on plain floats: the same action and
    the same draws from ``rng`` (a test checks both), without numpy's per-call cost on a
    handful of values (a learner chooses thousands of times a simulated hour)."""
    row = q_values.tolist()
    return legal[_best_position([row[a] for a in legal], rng)]


def _best_position(scores: Sequence[float], rng: np.random.Generator) -> int:
    """The position of the highest of ``scores``; ties broken uniformly at random."""
    top = max(scores)
    best = [k for k, v in enumerate(scores) if v == top]
    return best[0] if len(best) == 1 else uniform_pick(best, rng)


class Exploration(Protocol):
    """Chooses an action from Q(s, ·) and N(s, ·) among the legal actions."""

    @property
    def name(self) -> str: ...

    def choose(
        self,
        q_values: npt.NDArray[np.float64],
        visits: npt.NDArray[np.int64],
        legal: Sequence[int],
        step: int,
        rng: np.random.Generator,
    ) -> int:
        """``step`` counts the agent's earlier decisions (drives ε/temperature schedules)."""
        ...


@dataclass(frozen=True)
class Greedy:
    """argmax over legal actions, ties broken at random: for evaluation."""

    name: str = field(default="greedy", init=False)

    def choose(
        self,
        q_values: npt.NDArray[np.float64],
        visits: npt.NDArray[np.int64],
        legal: Sequence[int],
        step: int,
        rng: np.random.Generator,
    ) -> int:
        return _best_of(q_values, _legal_list(legal, q_values.shape[0]), rng)


@dataclass(frozen=True)
class EpsilonGreedy:
    """With probability ε a uniformly random legal action, else the greedy one (ε = 0.3, §V).

    The greedy action is therefore chosen with probability 1 − ε + ε/|legal|.
    """

    epsilon: Schedule = field(default_factory=partial(Constant, 0.3))
    name: str = field(default="eps", init=False)

    def choose(
        self,
        q_values: npt.NDArray[np.float64],
        visits: npt.NDArray[np.int64],
        legal: Sequence[int],
        step: int,
        rng: np.random.Generator,
    ) -> int:
        index = _legal_list(legal, q_values.shape[0])
        if rng.random() < self.epsilon(step):
            return uniform_pick(index, rng)
        return _best_of(q_values, index, rng)

    def choose_among(self, values: Sequence[float], step: int, rng: np.random.Generator) -> int:
        """:meth:`choose` with every one of ``values`` legal, on plain floats: the position
        ``choose(np.array(values), …, range(len(values)), step, rng)`` returns, with the same
        draws (a test checks both), for a learner that has its values as a list."""
        if not values:
            raise ValueError("no legal action to choose from")
        if rng.random() < self.epsilon(step):
            return int(rng.integers(0, len(values)))  # uniform_pick over range(len(values))
        return _best_position(values, rng)


def q_spread(q_values: npt.NDArray[np.float64], legal: Sequence[int]) -> float:
    """max − min of Q(s, ·) over the legal actions: the scale exploration is measured in."""
    row = q_values[_legal_index(legal, q_values.shape[0])]
    return float(row.max() - row.min())


@dataclass(frozen=True)
class Boltzmann:
    """Softmax over legal actions: P(a) ∝ exp(Q(s,a)/τ), τ from a temperature schedule.

    With ``scaled`` the temperature is relative to the spread of the legal Q-values
    (τ·(max Q − min Q)): a fixed τ = 1 on Q-values of tens (queues summed over seconds) is
    near-greedy on one state and near-uniform on another; relative, τ means the same
    everywhere (τ = 0.25: the worst action is e^-4 ≈ 2 % as likely as the best).
    """

    temperature: Schedule = field(default_factory=partial(Constant, 1.0))
    scaled: bool = False
    name: str = field(default="boltzmann", init=False)

    def probabilities(
        self, q_values: npt.NDArray[np.float64], legal: Sequence[int], step: int
    ) -> npt.NDArray[np.float64]:
        """P(a) for each action of ``legal``, in that order."""
        index = _legal_index(legal, q_values.shape[0])
        tau = self.temperature(step)
        if not tau > 0.0:
            raise ValueError(f"Boltzmann temperature must be > 0, got {tau}")
        if self.scaled:
            spread = q_spread(q_values, legal)
            if spread <= 0.0:
                return np.full(len(index), 1.0 / len(index))
            tau *= spread
        # Subtracting the max keeps exp() finite however large |Q|/τ grows.
        logits = q_values[index] / tau
        weights = np.exp(logits - logits.max())
        probs: npt.NDArray[np.float64] = weights / weights.sum()
        return probs

    def choose(
        self,
        q_values: npt.NDArray[np.float64],
        visits: npt.NDArray[np.int64],
        legal: Sequence[int],
        step: int,
        rng: np.random.Generator,
    ) -> int:
        index = _legal_index(legal, q_values.shape[0])
        return int(rng.choice(index, p=self.probabilities(q_values, legal, step)))


@dataclass(frozen=True)
class UCB:
    """Equation (2): argmax_a Q(s,a) + c·sqrt(2 log t / N(s,a)), untried legal actions first.

    ``t`` is N(s) = Σ_a N(s,a), the visits of this state (a bandit per state); ``c = 1`` is
    the paper's form. Untried actions are tried in random order before the bound applies.
    With ``scaled`` the bonus is c·(max Q − min Q over legal actions): c = 1 on Q-values of
    tens would otherwise be no exploration at all, and on Q-values below 1 nearly uniform.
    """

    c: float = 1.0
    scaled: bool = False
    name: str = field(default="ucb", init=False)

    def __post_init__(self) -> None:
        if not (math.isfinite(self.c) and self.c >= 0.0):
            raise ConfigError(f"UCB coefficient must be >= 0, got {self.c!r}")

    def scores(
        self,
        q_values: npt.NDArray[np.float64],
        visits: npt.NDArray[np.int64],
        legal: Sequence[int],
    ) -> npt.NDArray[np.float64]:
        """The bound of eq. (2) for each action of ``legal`` (+inf for untried ones)."""
        index = _legal_index(legal, q_values.shape[0])
        n = visits[index].astype(np.float64)
        t = max(float(visits.sum()), 1.0)
        with np.errstate(divide="ignore"):
            bonus = np.where(n > 0, np.sqrt(2.0 * math.log(t) / np.maximum(n, 1.0)), np.inf)
        c = self.c * q_spread(q_values, legal) if self.scaled else self.c
        result: npt.NDArray[np.float64] = q_values[index] + c * np.where(n > 0, bonus, 0.0)
        return np.where(n > 0, result, np.inf)

    def choose(
        self,
        q_values: npt.NDArray[np.float64],
        visits: npt.NDArray[np.int64],
        legal: Sequence[int],
        step: int,
        rng: np.random.Generator,
    ) -> int:
        index = _legal_index(legal, q_values.shape[0])
        return _argmax_random_tie(self.scores(q_values, visits, legal), index, rng)


EXPLORATIONS = ("eps", "boltzmann", "ucb", "greedy")


def make_exploration(
    name: str,
    *,
    epsilon: float = 0.3,
    final_epsilon: float | None = None,
    temperature: float = 1.0,
    final_temperature: float | None = None,
    decay_steps: int = 10_000,
    ucb_c: float = 1.0,
    scaled: bool = False,
) -> Exploration:
    """The strategy called ``name`` (eps, boltzmann, ucb, greedy), with validated settings.

    ``final_epsilon`` / ``final_temperature`` make ε / τ decay linearly over ``decay_steps``
    decisions; left out, they stay constant. ``scaled``: Boltzmann's τ and UCB's c are
    relative to the spread of the legal Q-values.
    """
    key = name.strip().lower()
    if key == "eps":
        for label, value in (("ε", epsilon), ("final ε", final_epsilon)):
            if value is not None and not 0.0 <= value <= 1.0:
                raise ConfigError(f"{label} must be in [0, 1], got {value!r}")
        return EpsilonGreedy(_schedule(epsilon, final_epsilon, decay_steps))
    if key == "boltzmann":
        for label, value in (
            ("temperature", temperature),
            ("final temperature", final_temperature),
        ):
            if value is not None and not (math.isfinite(value) and value > 0.0):
                raise ConfigError(f"Boltzmann {label} must be > 0, got {value!r}")
        return Boltzmann(_schedule(temperature, final_temperature, decay_steps), scaled)
    if key == "ucb":
        return UCB(ucb_c, scaled)
    if key == "greedy":
        return Greedy()
    raise ConfigError(f"unknown exploration {name!r}: use one of {', '.join(EXPLORATIONS)}")


def _schedule(start: float, final: float | None, steps: int) -> Schedule:
    if final is None:
        return Constant(start)
    return LinearDecay(start, final, steps)

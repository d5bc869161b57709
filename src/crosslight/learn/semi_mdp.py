"""Discounting that respects time: the semi-MDP form of the Q-learning target.

A decision commits the signal for a variable time τ: a 5 s extension commits 5 s, a change of
phase commits yellow, all-red, the minimum green and possibly a WALK hold (~20 s). The paper's
update (section III) discounts by γ per *decision*, so 5 s and 20 s count the same. The
semi-MDP target (Bradtke & Duff 1995; Sutton, Precup & Singh 1999) sums the per-second
rewards over the interval, discounted per second, and discounts the next state's value by
γ^τ:

    target = Σ_{k=0}^{τ-1} γ^k r_{t+k}  +  γ^τ · max_{a'} Q(s', a')

Pure functions and one small accumulator; nothing here knows about traffic.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass


def discounted_return(rewards: Iterable[float], gamma: float) -> tuple[float, int]:
    """(Σ_k γ^k r_k, number of rewards) for rewards one second apart."""
    total, weight, n = 0.0, 1.0, 0
    for r in rewards:
        total += weight * r
        weight *= gamma
        n += 1
    return total, n


def smdp_target(reward_sum: float, duration: int, gamma: float, next_value: float) -> float:
    """The semi-MDP target: discounted reward over ``duration`` steps plus γ^τ·V(s')."""
    if duration < 0:
        raise ValueError(f"a decision interval cannot be negative, got {duration}")
    return reward_sum + math.pow(gamma, duration) * next_value


@dataclass
class DiscountedSum:
    """Accumulates Σ γ^k r_k one step at a time (k counts steps since the last decision)."""

    gamma: float
    total: float = 0.0
    steps: int = 0
    plain_sum: float = 0.0  # undiscounted Σ r_k, for the paper's mean-reward form

    def add(self, reward: float) -> None:
        self.total += math.pow(self.gamma, self.steps) * reward
        self.plain_sum += reward
        self.steps += 1

    def mean(self) -> float:
        return self.plain_sum / max(1, self.steps)

    def clear(self) -> None:
        self.total, self.steps, self.plain_sum = 0.0, 0, 0.0

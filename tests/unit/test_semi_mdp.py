"""Semi-MDP discounting, the α floor, the ε schedule over days, scaled exploration."""

from __future__ import annotations

import numpy as np
import pytest

from crosslight.errors import ConfigError
from crosslight.learn.agent import QAgent
from crosslight.learn.exploration import UCB, Boltzmann, EpsilonGreedy, make_exploration
from crosslight.learn.schedules import (
    Constant,
    FlooredRate,
    VisitPowerRate,
    day_epsilon,
    make_learning_rate,
)
from crosslight.learn.semi_mdp import DiscountedSum, discounted_return, smdp_target


def test_discounted_return_and_target() -> None:
    total, n = discounted_return([-1.0, -2.0, -4.0], 0.5)
    assert total == pytest.approx(-1.0 - 1.0 - 1.0) and n == 3
    # a 20 s WALK hold is discounted as 20 s, a 5 s extension as 5 s
    assert smdp_target(-3.0, 20, 0.9, -10.0) == pytest.approx(-3.0 + 0.9**20 * -10.0)
    assert smdp_target(-3.0, 5, 0.9, -10.0) == pytest.approx(-3.0 + 0.9**5 * -10.0)
    with pytest.raises(ValueError):
        smdp_target(0.0, -1, 0.9, 0.0)


def test_discounted_sum_accumulates_step_by_step() -> None:
    acc = DiscountedSum(0.9)
    for r in (-2.0, -2.0, -1.0):
        acc.add(r)
    assert acc.total == pytest.approx(-2.0 - 1.8 - 0.81)
    assert acc.steps == 3 and acc.mean() == pytest.approx(-5.0 / 3)
    acc.clear()
    assert (acc.total, acc.steps, acc.mean()) == (0.0, 0, 0.0)


def test_agent_update_with_a_semi_mdp_discount() -> None:
    agent = QAgent(2, exploration=EpsilonGreedy(), rng=np.random.default_rng(0), gamma=0.5)
    agent.table.update((1,), 0, -10.0, 1.0)  # V(s') = max(-10, 0 for the untried) = 0 ...
    agent.table.update((1,), 1, -20.0, 1.0)  # ... now V(s') = -10
    agent.learn((0,), 0, -3.0, (1,), (0, 1), discount=0.9**10)
    assert agent.table.value((0,), 0) == pytest.approx(0.5 * (-3.0 + 0.9**10 * -10.0))
    with pytest.raises(ValueError):
        agent.learn((0,), 0, -3.0, (1,), discount=1.0)


def test_learning_rate_floor() -> None:
    rate = FlooredRate(VisitPowerRate(0.5, 0.8), 0.05)
    assert rate(1, 0) == pytest.approx(0.5)
    assert rate(10_000, 0) == pytest.approx(0.05)
    assert make_learning_rate("power", floor=0.1)(10_000, 0) == pytest.approx(0.1)
    assert isinstance(make_learning_rate("power"), VisitPowerRate)  # no floor: unchanged
    with pytest.raises(ConfigError):
        FlooredRate(VisitPowerRate(), 2.0)


def test_epsilon_decays_over_training_days() -> None:
    assert [round(day_epsilon(0.3, 0.05, 4, d), 4) for d in range(6)] == [
        0.3, 0.2375, 0.175, 0.1125, 0.05, 0.05,
    ]  # fmt: skip
    assert day_epsilon(0.3, 0.05, 0, 0) == 0.05
    with pytest.raises(ConfigError):
        day_epsilon(0.3, 1.5, 4, 0)


def test_scaled_boltzmann_is_invariant_to_the_scale_of_q() -> None:
    small = np.array([0.0, -1.0, -2.0])
    big = small * 100.0
    b = Boltzmann(Constant(0.25), scaled=True)
    assert b.probabilities(small, [0, 1, 2], 0) == pytest.approx(b.probabilities(big, [0, 1, 2], 0))
    # the worst action is e^-4 as likely as the best
    p = b.probabilities(big, [0, 1, 2], 0)
    assert p[2] / p[0] == pytest.approx(np.exp(-4.0))
    assert b.probabilities(np.zeros(3), [0, 1], 0) == pytest.approx([0.5, 0.5])
    # unscaled, τ = 0.25 on Q-values of hundreds is greedy
    assert Boltzmann(Constant(0.25)).probabilities(big, [0, 1, 2], 0)[0] == pytest.approx(1.0)


def test_scaled_ucb_bonus_follows_the_spread() -> None:
    visits = np.array([4, 4], dtype=np.int64)
    q = np.array([-100.0, -110.0])
    plain, scaled = UCB(1.0), UCB(1.0, scaled=True)
    assert plain.scores(q, visits, [0, 1])[0] - q[0] == pytest.approx(np.sqrt(2 * np.log(8) / 4))
    assert scaled.scores(q, visits, [0, 1])[0] - q[0] == pytest.approx(
        10.0 * np.sqrt(2 * np.log(8) / 4)
    )
    assert np.isinf(scaled.scores(q, np.array([4, 0], dtype=np.int64), [0, 1])[1])
    made = make_exploration("ucb", ucb_c=0.5, scaled=True)
    assert isinstance(made, UCB) and made.scaled and made.c == 0.5

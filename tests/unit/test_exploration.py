"""Choice distributions of ε-greedy, Boltzmann and UCB (eq. 2), restricted to legal actions."""

from __future__ import annotations

from collections import Counter

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from crosslight.errors import ConfigError
from crosslight.learn import (
    UCB,
    Boltzmann,
    Constant,
    EpsilonGreedy,
    Exploration,
    Greedy,
    QAgent,
    make_exploration,
)

N_DRAWS = 20_000


def frequencies(
    strategy: Exploration, q: list[float], legal: tuple[int, ...], visits: list[int] | None = None
) -> dict[int, float]:
    rng = np.random.default_rng(123)
    q_values = np.array(q, dtype=np.float64)
    counts = np.array(visits or [0] * len(q), dtype=np.int64)
    tally = Counter(strategy.choose(q_values, counts, legal, 0, rng) for _ in range(N_DRAWS))
    return {a: tally[a] / N_DRAWS for a in range(len(q))}


def test_epsilon_greedy_picks_greedy_with_probability_1_minus_eps_plus_eps_over_k() -> None:
    # Action 2 has the highest Q but is illegal; among (0, 1, 3) the greedy one is 1.
    freq = frequencies(EpsilonGreedy(Constant(0.3)), [0.0, 5.0, 9.0, 2.0], (0, 1, 3))
    # sd of a frequency near 0.8 over 20 000 draws ≈ 0.003
    assert freq[1] == pytest.approx(1 - 0.3 + 0.3 / 3, abs=0.015)
    assert freq[0] == pytest.approx(0.1, abs=0.015)
    assert freq[3] == pytest.approx(0.1, abs=0.015)
    assert freq[2] == 0.0


def test_greedy_ties_are_broken_at_random() -> None:
    freq = frequencies(Greedy(), [1.0, 1.0, 0.0, 1.0], (0, 1, 2, 3))
    for action in (0, 1, 3):
        assert freq[action] == pytest.approx(1 / 3, abs=0.02)
    assert freq[2] == 0.0


def test_boltzmann_frequencies_follow_the_softmax_over_legal_actions() -> None:
    q = [0.0, 1.0, 5.0, 2.0]
    legal = (0, 1, 3)
    strategy = Boltzmann(Constant(1.0))
    freq = frequencies(strategy, q, legal)
    weights = np.exp([q[a] for a in legal])
    expected = weights / weights.sum()
    for a, p in zip(legal, expected, strict=True):
        assert freq[a] == pytest.approx(p, abs=0.015)
    assert freq[2] == 0.0
    assert strategy.probabilities(np.array(q), legal, 0) == pytest.approx(expected)


def test_boltzmann_temperature_sharpens_and_never_overflows() -> None:
    q = np.array([-1e4, -1e4 + 1.0])
    cold = Boltzmann(Constant(0.01)).probabilities(q, (0, 1), 0)
    hot = Boltzmann(Constant(1e6)).probabilities(q, (0, 1), 0)
    assert np.all(np.isfinite(cold))
    assert cold[1] == pytest.approx(1.0)
    assert hot == pytest.approx([0.5, 0.5], abs=1e-4)


def test_ucb_scores_are_equation_2() -> None:
    q = np.array([1.0, 0.5, 3.0])
    visits = np.array([3, 1, 0])
    scores = UCB().scores(q, visits, (0, 1))
    t = 4.0  # N(s) counts every action of the state
    assert scores == pytest.approx([1.0 + np.sqrt(2 * np.log(t) / 3), 0.5 + np.sqrt(2 * np.log(t))])
    assert UCB().choose(q, visits, (0, 1), 0, np.random.default_rng(0)) == 1
    # An untried legal action always comes first.
    assert UCB().choose(q, visits, (0, 1, 2), 0, np.random.default_rng(0)) == 2


def test_ucb_tries_every_legal_action_once_then_follows_equation_2() -> None:
    rewards = {0: -1.0, 1: -3.0, 3: -2.0}
    legal = (0, 1, 3)
    agent = QAgent(4, exploration=UCB(), rng=np.random.default_rng(5), gamma=0.0)
    first = []
    for _ in range(len(legal)):
        action = agent.act((0,), legal)
        first.append(action)
        agent.learn((0,), action, rewards[action], (0,))
    assert sorted(first) == list(legal)
    for _ in range(50):
        q, n = agent.table.values((0,)), agent.table.visits((0,))
        t = n.sum()
        bound = {a: q[a] + np.sqrt(2 * np.log(t) / n[a]) for a in legal}
        action = agent.act((0,), legal)
        assert bound[action] == pytest.approx(max(bound.values()))
        agent.learn((0,), action, rewards[action], (0,))
    assert agent.table.visits((0,))[2] == 0
    assert agent.table.visits((0,))[0] == max(agent.table.visits((0,)))


def test_decaying_epsilon_ends_greedy() -> None:
    strategy = make_exploration("eps", epsilon=1.0, final_epsilon=0.0, decay_steps=10)
    rng = np.random.default_rng(0)
    q = np.array([0.0, 1.0, 0.0])
    n = np.zeros(3, dtype=np.int64)
    assert {strategy.choose(q, n, (0, 1, 2), 10, rng) for _ in range(200)} == {1}
    assert len({strategy.choose(q, n, (0, 1, 2), 0, rng) for _ in range(200)}) == 3


@settings(max_examples=100, deadline=None)
@given(
    st.sampled_from(["eps", "boltzmann", "ucb", "greedy"]),
    st.lists(st.floats(-100, 100), min_size=6, max_size=6),
    st.lists(st.integers(0, 5), min_size=6, max_size=6),
    st.sets(st.integers(0, 5), min_size=1),
    st.integers(0, 2**32 - 1),
)
def test_only_legal_actions_are_ever_chosen(
    name: str, q: list[float], visits: list[int], legal: set[int], seed: int
) -> None:
    strategy = make_exploration(name)
    rng = np.random.default_rng(seed)
    legal_actions = tuple(sorted(legal))
    q_values, counts = np.array(q), np.array(visits, dtype=np.int64)
    for step in range(10):
        assert strategy.choose(q_values, counts, legal_actions, step, rng) in legal


def test_factory_names_and_errors() -> None:
    assert isinstance(make_exploration("eps"), EpsilonGreedy)
    assert isinstance(make_exploration(" Boltzmann "), Boltzmann)
    assert isinstance(make_exploration("ucb"), UCB)
    assert isinstance(make_exploration("greedy"), Greedy)
    assert make_exploration("eps").epsilon(0) == 0.3  # type: ignore[attr-defined]
    with pytest.raises(ConfigError, match="eps, boltzmann, ucb"):
        make_exploration("softmax")
    with pytest.raises(ConfigError, match="ε"):
        make_exploration("eps", epsilon=1.5)
    with pytest.raises(ConfigError, match="temperature"):
        make_exploration("boltzmann", temperature=0.0)
    with pytest.raises(ConfigError, match="UCB"):
        make_exploration("ucb", ucb_c=-1.0)


def test_empty_or_out_of_range_legal_sets_are_programming_errors() -> None:
    q, n = np.zeros(3), np.zeros(3, dtype=np.int64)
    rng = np.random.default_rng(0)
    with pytest.raises(ValueError, match="no legal action"):
        Greedy().choose(q, n, (), 0, rng)
    with pytest.raises(ValueError, match="outside"):
        EpsilonGreedy().choose(q, n, (0, 3), 0, rng)


@given(
    q=st.lists(st.sampled_from([-2.0, -0.5, 0.0, 0.0, 1.5, 3.0]), min_size=1, max_size=8),
    data=st.data(),
    seed=st.integers(0, 2**16),
)
@settings(max_examples=200, deadline=None)
def test_the_plain_float_choice_is_the_array_one_draw_for_draw(
    q: list[float], data: st.DataObject, seed: int
) -> None:
    from crosslight.learn.exploration import _argmax_random_tie, _best_of, _legal_index

    legal = data.draw(st.lists(st.integers(0, len(q) - 1), min_size=1, unique=True))
    values = np.array(q)
    plain, array = np.random.default_rng(seed), np.random.default_rng(seed)
    for _ in range(5):  # ties (equal values) draw from the generator: the same draws
        index = _legal_index(legal, len(q))
        assert _best_of(values, legal, plain) == _argmax_random_tie(values[index], index, array)
    assert plain.random() == array.random()


@given(
    options=st.lists(st.integers(-5, 50), min_size=1, max_size=12),
    seed=st.integers(0, 2**32 - 1),
)
@settings(max_examples=200, deadline=None)
def test_a_uniform_pick_is_numpys_choice_draw_for_draw(options: list[int], seed: int) -> None:
    """The learners' uniform draw gives what ``rng.choice`` gives and leaves the generator
    where it leaves it: a NumPy release that changed ``choice`` fails here, not in a
    training that silently stops reproducing."""
    from crosslight.learn.exploration import uniform_pick

    ours, numpys = np.random.default_rng(seed), np.random.default_rng(seed)
    for _ in range(4):
        assert uniform_pick(options, ours) == int(numpys.choice(options))
    assert ours.bit_generator.state == numpys.bit_generator.state


@given(
    q=st.lists(st.sampled_from([-2.0, -0.5, 0.0, 0.0, 1.5, 3.0]), min_size=1, max_size=8),
    epsilon=st.sampled_from([0.0, 0.05, 0.3, 1.0]),
    seed=st.integers(0, 2**32 - 1),
)
@settings(max_examples=200, deadline=None)
def test_epsilon_greedy_among_a_list_is_its_array_choice_draw_for_draw(
    q: list[float], epsilon: float, seed: int
) -> None:
    from crosslight.learn.exploration import EpsilonGreedy
    from crosslight.learn.schedules import Constant

    strategy = EpsilonGreedy(Constant(epsilon))
    listed, array = np.random.default_rng(seed), np.random.default_rng(seed)
    visits = np.zeros(len(q), dtype=np.int64)
    for step in range(6):  # ties (equal values) and exploring draws alike
        assert strategy.choose_among(q, step, listed) == strategy.choose(
            np.array(q), visits, range(len(q)), step, array
        )
    assert listed.bit_generator.state == array.bit_generator.state

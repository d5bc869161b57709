"""The PettingZoo environment on real SUMO: PettingZoo's own API test on three maps, masked
random agents never make an illegal proposal, the shield catches unmasked ones, seeding."""

from __future__ import annotations

import os
from typing import Any

import numpy as np
import pytest

pytest.importorskip("pettingzoo")

from pettingzoo.test import parallel_api_test

from crosslight.env import SingleIntersectionEnv, parallel_env
from crosslight.errors import ConfigError
from crosslight.scenarios.base import PedRate

pytestmark = pytest.mark.integration


@pytest.mark.parametrize(
    ("scenario", "rate", "duration"),
    [("grid", "high", 120), ("sunnyvale", "low", 120), ("resco:cologne8", "none", 120)],
)
def test_pettingzoo_parallel_api(scenario: str, rate: str, duration: int) -> None:
    if scenario.startswith("resco:"):
        pytest.importorskip("sumo_rl")
    env = parallel_env(scenario, rate, duration_s=duration, seed=3)
    parallel_api_test(env, num_cycles=1000)
    assert env.shield_summary()["violations"] == 0
    env.close()


def _rollout(masked: bool, seed: int = 3) -> tuple[list[Any], dict[str, Any]]:
    env = parallel_env("grid", "high", duration_s=150, seed=seed, reward="eq1")
    obs, infos = env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    trace: list[Any] = []
    while env.agents:
        actions = {}
        for agent in env.agents:
            legal = np.flatnonzero(infos[agent]["action_mask"])
            assert len(legal) >= 1 and infos[agent]["action_mask"].dtype == np.int8
            assert env.observation_space(agent).contains(obs[agent])
            n = int(env.action_space(agent).n)
            actions[agent] = int(rng.choice(legal) if masked else rng.integers(0, n))
        obs, rewards, _terms, _truncs, infos = env.step(actions)
        trace.append((sorted(actions.items()), sorted(rewards.items())))
    summary = env.shield_summary()
    env.close()
    return trace, summary


def test_masked_random_agents_are_never_illegal_and_the_shield_holds() -> None:
    _trace, summary = _rollout(masked=True)
    assert summary["violations"] == 0
    per = summary["by_intersection"].values()
    assert sum(i["illegal_proposals"] for i in per) == 0
    assert sum(i["switches"] for i in per) > 0  # the agents did change phases


def test_unmasked_choices_are_counted_and_never_shown() -> None:
    _trace, summary = _rollout(masked=False)
    assert summary["violations"] == 0
    assert sum(i["illegal_proposals"] for i in summary["by_intersection"].values()) > 0


def test_same_seed_same_episode() -> None:
    first, _ = _rollout(masked=True, seed=4)
    second, _ = _rollout(masked=True, seed=4)
    assert first == second


def test_single_intersection_gymnasium_env() -> None:
    from gymnasium.utils.env_checker import check_env

    env = SingleIntersectionEnv("grid", "B1", "low", duration_s=60, seed=2, reward="queue")
    check_env(env, skip_render_check=True)
    env.reset(seed=2)
    steps = 0
    done = False
    while not done:
        mask = env.action_masks()
        _obs, reward, terminated, truncated, _info = env.step(int(np.flatnonzero(mask)[0]))
        assert isinstance(reward, float) and not terminated
        done = truncated
        steps += 1
    assert steps == 12  # 60 s in 5 s decisions
    assert env.shield_summary()["violations"] == 0
    env.close()


def test_a_second_open_libsumo_env_is_refused_not_merged() -> None:
    """libsumo holds one simulation per process: a second env's reset would otherwise take
    over the first one's simulation without a word."""
    first = parallel_env("grid", "low", duration_s=60, seed=1)
    second = parallel_env("grid", "low", duration_s=60, seed=2)
    try:
        first.reset(seed=1)
        for _ in range(3):
            first.step({})
        with pytest.raises(ConfigError, match="backend='traci'"):
            second.reset(seed=2)
        first.step({})  # the first goes on, in its own simulation
        first.close()
        second.reset(seed=2)  # free again
        second.step({})
    finally:
        first.close()
        second.close()


def test_render_and_argument_handling(monkeypatch: pytest.MonkeyPatch) -> None:
    with pytest.raises(ConfigError, match="render_mode"):
        parallel_env("grid", render_mode="rgb_array")
    with pytest.raises(ConfigError, match="reward"):
        parallel_env("grid", reward="speed")
    with pytest.raises(ConfigError, match="agents"):
        parallel_env("grid", agents=["Z9"])
    # the pedestrian rate as run and compare take it: high by default, none on a
    # vehicle-only map, where another rate is refused
    assert parallel_env("grid", duration_s=60).settings.ped_rate is PedRate.HIGH
    assert parallel_env("resco:cologne1", duration_s=60).settings.ped_rate is PedRate.NONE
    with pytest.raises(ConfigError, match="vehicle-only"):
        parallel_env("resco:cologne1", "high")
    env = parallel_env("grid", "low", duration_s=60, render_mode="human")
    assert env.settings.gui
    env.render()  # human mode: sumo-gui draws, nothing is returned
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    if not os.environ.get("DISPLAY"):
        with pytest.raises(ConfigError, match="display"):
            env.reset(seed=1)


def test_custom_reward_and_background_controller() -> None:
    seen: list[str] = []

    def reward(ctx: Any) -> float:
        seen.append(ctx.intersection.id)
        return -float(ctx.snapshot.total_veh_queue)

    env = parallel_env("grid", "none", duration_s=30, seed=1, reward=reward, agents=["B1"])
    env.reset(seed=1)
    assert env.agents == ["B1"]
    while env.agents:
        _obs, rewards, *_ = env.step({"B1": 0})
        assert set(rewards) == {"B1"}
    assert set(seen) == {"B1"}
    env.close()


def test_a_reward_function_returning_nan_is_refused() -> None:
    env = parallel_env("grid", "none", duration_s=30, seed=1, reward=lambda ctx: float("nan"))
    try:
        with pytest.raises(ConfigError, match=r"returned nan for .* must return a finite"):
            env.reset(seed=1)  # its first decision interval already asks for a reward
            env.step({})
    finally:
        env.close()

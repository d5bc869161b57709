"""Reinforcement-learning environments over crosslight scenarios (the optional ``rl`` extra:
``pip install 'crosslight[rl]'`` brings PettingZoo and Gymnasium).

- :func:`parallel_env` / :class:`CrosslightParallelEnv`: PettingZoo ``ParallelEnv``, one
  agent per signalised intersection;
- :class:`SingleIntersectionEnv`: a Gymnasium ``Env`` for one intersection.

Both drive the same simulation, observer, action sets and safety shield as ``crosslight run``.
"""

from __future__ import annotations

from crosslight.env.parallel import (
    REWARDS,
    CrosslightParallelEnv,
    RewardContext,
    RewardFn,
    action_mask,
    features,
    parallel_env,
    reward_function,
)
from crosslight.env.single import SingleIntersectionEnv

__all__ = [
    "REWARDS",
    "CrosslightParallelEnv",
    "RewardContext",
    "RewardFn",
    "SingleIntersectionEnv",
    "action_mask",
    "features",
    "parallel_env",
    "reward_function",
]

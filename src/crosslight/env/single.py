"""A Gymnasium ``Env`` for one intersection: the parallel env with a single agent, every other
intersection run by a baseline controller through the same shield."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
import numpy.typing as npt

from crosslight.env.parallel import CrosslightParallelEnv
from crosslight.errors import ConfigError


class SingleIntersectionEnv(gym.Env[npt.NDArray[np.float32], np.int64]):
    """One agent at ``tls_id`` (default: the scenario's first signalised intersection).

    Spaces, reward, mask (``info["action_mask"]`` and :meth:`action_masks`) and seeding are
    those of :class:`~crosslight.env.parallel.CrosslightParallelEnv`; keyword arguments go to
    it (``background`` picks the controller of the other intersections, ``max-pressure`` by
    default).
    """

    metadata: dict[str, Any] = {"render_modes": ["human"]}  # noqa: RUF012 (Gymnasium's)

    def __init__(
        self,
        scenario: str = "grid",
        tls_id: str | None = None,
        ped_rate: str | None = None,
        duration_s: int = 3600,
        seed: int = 1,
        **kwargs: Any,
    ) -> None:
        if "agents" in kwargs:
            raise ConfigError("SingleIntersectionEnv takes tls_id, not agents")
        probe_agents = None if tls_id is None else [tls_id]
        self.parallel = CrosslightParallelEnv(
            scenario, ped_rate, duration_s, seed, agents=probe_agents, **kwargs
        )
        if tls_id is None:  # the first intersection; the others get the background controller
            first = self.parallel.network.ids[0]
            self.parallel = CrosslightParallelEnv(
                self.parallel.source, ped_rate, duration_s, seed, agents=[first], **kwargs
            )
        self.tls_id = self.parallel.possible_agents[0]
        self.render_mode = self.parallel.render_mode
        self.observation_space = self.parallel.observation_space(self.tls_id)  # type: ignore[assignment]
        self.action_space = self.parallel.action_space(self.tls_id)
        self._mask = np.ones(int(self.parallel.action_space(self.tls_id).n), dtype=np.int8)

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[npt.NDArray[np.float32], dict[str, Any]]:
        super().reset(seed=seed)
        obs, infos = self.parallel.reset(seed=seed, options=options)
        info = infos[self.tls_id]
        self._mask = info["action_mask"]
        return obs[self.tls_id], info

    def step(
        self, action: np.int64 | int
    ) -> tuple[npt.NDArray[np.float32], float, bool, bool, dict[str, Any]]:
        obs, rewards, terms, truncs, infos = self.parallel.step({self.tls_id: int(action)})
        info = infos[self.tls_id]
        self._mask = info["action_mask"]
        return obs[self.tls_id], rewards[self.tls_id], terms[self.tls_id], truncs[self.tls_id], info

    def action_masks(self) -> npt.NDArray[np.int8]:
        """The current action mask (the method name sb3-contrib's MaskablePPO looks for)."""
        return self._mask

    def shield_summary(self) -> dict[str, Any]:
        """The episode's shield audit (:meth:`CrosslightParallelEnv.shield_summary`)."""
        return self.parallel.shield_summary()

    def close(self) -> None:
        self.parallel.close()

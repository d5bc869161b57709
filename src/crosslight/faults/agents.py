"""Agent faults: a wrapper around a controller's ``decide`` that makes chosen agents fail.

An agent here is one intersection's part of the controller. Each chosen agent counts its
decisions (the steps at which it is asked: every simulated second, whether or not it then
changes its proposal); at every ``every``-th one it either throws
(:class:`~crosslight.control.failsafe.AgentFailure`, naming it and carrying the other
agents' proposals, as a distributed controller loses only the failed agent) or hangs,
spinning for ``seconds`` of CPU time as an agent stuck in a loop does (``slow_agents()``
names it: a cabinet's watchdog times its own agent). The watchdog then puts it on its
fallback plan, where it is not asked and does not count.
"""

from __future__ import annotations

import time as wallclock
from collections.abc import Mapping, Sequence

import numpy as np

from crosslight.control.base import Observation
from crosslight.control.failsafe import AgentFailure, Decider
from crosslight.faults.plan import Fault, FaultKind


def pick_agents(ids: Sequence[str], fault: Fault, rng: np.random.Generator) -> tuple[str, ...]:
    """``fault.agents`` intersections of ``fault.at`` (all if empty), drawn with ``rng``."""
    pool = list(fault.at or ids)
    n = min(len(pool), fault.agents)
    return tuple(sorted(pool[i] for i in rng.choice(len(pool), size=n, replace=False)))


def _spin(seconds: float) -> None:
    """Burn ``seconds`` of this thread's CPU time (the watchdog counts CPU, not wall time)."""
    until = wallclock.thread_time() + seconds
    while wallclock.thread_time() < until:
        pass


class FaultyAgents:
    """Calls ``controller.decide`` and injects the agent faults (module docstring)."""

    def __init__(
        self,
        controller: Decider,
        ids: Sequence[str],
        faults: Sequence[Fault],
        seed: np.random.SeedSequence,
    ) -> None:
        self.controller = controller
        children = seed.spawn(len(faults))
        self.targets: list[tuple[Fault, tuple[str, ...]]] = [
            (f, pick_agents(ids, f, np.random.default_rng(c)))
            for f, c in zip(faults, children, strict=True)
        ]
        self._decisions: dict[tuple[int, str], int] = {}
        self._slow: tuple[str, ...] = ()
        self.injected = 0

    def slow_agents(self) -> tuple[str, ...]:
        """The agents that hung in the last call."""
        return self._slow

    def decide(self, time: float, observations: Mapping[str, Observation]) -> Mapping[str, int]:
        self._slow = ()
        throw: list[str] = []
        hang: list[str] = []
        hang_s = 0.0
        for i, (fault, agents) in enumerate(self.targets):
            for tls_id in agents:
                if tls_id not in observations:
                    continue  # on its fallback plan: not asked
                key = (i, tls_id)
                self._decisions[key] = self._decisions.get(key, 0) + 1
                if self._decisions[key] % fault.every:
                    continue
                self.injected += 1
                if fault.kind is FaultKind.AGENT_EXCEPTION:
                    throw.append(tls_id)
                else:
                    hang.append(tls_id)
                    hang_s = max(hang_s, fault.seconds)
        proposals = dict(self.controller.decide(time, observations))
        if hang:
            _spin(hang_s)
            self._slow = tuple(hang)
        if throw:
            rest = {k: v for k, v in proposals.items() if k not in throw}
            raise AgentFailure(throw, f"injected exception at its decision of {time:g} s", rest)
        return proposals

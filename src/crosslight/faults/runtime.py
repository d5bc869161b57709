"""One simulated day's faults, built from a :class:`FaultPlan` and seeded per run and day.

The random streams come from ``numpy.random.SeedSequence([plan.seed, run seed, day])``,
one child each for the detectors, the messages and the agents: the same run injects the
same faults, and adding a message fault does not move the detector faults.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from crosslight.comm.bus import MessageBus
from crosslight.control.base import Controller
from crosslight.control.failsafe import Decider
from crosslight.faults.agents import FaultyAgents
from crosslight.faults.detectors import DetectorFaults
from crosslight.faults.messages import FaultyBus
from crosslight.faults.plan import FaultPlan
from crosslight.model.snapshot import IntersectionSnapshot
from crosslight.model.topology import NetworkModel


class DayFaults:
    def __init__(
        self, plan: FaultPlan, network: NetworkModel, run_seed: int, day: int, begin_s: float
    ) -> None:
        plan.check_intersections(network.ids)
        self.plan = plan
        self.network = network
        detectors, messages, agents = np.random.SeedSequence([plan.seed, run_seed, day]).spawn(3)
        self._message_seed = messages
        self._agent_seed = agents
        found = plan.of("detectors")
        self.detectors = DetectorFaults(network, found, detectors, begin_s) if found else None
        self.buses: list[FaultyBus] = []
        self.agents: FaultyAgents | None = None
        self.messages_applied = False

    def observe(self, snaps: Mapping[str, IntersectionSnapshot]) -> dict[str, IntersectionSnapshot]:
        """What the detectors report, from the true snapshots."""
        if self.detectors is None:
            return dict(snaps)
        return {k: self.detectors.apply(v) for k, v in snaps.items()}

    def wrap_bus(self, bus: MessageBus) -> MessageBus:
        """The controller's bus, with the message faults in front of it."""
        faults = self.plan.of("messages")
        if not faults:
            return bus
        self.messages_applied = True
        faulty = FaultyBus(bus, faults, self._message_seed.spawn(1)[0])
        self.buses.append(faulty)
        return faulty

    def wrap_agents(self, controller: Controller) -> Decider:
        faults = self.plan.of("agents")
        if not faults:
            return controller
        self.agents = FaultyAgents(controller, self.network.ids, faults, self._agent_seed)
        return self.agents

    def describe(self) -> dict[str, Any]:
        """What ``run.json`` records under ``faults``: the plan and where it struck."""
        messages: dict[str, Any] = {"applied": self.messages_applied}
        for bus in self.buses:
            for key, value in bus.summary().items():
                messages[key] = messages.get(key, 0) + value
        return {
            "label": self.plan.label,
            "plan": self.plan.describe(),
            "detectors": self.detectors.describe() if self.detectors else [],
            "messages": messages if self.plan.of("messages") else None,
            "agents": [{"fault": f.label, "agents": list(ids)} for f, ids in self.agents.targets]
            if self.agents
            else [],
            "agent_faults_injected": self.agents.injected if self.agents else 0,
        }

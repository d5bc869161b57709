"""The controller cabinet of one simulated day: what stands between SUMO's measurements and
the shields, besides the controller itself.

Each step the true snapshots go through the day's detector faults and the detector
diagnostics; controllers and shields see the result (the runner keeps the true snapshots
for the metrics and the conflict monitor). The controller is asked through a
:class:`~crosslight.control.failsafe.Watchdog` (around the agent faults, if any), so nothing
it does aborts the run. A learner's message bus gets the message faults through its
``bus_wrapper`` attribute, set before its ``reset`` builds the bus.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

from crosslight.control.base import Controller, Observation
from crosslight.control.detector_diagnostics import DetectorDiagnostics
from crosslight.control.failsafe import Watchdog, WatchdogSettings
from crosslight.faults.plan import FaultPlan
from crosslight.faults.runtime import DayFaults
from crosslight.model.snapshot import IntersectionSnapshot
from crosslight.model.topology import NetworkModel

if TYPE_CHECKING:
    from crosslight.control.actions import ActionSet


class Cabinet:
    """Faults, diagnostics and watchdog of one day (module docstring)."""

    def __init__(
        self,
        network: NetworkModel,
        controller: Controller,
        *,
        faults: FaultPlan | None,
        watchdog: WatchdogSettings,
        diagnostics: bool,
        run_seed: int,
        day: int,
        begin_s: float,
    ) -> None:
        self.network = network
        self.controller = controller
        self.faults = DayFaults(faults, network, run_seed, day, begin_s) if faults else None
        self.diagnostics = DetectorDiagnostics(network) if diagnostics else None
        self._watchdog_settings = watchdog
        self.watchdog: Watchdog | None = None
        if hasattr(controller, "bus_wrapper"):
            controller.bus_wrapper = self.faults.wrap_bus if self.faults else None

    def reset(self, action_sets: Mapping[str, ActionSet], seed: int) -> None:
        """Reset the controller, then the watchdog and its fallback plan."""
        self.controller.reset(self.network, action_sets, seed)
        guarded = self.faults.wrap_agents(self.controller) if self.faults else self.controller
        self.watchdog = Watchdog(guarded, self._watchdog_settings)
        self.watchdog.reset(self.network, action_sets, seed)

    def observe(
        self, snaps: Mapping[str, IntersectionSnapshot]
    ) -> Mapping[str, IntersectionSnapshot]:
        """What the cabinet's detectors report, conditioned by the diagnostics."""
        seen = self.faults.observe(snaps) if self.faults is not None else snaps
        if self.diagnostics is not None:
            seen = {k: self.diagnostics.condition(v) for k, v in seen.items()}
        return seen

    def decide(self, time: float, observations: Mapping[str, Observation]) -> Mapping[str, int]:
        if self.watchdog is None:
            return self.controller.decide(time, observations)
        return self.watchdog.decide(time, observations)

    def failsafe_summary(self) -> dict[str, Any]:
        """What ``run.json`` records under ``failsafe``: the watchdog's counters and events
        and, if they ran, the detector diagnostics."""
        out: dict[str, Any] = {}
        if self.watchdog is not None:
            out["agents"] = self.watchdog.summary()
        if self.diagnostics is not None:
            out["detectors"] = self.diagnostics.summary()
        return out

    def faults_summary(self) -> dict[str, Any] | None:
        """What ``run.json`` records under ``faults``: the plan and where it struck."""
        return self.faults.describe() if self.faults is not None else None

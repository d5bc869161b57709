"""A stateless probe controller: what the frozen learners on the grid turned out to be.

``ThroughAlternation`` ends every green at the first moment the shield allows it and goes to
the other axis's through phase (from a left-turn phase: to its own axis's through). It reads
no queue, no pedestrian and no message. On the built-in grid with NEMA-4 sets it reproduces
the frozen ``maql`` and ``marl`` evaluations of docs/results.md to the last digit, at all
three pedestrian rates (docs/results.md, "What the learners learned on the grid").

Load it as a plugin controller::

    PYTHONPATH=benchmarks crosslight run --scenario grid --controller \\
        alternation_probe:ThroughAlternation --ped-rate high --seed 1 --duration 5400 --out probe
"""

from __future__ import annotations

from collections.abc import Mapping

from crosslight.control.actions import ActionSet
from crosslight.control.base import Observation, Stage
from crosslight.model.topology import NetworkModel


def next_through(names: list[str], current: int) -> str | None:
    """The NEMA action to go to from ``names[current]`` ("NS-lefts" -> "NS-through",
    "NS-through" -> "EW-through"), or None for an action set without those names."""
    axis, _, kind = names[current].partition("-")
    if axis not in ("NS", "EW"):
        return None
    if kind == "lefts":
        return f"{axis}-through"
    return ("EW" if axis == "NS" else "NS") + "-through"


class ThroughAlternation:
    """Switch to the other through phase whenever the shield allows (module docstring)."""

    name = "through-alternation"
    drives_signals = True

    def __init__(self) -> None:
        self._names: dict[str, list[str]] = {}

    def reset(self, network: NetworkModel, action_sets: Mapping[str, ActionSet], seed: int) -> None:
        del network, seed
        self._names = {tls: [a.name for a in aset.actions] for tls, aset in action_sets.items()}

    def decide(self, time: float, observations: Mapping[str, Observation]) -> Mapping[str, int]:
        del time
        proposals: dict[str, int] = {}
        for tls, obs in observations.items():
            signal = obs.signal
            if signal.stage is not Stage.GREEN or not signal.may_switch:
                continue
            names = self._names.get(tls, [])
            target = next_through(names, signal.action) if names else None
            if target is None or target not in names:
                continue
            b = names.index(target)
            if b != signal.action and b in signal.legal_next:
                proposals[tls] = b
        return proposals

    def end_day(self) -> None:
        return None

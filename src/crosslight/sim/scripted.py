"""A scripted, in-memory simulation: the simulator port without SUMO (for unit tests).

Each step shows what its :class:`ScriptedStep` says (halting and present vehicles per lane,
persons per edge, counters); everything sent to it (signal states, programs) is recorded, so
a test runs the real step loop (``experiment/runner.py``'s :class:`Day`, the observer, the
shields, the monitor) and checks what reached the "signal heads". The way httpx's
``MockTransport`` tests a client without a network.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from crosslight.sim.simulation import SimConfig


@dataclass(frozen=True)
class ScriptedPerson:
    """A person on a watched edge: standing (speed < 0.1 m/s) waits for ``next_edge``."""

    id: str
    speed_mps: float = 0.0
    next_edge: str = ""


@dataclass(frozen=True)
class ScriptedStep:
    """What the simulation shows after one step; lanes and edges not named are empty."""

    halting: Mapping[str, int] = field(default_factory=dict)
    vehicles: Mapping[str, int] | None = None  # None: as many as are halting
    persons: Mapping[str, Sequence[ScriptedPerson]] = field(default_factory=dict)
    vehicle_count: int = 0
    emergency_stops: int = 0


@dataclass(frozen=True)
class SentState:
    """One signal state the loop sent."""

    time: float
    tls_id: str
    state: str


class ScriptedSimulation:
    """Plays ``steps`` one per second from ``begin_s``; done after the last one.

    ``open`` has the signature of :data:`crosslight.sim.port.OpenSimulator`: pass
    ``scripted.open`` where the runner takes a simulator, and it records the configuration.
    """

    def __init__(
        self,
        steps: Sequence[ScriptedStep],
        *,
        begin_s: float = 0.0,
        signal_states: Mapping[str, str] | None = None,
    ) -> None:
        self.steps = tuple(steps)
        self.begin_s = begin_s
        self.index = -1  # before the first step
        self.config: SimConfig | None = None
        self.watched_lanes: tuple[str, ...] = ()
        self.watched_edges: tuple[str, ...] = ()
        self.states: dict[str, str] = dict(signal_states or {})
        self.sent: list[SentState] = []
        self.programs: dict[str, str] = {}
        self.opened = self.closed = False

    # -- lifecycle ---------------------------------------------------------------------------
    def open(self, config: SimConfig) -> ScriptedSimulation:
        self.config = config
        return self

    def __enter__(self) -> ScriptedSimulation:
        self.opened = True
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.closed = True

    # -- time --------------------------------------------------------------------------------
    @property
    def time(self) -> float:
        return self.begin_s + self.index + 1

    def step(self) -> None:
        if self.is_done():
            raise RuntimeError("stepped past the end of the script")
        self.index += 1

    def is_done(self) -> bool:
        return self.index + 1 >= len(self.steps)

    def _now(self) -> ScriptedStep:
        return self.steps[self.index] if self.index >= 0 else ScriptedStep()

    # -- observation -------------------------------------------------------------------------
    def watch(self, lanes: Sequence[str], edges: Sequence[str]) -> None:
        self.watched_lanes = tuple(dict.fromkeys(lanes))
        self.watched_edges = tuple(dict.fromkeys(edges))

    def lane_counts(self) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.int64]]:
        now = self._now()
        present = now.vehicles if now.vehicles is not None else now.halting
        halting = [now.halting.get(lane, 0) for lane in self.watched_lanes]
        vehicles = [present.get(lane, 0) for lane in self.watched_lanes]
        return np.array(halting, dtype=np.int64), np.array(vehicles, dtype=np.int64)

    def halting_sums(self, groups: Sequence[Sequence[str]]) -> list[int]:
        halting = self._now().halting
        return [sum(halting.get(lane, 0) for lane in lanes) for lanes in groups]

    def edge_persons(self) -> dict[str, tuple[str, ...]]:
        persons = self._now().persons
        return {e: tuple(p.id for p in persons.get(e, ())) for e in self.watched_edges}

    def _person(self, person: str) -> ScriptedPerson:
        for people in self._now().persons.values():
            for p in people:
                if p.id == person:
                    return p
        raise KeyError(f"no person {person!r} at t={self.time:g}")

    def person_speed(self, person: str) -> float:
        return self._person(person).speed_mps

    def person_next_edge(self, person: str) -> str:
        return self._person(person).next_edge

    def signal_state(self, tls_id: str) -> str:
        return self.states.get(tls_id, "")

    # -- control -----------------------------------------------------------------------------
    def set_signal_state(self, tls_id: str, state: str) -> None:
        self.states[tls_id] = state
        self.sent.append(SentState(self.time, tls_id, state))

    def set_program(self, tls_id: str, program_id: str) -> None:
        self.programs[tls_id] = program_id

    # -- counters ----------------------------------------------------------------------------
    def vehicle_count(self) -> int:
        return self._now().vehicle_count

    def emergency_stops(self) -> int:
        return self._now().emergency_stops

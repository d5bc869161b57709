"""The simulator port: what the step loop and the observer need from a running simulation.

Like an httpx transport, it is one narrow interface to the outside world:
:class:`crosslight.sim.simulation.LibsumoSimulation` and
:class:`~crosslight.sim.simulation.TraciSimulation` implement it on SUMO, and
:class:`crosslight.sim.scripted.ScriptedSimulation` in memory, so the runner's loop
(``experiment/runner.py``, :class:`~crosslight.model.observe.Observer`) is unit-tested
without a simulator. Everything above the port works on plain values: counts, ids, states.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from types import TracebackType
from typing import TYPE_CHECKING, Protocol

import numpy as np
import numpy.typing as npt

if TYPE_CHECKING:
    from crosslight.sim.simulation import SimConfig


class SimulatorPort(Protocol):
    """A running simulation, stepped one second at a time."""

    @property
    def time(self) -> float:
        """Simulation time after the last step, s."""
        ...

    def step(self) -> None: ...

    def is_done(self) -> bool:
        """True at the end time, or when nothing is left to simulate."""
        ...

    # -- observation: declared once, read every step ---------------------------------------
    def watch(self, lanes: Sequence[str], edges: Sequence[str]) -> None:
        """Declare the lanes and (walking area / crossing) edges observed every step."""
        ...

    def lane_counts(self) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.int64]]:
        """(halting, vehicles) on every watched lane, in :meth:`watch` order."""
        ...

    def halting_sums(self, groups: Sequence[Sequence[str]]) -> list[int]:
        """Halting vehicles summed over each group of watched lanes (a lane counts in every
        group it is in), for a step that needs no more than such totals."""
        ...

    def edge_persons(self) -> dict[str, tuple[str, ...]]:
        """Person ids on every watched edge."""
        ...

    def person_speed(self, person: str) -> float: ...

    def person_next_edge(self, person: str) -> str: ...

    def signal_state(self, tls_id: str) -> str:
        """The signal state string SUMO shows now (one character per link)."""
        ...

    # -- control ----------------------------------------------------------------------------
    def set_signal_state(self, tls_id: str, state: str) -> None: ...

    def set_program(self, tls_id: str, program_id: str) -> None: ...

    # -- counters ---------------------------------------------------------------------------
    def vehicle_count(self) -> int: ...

    def emergency_stops(self) -> int:
        """Vehicles that braked harder than their decel this step."""
        ...


class SimulatorSession(SimulatorPort, Protocol):
    """A simulation used as a context manager: started on enter, closed (outputs written)
    on exit."""

    def __enter__(self) -> SimulatorSession: ...

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None: ...


OpenSimulator = Callable[["SimConfig"], SimulatorSession]
"""Makes the simulation of one day from its configuration (SUMO by default)."""

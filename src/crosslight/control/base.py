"""The contract between a controller, the safety shield and the experiment runner.

Every controller only *proposes* an action (an index into the intersection's action set);
the shield (:mod:`crosslight.control.shield`) decides what the signal actually shows.
Controllers that let SUMO run its own programs (``sumo-static``, ``sumo-actuated``) set
``drives_signals = False`` and are never asked to decide.

:class:`Controller` is all a controller must have. What else one can do is declared by the
small capability protocols below, which the runner asks with ``isinstance`` (never by
probing attribute names): :class:`RunsSumoProgram`, :class:`PreparesProgram`,
:class:`ShapesShield`, :class:`Learner` and :class:`ReportsStats`. What the experiment needs
to know *before* building a controller (whether it learns, which options change its result,
its place and colour in figures) is in its registry entry (:mod:`crosslight.control.registry`).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from enum import StrEnum
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol, runtime_checkable

from crosslight.model.snapshot import IntersectionSnapshot
from crosslight.model.topology import NetworkModel

if TYPE_CHECKING:
    from crosslight.control.actions import ActionSet


class Stage(StrEnum):
    """Where the shield is in the signal sequence of one intersection."""

    GREEN = "green"
    YELLOW = "yellow"
    ALL_RED = "all_red"
    FALLBACK = "fallback"  # latched by the signal monitor: it drives the signal (flash)


@dataclass(frozen=True, slots=True)
class SignalStatus:
    """What the shield tells a controller about one intersection at one step."""

    action: int  # the green action shown now, or being changed to
    stage: Stage
    green_elapsed_s: float
    may_switch: bool  # min green and pedestrian protection allow ending the green now
    legal_next: tuple[int, ...]  # actions the shield accepts as the next green (incl. current)


class StatusSource(Protocol):
    """Where an :class:`Observation` made by :meth:`Observation.deferred` reads its status:
    the intersection's shield, before it takes the step's proposal."""

    @property
    def status_action(self) -> int:
        """The action of the status, known without the rest of it."""
        ...

    def status_before_step(self, time: float, snapshot: IntersectionSnapshot) -> SignalStatus:
        """``status(time, snapshot)``; an error once the shield has stepped at ``time``."""
        ...


class Observation:
    """A controller's whole view of one intersection at one step: the snapshot, and what the
    shield tells (``signal``) with the action it shows or changes to (``action``, the same
    as ``signal.action``).

    The runner makes each step's observations with :meth:`deferred`: the shield's status is
    worked out when a controller first reads ``signal``. A learner between decisions reads
    only the action (its neighbours' messages carry it), so most intersection-steps need
    no status at all. The status is the one before the shield takes the step's proposal:
    reading it after the shield has stepped is an error, never a later status.
    """

    __slots__ = ("_signal", "_source", "_time", "action", "snapshot")

    def __init__(self, snapshot: IntersectionSnapshot, signal: SignalStatus) -> None:
        self.snapshot = snapshot
        self.action = signal.action
        self._signal: SignalStatus | None = signal
        self._source: StatusSource | None = None
        self._time = 0.0

    @classmethod
    def deferred(
        cls, snapshot: IntersectionSnapshot, source: StatusSource, time: float
    ) -> Observation:
        """An observation whose status ``source`` gives at ``time`` when first read (its
        action now)."""
        obs = cls.__new__(cls)
        obs.snapshot, obs.action = snapshot, source.status_action
        obs._signal, obs._source, obs._time = None, source, time
        return obs

    @property
    def signal(self) -> SignalStatus:
        signal = self._signal
        if signal is None:
            assert self._source is not None
            signal = self._signal = self._source.status_before_step(self._time, self.snapshot)
        return signal

    def __repr__(self) -> str:
        return f"Observation({self.snapshot!r}, {self.signal!r})"

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Observation):
            return NotImplemented
        return (self.snapshot, self.signal) == (other.snapshot, other.signal)

    __hash__ = None  # type: ignore[assignment]


@runtime_checkable
class Controller(Protocol):
    """One controller for a whole network (it may hold one agent per intersection)."""

    name: str
    drives_signals: bool

    def reset(self, network: NetworkModel, action_sets: Mapping[str, ActionSet], seed: int) -> None:
        """Prepare for a new simulated day with these intersections and action sets."""
        ...

    def decide(self, time: float, observations: Mapping[str, Observation]) -> Mapping[str, int]:
        """Proposed action per intersection id; an intersection left out keeps its action."""
        ...

    def end_day(self) -> None:
        """Called when a simulated day ends (learning controllers close their episode)."""
        ...


@dataclass(frozen=True)
class SumoProgram:
    """For controllers run by SUMO itself: which program to switch every signal to.

    ``additional`` files (e.g. tlLogic definitions) are loaded with the scenario; if
    ``program_id`` is set, every traffic light is switched to it at the start.
    """

    additional: tuple[Path, ...] = ()
    program_id: str | None = None


@runtime_checkable
class RunsSumoProgram(Protocol):
    """A controller SUMO runs (``drives_signals = False``): the program to switch to."""

    program: SumoProgram | None


@runtime_checkable
class PreparesProgram(Protocol):
    """A SUMO-run program that depends on the network (``sumo-actuated``): written into
    ``out_dir`` before the simulation starts."""

    def prepare(self, network: NetworkModel, out_dir: Path) -> SumoProgram:
        """Write the program's files for ``network`` and return the program."""
        ...


@runtime_checkable
class ShapesShield(Protocol):
    """A controller that fixes its own action-set size (``fixed-4``, ``actuated-8``; None:
    the run's ``--actions``) and adjusts the shield, e.g. push-button pedestrians (WALK only
    on request); ``shield_options`` are fields of ``ShieldConfig``."""

    n_actions: int | None
    shield_options: Mapping[str, Any]  # ShieldConfig's fields, each of its own type


@runtime_checkable
class Learner(Protocol):
    """A controller that learns across days: a policy to save and load, a learning curve."""

    def save_policy(self, path: Path) -> None: ...

    def load_policy(self, path: Path) -> None: ...

    def mean_reward(self) -> float:
        """Mean reward of the day just ended (the learning curve)."""
        ...


@runtime_checkable
class CountsTrainingDays(Protocol):
    """A learner whose schedules go by training day (ε decaying over the days): told which
    day comes next when it starts from a saved policy mid-training (a resumed training, a
    parallel-training worker), since the policy file does not set it."""

    def start_at_day(self, day: int) -> None: ...


@runtime_checkable
class NamesSlowAgents(Protocol):
    """A controller that keeps a clock per agent: which agents used up the watchdog's budget
    in the last ``decide`` (only they fall back; without it, every agent asked does)."""

    def slow_agents(self) -> tuple[str, ...]: ...


@runtime_checkable
class TimedByCounts(Protocol):
    """A controller whose plan is timed for the demand (``fixed-4``'s Webster plan): before
    the day, the runner simulates the day's demand under the network's own programs and gives
    it each stop-line lane's flow (veh/h, in the lane's intersection's busiest hour)."""

    def use_design_flows(self, flows_vph: Mapping[str, float]) -> None: ...


@runtime_checkable
class ReportsStats(Protocol):
    """A controller with statistics of its day for ``run.json`` (``controller_stats``)."""

    def stats(self) -> dict[str, object]: ...

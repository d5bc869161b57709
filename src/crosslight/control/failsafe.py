"""Fail-safe operation of the controller cabinet: what happens when the agent fails.

A real signal controller does not trust the code that picks its phases. A watchdog (about
325 ms on an EDI 210 monitor, docs/safety.md) puts an intersection whose controller crashed
or stopped answering on its fallback plan, and the signal goes on. :class:`Watchdog` does
the same between a :class:`~crosslight.control.base.Controller` and the shields:

- an exception from ``decide`` is caught. An :class:`AgentFailure` names the intersections
  whose agent failed (and may carry the other agents' proposals of the step); any other
  exception means the whole controller failed, so every intersection falls back;
- a ``decide`` call that uses more than its budget of CPU time (``agent_budget_s``: an
  agent spinning in a loop) has its proposals thrown away and the intersections it names
  (``slow_agents()``, if the controller keeps a clock per agent, else all) fall back. The
  budget counts the calling thread's CPU time, not wall time: on a loaded machine a wall
  clock trips on a descheduled process (measured: 0.4–1.1 s of wall time for a decide call
  that normally takes milliseconds, on 2 shared cores), which would make results depend on
  the load. An agent blocked without using the CPU (waiting on I/O) is therefore not
  caught, and a call that never returns is not pre-empted: Python cannot stop a running
  thread (``compare`` runs each run in its own process, so one hung run never blocks the
  others);
- an intersection on fallback is driven by the fallback plan (``actuated``: the gap-out
  controller of :mod:`crosslight.control.actuated`, or ``fixed``: the time-of-day plan of
  :mod:`crosslight.control.fixed`) through the same shield, for ``recover_after_s``
  (then the agent is asked again; ``None``: for the rest of the day);
- a proposal that is not an action of the intersection's set (not an integer, or out of
  range) is dropped and counted: the signal keeps its current green. Nothing a controller
  returns can abort the run.

Every event (time, intersection, kind, detail) is logged; :meth:`Watchdog.summary` is what
``run.json`` records under ``failsafe.agents``.
"""

from __future__ import annotations

import time as wallclock
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Literal, Protocol

import numpy as np

from crosslight.control.base import Controller, NamesSlowAgents, Observation
from crosslight.model.topology import NetworkModel

if TYPE_CHECKING:
    from crosslight.control.actions import ActionSet

FallbackPlan = Literal["actuated", "fixed"]
MAX_LOGGED_EVENTS = 200  # run.json keeps the first ones; the counters keep everything


class Decider(Protocol):
    """What the watchdog guards: anything with a controller's ``decide``."""

    def decide(self, time: float, observations: Mapping[str, Observation]) -> Mapping[str, int]: ...


class AgentFailure(Exception):  # noqa: N818 - a failure of an agent, raised like an error
    """The agents of ``tls_ids`` failed during ``decide``.

    ``proposals`` are the other agents' proposals of the same step (a distributed controller
    loses only the failed agents' decisions)."""

    def __init__(
        self, tls_ids: Sequence[str], detail: str, proposals: Mapping[str, int] | None = None
    ) -> None:
        super().__init__(f"agent of {', '.join(tls_ids)} failed: {detail}")
        self.tls_ids = tuple(tls_ids)
        self.detail = detail
        self.proposals: dict[str, int] = dict(proposals or {})


@dataclass(frozen=True)
class WatchdogSettings:
    """How the watchdog treats a failing agent."""

    fallback: FallbackPlan = "actuated"
    agent_budget_s: float | None = None  # CPU seconds per decide call; None: no limit
    recover_after_s: float | None = 60.0  # simulated s on fallback; None: the rest of the day

    def __post_init__(self) -> None:
        from crosslight.errors import ConfigError

        if self.fallback not in ("actuated", "fixed"):
            raise ConfigError(f"fallback plan must be actuated or fixed, not {self.fallback!r}")
        if self.agent_budget_s is not None and not self.agent_budget_s > 0:
            raise ConfigError("--agent-budget-ms must be > 0")
        if self.recover_after_s is not None and not self.recover_after_s > 0:
            raise ConfigError("the fallback's recovery time must be > 0 s")


@dataclass(frozen=True)
class WatchdogEvent:
    time: float
    tls_id: str
    kind: str  # exception, timeout, invalid_action, recovered
    detail: str


@dataclass
class _Counters:
    exceptions: int = 0
    timeouts: int = 0
    invalid_actions: int = 0
    fallback_steps: int = 0


@dataclass
class Watchdog:
    """Guards one controller for one simulated day (module docstring)."""

    controller: Decider
    settings: WatchdogSettings = field(default_factory=WatchdogSettings)
    events: list[WatchdogEvent] = field(default_factory=list)
    counters: dict[str, _Counters] = field(default_factory=dict)
    _fallback: Controller | None = None
    _n_actions: dict[str, int] = field(default_factory=dict)
    _failed_until: dict[str, float] = field(default_factory=dict)
    _events_seen: int = 0

    def reset(self, network: NetworkModel, action_sets: Mapping[str, ActionSet], seed: int) -> None:
        """Prepare the fallback plan on the same action sets (after the controller's reset)."""
        self._fallback = _fallback_controller(self.settings.fallback)
        self._fallback.reset(network, action_sets, seed)
        self._n_actions = {tls: len(aset) for tls, aset in action_sets.items()}
        self.counters = {tls: _Counters() for tls in action_sets}
        self._failed_until.clear()
        self.events.clear()
        self._events_seen = 0

    def on_fallback(self, tls_id: str) -> bool:
        return tls_id in self._failed_until

    def decide(self, time: float, observations: Mapping[str, Observation]) -> dict[str, int]:
        """Proposals for every intersection: the agent's, or the fallback plan's."""
        for tls_id, until in list(self._failed_until.items()):
            if time >= until:
                del self._failed_until[tls_id]
                self._log(time, tls_id, "recovered", "agent asked again")
        down = self._failed_until
        proposals: dict[str, int] = {}
        if not down:  # every agent healthy (the usual step): no copy of the observations
            if observations:
                proposals = self._ask_agent(time, observations)
            if not down:  # and nobody failed while asked
                return self._valid(time, proposals)
        else:
            healthy = {k: v for k, v in observations.items() if k not in down}
            if healthy:
                proposals = self._ask_agent(time, healthy)
        failed = {k: v for k, v in observations.items() if k in down}
        if failed and self._fallback is not None:
            for tls_id in failed:
                self.counters[tls_id].fallback_steps += 1
            for tls_id, action in self._fallback.decide(time, failed).items():
                proposals[tls_id] = action
        return self._valid(time, proposals)

    def _ask_agent(self, time: float, observations: Mapping[str, Observation]) -> dict[str, int]:
        budget = self.settings.agent_budget_s
        started = wallclock.thread_time() if budget is not None else 0.0  # a system call
        try:
            proposals = dict(self.controller.decide(time, observations))
        except AgentFailure as failure:
            for tls_id in failure.tls_ids:
                if tls_id in observations:
                    self._fail(time, tls_id, "exception", failure.detail)
            return {k: v for k, v in failure.proposals.items() if k not in failure.tls_ids}
        except Exception as exc:  # the whole controller failed: every intersection falls back
            detail = f"{type(exc).__name__}: {' '.join(str(exc).split())}"[:200]
            for tls_id in observations:
                self._fail(time, tls_id, "exception", detail)
            return {}
        if budget is None:
            return proposals
        took = wallclock.thread_time() - started
        if took > budget:
            controller = self.controller
            named = controller.slow_agents() if isinstance(controller, NamesSlowAgents) else ()
            culprits = [t for t in named if t in observations] or list(observations)
            for tls_id in culprits:
                self._fail(time, tls_id, "timeout", f"decide used {took * 1000:.0f} ms of CPU")
            proposals = {k: v for k, v in proposals.items() if k not in culprits}
        return proposals

    def _fail(self, time: float, tls_id: str, kind: str, detail: str) -> None:
        counter = self.counters.setdefault(tls_id, _Counters())
        if kind == "timeout":
            counter.timeouts += 1
        else:
            counter.exceptions += 1
        recover = self.settings.recover_after_s
        self._failed_until[tls_id] = float("inf") if recover is None else time + recover
        self._log(time, tls_id, kind, detail)

    def _valid(self, time: float, proposals: Mapping[str, Any]) -> dict[str, int]:
        valid: dict[str, int] = {}
        for tls_id, action in proposals.items():
            n = self._n_actions.get(tls_id)
            if n is None:
                continue  # not an intersection of this network: nothing to drive
            if _is_index(action) and 0 <= int(action) < n:
                valid[tls_id] = int(action)
                continue
            self.counters[tls_id].invalid_actions += 1
            self._log(time, tls_id, "invalid_action", f"proposed {action!r}, set has {n}")
        return valid

    def _log(self, time: float, tls_id: str, kind: str, detail: str) -> None:
        self._events_seen += 1
        if len(self.events) < MAX_LOGGED_EVENTS:
            self.events.append(WatchdogEvent(round(time, 3), tls_id, kind, detail))

    def summary(self) -> dict[str, Any]:
        """Counters per intersection (non-zero ones), totals and the event log."""
        per: dict[str, dict[str, int]] = {}
        totals = {"exceptions": 0, "timeouts": 0, "invalid_actions": 0, "fallback_steps": 0}
        for tls_id, c in sorted(self.counters.items()):
            row = {k: int(getattr(c, k)) for k in totals}
            for k, v in row.items():
                totals[k] += v
            if any(row.values()):
                per[tls_id] = row
        return {
            **totals,
            "fallback_plan": self.settings.fallback,
            "agent_budget_s": self.settings.agent_budget_s,
            "recover_after_s": self.settings.recover_after_s,
            "by_intersection": per,
            "events": [vars(e) for e in self.events],
            "events_total": self._events_seen,
        }


def _is_index(value: object) -> bool:
    """An int or a numpy integer (not a bool, a float or anything else)."""
    return isinstance(value, int | np.integer) and not isinstance(value, bool)


def _fallback_controller(plan: FallbackPlan) -> Controller:
    if plan == "fixed":
        from crosslight.control.fixed import FixedTime

        return FixedTime()
    from crosslight.control.actuated import Actuated

    return Actuated(4)

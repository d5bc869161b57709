"""The watchdog (agent exceptions, hangs, out-of-set actions) and the detector diagnostics."""

from __future__ import annotations

import time
from collections.abc import Mapping

import pytest
from _hand_made import plus_intersection, snapshot_for

from crosslight.control.actions import build_action_set
from crosslight.control.base import Observation, SignalStatus, Stage
from crosslight.control.detector_diagnostics import DetectorDiagnostics, DiagnosticLimits
from crosslight.control.failsafe import AgentFailure, Watchdog, WatchdogSettings
from crosslight.errors import ConfigError
from crosslight.model.snapshot import IntersectionSnapshot
from crosslight.model.topology import NetworkModel


def _network() -> NetworkModel:
    return NetworkModel("hand-made", {t: plus_intersection(t, neighbours=()) for t in ("A", "B")})


def _observations(net: NetworkModel, t: float) -> dict[str, Observation]:
    status = SignalStatus(0, Stage.GREEN, 30.0, True, (0, 1, 2, 3))
    return {
        tls: Observation(snapshot_for(net[tls], veh_queue=(0, 5, 0, 5), time=t), status)
        for tls in net.ids
    }


class _Scripted:
    """Returns what ``script(time)`` says, or raises it."""

    name = "scripted"
    drives_signals = True

    def __init__(self, script) -> None:  # type: ignore[no-untyped-def]
        self.script = script
        self.asked: list[tuple[float, tuple[str, ...]]] = []

    def decide(self, time: float, observations: Mapping[str, Observation]) -> Mapping[str, int]:
        self.asked.append((time, tuple(observations)))
        result = self.script(time, observations)
        if isinstance(result, BaseException):
            raise result
        return result  # type: ignore[no-any-return]


def _watchdog(script, **settings) -> tuple[Watchdog, _Scripted, NetworkModel]:  # type: ignore[no-untyped-def]
    net = _network()
    controller = _Scripted(script)
    dog = Watchdog(controller, WatchdogSettings(**settings))
    sets = {t: build_action_set(net[t], 4) for t in net.ids}
    dog.reset(net, sets, seed=1)
    return dog, controller, net


def test_any_exception_puts_every_intersection_on_the_fallback_then_recovers() -> None:
    def script(t: float, obs: Mapping[str, Observation]) -> object:
        return RuntimeError("boom") if t == 5 else dict.fromkeys(obs, 2)

    dog, ctrl, net = _watchdog(script, recover_after_s=10.0)
    for t in range(20):
        proposals = dog.decide(float(t), _observations(net, float(t)))
        if t < 5 or t >= 15:
            assert proposals == {"A": 2, "B": 2}
        else:
            assert dog.on_fallback("A") and dog.on_fallback("B")
    asked = {t for t, ids in ctrl.asked}
    assert set(range(6, 15)).isdisjoint(asked)  # a failed agent is not asked again
    summary = dog.summary()
    assert summary["exceptions"] == 2 and summary["fallback_steps"] == 2 * 10
    kinds = [e["kind"] for e in summary["events"]]
    assert kinds.count("exception") == 2 and kinds.count("recovered") == 2
    assert "RuntimeError: boom" in summary["events"][0]["detail"]


def test_an_agent_failure_costs_only_the_named_agent() -> None:
    def script(t: float, obs: Mapping[str, Observation]) -> object:
        if t == 3:
            return AgentFailure(["B"], "injected", {"A": 1})
        return dict.fromkeys(obs, 1)

    dog, _ctrl, net = _watchdog(script, recover_after_s=None)
    proposals = dog.decide(3.0, _observations(net, 3.0))
    assert proposals["A"] == 1  # A's answer of the same step is kept
    assert proposals.get("B") != 1  # B's is not: its fallback plan decides from this step on
    assert dog.on_fallback("B") and not dog.on_fallback("A")
    for t in range(4, 400):
        proposals = dog.decide(float(t), _observations(net, float(t)))
        assert proposals.get("A") == 1
    assert dog.on_fallback("B")  # recover_after_s=None: the rest of the day
    assert dog.summary()["by_intersection"]["B"]["fallback_steps"] == 397
    assert "A" not in dog.summary()["by_intersection"]


def test_the_fallback_plan_drives_a_failed_intersection() -> None:
    dog, _ctrl, net = _watchdog(lambda t, obs: AgentFailure(["A"], "x", {}), fallback="fixed")
    chosen = set()
    for t in range(200):
        chosen |= set(dog.decide(float(t), _observations(net, float(t))).values())
    assert chosen  # the fixed-time plan proposes its next phase when its green is over


def test_a_slow_decide_is_a_timeout_and_its_answer_is_thrown_away() -> None:
    def script(t: float, obs: Mapping[str, Observation]) -> object:
        if t == 2:
            until = time.thread_time() + 0.06  # spin: the budget counts CPU time
            while time.thread_time() < until:
                pass
        if t == 3:
            time.sleep(0.06)  # blocked, not using the CPU: not a timeout
        return dict.fromkeys(obs, 3)

    dog, _ctrl, net = _watchdog(script, agent_budget_s=0.03)
    assert dog.decide(1.0, _observations(net, 1.0)) == {"A": 3, "B": 3}
    assert 3 not in dog.decide(2.0, _observations(net, 2.0)).values()
    assert dog.summary()["timeouts"] == 2  # no slow_agents(): every intersection
    blocked, _ctrl, net = _watchdog(script, agent_budget_s=0.03)
    assert blocked.decide(3.0, _observations(net, 3.0)) == {"A": 3, "B": 3}
    assert blocked.summary()["timeouts"] == 0


def test_a_controller_that_names_its_slow_agents_loses_only_their_answers() -> None:
    class _NamesB(_Scripted):
        def slow_agents(self) -> tuple[str, ...]:
            return ("B",)

    def script(t: float, obs: Mapping[str, Observation]) -> object:
        until = time.thread_time() + 0.06  # B's agent spins past the budget
        while time.thread_time() < until:
            pass
        return dict.fromkeys(obs, 3)

    net = _network()
    dog = Watchdog(_NamesB(script), WatchdogSettings(agent_budget_s=0.03))
    dog.reset(net, {t: build_action_set(net[t], 4) for t in net.ids}, seed=1)
    proposals = dog.decide(1.0, _observations(net, 1.0))
    assert proposals["A"] == 3 and proposals.get("B") != 3
    assert dog.summary()["timeouts"] == 1
    assert "B" in dog.summary()["by_intersection"]


@pytest.mark.parametrize("bad", [-1, 4, 99, 1.5, "2", None, True])
def test_an_action_outside_the_set_is_dropped_and_counted(bad: object) -> None:
    dog, _ctrl, net = _watchdog(lambda t, obs: {"A": bad, "B": 1, "nowhere": 0})
    assert dog.decide(0.0, _observations(net, 0.0)) == {"B": 1}
    summary = dog.summary()
    assert summary["invalid_actions"] == 1 and summary["exceptions"] == 0
    assert summary["events"][0]["kind"] == "invalid_action"


def test_numpy_integers_are_actions() -> None:
    import numpy as np

    dog, _ctrl, net = _watchdog(lambda t, obs: {"A": np.int64(2)})
    assert dog.decide(0.0, _observations(net, 0.0)) == {"A": 2}


def test_bad_watchdog_settings() -> None:
    with pytest.raises(ConfigError):
        WatchdogSettings(fallback="pray")  # type: ignore[arg-type]
    with pytest.raises(ConfigError):
        WatchdogSettings(agent_budget_s=0)


# -- detector diagnostics ---------------------------------------------------------------------


def _reading(net: NetworkModel, t: float, north: int, others: int = 6) -> IntersectionSnapshot:
    inter = net["A"]
    lanes = {ln: (north if ap.index == 0 else others) // 2 for ap in inter.approaches
             for ln in ap.lanes}  # fmt: skip
    snap = snapshot_for(inter, lane_queues=lanes, time=t)
    approaching = list(snap.veh_approaching)
    approaching[0] = north
    from dataclasses import replace

    return replace(snap, veh_approaching=tuple(approaching))


def _run(
    diag: DetectorDiagnostics, net: NetworkModel, readings: list[int], start: int = 0
) -> IntersectionSnapshot:
    seen = None
    for t, north in enumerate(readings, start=start):
        seen = diag.condition(_reading(net, float(t), north, others=6 + 2 * ((t // 20) % 2)))
    assert seen is not None
    return seen


def test_no_activity_fails_a_silent_detector_and_places_a_call() -> None:
    net = _network()
    diag = DetectorDiagnostics(net, DiagnosticLimits(no_activity_s=100))
    seen = _run(diag, net, [3] * 50 + [0] * 99)
    assert diag.failed() == {}
    assert seen.veh_approaching[0] == 0
    seen = _run(diag, net, [0, 0], start=149)
    assert diag.failed() == {"A": {0: "no_activity"}}
    assert seen.veh_approaching[0] >= 2  # the constant call: at least a vehicle per lane
    north_links = [k.index for k in net["A"].links if k.approach == 0]
    assert all(seen.veh_queue_by_link[i] >= 1 for i in north_links)
    assert diag.summary()["events"][0]["reason"] == "no_activity"


def test_max_presence_fails_a_detector_stuck_at_one_value() -> None:
    net = _network()
    diag = DetectorDiagnostics(net, DiagnosticLimits(max_presence_s=60))
    _run(diag, net, [4, 5] * 100)  # a real count keeps changing
    assert diag.failed() == {}
    diag = DetectorDiagnostics(net, DiagnosticLimits(max_presence_s=60))
    _run(diag, net, [4, 5] * 10 + [40] * 61)
    assert diag.failed() == {"A": {0: "max_presence"}}


def test_erratic_counts_fail_a_chattering_detector() -> None:
    net = _network()
    diag = DetectorDiagnostics(net, DiagnosticLimits(erratic_changes_per_min=50))
    _run(diag, net, [4, 5] * 100)  # 1 vehicle change per second: 60 per minute... too many
    assert diag.failed() == {"A": {0: "erratic_counts"}}
    diag = DetectorDiagnostics(net, DiagnosticLimits(erratic_changes_per_min=80))
    _run(diag, net, [4, 5] * 100)
    assert diag.failed() == {}
    _run(diag, net, [0, 8] * 20, start=200)
    assert diag.failed() == {"A": {0: "erratic_counts"}}


def test_diagnostics_off_and_healthy_detectors_leave_snapshots_alone() -> None:
    net = _network()
    diag = DetectorDiagnostics(net, DiagnosticLimits(0, 0, 0))
    snap = _reading(net, 0.0, 0)
    for t in range(1000):
        assert diag.condition(_reading(net, float(t), 0)) == _reading(net, float(t), 0)
    assert diag.summary()["failed"] == 0
    del snap

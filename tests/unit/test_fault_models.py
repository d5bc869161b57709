"""Fault models without SUMO: detector readings, the faulty bus, failing agents."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np
import pytest
from _hand_made import plus_intersection, snapshot_for

from crosslight.comm.bus import InProcessBus, NeighbourMessage
from crosslight.control.base import Observation, SignalStatus, Stage
from crosslight.control.failsafe import AgentFailure
from crosslight.faults.agents import FaultyAgents
from crosslight.faults.detectors import STUCK_ON_PER_LANE, DetectorFaults, pick_approaches
from crosslight.faults.messages import FaultyBus
from crosslight.faults.plan import FaultPlan, parse_fault
from crosslight.faults.runtime import DayFaults
from crosslight.model.topology import NetworkModel


def _network() -> NetworkModel:
    return NetworkModel(
        "hand-made",
        {t: plus_intersection(t, neighbours=("A", "B", "C")) for t in ("A", "B", "C")},
    )


def _snap(tls: str, queue: int = 4, time: float = 10.0):  # type: ignore[no-untyped-def]
    inter = _network()[tls]
    lanes = {ln: queue for ap in inter.approaches for ln in ap.lanes}
    return snapshot_for(inter, lane_queues=lanes, time=time)


def test_share_of_approaches_is_seeded_and_counted() -> None:
    net = _network()  # 3 intersections x 4 approaches
    fault = parse_fault("stuck-off:share=0.25")
    a = pick_approaches(net, fault, np.random.default_rng(1))
    b = pick_approaches(net, fault, np.random.default_rng(1))
    assert a == b and len(a) == 3
    others = {pick_approaches(net, fault, np.random.default_rng(s)) for s in range(2, 8)}
    assert len(others | {a}) > 1  # another seed, other approaches
    only_b = pick_approaches(net, parse_fault("stuck-off:share=0.5,at=B"), np.random.default_rng(3))
    assert {x.tls_id for x in only_b} == {"B"} and len(only_b) == 2


@pytest.mark.parametrize("kind", ["stuck-on", "stuck-off"])
def test_stuck_detectors_rewrite_their_approach_and_links_only(kind: str) -> None:
    net = _network()
    faults = DetectorFaults(
        net, [parse_fault(f"{kind}:share=1,at=A")], np.random.SeedSequence(0), begin_s=0
    )
    true = _snap("A")
    seen = faults.apply(true)
    expected = STUCK_ON_PER_LANE * 2 if kind == "stuck-on" else 0  # two lanes per approach
    assert seen.veh_queue == (expected,) * 4
    assert seen.veh_approaching == (expected,) * 4
    vehicle_links = [k.index for k in net["A"].links if not k.is_pedestrian]
    per_link = STUCK_ON_PER_LANE if kind == "stuck-on" else 0
    assert all(seen.veh_queue_by_link[i] == per_link for i in vehicle_links)
    assert seen.ped_waiting == true.ped_waiting  # pedestrians are not detector faults
    assert faults.apply(_snap("B")) == _snap("B")  # other intersections untouched


def test_fault_window_and_dropout_rate() -> None:
    net = _network()
    windowed = DetectorFaults(
        net, [parse_fault("stuck-off:share=1,at=A,start=100,duration=50")],
        np.random.SeedSequence(0), begin_s=1000,
    )  # fmt: skip
    assert windowed.apply(_snap("A", time=1099)).veh_queue == (8,) * 4
    assert windowed.apply(_snap("A", time=1100)).veh_queue == (0,) * 4
    assert windowed.apply(_snap("A", time=1150)).veh_queue == (8,) * 4
    dropout = DetectorFaults(
        net, [parse_fault("dropout:share=1,at=A,rate=0.3")], np.random.SeedSequence(5), 0
    )
    lost = [dropout.apply(_snap("A", time=t)).veh_queue[0] == 0 for t in range(1000)]
    assert 0.24 < np.mean(lost) < 0.36
    for t in range(3000, 3020):  # a detector's whole reading is lost, or none of it
        reading = dropout.apply(_snap("A", time=t))
        for ap in net["A"].approaches:
            links = {reading.veh_queue_by_link[k.index] for k in net["A"].links
                     if k.approach == ap.index}  # fmt: skip
            assert links == ({0} if reading.veh_queue[ap.index] == 0 else {4})


def test_noise_is_unbiased_and_never_negative() -> None:
    net = _network()
    noisy = DetectorFaults(net, [parse_fault("noise:share=1,at=A,rate=2")],
                           np.random.SeedSequence(3), 0)  # fmt: skip
    values = np.array([noisy.apply(_snap("A", queue=1, time=t)).veh_queue for t in range(1000)])
    assert values.min() >= 0
    assert values.std() > 1.0
    assert abs(values.mean() - 2.0) < 0.6  # clipping at 0 lifts it a little


def _message(sender: str, t: float) -> NeighbourMessage:
    return NeighbourMessage(sender, t, 1.0, 0)


def test_faulty_bus_loses_and_delays_only_affected_senders() -> None:
    inner = InProcessBus()
    bus = FaultyBus(
        inner, [parse_fault("message-loss:p=0.3,at=A"), parse_fault("message-delay:s=5,at=A")],
        np.random.SeedSequence(1),
    )  # fmt: skip
    arrived = 0
    for t in range(1000):
        bus.publish(_message("A", float(t)), ["B"])
        bus.publish(_message("C", float(t)), ["B"])
        box = {m.sender: m for m in bus.inbox("B", float(t))}
        assert box["C"].sent_at == t  # unaffected sender: on time
        if "A" in box:
            assert t - box["A"].sent_at >= 5
            arrived += box["A"].sent_at == t - 5
    assert 0.25 < bus.lost / 1000 < 0.35
    assert 0.6 < arrived / 1000 < 0.75
    assert bus.summary()["sent"] == 2000


def test_old_messages_age_out_of_the_inner_bus() -> None:
    bus = FaultyBus(InProcessBus(max_age_s=3.0), [parse_fault("message-delay:s=5")],
                    np.random.SeedSequence(1))  # fmt: skip
    bus.publish(_message("A", 0.0), ["B"])
    assert bus.inbox("B", 4.0) == ()  # not delivered yet
    assert bus.inbox("B", 5.0) == ()  # delivered, but 5 s old: aged out


class _Always:
    name = "always"
    drives_signals = True

    def decide(self, time: float, observations: Mapping[str, Observation]) -> Mapping[str, int]:
        return dict.fromkeys(observations, 1)


def _obs(net: NetworkModel, *, may_switch: bool = True) -> dict[str, Observation]:
    status = SignalStatus(0, Stage.GREEN, 10.0, may_switch, (0, 1))
    return {t: Observation(_snap(t), status) for t in net.ids}


def test_agent_exception_every_nth_decision_point_names_the_agent() -> None:
    net = _network()
    faulty = FaultyAgents(_Always(), net.ids, [parse_fault("agent-exception:every=3,at=B")],
                          np.random.SeedSequence(0))  # fmt: skip
    assert faulty.decide(0, _obs(net, may_switch=False)) == {"A": 1, "B": 1, "C": 1}
    faulty.decide(1, _obs(net))
    with pytest.raises(AgentFailure) as info:
        faulty.decide(2, _obs(net))  # the third time it is asked
    without_b = {k: v for k, v in _obs(net).items() if k != "B"}
    for t in range(3, 10):  # on its fallback plan, B is not asked, so it does not count
        faulty.decide(t, without_b)
    assert info.value.tls_ids == ("B",)
    assert info.value.proposals == {"A": 1, "C": 1}
    assert faulty.injected == 1


def test_agent_hang_sleeps_and_reports_itself() -> None:
    net = _network()
    faulty = FaultyAgents(_Always(), net.ids, [parse_fault("agent-hang:every=1,seconds=0.05")],
                          np.random.SeedSequence(0))  # fmt: skip
    (target,) = faulty.targets[0][1]
    import time

    started = time.thread_time()
    faulty.decide(0, _obs(net))
    assert time.thread_time() - started >= 0.05  # CPU time: a spinning agent
    assert faulty.slow_agents() == (target,)


def test_day_faults_are_reproducible_and_independent_per_target() -> None:
    net = _network()
    one = FaultPlan(faults=(parse_fault("stuck-off:share=0.5"),))
    two = FaultPlan(faults=(parse_fault("stuck-off:share=0.5"), parse_fault("message-loss:0.3")))
    picks = [DayFaults(p, net, 1, 0, 0).describe()["detectors"] for p in (one, one, two)]
    assert picks[0] == picks[1] == picks[2]  # a message fault does not move detector faults
    other_day = DayFaults(one, net, 1, 1, 0).describe()["detectors"]
    other_seed = DayFaults(one, net, 2, 0, 0).describe()["detectors"]
    assert picks[0] != other_day or picks[0] != other_seed


def test_the_fault_table_shows_counts_per_run_as_whole_numbers_where_they_are(
    tmp_path: Path,
) -> None:
    from crosslight.report.blocks import Table
    from crosslight.report.faults import faults_section

    (tmp_path / "faults.csv").write_text(
        "fault,controller,seed,degradation_pct,shield_violations,monitor_latches,aborted,"
        "x_detectors_failed,x_agent_fallback_steps\n"
        "stuck-on,max-pressure,1,12.5,0,0,False,11,102\n"
        "stuck-on,max-pressure,2,10.5,0,0,False,11,103\n"
    )
    (table,) = [b for b in faults_section(tmp_path) if isinstance(b, Table)]
    (row,) = table.rows
    assert row[-2:] == ("11", "102.5")  # a mean of counts: whole where the runs agree

"""The learners' compact machinery on hand-made intersections: sharing, fallback, frozen
evaluation, the paper-literal preset, and max-pressure-ped."""

from __future__ import annotations

from pathlib import Path

from _hand_made import as_present, plus_intersection, reset_on_plus_pair, snapshot_for

from crosslight.control.actions import build_action_set
from crosslight.control.base import Observation, SignalStatus, Stage
from crosslight.control.maxpressure import MaxPressure
from crosslight.control.maxpressure_ped import MaxPressurePed, pedestrian_pressure
from crosslight.control.options import ControllerOptions
from crosslight.control.qlearning import from_options, maql, marl
from crosslight.control.registry import make_controller
from crosslight.model.snapshot import IntersectionSnapshot
from crosslight.model.topology import Intersection, NetworkModel

NS_LEFTS, NS_THROUGH, EW_LEFTS, EW_THROUGH = range(4)


def _snap(inter: Intersection, t: float, lanes: dict[str, int]) -> IntersectionSnapshot:
    return as_present(inter, snapshot_for(inter, lane_queues=lanes, time=t))


def _observe(network: NetworkModel, t: float, action: int) -> dict[str, Observation]:
    aset = build_action_set(network["A"], 4)
    status = SignalStatus(action, Stage.GREEN, 12.0, True, aset.successors(action))
    return {
        tls: Observation(_snap(network[tls], t, {f"E2{tls}_0": 9, f"N2{tls}_0": 1}), status)
        for tls in network.ids
    }


def test_one_shared_table_for_intersections_of_one_kind() -> None:
    controller = maql(ControllerOptions(decision_interval_s=1, learner_state="compact"))
    reset_on_plus_pair(controller)
    tables = {id(run.agent.table) for run in controller._agents.values()}
    assert len(tables) == 1
    unshared = maql(ControllerOptions(decision_interval_s=1, learner_state="compact", share=False))
    reset_on_plus_pair(unshared)
    assert len({id(run.agent.table) for run in unshared._agents.values()}) == 2


def test_unfamiliar_states_act_as_max_pressure_and_are_counted() -> None:
    controller = maql(
        ControllerOptions(decision_interval_s=1, learner_state="compact", fallback_visits=1000)
    )
    network = reset_on_plus_pair(controller)
    controller._epsilon_today = 0.0  # no exploration: every unfamiliar decision falls back
    for t in range(5):
        proposals = controller.decide(float(t), _observe(network, float(t), NS_THROUGH))
        assert proposals == {"A": EW_THROUGH, "B": EW_THROUGH}  # max-pressure's choice
    stats = controller.stats()
    assert stats["decisions"] == 10 and stats["fallback"] == 10
    assert stats["fallback_share"] == 1.0 and stats["tables"] == 1
    # learning went on from the fallback's transitions, into the one shared table
    assert isinstance(stats["states"], int) and stats["states"] >= 1


def test_frozen_evaluation_changes_no_q_value(tmp_path: Path) -> None:
    trainer = maql(
        ControllerOptions(decision_interval_s=1, learner_state="compact", fallback_visits=0)
    )
    network = reset_on_plus_pair(trainer)
    for t in range(30):
        trainer.decide(float(t), _observe(network, float(t), (t // 3) % 4))
    trainer.save_policy(tmp_path / "p.npz")
    frozen = maql(ControllerOptions(decision_interval_s=1, learner_state="compact", greedy=True))
    frozen.load_policy(tmp_path / "p.npz")
    network = reset_on_plus_pair(frozen)
    # loading re-shares the table that the file stores once per intersection
    assert len({id(run.agent.table) for run in frozen._agents.values()}) == 1
    table = frozen._agents["A"].agent.table
    before = {s: list(table.values(s)) for s in table.states()}
    for t in range(30):
        frozen.decide(float(t), _observe(network, float(t), (t // 3) % 4))
    assert {s: list(table.values(s)) for s in table.states()} == before


def test_marl_uses_the_same_machinery_without_pedestrians() -> None:
    options = ControllerOptions()
    m, v = from_options(options, pedestrians=True), from_options(options, pedestrians=False)
    assert m.state == v.state == "phase" and m.share and v.share
    assert m.semi_mdp and v.semi_mdp and m.fallback_visits == v.fallback_visits > 0
    assert m.phase.pedestrians and not v.phase.pedestrians
    assert m.compact.pedestrians and not v.compact.pedestrians
    assert not v.neighbours and not v.per_person
    assert marl(options).name == "marl"


def test_paper_literal_is_the_papers_settings() -> None:
    s = from_options(ControllerOptions(paper_literal=True, share=True), pedestrians=True)
    assert s.state == "queues" and s.gamma == 0.5 and s.epsilon == 0.3
    assert s.epsilon_final is None and s.fallback_visits == 0 and s.alpha_floor == 0.0
    assert s.vehicle_bins == s.pedestrian_bins == (0.0, 1.0, 3.0, 6.0, 10.0)
    assert s.pedestrian_ends and not s.semi_mdp


def test_max_pressure_ped_adds_waiting_persons_to_the_phases_serving_them() -> None:
    inter = plus_intersection()
    aset = build_action_set(inter, 4)
    # 3 vehicles on E's right+through lane (EW through: 2 movements, pressure 6), 7 persons
    # at the crosswalk over E (WALK with NS through)
    snap = snapshot_for(
        inter, lane_queues={"E2C_0": 3}, ped_waiting=((0, 0), (4, 3), (0, 0), (0, 0))
    )
    assert pedestrian_pressure(inter, snap, aset.actions[NS_THROUGH]) == 7
    assert pedestrian_pressure(inter, snap, aset.actions[EW_THROUGH]) == 0
    ctrl = MaxPressurePed()
    base = MaxPressure().action_pressure(inter, snap, aset.actions[NS_THROUGH])
    assert ctrl.action_pressure(inter, snap, aset.actions[NS_THROUGH]) == base + 7.0
    ctrl.reset(NetworkModel("h", {inter.id: inter}), {inter.id: aset}, seed=0)
    status = SignalStatus(EW_THROUGH, Stage.GREEN, 12.0, True, aset.successors(EW_THROUGH))
    assert ctrl.decide(12.0, {inter.id: Observation(snap, status)}) == {inter.id: NS_THROUGH}
    assert make_controller("max-pressure-ped").name == "max-pressure-ped"

"""The maql / marl controllers on hand-made intersections: Algorithm 1's decision rule."""

from __future__ import annotations

from pathlib import Path

import pytest
from _hand_made import plus_intersection, snapshot_for

from crosslight.control.actions import build_action_set
from crosslight.control.base import Observation, SignalStatus, Stage
from crosslight.control.options import ControllerOptions
from crosslight.control.qlearning import QLearningController, maql, marl
from crosslight.model.topology import NetworkModel


def _network() -> NetworkModel:
    a = plus_intersection("A", neighbours=("B",))
    b = plus_intersection("B", neighbours=("A",))
    return NetworkModel("hand-made", {"A": a, "B": b})


def _status(action: int, *, may_switch: bool, legal: tuple[int, ...]) -> SignalStatus:
    return SignalStatus(action, Stage.GREEN, 10.0, may_switch, legal)


def _observations(
    network: NetworkModel,
    *,
    may_switch: bool,
    legal: tuple[int, ...],
    queue: int = 2,
    peds: int = 0,
) -> dict[str, Observation]:
    return {
        tls_id: Observation(
            snapshot_for(
                network[tls_id],
                veh_queue=(queue, 0, queue, 0),
                ped_waiting=((peds, 0), (0, 0), (0, 0), (0, 0)),
            ),
            _status(0, may_switch=may_switch, legal=legal),
        )
        for tls_id in network.ids
    }


def _ready(controller: QLearningController, seed: int = 1) -> NetworkModel:
    network = _network()
    sets = {tls: build_action_set(network[tls], 4) for tls in network.ids}
    controller.reset(network, sets, seed)
    return network


def test_no_decision_while_the_shield_forbids_switching() -> None:
    controller = maql(ControllerOptions(decision_interval_s=5))
    network = _ready(controller)
    for t in range(30):
        assert (
            controller.decide(float(t), _observations(network, may_switch=False, legal=(0,))) == {}
        )


def test_decisions_only_at_intervals_and_only_legal_actions() -> None:
    controller = maql(ControllerOptions(decision_interval_s=5))
    network = _ready(controller)
    decided_at: list[int] = []
    for t in range(60):
        proposals = controller.decide(
            float(t), _observations(network, may_switch=True, legal=(0, 2))
        )
        if proposals:
            decided_at.append(t)
            assert set(proposals) == {"A", "B"}
            assert set(proposals.values()) <= {0, 2}
    assert decided_at == list(range(0, 60, 5))


def test_same_seed_same_choices_other_seed_differs() -> None:
    def choices(seed: int) -> list[int]:
        controller = maql(ControllerOptions(decision_interval_s=1))
        network = _ready(controller, seed)
        out: list[int] = []
        for t in range(200):
            observations = _observations(network, may_switch=True, legal=(0, 1, 2, 3))
            out.extend(controller.decide(float(t), observations).values())
        return out

    assert choices(3) == choices(3)
    assert choices(3) != choices(4)


def test_maql_reward_counts_pedestrians_and_marl_does_not() -> None:
    with_peds = {}
    for name, controller in (("maql", maql(ControllerOptions(decision_interval_s=5))),
                             ("marl", marl(ControllerOptions(decision_interval_s=5)))):  # fmt: skip
        network = _ready(controller)
        for t in range(10):
            controller.decide(
                float(t), _observations(network, may_switch=False, legal=(0,), peds=6)
            )
        quiet = controller.mean_reward()
        controller.reset(
            network, {tls: build_action_set(network[tls], 4) for tls in network.ids}, 1
        )
        for t in range(10):
            controller.decide(
                float(t), _observations(network, may_switch=False, legal=(0,), peds=0)
            )
        with_peds[name] = quiet - controller.mean_reward()
    # eq. (1): 6 waiting pedestrians cost w3/(2|N_i|)·6 = (1/3)/8·6 = 0.25 per step at A and B
    assert with_peds["maql"] == pytest.approx(-0.25)
    assert with_peds["marl"] == 0.0


def test_agents_persist_across_days_and_policy_round_trips(tmp_path: Path) -> None:
    controller = maql(ControllerOptions(decision_interval_s=1))
    network = _ready(controller)
    for t in range(100):
        controller.decide(float(t), _observations(network, may_switch=True, legal=(0, 1, 2, 3)))
    controller.end_day()
    _ready(controller, seed=2)  # next day: same agents, learning kept
    learned = {k: run.agent.table.states() for k, run in controller._agents.items()}
    assert all(len(list(states)) > 0 for states in learned.values())
    path = tmp_path / "policy.npz"
    controller.save_policy(path)
    fresh = maql(ControllerOptions(decision_interval_s=1, greedy=True))
    fresh.load_policy(path)
    _ready(fresh)
    for tls_id, run in controller._agents.items():
        other = fresh._agents[tls_id].agent.table
        for state in run.agent.table.states():
            assert list(other.values(state)) == list(run.agent.table.values(state))


def test_backoff_acts_on_the_vehicle_table_until_a_state_is_familiar(tmp_path: Path) -> None:
    controller = maql(
        ControllerOptions(decision_interval_s=1, backoff_visits=3, learner_state="queues")
    )
    network = _ready(controller)
    run = controller._agents["A"]
    assert run.coarse is not None
    for t in range(12):  # one constant situation: the full state becomes familiar
        controller.decide(float(t), _observations(network, may_switch=True, legal=(0, 1)))
    # the first three decisions in the (unseen) full state were the coarse agent's
    assert run.coarse.decisions == 3
    assert run.agent.decisions == 12 - 3
    assert run.coarse.updates == run.agent.updates == 11  # both learn from every transition
    controller.save_policy(tmp_path / "p.npz")
    again = maql(ControllerOptions(decision_interval_s=1, backoff_visits=3, learner_state="queues"))
    again.load_policy(tmp_path / "p.npz")
    _ready(again)
    assert again._agents["A"].coarse is not None
    assert again._agents["A"].coarse.updates == 11

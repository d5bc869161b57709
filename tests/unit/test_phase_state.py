"""The phase-competition learner state: one key per legal candidate, its features, and the
controller that learns one value per key (control/phase_state.py)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from _hand_made import (
    as_present,
    green_status,
    plus_intersection,
    plus_pair,
    reset_on_plus_pair,
    snapshot_for,
)
from hypothesis import given
from hypothesis import strategies as st

from crosslight.control.actions import build_action_set
from crosslight.control.base import Observation, SignalStatus, Stage
from crosslight.control.compact_state import signed_bin
from crosslight.control.maxpressure import MaxPressure
from crosslight.control.options import ControllerOptions
from crosslight.control.phase_state import (
    PhaseChoices,
    PhaseStateSettings,
    advantages,
    encode_choices,
    waiting_at_walk,
)
from crosslight.control.qlearning import from_options, maql, marl
from crosslight.errors import ConfigError
from crosslight.model.topology import NetworkModel

NS_LEFTS, NS_THROUGH, EW_LEFTS, EW_THROUGH = range(4)


def test_advantage_is_pressure_over_the_best_other_candidate() -> None:
    assert advantages([5.0, 2.0, 7.0]) == (-2.0, -5.0, 2.0)
    assert advantages([3.0]) == (0.0,)
    # a tie: nobody has a positive advantage, so max-pressure's tie rule decides
    assert advantages([4.0, 4.0]) == (0.0, 0.0)


def test_one_key_per_candidate_with_its_own_features() -> None:
    inter = plus_intersection()
    aset = build_action_set(inter, 4)
    settings = PhaseStateSettings(long_wait_s=0.0)
    snap = snapshot_for(
        inter,
        lane_queues={"N2C_0": 9, "E2C_0": 4},
        ped_waiting=((2, 1), (0, 0), (0, 0), (0, 0)),  # over the N leg: WALK with EW through
    )
    legal = (NS_THROUGH, EW_LEFTS, EW_THROUGH)
    choices = encode_choices(settings, inter, aset, as_present(inter, snap), green_status(1, legal))
    assert choices.candidates == legal
    keep, adv, served, ped, el = choices.key_of(NS_THROUGH)
    assert (keep, served, ped, el) == (1, 2, 0, 1)  # 9 halting served: bin 8+; 12 s green
    k2, adv2, served2, ped2, el2 = choices.key_of(EW_THROUGH)
    assert (k2, served2, ped2, el2) == (0, 1, 1, 1)  # 4 halting on E: bin 3-7; 3 persons
    pressures_ns_over_ew = adv > 0 and adv2 <= 0
    assert pressures_ns_over_ew  # NS presses harder: only its advantage is positive
    assert adv == signed_bin(5.0, settings.advantage_edges)
    assert choices.fallback == NS_THROUGH


def test_marl_keys_have_no_pedestrian_feature() -> None:
    inter = plus_intersection()
    aset = build_action_set(inter, 4)
    snap = as_present(inter, snapshot_for(inter))
    full = encode_choices(PhaseStateSettings(), inter, aset, snap, green_status(1, (1, 2, 3)))
    vehicles = PhaseStateSettings(pedestrians=False)
    short = encode_choices(vehicles, inter, aset, snap, green_status(1, (1, 2, 3)))
    assert {len(k) for k in short.keys} == {len(full.keys[0]) - 1}


def test_walk_counts_the_people_at_crosswalks_the_phase_serves() -> None:
    inter = plus_intersection()
    aset = build_action_set(inter, 4)
    snap = snapshot_for(inter, ped_waiting=((1, 0), (2, 2), (0, 0), (0, 0)))
    ns = aset.actions[NS_THROUGH].green
    ew = aset.actions[EW_THROUGH].green
    assert (waiting_at_walk(inter, snap, ns), waiting_at_walk(inter, snap, ew)) == (4, 1)


def test_fallback_is_max_pressures_choice() -> None:
    inter = plus_intersection()
    aset = build_action_set(inter, 4)
    snap = as_present(inter, snapshot_for(inter, lane_queues={"E2C_0": 9, "W2C_0": 5, "N2C_0": 1}))
    status = green_status(NS_THROUGH, aset.successors(NS_THROUGH))
    mp = MaxPressure()
    mp.reset(NetworkModel("hand", {inter.id: inter}), {inter.id: aset}, seed=0)
    expected = mp.decide(12.0, {inter.id: Observation(snap, status)})[inter.id]
    choices = encode_choices(PhaseStateSettings(), inter, aset, snap, status)
    assert choices.fallback == expected == EW_THROUGH


def test_bad_edges_are_refused() -> None:
    with pytest.raises(ConfigError):
        PhaseStateSettings(advantage_edges=(1.0, 0.0))
    with pytest.raises(ConfigError):
        PhaseStateSettings(long_wait_s=-1.0)


# -- the controller -------------------------------------------------------------------------
def _observe(network: NetworkModel, t: float, action: int) -> dict[str, Observation]:
    aset = build_action_set(network["A"], 4)
    status = SignalStatus(action, Stage.GREEN, 12.0, True, aset.successors(action))
    return {
        tls: Observation(
            as_present(
                network[tls], snapshot_for(network[tls], lane_queues={f"E2{tls}_0": 9}, time=t)
            ),
            status,
        )
        for tls in network.ids
    }


def _phase(**kw: object) -> ControllerOptions:
    return ControllerOptions(decision_interval_s=1, learner_state="phase", **kw)  # type: ignore[arg-type]


def test_phase_learners_share_one_single_value_table() -> None:
    controller = maql(_phase())
    reset_on_plus_pair(controller)
    tables = {id(run.agent.table) for run in controller._agents.values()}
    assert len(tables) == 1
    assert controller._agents["A"].agent.table.n_actions == 1
    assert from_options(_phase(), pedestrians=False).phase.pedestrians is False
    assert marl(_phase()).settings.state == "phase"


def test_unfamiliar_keys_act_as_max_pressure() -> None:
    controller = maql(_phase(fallback_visits=1000))
    network = reset_on_plus_pair(controller)
    controller._epsilon_today = 0.0
    for t in range(5):
        proposals = controller.decide(float(t), _observe(network, float(t), NS_THROUGH))
        assert proposals == {"A": EW_THROUGH, "B": EW_THROUGH}
    stats = controller.stats()
    assert isinstance(stats["states"], int)
    assert stats["fallback"] == 10 and stats["states"] >= 1  # it learned meanwhile


def test_situation_value_and_candidate_value_share_one_td_error() -> None:
    controller = maql(_phase(fallback_visits=0, semi_mdp=False, gamma=0.5, alpha_floor=0.0))
    inter = plus_intersection("A")
    network = NetworkModel("one", {"A": inter})
    controller.reset(network, {"A": build_action_set(inter, 4)}, 1)
    controller._epsilon_today = 0.0
    observe = _observe(plus_pair(), 0.0, NS_THROUGH)
    controller.decide(0.0, {"A": observe["A"]})
    run = controller._agents["A"]
    key, sigma = run.state, run.situation_key
    assert key is not None and sigma is not None and run.situation is not None
    controller.decide(1.0, {"A": _observe(plus_pair(), 1.0, NS_THROUGH)["A"]})
    # both tables started at 0 and took the same error with the same α (first visit: α0)
    a_value = run.agent.table.value(key, 0)
    v_value = run.situation.table.value(sigma, 0)
    assert a_value < 0.0 and a_value == pytest.approx(v_value)
    assert run.situation.table.visit_count(sigma, 0) == 1


def test_the_update_moves_the_chosen_key_toward_reward_plus_best_next() -> None:
    controller = maql(_phase(fallback_visits=0, semi_mdp=False, gamma=0.5, alpha_floor=0.0))
    network = reset_on_plus_pair(controller)
    controller._epsilon_today = 0.0
    controller.decide(0.0, _observe(network, 0.0, NS_THROUGH))
    first = controller._agents["A"].state
    assert first is not None
    controller.decide(1.0, _observe(network, 1.0, NS_THROUGH))
    table = controller._agents["A"].agent.table
    # the first key of A was updated once (and B's too, into the same shared table): its
    # value is no longer zero, since the queues made the reward negative
    assert table.visit_count(first, 0) >= 1
    assert table.value(first, 0) < 0.0


def test_frozen_phase_policy_changes_no_value(tmp_path: Path) -> None:
    trainer = maql(_phase(fallback_visits=0))
    network = reset_on_plus_pair(trainer)
    for t in range(30):
        trainer.decide(float(t), _observe(network, float(t), (t // 3) % 4))
    trainer.save_policy(tmp_path / "p.npz")
    frozen = maql(_phase(greedy=True))
    frozen.load_policy(tmp_path / "p.npz")
    network = reset_on_plus_pair(frozen)
    table = frozen._agents["A"].agent.table
    assert len({id(run.agent.table) for run in frozen._agents.values()}) == 1
    situations = {id(run.situation.table) for run in frozen._agents.values() if run.situation}
    assert len(situations) == 1  # V(σ) is saved and shared again too
    v_table = frozen._agents["A"].situation.table  # type: ignore[union-attr]
    assert len(v_table) >= 1
    before = {s: list(table.values(s)) for s in table.states()}
    for t in range(30):
        frozen.decide(float(t), _observe(network, float(t), (t // 3) % 4))
    assert {s: list(table.values(s)) for s in table.states()} == before
    # a compact-state run refuses the phase policy
    compact = maql(ControllerOptions(decision_interval_s=1, greedy=True, learner_state="compact"))
    compact.load_policy(tmp_path / "p.npz")
    with pytest.raises(ConfigError):
        reset_on_plus_pair(compact)


def test_a_tie_between_candidates_goes_to_the_one_max_pressure_picks() -> None:
    choices = PhaseChoices(
        candidates=(0, 1, 2, 3), keys=((0,), (0,), (0,), (1,)), fallback=1,
        pressures=(2.0, 6.0, 4.0, 6.0),
    )  # fmt: skip
    assert choices.max_pressure_among([0, 1, 2], current=0, n_actions=4) == 1
    assert choices.max_pressure_among([0, 2], current=0, n_actions=4) == 2
    # equal pressures: the current action, then the cyclic order after it
    assert choices.max_pressure_among([1, 3], current=3, n_actions=4) == 3
    assert choices.max_pressure_among([1, 3], current=2, n_actions=4) == 3
    assert choices.max_pressure_among([2], current=0, n_actions=4) == 2


def test_a_frozen_policy_that_values_every_candidate_alike_acts_as_max_pressure() -> None:
    # every key known and worth the same: the frozen choice is max-pressure's, not the
    # lowest-numbered candidate's (which starved phases on resco:grid4x4)
    frozen = maql(_phase(greedy=True, fallback_visits=1))
    network = reset_on_plus_pair(frozen)
    settings = frozen.settings.phase
    for t in range(5):
        observations = _observe(network, float(t), NS_THROUGH)
        expected = {}
        for tls, obs in observations.items():
            run = frozen._agents[tls]
            assert run.action_set is not None
            choices = encode_choices(settings, run.intersection, run.action_set, obs.snapshot,
                                     obs.signal)  # fmt: skip
            for key in choices.keys:
                run.agent.table.set_row(key, np.array([-1.0]), np.array([5]))
            expected[tls] = choices.fallback
        proposals = frozen.decide(float(t), observations)
        assert proposals == expected
        assert set(expected.values()) == {EW_THROUGH}  # and not NS_LEFTS, the lowest
    assert frozen.stats()["fallback"] == 0  # decided by the table, not the fallback


@given(st.lists(st.sampled_from([-3.5, -1.0, 0.0, 0.5, 2.0, 2.0, 7.25]), max_size=6))
def test_advantages_are_each_pressure_over_the_largest_other(pressures: list[float]) -> None:
    """The one-pass advantages are the definition's: p_i − max_{j≠i} p_j, float for float."""
    expected = tuple(
        p - max(q for j, q in enumerate(pressures) if j != i) if len(pressures) > 1 else 0.0
        for i, p in enumerate(pressures)
    )
    assert advantages(pressures) == expected

"""The merge of one parallel-training round: workers' tables from the same start."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from crosslight.errors import ConfigError
from crosslight.learn.policy import (
    Policy,
    SavedAgent,
    merge_policies,
    policy_from_bytes,
    policy_to_bytes,
    reseed_policy,
)
from crosslight.learn.qtable import QTable

ENCODER = {"kind": "compact", "queues": True}
Rows = dict[tuple[int, ...], tuple[list[float], list[int]]]


def policy(rows: Rows, decisions: int = 0, updates: int = 0, seed: int = 1) -> Policy:
    table = QTable(3)
    for state, (q, n) in rows.items():
        table.set_row(state, np.array(q, dtype=np.float64), np.array(n, dtype=np.int64))
    rng = dict(np.random.PCG64(seed).state)
    agent = SavedAgent(table=table, decisions=decisions, updates=updates, rng_state=rng)
    return Policy(action_set="nema-4", state_encoder=ENCODER, agents={"J1": agent})


def table(p: Policy) -> QTable:
    return p.agents["J1"].table


START = policy({(0,): ([-4.0, -1.0, 0.0], [4, 1, 0])}, decisions=10, updates=8)


def test_each_value_is_the_mean_of_the_workers_weighted_by_their_new_visits() -> None:
    a = policy({(0,): ([-6.0, -1.0, 0.0], [5, 1, 0])}, decisions=14, updates=11, seed=2)
    b = policy({(0,): ([-3.0, -2.0, 0.0], [7, 4, 0])}, decisions=17, updates=13, seed=3)
    merged = merge_policies(START, [a, b])
    q, n = table(merged).values((0,)), table(merged).visits((0,))
    # action 0: a added 1 visit, b 3 -> (1·-6 + 3·-3) / 4; action 1: only b updated it;
    # action 2: nobody did, the start's value stays
    assert q.tolist() == pytest.approx([-3.75, -2.0, 0.0])
    assert n.tolist() == [4 + 1 + 3, 1 + 0 + 3, 0]  # every update counted once
    agent = merged.agents["J1"]
    assert (agent.decisions, agent.updates) == (10 + 4 + 7, 8 + 3 + 5)
    assert agent.rng_state == a.agents["J1"].rng_state  # the first worker's streams go on


def test_a_state_one_worker_found_comes_in_with_its_values() -> None:
    a = policy({(0,): ([-4.0, -1.0, 0.0], [4, 1, 0]), (5,): ([-2.0, 0.0, 0.0], [2, 0, 0])})
    b = policy({(0,): ([-4.0, -1.0, 0.0], [4, 1, 0])})
    merged = table(merge_policies(START, [a, b]))
    assert merged.values((5,)).tolist() == [-2.0, 0.0, 0.0]
    assert merged.visits((5,)).tolist() == [2, 0, 0]
    assert merged.values((0,)).tolist() == [-4.0, -1.0, 0.0]  # nobody updated it: unchanged


def test_from_empty_tables_the_merge_weighs_by_visits() -> None:
    a = policy({(0,): ([-2.0, 0.0, 0.0], [1, 0, 0])}, decisions=3, updates=1)
    b = policy({(0,): ([-8.0, 0.0, 0.0], [3, 0, 0])}, decisions=5, updates=3)
    merged = merge_policies(None, [a, b])
    assert table(merged).values((0,)).tolist() == pytest.approx([-6.5, 0.0, 0.0])
    assert (merged.agents["J1"].decisions, merged.agents["J1"].updates) == (8, 4)


def test_one_worker_is_its_own_merge() -> None:
    only = policy({(0,): ([-4.1, -0.7, 0.0], [9, 3, 0]), (2,): ([0.3, 0.0, 0.0], [1, 0, 0])},
                  decisions=30, updates=20, seed=5)  # fmt: skip
    merged = merge_policies(START, [only])
    for state in table(only).states():
        assert table(merged).values(state).tolist() == table(only).values(state).tolist()
        assert table(merged).visits(state).tolist() == table(only).visits(state).tolist()
    assert merged.agents["J1"] == replace(only.agents["J1"], table=merged.agents["J1"].table)


def test_policies_of_other_settings_do_not_merge() -> None:
    other = replace(START, action_set="nema-8")
    with pytest.raises(ConfigError, match="merged"):
        merge_policies(START, [START, other])
    with pytest.raises(ValueError, match="at least one"):
        merge_policies(START, [])


def test_reseeding_gives_each_worker_its_own_reproducible_stream() -> None:
    one, two = reseed_policy(START, (1, 2, 1)), reseed_policy(START, (1, 3, 1))
    assert one.agents["J1"].rng_state != two.agents["J1"].rng_state
    assert one.agents["J1"].rng_state != START.agents["J1"].rng_state
    assert reseed_policy(START, (1, 2, 1)).agents["J1"].rng_state == one.agents["J1"].rng_state
    assert table(one) is table(START)  # the tables are shared, not copied


def test_a_policy_survives_the_trip_through_bytes() -> None:
    back = policy_from_bytes(policy_to_bytes(START))
    assert table(back).values((0,)).tolist() == [-4.0, -1.0, 0.0]
    assert back.agents["J1"].rng_state == START.agents["J1"].rng_state
    assert (back.agents["J1"].decisions, back.agents["J1"].updates) == (10, 8)

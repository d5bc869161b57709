"""The tail average of the policies saved at the last training days' ends."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from crosslight.errors import ConfigError
from crosslight.learn.policy import (
    Policy,
    SavedAgent,
    average_policies,
    load_policy,
    write_policy,
)
from crosslight.learn.qtable import QTable

ENCODER = {"kind": "compact", "queues": True}


def policy(rows: dict[tuple[int, ...], tuple[list[float], list[int]]], **kw: object) -> Policy:
    table = QTable(3)
    for state, (q, n) in rows.items():
        table.set_row(state, np.array(q, dtype=np.float64), np.array(n, dtype=np.int64))
    agent = SavedAgent(table=table, decisions=10, updates=9)
    return Policy(
        action_set=str(kw.get("action_set", "nema-4")), state_encoder=ENCODER,
        agents={"J1": agent},
    )  # fmt: skip


def test_each_value_is_the_mean_over_the_days_it_had_been_tried() -> None:
    day1 = policy({(0,): ([-4.0, 0.0, -2.0], [5, 0, 1])})
    day2 = policy({(0,): ([-6.0, -3.0, -2.0], [9, 2, 1]), (1,): ([-1.0, 0.0, 0.0], [1, 0, 0])})
    day3 = policy({(0,): ([-5.0, -5.0, -8.0], [12, 4, 2]), (1,): ([-3.0, -2.0, 0.0], [2, 1, 0])})
    mean = average_policies([day1, day2, day3]).agents["J1"].table
    # action 1 had not been tried on day 1: its 0.0 there is no estimate and is left out
    assert mean.values((0,)).tolist() == pytest.approx([-5.0, -4.0, -4.0])
    # a state the first day had not seen: the mean of the days that saw it
    assert mean.values((1,)).tolist() == pytest.approx([-2.0, -2.0, 0.0])
    # visit counts are the last day's (the fallback and "never untried" rules read them)
    assert mean.visits((0,)).tolist() == [12, 4, 2]


def test_the_greedy_choice_of_a_flipped_day_is_damped() -> None:
    # days 1 and 3 prefer action 0; day 2's noise flips it to action 1; the mean keeps 0
    days = [
        policy({(0,): ([-4.0, -4.2, 0.0], [50, 50, 0])}),
        policy({(0,): ([-4.3, -4.1, 0.0], [60, 60, 0])}),
        policy({(0,): ([-4.0, -4.2, 0.0], [70, 70, 0])}),
    ]
    assert int(np.argmax(days[1].agents["J1"].table.values((0,))[:2])) == 1
    mean = average_policies(days).agents["J1"].table.values((0,))
    assert int(np.argmax(mean[:2])) == 0


def test_one_policy_is_its_own_average_and_no_policy_is_an_error() -> None:
    only = policy({(0,): ([-1.0, -2.0, -3.0], [1, 1, 1])})
    same = average_policies([only]).agents["J1"].table
    assert same.values((0,)).tolist() == [-1.0, -2.0, -3.0]
    with pytest.raises(ValueError):
        average_policies([])


def test_policies_of_different_action_sets_are_refused() -> None:
    a = policy({(0,): ([-1.0, 0.0, 0.0], [1, 0, 0])})
    b = policy({(0,): ([-1.0, 0.0, 0.0], [1, 0, 0])}, action_set="program")
    with pytest.raises(ConfigError, match="averaged"):
        average_policies([a, b])


def test_an_averaged_policy_is_written_and_read_back(tmp_path: Path) -> None:
    days = [
        policy({(0, 1): ([-2.0, -4.0, 0.0], [3, 1, 0])}),
        policy({(0, 1): ([-4.0, -2.0, 0.0], [4, 2, 0])}),
    ]
    path = write_policy(tmp_path / "policy.npz", average_policies(days))
    back = load_policy(path)
    assert back.extra["averaged_days"] == 2
    assert back.agents["J1"].table.values((0, 1)).tolist() == pytest.approx([-3.0, -3.0, 0.0])
    assert back.agents["J1"].decisions == 10

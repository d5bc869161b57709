"""Saving and loading all agents' Q-tables, counters and settings as one file."""

from __future__ import annotations

import io
import json
import os
import stat
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from crosslight import __version__
from crosslight.errors import ConfigError
from crosslight.learn import (
    FORMAT_VERSION,
    QAgent,
    load_policy,
    make_exploration,
    save_policy,
    spawn_rngs,
)

IDS = ("J1", "cluster_7#8:x")  # SUMO ids may hold characters awkward in file names
ENCODER = {"vehicle_bins": [0.0, 1.0, 3.0], "grouping": "approach", "pedestrians": True}


def make_agents(seed: int = 1, n_actions: int = 4) -> dict[str, QAgent]:
    rngs = spawn_rngs(seed, IDS)
    return {
        tls_id: QAgent(n_actions, exploration=make_exploration("eps"), rng=rngs[tls_id])
        for tls_id in IDS
    }


def train(agents: dict[str, QAgent], steps: int = 300) -> None:
    for agent in agents.values():
        state: tuple[int, ...] = (0, 0)
        for _ in range(steps):
            action = agent.act(state, (0, 1, 3))
            next_state: tuple[int, ...] = (int(agent.rng.integers(0, 4)), action)
            if agent.rng.random() < 0.1:
                next_state = (*next_state, 9)  # states of another length must survive too
            agent.learn(state, action, -float(next_state[0]), next_state, (0, 1, 3))
            state = next_state


def save(path: Path, agents: dict[str, QAgent]) -> Path:
    return save_policy(path, agents, action_set="four", state_encoder=ENCODER, extra={"days": 3})


def test_round_trip_restores_tables_counters_and_random_streams(tmp_path: Path) -> None:
    agents = make_agents()
    train(agents)
    path = save(tmp_path / "policy.npz", agents)
    assert [p.name for p in tmp_path.iterdir()] == ["policy.npz"]  # no temp file left

    policy = load_policy(path)
    assert policy.action_set == "four"
    assert policy.state_encoder == ENCODER
    assert policy.crosslight_version == __version__
    assert policy.format_version == FORMAT_VERSION
    assert policy.extra == {"days": 3}

    fresh = make_agents(seed=999)
    policy.install(fresh)
    for tls_id, agent in agents.items():
        restored = fresh[tls_id]
        assert set(restored.table.states()) == set(agent.table.states())
        for state in agent.table.states():
            assert np.array_equal(restored.table.values(state), agent.table.values(state))
            assert np.array_equal(restored.table.visits(state), agent.table.visits(state))
        assert restored.counters() == agent.counters()
    # Continuing after a reload makes exactly the choices the original run would have made.
    train(agents, 50)
    train(fresh, 50)
    for tls_id, agent in agents.items():
        for state in agent.table.states():
            assert np.array_equal(fresh[tls_id].table.values(state), agent.table.values(state))


def test_a_policy_file_is_readable_as_an_ordinary_file(tmp_path: Path) -> None:
    old = os.umask(0o022)
    try:
        path = save(tmp_path / "policy.npz", make_agents())
    finally:
        os.umask(old)
    assert stat.S_IMODE(path.stat().st_mode) == 0o644  # not mkstemp's owner-only 0600


def test_empty_tables_round_trip(tmp_path: Path) -> None:
    policy = load_policy(save(tmp_path / "empty.npz", make_agents()))
    assert all(len(saved.table) == 0 for saved in policy.agents.values())


def test_missing_file(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match=r"nowhere\.npz does not exist"):
        load_policy(tmp_path / "nowhere.npz")


@pytest.mark.parametrize("content", [b"", b"not a zip at all", b"PK\x03\x04broken"])
def test_malformed_file(tmp_path: Path, content: bytes) -> None:
    path = tmp_path / "bad.npz"
    path.write_bytes(content)
    with pytest.raises(ConfigError, match=r"bad\.npz is not a readable crosslight policy"):
        load_policy(path)


def test_truncated_file(tmp_path: Path) -> None:
    agents = make_agents()
    train(agents)
    path = save(tmp_path / "cut.npz", agents)
    path.write_bytes(path.read_bytes()[:-200])
    with pytest.raises(ConfigError, match="not a readable crosslight policy"):
        load_policy(path)


def _write_npz(path: Path, header: object, **arrays: Any) -> None:
    buffer = io.BytesIO()
    raw = np.frombuffer(json.dumps(header).encode(), dtype=np.uint8)
    np.savez(buffer, header=raw, **arrays)
    path.write_bytes(buffer.getvalue())


def test_wrong_format_version(tmp_path: Path) -> None:
    path = tmp_path / "future.npz"
    _write_npz(
        path, {"format": "crosslight-policy", "format_version": 99, "crosslight_version": "9.0"}
    )
    with pytest.raises(ConfigError, match=r"format version 99.*crosslight 9\.0"):
        load_policy(path)


def test_other_npz_files_and_inconsistent_arrays_are_rejected(tmp_path: Path) -> None:
    other = tmp_path / "weights.npz"
    np.savez(other, w=np.zeros(3))
    with pytest.raises(ConfigError, match="not a readable crosslight policy"):
        load_policy(other)
    agents = make_agents()
    train(agents)
    path = save(tmp_path / "p.npz", agents)
    with np.load(path) as archive:
        arrays = {name: archive[name] for name in archive.files}
    header = json.loads(bytes(arrays.pop("header")).decode())
    arrays["a0_q"] = arrays["a0_q"][:, :2]  # a column short
    _write_npz(tmp_path / "q.npz", header, **arrays)
    with pytest.raises(ConfigError, match="inconsistent arrays"):
        load_policy(tmp_path / "q.npz")


def test_install_checks_ids_and_action_counts(tmp_path: Path) -> None:
    policy = load_policy(save(tmp_path / "p.npz", make_agents()))
    with pytest.raises(ConfigError, match=r"no agent for intersection.*J9"):
        policy.install({"J9": make_agents()["J1"]})
    with pytest.raises(ConfigError, match="4 actions in the policy but 6"):
        policy.install(make_agents(n_actions=6))


def test_require_matching_settings(tmp_path: Path) -> None:
    policy = load_policy(save(tmp_path / "p.npz", make_agents()))
    policy.require("four", dict(ENCODER))
    with pytest.raises(ConfigError, match=r"action set\(s\) 'four'.*'eight'"):
        policy.require("eight", ENCODER)
    with pytest.raises(ConfigError, match="other learner settings \\(pedestrians: "):
        policy.require("four", {**ENCODER, "pedestrians": False})


def test_a_policy_names_its_network_and_refuses_another(tmp_path: Path) -> None:
    agents = make_agents()
    path = save_policy(tmp_path / "p.npz", agents, action_set="four", state_encoder=ENCODER,
                       extra={"network": {"A": "1111", "B": "2222"}})  # fmt: skip
    policy = load_policy(path)
    policy.require_network({"A": "1111", "B": "2222"})
    with pytest.raises(ConfigError, match=r"another network: intersection\(s\) B .*1 of 2"):
        policy.require_network({"A": "1111", "B": "other"})
    with pytest.raises(ConfigError, match=r"intersection\(s\) C "):
        policy.require_network({"A": "1111", "C": "3333"})
    load_policy(save(tmp_path / "old.npz", agents)).require_network({"Z": "9"})  # unrecorded

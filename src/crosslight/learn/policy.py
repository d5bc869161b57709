"""Saving and loading every agent's Q-table and counters as one ``.npz`` file.

The file holds plain arrays only (it is read with ``allow_pickle=False``, so loading a policy
never runs code) plus one JSON header: format name and version, crosslight version, the
action-set name and state-encoder settings the tables were learned with, and per agent its
id, counters and random-generator state. Agents are stored by position (``a0_q``, ...), since
traffic-light ids may contain characters that are awkward as archive member names.

Each table is stored as ragged state tuples (flattened ints + offsets) and two dense
``(states, actions)`` arrays, so memory and file size grow with the states actually visited.
"""

from __future__ import annotations

import json
import os
import tempfile
import zipfile
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from crosslight import __version__
from crosslight.errors import ConfigError
from crosslight.files import give_default_mode
from crosslight.learn.agent import QAgent
from crosslight.learn.qtable import QTable

FORMAT_NAME = "crosslight-policy"
FORMAT_VERSION = 1
_HEADER = "header"


@dataclass(frozen=True)
class SavedAgent:
    """One agent as read from a policy file."""

    table: QTable
    decisions: int
    updates: int
    rng_state: dict[str, Any] | None = None


@dataclass(frozen=True)
class Policy:
    """All agents of a saved run and the settings they were learned with."""

    action_set: str
    state_encoder: dict[str, Any]
    agents: dict[str, SavedAgent]
    crosslight_version: str = __version__
    format_version: int = FORMAT_VERSION
    extra: dict[str, Any] = field(default_factory=dict)
    source: Path | None = None  # the file it was read from, for error messages

    def require_network(self, signatures: Mapping[str, str]) -> None:
        """Raise :class:`ConfigError` unless the run's intersections are the policy's: the
        same ids with the same signal links and action sets (a policy saved before the
        network was recorded is not checked)."""
        saved = self.extra.get("network")
        if not isinstance(saved, dict):
            return
        path = self.source or "(in memory)"
        missing = sorted(set(signatures) - set(saved))
        differ = sorted(k for k in signatures if k in saved and saved[k] != signatures[k])
        if missing or differ:
            where = ", ".join((missing + differ)[:5]) + (
                " ..." if len(missing) + len(differ) > 5 else ""
            )
            raise ConfigError(
                f"policy file {path} was trained on another network: intersection(s) {where} "
                f"are not in it or have other signals or actions ({len(missing) + len(differ)} "
                f"of {len(signatures)}): train a policy on this network"
            )

    def require(self, action_set: str, state_encoder: Mapping[str, Any]) -> None:
        """Raise :class:`ConfigError` unless the run uses the same action set and state encoder."""
        path = self.source or "(in memory)"
        wanted = _json_roundtrip(dict(state_encoder))
        if self.action_set != action_set:
            raise ConfigError(
                f"policy file {path} was learned with action set(s) {self.action_set!r}, this "
                f"run uses {action_set!r}: give the policy's --actions on the network it was "
                "trained on, or train a new policy"
            )
        if self.state_encoder != wanted:
            keys = sorted(set(self.state_encoder) | set(wanted))
            changed = [k for k in keys if self.state_encoder.get(k) != wanted.get(k)]
            shown = "; ".join(
                f"{k}: {self.state_encoder.get(k)!r} in the policy, {wanted.get(k)!r} here"
                for k in changed[:3]
            )
            raise ConfigError(
                f"policy file {path} was learned with other learner settings ({shown}): run "
                "with the policy's settings or train a new policy"
            )

    def install(self, agents: Mapping[str, QAgent], *, restore_rng: bool = True) -> None:
        """Give each agent its saved table and counters (to continue learning or evaluate)."""
        path = self.source or "(in memory)"
        missing = sorted(set(agents) - set(self.agents))
        if missing:
            # a shared table's internal names (``A3#situation``) shown as their intersections
            names = sorted({name.split("#")[0] for name in missing})
            raise ConfigError(
                f"policy file {path} has no agent for intersection(s) {', '.join(names)}: "
                "use a policy trained on this scenario's network"
            )
        for tls_id, agent in agents.items():
            saved = self.agents[tls_id]
            if saved.table.n_actions != agent.n_actions:
                raise ConfigError(
                    f"policy file {path}: intersection {tls_id} has {saved.table.n_actions} "
                    f"actions in the policy but {agent.n_actions} in this run: use a policy "
                    "trained on this network with the same --actions"
                )
            agent.restore(
                saved.table,
                saved.decisions,
                saved.updates,
                saved.rng_state if restore_rng else None,
            )


def _json_roundtrip(value: dict[str, Any]) -> dict[str, Any]:
    result: dict[str, Any] = json.loads(json.dumps(value))
    return result


def save_policy(
    path: Path | str,
    agents: Mapping[str, QAgent],
    *,
    action_set: str,
    state_encoder: Mapping[str, Any],
    extra: Mapping[str, Any] | None = None,
) -> Path:
    """Write all agents to ``path`` atomically (a crash never leaves half a file)."""
    saved = {
        tls_id: SavedAgent(agent.table, agent.decisions, agent.updates, agent.rng_state())
        for tls_id, agent in agents.items()
    }
    return _write(path, saved, action_set, state_encoder, extra or {})


def write_policy(path: Path | str, policy: Policy) -> Path:
    """Write a :class:`Policy` (e.g. one made by :func:`average_policies`) atomically."""
    return _write(path, policy.agents, policy.action_set, policy.state_encoder, policy.extra)


def average_policies(policies: Sequence[Policy]) -> Policy:
    """The tail average of policies saved at successive day ends (oldest first).

    The last policy gives the agents, states, visit counts and counters; each Q(s, a) becomes
    the mean of Q(s, a) over the policies in which action a had been tried in state s. A
    greedy policy read from a table whose action values differ by less than their day-to-day
    noise can flip from one day to the next; averaging the last days' tables damps those
    flips (docs/results.md, "What the frozen learners do"). Policies must share action set and
    state encoder.
    """
    if not policies:
        raise ValueError("average_policies needs at least one policy")
    last = policies[-1]
    for other in policies[:-1]:
        if other.action_set != last.action_set or other.state_encoder != last.state_encoder:
            raise ConfigError("only policies of one action set and state encoder can be averaged")
    agents: dict[str, SavedAgent] = {}
    for tls_id, agent in last.agents.items():
        history = [p.agents[tls_id].table for p in policies if tls_id in p.agents]
        table = QTable(agent.table.n_actions)
        for state in agent.table.states():
            total = np.zeros(table.n_actions, dtype=np.float64)
            count = np.zeros(table.n_actions, dtype=np.int64)
            for old in history:
                if old.n_actions != table.n_actions or state not in old:
                    continue
                tried = old.visits(state) > 0
                total += np.where(tried, old.values(state), 0.0)
                count += tried
            mean = np.where(count > 0, total / np.maximum(count, 1), agent.table.values(state))
            table.set_row(state, mean, np.array(agent.table.visits(state)))
        agents[tls_id] = replace(agent, table=table)
    extra = {**last.extra, "averaged_days": len(policies)}
    return replace(last, agents=agents, extra=extra, source=None)


def _write(
    path: Path | str,
    agents: Mapping[str, SavedAgent],
    action_set: str,
    state_encoder: Mapping[str, Any],
    extra: Mapping[str, Any],
) -> Path:
    target = Path(path)
    arrays: dict[str, npt.NDArray[Any]] = {}
    agent_headers: list[dict[str, Any]] = []
    for k, tls_id in enumerate(sorted(agents)):
        agent = agents[tls_id]
        table = agent.table
        states = list(table.states())
        lengths = np.fromiter((len(s) for s in states), dtype=np.int64, count=len(states))
        offsets = np.concatenate(([0], np.cumsum(lengths))).astype(np.int64)
        flat = np.fromiter((x for s in states for x in s), dtype=np.int64, count=int(offsets[-1]))
        shape = (len(states), table.n_actions)
        q = np.array([table.values(s) for s in states], dtype=np.float64).reshape(shape)
        n = np.array([table.visits(s) for s in states], dtype=np.int64).reshape(shape)
        arrays.update({f"a{k}_states": flat, f"a{k}_offsets": offsets, f"a{k}_q": q, f"a{k}_n": n})
        agent_headers.append(
            {
                "id": tls_id,
                "n_actions": table.n_actions,
                "decisions": agent.decisions,
                "updates": agent.updates,
                "rng_state": agent.rng_state,
            }
        )
    header = {
        "format": FORMAT_NAME,
        "format_version": FORMAT_VERSION,
        "crosslight_version": __version__,
        "action_set": action_set,
        "state_encoder": dict(state_encoder),
        "extra": dict(extra),
        "agents": agent_headers,
    }
    arrays[_HEADER] = np.frombuffer(json.dumps(header).encode("utf-8"), dtype=np.uint8)
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=target.parent)
    try:
        with os.fdopen(fd, "wb") as handle:
            np.savez_compressed(handle, allow_pickle=False, **arrays)
        give_default_mode(tmp, target)
        os.replace(tmp, target)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return target


class _MalformedPolicyError(Exception):
    pass


def load_policy(path: Path | str) -> Policy:
    """Read a file written by :func:`save_policy`; any problem is one :class:`ConfigError`."""
    source = Path(path)
    if not source.is_file():
        raise ConfigError(
            f"policy file {source} does not exist: train one first or pass the right path"
        )
    try:
        # Opening the file ourselves: np.load leaks its handle when the zip is broken.
        with source.open("rb") as handle, np.load(handle, allow_pickle=False) as archive:
            header = _read_header(archive)
            version = header.get("format_version")
            if version != FORMAT_VERSION:
                raise ConfigError(
                    f"policy file {source} has format version {version!r} (written by crosslight "
                    f"{header.get('crosslight_version')}), this crosslight {__version__} reads "
                    f"version {FORMAT_VERSION}: train a new policy with this version"
                )
            agents = {
                str(entry["id"]): _read_agent(archive, k, entry)
                for k, entry in enumerate(header["agents"])
            }
            return Policy(
                action_set=str(header["action_set"]),
                state_encoder=dict(header["state_encoder"]),
                agents=agents,
                crosslight_version=str(header["crosslight_version"]),
                format_version=FORMAT_VERSION,
                extra=dict(header.get("extra", {})),
                source=source,
            )
    except ConfigError:
        raise
    except (
        _MalformedPolicyError,
        OSError,
        EOFError,
        ValueError,
        KeyError,
        TypeError,
        zipfile.BadZipFile,
    ) as e:
        raise ConfigError(
            f"policy file {source} is not a readable crosslight policy ({e}): "
            "pass a file written by crosslight's save, or train a new policy"
        ) from e


def _read_header(archive: Any) -> dict[str, Any]:
    if _HEADER not in archive.files:
        raise _MalformedPolicyError("no header")
    header = json.loads(bytes(archive[_HEADER]).decode("utf-8"))
    if not isinstance(header, dict) or header.get("format") != FORMAT_NAME:
        raise _MalformedPolicyError(f"not a {FORMAT_NAME} file")
    return header


def _read_agent(archive: Any, k: int, entry: dict[str, Any]) -> SavedAgent:
    n_actions = int(entry["n_actions"])
    flat = archive[f"a{k}_states"]
    offsets = archive[f"a{k}_offsets"]
    q = archive[f"a{k}_q"]
    n = archive[f"a{k}_n"]
    n_states = len(offsets) - 1
    if (
        n_actions < 1
        or n_states < 0
        or q.shape != (n_states, n_actions)
        or n.shape != (n_states, n_actions)
        or offsets[0] != 0
        or offsets[-1] != len(flat)
        or np.any(np.diff(offsets) < 0)
        or not np.all(np.isfinite(q))
        or np.any(n < 0)
    ):
        raise _MalformedPolicyError(f"inconsistent arrays for agent {entry.get('id')!r}")
    table = QTable(n_actions)
    for row in range(n_states):
        state = tuple(int(x) for x in flat[offsets[row] : offsets[row + 1]])
        table.set_row(state, q[row].astype(np.float64), n[row].astype(np.int64))
    rng_state = entry.get("rng_state")
    return SavedAgent(
        table=table,
        decisions=int(entry["decisions"]),
        updates=int(entry["updates"]),
        rng_state=dict(rng_state) if rng_state is not None else None,
    )


def merge_policies(start: Policy | None, ends: Sequence[Policy]) -> Policy:
    """The tables of one round of parallel training: ``ends`` are the policies of workers
    that each began from ``start`` (``None``: empty tables) and simulated one day.

    For every agent, state and action, with ``ΔN_w = N_w(s, a) − N_start(s, a)`` the
    updates worker ``w`` made: ``Q(s, a) = Σ_w ΔN_w · Q_w(s, a) / Σ_w ΔN_w`` where some
    worker made one, ``Q_start(s, a)`` otherwise, and ``N(s, a) = N_start(s, a) + Σ_w ΔN_w``
    (each update counted once, so a visit-decayed α goes on as if the days had been
    simulated one after another); decisions and updates add up the same way. The random
    streams are the first worker's. One worker's policy is returned unchanged (values,
    counts, counters). Why this rule: docs/design.md, "Parallel training".
    """
    if not ends:
        raise ValueError("merge_policies needs at least one worker's policy")
    first = ends[0]
    for other in (*ends[1:], *([start] if start is not None else [])):
        if other.action_set != first.action_set or other.state_encoder != first.state_encoder:
            raise ConfigError("only policies of one action set and state encoder can be merged")
    agents: dict[str, SavedAgent] = {}
    for tls_id in first.agents:
        begun = start.agents.get(tls_id) if start is not None else None
        mine = [p.agents[tls_id] for p in ends]
        agents[tls_id] = _merge_agent(begun, mine)
    extra = {**ends[-1].extra, **({"merged_workers": len(ends)} if len(ends) > 1 else {})}
    return replace(first, agents=agents, extra=extra, source=None)


def _merge_agent(start: SavedAgent | None, ends: Sequence[SavedAgent]) -> SavedAgent:
    n_actions = ends[0].table.n_actions
    if any(e.table.n_actions != n_actions for e in ends) or (
        start is not None and start.table.n_actions != n_actions
    ):
        raise ConfigError("only tables with the same number of actions can be merged")
    base = start.table if start is not None else QTable(n_actions)
    states: dict[tuple[int, ...], None] = dict.fromkeys(base.states())
    for end in ends:
        states.update(dict.fromkeys(end.table.states()))  # first seen first: deterministic
    table = QTable(n_actions)
    for state in states:
        q0, n0 = base.values(state), base.visits(state)
        weighted = np.zeros(n_actions, dtype=np.float64)
        added = np.zeros(n_actions, dtype=np.int64)
        for end in ends:
            new = end.table.visits(state) - n0
            weighted += new * end.table.values(state)
            added += new
        q = np.where(added > 0, weighted / np.maximum(added, 1), q0)
        if len(ends) == 1:  # exactly the worker's row (no rounding through the division)
            q = np.array(ends[0].table.values(state))
        table.set_row(state, q, n0 + added)
    before_d = start.decisions if start is not None else 0
    before_u = start.updates if start is not None else 0
    return SavedAgent(
        table=table,
        decisions=before_d + sum(e.decisions - before_d for e in ends),
        updates=before_u + sum(e.updates - before_u for e in ends),
        rng_state=ends[0].rng_state,
    )


def reseed_policy(policy: Policy, entropy: Sequence[int]) -> Policy:
    """``policy`` with every agent's random stream replaced by a fresh one derived from
    ``entropy`` (``SeedSequence(entropy).spawn`` in sorted agent order): a parallel-training
    worker other than the first starts from the shared tables with its own exploration."""
    ids = sorted(policy.agents)
    children = np.random.SeedSequence(list(entropy)).spawn(len(ids))
    agents = {
        tls_id: replace(
            policy.agents[tls_id],
            rng_state=dict(np.random.PCG64(child).state),
        )
        for tls_id, child in zip(ids, children, strict=True)
    }
    return replace(policy, agents=agents, source=None)


def policy_to_bytes(policy: Policy) -> bytes:
    """The file :func:`write_policy` would write, as bytes (to send to another process)."""
    with tempfile.TemporaryDirectory(prefix="crosslight-policy-") as tmp:
        path = write_policy(Path(tmp) / "policy.npz", policy)
        return path.read_bytes()


def policy_from_bytes(data: bytes) -> Policy:
    """A policy from the bytes of its file (:func:`policy_to_bytes`, a saved file's)."""
    with tempfile.TemporaryDirectory(prefix="crosslight-policy-") as tmp:
        path = Path(tmp) / "policy.npz"
        path.write_bytes(data)
        return replace(load_policy(path), source=None)

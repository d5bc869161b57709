"""A neighbour message's lane loads read one lane at a time are the loads worked out whole."""

from __future__ import annotations

import importlib.util
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from crosslight.comm.bus import NeighbourMessage
from crosslight.control.compact_state import (
    DownstreamPlan,
    SenderLoads,
    downstream_from_messages,
    lane_loads,
)
from crosslight.model.build import build_network_model
from crosslight.model.snapshot import IntersectionSnapshot
from crosslight.model.topology import Intersection, NetworkModel
from crosslight.scenarios.registry import get_source

pytestmark = pytest.mark.integration


def _random_snapshot(inter: Intersection, rng: np.random.Generator) -> IntersectionSnapshot:
    n_ap = len(inter.approaches)
    return IntersectionSnapshot(
        time=0.0, tls_id=inter.id,
        veh_queue=(0,) * n_ap,
        veh_approaching=tuple(int(v) for v in rng.integers(0, 30, n_ap)),
        veh_queue_by_link=(0,) * inter.n_links,
        ped_waiting=((0, 0),) * len(inter.crosswalks),
        ped_crossing=(0,) * len(inter.crosswalks),
        signal_state="r" * inter.n_links,
        downstream_queue=(0,) * len(inter.outgoing_lanes),
        veh_present_by_link=tuple(int(v) for v in rng.integers(0, 12, inter.n_links)),
        downstream_present=tuple(int(v) for v in rng.integers(0, 9, len(inter.outgoing_lanes))),
    )  # fmt: skip


def test_one_lane_at_a_time_is_the_whole(grid_model: NetworkModel) -> None:
    rng = np.random.default_rng(7)
    for _ in range(20):
        snaps = {i: _random_snapshot(grid_model[i], rng) for i in grid_model.ids}
        for tls_id in grid_model.ids:
            inter = grid_model[tls_id]
            whole = dict(lane_loads(inter, snaps[tls_id]))
            source = SenderLoads(inter, snaps[tls_id])
            assert whole and source.some([*whole, "no such lane"]) == whole
            assert source.all() == lane_loads(inter, snaps[tls_id])
            # a receiver's downstream: the same from lazily read and from whole messages
            lazy = [
                NeighbourMessage(n, 0.0, 0.0, 0, SenderLoads(grid_model[n], snaps[n]))
                for n in sorted(inter.neighbours)
            ]
            eager = [
                replace(m, loads=lane_loads(grid_model[m.sender], snaps[m.sender])) for m in lazy
            ]
            down = downstream_from_messages(inter, snaps[tls_id], lazy)
            assert down == downstream_from_messages(inter, snaps[tls_id], eager)
            assert any(
                d != local for d, local in zip(down, snaps[tls_id].downstream_present, strict=True)
            )


def _senders_to(network: NetworkModel, tls_id: str) -> list[str]:
    """Those that list ``tls_id`` as a neighbour, sorted: the order of its inbox."""
    return sorted(k for k in network.ids if k != tls_id and tls_id in network[k].neighbours)


@pytest.mark.parametrize(
    "scenario",
    [
        "grid",
        pytest.param(
            "resco:cologne8",  # irregular junctions, shared and upstream detector lanes
            marks=pytest.mark.skipif(
                importlib.util.find_spec("sumo_rl") is None,
                reason="needs the resco extra (sumo-rl)",
            ),
        ),
    ],
)
def test_a_downstream_plan_reads_what_the_messages_say(scenario: str) -> None:
    """The loads a receiver reads in place from its senders' snapshots are those
    downstream_from_messages makes of their messages, whichever senders' messages arrived."""
    network = build_network_model(Path(get_source(scenario).network()))
    rng = np.random.default_rng(11)
    differs = 0
    for _ in range(30):
        snaps = {i: _random_snapshot(network[i], rng) for i in network.ids}
        for tls_id in network.ids:
            inter = network[tls_id]
            senders = _senders_to(network, tls_id)
            plan = DownstreamPlan.build(inter, [network[k] for k in senders])
            arrived = [bool(rng.random() < 0.7) for _ in senders]
            messages = [
                NeighbourMessage(k, 0.0, 0.0, 0, SenderLoads(network[k], snaps[k]))
                for k, ok in zip(senders, arrived, strict=True)
                if ok
            ]
            fresh = [snaps[k] if ok else None for k, ok in zip(senders, arrived, strict=True)]
            expected = (
                downstream_from_messages(inter, snaps[tls_id], messages) if messages else None
            )
            assert plan.downstream(snaps[tls_id], fresh) == expected
            differs += expected is not None and expected != snaps[tls_id].downstream_present
    assert differs > 0  # some loads did come from the messages

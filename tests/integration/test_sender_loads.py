"""A neighbour message's lane loads read one lane at a time are the loads worked out whole."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from crosslight.comm.bus import NeighbourMessage
from crosslight.control.compact_state import SenderLoads, downstream_from_messages, lane_loads
from crosslight.model.snapshot import IntersectionSnapshot
from crosslight.model.topology import Intersection, NetworkModel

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

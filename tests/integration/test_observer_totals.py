"""The observer's totals (what a run of SUMO's own programs records) agree with its
snapshots on real SUMO, through both backends' adapters, and so do the totals it works out
while making them (what a driven run records)."""

from __future__ import annotations

import pytest

from crosslight.model.observe import Observer
from crosslight.model.topology import NetworkModel
from crosslight.scenarios.base import Scenario
from crosslight.sim.simulation import Backend, SimConfig, Simulation

pytestmark = pytest.mark.integration


@pytest.mark.parametrize("backend", [Backend.LIBSUMO, Backend.TRACI])
def test_totals_add_up_the_snapshots_every_step(
    grid_model: NetworkModel, grid_short: Scenario, backend: Backend
) -> None:
    config = SimConfig(grid_short.net_file, grid_short.route_files, end_s=300, seed=3,
                       backend=backend)  # fmt: skip
    queued = 0
    with Simulation(config) as sim:
        observer = Observer(sim, grid_model)
        while sim.time < 300:
            sim.step()
            totals, snaps = observer.totals(), observer.observe()
            ids = grid_model.ids
            assert totals.veh_queue == [snaps[i].total_veh_queue for i in ids]
            assert totals.ped_waiting == [snaps[i].total_ped_waiting for i in ids]
            assert totals.ped_crossing == [sum(snaps[i].ped_crossing) for i in ids]
            assert observer.step_totals == totals  # the same, worked out while observing
            queued += sum(totals.veh_queue)
    assert queued > 100  # real queues, not an empty network

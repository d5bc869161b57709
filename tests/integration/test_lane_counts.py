"""The libsumo adapter's per-step lane counts are SUMO's own getters, lane by lane, although it
asks the halting count only of lanes with a vehicle on them."""

from __future__ import annotations

import pytest

from crosslight.model.observe import Observer
from crosslight.model.topology import NetworkModel
from crosslight.scenarios.base import Scenario
from crosslight.sim.simulation import Backend, SimConfig, Simulation

pytestmark = pytest.mark.integration


def test_lane_counts_are_the_getters_of_every_lane(
    grid_model: NetworkModel, grid_short: Scenario
) -> None:
    config = SimConfig(grid_short.net_file, grid_short.route_files, end_s=400, seed=3,
                       backend=Backend.LIBSUMO)  # fmt: skip
    empty = halting_seen = 0
    with Simulation(config) as sim:
        Observer(sim, grid_model)  # declares the lanes it watches
        lanes = sim.watched_lanes
        lane = sim.conn.lane
        while sim.time < 400:
            sim.step()
            halting, vehicles = sim.lane_counts()
            assert halting.tolist() == [lane.getLastStepHaltingNumber(ln) for ln in lanes]
            assert vehicles.tolist() == [lane.getLastStepVehicleNumber(ln) for ln in lanes]
            empty += int((vehicles == 0).sum())
            halting_seen += int(halting.sum())
    assert halting_seen > 100 and empty > 0  # queues and empty lanes both occurred

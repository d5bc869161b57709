"""A simulation is done at its end time or when nothing is left to simulate, through both
backends' adapters alike (the libsumo adapter asks SUMO through its compiled functions)."""

from __future__ import annotations

from pathlib import Path

import pytest

from crosslight.scenarios.base import Scenario
from crosslight.sim.simulation import Backend, SimConfig, Simulation

pytestmark = pytest.mark.integration


def _ends(routes: Path, grid: Scenario, backend: Backend) -> tuple[float, int]:
    config = SimConfig(grid.net_file, (routes,), begin_s=0, end_s=600, seed=1, backend=backend)
    stops = 0
    with Simulation(config) as sim:
        while not sim.is_done():
            sim.step()
            stops += sim.emergency_stops()
        return sim.time, stops


@pytest.mark.parametrize("backend", [Backend.LIBSUMO, Backend.TRACI])
def test_a_run_ends_when_its_last_vehicle_has_left(
    tmp_path: Path, grid_short: Scenario, backend: Backend
) -> None:
    routes = tmp_path / "one.rou.xml"
    routes.write_text(
        '<routes>\n<trip id="v" depart="5" from="A0B0" to="B0C0" departSpeed="max"/>\n</routes>\n'
    )
    ended, stops = _ends(routes, grid_short, backend)
    assert 5 < ended < 200  # the trip is over long before the end time (600 s)
    assert stops == 0
    empty = tmp_path / "none.rou.xml"
    empty.write_text("<routes/>\n")
    assert _ends(empty, grid_short, backend)[0] <= 1  # nothing to simulate at all

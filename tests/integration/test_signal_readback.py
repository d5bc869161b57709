"""The libsumo adapter's signal state is what SUMO shows, every step.

The adapter reads a signal's state back from SUMO only when it can have changed (its
program's next switch fell due, or a state or program was set through the adapter). These
runs compare it with SUMO's own getter at every step of SUMO's static program, SUMO's
actuated program (whose switch times move with traffic) and states set from outside.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from crosslight.control.base import PreparesProgram, RunsSumoProgram, SumoProgram
from crosslight.control.options import ControllerOptions
from crosslight.control.registry import make_controller
from crosslight.model.topology import NetworkModel
from crosslight.scenarios.base import Scenario
from crosslight.sim.simulation import LibsumoSimulation, SimConfig, Simulation

pytestmark = pytest.mark.integration

STEPS = 300


def _config(scenario: Scenario, extra: tuple[Path, ...] = ()) -> SimConfig:
    return SimConfig(
        net_file=scenario.net_file,
        route_files=scenario.route_files,
        additional_files=(*scenario.additional_files, *extra),
        begin_s=scenario.begin_s,
        end_s=scenario.begin_s + STEPS,
    )


def _compare(sim: Simulation, tls_ids: tuple[str, ...], changes: list[int]) -> None:
    raw = sim.conn.trafficlight.getRedYellowGreenState
    seen = {t: sim.signal_state(t) for t in tls_ids}
    while not sim.is_done():
        sim.step()
        for tls in tls_ids:
            shown = sim.signal_state(tls)
            assert shown == raw(tls), (tls, sim.time)
            if shown != seen[tls]:
                changes.append(1)
                seen[tls] = shown


@pytest.mark.parametrize("controller", ["sumo-static", "sumo-actuated"])
def test_state_of_sumo_programs_matches_sumo(
    grid_short: Scenario, grid_model: NetworkModel, tmp_path: Path, controller: str
) -> None:
    made = make_controller(controller, ControllerOptions())
    if isinstance(made, PreparesProgram):  # sumo-actuated: written per network
        made.prepare(grid_model, tmp_path)
    assert isinstance(made, RunsSumoProgram)
    program = made.program or SumoProgram()
    changes: list[int] = []
    with Simulation(_config(grid_short, program.additional)) as sim:
        assert isinstance(sim, LibsumoSimulation)
        if program.program_id is not None:
            for tls in grid_model.ids:
                sim.set_program(tls, program.program_id)
        _compare(sim, grid_model.ids, changes)
    assert len(changes) > len(grid_model.ids)  # the programs did switch


def test_state_set_from_outside_is_read_back(
    grid_short: Scenario, grid_model: NetworkModel
) -> None:
    rng = np.random.default_rng(5)
    with Simulation(_config(grid_short)) as sim:
        raw = sim.conn.trafficlight.getRedYellowGreenState
        n = {t: len(raw(t)) for t in grid_model.ids}
        while not sim.is_done():
            sim.step()
            for tls in grid_model.ids:
                if rng.random() < 0.2:
                    sim.set_signal_state(tls, "".join(rng.choice(list("rGy"), n[tls])))
                assert sim.signal_state(tls) == raw(tls), (tls, sim.time)

"""A network whose lights run SUMO's NEMA dual-ring logic (``--tls.default-type NEMA``).

Its ``<tlLogic type="NEMA">`` lists ring phases, not the states shown. Read as a cycle,
they made ``sumo-actuated`` a program that went from one ring phase straight to the next
(green to red without yellow: every signal latched at t = 6 s, 18 collisions in 600 s).
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest
from _small_nets import clean_run, netgenerate_grid

from crosslight.model.build import build_network_model
from crosslight.model.nema import CROSSING_CLEARANCE_S

pytestmark = pytest.mark.integration


@pytest.fixture(scope="module")
def nema_net(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return netgenerate_grid(
        tmp_path_factory.mktemp("nema") / "nema.net.xml", 2, "--no-turnarounds", "true",
        "-L", "2", "--turn-lanes", "1", "--sidewalks.guess", "true",
        "--crossings.guess", "true", "--tls.default-type", "NEMA",
    )  # fmt: skip


def test_the_program_is_the_cycle_the_rings_show(nema_net: Path) -> None:
    import sumolib

    model = build_network_model(nema_net)
    for tls in sumolib.net.readNet(str(nema_net), withPrograms=True).getTrafficLights():
        (program,) = tls.getPrograms().values()
        assert program.getType() == "NEMA"
        cycle = model[tls.getID()].program
        greens = [p.state for p in cycle if p.is_green]
        for ring_phase in program.getPhases():  # each ring phase's greens show in a state
            mine = {i for i, c in enumerate(ring_phase.state) if c in "Gg"}
            assert any(mine <= {i for i, c in enumerate(g) if c in "Gg"} for g in greens)
        # no vehicle green goes to red without yellow around the cycle
        inter = model[tls.getID()]
        vehicle = [k.index for k in inter.links if not k.is_pedestrian]
        for before, after in zip(cycle, (*cycle[1:], cycle[0]), strict=True):
            for i in vehicle:
                assert not (before.state[i] in "Gg" and after.state[i] in "rs"), (before, after)


def test_a_phase_without_max_duration_runs_for_its_duration(nema_net: Path, tmp_path: Path) -> None:
    bare = tmp_path / "bare.net.xml"
    bare.write_text(re.sub(r' maxDur="[^"]*"', "", nema_net.read_text()))
    cycle = build_network_model(bare)[build_network_model(bare).ids[0]].program
    greens = {p.duration_s for p in cycle if p.is_green}
    # netgenerate's NEMA durations (50 s with maxDur), and the WALKs' clearances
    assert greens == {90.0, CROSSING_CLEARANCE_S}


@pytest.mark.parametrize("controller", ["sumo-actuated", "sumo-static", "max-pressure"])
def test_every_controller_runs_without_a_latch(
    nema_net: Path, tmp_path: Path, controller: str
) -> None:
    clean_run(nema_net, controller, tmp_path, "--duration", "300")

"""A traffic light with several programs in its network file: the model reads the one SUMO
runs. SUMO makes each program it loads the light's default, so the last in the file runs;
the model read the first by name ("0" before "night"), so ``--actions program``, ``--timing
program`` and the report described a program SUMO never showed."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest
from _small_nets import netgenerate_grid

from crosslight.errors import ConfigError
from crosslight.model.build import build_network_model
from crosslight.scenarios.user_demand import UserDemand, check_route_files
from crosslight.sim.simulation import SimConfig, Simulation

pytestmark = pytest.mark.integration


def test_the_program_sumo_runs_is_the_models(tmp_path: Path) -> None:
    net = netgenerate_grid(tmp_path / "one.net.xml", 2)
    text = net.read_text()
    found = re.search(r'<tlLogic id="B1".*?</tlLogic>', text, re.S)
    assert found is not None
    night = found.group(0).replace('programID="0"', 'programID="night"')
    # a slower program: every phase twice as long
    night = re.sub(r'duration="(\d+)"', lambda m: f'duration="{2 * int(m.group(1))}"', night)
    (tmp_path / "night.tll.xml").write_text(f"<additional>\n{night}\n</additional>\n")
    two = tmp_path / "two.net.xml"
    netconvert = Path(sys.executable).with_name("netconvert")
    subprocess.run(
        [str(netconvert), "-s", str(net), "--tllogic-files", str(tmp_path / "night.tll.xml"),
         "-o", str(two)], check=True, capture_output=True,
    )  # fmt: skip
    order = re.findall(r'<tlLogic id="B1"[^>]*programID="([^"]+)"', two.read_text())
    assert order == ["0", "night"]  # both in the file, the night program last
    one_b1, two_b1 = build_network_model(net)["B1"], build_network_model(two)["B1"]
    assert two_b1.program_id == "night"
    assert [p.duration_s for p in two_b1.program] == [2 * p.duration_s for p in one_b1.program]
    assert [p.state for p in two_b1.program] == [p.state for p in one_b1.program]
    assert build_network_model(two)["A0"].program_id == "0"  # the others have one program

    # and SUMO runs it: one second after the first phase of "0" would have ended, B1 still
    # shows the night program's first phase
    first = one_b1.program[0]
    assert one_b1.program[1].state != first.state
    with Simulation(SimConfig(net_file=two, end_s=100)) as sim:
        while sim.time < first.duration_s + 1:
            sim.step()
        assert sim.signal_state("B1") == first.state


def test_a_program_file_given_as_routes_points_to_the_network(tmp_path: Path) -> None:
    """A traffic engineer's own timing plans (a ``<tlLogic>`` file) are no demand: the
    refusal says how to put them into the network, and the network so made runs them."""
    net = netgenerate_grid(tmp_path / "one.net.xml", 2)
    found = re.search(r'<tlLogic id="B1".*?</tlLogic>', net.read_text(), re.S)
    assert found is not None
    plan = found.group(0).replace('programID="0"', 'programID="am-peak"')
    plans = tmp_path / "plans.add.xml"
    plans.write_text(f"<additional>\n{plan}\n</additional>\n")
    with pytest.raises(ConfigError, match=r"--tllogic-files plans\.add\.xml") as refused:
        check_route_files(net, UserDemand(routes=(plans,)))
    assert "is a signal program, not demand" in str(refused.value)
    mine = tmp_path / "mine.net.xml"
    netconvert = Path(sys.executable).with_name("netconvert")
    subprocess.run(
        [str(netconvert), "-s", str(net), "--tllogic-files", str(plans), "-o", str(mine)],
        check=True, capture_output=True,
    )  # fmt: skip
    assert build_network_model(mine)["B1"].program_id == "am-peak"

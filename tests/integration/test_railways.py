"""A network with a railway: its rail signals and level crossing are SUMO's, not crosslight's.

sumolib lists rail signals and level crossings among a network's traffic lights (their
connections carry a ``tl``), but they have no signal program: SUMO drives them from the
trains. A controller that drove one would cut across that, and the signal monitor read a
level crossing's all-green as conflicting greens and latched it at once.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
from _small_nets import clean_run

from crosslight.errors import NetworkError
from crosslight.model.build import build_network_model

pytestmark = pytest.mark.integration

# A signalised crossroads C; 200 m east, a railway crosses the road at the level crossing R,
# with a rail signal on each side of it.
_NODES = """<nodes>
  <node id="W" x="-300" y="0" type="priority"/>
  <node id="C" x="0" y="0" type="{signal}"/>
  <node id="E" x="400" y="0" type="priority"/>
  <node id="N" x="0" y="300" type="priority"/>
  <node id="S" x="0" y="-300" type="priority"/>
  <node id="R" x="200" y="0" type="rail_crossing"/>
  <node id="RN" x="200" y="400" type="priority"/>
  <node id="RNS" x="200" y="150" type="rail_signal"/>
  <node id="RSS" x="200" y="-150" type="rail_signal"/>
  <node id="RS" x="200" y="-400" type="priority"/>
</nodes>
"""
_ROAD = '<edge id="{a}{b}" from="{a}" to="{b}" numLanes="{n}" speed="13.9"/>'
_RAIL = '<edge id="{id}" from="{a}" to="{b}" allow="rail" speed="30"/>'
TRAINS = """<routes>
  <vType id="train" vClass="rail" length="100"/>
  <route id="rail" edges="r1 r2 r3 r4"/>
  <flow id="train" type="train" route="rail" begin="0" end="600" period="150"/>
  <flow id="east" begin="0" end="600" vehsPerHour="600" from="WC" to="RE"/>
  <flow id="west" begin="0" end="600" vehsPerHour="400" from="ER" to="CW"/>
  <flow id="south" begin="0" end="600" vehsPerHour="300" from="NC" to="CS"/>
</routes>
"""


def _rail_net(folder: Path, *, signal: str = "traffic_light") -> Path:
    roads = [("W", "C", 2), ("C", "R", 2), ("R", "E", 2), ("N", "C", 1), ("S", "C", 1)]
    edges = [_ROAD.format(a=a, b=b, n=n) for a, b, n in roads]
    edges += [_ROAD.format(a=b, b=a, n=n) for a, b, n in roads]
    rails = [("r1", "RN", "RNS"), ("r2", "RNS", "R"), ("r3", "R", "RSS"), ("r4", "RSS", "RS")]
    edges += [_RAIL.format(id=i, a=a, b=b) for i, a, b in rails]
    (folder / "rail.nod.xml").write_text(_NODES.format(signal=signal))
    (folder / "rail.edg.xml").write_text("<edges>\n" + "\n".join(edges) + "\n</edges>\n")
    net = folder / f"rail-{signal}.net.xml"
    netconvert = Path(sys.executable).with_name("netconvert")
    subprocess.run(
        [str(netconvert), "-n", str(folder / "rail.nod.xml"), "-e", str(folder / "rail.edg.xml"),
         "--sidewalks.guess", "true", "--crossings.guess", "true", "-o", str(net)],
        check=True, capture_output=True,
    )  # fmt: skip
    return net


@pytest.fixture(scope="module")
def rail_net(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return _rail_net(tmp_path_factory.mktemp("rail"))


def test_sumolib_lists_the_rail_signals_and_the_model_leaves_them_out(rail_net: Path) -> None:
    import sumolib

    listed = {tls.getID() for tls in sumolib.net.readNet(str(rail_net)).getTrafficLights()}
    assert {"C", "R", "RNS", "RSS"} <= listed  # what the model must not take for signals
    model = build_network_model(rail_net)
    assert model.ids == ("C",)
    inter = model["C"]
    assert inter.neighbours == ()
    assert all(approach.upstream != "R" for approach in inter.approaches)


def test_scenario_show_says_the_railway_is_left_to_sumo(rail_net: Path) -> None:
    from crosslight.model.build import NetworkFeatures, network_features

    assert network_features(rail_net) == NetworkFeatures(3, 0, True)
    shown = subprocess.run(
        [sys.executable, "-m", "crosslight.cli", "scenario", "show", str(rail_net)],
        capture_output=True, text=True, check=False,
    )  # fmt: skip
    assert shown.returncode == 0, shown.stderr
    assert "rail signals and level crossings: 3, left to SUMO" in shown.stdout
    assert "signalised intersections: 1" in shown.stdout


def test_a_network_whose_only_lights_are_on_the_railway_is_refused(tmp_path: Path) -> None:
    net = _rail_net(tmp_path, signal="priority")
    with pytest.raises(NetworkError, match=r"no traffic lights .*rail signals or level crossings"):
        build_network_model(net)


@pytest.mark.parametrize("controller", ["sumo-static", "max-pressure"])
def test_trains_cross_and_nothing_latches(rail_net: Path, tmp_path: Path, controller: str) -> None:
    routes = tmp_path / "trains.rou.xml"
    routes.write_text(TRAINS)
    # before: the monitor latched the level crossing at t=0 (its all-green read as
    # conflicting greens), and max-pressure stopped at R ("no green phase")
    clean_run(rail_net, controller, tmp_path / "out", "--routes", str(routes), "--duration", "600")
    (tripinfo,) = (tmp_path / "out" / "runs").glob("*/tripinfo.xml")
    arrived = tripinfo.read_text().count('<tripinfo id="train.')
    assert arrived >= 3  # trains at 0, 150, 300 s and later cross R within the day

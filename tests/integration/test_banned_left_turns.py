"""A crossroads whose north-south road has no left turn (banned both ways).

NEMA-4's ``NS-lefts`` then protects nothing: before, it stayed in the set as an all-red
phase (every link red), which a controller could pick and hold. Now it is dropped, as a
protected left over a shared lane is, and its place in the cycle bridged."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
from _small_nets import clean_run

from crosslight.control.actions import build_action_set, check_action_set
from crosslight.model.build import build_network_model

pytestmark = pytest.mark.integration

_NODES = """<nodes>
  <node id="C" x="0" y="0" type="traffic_light"/>
  <node id="N" x="0" y="200"/><node id="S" x="0" y="-200"/>
  <node id="E" x="200" y="0"/><node id="W" x="-200" y="0"/>
</nodes>"""
_ARMS = ("N", "S", "E", "W")
_EDGES = (
    "<edges>"
    + "".join(
        f'<edge id="{a}C" from="{a}" to="C" numLanes="2" speed="13.9"/>'
        f'<edge id="C{a}" from="C" to="{a}" numLanes="2" speed="13.9"/>'
        for a in _ARMS
    )
    + "</edges>"
)
# southbound from N turns left into CE, northbound from S into CW: both removed
_NO_NS_LEFTS = '<connections><delete from="NC" to="CE"/><delete from="SC" to="CW"/></connections>'


@pytest.fixture(scope="module")
def net(tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("banned")
    for name, text in (("n.nod.xml", _NODES), ("e.edg.xml", _EDGES), ("c.con.xml", _NO_NS_LEFTS)):
        (folder / name).write_text(text)
    out = folder / "crossroads.net.xml"
    netconvert = Path(sys.executable).with_name("netconvert")
    subprocess.run(
        [str(netconvert), "-n", "n.nod.xml", "-e", "e.edg.xml", "-x", "c.con.xml",
         "--no-turnarounds", "--sidewalks.guess", "--crossings.guess", "-o", out.name],
        cwd=folder, check=True, capture_output=True,
    )  # fmt: skip
    return out


def test_a_left_phase_with_no_left_turn_is_dropped(net: Path) -> None:
    inter = build_network_model(net)["C"]
    for n in (4, 8):
        action_set = build_action_set(inter, n)
        assert action_set.name == f"nema-{n}", action_set.note
        assert check_action_set(inter, action_set) == []
        vehicle_links = [k.index for k in inter.links if not k.is_pedestrian]
        for action in action_set.actions:  # every phase serves some vehicle
            assert any(action.green[i] in "Gg" for i in vehicle_links), action
    four = build_action_set(inter, 4)
    # EW-lefts goes too, as before: the east-west lefts share a lane with the through
    assert [a.name for a in four.actions] == ["NS-through", "EW-through"]
    assert "NS-lefts dropped: no left turn to protect" in four.note
    assert "EW-lefts dropped, lefts permissive" in four.note


def test_it_runs_clean(net: Path, tmp_path: Path) -> None:
    for controller in ("max-pressure", "fixed-4"):
        clean_run(net, controller, tmp_path / controller, "--duration", "300")

"""One traffic light driving two junctions (netconvert's ``tl=`` on both nodes): its program
has a phase every change out of which would be a yellow trap. The action set must still let
every phase be left, and the shield must leave it without a trap or a conflict."""

from __future__ import annotations

import json
import random
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest

from crosslight.control.actions import build_action_set, is_yellow_trap
from crosslight.control.shield import Shield, ShieldCheck
from crosslight.model.build import build_network_model
from crosslight.model.snapshot import IntersectionSnapshot

pytestmark = pytest.mark.integration

_NODES = """<nodes>
  <node id="a" x="0" y="0"/><node id="d" x="800" y="0"/>
  <node id="b" x="300" y="0" type="traffic_light" tl="T1"/>
  <node id="c" x="500" y="0" type="traffic_light" tl="T1"/>
  <node id="bn" x="300" y="300"/><node id="bs" x="300" y="-300"/>
  <node id="cn" x="500" y="300"/><node id="cs" x="500" y="-300"/>
</nodes>
"""
_PAIRS = [("a", "b"), ("b", "c"), ("c", "d"), ("bn", "b"), ("bs", "b"), ("cn", "c"), ("cs", "c")]


@pytest.fixture(scope="module")
def net(tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("joined")
    (folder / "j.nod.xml").write_text(_NODES)
    edges = "".join(
        f'<edge id="{u}{v}" from="{u}" to="{v}" numLanes="1" speed="13.89"/>'
        f'<edge id="{v}{u}" from="{v}" to="{u}" numLanes="1" speed="13.89"/>'
        for u, v in _PAIRS
    )
    (folder / "j.edg.xml").write_text(f"<edges>{edges}</edges>")
    out = folder / "joined.net.xml"
    netconvert = Path(sys.executable).with_name("netconvert")
    subprocess.run(
        [str(netconvert), "-n", str(folder / "j.nod.xml"), "-e", str(folder / "j.edg.xml"),
         "--no-turnarounds", "true", "-o", str(out)],
        check=True, capture_output=True,
    )  # fmt: skip
    return out


def test_every_phase_of_the_program_set_can_be_left(net: Path) -> None:
    inter = build_network_model(net)["T1"]
    action_set = build_action_set(inter, None)
    greens = [a.green for a in action_set.actions]
    # the network's program really has a phase every way out of which is a yellow trap
    assert any(
        all(is_yellow_trap(inter, greens[a], greens[b]) for b in range(len(greens)) if b != a)
        for a in range(len(greens))
    )
    for a in range(len(action_set)):
        assert [b for b in action_set.successors(a) if b != a], action_set.actions[a].name
    assert "re-cleared" in action_set.note


def test_the_shield_leaves_every_phase_without_a_trap(net: Path) -> None:
    inter = build_network_model(net)["T1"]
    action_set = build_action_set(inter, None)
    shield, check = Shield(inter, action_set), ShieldCheck(inter)
    rng = random.Random(3)
    n_ap = len(inter.approaches)
    shown: set[int] = set()
    for t in range(2000):
        snap = IntersectionSnapshot(
            float(t), "T1", (1,) * n_ap, (1,) * n_ap, (1,) * inter.n_links, (), (), ""
        )
        proposal = rng.randrange(len(action_set)) if rng.random() < 0.2 else None
        check.check(float(t), shield.step(float(t), proposal, snap), ())
        shown.add(shield.status_action)
    assert check.total == 0  # no yellow against a conflicting green, no conflict
    assert shown == set(range(len(action_set)))
    assert shield.audit.switches > 20


def test_max_pressure_switches_on_the_joined_signal(net: Path, tmp_path: Path) -> None:
    out = tmp_path / "out"
    result = subprocess.run(
        [sys.executable, "-m", "crosslight.cli", "run", "--scenario", str(net),
         "--controller", "max-pressure", "--ped-rate", "none", "--duration", "600",
         "--out", str(out)],
        capture_output=True, text=True, check=False,
    )  # fmt: skip
    assert result.returncode == 0, result.stderr
    (run,) = (out / "runs").iterdir()
    actions = pd.read_parquet(run / "timeseries.parquet", columns=["action"])["action"]
    assert actions.nunique() == 3  # before the fix: stuck on one phase from t = 25 s
    meta = json.loads((run / "run.json").read_text())
    assert meta["shield"]["by_intersection"]["T1"]["switches"] > 10
    assert meta["shield"]["violations"] == 0
    assert meta["monitor"]["latches"] == []
    assert "teleports 0" in result.stdout

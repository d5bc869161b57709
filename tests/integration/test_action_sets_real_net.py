"""Action sets and the shield on a real netgenerate grid (SUMO's own conflict matrix)."""

from __future__ import annotations

import random
import subprocess
import sys
from pathlib import Path

import pytest

from crosslight.control.actions import build_action_set, check_action_set
from crosslight.control.shield import Shield, ShieldCheck
from crosslight.model.build import build_network_model
from crosslight.model.snapshot import IntersectionSnapshot
from crosslight.model.topology import NetworkModel, Shape

pytestmark = pytest.mark.integration


# netgenerate's 3x3 grid, 2 lanes and a left-turn lane per approach, signalised everywhere
_GRID = ("--grid", "--grid.number", "3", "--grid.length", "250", "--grid.attach-length", "200",
         "--default.lanenumber", "2", "--turn-lanes", "1", "--turn-lanes.length", "80",
         "--default-junction-type", "traffic_light", "--no-turnarounds", "true")  # fmt: skip


def _netgenerate(out: Path, *options: str) -> NetworkModel:
    netgenerate = Path(sys.executable).with_name("netgenerate")
    subprocess.run([str(netgenerate), *_GRID, *options, "-o", str(out)], check=True,
                   capture_output=True)  # fmt: skip
    return build_network_model(out)


@pytest.fixture(scope="module")
def grid(tmp_path_factory: pytest.TempPathFactory) -> NetworkModel:
    out = tmp_path_factory.mktemp("shield") / "grid.net.xml"
    return _netgenerate(out, "--default.speed", "13.89", "--tls.layout", "opposites",
                        "--sidewalks.guess", "--crossings.guess")  # fmt: skip


@pytest.mark.parametrize("n", [4, 6, 8, None])
def test_every_plus_intersection_carries_the_sets(grid: NetworkModel, n: int | None) -> None:
    for tls_id in grid.ids:
        inter = grid[tls_id]
        action_set = build_action_set(inter, n)
        assert check_action_set(inter, action_set) == [], tls_id
        if inter.shape is Shape.PLUS and n is not None:
            assert action_set.name == f"nema-{n}", action_set.note


def test_b1_through_phase_matches_sumos_own(grid: NetworkModel) -> None:
    inter = grid["B1"]
    action_set = build_action_set(inter, 4)
    program_greens = {p.state for p in inter.program if p.is_green}
    ns = action_set.actions[action_set.index("NS-through")].green
    ew = action_set.actions[action_set.index("EW-through")].green
    assert {ns, ew} <= program_greens  # WALK, permissive rights and lefts as netconvert does


def test_shield_on_b1_random_proposals_stays_clean(grid: NetworkModel) -> None:
    inter = grid["B1"]
    rng = random.Random(7)
    for n in (4, 8):
        shield = Shield(inter, build_action_set(inter, n))
        monitor = ShieldCheck(inter)
        for t in range(1500):
            snap = IntersectionSnapshot(
                float(t), "B1", (1,) * 4, (1,) * 4, (1,) * inter.n_links,
                tuple((rng.randint(0, 1), 0) for _ in range(4)), (0,) * 4, "",
            )  # fmt: skip
            proposal = rng.randrange(n) if rng.random() < 0.2 else None
            monitor.check(float(t), shield.step(float(t), proposal, snap), snap.ped_crossing)
        assert monitor.total == 0 and shield.audit.switches > 10


@pytest.fixture(scope="module")
def lefthand_grid(tmp_path_factory: pytest.TempPathFactory) -> NetworkModel:
    """The grid above driving on the left (netconvert's --lefthand)."""
    return _netgenerate(tmp_path_factory.mktemp("lefthand") / "lefthand.net.xml",
                        "--lefthand", "true")  # fmt: skip


def test_left_hand_traffic_protects_the_right_turns(lefthand_grid: NetworkModel) -> None:
    """Driving on the left, the right turn crosses the oncoming traffic: NEMA's protected
    "left" phases serve it, and the through phase lets it go permissive; the left turn is
    the kerb-side turn that runs with its through."""
    from crosslight.model.topology import Turn

    inter = lefthand_grid["B1"]
    assert inter.lefthand and inter.far_turn is Turn.RIGHT
    action_set = build_action_set(inter, 8)
    assert action_set.name == "nema-8", action_set.note
    assert check_action_set(inter, action_set) == []
    lefts = action_set.actions[action_set.index("NS-lefts")].green
    through = action_set.actions[action_set.index("NS-through")].green
    protected = {inter.links[i].turn for i, c in enumerate(lefts) if c == "G"}
    assert protected == {Turn.RIGHT}
    for link in inter.links:
        if link.turn is Turn.RIGHT and through[link.index] != "r":
            assert through[link.index] == "g"  # yields to the oncoming through
    assert all(lefthand_grid[t].lefthand for t in lefthand_grid.ids)


def test_right_hand_traffic_is_the_default(grid: NetworkModel) -> None:
    from crosslight.model.topology import Turn

    assert not any(grid[t].lefthand for t in grid.ids)
    assert grid["B1"].far_turn is Turn.LEFT

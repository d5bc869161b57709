"""A user's own SUMO network by path: compressed or in upper case, with or without crossings."""

from __future__ import annotations

import gzip
import subprocess
import sys
from pathlib import Path

import pytest
from _small_nets import netgenerate_grid

from crosslight.experiment.checks import ped_rate_for
from crosslight.scenarios.base import PedRate

pytestmark = pytest.mark.integration


def _netgenerate(out: Path, *extra: str) -> Path:
    return netgenerate_grid(out, 2, "--no-turnarounds", "true", *extra)


def _crosslight(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "crosslight.cli", *args], capture_output=True, text=True, check=False
    )


@pytest.fixture(scope="module")
def walkable(tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("nets")
    return _netgenerate(
        folder / "walk.net.xml", "--sidewalks.guess", "true", "--crossings.guess", "true"
    )


def test_a_compressed_network_runs_as_the_plain_one(walkable: Path, tmp_path: Path) -> None:
    packed = tmp_path / "walk.net.xml.gz"
    packed.write_bytes(gzip.compress(walkable.read_bytes()))
    shouted = tmp_path / "WALK.NET.XML"
    shouted.write_bytes(walkable.read_bytes())
    lines = []
    for net in (walkable, packed, shouted):
        out = tmp_path / f"out-{net.name}"
        run = _crosslight("run", "--scenario", str(net), "--controller", "max-pressure",
                          "--duration", "120", "--out", str(out))  # fmt: skip
        assert run.returncode == 0, run.stderr
        (line,) = [x for x in run.stdout.splitlines() if x.startswith("result:")]
        lines.append(line.split("; files in")[0])
        shown = _crosslight("scenario", "show", str(net))
        assert shown.returncode == 0 and "signalised intersections: 4" in shown.stdout
    assert lines[0] == lines[1] == lines[2]  # the same network, the same day
    (run_dir,) = (tmp_path / f"out-{packed.name}" / "runs").iterdir()
    assert run_dir.name.startswith("walk_max-pressure_high_")


def test_a_network_without_crossings_runs_without_pedestrians(tmp_path: Path) -> None:
    plain = _netgenerate(tmp_path / "plain.net.xml")
    assert ped_rate_for(str(plain), None) is PedRate.NONE
    run = _crosslight("run", "--scenario", str(plain), "--controller", "fixed-4",
                      "--duration", "120", "--out", str(tmp_path / "out"))  # fmt: skip
    assert run.returncode == 0, run.stderr
    assert "no pedestrian trips" in run.stdout
    (run_dir,) = (tmp_path / "out" / "runs").iterdir()
    assert "_none_" in run_dir.name


def test_a_network_with_crossings_defaults_to_pedestrians(walkable: Path) -> None:
    assert ped_rate_for(str(walkable), None) is PedRate.HIGH


def test_own_demand_on_a_network_file_is_not_called_random(walkable: Path, tmp_path: Path) -> None:
    from crosslight.scenarios.netfile import NetFileSource
    from crosslight.scenarios.user_demand import UserDemand, UserDemandSource

    routes = tmp_path / "mine.rou.xml"
    routes.write_text("<routes/>")
    source = UserDemandSource(NetFileSource(walkable), UserDemand((routes,)))
    assert source.description == "network file walk.net.xml; demand from route files mine.rou.xml"
    assert "random" in NetFileSource(walkable).description  # alone: its random demand


def test_a_policy_is_refused_on_another_network_with_the_same_ids(tmp_path: Path) -> None:
    """Two 2x2 grids with the same intersection ids and action-set names, one driving on
    the left: the values learned on one mean other movements on the other."""
    right = _netgenerate(tmp_path / "right.net.xml")
    left = _netgenerate(tmp_path / "left.net.xml", "--lefthand", "true")
    policy = tmp_path / "p.npz"
    trained = _crosslight("run", "--scenario", str(right), "--controller", "maql",
                          "--train-days", "1", "--duration", "120", "--save-policy", str(policy),
                          "--out", str(tmp_path / "train"))  # fmt: skip
    assert trained.returncode == 0, trained.stderr
    again = _crosslight("run", "--scenario", str(right), "--controller", "maql", "--greedy",
                        "--load-policy", str(policy), "--duration", "120",
                        "--out", str(tmp_path / "same"))  # fmt: skip
    assert again.returncode == 0, again.stderr
    other = _crosslight("run", "--scenario", str(left), "--controller", "maql", "--greedy",
                        "--load-policy", str(policy), "--duration", "120",
                        "--out", str(tmp_path / "other"))  # fmt: skip
    assert other.returncode == 2
    assert other.stderr.startswith("error: ") and "trained on another network" in other.stderr
    assert "drives on the left" in _crosslight("scenario", "show", str(left)).stdout
    assert "drives on the left" not in _crosslight("scenario", "show", str(right)).stdout
    assert "Traceback" not in other.stderr and len(other.stderr.splitlines()) == 1


def test_random_demand_is_sized_by_the_signals_where_approaches_meet(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """netgenerate's ``-j traffic_light`` with turn-arounds puts a light on every dead end
    (it controls only the turn-around): 2x2 junctions plus 8 dead ends are 12 lights, and
    the demand is that of the 4 intersections."""
    from crosslight.model.build import build_network_model
    from crosslight.scenarios.base import DemandSpec
    from crosslight.scenarios.netfile import VEH_PER_HOUR_PER_SIGNAL, NetFileSource, demand_signals

    monkeypatch.setenv("CROSSLIGHT_CACHE", str(tmp_path / "cache"))
    net = tmp_path / "ends.net.xml"
    subprocess.run(
        [str(Path(sys.executable).with_name("netgenerate")), "--grid", "--grid.number", "2",
         "--grid.attach-length", "100", "-j", "traffic_light", "-o", str(net)],
        check=True, capture_output=True,
    )  # fmt: skip
    model = build_network_model(net)
    assert len(model) == 12
    assert demand_signals(model) == 4
    scenario = NetFileSource(net).materialise(DemandSpec(PedRate.NONE, seed=1, duration_s=900))
    (routes,) = scenario.route_files
    assert f"-p{VEH_PER_HOUR_PER_SIGNAL * 4:g}" in routes.parent.name  # the peak of 4 signals
    departures = routes.read_text().count("<vehicle ")
    # the peak hour's rate (the first 15 minutes of 07:00 are below it) over 900 s
    assert 0 < departures <= VEH_PER_HOUR_PER_SIGNAL * 4 / 4 * 1.2


def test_a_small_network_gets_vehicle_trips_and_none_at_all_is_refused(tmp_path: Path) -> None:
    """randomTrips' 300 m between a trip's ends fits no trip on a network less than 300 m
    across: the distance shrinks to half its diagonal; a demand still without a vehicle is
    refused before any file is kept (its every result would have no vehicle in it)."""
    from crosslight.errors import ScenarioError
    from crosslight.scenarios.demand import write_demand
    from crosslight.scenarios.netfile import trip_min_distance_m

    net = tmp_path / "small.net.xml"
    subprocess.run(
        [str(Path(sys.executable).with_name("netgenerate")), "--grid", "--grid.number", "3",
         "--grid.length", "40", "--grid.attach-length", "100", "-j", "traffic_light",
         "--no-turnarounds", "true", "-o", str(net)],
        check=True, capture_output=True,
    )  # fmt: skip
    distance = trip_min_distance_m(net)
    assert 150 < distance < 300  # 80 m of grid and 100 m of road on each side
    rates = [400.0]
    routes = write_demand(net, tmp_path / "fits", rates, 900, 1, 0.0, min_distance_m=distance)
    assert routes[0].read_text().count("<vehicle ") > 10
    with pytest.raises(ScenarioError, match="no vehicle trip could be generated on small"):
        write_demand(net, tmp_path / "none", rates, 900, 1, 0.0, min_distance_m=300.0)
    assert not (tmp_path / "none").exists()
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".gen-")] == []


@pytest.mark.parametrize(("size", "entries", "worth"), [(3, 12, 9.0), (6, 24, 20.68)])
def test_a_bigger_networks_demand_grows_with_its_entries_as_the_grids_does(
    tmp_path: Path, size: int, entries: int, worth: float
) -> None:
    """Trips run fringe to fringe: a 6x6 grid's trips cross twice the signals of a 3x3's,
    so its demand follows its 24 entries (as the built-in grid's), not its 36 signals."""
    from crosslight.model.build import build_network_model
    from crosslight.scenarios.netfile import (
        DemandSize,
        demand_signals,
        demand_size,
        fringe_entries,
    )

    net = netgenerate_grid(tmp_path / f"g{size}.net.xml", size)
    model = build_network_model(net)
    assert demand_signals(model) == size * size  # the dead ends' lights are not counted
    assert fringe_entries(net) == entries
    assert demand_size(model, net) == DemandSize(size * size, entries, worth)


@pytest.mark.parametrize("extra", [(), ("--turn-lanes", "1"), ("--no-turnarounds", "true")])
def test_the_entries_are_found_behind_the_nodes_that_start_turn_lanes(
    tmp_path: Path, extra: tuple[str, ...]
) -> None:
    """netgenerate's ``--turn-lanes`` splits every road into the junction at the turn lanes'
    start: there a dead end's road in and its road out lead to different nodes, and the
    entries were 0 (the demand then went uncapped, as before the entries counted)."""
    from crosslight.scenarios.netfile import fringe_entries

    assert fringe_entries(netgenerate_grid(tmp_path / "g3.net.xml", 3, *extra)) == 12


def test_scenario_show_names_what_the_network_has(tmp_path: Path) -> None:
    """NEMA programs and a network without internal links get a line each."""
    nets = {
        "NEMA programs: 4, read as the cycle their two rings show": (
            "--tls.default-type", "NEMA", "-L", "2", "--turn-lanes", "1"),
        "built without internal links": ("--no-internal-links", "true"),
    }  # fmt: skip
    for k, (line, extra) in enumerate(nets.items()):
        net = _netgenerate(tmp_path / f"n{k}.net.xml", *extra)
        shown = _crosslight("scenario", "show", str(net))
        assert shown.returncode == 0, shown.stderr
        assert any(x.startswith(line) for x in shown.stdout.splitlines()), shown.stdout
        assert "rail signals" not in shown.stdout


def test_scenario_show_says_how_the_random_demand_is_sized(walkable: Path) -> None:
    shown = _crosslight("scenario", "show", str(walkable))
    assert shown.returncode == 0, shown.stderr
    (line,) = [x for x in shown.stdout.splitlines() if x.startswith("random demand:")]
    # 2x2 junctions, 8 entries: 4 signals' worth (the entries would carry 5.3)
    assert "1,000 vehicles an hour at the peak" in line
    assert "4 signals where approaches meet, 8 entries from outside" in line
    assert "m apart" in line

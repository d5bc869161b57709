"""A user's own SUMO network by path: compressed or in upper case, with or without crossings."""

from __future__ import annotations

import gzip
import subprocess
import sys
from pathlib import Path

import pytest

from crosslight.experiment.checks import ped_rate_for
from crosslight.scenarios.base import PedRate

pytestmark = pytest.mark.integration


def _netgenerate(out: Path, *extra: str) -> Path:
    netgenerate = Path(sys.executable).with_name("netgenerate")
    subprocess.run(
        [str(netgenerate), "--grid", "--grid.number", "2", "--grid.attach-length", "100",
         "-j", "traffic_light", "--no-turnarounds", "true", *extra, "-o", str(out)],
        check=True, capture_output=True,
    )  # fmt: skip
    return out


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

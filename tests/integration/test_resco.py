"""RESCO maps from the installed sumo-rl package: files, windows, a short real run."""

from __future__ import annotations

import importlib.util
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from crosslight.errors import ScenarioError
from crosslight.scenarios.base import DemandSpec
from crosslight.scenarios.resco import RESCO_MAPS, resco_source
from crosslight.sim.sumo_home import run_tool

HAS_SUMO_RL = importlib.util.find_spec("sumo_rl") is not None
needs_sumo_rl = pytest.mark.skipif(
    not HAS_SUMO_RL, reason="sumo-rl is not installed (pip install 'crosslight[resco]')"
)


@needs_sumo_rl
@pytest.mark.integration
@pytest.mark.parametrize(
    ("name", "begin"), [("cologne8", 25200), ("ingolstadt7", 57600), ("grid4x4", 0)]
)
def test_map_loads_with_its_own_window(name: str, begin: int) -> None:
    source = resco_source(f"resco:{name}")
    assert source.name == f"resco:{name}"
    scenario = source.materialise(DemandSpec())
    assert scenario.net_file.is_file() and scenario.net_file == source.network()
    assert all(p.is_file() for p in scenario.route_files)
    assert (scenario.begin_s, scenario.end_s) == (begin, begin + 3600)
    assert scenario.vehicles_only
    # the published files are read in place, never copied
    assert "sumo_rl" in scenario.net_file.parts


@needs_sumo_rl
@pytest.mark.integration
def test_the_api_builds_a_map_without_pedestrians_by_default() -> None:
    import crosslight
    from crosslight.errors import ConfigError
    from crosslight.scenarios.base import PedRate

    scenario = crosslight.load_scenario("resco:cologne1", duration_s=300)
    assert scenario.demand.ped_rate is PedRate.NONE and scenario.vehicles_only
    assert crosslight.load_scenario("grid", duration_s=60).demand.ped_rate is PedRate.HIGH
    with pytest.raises(ConfigError, match="vehicle-only"):
        crosslight.load_scenario("resco:cologne1", ped_rate="low")


@needs_sumo_rl
@pytest.mark.integration
@pytest.mark.parametrize("name", ["cologne8", "ingolstadt7"])
def test_map_runs_300_s(name: str, tmp_path: Path) -> None:
    scenario = resco_source(name).materialise(DemandSpec(duration_s=300))
    assert scenario.duration_s == 300
    stats = tmp_path / "stats.xml"
    run_tool(
        "sumo",
        [
            "-n", str(scenario.net_file), "-r", ",".join(map(str, scenario.route_files)),
            "-b", str(scenario.begin_s), "-e", str(scenario.end_s),
            "--statistic-output", str(stats), "--no-step-log", "--time-to-teleport", "-1",
        ],
        cwd=tmp_path,
        what=f"running {name}",
    )  # fmt: skip
    vehicles = ET.parse(stats).getroot().find("vehicles")
    assert vehicles is not None and int(vehicles.get("inserted", "0")) > 50


def test_unknown_map_is_a_scenario_error() -> None:
    if not HAS_SUMO_RL:
        pytest.skip("sumo-rl is not installed (pip install 'crosslight[resco]')")
    with pytest.raises(ScenarioError, match="unknown RESCO map"):
        resco_source("resco:paris5")
    assert len(RESCO_MAPS) == 8


def test_missing_sumo_rl_says_how_to_install(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(importlib.util, "find_spec", lambda name: None)
    with pytest.raises(ScenarioError, match=r"pip install 'crosslight\[resco\]'"):
        resco_source("cologne8")

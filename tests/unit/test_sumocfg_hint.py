"""A SUMO configuration given as --scenario: refused with the network and routes to give."""

from __future__ import annotations

from pathlib import Path

import pytest

from crosslight.errors import ScenarioError
from crosslight.scenarios.registry import get_source


def test_a_sumocfg_names_its_network_and_routes(tmp_path: Path) -> None:
    config = tmp_path / "study.sumocfg"
    config.write_text(
        '<configuration><input><net-file value="a.net.xml"/>'
        '<route-files value="cars.rou.xml, bikes.rou.xml"/></input></configuration>'
    )
    with pytest.raises(ScenarioError) as caught:
        get_source(str(config))
    message = str(caught.value)
    assert "is a SUMO configuration, not a scenario" in message
    assert message.endswith(
        f"--scenario {tmp_path / 'a.net.xml'} "
        f"--routes {tmp_path / 'cars.rou.xml'},{tmp_path / 'bikes.rou.xml'}"
    )


def test_a_sumocfg_without_routes_or_network_or_file(tmp_path: Path) -> None:
    config = tmp_path / "net-only.SUMOCFG"
    config.write_text('<configuration><input><net-file value="a.net.xml"/></input></configuration>')
    with pytest.raises(ScenarioError, match=r"--scenario \S+a\.net\.xml$"):
        get_source(str(config))
    config.write_text("<configuration/>")
    with pytest.raises(ScenarioError, match="names no <net-file>"):
        get_source(str(config))
    with pytest.raises(ScenarioError, match="cannot read"):
        get_source(str(tmp_path / "missing.sumocfg"))

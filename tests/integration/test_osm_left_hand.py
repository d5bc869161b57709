"""An OpenStreetMap area where traffic drives on the left: ``scenario build --lefthand``.

An OSM export does not say which side traffic drives on (OpenStreetMap tags it on the
country), and netconvert builds for the right unless told: a build of a London or Tokyo
extract without the option has its cars on the wrong side of every road."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from crosslight.model.build import build_network_model
from crosslight.scenarios.build_report import render_build_report
from crosslight.scenarios.demand import PEMS_I280, DemandWindow
from crosslight.scenarios.osm import MANIFEST, NET_NAME, build_osm_scenario

pytestmark = pytest.mark.integration

# Two signalised crossroads 400 m apart on a two-lane main road, each with a cross street.
_NODES = [
    (1, 0.0, -0.0045, ""), (2, 0.0, 0.0, "traffic_signals"), (3, 0.0, 0.0045, "traffic_signals"),
    (4, 0.0, 0.009, ""), (5, -0.0036, 0.0, ""), (6, 0.0036, 0.0, ""),
    (7, -0.0036, 0.0045, ""), (8, 0.0036, 0.0045, ""),
]  # fmt: skip
_WAYS = [((1, 2, 3, 4), "primary", 2), ((5, 2, 6), "secondary", 1), ((7, 3, 8), "secondary", 1)]


def _osm(path: Path) -> Path:
    nodes = "".join(
        f'<node id="{i}" lat="{51.5 + dlat:.7f}" lon="{-0.1 + dlon:.7f}" version="1">'
        + (f'<tag k="highway" v="{tag}"/>' if tag else "")
        + "</node>\n"
        for i, dlat, dlon, tag in _NODES
    )
    ways = "".join(
        f'<way id="{100 + k}" version="1">' + "".join(f'<nd ref="{n}"/>' for n in refs)
        + f'<tag k="highway" v="{kind}"/><tag k="lanes" v="{lanes}"/></way>\n'
        for k, (refs, kind, lanes) in enumerate(_WAYS)
    )  # fmt: skip
    path.write_text(f'<?xml version="1.0"?>\n<osm version="0.6">\n{nodes}{ways}</osm>\n')
    return path


def _lefthand(net: Path) -> bool:
    return ET.parse(net).getroot().get("lefthand") == "true"


def test_a_left_hand_build_drives_on_the_left(tmp_path: Path) -> None:
    osm = _osm(tmp_path / "london.osm")
    report = build_osm_scenario(osm, "london", profile=PEMS_I280, window=DemandWindow(),
                                store=tmp_path / "store", lefthand=True)  # fmt: skip
    assert _lefthand(report.net_file)  # also after the pass that joins the walk network
    model = build_network_model(report.net_file)
    assert len(model.ids) == 2 and all(model[i].lefthand for i in model.ids)
    assert "  traffic drives  on the left" in render_build_report(report)
    manifest = json.loads((report.folder / MANIFEST).read_text())
    assert manifest["report"]["lefthand"] is True

    right = build_osm_scenario(osm, "paris", profile=PEMS_I280, window=DemandWindow(),
                               store=tmp_path / "store")  # fmt: skip
    assert not _lefthand(right.net_file)
    assert "  traffic drives  on the right" in render_build_report(right)


def test_the_command_line_option(tmp_path: Path) -> None:
    osm = _osm(tmp_path / "tokyo.osm")
    env_store = tmp_path / "scenarios"
    done = subprocess.run(
        [sys.executable, "-m", "crosslight.cli", "scenario", "build", "--osm", str(osm),
         "--name", "tokyo", "--lefthand"],
        capture_output=True, text=True, check=False,
        env={**os.environ, "CROSSLIGHT_SCENARIOS": str(env_store)},
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    assert "traffic drives  on the left" in done.stdout
    assert _lefthand(env_store / "tokyo" / NET_NAME)

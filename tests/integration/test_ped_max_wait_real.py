"""I4 for pedestrians on a real network: at a junction whose crosswalks only an exclusive
pedestrian green serves, a controller that weighs vehicles alone is made to serve them.

netgenerate's six-armed spider gets such a green at its centre (netconvert cannot run six
crossings beside the traffic). Before the bound (and with the random demand of then, trips
at least 300 m long), max-pressure never chose it in a 600 s day at 1:1 pedestrians and
somebody waited at the centre's crosswalks for 514 s on end, until SUMO let its jammed
pedestrians walk on red (after 300 s).
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest

pytestmark = pytest.mark.integration

BOUND_S = 120.0  # ShieldConfig.max_ped_wait_s's default


@pytest.fixture(scope="module")
def spider(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("nets") / "spider.net.xml"
    netgenerate = Path(sys.executable).with_name("netgenerate")
    subprocess.run(
        [str(netgenerate), "--spider", "--spider.arm-number", "6", "--spider.circle-number", "1",
         "--spider.space-radius", "100", "--spider.omit-center", "false",
         "--default-junction-type", "traffic_light", "--tls.guess", "true",
         "--sidewalks.guess", "true", "--crossings.guess", "true", "-o", str(out)],
        check=True, capture_output=True,
    )  # fmt: skip
    return out


def _longest_wait_stretch(waiting: pd.Series) -> int:
    """The longest run of steps with somebody waiting: no one person waited longer."""
    best = current = 0
    for somebody in (waiting > 0).tolist():
        current = current + 1 if somebody else 0
        best = max(best, current)
    return best


def _run_on(spider: Path, out: Path, *extra: str) -> Path:
    run = subprocess.run(
        [sys.executable, "-m", "crosslight.cli", "run", "--scenario", str(spider),
         "--controller", "max-pressure", "--ped-rate", "high", "--duration", "600",
         "--seed", "1", "--out", str(out), *extra],
        capture_output=True, text=True, check=False,
    )  # fmt: skip
    assert run.returncode == 0, run.stderr
    (folder,) = (out / "runs").iterdir()
    return folder


def test_the_exclusive_pedestrian_green_is_served_within_the_bound(
    spider: Path, tmp_path: Path
) -> None:
    folder = _run_on(spider, tmp_path)
    shield = json.loads((folder / "run.json").read_text())["shield"]
    centre = shield["by_intersection"]["A1"]
    assert centre["action_set"] == "program"
    assert centre["forced_by_ped_wait"] >= 1
    assert shield["violations_by_kind"] == {}
    series = pd.read_parquet(folder / "timeseries.parquet")
    at_centre = series[series["tls_id"] == "A1"]
    walk_only = 3  # the program's fourth green: every crossing, no vehicle
    assert (at_centre["action"] == walk_only).any()
    # the bound, then at most a change interval, a min green and one more on the way
    assert _longest_wait_stretch(at_centre["ped_waiting"]) <= BOUND_S + 40


def test_without_the_bound_the_pedestrian_green_is_never_shown(
    spider: Path, tmp_path: Path
) -> None:
    folder = _run_on(spider, tmp_path, "--ped-max-wait", "none")
    record = json.loads((folder / "run.json").read_text())
    assert record["settings"]["ped_max_wait_s"] is None
    assert record["identity"]["ped_max_wait_s"] is None  # another run than the default's
    assert record["shield"]["by_intersection"]["A1"]["forced_by_ped_wait"] == 0
    series = pd.read_parquet(folder / "timeseries.parquet")
    at_centre = series[series["tls_id"] == "A1"]
    assert not (at_centre["action"] == 3).any()
    assert _longest_wait_stretch(at_centre["ped_waiting"]) > BOUND_S + 40

"""The built-in ``sunnyvale`` on a fresh clone: nothing beside the repository, an empty cache.

`crosslight compare --scenario sunnyvale` builds the shipped OpenStreetMap export on first use
and runs; the report and every figure carry the ODbL attribution. The command runs in an
empty folder with a new cache, so the only map it can use is the one inside the package.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest

from crosslight.scenarios.sunnyvale import OSM_FILE

pytestmark = pytest.mark.integration

ATTRIBUTION = "Map data © OpenStreetMap contributors, ODbL 1.0"


def test_compare_on_the_built_in_sunnyvale_from_an_empty_cache(tmp_path: Path) -> None:
    work, cache = tmp_path / "work", tmp_path / "fresh-cache"
    work.mkdir()
    proc = subprocess.run(
        [sys.executable, "-m", "crosslight.cli", "compare", "--scenario", "sunnyvale",
         "--controllers", "fixed-4,maql", "--ped-rates", "high", "--seeds", "1",
         "--duration", "600", "--train-days", "0", "--jobs", "2", "--out", "X"],
        capture_output=True, text=True, cwd=work, check=False,
        env={**os.environ, "CROSSLIGHT_CACHE": str(cache)},
    )  # fmt: skip
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    out = work / "X"

    # built from the shipped file, into the new cache
    (manifest,) = cache.glob("builtin/sunnyvale-*/sunnyvale/scenario.json")
    report = json.loads(manifest.read_text())["report"]
    assert Path(report["osm_file"]) == OSM_FILE.resolve()
    assert json.loads(manifest.read_text())["attribution"] == ATTRIBUTION

    summary = pd.read_csv(out / "summary.csv")
    assert sorted(summary["controller"]) == ["fixed-4", "maql"]
    assert set(summary["scenario"]) == {"sunnyvale"}
    assert (summary["teleports"] == 0).all()

    assert ATTRIBUTION in (out / "report.md").read_text(encoding="utf-8")
    assert ATTRIBUTION in (out / "report.html").read_text(encoding="utf-8")
    for run_json in (out / "runs").glob("*/run.json"):
        assert json.loads(run_json.read_text())["attribution"] == ATTRIBUTION
    assert list((out / "figures").glob("*.png"))

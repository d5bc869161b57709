"""`crosslight scenario build` from the command line, with paths relative to where it runs."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from crosslight.scenarios.sunnyvale import OSM_FILE

pytestmark = pytest.mark.integration
_ENV = {k: v for k, v in os.environ.items() if k != "CROSSLIGHT_SCENARIOS"}


def test_relative_osm_path_and_cache_folder(tmp_path: Path) -> None:
    work = tmp_path / "work"
    work.mkdir()
    mine = tmp_path / "maps" / "sunnyvale.osm.xz"  # the shipped export, as a user's own file
    mine.parent.mkdir()
    shutil.copyfile(OSM_FILE, mine)
    relative_osm = os.path.relpath(mine, work)
    assert not Path(relative_osm).is_absolute()
    proc = subprocess.run(
        [sys.executable, "-m", "crosslight.cli", "scenario", "build",
         "--osm", relative_osm, "--name", "sv-rel"],
        capture_output=True, text=True, cwd=work, check=False,
        env={**_ENV, "CROSSLIGHT_CACHE": "cache"},
    )  # fmt: skip
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "walk network" in proc.stdout
    manifest = json.loads((work / "cache/scenarios/sv-rel/scenario.json").read_text())
    assert Path(manifest["report"]["net_file"]).is_absolute()
    assert (work / "cache/scenarios/sv-rel/network.net.xml").is_file()


def test_service_roads_kept_join_the_walk_network_too(tmp_path: Path) -> None:
    # with service roads a junction that joins two walk parts already has a crosswalk:
    # declaring it again to netconvert failed the build ("... already exists at node")
    proc = subprocess.run(
        [sys.executable, "-m", "crosslight.cli", "scenario", "build", "--osm", str(OSM_FILE),
         "--name", "sv-service", "--keep", "service"],
        capture_output=True, text=True, cwd=tmp_path, check=False,
        env={**_ENV, "CROSSLIGHT_CACHE": str(tmp_path / "cache")},
    )  # fmt: skip
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "crosswalks added to join" in proc.stdout

"""The compiled build runs what its sources run: a short day of maql (a training day and the
measured day, pedestrians at 1:1, so the shield's crosswalk rules, the monitor, the
observation and the learner all work) in a process on the compiled modules and in one on the
sources (CROSSLIGHT_PURE_PYTHON=1) writes the same results, byte for byte."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

import crosslight
from crosslight import _native

pytestmark = [
    pytest.mark.integration,
    pytest.mark.skipif(
        not crosslight.COMPILED_IN_USE,
        reason="a pure-Python build: `make compile` builds the modules this test compares "
        "with their sources",
    ),
]

_DAY = """
import json, sys
from pathlib import Path
from crosslight import _native
from crosslight.experiment.runner import RunSettings, run
from crosslight.scenarios.base import PedRate
settings = RunSettings(scenario="grid", controller="maql", ped_rate=PedRate.HIGH, seed=2,
                       duration_s=400, train_days=1)
folder = run(settings, Path(sys.argv[1]))
print(json.dumps({"folder": str(folder), "compiled": _native.running_compiled()}))
"""


def _day(out: Path, pure: bool) -> tuple[list[str], dict[str, object], bytes, bytes, bytes]:
    env = {k: v for k, v in os.environ.items() if k != _native.PURE_PYTHON_ENV}
    if pure:
        env[_native.PURE_PYTHON_ENV] = "1"
    done = subprocess.run(
        [sys.executable, "-c", _DAY, str(out)], env=env, capture_output=True, text=True,
        check=True, timeout=600,
    )  # fmt: skip
    said = json.loads(done.stdout.strip().splitlines()[-1])
    folder = Path(said["folder"])
    meta = json.loads((folder / "run.json").read_text())
    kept = ("shield", "monitor", "controller_stats", "crossing_watch", "veh_loaded")
    return (
        said["compiled"],
        {k: meta.get(k) for k in kept},
        (folder / "timeseries.parquet").read_bytes(),
        # every vehicle's and person's trip (after SUMO's header: it names files and the date)
        (folder / "tripinfo.xml").read_bytes().partition(b"<tripinfos")[2],
        b"".join(p.read_bytes() for p in sorted(folder.rglob("policy*")) if p.is_file()),
    )


def test_the_compiled_modules_run_what_their_sources_run(tmp_path: Path) -> None:
    compiled = _day(tmp_path / "compiled", pure=False)
    sources = _day(tmp_path / "sources", pure=True)
    assert set(compiled[0]) == set(_native.COMPILED)  # every one ran compiled ...
    assert sources[0] == []  # ... and none here
    assert compiled[1] == sources[1]
    assert compiled[1]["controller_stats"]  # a learner that decided
    assert compiled[2] == sources[2]
    assert compiled[3] == sources[3]
    assert compiled[4] and compiled[4] == sources[4]

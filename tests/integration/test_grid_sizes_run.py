"""A grid of another size (``grid:2x4``) runs end to end on real SUMO, with its own network
and the demand scaled to it."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from crosslight.scenarios.base import DemandSpec, PedRate
from crosslight.scenarios.registry import get_source

pytestmark = pytest.mark.integration


def test_a_2x4_grid_runs_with_eight_signals(tmp_path: Path) -> None:
    proc = subprocess.run(
        [sys.executable, "-m", "crosslight.cli", "run", "--scenario", "grid:2x4",
         "--controller", "max-pressure", "--duration", "300", "--out", str(tmp_path)],
        capture_output=True, text=True, env=dict(os.environ), check=False,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    (run_dir,) = (tmp_path / "runs").glob("grid-2x4_max-pressure_high_s1_d300_t0_*")
    meta = json.loads((run_dir / "run.json").read_text())
    assert meta["scenario"] == "grid:2x4" and meta["status"] == "done"
    signals = sorted(meta["shield"]["by_intersection"])
    assert signals == ["A0", "A1", "B0", "B1", "C0", "C1", "D0", "D1"]  # 4 columns, 2 rows
    assert all(s["proposals"] > 0 for s in meta["shield"]["by_intersection"].values())
    assert meta["veh_loaded"] > 0 and meta["ped_loaded"] > 0
    assert meta["timing_s"]["steps"] == 300


def test_a_2x4_grid_keeps_the_border_demand_and_scales_pedestrians() -> None:
    # 2x4 has the 3x3 grid's 12 entries (same vehicles) but 8 of its 9 crosswalk groups
    small = get_source("grid:2x4").materialise(DemandSpec(PedRate.HIGH, seed=3, duration_s=600))
    rates = json.loads((small.route_files[0].parent / "rates.json").read_text())
    grid = get_source("grid").materialise(DemandSpec(PedRate.HIGH, seed=3, duration_s=600))
    reference = json.loads((grid.route_files[0].parent / "rates.json").read_text())
    assert rates["vehicle_per_hour"] == reference["vehicle_per_hour"]
    assert rates["person_per_hour"] == pytest.approx(
        [r * 8 / 9 for r in reference["person_per_hour"]]
    )
    assert small.net_file != grid.net_file

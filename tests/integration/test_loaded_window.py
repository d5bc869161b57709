"""The demand a run counts as loaded is what SUMO can load in its window (real SUMO)."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

import crosslight

pytestmark = [
    pytest.mark.integration,
    pytest.mark.skipif(
        importlib.util.find_spec("sumo_rl") is None, reason="needs the resco extra (sumo-rl)"
    ),
]


def test_vehicles_departing_before_the_window_are_not_counted_as_loaded(tmp_path: Path) -> None:
    """resco:cologne3's route file starts before its 07:00 window (1,638 vehicles); SUMO
    discards them, so they neither count in the delay's denominator nor as demand."""
    result = crosslight.run("resco:cologne3", "sumo-static", ped_rate="none", duration_s=300,
                            out=tmp_path / "out")  # fmt: skip
    summary = result.summary
    inserted = summary["veh_arrived"] + summary["veh_unfinished"]
    # every vehicle counted as loaded was inserted or is still waiting to be
    assert summary["veh_loaded"] == inserted + summary["veh_never_inserted"]

"""The Python API's per-trip rows agree with summary.csv, unfinished trips included."""

from __future__ import annotations

from pathlib import Path

import pytest

import crosslight

pytestmark = pytest.mark.integration


def test_unfinished_persons_run_to_the_end_of_the_day_as_in_the_summary(tmp_path: Path) -> None:
    result = crosslight.run("grid", "max-pressure", ped_rate="high", duration_s=120,
                            out=tmp_path)  # fmt: skip
    trips = result.trips
    persons = trips[trips["kind"] == "person"]
    unfinished = persons[~persons["finished"]]
    assert len(unfinished) > 0  # 120 s: most people are still walking
    assert (persons["duration_s"] >= 0).all()  # not SUMO's -1
    assert (unfinished["duration_s"] == 120 - unfinished["depart_s"]).all()
    assert persons["duration_s"].mean() == pytest.approx(result.summary["ped_travel_mean_s"])

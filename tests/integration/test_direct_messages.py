"""maql reads its neighbours' status in place where the bus would only pass it on (no delay,
loss or faults): the same run as publishing every message to the bus and reading the inbox."""

from __future__ import annotations

import json
from pathlib import Path

import pandas as pd
import pytest

from crosslight.control.options import ControllerOptions
from crosslight.control.qlearning import QLearningController
from crosslight.experiment.runner import RunSettings, run
from crosslight.faults.plan import FaultPlan, plan_from_flags
from crosslight.scenarios.base import PedRate

pytestmark = pytest.mark.integration


def _run(
    tmp_path: Path, name: str, options: ControllerOptions, faults: FaultPlan | None
) -> tuple[dict[str, int], pd.DataFrame, pd.DataFrame, bytes]:
    settings = RunSettings(
        controller="maql", ped_rate=PedRate.HIGH, seed=3, duration_s=300, train_days=1,
        save_policy=tmp_path / f"{name}.npz", options=options, faults=faults,
    )  # fmt: skip
    run_dir = run(settings, tmp_path / name)
    meta = json.loads((run_dir / "run.json").read_text())
    return (
        meta["controller_stats"],
        pd.read_csv(run_dir / "training.csv"),
        pd.read_parquet(run_dir / "timeseries.parquet"),
        (tmp_path / f"{name}.npz").read_bytes(),
    )


@pytest.mark.parametrize(
    ("options", "faults"),
    [
        (ControllerOptions(), None),
        # the in-place step writes equation (1) out: its other weights and per-person form
        (ControllerOptions(weights="0.5,0.2,0.3", per_person=True), None),
        # failing agents: the steps where only some intersections are asked (the others'
        # status on the board is an older one, or ages out)
        (ControllerOptions(), plan_from_flags(["agent-exception:every=40"])),
    ],
    ids=["defaults", "weights-per-person", "failing-agents"],
)
@pytest.mark.sources  # switches the direct messages off on the class
def test_reading_the_status_in_place_is_the_bus_run(
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    options: ControllerOptions,
    faults: FaultPlan | None,
) -> None:
    direct = _run(tmp_path, "direct", options, faults)
    monkeypatch.setattr(QLearningController, "direct_messages", False)
    through_bus = _run(tmp_path, "bus", options, faults)
    stats, training, series, policy = direct
    assert stats["neighbour_steps"] > 0 and stats["decisions"] > 0  # messages were read
    if faults is not None:  # a failed agent's status aged out at its neighbours
        assert stats["stale_neighbour_steps"] > 0
    assert stats == through_bus[0]
    pd.testing.assert_frame_equal(training, through_bus[1])
    pd.testing.assert_frame_equal(series, through_bus[2])
    assert policy == through_bus[3]

"""Parallel training on real SUMO: two workers are deterministic, one worker is the
day-after-day training, and a killed parallel training resumes to the same tables."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from crosslight.control.base import Learner
from crosslight.control.options import ControllerOptions
from crosslight.control.registry import make_controller
from crosslight.experiment.runner import (
    RunSettings,
    StepProgress,
    _training_day,
    job_finished,
    train,
)
from crosslight.experiment.training_pool import SerialPool
from crosslight.model.build import build_network_model
from crosslight.scenarios.base import PedRate
from crosslight.scenarios.registry import get_source

pytestmark = pytest.mark.integration


def _settings(days: int, workers: int) -> RunSettings:
    return RunSettings(
        scenario="grid", controller="maql", ped_rate=PedRate.HIGH, seed=100,
        duration_s=120, train_days=days, role="train",
        options=ControllerOptions(train_workers=workers),
    )  # fmt: skip


def _arrays(path: Path) -> dict[str, object]:
    """A policy file's contents (the zip's own time stamps aside)."""
    with np.load(path, allow_pickle=False) as archive:
        return {name: archive[name].tolist() for name in archive.files}


@pytest.fixture(scope="module")
def two_workers(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """An uninterrupted training of 4 days in 2 workers (2 rounds)."""
    return train(_settings(days=4, workers=2), tmp_path_factory.mktemp("two-workers"))


def test_two_workers_train_the_same_tables_twice(two_workers: Path, tmp_path: Path) -> None:
    settings = _settings(days=4, workers=2)
    first, second = two_workers, train(settings, tmp_path / "b")
    assert _arrays(first / "policy.npz") == _arrays(second / "policy.npz")
    assert _arrays(first / "policy_day3.npz") == _arrays(second / "policy_day3.npz")
    curve = pd.read_csv(first / "training.csv")
    assert list(curve["day"]) == [0, 1, 2, 3]
    assert curve.equals(pd.read_csv(second / "training.csv"))
    meta = json.loads((first / "train.json").read_text())
    assert meta["train_workers"] == 2 and meta["simulated_s"] == 480
    assert meta["sim_s_per_wall_s"] > 0 and meta["cpu_s"] > 0
    # the day after day training of the same days learns other tables
    alone = train(_settings(days=4, workers=1), tmp_path / "c")
    assert _arrays(alone / "policy_day3.npz") != _arrays(first / "policy_day3.npz")


def test_one_worker_is_the_day_after_day_training(tmp_path: Path) -> None:
    settings = _settings(days=3, workers=1)
    folder = train(settings, tmp_path / "a")
    # the loop as it was before parallel training: one controller, day after day
    source = get_source("grid")
    network = build_network_model(source.network())
    controller = make_controller("maql", settings.options)
    assert isinstance(controller, Learner)
    for day in range(3):
        _training_day(source, network, controller, settings, day, None)
        controller.save_policy(tmp_path / f"day{day}.npz")
        assert _arrays(folder / f"policy_day{day}.npz") == _arrays(tmp_path / f"day{day}.npz")
    # rounds of one day through a pool: every day a fresh learner from the saved tables
    pooled = train(settings, tmp_path / "b", pool=SerialPool())
    for day in range(3):
        assert _arrays(pooled / f"policy_day{day}.npz") == _arrays(folder / f"policy_day{day}.npz")
    assert _arrays(pooled / "policy.npz") == _arrays(folder / "policy.npz")


def test_a_killed_parallel_training_resumes_to_the_same_tables(
    two_workers: Path, tmp_path: Path
) -> None:
    settings = _settings(days=4, workers=2)

    def killed_in_round_two(step: StepProgress) -> None:
        if step.day == 2:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        train(settings, tmp_path / "a", progress=killed_in_round_two)
    assert not job_finished(tmp_path / "a", settings)
    folder = train(settings, tmp_path / "a")
    assert json.loads((folder / "train.json").read_text())["resumed_at_day"] == 2
    assert _arrays(folder / "policy.npz") == _arrays(two_workers / "policy.npz")


def test_a_resumed_training_goes_on_with_the_days_exploration(tmp_path: Path) -> None:
    settings = _settings(days=2, workers=1)

    def killed_on_day_two(step: StepProgress) -> None:
        if step.day == 1:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        train(settings, tmp_path / "a", progress=killed_on_day_two)
    resumed = train(settings, tmp_path / "a")
    fresh = train(settings, tmp_path / "b")
    assert _arrays(resumed / "policy.npz") == _arrays(fresh / "policy.npz")


def test_run_trains_in_rounds_then_measures_with_the_merged_tables(tmp_path: Path) -> None:
    args = [
        sys.executable, "-m", "crosslight.cli", "run", "--scenario", "grid",
        "--controller", "maql", "--duration", "60", "--train-days", "2",
        "--train-workers", "2", "--out", str(tmp_path),
    ]  # fmt: skip
    done = subprocess.run(args, capture_output=True, text=True, timeout=600, check=False)
    assert done.returncode == 0, done.stderr
    (folder,) = (tmp_path / "runs").iterdir()
    assert "_t2w2_" in folder.name
    curve = pd.read_csv(folder / "training.csv")
    assert list(curve["day"]) == [0, 1, 2]  # two training days, then the measured day
    assert not (folder / ".trained.npz").exists()
    info = json.loads((folder / "run.json").read_text())
    assert info["identity"]["options"]["train_workers"] == 2


def test_a_bad_worker_count_is_one_error_line(tmp_path: Path) -> None:
    args = [sys.executable, "-m", "crosslight.cli", "run", "--controller", "maql",
            "--train-days", "1", "--train-workers", "0", "--out", str(tmp_path)]  # fmt: skip
    done = subprocess.run(args, capture_output=True, text=True, timeout=120, check=False)
    assert done.returncode == 2
    assert done.stderr.strip().splitlines() == [
        "error: --train-workers: must be 1 to 64 processes, not 0"
    ]


def test_compare_trains_with_two_workers_and_states_the_throughput(tmp_path: Path) -> None:
    args = [
        sys.executable, "-m", "crosslight.cli", "compare", "--scenario", "grid",
        "--controllers", "maql", "--ped-rates", "high", "--seeds", "1", "--duration", "60",
        "--train-days", "2", "--train-runs", "1", "--train-workers", "2", "--jobs", "1",
        "--out", str(tmp_path),
    ]  # fmt: skip
    done = subprocess.run(args, capture_output=True, text=True, timeout=900, check=False)
    assert done.returncode == 0, done.stderr
    assert "1 training run: 120 simulated s (" in done.stderr
    assert "simulated s per wall s, 2 training workers each)" in done.stderr
    (training,) = (tmp_path / "training").iterdir()
    assert "_t2w2_" in training.name
    report = (tmp_path / "report.md").read_text()
    assert "2 training workers each" in report

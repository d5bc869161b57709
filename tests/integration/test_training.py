"""The learners' protocol on real SUMO: checkpointed training that resumes, and a compare
that trains once and evaluates the frozen policy on every seed."""

from __future__ import annotations

import json
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import pandas as pd
import pytest

from crosslight.control.options import ControllerOptions
from crosslight.experiment.runner import (
    RunSettings,
    StepProgress,
    job_finished,
    train,
    training_dir,
)
from crosslight.learn.policy import load_policy
from crosslight.scenarios.base import PedRate

pytestmark = pytest.mark.integration


def _settings(days: int = 2) -> RunSettings:
    return RunSettings(
        scenario="grid", controller="maql", ped_rate=PedRate.HIGH, seed=100,
        duration_s=120, train_days=days, role="train",
    )  # fmt: skip


def test_a_killed_training_resumes_from_its_last_checkpoint(tmp_path: Path) -> None:
    settings = _settings()

    def killed_on_day_two(step: StepProgress) -> None:
        if step.day == 1:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        train(settings, tmp_path / "a", progress=killed_on_day_two)
    folder = training_dir(tmp_path / "a", settings)
    assert not job_finished(tmp_path / "a", settings)
    saved = json.loads((folder / "progress.json").read_text())
    assert saved["days_done"] == 1 and (folder / "checkpoint.npz").is_file()

    train(settings, tmp_path / "a")
    assert job_finished(tmp_path / "a", settings)
    meta = json.loads((folder / "train.json").read_text())
    assert meta["resumed_at_day"] == 1 and meta["simulated_s"] == 240
    curve = pd.read_csv(folder / "training.csv")
    assert list(curve["day"]) == [0, 1]
    # the day before the kill is kept as it was, and equals an uninterrupted training's
    fresh = pd.read_csv(train(settings, tmp_path / "b") / "training.csv")
    assert fresh.iloc[0].to_dict() == curve.iloc[0].to_dict() == saved["rows"][0]


def test_the_frozen_policy_is_the_mean_of_the_last_days_tables(tmp_path: Path) -> None:
    folder = train(_settings(days=3), tmp_path)
    days = [load_policy(folder / f"policy_day{d}.npz") for d in range(3)]
    frozen = load_policy(folder / "policy.npz")
    assert frozen.extra["averaged_days"] == 3
    changed = 0
    for tls_id, agent in frozen.agents.items():
        for state in agent.table.states():
            q = agent.table.values(state)
            tried = [d.agents[tls_id].table for d in days if state in d.agents[tls_id].table]
            for a in range(len(q)):
                seen = [t.value(state, a) for t in tried if t.visit_count(state, a) > 0]
                if seen:
                    assert q[a] == pytest.approx(sum(seen) / len(seen))
                    changed += q[a] != pytest.approx(days[-1].agents[tls_id].table.value(state, a))
    assert changed > 0  # the average is not just the last day's table


def test_average_days_1_keeps_the_last_days_table(tmp_path: Path) -> None:
    settings = replace(_settings(days=2), options=ControllerOptions(average_days=1))
    folder = train(settings, tmp_path)
    frozen, last = load_policy(folder / "policy.npz"), load_policy(folder / "policy_day1.npz")
    assert "averaged_days" not in frozen.extra
    for tls_id, agent in frozen.agents.items():
        for state in agent.table.states():
            assert list(agent.table.values(state)) == list(last.agents[tls_id].table.values(state))


def test_compare_trains_once_and_evaluates_the_frozen_policy_on_every_seed(
    tmp_path: Path,
) -> None:
    args = [
        sys.executable, "-m", "crosslight.cli", "compare", "--scenario", "grid",
        "--controllers", "fixed-4,maql", "--ped-rates", "high", "--seeds", "2",
        "--duration", "120", "--train-days", "1", "--train-runs", "2", "--jobs", "2",
        "--out", str(tmp_path),
    ]  # fmt: skip
    first = subprocess.run(args, capture_output=True, text=True, timeout=600, check=False)
    assert first.returncode == 0, first.stderr
    trainings = sorted(p.name for p in (tmp_path / "training").iterdir())
    assert len(trainings) == 2 and all(t.startswith("train_grid_maql_high_s10") for t in trainings)
    summary = pd.read_csv(tmp_path / "summary.csv")
    maql = summary[summary["controller"] == "maql"]
    assert len(maql) == 2 * 2  # 2 seeds x 2 training runs
    assert sorted(summary[summary["controller"] == "fixed-4"]["seed"]) == [1, 2]
    for run_id in maql["run_id"]:
        info = json.loads((tmp_path / "runs" / run_id / "run.json").read_text())
        assert info["settings"]["options"]["greedy"] is True
        assert info["settings"]["trained_by"] in trainings
        assert info["train_days"] == 0
    report = (tmp_path / "report.md").read_text()
    assert "Training budget, maql: 2 training runs × 1 day = 240 simulated s" in report
    assert (
        "Training days before the measured day: none (the learners act on frozen policies "
        "trained in separate runs)" in report
    )
    again = subprocess.run(args, capture_output=True, text=True, timeout=600, check=False)
    assert again.returncode == 0, again.stderr
    assert "0 runs finished" in again.stderr and "8 already finished before" in again.stderr

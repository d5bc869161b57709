"""maql and marl on real SUMO: they run through the shield safely and learn across days."""

from __future__ import annotations

import json
from pathlib import Path

import pandas as pd
import pytest

from crosslight.control.options import ControllerOptions
from crosslight.experiment.metrics import read_pedestrian_hits, read_statistics
from crosslight.experiment.runner import RunSettings, run
from crosslight.scenarios.base import PedRate

pytestmark = pytest.mark.integration


@pytest.mark.parametrize("controller", ["maql", "marl"])
def test_learner_runs_safely_and_keeps_learning(controller: str, tmp_path: Path) -> None:
    settings = RunSettings(
        controller=controller, ped_rate=PedRate.HIGH, seed=2, duration_s=300, train_days=1,
        save_policy=tmp_path / "policy.npz",
    )  # fmt: skip
    run_dir = run(settings, tmp_path)
    meta = json.loads((run_dir / "run.json").read_text())
    shield = meta["shield"]
    assert shield["violations"] == 0, shield["violations_by_kind"]
    assert shield["latched"] == []
    for audit in shield["by_intersection"].values():
        assert audit["proposals"] > 0  # the learner was asked and answered
    stats = read_statistics(run_dir / "statistics.xml")
    # SUMO's collision count includes pedestrians walking through a car that stands on the
    # crosswalk after the crossing jam time (a model artefact, README "Known limitations");
    # a real conflict is a moving vehicle hitting a person
    assert read_pedestrian_hits(run_dir / "collisions.xml") == 0
    assert stats.collisions <= 2
    assert stats.emergency_stops == 0  # a skipped yellow shows up as emergency braking
    training = pd.read_csv(run_dir / "training.csv")
    assert list(training["day"]) == [0, 1]
    assert training["mean_reward"].lt(0).all()
    series = pd.read_parquet(run_dir / "timeseries.parquet")
    assert series["action"].between(0, 3).all()
    assert series.groupby("tls_id", observed=True)["action"].nunique().gt(1).all()
    assert (tmp_path / "policy.npz").stat().st_size > 0


def test_saved_policy_evaluates_greedily(tmp_path: Path) -> None:
    train = RunSettings(controller="maql", seed=4, duration_s=200, save_policy=tmp_path / "p.npz")
    run(train, tmp_path / "train")
    evaluate = RunSettings(
        controller="maql", seed=5, duration_s=200, load_policy=tmp_path / "p.npz",
        options=ControllerOptions(greedy=True),
    )  # fmt: skip
    run_dir = run(evaluate, tmp_path / "eval")
    assert json.loads((run_dir / "run.json").read_text())["shield"]["violations"] == 0


def test_frozen_evaluation_changes_no_q_value(tmp_path: Path) -> None:
    from crosslight.learn.policy import load_policy

    train = RunSettings(controller="maql", seed=6, duration_s=200, train_days=1,
                        save_policy=tmp_path / "p.npz")  # fmt: skip
    run(train, tmp_path / "train")
    frozen = RunSettings(
        controller="maql", seed=7, duration_s=200, load_policy=tmp_path / "p.npz",
        options=ControllerOptions(greedy=True),
    )  # fmt: skip
    run_dir = run(frozen, tmp_path / "eval")
    before, after = load_policy(tmp_path / "p.npz"), load_policy(run_dir / "policy.npz")
    assert set(before.agents) == set(after.agents)
    for tls_id, saved in before.agents.items():
        table = after.agents[tls_id].table
        assert len(table) == len(saved.table)
        for state in saved.table.states():
            assert list(table.values(state)) == list(saved.table.values(state))
            assert list(table.visits(state)) == list(saved.table.visits(state))
    stats = json.loads((run_dir / "run.json").read_text())["controller_stats"]
    assert stats["decisions"] > 0 and 0.0 <= stats["fallback_share"] <= 1.0
    assert stats["explored"] == 0  # frozen: no exploration

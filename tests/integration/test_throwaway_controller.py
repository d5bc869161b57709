"""A new controller is one module plus one registry entry: a throw-away learner, registered
here and nowhere else, runs through ``compare`` (spawned workers, training, frozen
evaluation), the summary, the figures and the report with no other edit."""

from __future__ import annotations

import json
from collections.abc import Mapping
from pathlib import Path

import pandas as pd
import pytest

import crosslight
from crosslight.control import registry
from crosslight.control.actions import ActionSet
from crosslight.control.base import Observation, Stage
from crosslight.control.options import ControllerOptions
from crosslight.control.registry import ControllerEntry, FigureStyle, register
from crosslight.model.topology import NetworkModel

pytestmark = pytest.mark.integration

NAME = "throwaway"
STYLE = FigureStyle("#123456", "8", "..")


class Throwaway:
    """Serves the next legal action every ``hold_s`` seconds; "learns" by counting its
    decisions, which it saves and loads as its policy."""

    name = NAME
    drives_signals = True

    def __init__(self, options: ControllerOptions) -> None:
        self.hold_s = 10.0 + options.decision_interval_s
        self.decisions = 0
        self.loaded = -1

    def reset(self, network: NetworkModel, action_sets: Mapping[str, ActionSet], seed: int) -> None:
        self.next_at: dict[str, float] = {}
        self.day_decisions = 0

    def decide(self, time: float, observations: Mapping[str, Observation]) -> Mapping[str, int]:
        out = {}
        for tls, obs in observations.items():
            signal = obs.signal
            if signal.stage is not Stage.GREEN or not signal.may_switch:
                continue
            if time < self.next_at.get(tls, 0.0):
                continue
            self.next_at[tls] = time + self.hold_s
            others = [a for a in signal.legal_next if a != signal.action] or [signal.action]
            out[tls] = others[0]
            self.day_decisions += 1
        return out

    def end_day(self) -> None:
        self.decisions += self.day_decisions

    def mean_reward(self) -> float:
        return -float(self.day_decisions)

    def save_policy(self, path: Path) -> None:
        path.write_text(json.dumps({"decisions": self.decisions}), encoding="utf-8")

    def load_policy(self, path: Path) -> None:
        self.loaded = int(json.loads(path.read_text(encoding="utf-8"))["decisions"])
        self.decisions = self.loaded


def make_throwaway(options: ControllerOptions) -> Throwaway:
    """The entry's factory: module-level, so compare's spawned workers import it by name."""
    return Throwaway(options)


@pytest.fixture
def registered(monkeypatch: pytest.MonkeyPatch) -> ControllerEntry:
    # this test's registration must not outlive it
    monkeypatch.setattr(registry, "_ENTRIES", dict(registry._ENTRIES))
    monkeypatch.setattr(registry, "_REGISTERED", {})
    entry = ControllerEntry(make_throwaway, learns=True, order=5, style=STYLE)
    register(NAME, entry)
    return entry


def test_a_registered_controller_runs_through_compare_figures_and_report(
    registered: ControllerEntry, tmp_path: Path
) -> None:
    from crosslight.report.figures import controller_colour, ordered_controllers

    out = tmp_path / "study"
    result = crosslight.compare(
        "grid", [NAME, "fixed-4"], ped_rates=["low"], seeds=1, duration_s=120, train_days=1,
        train_runs=1, jobs=2, out=out, preset="demo",
    )  # fmt: skip
    summary = pd.read_csv(out / "summary.csv")
    assert sorted(summary["controller"]) == ["fixed-4", NAME]
    mine = summary[summary["controller"] == NAME].iloc[0]
    assert mine["shield_violations"] == 0 and mine["veh_arrived"] > 0
    # learns: trained in a spawned worker, then evaluated frozen on the measured seed
    trainings = list((out / "training").iterdir())
    assert len(trainings) == 1 and (trainings[0] / "policy.npz").is_file()
    decisions = json.loads((trainings[0] / "policy.npz").read_text())["decisions"]
    assert decisions > 0
    run_id = str(mine["run_id"])
    assert run_id.startswith(f"grid_{NAME}_low_s1_d120_t0_")
    record = json.loads((out / "runs" / run_id / "run.json").read_text())
    assert record["identity"]["policy"] == trainings[0].name  # the frozen policy it evaluated
    # its entry places and colours it, in the report and every figure
    assert ordered_controllers({"fixed-4", NAME}) == [NAME, "fixed-4"]
    assert controller_colour(NAME) == STYLE.colour
    report = (out / "report.md").read_text(encoding="utf-8")
    assert NAME in report
    assert list((out / "figures").glob("*.png"))
    assert result.report_path is not None and result.report_path.is_file()

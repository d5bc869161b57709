"""Run identity by content: what changes a run id and what does not (no SUMO needed)."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import pytest

from crosslight.control.options import ControllerOptions
from crosslight.control.timing import TimingProfile
from crosslight.experiment import runner
from crosslight.experiment.runner import RunSettings
from crosslight.scenarios.base import PedRate
from crosslight.sim.simulation import Backend


def test_the_same_settings_give_the_same_id() -> None:
    one = RunSettings(controller="fixed-4", seed=3, duration_s=600)
    two = RunSettings(controller="fixed-4", seed=3, duration_s=600)
    assert one.run_id == two.run_id
    assert one.run_id.startswith("grid_fixed-4_high_s3_d600_t0_")


@pytest.mark.parametrize(
    "change",
    [
        {"time_to_teleport_s": 1},
        {"backend": Backend.TRACI},
        {"timing": TimingProfile.PROGRAM},
        {"demand_scale": 1.5},
        {"ped_rate": PedRate.LOW},
        {"seed": 4},
        {"controller": "max-pressure"},
    ],
)
def test_every_setting_that_changes_the_result_changes_the_id(change: dict[str, object]) -> None:
    base = RunSettings(controller="fixed-4", duration_s=600)
    assert replace(base, **change).run_id != base.run_id  # type: ignore[arg-type]


def test_learner_options_count_for_learners_only() -> None:
    learner = RunSettings(controller="maql", duration_s=600)
    assert replace(learner, options=ControllerOptions(epsilon=0.1)).run_id != learner.run_id
    baseline = RunSettings(controller="fixed-4", duration_s=600)
    assert replace(baseline, options=ControllerOptions(epsilon=0.1)).run_id == baseline.run_id


def test_a_version_change_gives_a_new_run(monkeypatch: pytest.MonkeyPatch) -> None:
    before = RunSettings(controller="fixed-4").run_id
    monkeypatch.setattr(runner, "__version__", "99.0")
    assert RunSettings(controller="fixed-4").run_id != before
    monkeypatch.undo()
    monkeypatch.setattr(runner, "sumo_version", lambda: "9.9.9")
    assert RunSettings(controller="fixed-4").run_id != before


def test_one_byte_of_the_network_or_the_policy_gives_a_new_run(tmp_path: Path) -> None:
    net = tmp_path / "deep" / "folder" / "my.net.xml"
    net.parent.mkdir(parents=True)
    net.write_bytes(b"<net>the network</net>")
    first = RunSettings(scenario=str(net), controller="fixed-4").run_id
    assert first.startswith("my_fixed-4_")  # the folder stays out: runs live under --out
    assert "/" not in first
    net.write_bytes(b"<net>the netwoRk</net>")
    second = RunSettings(scenario=str(net), controller="fixed-4").run_id
    assert second != first
    policy = tmp_path / "p.npz"
    policy.write_bytes(b"one")
    loaded = RunSettings(controller="maql", load_policy=policy).run_id
    policy.write_bytes(b"two")
    assert RunSettings(controller="maql", load_policy=policy).run_id != loaded


def test_duration_is_bounded_by_one_day() -> None:
    from crosslight.errors import ConfigError

    with pytest.raises(ConfigError, match="one day"):
        RunSettings(duration_s=runner.MAX_DURATION_S + 1)
    assert RunSettings(duration_s=runner.MAX_DURATION_S).duration_s == 86_400

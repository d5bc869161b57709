"""--train-workers: which runs it changes (their id) and which values it takes."""

from __future__ import annotations

from dataclasses import replace

import pytest

from crosslight.control.options import ControllerOptions, build_options
from crosslight.errors import ConfigError
from crosslight.experiment import runner
from crosslight.experiment.runner import RunSettings

TRAINING = RunSettings(controller="maql", duration_s=600, train_days=4, role="train")


def test_one_worker_keeps_the_run_id_and_identity_it_had_before_the_option() -> None:
    assert "train_workers" not in TRAINING.identity()["options"]
    assert TRAINING.run_id.startswith("train_grid_maql_high_s1_d600_t4_")
    explicit = replace(TRAINING, options=ControllerOptions(train_workers=1))
    assert explicit.run_id == TRAINING.run_id


def test_more_workers_make_another_training_run() -> None:
    two = replace(TRAINING, options=ControllerOptions(train_workers=2))
    assert two.identity()["options"]["train_workers"] == 2
    assert two.run_id != TRAINING.run_id and "_t4w2_" in two.run_id
    assert two.train_workers == 2


def test_workers_do_not_change_a_run_that_does_not_train() -> None:
    frozen = RunSettings(controller="maql", duration_s=600)
    two = replace(frozen, options=ControllerOptions(train_workers=2))
    assert two.run_id == frozen.run_id and two.train_workers == 1


@pytest.mark.parametrize("bad", [0, -1, 65])
def test_a_worker_count_out_of_range_is_one_error_naming_the_option(bad: int) -> None:
    with pytest.raises(ConfigError, match="--train-workers: must be 1 to 64"):
        build_options(train_workers=bad)


def test_rounds_save_their_tables_after_each_rounds_last_day() -> None:
    def days(n: int, workers: int) -> list[int]:
        options = ControllerOptions(train_workers=workers)
        return runner._snapshot_days(replace(TRAINING, train_days=n, options=options))

    assert days(4, 1) == [0, 1, 2, 3]
    assert days(4, 2) == [1, 3]
    assert days(5, 2) == [1, 3, 4]  # the last round is shorter
    assert days(3, 4) == [2]


def test_the_report_states_the_throughput_of_the_days_the_wall_time_measured() -> None:
    from crosslight.report.build import training_throughput

    resumed = {"simulated_s": 7200, "simulated_s_this_call": 3600, "wall_s": 90.0,
               "train_workers": 2}  # fmt: skip
    fresh = {"simulated_s": 7200, "simulated_s_this_call": 7200, "wall_s": 90.0,
             "train_workers": 2}  # fmt: skip
    text = training_throughput([resumed, fresh])
    assert text == " (60 simulated s per wall s, 2 training workers each)"
    # a train.json from before the throughput fields: all its days, one worker
    assert training_throughput([{"simulated_s": 600, "wall_s": 20.0}]) == (
        " (30 simulated s per wall s, 1 training worker each)"
    )
    assert training_throughput([{"simulated_s": 600, "wall_s": 0}]) == ""

"""``--ped-max-wait``: parsed once, carried by the run's settings into its shield, part of the
run id only when it is not the default (the ids of every run before it stay valid)."""

from __future__ import annotations

import pytest

from crosslight.control.timing import DEFAULT_PED_MAX_WAIT_S, ShieldConfig, parse_ped_max_wait
from crosslight.errors import ConfigError
from crosslight.experiment.plan import PlanRequest, make_plan
from crosslight.experiment.runner import RunSettings


@pytest.mark.parametrize(
    ("given", "expected"),
    [("120", 120.0), ("90.5", 90.5), (60, 60.0), ("none", None), (" Off ", None), (None, None)],
)
def test_values_are_parsed(given: str | float | None, expected: float | None) -> None:
    assert parse_ped_max_wait(given) == expected


@pytest.mark.parametrize("bad", ["2", "-1", "abc", "nan", "inf", ""])
def test_bad_values_are_refused_naming_the_option(bad: str) -> None:
    with pytest.raises(ConfigError, match="--ped-max-wait"):
        parse_ped_max_wait(bad)


def test_the_default_is_the_shields() -> None:
    assert ShieldConfig().max_ped_wait_s == DEFAULT_PED_MAX_WAIT_S
    assert RunSettings().ped_max_wait_s == DEFAULT_PED_MAX_WAIT_S


def test_only_another_bound_changes_the_run_id() -> None:
    default = RunSettings(scenario="grid", controller="max-pressure")
    assert "ped_max_wait_s" not in default.identity()
    same = RunSettings(scenario="grid", controller="max-pressure", ped_max_wait_s=120.0)
    assert same.run_id == default.run_id
    for other in (90.0, None):
        changed = RunSettings(scenario="grid", controller="max-pressure", ped_max_wait_s=other)
        assert changed.identity()["ped_max_wait_s"] == other
        assert changed.run_id != default.run_id
    assert default.describe()["ped_max_wait_s"] == DEFAULT_PED_MAX_WAIT_S


def test_settings_refuse_a_bound_below_min_green() -> None:
    with pytest.raises(ConfigError, match="--ped-max-wait"):
        RunSettings(ped_max_wait_s=3.0)


def test_a_compare_plan_gives_every_run_the_bound() -> None:
    request = PlanRequest(
        scenario="grid", controllers=["fixed-4", "maql"], ped_rates=["high"], seeds=1,
        duration_s=600, train_days=1, ped_max_wait="none",
    )  # fmt: skip
    plan = make_plan(request).plan
    assert plan.ped_max_wait_s is None
    runs = [*plan.trainings(), *plan.runs()]
    assert runs and all(r.ped_max_wait_s is None for r in runs)

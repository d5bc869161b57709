"""`crosslight compare` planning: presets, overrides, seeds, validation, resume detection."""

from __future__ import annotations

from pathlib import Path

import pytest

from crosslight.control.registry import controller_learns, controller_names
from crosslight.errors import ConfigError, CrosslightError, error_line
from crosslight.experiment.plan import (
    DEFAULT_CONTROLLERS,
    PRESETS,
    ComparePlan,
    PlanRequest,
    make_plan,
    parse_list,
)
from crosslight.experiment.summary import rebuild_summary
from crosslight.scenarios.base import PedRate

STATIC = ["sumo-static"]


def request(**kwargs: object) -> PlanRequest:
    return PlanRequest(scenario="grid", **kwargs)  # type: ignore[arg-type]


def test_paper_is_the_default_preset() -> None:
    plan = make_plan(request(controllers=STATIC)).plan
    paper = PRESETS["paper"]
    assert plan.duration_s == 5400 == paper.duration_s
    assert plan.seeds == tuple(range(1, paper.seeds + 1))
    assert len(plan.seeds) >= 3
    assert plan.train_days == paper.train_days > 0
    assert plan.ped_rates == (PedRate.HIGH, PedRate.MEDIUM, PedRate.LOW)
    assert plan.jobs >= 1


def test_demo_preset_is_smaller() -> None:
    demo = make_plan(request(controllers=STATIC, preset="demo")).plan
    paper = make_plan(request(controllers=STATIC, preset="paper")).plan
    assert demo.duration_s < paper.duration_s
    assert len(demo.seeds) <= len(paper.seeds)
    assert demo.train_days <= paper.train_days
    assert demo.ped_rates == paper.ped_rates  # all three rates, as the paper


def test_explicit_options_override_the_preset() -> None:
    plan = make_plan(
        request(controllers=STATIC, preset="demo", seeds=4, duration_s=120, train_days=0, jobs=3)
    ).plan
    assert plan.seeds == (1, 2, 3, 4)
    assert plan.duration_s == 120
    assert plan.train_days == 0
    assert plan.jobs == 3


def test_runs_expand_rates_seeds_controllers() -> None:
    plan = make_plan(
        request(controllers=STATIC, ped_rates=["low", "high"], seeds=3, duration_s=100)
    ).plan
    runs = plan.runs()
    assert len(runs) == 2 * 3
    assert len({r.run_id for r in runs}) == len(runs)
    assert [(r.ped_rate, r.seed) for r in runs] == [
        (rate, seed) for rate in (PedRate.LOW, PedRate.HIGH) for seed in (1, 2, 3)
    ]
    assert all(r.duration_s == 100 and r.scenario == "grid" for r in runs)


def test_training_days_only_for_learning_controllers() -> None:
    names = ["sumo-static", *[c for c in ("maql", "marl") if c in controller_names()]]
    plan = make_plan(
        request(controllers=names, seeds=1, ped_rates=["high"], train_days=3, evals="online")
    ).plan
    by_controller = {r.controller: r.train_days for r in plan.runs()}
    assert by_controller["sumo-static"] == 0
    assert not controller_learns("sumo-static")
    for learner in names[1:]:
        assert controller_learns(learner)
        assert by_controller[learner] == 3


def test_default_controllers_are_the_registered_ones_of_the_paper_list() -> None:
    available = [c for c in DEFAULT_CONTROLLERS if c in controller_names()]
    if not available:
        with pytest.raises(ConfigError, match="none of the default controllers"):
            make_plan(request())
        return
    resolved = make_plan(request())
    assert list(resolved.plan.controllers) == available
    assert set(resolved.unavailable) == set(DEFAULT_CONTROLLERS) - set(available)
    assert "sumo-static" not in resolved.plan.controllers


def test_duplicates_are_dropped_in_order() -> None:
    plan = make_plan(request(controllers=STATIC * 2, ped_rates=["low", "LOW", "high"])).plan
    assert plan.controllers == ("sumo-static",)
    assert plan.ped_rates == (PedRate.LOW, PedRate.HIGH)


@pytest.mark.parametrize(
    ("kwargs", "words"),
    [
        ({"controllers": ["magic"]}, ("magic", "sumo-static")),
        ({"controllers": STATIC, "ped_rates": ["lots"]}, ("lots", "high", "low")),
        ({"controllers": STATIC, "seeds": 0}, ("--seeds",)),
        ({"controllers": STATIC, "jobs": 0}, ("--jobs",)),
        ({"controllers": STATIC, "duration_s": -5}, ("--duration",)),
        ({"controllers": STATIC, "train_days": -1}, ("--train-days",)),
        ({"controllers": STATIC, "options": {"actions": 5}}, ("--actions", "4, 6, 8 or program")),
        ({"controllers": STATIC, "options": {"exploration": "random"}}, ("random", "eps", "ucb")),
        ({"controllers": STATIC, "options": {"epsilon": 1.5}}, ("--epsilon", "[0, 1]")),
        ({"controllers": STATIC, "options": {"decision_interval": 0}}, ("--decision-interval",)),
        ({"controllers": STATIC, "options": {"no_such": 1}}, ("no_such", "epsilon")),
        ({"controllers": STATIC, "preset": "huge"}, ("huge", "demo", "paper")),
        ({"controllers": []}, ("--controllers",)),
        ({"controllers": STATIC, "ped_rates": []}, ("--ped-rates",)),
    ],
)
def test_bad_requests_name_the_problem(kwargs: dict[str, object], words: tuple[str, ...]) -> None:
    with pytest.raises(ConfigError) as info:
        make_plan(request(**kwargs))
    message = str(info.value)
    assert "\n" not in message
    for word in words:
        assert word in message


def test_plan_validates_itself() -> None:
    with pytest.raises(ConfigError, match="jobs"):
        ComparePlan("grid", ("sumo-static",), (PedRate.HIGH,), (1,), 60, 0, jobs=0)
    with pytest.raises(ConfigError, match="seeds"):
        ComparePlan("grid", ("sumo-static",), (PedRate.HIGH,), (), 60, 0, jobs=1)


def test_exploration_and_actions_reach_the_runs() -> None:
    plan = make_plan(
        request(
            controllers=["sumo-static", "maql"],
            options={"actions": 8, "exploration": "UCB", "epsilon": 0.1},
        )
    ).plan
    assert {(r.options.actions, r.options.exploration) for r in plan.runs()} == {(8, "ucb")}


def test_parse_list() -> None:
    assert parse_list(" a, b,,c ,") == ["a", "b", "c"]
    assert parse_list("") == []


def test_error_line_is_one_line() -> None:
    assert error_line(ConfigError("bad\n  value")) == "bad value"
    assert error_line(ValueError("x")) == "ValueError: x"
    assert error_line(KeyboardInterrupt()) == "KeyboardInterrupt"


def test_rebuild_summary_needs_runs(tmp_path: Path) -> None:
    with pytest.raises(CrosslightError, match="not found"):
        rebuild_summary(tmp_path / "nowhere")
    with pytest.raises(CrosslightError, match="no finished runs"):
        rebuild_summary(tmp_path)


# --- the learners' protocol: train once, evaluate the frozen policy on every seed ----------


def test_frozen_protocol_trains_each_learner_k_times_and_evaluates_every_policy() -> None:
    plan = make_plan(
        request(controllers=["fixed-4", "maql"], seeds=2, ped_rates=["high", "low"],
                train_days=4, train_runs=3, out=Path("res"))
    ).plan  # fmt: skip
    trainings = plan.trainings()
    assert len(trainings) == 2 * 3  # per rate, one per training run
    assert {t.role for t in trainings} == {"train"} and {t.train_days for t in trainings} == {4}
    assert sorted({t.seed for t in trainings}) == [100, 101, 102]
    assert not {t.seed for t in trainings} & set(plan.seeds)  # never an evaluation seed
    runs = plan.runs()
    frozen = [r for r in runs if r.controller == "maql"]
    assert len(frozen) == 2 * 2 * 3  # rates x seeds x training runs
    assert all(r.options.greedy and r.train_days == 0 and r.trained_by for r in frozen)
    assert {r.trained_by for r in frozen} == {t.run_id for t in trainings}
    for r in frozen:
        assert r.load_policy == Path("res/training") / r.trained_by / "policy.npz"
    assert len({r.run_id for r in runs}) == len(runs)  # every evaluation its own run id
    baselines = [r for r in runs if r.controller == "fixed-4"]
    assert len(baselines) == 2 * 2 and {r.seed for r in baselines} == {1, 2}  # paired seeds
    work = plan.work()
    assert [s for s, _ in work[: len(trainings)]] == trainings
    assert all(needs == s.trained_by for s, needs in work[len(trainings) :])


def test_online_protocol_is_the_papers_and_both_are_labelled_apart() -> None:
    online = make_plan(
        request(controllers=["maql"], seeds=1, ped_rates=["high"], train_days=2, evals="online")
    ).plan
    assert online.trainings() == []
    [run] = online.runs()
    assert run.train_days == 2 and not run.options.greedy and run.shown_as == "maql"
    both = make_plan(
        request(controllers=["maql"], seeds=1, ped_rates=["high"], train_days=2,
                train_runs=1, evals="frozen,online")
    ).plan  # fmt: skip
    shown = sorted(r.shown_as for r in both.runs())
    assert shown == ["maql", "maql-online"]
    # nothing to freeze without training days: the learners learn online on the measured day
    untrained = make_plan(
        request(controllers=["maql"], seeds=1, ped_rates=["high"], train_days=0)
    ).plan
    assert untrained.trainings() == [] and [r.shown_as for r in untrained.runs()] == ["maql"]


def test_presets_set_the_training_runs_and_bad_protocol_options_are_refused() -> None:
    assert make_plan(request(controllers=STATIC)).plan.train_runs == PRESETS["paper"].train_runs
    assert make_plan(request(controllers=STATIC, preset="demo")).plan.train_runs == 1
    with pytest.raises(ConfigError, match="unknown --eval 'later'"):
        make_plan(request(controllers=STATIC, evals="later"))
    with pytest.raises(ConfigError, match="--train-runs must be 1 or more"):
        make_plan(request(controllers=STATIC, train_runs=0))

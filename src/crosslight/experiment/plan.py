"""The paper's experiment (section V) as a plan: every controller × pedestrian rate × seed.

A :class:`PlanRequest` is what the user asked for (options of ``compare``, an experiment
file); :func:`make_plan` validates it once, before any work, and applies the preset. A
:class:`ComparePlan` expands into independent
:class:`~crosslight.experiment.runner.RunSettings`: the frozen protocol's training runs, then
the measured runs (:meth:`ComparePlan.work`). Running them is the job of
:mod:`crosslight.experiment.scheduler`, summarising them that of
:mod:`crosslight.experiment.summary`.

Training days apply only to controllers that learn (their registry entry says so); the others
would just repeat the same day.
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from enum import StrEnum
from pathlib import Path
from typing import Any, Final

from crosslight.control.options import (
    DEFAULT_OPTIONS,
    ControllerOptions,
    build_options,
    learner_fields,
    option_specs,
)
from crosslight.control.registry import (
    controller_learns,
    controller_names,
    default_controllers,
    resolve_factory,
)
from crosslight.control.timing import (
    DEFAULT_PED_MAX_WAIT_S,
    TimingProfile,
    parse_ped_max_wait,
    parse_timing,
)
from crosslight.errors import ConfigError
from crosslight.experiment import store
from crosslight.experiment.checks import (
    check_random_demand,
    check_user_demand,
    ped_rates_for,
)
from crosslight.experiment.runner import MAX_DURATION_S, RunSettings, training_dir
from crosslight.scenarios.base import PedRate
from crosslight.scenarios.user_demand import UserDemand

DEFAULT_CONTROLLERS: Final[tuple[str, ...]] = default_controllers()  # registry entries' trait


@dataclass(frozen=True)
class Preset:
    """Defaults of a named experiment size; any explicit option overrides them."""

    name: str
    duration_s: int
    seeds: int
    train_days: int
    description: str
    train_runs: int = 3


PRESETS: Final[dict[str, Preset]] = {
    # Section V: 5,400 s measured days; seeds and training days are our choice (the paper
    # gives neither), enough for 95 % intervals and for the Q-tables to settle.
    "paper": Preset(
        "paper", 5400, 3, 5, "the paper's 5,400 s days, 3 seeds, 5 training days, 3 training runs"
    ),
    # Sized so the whole grid experiment finishes in about 10 minutes on 2 cores.
    "demo": Preset(
        "demo", 1800, 2, 2, "1,800 s days, 2 seeds, 2 training days, 1 training run (minutes)", 1
    ),
}
DEFAULT_PRESET: Final = "paper"


TRAIN_SEED_BASE: Final = 100  # training run k trains on seeds 100 + k (never evaluated on)


class EvalMode(StrEnum):
    """How learners are measured: a frozen policy (default) or learning online (the paper)."""

    FROZEN = "frozen"
    ONLINE = "online"


@dataclass(frozen=True)
class ComparePlan:
    """Which runs an experiment consists of, and how many to run at once."""

    scenario: str
    controllers: tuple[str, ...]
    ped_rates: tuple[PedRate, ...]
    seeds: tuple[int, ...]
    duration_s: int
    train_days: int
    jobs: int
    options: ControllerOptions = field(default_factory=ControllerOptions)
    timing: TimingProfile = TimingProfile.MUTCD
    ped_max_wait_s: float | None = DEFAULT_PED_MAX_WAIT_S
    out: Path = Path("results")
    # The learners' protocol: "frozen" trains each learner train_runs times on training
    # seeds, then evaluates each frozen policy (no learning, no exploration) on every seed;
    # "online" is the paper's: train_days days, then the measured day still learning.
    evals: tuple[EvalMode, ...] = (EvalMode.FROZEN,)
    train_runs: int = 3
    user_demand: UserDemand | None = None  # --routes / --counts

    def __post_init__(self) -> None:
        if not self.controllers:
            raise ConfigError("no controllers to compare")
        if not self.ped_rates:
            raise ConfigError("no pedestrian rates to compare")
        if not self.seeds:
            raise ConfigError("--seeds must be 1 or more")
        if self.jobs < 1:
            raise ConfigError(f"--jobs must be 1 or more, not {self.jobs}")
        if not 0 < self.duration_s <= MAX_DURATION_S:
            raise ConfigError(
                f"--duration must be 1 to {MAX_DURATION_S} seconds (one day: the demand "
                f"profiles cover one day), not {self.duration_s}"
            )
        if self.train_days < 0:
            raise ConfigError(f"--train-days must be 0 or more, not {self.train_days}")
        if self.train_runs < 1:
            raise ConfigError(f"--train-runs must be 1 or more, not {self.train_runs}")
        if not self.evals:
            raise ConfigError("--eval is empty: use frozen, online or both")

    def check_random_demand(self) -> None:
        """:func:`~crosslight.experiment.checks.check_random_demand` for the first run."""
        check_random_demand(
            self.scenario, self.ped_rates[0], self.seeds[0], self.duration_s, self.user_demand
        )

    def _learners(self) -> set[str]:
        return {c for c in self.controllers if controller_learns(c)}

    def _frozen(self) -> bool:
        """Frozen evaluation needs something to freeze: with no training days the learners
        learn online on the measured day."""
        return EvalMode.FROZEN in self.evals and self.train_days > 0

    def _settings(self, controller: str, rate: PedRate, seed: int, **kw: Any) -> RunSettings:
        return RunSettings(
            scenario=self.scenario,
            controller=controller,
            ped_rate=rate,
            seed=seed,
            duration_s=self.duration_s,
            options=kw.pop("options", self.options),
            timing=self.timing,
            ped_max_wait_s=self.ped_max_wait_s,
            user_demand=self.user_demand,
            **kw,
        )

    def trainings(self) -> list[RunSettings]:
        """The training runs of the frozen protocol: per rate, learner and training run k, on
        training seeds ``TRAIN_SEED_BASE + k`` (never an evaluation seed)."""
        if not self._frozen():
            return []
        learners = self._learners()
        return [
            self._settings(
                controller, rate, TRAIN_SEED_BASE + k, role="train", train_days=self.train_days
            )
            for rate in self.ped_rates
            for controller in self.controllers
            if controller in learners
            for k in range(self.train_runs)
        ]

    def runs(self) -> list[RunSettings]:
        """Every measured run, rate-major then seed then controller (the summary's order);
        a frozen learner has one run per training run and seed."""
        learners = self._learners()
        frozen, online = self._frozen(), EvalMode.ONLINE in self.evals or not self._frozen()
        label_online = frozen and online  # both protocols in one study: tell them apart
        trained = {(t.ped_rate, t.controller, t.seed): t for t in self.trainings()}
        runs: list[RunSettings] = []
        for rate in self.ped_rates:
            for seed in self.seeds:
                for controller in self.controllers:
                    if controller not in learners:
                        runs.append(self._settings(controller, rate, seed))
                        continue
                    if frozen:
                        for k in range(self.train_runs):
                            training = trained[(rate, controller, TRAIN_SEED_BASE + k)]
                            runs.append(
                                self._settings(
                                    controller, rate, seed,
                                    options=replace(self.options, greedy=True),
                                    load_policy=training_dir(self.out, training) / store.POLICY_NPZ,
                                    trained_by=training.run_id,
                                )
                            )  # fmt: skip
                    if online:
                        runs.append(
                            self._settings(
                                controller, rate, seed, train_days=self.train_days,
                                label=f"{controller}-online" if label_online else "",
                            )
                        )  # fmt: skip
        return runs

    def work(self) -> list[tuple[RunSettings, str]]:
        """Everything to run with what it waits for: trainings first (no dependency), then
        the measured runs (a frozen evaluation waits for its training run)."""
        return [(t, "") for t in self.trainings()] + [(r, r.trained_by) for r in self.runs()]


def parse_list(text: str) -> list[str]:
    """``"a, b,,c"`` → ``["a", "b", "c"]``."""
    return [item.strip() for item in text.split(",") if item.strip()]


@dataclass(frozen=True)
class PlanRequest:
    """What the user asked for; ``None`` means "the preset's (or the default) value"."""

    scenario: str
    controllers: Sequence[str] | None = None
    ped_rates: Sequence[str] | None = None
    seeds: int | None = None
    duration_s: int | None = None
    train_days: int | None = None
    jobs: int | None = None
    preset: str = DEFAULT_PRESET
    # the controllers' options by field or experiment-file key (control/options.py), e.g.
    # {"actions": "6", "exploration": "ucb"}; the rest keep their defaults
    options: Mapping[str, Any] = field(default_factory=dict)
    timing: str = "mutcd"
    ped_max_wait: str | float | None = DEFAULT_PED_MAX_WAIT_S  # seconds, or "none"
    out: Path = Path("results")
    evals: str = "frozen"
    train_runs: int | None = None
    routes: Sequence[str | Path] = ()  # the user's own vehicle route files
    counts: Path | None = None  # ... or edge counts for routeSampler


@dataclass(frozen=True)
class ResolvedPlan:
    plan: ComparePlan
    unavailable: tuple[str, ...]  # default controllers not registered, so left out


def make_plan(request: PlanRequest) -> ResolvedPlan:
    """Validate ``request`` once and apply the preset under the explicit options."""
    options = build_options(request.options)  # a bad option fails before any other work
    preset = PRESETS.get(request.preset)
    if preset is None:
        raise ConfigError(f"unknown preset {request.preset!r}: use one of {', '.join(PRESETS)}")
    from crosslight.scenarios.registry import get_source

    get_source(request.scenario)  # an unknown scenario fails here, before any output
    known = controller_names()
    unavailable: tuple[str, ...] = ()
    if request.controllers is None:
        controllers = tuple(c for c in DEFAULT_CONTROLLERS if c in known)
        unavailable = tuple(c for c in DEFAULT_CONTROLLERS if c not in known)
        if not controllers:
            raise ConfigError(
                f"none of the default controllers is available; registered: {', '.join(known)}"
            )
    else:
        controllers = tuple(dict.fromkeys(request.controllers))
        if not controllers:
            raise ConfigError("--controllers is empty")
        for name in controllers:
            resolve_factory(name)  # built-in, module:Name or entry point; else one error line
    user_demand = UserDemand.from_options(request.routes, request.counts)
    ped_rates = ped_rates_for(request.scenario, request.ped_rates, user_demand)
    seeds = preset.seeds if request.seeds is None else request.seeds
    if seeds < 1:
        raise ConfigError(f"--seeds must be 1 or more, not {seeds}")
    timing = parse_timing(request.timing)
    ped_max_wait_s = parse_ped_max_wait(request.ped_max_wait)
    evals = []
    for name in parse_list(request.evals):
        try:
            evals.append(EvalMode(name.lower()))
        except ValueError:
            raise ConfigError(
                f"unknown --eval {name!r}: use frozen, online or frozen,online"
            ) from None
    if not any(controller_learns(c) for c in controllers):
        learner = set(learner_fields())
        given = ["--train-days"] if (request.train_days or 0) > 0 else []
        given += [  # learner options set away from their defaults
            s.flag
            for s in option_specs()
            if s.field in learner and getattr(options, s.field) != getattr(DEFAULT_OPTIONS, s.field)
        ]
        if given:
            raise ConfigError(
                f"{', '.join(given)} applies only to learning controllers (maql, marl) and none "
                f"of {', '.join(controllers)} learns: leave {' and '.join(given)} out"
            )
    plan = ComparePlan(
        scenario=request.scenario,
        controllers=controllers,
        ped_rates=ped_rates,
        seeds=tuple(range(1, seeds + 1)),
        duration_s=preset.duration_s if request.duration_s is None else request.duration_s,
        train_days=preset.train_days if request.train_days is None else request.train_days,
        jobs=default_jobs() if request.jobs is None else request.jobs,
        options=options,
        timing=timing,
        ped_max_wait_s=ped_max_wait_s,
        out=request.out,
        evals=tuple(dict.fromkeys(evals)),
        train_runs=preset.train_runs if request.train_runs is None else request.train_runs,
        user_demand=user_demand,
    )
    check_user_demand(plan.scenario, plan.user_demand)  # before any run: not once per run
    return ResolvedPlan(plan, unavailable)


def default_jobs() -> int:
    """The number of cores this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not on Linux
        return max(1, os.cpu_count() or 1)

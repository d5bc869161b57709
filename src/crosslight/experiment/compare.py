"""The paper's experiment (section V): every controller × pedestrian rate × seed on one scenario.

A :class:`ComparePlan` expands into independent :class:`~crosslight.experiment.runner.RunSettings`.
:func:`execute` runs them, ``jobs`` at a time, each in its own freshly *spawned* process:
libsumo holds one simulation per process, and a fresh process per run means a SUMO crash
(even a segfault) fails only its own run. We manage the processes ourselves rather than through
``concurrent.futures.ProcessPoolExecutor`` because the pool can neither terminate a running
task on Ctrl-C without private attributes nor survive a worker that dies (it marks every
pending future ``BrokenProcessPool``).

Resuming is safe because the runner renames a run folder into place only once it is complete:
a run whose ``runs/<run_id>/run.json`` says ``status: done`` is finished and is not run again.
Training days apply only to controllers that learn (their registry entry says so); the others
would just repeat the same day.
"""

from __future__ import annotations

import json
import multiprocessing
import os
import queue
import signal
import traceback
from collections import deque
from collections.abc import Iterable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field, replace
from enum import StrEnum
from multiprocessing.process import BaseProcess
from pathlib import Path
from typing import Any, Final, Protocol

from crosslight.control.options import ControllerOptions, build_options
from crosslight.control.registry import (
    ControllerEntry,
    controller_learns,
    controller_names,
    default_controllers,
    registered_entries,
    resolve_factory,
    restore_registered,
)
from crosslight.control.shield import TimingProfile, parse_timing
from crosslight.errors import ConfigError, CrosslightError
from crosslight.experiment.metrics import RUN_JSON, RunMetrics, compute_run_metrics
from crosslight.experiment.runner import (
    RunSettings,
    StepProgress,
    training_dir,
    training_finished,
)
from crosslight.scenarios.base import PedRate
from crosslight.scenarios.user_demand import UserDemand

SUMMARY_CSV: Final = "summary.csv"
RUNS_DIR: Final = "runs"
FAILED_DIR: Final = "failed"  # one traceback file per failed run, for debugging

DEFAULT_CONTROLLERS: Final[tuple[str, ...]] = default_controllers()  # registry entries' trait
DEFAULT_PED_RATES: Final[tuple[PedRate, ...]] = (PedRate.HIGH, PedRate.MEDIUM, PedRate.LOW)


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
        if self.duration_s <= 0:
            raise ConfigError(
                f"--duration must be a positive number of seconds, not {self.duration_s}"
            )
        if self.train_days < 0:
            raise ConfigError(f"--train-days must be 0 or more, not {self.train_days}")
        if self.train_runs < 1:
            raise ConfigError(f"--train-runs must be 1 or more, not {self.train_runs}")
        if not self.evals:
            raise ConfigError("--eval is empty: use frozen, online or both")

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
                                    load_policy=training_dir(self.out, training) / "policy.npz",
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
    if request.ped_rates is None:
        ped_rates = DEFAULT_PED_RATES
    else:
        ped_rates = tuple(dict.fromkeys(PedRate.parse(r) for r in request.ped_rates))
        if not ped_rates:
            raise ConfigError("--ped-rates is empty")
    seeds = preset.seeds if request.seeds is None else request.seeds
    if seeds < 1:
        raise ConfigError(f"--seeds must be 1 or more, not {seeds}")
    timing = parse_timing(request.timing)
    evals = []
    for name in parse_list(request.evals):
        try:
            evals.append(EvalMode(name.lower()))
        except ValueError:
            raise ConfigError(
                f"unknown --eval {name!r}: use frozen, online or frozen,online"
            ) from None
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
        out=request.out,
        evals=tuple(dict.fromkeys(evals)),
        train_runs=preset.train_runs if request.train_runs is None else request.train_runs,
        user_demand=UserDemand.from_options(request.routes, request.counts),
    )
    return ResolvedPlan(plan, unavailable)


def default_jobs() -> int:
    """The number of cores this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not on Linux
        return max(1, os.cpu_count() or 1)


# --- resume ---------------------------------------------------------------------------------


def run_dir(out: Path, settings: RunSettings) -> Path:
    return out / RUNS_DIR / settings.run_id


def job_finished(out: Path, settings: RunSettings) -> bool:
    """A training run or a measured run already done (resume skips it)."""
    if settings.role == "train":
        return training_finished(training_dir(out, settings))
    return is_finished(run_dir(out, settings))


def is_finished(folder: Path) -> bool:
    """A run folder the runner completed: its ``run.json`` exists and says ``done``."""
    try:
        meta = json.loads((folder / RUN_JSON).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return False
    return isinstance(meta, dict) and meta.get("status") == "done"


# --- execution ------------------------------------------------------------------------------


@dataclass(frozen=True)
class RunFailure:
    run_id: str
    error: str  # one line


class CompareObserver(Protocol):
    """What :func:`execute` tells a display (all calls come from the parent process)."""

    def resumed(self, runs: Sequence[RunSettings]) -> None: ...
    def started(self, settings: RunSettings) -> None: ...
    def progressed(self, settings: RunSettings, progress: StepProgress) -> None: ...
    def finished(self, settings: RunSettings) -> None: ...
    def failed(self, settings: RunSettings, failure: RunFailure) -> None: ...


class SilentObserver:
    def resumed(self, runs: Sequence[RunSettings]) -> None:
        del runs

    def started(self, settings: RunSettings) -> None:
        del settings

    def progressed(self, settings: RunSettings, progress: StepProgress) -> None:
        del settings, progress

    def finished(self, settings: RunSettings) -> None:
        del settings

    def failed(self, settings: RunSettings, failure: RunFailure) -> None:
        del settings, failure


@dataclass
class CompareOutcome:
    """What happened to the plan's runs."""

    plan: ComparePlan
    resumed: list[RunSettings] = field(default_factory=list)  # finished before, not rerun
    ran: list[RunSettings] = field(default_factory=list)  # finished now
    failed: list[RunFailure] = field(default_factory=list)
    cancelled: list[RunSettings] = field(default_factory=list)  # never finished (Ctrl-C)
    interrupted: bool = False

    def finished_runs(self) -> list[RunSettings]:
        """Finished runs (resumed or run now), in plan order."""
        done = {s.run_id for s in (*self.resumed, *self.ran)}
        return [s for s in self.plan.runs() if s.run_id in done]

    @property
    def exit_code(self) -> int:
        if self.interrupted:
            return 130
        return 1 if self.failed else 0


def _child_main(
    settings: RunSettings, out: Path, events: Any, registered: dict[str, ControllerEntry]
) -> None:
    """Body of one run's process: run it, stream progress, report how it ended.

    ``registered``: the parent's :func:`~crosslight.control.registry.register` calls, made
    again here (a spawned process starts with the built-in registry only).

    Messages on ``events`` are ``(kind, run_id, payload)`` with kind ``step`` (payload a
    :class:`StepProgress`), ``failed`` (an error line) or ``done``. Whether a run finished is
    decided from its folder on disk, not from these messages.
    """
    # Ctrl-C belongs to the parent, which terminates us (see _sigint_ignored).
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    from crosslight.experiment.runner import run

    restore_registered(registered)

    run_id = settings.run_id

    def progress(step: StepProgress) -> None:
        events.put(("step", run_id, step))

    try:
        run(settings, out, progress=progress)
    except BaseException as exc:
        log = out / FAILED_DIR / f"{run_id}.txt"
        try:
            log.parent.mkdir(parents=True, exist_ok=True)
            log.write_text(traceback.format_exc(), encoding="utf-8")
        except OSError:
            pass
        events.put(("failed", run_id, error_line(exc)))
        raise SystemExit(1) from None
    events.put(("done", run_id, None))


def error_line(exc: BaseException) -> str:
    """One line naming what went wrong."""
    text = " ".join(str(exc).split())
    if isinstance(exc, CrosslightError):
        return text or type(exc).__name__
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__


def execute(plan: ComparePlan, observer: CompareObserver | None = None) -> CompareOutcome:
    """Run every unfinished run of ``plan``; Ctrl-C stops cleanly (``outcome.interrupted``).

    Children are started with ``spawn``, so a script calling this must guard its entry
    point with ``if __name__ == "__main__":`` (the ``crosslight`` command does).
    """
    from crosslight.model.build import build_network_model
    from crosslight.scenarios.registry import get_source

    watch = observer or SilentObserver()
    outcome = CompareOutcome(plan)
    work = plan.work()
    # Fails once here on an unusable network (e.g. no traffic lights) rather than in every
    # child, and builds a generated network once instead of in several children at a time.
    build_network_model(get_source(plan.scenario).network())

    todo: list[tuple[RunSettings, str]] = []
    for settings, needs in work:
        if job_finished(plan.out, settings):
            outcome.resumed.append(settings)
        else:
            todo.append((settings, needs))
    if outcome.resumed:
        watch.resumed(outcome.resumed)
    if not todo:
        return outcome
    # Longest first (training days dominate): fewer cores idle at the end; a run waiting
    # for its training run starts once that has finished.
    todo.sort(key=lambda job: -job[0].days_simulated)
    (plan.out / RUNS_DIR).mkdir(parents=True, exist_ok=True)

    context = multiprocessing.get_context("spawn")
    with _sigint_ignored():
        manager = context.Manager()
    with manager:
        events = manager.Queue()
        scheduler = _Scheduler(plan, todo, events, context, watch, outcome)
        try:
            scheduler.loop()
        except KeyboardInterrupt:
            outcome.interrupted = True
            scheduler.stop()
    return outcome


@contextmanager
def _sigint_ignored() -> Iterator[None]:
    """Start children with SIGINT ignored: a terminal's Ctrl-C reaches the whole process
    group, and a child still importing would die with a traceback; the disposition survives
    exec, so the child ignores it from its first instruction. The parent handles Ctrl-C by
    terminating the children itself."""
    try:
        previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    except ValueError:  # not the main thread: signals are not ours to change
        yield
        return
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)


class _Scheduler:
    def __init__(
        self,
        plan: ComparePlan,
        todo: Iterable[tuple[RunSettings, str]],
        events: Any,
        context: Any,
        observer: CompareObserver,
        outcome: CompareOutcome,
    ) -> None:
        self.plan = plan
        self.pending = deque(todo)
        self.events = events
        self.context = context
        self.observer = observer
        self.outcome = outcome
        self.running: dict[str, tuple[BaseProcess, RunSettings]] = {}
        self.errors: dict[str, str] = {}
        self.failed_ids: set[str] = set()

    def _next(self) -> RunSettings | None:
        """The first pending job whose training run (if any) has finished; a job whose
        training run failed fails too."""
        for job in list(self.pending):
            settings, needs = job
            if needs and needs in self.failed_ids:
                self.pending.remove(job)
                failure = RunFailure(settings.run_id, f"its training run {needs} failed")
                self.failed_ids.add(settings.run_id)
                self.outcome.failed.append(failure)
                self.observer.failed(settings, failure)
                continue
            if needs and (needs in self.running or any(p[0].run_id == needs for p in self.pending)):
                continue
            self.pending.remove(job)
            return settings
        return None

    def loop(self) -> None:
        while self.pending or self.running:
            while self.pending and len(self.running) < self.plan.jobs:
                job = self._next()
                if job is None:
                    break
                self._start(job)
            self._drain(timeout_s=0.2)
            for run_id, (process, _settings) in list(self.running.items()):
                if not process.is_alive():
                    process.join()
                    self._drain(timeout_s=0.0)  # its last message was sent before it exited
                    self._settle(run_id)

    def _start(self, settings: RunSettings) -> None:
        process = self.context.Process(
            target=_child_main,
            args=(settings, self.plan.out, self.events, registered_entries()),
            name=f"crosslight-run-{settings.run_id}",
            daemon=True,  # never outlives the parent
        )
        with _sigint_ignored():
            process.start()
        self.running[settings.run_id] = (process, settings)
        self.observer.started(settings)

    def _drain(self, timeout_s: float) -> None:
        block = timeout_s > 0
        while True:
            try:
                kind, run_id, payload = self.events.get(block, timeout_s if block else None)
            except queue.Empty:
                return
            block = False
            entry = self.running.get(run_id)
            if entry is None:
                continue
            if kind == "step":
                self.observer.progressed(entry[1], payload)
            elif kind == "failed":
                self.errors[run_id] = str(payload)

    def _settle(self, run_id: str) -> None:
        process, settings = self.running.pop(run_id)
        if process.exitcode == 0 and job_finished(self.plan.out, settings):
            self.outcome.ran.append(settings)
            self.observer.finished(settings)
            return
        error = self.errors.pop(run_id, None) or f"run process died (exit code {process.exitcode})"
        failure = RunFailure(run_id, error)
        self.failed_ids.add(run_id)
        self.outcome.failed.append(failure)
        self.observer.failed(settings, failure)

    def stop(self) -> None:
        """Ctrl-C: cancel what has not started, terminate what runs, keep what finished."""
        for process, _settings in self.running.values():
            process.terminate()
        for run_id, (process, settings) in list(self.running.items()):
            process.join(timeout=10)
            if process.is_alive():
                process.kill()
                process.join()
            # A run that completed just before the signal is kept like any other.
            if job_finished(self.plan.out, settings):
                self.outcome.ran.append(settings)
            else:
                self.outcome.cancelled.append(settings)
            del self.running[run_id]
        self.outcome.cancelled.extend(settings for settings, _needs in self.pending)
        self.pending.clear()


# --- results --------------------------------------------------------------------------------


@dataclass(frozen=True)
class Summary:
    rows: list[RunMetrics]
    failures: list[RunFailure]  # finished folders whose metrics could not be read
    path: Path | None  # None if there was nothing to write


def summarise(folders: Sequence[Path], summary_path: Path) -> Summary:
    """Metrics of every run folder into ``summary_path`` (not written if none is readable)."""
    from crosslight.experiment.summary import write_summary

    rows: list[RunMetrics] = []
    failures: list[RunFailure] = []
    for folder in folders:
        try:
            rows.append(compute_run_metrics(folder))
        except (CrosslightError, OSError, ValueError) as exc:
            failures.append(RunFailure(folder.name, f"metrics: {error_line(exc)}"))
    if not rows:
        return Summary(rows, failures, None)
    return Summary(rows, failures, write_summary(rows, summary_path))


def summarise_outcome(outcome: CompareOutcome) -> Summary:
    """``summary.csv`` of the plan's finished runs (only this plan's: no stale settings)."""
    out = outcome.plan.out
    folders = [run_dir(out, s) for s in outcome.finished_runs()]
    return summarise(folders, out / SUMMARY_CSV)


def stored_run_folders(results_dir: Path) -> list[Path]:
    """Every finished run folder under ``results_dir/runs``, sorted by name."""
    runs = results_dir / RUNS_DIR
    if not runs.is_dir():
        return []
    return sorted(p for p in runs.iterdir() if p.is_dir() and is_finished(p))


def rebuild_summary(results_dir: Path) -> Summary:
    """``summary.csv`` from every finished run stored in ``results_dir`` (for ``report``)."""
    if not results_dir.is_dir():
        raise CrosslightError(f"results folder {results_dir} not found")
    folders = stored_run_folders(results_dir)
    if not folders:
        raise CrosslightError(
            f"no finished runs in {results_dir / RUNS_DIR}: run `crosslight compare` first"
        )
    summary = summarise(folders, results_dir / SUMMARY_CSV)
    if summary.path is None:
        first = summary.failures[0]
        raise CrosslightError(f"no readable run in {results_dir}: {first.run_id}: {first.error}")
    return summary


def mixed_settings(rows: Sequence[RunMetrics], results_dir: Path) -> list[str]:
    """Settings that differ between runs of one group (they should not be averaged)."""
    seen: dict[str, set[str]] = {}
    for row in rows:
        try:
            meta = json.loads((results_dir / RUNS_DIR / row.run_id / RUN_JSON).read_text())
        except (OSError, ValueError):
            continue
        seen.setdefault("duration_s", set()).add(str(meta.get("duration_s")))
    return [f"{k}: {', '.join(sorted(v))}" for k, v in seen.items() if len(v) > 1]

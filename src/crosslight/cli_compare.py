"""``crosslight compare`` (the paper's experiment) and ``crosslight report DIR``.

Exit codes of ``compare``: 0 all runs finished, 1 some run failed (the others are still
summarised and reported), 2 bad input, 130 / 143 / 129 stopped by SIGINT (Ctrl-C) / SIGTERM /
SIGHUP (finished runs kept and summarised).
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path
from typing import Annotated, Any

import typer
from rich.console import Console
from rich.progress import (
    BarColumn,
    MofNCompleteColumn,
    Progress,
    TaskID,
    TextColumn,
    TimeElapsedColumn,
)
from rich.table import Table

from crosslight.cli_options import (
    PED_MAX_WAIT_DEFAULT,
    CountsOption,
    PedMaxWaitOption,
    RoutesOption,
    given_options,
    with_controller_options,
)
from crosslight.errors import ConfigError, CrosslightError, Stopped
from crosslight.experiment import store
from crosslight.experiment.backends import OpenBackend, open_backend
from crosslight.experiment.checks import check_cache_writable
from crosslight.experiment.metrics import RunMetrics
from crosslight.experiment.plan import (
    DEFAULT_CONTROLLERS,
    DEFAULT_PRESET,
    PRESETS,
    ComparePlan,
    PlanRequest,
    make_plan,
    parse_list,
)
from crosslight.experiment.runner import RunSettings, StepProgress, training_dir
from crosslight.experiment.scheduler import (
    CompareOutcome,
    LocalProcesses,
    Redo,
    execute,
)
from crosslight.experiment.summary import (
    RunFailure,
    Summary,
    mixed_settings,
    read_summary,
    rebuild_summary,
    summarise_runs,
)

console = Console()
err_console = Console(stderr=True)


def register(app: typer.Typer) -> None:
    """Add the ``compare`` and ``report`` commands to ``app``."""
    app.command("compare")(compare_command)
    app.command("report")(report_command)


_PRESET_HELP = "; ".join(f"{p.name}: {p.description}" for p in PRESETS.values())


@with_controller_options
def compare_command(
    ctx: typer.Context,
    scenario: Annotated[
        str | None, typer.Option(help="Scenario name (see `scenario list`), e.g. grid.")
    ] = None,
    controllers: Annotated[
        str | None,
        typer.Option(
            help="Comma-separated controllers. Default: those of "
            f"{','.join(DEFAULT_CONTROLLERS)} that are available."
        ),
    ] = None,
    ped_rates: Annotated[
        str | None,
        typer.Option(
            help="Comma-separated pedestrian rates (high, medium, low, none). "
            "Default: high,medium,low (none on vehicle-only maps; files: the persons of "
            "--routes files that hold some)."
        ),
    ] = None,
    seeds: Annotated[
        int | None, typer.Option(help="Number of seeds N: runs seeds 1..N. Default: preset's.")
    ] = None,
    duration: Annotated[
        int | None, typer.Option(help="Simulated seconds of each day. Default: preset's.")
    ] = None,
    train_days: Annotated[
        int | None,
        typer.Option(
            help="Training days before the measured day, for learning controllers "
            "(marl, maql). Default: preset's."
        ),
    ] = None,
    jobs: Annotated[
        int | None,
        typer.Option(
            help="Runs at once, one process each (with --backend ray and no --address: the "
            "local Ray's CPUs; with --address: at most this many tasks). Default: cores "
            "(with --address: the cluster's CPUs)."
        ),
    ] = None,
    backend: Annotated[
        str,
        typer.Option(
            help="Where the runs execute: processes (spawned on this machine) or ray (Ray "
            "tasks: a local Ray started for the call, or the cluster at --address; needs "
            "the ray extra)."
        ),
    ] = "processes",
    address: Annotated[
        str | None,
        typer.Option(
            help="With --backend ray: the Ray cluster to use (ray://HOST:10001, HOST:6379 or "
            "auto); --out must then be on a filesystem every node shares. Default: a local "
            "Ray for this call."
        ),
    ] = None,
    out: Annotated[
        Path, typer.Option(help="Results folder (resumable: finished runs are kept).")
    ] = Path("results"),
    preset: Annotated[
        str, typer.Option(help=f"Experiment size: {_PRESET_HELP}. Explicit options override it.")
    ] = DEFAULT_PRESET,
    timing: Annotated[
        str,
        typer.Option(help="Change intervals: mutcd (ITE/MUTCD) or program (the network's own)."),
    ] = "mutcd",
    ped_max_wait: PedMaxWaitOption = PED_MAX_WAIT_DEFAULT,
    evals: Annotated[
        str,
        typer.Option(
            "--eval",
            help="How learners are measured: frozen (train, then evaluate the frozen policy "
            "on every seed), online (the paper: still learning on the measured day), or "
            "frozen,online (both, the online rows labelled NAME-online).",
        ),
    ] = "frozen",
    train_runs: Annotated[
        int | None,
        typer.Option(
            help="Independent training runs per learner and rate (frozen). Default: preset's."
        ),
    ] = None,
    routes: RoutesOption = None,
    counts: CountsOption = None,
    config: Annotated[
        Path | None,
        typer.Option(help="Experiment file (TOML) with these options; given ones override it."),
    ] = None,
    controller_options: dict[str, Any] | None = None,
) -> None:
    """Run every controller at every pedestrian rate and seed; write summary.csv and the report."""
    request = PlanRequest(
        scenario=scenario or "",
        controllers=None if controllers is None else parse_list(controllers),
        ped_rates=None if ped_rates is None else parse_list(ped_rates),
        seeds=seeds,
        duration_s=duration,
        train_days=train_days,
        jobs=jobs,
        preset=preset,
        options=controller_options or {},
        timing=timing,
        ped_max_wait=ped_max_wait,
        evals=evals,
        train_runs=train_runs,
        out=out,
        routes=routes or (),
        counts=counts,
    )
    if config is not None:  # an experiment file (experiment/study_file.py)
        from crosslight.experiment.study_file import apply_study, read_study

        request = apply_study(request, read_study(config), given_options(ctx))
    if not request.scenario:
        raise ConfigError("--scenario is missing (give it, or scenario = ... in --config)")
    where = open_backend(backend, address, jobs)
    resolved = make_plan(request)
    plan = resolved.plan
    if resolved.unavailable:
        err_console.print(
            f"warning: skipping controllers not available yet: {', '.join(resolved.unavailable)}",
            markup=False, highlight=False, soft_wrap=True,
        )  # fmt: skip
    store.check_writable_folder(plan.out)
    check_cache_writable()
    plan.check_random_demand()
    with store.locked(plan.out):
        code = run_compare(plan, where)
    sys.exit(code)


def execute_with_progress(
    plan: ComparePlan,
    runs: Sequence[RunSettings],
    header: str,
    backend: OpenBackend | None = None,
) -> tuple[CompareOutcome, float] | int:
    """Print ``header``, execute ``plan`` under the progress display (on ``backend``, local
    processes by default): the outcome and its wall seconds, or the exit code of a stop
    while starting (nothing to keep then)."""
    err_console.print(header, markup=False, highlight=False, soft_wrap=True)
    started = time.perf_counter()
    display = RichDisplay(runs)
    try:
        with display:
            outcome = execute(plan, display, backend)
    except KeyboardInterrupt as exc:
        err_console.print("interrupted", markup=False)
        return exc.exit_code if isinstance(exc, Stopped) else 130
    return outcome, time.perf_counter() - started


def run_compare(plan: ComparePlan, backend: OpenBackend | None = None) -> int:
    """Execute ``plan`` (on ``backend``, local processes by default) with a progress display,
    summarise and report; return the exit code. The caller holds the results folder's
    lock."""
    runs = [settings for settings, _needs in plan.work()]
    total = len(runs)
    trainings = [s for s in runs if s.role == "train"]
    learners = sorted({s.controller for s in runs if s.train_days > 0})
    training = (
        f", {_n(plan.train_days, 'training day')} for {', '.join(learners)}" if learners else ""
    )
    if trainings:
        training += (
            f" ({_n(len(trainings), 'training run')}, each policy then evaluated frozen "
            "on every seed)"
        )
    where = (backend or LocalProcesses()).describe(plan, total)
    header = (
        f"{_n(total, 'run')}: {_n(len(plan.controllers), 'controller')} × "
        f"{_n(len(plan.ped_rates), 'pedestrian rate')} × {_n(len(plan.seeds), 'seed')} on "
        f"{plan.scenario}, {plan.duration_s} s{training}; {where} "
        f"→ {plan.out}"
    )
    executed = execute_with_progress(plan, runs, header, backend)
    if isinstance(executed, int):
        return executed
    outcome, elapsed = executed
    err_console.print(
        f"{_n(len(outcome.ran), 'run')} finished in {elapsed:.0f} s, "
        f"{len(outcome.resumed)} already finished before, {len(outcome.failed)} failed"
        + (f", {len(outcome.cancelled)} cancelled (interrupted)" if outcome.interrupted else ""),
        markup=False, highlight=False, soft_wrap=True,
    )  # fmt: skip
    _print_training_throughput(plan.out, outcome.ran)
    if outcome.failed:
        err_console.print(
            f"{_n(len(outcome.failed), 'run')} failed (listed above); tracebacks in "
            f"{plan.out}/failed/",
            markup=False, highlight=False, soft_wrap=True,
        )  # fmt: skip

    summary = summarise_runs(plan.out, [s.run_id for s in outcome.finished_runs()])
    for failure in summary.failures:
        _print_failure(failure)
    code = outcome.exit_code
    if summary.failures and code == 0:
        code = 1
    if summary.path is None:
        err_console.print("no finished runs: nothing to summarise", markup=False)
        return code
    console.print(f"summary: {summary.path} ({_n(len(summary.rows), 'run')})", markup=False)
    others = _runs_outside(plan.out, {s.run_id for s in outcome.finished_runs()})
    if others:
        console.print(
            f"note: {_n(others, 'other finished run')} in {store.runs_dir(plan.out)} "
            "(earlier studies in this folder) are not in this summary: give their options "
            "again to include them",
            markup=False, highlight=False, soft_wrap=True,
        )  # fmt: skip
    if not outcome.interrupted:
        _build_report(plan.out, plan.jobs)
    else:
        console.print(f"report not rebuilt (interrupted): run `crosslight report {plan.out}`",
                      markup=False, highlight=False)  # fmt: skip
    _print_waiting_table(summary.rows)
    return code


def _runs_outside(out: Path, study: set[str]) -> int:
    """How many run folders under ``out`` this study does not name (finished or not: a run
    folder appears only when its run is complete)."""
    folder = store.runs_dir(out)
    if not folder.is_dir():
        return 0
    return sum(1 for p in folder.iterdir() if p.is_dir() and p.name not in study)


def _print_training_throughput(out: Path, ran: Sequence[RunSettings]) -> None:
    """One line on the training runs finished now: their simulated seconds per wall second
    (each run's own: several ran at once)."""
    from crosslight.report.build import training_throughput

    metas = []
    for settings in ran:
        if settings.role != "train":
            continue
        try:
            record = store.read_training_record(training_dir(out, settings))
        except CrosslightError:
            continue
        metas.append(record.model_dump(mode="json"))
    if metas:
        simulated = sum(float(m.get("simulated_s_this_call", 0)) for m in metas)
        err_console.print(
            f"{_n(len(metas), 'training run')}: {simulated:,.0f} simulated s"
            f"{training_throughput(metas)}",
            markup=False, highlight=False, soft_wrap=True,
        )  # fmt: skip


def report_command(
    results: Annotated[
        Path, typer.Argument(help="Results folder written by `crosslight compare`.")
    ],
    jobs: Annotated[
        int | None,
        typer.Option(help="Figures drawn at once, one process each. Default: cores."),
    ] = None,
) -> None:
    """Rebuild report.md, report.html and the figures from stored results.

    summary.csv is recomputed from the run folders if it is missing.
    """
    from crosslight.experiment.plan import default_jobs

    if jobs is not None and jobs < 1:
        raise ConfigError(f"--jobs must be 1 or more, not {jobs}")
    if not results.is_dir():
        raise CrosslightError(f"results folder {results} not found: check the path")
    store.check_writable_folder(results, "results folder")
    with store.locked(results):
        summary_path = results / store.SUMMARY_CSV
        if not summary_path.is_file():
            summary: Summary = rebuild_summary(results)
            for failure in summary.failures:
                _print_failure(failure)
            for line in mixed_settings(summary.rows, results):
                err_console.print(f"warning: runs with different settings are averaged ({line})",
                                  markup=False, highlight=False)  # fmt: skip
            console.print(f"summary: {summary.path} ({_n(len(summary.rows), 'run')}, recomputed)",
                          markup=False)  # fmt: skip
        _check_summary_runs(results, summary_path)
        _build_report(results, default_jobs() if jobs is None else jobs)


def _check_summary_runs(results: Path, summary_path: Path) -> None:
    """Every run folder summary.csv names must be intact: a report never silently drops a
    run, nor draws one from damaged files (a row without a folder reports the row only)."""
    frame = read_summary(summary_path)
    for run_id in frame["run_id"]:
        folder = store.run_folder(results, str(run_id))
        damage = store.check_run(folder, str(run_id)) if folder.is_dir() else ""
        if damage:
            raise CrosslightError(
                f"run {run_id} of {summary_path} cannot be read ({damage}): rerun the "
                f"compare that made {results} to redo it, or delete {summary_path} to "
                "report the intact runs only"
            )


def _build_report(results: Path, jobs: int) -> None:
    from crosslight.report.build import build_report

    md, html = build_report(results, jobs=jobs)
    console.print(
        f"report: {html} and {md} (figures in {results / 'figures'})", markup=False, soft_wrap=True
    )


def _print_failure(failure: RunFailure) -> None:
    err_console.print(
        f"failed: {failure.run_id}: {failure.error}",
        markup=False, highlight=False, soft_wrap=True,
    )  # fmt: skip


def _print_waiting_table(rows: Sequence[RunMetrics]) -> None:
    from crosslight.report.figures import LATCHED_MARK, ordered_controllers, ordered_ped_rates

    rates = ordered_ped_rates({r.ped_rate for r in rows})
    table = Table(title="mean waiting time per trip, s: vehicles / pedestrians (mean over seeds)")
    table.add_column("controller", no_wrap=True)
    for rate in rates:
        label = "pedestrians from files" if rate == "files" else f"{rate} ped. rate"
        table.add_column(label, justify="right", no_wrap=True)
    latched = False
    for controller in ordered_controllers({r.controller for r in rows}):
        cells = [controller]
        for rate in rates:
            mine = [r for r in rows if r.controller == controller and r.ped_rate == rate]
            veh = _mean(r.veh_wait_mean_s for r in mine)
            ped = _mean(r.ped_wait_mean_s for r in mine)
            mark = f" {LATCHED_MARK}" if any(r.monitor_latches for r in mine) else ""
            latched = latched or bool(mark)
            cells.append(f"{veh} / {ped}{mark}")
        table.add_row(*cells)
    console.print(table)
    if latched:
        console.print(
            f"{LATCHED_MARK}: the signal monitor latched intersections of these runs (a "
            "conflicting or yellow-skipping state); they flashed from then on: see the report's "
            "Signal monitor section",
            markup=False, soft_wrap=True,
        )  # fmt: skip


def _mean(values: Iterable[float]) -> str:
    numbers = [v for v in values if not math.isnan(v)]
    return f"{sum(numbers) / len(numbers):.1f}" if numbers else "-"


def run_work(settings: RunSettings) -> float:
    """Simulated seconds a run steps through (training days included): its share of the work."""
    return float(settings.days_simulated * settings.duration_s)


class Eta:
    """Time left of an experiment, from the simulated seconds done so far.

    Runs differ in length (learners train for days first), so the estimate counts simulated
    seconds, not runs: finished runs count whole, running runs by their progress. Resumed
    runs count as neither done nor to do. ``clock`` is injectable for tests.
    """

    def __init__(self, clock: Callable[[], float] = time.monotonic) -> None:
        self.clock = clock
        self.started = clock()
        self.total = 0.0
        self.done = 0.0
        self.running: dict[str, float] = {}

    def add(self, work: float) -> None:
        self.total += work

    def progress(self, run_id: str, work_done: float) -> None:
        self.running[run_id] = work_done

    def finish(self, run_id: str, work: float) -> None:
        self.running.pop(run_id, None)
        self.done += work

    def elapsed_s(self) -> float:
        return self.clock() - self.started

    def remaining_s(self) -> float | None:
        """None until some work is done."""
        done = self.done + sum(self.running.values())
        if done <= 0:
            return None
        return max(0.0, self.elapsed_s() * (self.total - done) / done)


def duration_text(seconds: float | None) -> str:
    """``1h02m``, ``3m05s``, ``42s``; ``?`` when unknown."""
    if seconds is None:
        return "?"
    s = round(seconds)
    if s >= 3600:
        return f"{s // 3600}h{s % 3600 // 60:02d}m"
    if s >= 60:
        return f"{s // 60}m{s % 60:02d}s"
    return f"{s}s"


class RichDisplay:
    """One overall bar (runs done / total, elapsed, ETA) and one line per running run.

    Each finished or failed run is also printed as one line with k/N, elapsed time and ETA:
    on a terminal above the bars, and when stderr is not a terminal (a log file, CI), where
    rich draws no bars, these lines are the progress.
    """

    def __init__(
        self,
        runs: Sequence[RunSettings],
        console: Console | None = None,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.total = len(runs)
        shown_on = console or err_console
        self.progress = Progress(
            TextColumn("{task.description}"),
            BarColumn(),
            MofNCompleteColumn(),
            TextColumn("{task.fields[status]}"),
            TimeElapsedColumn(),
            console=shown_on,
            # a log file gets the per-run lines only, not the bars' last frame at the end
            transient=not shown_on.is_terminal,
        )
        self.overall = self.progress.add_task("runs", total=self.total, status="")
        self.tasks: dict[str, TaskID] = {}
        self.failures = 0
        self.count = 0
        self.eta = Eta(clock)
        for settings in runs:
            self.eta.add(run_work(settings))

    def __enter__(self) -> RichDisplay:
        self.progress.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.progress.stop()

    def resumed(self, runs: Sequence[RunSettings]) -> None:
        self.progress.console.print(
            f"skipped {_n(len(runs), 'finished run')} (resume)", markup=False, highlight=False
        )
        for settings in runs:
            self.eta.total -= run_work(settings)
        self.count += len(runs)
        self.progress.advance(self.overall, len(runs))

    def redone(self, redo: Sequence[Redo]) -> None:
        for item in redo:
            self.progress.console.print(
                f"redoing {item.run_id}: {item.reason}", markup=False, highlight=False,
                soft_wrap=True,
            )  # fmt: skip

    def started(self, settings: RunSettings) -> None:
        days = settings.days_simulated
        self.tasks[settings.run_id] = self.progress.add_task(
            f"  {_label(settings)}", total=days * settings.duration_s, status="starting"
        )

    def progressed(self, settings: RunSettings, step: StepProgress) -> None:
        task = self.tasks.get(settings.run_id)
        if task is None:
            return
        done = step.day * step.duration_s + step.sim_time_s
        self.eta.progress(settings.run_id, done)
        days = settings.days_simulated  # a training run has no measured day after its days
        day = f"day {step.day + 1}/{days} " if days > 1 else ""
        self.progress.update(
            task,
            completed=done,
            status=f"{day}t={step.sim_time_s:.0f}s veh={step.vehicles} queue={step.veh_queue} "
            f"ped={step.ped_waiting}",
        )
        self._update_overall()

    def finished(self, settings: RunSettings) -> None:
        self._end(settings)
        self.progress.console.print(
            f"[{self.count}/{self.total}] done {settings.run_id} ({self._times()})",
            markup=False, highlight=False, soft_wrap=True,
        )  # fmt: skip

    def failed(self, settings: RunSettings, failure: RunFailure) -> None:
        self.failures += 1
        self._end(settings)
        self.progress.console.print(
            f"[{self.count}/{self.total}] FAILED {failure.run_id}: {failure.error} "
            f"({self._times()})",
            markup=False, highlight=False, soft_wrap=True,
        )  # fmt: skip

    def _times(self) -> str:
        left = self.eta.remaining_s() if self.count < self.total else 0.0
        return f"elapsed {duration_text(self.eta.elapsed_s())}, ETA {duration_text(left)}"

    def _end(self, settings: RunSettings) -> None:
        task = self.tasks.pop(settings.run_id, None)
        if task is not None:
            self.progress.remove_task(task)
        self.eta.finish(settings.run_id, run_work(settings))
        self.count += 1
        self.progress.advance(self.overall)
        self._update_overall()

    def _update_overall(self) -> None:
        status = f"ETA {duration_text(self.eta.remaining_s())}"
        if self.failures:
            status += f", {self.failures} failed"
        self.progress.update(self.overall, status=status)


def _n(count: int, noun: str) -> str:
    return f"{count} {noun}" if count == 1 else f"{count} {noun}s"


def _label(settings: RunSettings) -> str:
    return f"{settings.controller} {settings.ped_rate.value} s{settings.seed}"

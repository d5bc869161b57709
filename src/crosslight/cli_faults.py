"""``crosslight faults`` (the fault matrix) and the fault and fail-safe options of ``run``."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console

from crosslight.cli_options import CountsOption, PedRateOption, RoutesOption
from crosslight.control.failsafe import WatchdogSettings
from crosslight.errors import ConfigError
from crosslight.faults.plan import FaultPlan, load_fault_file, plan_from_flags

console = Console()
err_console = Console(stderr=True)


def register(app: typer.Typer) -> None:
    app.command("faults")(faults_command)


def failsafe_options(
    fault: list[str] | None,
    faults_file: Path | None,
    fault_seed: int,
    fallback_plan: str,
    agent_budget_ms: float | None,
    recover_after: float,
) -> tuple[FaultPlan | None, WatchdogSettings]:
    """``run``'s ``--fault``/``--faults``/``--fault-seed`` and watchdog options, checked."""
    plan = plan_from_flags(list(fault or []), seed=fault_seed)
    if faults_file is not None:
        from_file = load_fault_file(faults_file)
        merged = (*from_file.faults, *(plan.faults if plan else ()))
        plan = FaultPlan(faults=merged, seed=fault_seed or from_file.seed)
    if fault_seed < 0:
        raise ConfigError("--fault-seed must be 0 or more")
    watchdog = WatchdogSettings(
        fallback=fallback_plan.strip().lower(),  # type: ignore[arg-type]  # checked there
        agent_budget_s=None if agent_budget_ms is None else agent_budget_ms / 1000.0,
        recover_after_s=recover_after if recover_after > 0 else None,
    )
    return plan, watchdog


def faults_command(
    scenario: Annotated[str, typer.Option(help="Scenario name (see `scenario list`).")] = "grid",
    controllers: Annotated[
        str, typer.Option(help="Comma-separated controllers.")
    ] = "maql,max-pressure",
    seeds: Annotated[int, typer.Option(help="Number of seeds N: runs seeds 1..N.")] = 3,
    duration: Annotated[int, typer.Option(help="Simulated seconds of each day.")] = 900,
    ped_rate: PedRateOption = None,
    fault: Annotated[
        list[str] | None,
        typer.Option(
            help="A fault to inject, KIND[:key=value,...] (repeat it). Default: stuck-on, "
            "stuck-off, dropout and noise on 30 % of the approaches, message-loss:p=0.3, "
            "message-delay:s=5, agent-exception:every=100, agent-hang:every=100,seconds=0.5."
        ),
    ] = None,
    fault_seed: Annotated[int, typer.Option(help="Seed of the faults, mixed with each run's.")] = 0,
    train_days: Annotated[
        int, typer.Option(help="Training days of each learner (fault-free, frozen after).")
    ] = 5,
    train_runs: Annotated[int, typer.Option(help="Training runs per learner.")] = 1,
    agent_budget_ms: Annotated[
        float, typer.Option(help="Watchdog budget per decision step, CPU ms.")
    ] = 250.0,
    detector_diagnostics: Annotated[
        bool, typer.Option(help="NTCIP 1202-style detector checks in every run.")
    ] = True,
    jobs: Annotated[int | None, typer.Option(help="Runs at once. Default: cores.")] = None,
    out: Annotated[Path, typer.Option(help="Results folder (resumable).")] = Path("faults"),
    routes: RoutesOption = None,
    counts: CountsOption = None,
) -> None:
    """Run the fault matrix: write OUT/faults.csv, OUT/summary.csv (fault-free runs) and the
    report with a section per fault kind and controller."""
    from crosslight.control.options import ControllerOptions
    from crosslight.control.registry import resolve_factory
    from crosslight.experiment.checks import check_user_demand, ped_rate_for
    from crosslight.experiment.fault_matrix import (
        DEFAULT_FAULTS,
        FaultMatrixPlan,
        parse_faults,
    )
    from crosslight.experiment.plan import default_jobs, parse_list
    from crosslight.scenarios.registry import get_source
    from crosslight.scenarios.user_demand import UserDemand

    get_source(scenario)
    user_demand = UserDemand.from_options(routes or (), counts)
    check_user_demand(scenario, user_demand)  # before any run, as compare
    names = tuple(dict.fromkeys(parse_list(controllers)))
    if not names:
        raise ConfigError("--controllers is empty")
    from crosslight.control.registry import make_controller

    for name in names:
        resolve_factory(name)
        if not make_controller(name, ControllerOptions()).drives_signals:
            raise ConfigError(
                f"faults need a controller crosslight drives; {name!r} runs SUMO's own programs"
            )
    if seeds < 1:
        raise ConfigError(f"--seeds must be 1 or more, not {seeds}")
    if agent_budget_ms <= 0:
        raise ConfigError("--agent-budget-ms must be > 0")
    if fault_seed < 0:
        raise ConfigError("--fault-seed must be 0 or more")
    plan = FaultMatrixPlan(
        scenario=scenario,
        controllers=names,
        ped_rates=(ped_rate_for(scenario, ped_rate, user_demand),),
        seeds=tuple(range(1, seeds + 1)),
        duration_s=duration,
        train_days=train_days,
        jobs=default_jobs() if jobs is None else jobs,
        options=ControllerOptions(),
        out=out,
        train_runs=train_runs,
        faults=parse_faults(list(fault or DEFAULT_FAULTS), seed=fault_seed),
        watchdog=WatchdogSettings(agent_budget_s=agent_budget_ms / 1000.0),
        detector_diagnostics=detector_diagnostics,
        user_demand=user_demand,
    )
    from crosslight.experiment import store

    with store.locked(plan.out):  # one process per results folder, as compare
        code = run_fault_matrix(plan)
    sys.exit(code)


def run_fault_matrix(plan: object) -> int:
    """Execute the matrix with compare's display; write the CSVs and the report."""
    from crosslight.cli_compare import _build_report, _n, _print_failure, execute_with_progress
    from crosslight.experiment import store
    from crosslight.experiment.fault_matrix import FaultMatrixPlan, fault_rows, write_faults_csv
    from crosslight.experiment.runner import run_dir
    from crosslight.experiment.summary import summarise

    assert isinstance(plan, FaultMatrixPlan)
    runs = [settings for settings, _needs in plan.work()]
    header = (
        f"{_n(len(runs), 'run')}: {_n(len(plan.controllers), 'controller')} × "
        f"{_n(len(plan.seeds), 'seed')} × ({_n(len(plan.faults), 'fault')} + fault-free) on "
        f"{plan.scenario}, {plan.duration_s} s → {plan.out}"
    )
    executed = execute_with_progress(plan, runs, header)
    if isinstance(executed, int):
        return executed
    outcome, elapsed = executed
    for failure in outcome.failed:
        _print_failure(failure)
    err_console.print(
        f"{_n(len(outcome.ran), 'run')} finished in {elapsed:.0f} s, "
        f"{len(outcome.resumed)} already finished before, {len(outcome.failed)} failed",
        markup=False, highlight=False, soft_wrap=True,
    )  # fmt: skip
    if outcome.interrupted:
        return outcome.exit_code
    from crosslight.experiment.runner import job_finished

    clean = [run_dir(plan.out, s) for s in plan.clean_runs() if job_finished(plan.out, s)]
    summary = summarise(clean, plan.out / store.SUMMARY_CSV)
    frame = fault_rows(plan, outcome)
    path = write_faults_csv(frame, plan.out)
    console.print(f"faults: {path} ({_n(len(frame), 'row')})", markup=False)
    if summary.path is not None:
        _build_report(plan.out, plan.jobs)
    means = frame.groupby(["fault", "controller"], sort=False)["degradation_pct"].mean()
    for row in means.reset_index().to_dict("records"):
        line = f"{row['fault']!s:36s} {row['controller']!s:16s} {row['degradation_pct']:+6.1f} %"
        console.print(line, markup=False)
    violations = int(frame["shield_violations"].fillna(0).sum())
    aborted = int(frame["aborted"].sum())
    console.print(f"shield violations {violations}, aborted runs {aborted}", markup=False)
    return 1 if outcome.failed else 0

"""The ``crosslight`` command line.

Every user-fixable problem (a missing file, an unknown scenario or controller, a bad option)
is printed as one ``error: ...`` line on stderr with exit code 2, and no traceback.
"""

from __future__ import annotations

import math
import signal
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any

import typer
from rich.console import Console
from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn
from rich.table import Table
from typer.exceptions import TyperException

from crosslight.cli_options import (
    PED_MAX_WAIT_DEFAULT,
    CountsOption,
    PedMaxWaitOption,
    PedRateOption,
    RoutesOption,
    with_controller_options,
)
from crosslight.errors import ConfigError, CrosslightError, Stopped

if TYPE_CHECKING:
    from crosslight.model.build import NetworkFeatures
    from crosslight.model.topology import Intersection

app = typer.Typer(
    name="crosslight",
    help="Pedestrian-aware multi-agent Q-learning traffic-light control on SUMO.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)
scenario_app = typer.Typer(help="List, inspect and build scenarios.", no_args_is_help=True)
app.add_typer(scenario_app, name="scenario")

console = Console()
err_console = Console(stderr=True)


@scenario_app.command("list")
def scenario_list() -> None:
    """List the scenarios you can pass to --scenario."""
    from crosslight.scenarios.registry import get_source, list_sources, shadowed_builds

    table = Table("name", "description (and licence of the map data)")
    for name in list_sources():
        try:
            source = get_source(name)
            description = "\n".join(filter(None, (source.description, source.attribution)))
        except CrosslightError as exc:
            description = f"(unavailable: {exc})"
        table.add_row(name, description)
    console.print(table)
    for name in shadowed_builds():
        console.print(
            f"note: the scenario you stored as {name!r} is hidden by the built-in {name!r}; "
            "build it again under another name to use it",
            markup=False,
            highlight=False,
        )


def shape_label(inter: Intersection) -> str:
    """The intersection's shape as ``scenario show`` prints it: + and T are read from the
    compass sides roads come from, so where two roads come in from one side (a five-leg
    junction reads as +) the label says how many roads come in."""
    sides = {a.compass for a in inter.approaches}
    if len(sides) < len(inter.approaches):
        return f"{inter.shape.value} ({len(inter.approaches)} roads in)"
    return inter.shape.value


@scenario_app.command("show")
def scenario_show(
    name: Annotated[str, typer.Argument(help="Scenario name, e.g. grid.")],
    actions: Annotated[
        str, typer.Option(help="Action set to show: 4, 6, 8 (NEMA, lane-aware) or program.")
    ] = "4",
) -> None:
    """Show a scenario's intersections (shapes, approaches, crosswalks, neighbours) and the
    action set each one gets, with the reason where it differs from the one asked for."""
    from crosslight.control.actions import build_action_set
    from crosslight.control.native import unserved_crosswalks
    from crosslight.control.options import parse_actions
    from crosslight.model.build import build_network_model, network_features
    from crosslight.scenarios.netfile import NetFileSource
    from crosslight.scenarios.registry import get_source

    n_actions = parse_actions(actions)
    source = get_source(name)
    model = build_network_model(source.network())
    console.print(f"[bold]{name}[/bold]: {source.description}", soft_wrap=True)
    console.print(f"signalised intersections: {len(model)}", soft_wrap=True)
    if isinstance(source, NetFileSource):  # its random demand depends on the network's shape
        console.print(source.demand_summary(model), soft_wrap=True, markup=False, highlight=False)
    if any(model[t].lefthand for t in model.ids):
        console.print("traffic drives on the left: the right turn crosses the oncoming traffic")
    for line in _feature_lines(network_features(source.network())):
        console.print(line, soft_wrap=True, markup=False, highlight=False)
    starved = [t for t in model.ids if unserved_crosswalks(model[t])]
    if starved:
        more = f" and {len(starved) - 5} more" if len(starved) > 5 else ""
        console.print(
            f"programs that never give WALK to a crosswalk: {len(starved)} "
            f"({', '.join(starved[:5])}{more}); "
            "sumo-static runs them so (their pedestrians wait for a gap), sumo-actuated and "
            "sumo-delay add a WALK phase, the shield's controllers a pedestrian-only action",
            soft_wrap=True, markup=False, highlight=False,
        )  # fmt: skip
    console.print(f"network: {source.network()}", soft_wrap=True, markup=False)
    table = Table("id", "shape", "approaches (from: lanes, turns, upstream)", "crosswalks",
                  "neighbours")  # fmt: skip
    for tls_id in model.ids:
        inter = model[tls_id]
        approaches = "\n".join(
            f"{a.compass}: {len(a.lanes)} lane{'' if len(a.lanes) == 1 else 's'}, "
            f"{'/'.join(t.value for t in a.turns)}, "
            f"from {a.upstream or 'border'}"
            for a in inter.approaches
        )
        crosswalks = f"{len(inter.crosswalks)} ({sum(c.length_m for c in inter.crosswalks):.0f} m)"
        table.add_row(tls_id, shape_label(inter), approaches, crosswalks,
                      ", ".join(inter.neighbours) or "-")  # fmt: skip
    console.print(table)
    console.print(f"action sets (--actions {actions}):", soft_wrap=True)
    for tls_id in model.ids:
        action_set = build_action_set(model[tls_id], n_actions)
        names = ", ".join(f"{a.name} {a.green}" for a in action_set.actions)
        why = f"; {action_set.note}" if action_set.note else ""
        console.print(
            f"  {tls_id}: {action_set.name}, {len(action_set)} actions ({names}){why}",
            soft_wrap=True, markup=False, highlight=False,
        )  # fmt: skip


def _feature_lines(features: NetworkFeatures) -> list[str]:
    """``scenario show``'s lines on what the network has that crosslight reads its own way."""
    lines = []
    if features.rail_lights:
        lines.append(
            f"rail signals and level crossings: {features.rail_lights}, left to SUMO (it "
            "drives them from the trains)"
        )
    if features.nema_programs:
        lines.append(
            f"NEMA programs: {features.nema_programs}, read as the cycle their two rings show"
        )
    if not features.internal_links:
        lines.append(
            "built without internal links: the signal monitor finds each link's "
            "right-of-way row by its incoming lane"
        )
    return lines


def _register_commands(argv: list[str]) -> None:
    """The commands of the other CLI modules (scenario build/fetch, compare, report); once
    (main() may run more than once in one process, as the tests do).

    ``crosslight run`` needs none but the scenario commands: skipping the others spares a
    run importing compare, the report and pandas (start-up time and memory,
    docs/benchmarks.md).
    """
    from crosslight.cli_scenarios import register

    if not any(c.name == "build" for c in scenario_app.registered_commands):
        register(scenario_app)
    if argv[1:2] == ["run"] or any(c.name == "compare" for c in app.registered_commands):
        return
    from crosslight.cli_compare import register as register_compare

    register_compare(app)
    from crosslight.cli_faults import register as register_faults

    register_faults(app)


def _refuse_learner_options(ctx: typer.Context, controller: str) -> None:
    """Learner options given to a built-in controller that does not learn are refused."""
    from crosslight.cli_options import given_options
    from crosslight.control.options import learner_fields, option_specs
    from crosslight.control.registry import refuse_learner_options

    learner, given = set(learner_fields()), given_options(ctx)
    flags = [s.flag for s in option_specs() if s.field in learner and s.field in given]
    refuse_learner_options(controller, ", ".join(flags))


@app.command("run")
@with_controller_options
def run_command(
    ctx: typer.Context,
    scenario: Annotated[str, typer.Option(help="Scenario name (see `scenario list`).")] = "grid",
    controller: Annotated[str, typer.Option(help="Controller name.")] = "sumo-static",
    ped_rate: PedRateOption = None,
    seed: Annotated[int, typer.Option(help="Seed of demand and SUMO.")] = 1,
    duration: Annotated[int, typer.Option(help="Simulated seconds of the measured day.")] = 5400,
    train_days: Annotated[int, typer.Option(help="Training days before the measured day.")] = 0,
    load_policy: Annotated[Path | None, typer.Option(help="Policy file to start from.")] = None,
    save_policy: Annotated[Path | None, typer.Option(help="Write the learned policy here.")] = None,
    out: Annotated[Path, typer.Option(help="Output folder.")] = Path("results"),
    force: Annotated[
        bool, typer.Option("--force", help="Run again even if this run is already finished.")
    ] = False,
    gui: Annotated[bool, typer.Option("--gui", help="Watch in sumo-gui (uses traci).")] = False,
    gui_delay: Annotated[
        float, typer.Option(help="With --gui: milliseconds between steps (0: full speed).")
    ] = 100.0,
    gui_quit_on_end: Annotated[
        bool,
        typer.Option("--gui-quit-on-end", help="With --gui: close sumo-gui when the day ends."),
    ] = False,
    backend: Annotated[str, typer.Option(help="libsumo (fast) or traci.")] = "libsumo",
    time_to_teleport: Annotated[int, typer.Option(help="SUMO --time-to-teleport, s.")] = 300,
    timing: Annotated[
        str,
        typer.Option(help="Change intervals: mutcd (ITE/MUTCD) or program (the network's own)."),
    ] = "mutcd",
    ped_max_wait: PedMaxWaitOption = PED_MAX_WAIT_DEFAULT,
    routes: RoutesOption = None,
    counts: CountsOption = None,
    fault: Annotated[
        list[str] | None,
        typer.Option(
            help="Inject a fault, KIND[:key=value,...] (repeat it): stuck-on, stuck-off, "
            "dropout, noise, message-loss, message-delay, agent-exception, agent-hang."
        ),
    ] = None,
    faults: Annotated[
        Path | None, typer.Option(help="TOML file of \\[\\[fault]] tables (kind and keys).")
    ] = None,
    fault_seed: Annotated[int, typer.Option(help="Seed of the faults (mixed with --seed).")] = 0,
    fallback_plan: Annotated[
        str, typer.Option(help="Plan of an intersection whose agent failed: actuated or fixed.")
    ] = "actuated",
    agent_budget_ms: Annotated[
        float | None, typer.Option(help="Watchdog: CPU ms a decision step may use (off).")
    ] = None,
    recover_after: Annotated[
        float,
        typer.Option(
            help="Simulated s on the fallback plan before the agent is asked "
            "again (0: the rest of the day)."
        ),
    ] = 60.0,
    detector_diagnostics: Annotated[
        bool | None,
        typer.Option(
            help="NTCIP 1202-style detector checks; a failed one calls its phase. "
            "Default: on with --fault/--faults, else off."
        ),
    ] = None,
    controller_options: dict[str, Any] | None = None,
) -> None:
    """Run one simulation and write its outputs under OUT/runs/<run id>/."""
    from crosslight.control.options import build_options
    from crosslight.control.registry import resolve_factory
    from crosslight.control.timing import parse_ped_max_wait, parse_timing
    from crosslight.experiment import store
    from crosslight.experiment.checks import check_run_inputs, existing_run_note, ped_rate_for
    from crosslight.experiment.runner import RunSettings, StepProgress, run
    from crosslight.scenarios.registry import get_source
    from crosslight.scenarios.user_demand import UserDemand
    from crosslight.sim.simulation import Backend

    options = build_options(controller_options)  # a bad option fails before any other work
    get_source(scenario)  # fail on an unknown scenario before anything starts
    resolve_factory(controller)  # built-in, module:Name or entry point; else one error line
    _refuse_learner_options(ctx, controller)
    if time_to_teleport < -1:
        raise ConfigError(
            f"--time-to-teleport must be -1 (never) or 0 or more seconds, not {time_to_teleport}"
        )
    timing_profile = parse_timing(timing)
    if gui_delay < 0:
        raise ConfigError(f"--gui-delay must be 0 or more milliseconds, not {gui_delay:g}")
    try:
        backend_value = Backend(backend)
    except ValueError:
        raise ConfigError(f"unknown backend {backend!r}: use libsumo or traci") from None
    from crosslight.cli_faults import failsafe_options

    fault_plan, watchdog = failsafe_options(
        fault, faults, fault_seed, fallback_plan, agent_budget_ms, recover_after
    )
    user_demand = UserDemand.from_options(routes, counts)
    settings = RunSettings(
        scenario=scenario,
        controller=controller,
        ped_rate=ped_rate_for(scenario, ped_rate, user_demand),
        seed=seed,
        duration_s=duration,
        train_days=train_days,
        options=options,
        backend=backend_value,
        gui=gui,
        gui_delay_ms=gui_delay,
        gui_quit_on_end=gui_quit_on_end,
        time_to_teleport_s=time_to_teleport,
        timing=timing_profile,
        ped_max_wait_s=parse_ped_max_wait(ped_max_wait),
        load_policy=load_policy,
        save_policy=save_policy,
        user_demand=user_demand,
        faults=fault_plan,
        watchdog=watchdog,
        detector_diagnostics=detector_diagnostics,
    )
    progress = Progress(
        TextColumn("[bold]{task.description}"),
        BarColumn(),
        TextColumn("{task.fields[status]}"),
        TimeElapsedColumn(),
        console=err_console,
        transient=False,
        # a bar drawn ten times a second is for a terminal; elsewhere (a pipe, a log file)
        # rich prints the bar once, when it stops, and the refreshes only take turns with
        # the simulation for the interpreter (~12 ms an hour of cologne8)
        auto_refresh=err_console.is_terminal,
    )
    task = progress.add_task(settings.run_id, total=settings.duration_s, status="starting")

    def on_step(p: StepProgress) -> None:
        if not progress.live.is_started:  # started lazily: bad input fails before any bar
            progress.start()
            if gui and not gui_quit_on_end:
                progress.console.print(
                    "sumo-gui stays open at the end: close its window to finish the run",
                    markup=False, highlight=False,
                )  # fmt: skip
        progress.update(
            task,
            completed=p.sim_time_s,
            status=f"day {p.day + 1}/{p.days + 1} t={p.sim_time_s:.0f}s veh={p.vehicles} "
            f"queue={p.veh_queue} ped={p.ped_waiting}",
        )

    check_run_inputs(settings, out)
    with store.locked(out):
        note = existing_run_note(settings, out, force=force)
        if note:
            err_console.print(note, markup=False, highlight=False, soft_wrap=True)
        try:
            run_dir = run(settings, out, progress=on_step)
            progress.update(task, completed=settings.duration_s, status="done")
        finally:
            if progress.live.is_started:  # never started (failed before a step): no newline
                progress.stop()
    console.print(run_result_line(run_dir), markup=False, highlight=False, soft_wrap=True)


def run_result_line(run_dir: Path) -> str:
    """One line: waiting, delay, safety counters and where the files are."""
    from crosslight.experiment.metrics import compute_run_metrics

    try:
        m = compute_run_metrics(run_dir)
    except (CrosslightError, OSError, ValueError) as exc:
        return f"wrote {run_dir} (metrics unreadable: {exc})"
    return (
        f"result: vehicle wait {_per_trip(m.veh_wait_mean_s, 'vehicle')}, pedestrian wait "
        f"{_per_trip(m.ped_wait_mean_s, 'pedestrian')}, vehicle delay "
        f"{_per_trip(m.veh_delay_mean_s, 'vehicle')} per trip; "
        f"teleports {m.teleports}, collisions {m.collisions}, shield violations "
        f"{m.shield_violations}, monitor latches {m.monitor_latches}, pedestrians cut off "
        f"{m.ped_cut_offs}; files in {run_dir}"
    )


def _per_trip(seconds: float, who: str) -> str:
    """A mean per trip in seconds, or why there is none (a map without pedestrians, a
    window in which no vehicle finished a trip): a mean of no trips is not a number."""
    if math.isnan(seconds):
        return f"- (no {who} trips)"
    return f"{seconds:.1f} s"


def _version_callback(value: bool) -> None:
    if value:
        from crosslight import __version__
        from crosslight.sim.sumo_home import sumo_version

        console.print(f"crosslight {__version__} (SUMO {sumo_version()})", markup=False,
                      highlight=False)  # fmt: skip
        raise typer.Exit()


@app.callback()
def _main_options(
    version: Annotated[
        bool,
        typer.Option(
            "--version",
            callback=_version_callback,
            is_eager=True,
            help="Print the versions of crosslight and SUMO and exit.",
        ),
    ] = False,
) -> None:
    """Pedestrian-aware multi-agent Q-learning traffic-light control on SUMO."""
    del version


def _stop_on_signal(signum: int, frame: object) -> None:
    """SIGTERM and SIGHUP stop a command like Ctrl-C does (what `kill` and schedulers send)."""
    del frame
    signal.signal(signum, signal.SIG_IGN)  # once: the clean-up is not interrupted again
    _received.append(signum)  # the exit code survives click turning the stop into an Abort
    raise Stopped(signum)


_received: list[int] = []


def main() -> None:
    """Entry point: run the app, turning user errors into one line and exit code 2, and a
    stop signal (SIGINT, SIGTERM, SIGHUP) into exit code 128 + its number."""
    for signum in (signal.SIGTERM, signal.SIGHUP):
        signal.signal(signum, _stop_on_signal)
    try:
        _register_commands(sys.argv)
        # Without standalone mode typer returns (not raises) the code of typer.Exit, and 130
        # for any KeyboardInterrupt out of a command, a SIGTERM's or SIGHUP's Stopped too
        # (typer.core turns it into Exit(130)): the signal received decides the code.
        code = app(standalone_mode=False)
        if code == 130 and _received:
            code = 128 + _received[0]
        if isinstance(code, int) and code:
            sys.exit(code)
    except CrosslightError as exc:
        err_console.print(f"error: {exc}", markup=False, highlight=False, soft_wrap=True)
        sys.exit(2)
    except typer.Exit as exc:
        sys.exit(exc.exit_code)
    except TyperException as exc:
        if not exc.format_message():  # bare `crosslight`: the help was shown
            sys.exit(0)
        err_console.print(f"error: {exc.format_message()} (see --help)", markup=False,
                          highlight=False, soft_wrap=True)  # fmt: skip
        sys.exit(2)
    except OSError as exc:  # a full disk, a folder made read-only while we ran
        where = f" {exc.filename}" if exc.filename else ""
        err_console.print(
            f"error: cannot write or read{where}: {exc.strerror or exc} (free some space or "
            "fix the permissions, then run the command again; finished results are kept)",
            markup=False, highlight=False, soft_wrap=True,
        )  # fmt: skip
        sys.exit(2)
    except (typer.Abort, KeyboardInterrupt) as exc:
        err_console.print("interrupted", markup=False)
        stop = exc.__cause__ if isinstance(exc, typer.Abort) else exc  # click wraps Ctrl-C
        sys.exit(getattr(stop, "exit_code", 128 + _received[0] if _received else 130))


if __name__ == "__main__":
    main()

"""The ``crosslight`` command line.

Every user-fixable problem (a missing file, an unknown scenario or controller, a bad option)
is printed as one ``error: ...`` line on stderr with exit code 2, and no traceback.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Annotated, Any

import typer
from rich.console import Console
from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn
from rich.table import Table
from typer.exceptions import TyperException

from crosslight.cli_options import with_controller_options
from crosslight.errors import ConfigError, CrosslightError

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
    from crosslight.control.options import parse_actions
    from crosslight.model.build import build_network_model
    from crosslight.scenarios.registry import get_source

    n_actions = parse_actions(actions)
    source = get_source(name)
    model = build_network_model(source.network())
    console.print(f"[bold]{name}[/bold]: {source.description}", soft_wrap=True)
    console.print(f"signalised intersections: {len(model)}", soft_wrap=True)
    console.print(f"network: {source.network()}", soft_wrap=True, markup=False)
    table = Table("id", "shape", "approaches (from: lanes, turns, upstream)", "crosswalks",
                  "neighbours")  # fmt: skip
    for tls_id in model.ids:
        inter = model[tls_id]
        approaches = "\n".join(
            f"{a.compass}: {len(a.lanes)} lanes, {'/'.join(t.value for t in a.turns)}, "
            f"from {a.upstream or 'border'}"
            for a in inter.approaches
        )
        crosswalks = f"{len(inter.crosswalks)} ({sum(c.length_m for c in inter.crosswalks):.0f} m)"
        table.add_row(tls_id, inter.shape.value, approaches, crosswalks,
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


def _register_commands() -> None:
    """The commands of the other CLI modules (scenario build/fetch, compare, report)."""
    from crosslight.cli_compare import register as register_compare
    from crosslight.cli_scenarios import register

    register(scenario_app)
    register_compare(app)


@app.command("run")
@with_controller_options
def run_command(
    scenario: Annotated[str, typer.Option(help="Scenario name (see `scenario list`).")] = "grid",
    controller: Annotated[str, typer.Option(help="Controller name.")] = "sumo-static",
    ped_rate: Annotated[
        str, typer.Option(help="Pedestrian rate: high, medium, low, none.")
    ] = "high",
    seed: Annotated[int, typer.Option(help="Seed of demand and SUMO.")] = 1,
    duration: Annotated[int, typer.Option(help="Simulated seconds of the measured day.")] = 5400,
    train_days: Annotated[int, typer.Option(help="Training days before the measured day.")] = 0,
    load_policy: Annotated[Path | None, typer.Option(help="Policy file to start from.")] = None,
    save_policy: Annotated[Path | None, typer.Option(help="Write the learned policy here.")] = None,
    out: Annotated[Path, typer.Option(help="Output folder.")] = Path("results"),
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
    routes: Annotated[
        list[str] | None,
        typer.Option(
            help="Your own SUMO route files for the vehicles (repeat, or comma-separate); "
            "pedestrians at the --ped-rate ratio unless the files hold persons."
        ),
    ] = None,
    counts: Annotated[
        Path | None,
        typer.Option(help="CSV begin,end,edge,count: edge counts routed by SUMO's routeSampler."),
    ] = None,
    controller_options: dict[str, Any] | None = None,
) -> None:
    """Run one simulation and write its outputs under OUT/runs/<run id>/."""
    from crosslight.control.options import build_options
    from crosslight.control.registry import resolve_factory
    from crosslight.control.shield import parse_timing
    from crosslight.experiment.runner import RunSettings, StepProgress, run
    from crosslight.scenarios.base import PedRate
    from crosslight.scenarios.registry import get_source
    from crosslight.scenarios.user_demand import UserDemand
    from crosslight.sim.simulation import Backend

    options = build_options(controller_options)  # a bad option fails before any other work
    get_source(scenario)  # fail on an unknown scenario before anything starts
    resolve_factory(controller)  # built-in, module:Name or entry point; else one error line
    timing_profile = parse_timing(timing)
    if gui_delay < 0:
        raise ConfigError(f"--gui-delay must be 0 or more milliseconds, not {gui_delay:g}")
    try:
        backend_value = Backend(backend)
    except ValueError:
        raise ConfigError(f"unknown backend {backend!r}: use libsumo or traci") from None
    settings = RunSettings(
        scenario=scenario,
        controller=controller,
        ped_rate=PedRate.parse(ped_rate),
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
        load_policy=load_policy,
        save_policy=save_policy,
        user_demand=UserDemand.from_options(routes, counts),
    )
    progress = Progress(
        TextColumn("[bold]{task.description}"),
        BarColumn(),
        TextColumn("{task.fields[status]}"),
        TimeElapsedColumn(),
        console=err_console,
        transient=False,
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

    try:
        run_dir = run(settings, out, progress=on_step)
        progress.update(task, completed=settings.duration_s, status="done")
    finally:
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
        f"result: vehicle wait {m.veh_wait_mean_s:.1f} s, pedestrian wait "
        f"{m.ped_wait_mean_s:.1f} s, vehicle delay {m.veh_delay_mean_s:.1f} s per trip; "
        f"teleports {m.teleports}, collisions {m.collisions}, shield violations "
        f"{m.shield_violations}; files in {run_dir}"
    )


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


def main() -> None:
    """Entry point: run the app, turning user errors into one line and exit code 2."""
    _register_commands()
    try:
        # Without standalone mode typer returns (not raises) the code of typer.Exit and 130
        # on Ctrl-C; pass it on.
        code = app(standalone_mode=False)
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
    except (typer.Abort, KeyboardInterrupt):
        err_console.print("interrupted", markup=False)
        sys.exit(130)


if __name__ == "__main__":
    main()

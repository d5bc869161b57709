"""``crosslight scenario build`` and ``scenario fetch``: scenarios from OpenStreetMap."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console

console = Console()
_LEFTHAND_HELP = (
    "Traffic drives on the left (UK, Japan, Australia, India, ...): OSM files do not say so."
)


def register(scenario_app: typer.Typer) -> None:
    """Add the build and fetch commands to the ``scenario`` sub-command."""
    scenario_app.command("build")(scenario_build)
    scenario_app.command("fetch")(scenario_fetch)


def scenario_build(
    osm: Annotated[
        Path, typer.Option(help="OpenStreetMap XML file (.osm, .osm.gz, .osm.bz2, .osm.xz).")
    ],
    name: Annotated[str, typer.Option(help="Name to store the scenario under.")],
    profile: Annotated[
        str, typer.Option(help="Hourly demand profile: pems-i280 or a CSV (hour + share/flow).")
    ] = "pems-i280",
    column: Annotated[
        str | None, typer.Option(help="Value column of the profile CSV, if ambiguous.")
    ] = None,
    window: Annotated[
        str, typer.Option(help="Simulated time of day, HH:MM-HH:MM.")
    ] = "07:00-08:30",
    peak_veh_per_hour: Annotated[
        float | None,
        typer.Option(help="Vehicles per hour in the busiest hour (default: rule of thumb)."),
    ] = None,
    seed: Annotated[int, typer.Option(help="Seed of the generated demand.")] = 1,
    keep: Annotated[
        str, typer.Option(help="Road kinds to keep that are dropped by default, e.g. service.")
    ] = "",
    force: Annotated[
        bool, typer.Option("--force", help="Replace a scenario stored under this name.")
    ] = False,
    lefthand: Annotated[bool, typer.Option("--lefthand", help=_LEFTHAND_HELP)] = False,
) -> None:
    """Build a reusable scenario from an OpenStreetMap file (see docs/scenarios.md)."""
    from crosslight.scenarios.build_report import render_build_report
    from crosslight.scenarios.osm import build_osm_scenario
    from crosslight.scenarios.profile import load_profile, parse_window

    report = build_osm_scenario(
        osm,
        name,
        profile=load_profile(profile, column=column),
        window=parse_window(window),
        peak_veh_per_hour=peak_veh_per_hour,
        seed=seed,
        keep_types=[k for k in keep.split(",") if k],
        force=force,
        lefthand=lefthand,
    )
    for line in render_build_report(report):
        console.print(line, markup=False, highlight=False)


def scenario_fetch(
    bbox: Annotated[str, typer.Option(help="Area to download: W,S,E,N in degrees.")],
    name: Annotated[str, typer.Option(help="Name to store the scenario under.")],
    out: Annotated[Path, typer.Option(help="Folder for the downloaded .osm file.")] = Path("."),
    build: Annotated[bool, typer.Option(help="Build the scenario after downloading.")] = True,
    force: Annotated[
        bool, typer.Option("--force", help="Replace a scenario stored under this name.")
    ] = False,
    lefthand: Annotated[bool, typer.Option("--lefthand", help=_LEFTHAND_HELP)] = False,
) -> None:
    """Download an OpenStreetMap area (Overpass API, needs internet), then build it."""
    from crosslight.errors import ScenarioError
    from crosslight.experiment.store import check_writable_folder
    from crosslight.scenarios.fetch import fetch_osm, parse_bbox
    from crosslight.scenarios.osm import check_user_scenario_name, load_built_scenario

    check_writable_folder(out, "--out")  # before the download, not after it
    if build:  # refuse a name the build would refuse before downloading anything
        check_user_scenario_name(name)
        if not force and load_built_scenario(name) is not None:
            raise ScenarioError(
                f"scenario {name!r} exists already: add --force to replace it, or choose "
                "another --name"
            )
    path = fetch_osm(parse_bbox(bbox), name, out)
    console.print(f"downloaded {path}")
    if build:
        scenario_build(osm=path, name=name, force=force, lefthand=lefthand)

"""Find a scenario family by name: built-in ``grid`` (and its sizes, ``grid:5x5``) and
``sunnyvale``, OSM builds, RESCO maps."""

from __future__ import annotations

from pathlib import Path

from crosslight.errors import ScenarioError
from crosslight.scenarios.base import BUILTIN_NAMES, ScenarioSource
from crosslight.scenarios.grid import GridSource, parse_grid_size
from crosslight.scenarios.sunnyvale import SunnyvaleSource


def builtin_sources() -> dict[str, ScenarioSource]:
    """The scenarios that ship with crosslight; their names win over anything stored."""
    return {"grid": GridSource(), "sunnyvale": SunnyvaleSource()}  # = BUILTIN_NAMES


def _built_names() -> list[str]:
    from crosslight.scenarios.osm import list_built_scenarios

    return list_built_scenarios()


def _resco_names() -> list[str]:
    from crosslight.scenarios.resco import RESCO_MAPS

    return [f"resco:{name}" for name in RESCO_MAPS]


def list_sources() -> list[str]:
    """Every scenario name a user can pass to ``--scenario``."""
    stored = [name for name in _built_names() if name not in BUILTIN_NAMES]
    return [*builtin_sources(), *stored, *_resco_names()]


def shadowed_builds() -> list[str]:
    """Stored scenarios that a built-in scenario of the same name hides (built before the
    name became a built-in); ``scenario build`` refuses these names now."""
    return [name for name in _built_names() if name in BUILTIN_NAMES]


NET_SUFFIXES = (".net.xml", ".net.xml.gz")


def sumocfg_hint(config: Path) -> str:
    """What to give instead of a SUMO configuration: its network and its route files, read
    from it (relative to its folder, as SUMO reads them) where it can be read."""
    import xml.etree.ElementTree as ET

    from crosslight.scenarios.sumocfg import listed_files, read_sumocfg

    try:
        options = read_sumocfg(config)
    except (OSError, ET.ParseError) as exc:
        return f"cannot read {config} ({exc}): give a SUMO .net.xml file as --scenario"
    net = listed_files(config, options.get("net-file", ""))
    routes = listed_files(config, options.get("route-files", ""))
    if not net:
        return f"{config} names no <net-file>: give a SUMO .net.xml file as --scenario"
    routes_part = f" --routes {','.join(map(str, routes))}" if routes else ""
    return (
        f"{config} is a SUMO configuration, not a scenario: give its network and routes, "
        f"--scenario {net[0]}{routes_part}"
    )


def is_net_file(name: str) -> bool:
    """Whether a scenario name is the path of a SUMO network (any case: ``A.NET.XML``)."""
    return name.lower().endswith(NET_SUFFIXES)


def no_pedestrians_why(name: str) -> str | None:
    """Why a pedestrian rate other than ``none`` means nothing on the scenario, or None.

    The RESCO maps ship vehicle demand only. A network file without a pedestrian crossing
    has no crosswalk to queue at: people would walk on the roadway through the junctions."""
    if name.startswith("resco:"):
        return "its published demand has no pedestrians"
    if is_net_file(name):
        from crosslight.scenarios.netfile import NetFileSource

        if not NetFileSource(Path(name)).has_crossings():
            return (
                "the network has no pedestrian crossing, so people would walk on the "
                "roadway; netconvert --sidewalks.guess --crossings.guess adds them"
            )
    return None


def get_source(name: str) -> ScenarioSource:
    """The scenario family called ``name``, or a :class:`ScenarioError` naming the choices."""
    builtin = builtin_sources()
    if name in builtin:
        return builtin[name]
    if name.startswith("grid:"):
        return GridSource(parse_grid_size(name))
    if is_net_file(name):
        from crosslight.scenarios.netfile import NetFileSource

        return NetFileSource(Path(name))
    if name.startswith("resco:"):
        from crosslight.scenarios.resco import resco_source

        return resco_source(name.removeprefix("resco:"))
    from crosslight.scenarios.osm import load_built_scenario

    found = load_built_scenario(name)
    if found is not None:
        return found
    if name.lower().endswith(".sumocfg"):
        raise ScenarioError(sumocfg_hint(Path(name)))
    choices = ", ".join(list_sources())
    raise ScenarioError(
        f"unknown scenario {name!r}: choose one of {choices}, a grid size such as grid:5x5, "
        "give a SUMO .net.xml (or .net.xml.gz) file, "
        "or build one with `crosslight scenario build --osm FILE --name NAME`"
    )

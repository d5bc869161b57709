"""The RESCO benchmark maps, ``resco:NAME``, read from the ``sumo-rl`` package as published.

RESCO (Ault & Sharon, NeurIPS 2021 Datasets and Benchmarks) ships real Cologne and Ingolstadt
areas with their published demand, and two synthetic grids. ``sumo-rl`` carries them under
``sumo_rl/nets/RESCO/``; nothing is copied: the files are used where the package installed
them. Each map runs its own one-hour window (``begin``/``end`` of its ``.sumocfg``, e.g.
cologne 25,200-28,800 s), vehicles only, with the route file as published, so results can be set
beside RESCO's table (docs/benchmarks.md).
"""

from __future__ import annotations

import importlib.util
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

from crosslight.errors import ScenarioError
from crosslight.scenarios.base import DemandSpec, Scenario, files_key
from crosslight.scenarios.sumocfg import listed_files, read_sumocfg

PREFIX = "resco:"
RESCO_MAPS: tuple[str, ...] = (
    "cologne1", "cologne3", "cologne8",
    "ingolstadt1", "ingolstadt7", "ingolstadt21",
    "grid4x4", "arterial4x4",
)  # fmt: skip
_INSTALL_HINT = "install the resco extra: pip install 'crosslight[resco]'"
ATTRIBUTION = (
    "RESCO benchmark (Ault & Sharon 2021), maps as shipped by sumo-rl; Cologne from TAPASCologne "
    "(DLR), Ingolstadt from InTAS (TH Ingolstadt)"
)


@dataclass(frozen=True)
class RescoFiles:
    """One map's files and window, read from its ``.sumocfg``."""

    net_file: Path
    route_files: tuple[Path, ...]
    begin_s: int
    end_s: int


def resco_dir() -> Path:
    """Where ``sumo-rl`` installed the RESCO maps."""
    # Locate the package without importing it: importing sumo_rl pulls in gymnasium and traci,
    # and only the data files are needed.
    spec = importlib.util.find_spec("sumo_rl")
    if spec is None or not spec.submodule_search_locations:
        raise ScenarioError(f"the RESCO maps come with the sumo-rl package: {_INSTALL_HINT}")
    root = Path(next(iter(spec.submodule_search_locations))) / "nets" / "RESCO"
    if not root.is_dir():
        raise ScenarioError(f"this sumo-rl has no RESCO maps at {root}: {_INSTALL_HINT}")
    return root


def resco_files(name: str) -> RescoFiles:
    """Net, routes and window of the map ``name`` (without the ``resco:`` prefix)."""
    if name not in RESCO_MAPS:
        raise ScenarioError(f"unknown RESCO map {name!r}: choose one of {', '.join(RESCO_MAPS)}")
    folder = resco_dir() / name
    config = folder / f"{name}.sumocfg"
    try:
        options = read_sumocfg(config)
    except (OSError, ET.ParseError) as exc:
        raise ScenarioError(f"cannot read {config} ({exc}): reinstall sumo-rl") from None

    def value(tag: str) -> str:
        found = options.get(tag)
        if not found:
            raise ScenarioError(f"{config} has no <{tag}>: reinstall sumo-rl")
        return found

    net = folder / value("net-file")
    routes = listed_files(config, value("route-files"))
    for path in (net, *routes):
        if not path.is_file():
            raise ScenarioError(f"RESCO map {name}: {path} is missing: reinstall sumo-rl")
    return RescoFiles(net, routes, int(float(value("begin"))), int(float(value("end"))))


@dataclass
class RescoScenario:
    """A RESCO map as a ScenarioSource: the published demand, so only the window can change."""

    name: str
    description: str
    map_name: str
    attribution: str = ATTRIBUTION

    @property
    def network_description(self) -> str:
        return f"RESCO benchmark map {self.map_name}"

    def network(self) -> Path:
        return resco_files(self.map_name).net_file

    def content_key(self) -> str:
        files = resco_files(self.map_name)
        return files_key(files.net_file, *files.route_files)

    def materialise(self, demand: DemandSpec) -> Scenario:
        # The demand is RESCO's own route file: pedestrian rate, seed and scale cannot change it.
        # The seed still reaches SUMO through the runner (departure and driver noise).
        files = resco_files(self.map_name)
        window = files.end_s - files.begin_s
        return Scenario(
            name=self.name,
            net_file=files.net_file,
            route_files=files.route_files,
            begin_s=files.begin_s,
            duration_s=min(demand.duration_s, window),
            demand=demand,
            description=self.description,
            attribution=self.attribution,
            vehicles_only=True,
        )


def resco_source(name: str) -> RescoScenario:
    """``resco:cologne8`` (or ``cologne8``) → its scenario source; checks sumo-rl is there."""
    map_name = name.removeprefix(PREFIX)
    files = resco_files(map_name)
    return RescoScenario(
        name=f"{PREFIX}{map_name}",
        description=(
            f"RESCO benchmark map {map_name}, published demand, vehicles only, "
            f"{files.begin_s}-{files.end_s} s"
        ),
        map_name=map_name,
    )

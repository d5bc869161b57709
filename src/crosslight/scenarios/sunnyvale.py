"""The built-in ``sunnyvale`` scenario: north-east Sunnyvale, CA, shipped with crosslight.

The seed paper evaluates on an OpenStreetMap area of Sunnyvale. crosslight ships a 2013
OpenStreetMap export of north-east Sunnyvale (about 1.4 km x 1.4 km around Arques Ave, Duane
Ave, Oakmead Pkwy and Lawrence Expwy) as package data, xz-compressed, with its ODbL 1.0
notice beside it (``data/NOTICE.md``). The paper's own box lies south-east of this extract.

On first use the file is built exactly as ``crosslight scenario build`` builds any OSM file,
with the defaults (PeMS I-280 profile, 07:00-08:30, rule-of-thumb peak level, seed 1). The
build is stored under ``cache_root()/builtin/sunnyvale-KEY/`` where KEY hashes the compressed
bytes, those parameters, the OSM build's format version and SUMO's version: a changed map,
build or SUMO gives a new folder, never a stale network. A file lock lets parallel
``crosslight`` processes build it once.

The name is reserved: ``scenario build --name sunnyvale`` is refused, and a scenario stored
under that name by an older crosslight is hidden by this one (``scenario list`` says so).
"""

from __future__ import annotations

import hashlib
import lzma
from contextlib import contextmanager
from dataclasses import replace
from functools import cached_property
from pathlib import Path
from typing import TYPE_CHECKING

from crosslight.errors import ScenarioError
from crosslight.scenarios.base import DemandSpec, Scenario, cache_root, params_key
from crosslight.scenarios.demand import PEMS_I280, DemandWindow

if TYPE_CHECKING:
    from collections.abc import Iterator

    from crosslight.scenarios.build_report import BuildReport
    from crosslight.scenarios.osm import OsmScenario

NAME = "sunnyvale"
DATA_DIR = Path(__file__).resolve().parent / "data"
OSM_FILE = DATA_DIR / "sunnyvale_NE_2013.osm.xz"
NOTICE_FILE = DATA_DIR / "NOTICE.md"
SEED = 1
NETWORK_DESCRIPTION = (
    "north-east Sunnyvale, CA (OpenStreetMap 2013, shipped with crosslight): signalised "
    "arterials and expressway ramps with sidewalks and crosswalks"
)
DESCRIPTION = f"{NETWORK_DESCRIPTION}; PeMS I-280 morning-peak profile from 07:00"


class SunnyvaleSource:
    """The ``sunnyvale`` scenario family: built from the shipped OSM file on first use."""

    name = NAME
    description = DESCRIPTION
    network_description = NETWORK_DESCRIPTION

    def __init__(self, osm_file: Path = OSM_FILE) -> None:
        self.osm_file = osm_file
        self.window = DemandWindow()

    @property
    def attribution(self) -> str:
        from crosslight.scenarios.osm import ATTRIBUTION

        return ATTRIBUTION

    @cached_property
    def key(self) -> str:
        """Cache key: the compressed map's bytes plus every parameter of the build."""
        from crosslight.scenarios.osm import FORMAT_VERSION
        from crosslight.sim.sumo_home import sumo_version

        try:
            digest = hashlib.sha256(self.osm_file.read_bytes()).hexdigest()
        except OSError as exc:
            raise ScenarioError(
                f"the shipped Sunnyvale map {self.osm_file} is unreadable ({exc}): "
                "reinstall crosslight"
            ) from None
        return params_key(
            {
                "osm_sha256": digest,
                "shares": PEMS_I280.shares,
                "window": (self.window.start_s, self.window.duration_s),
                "seed": SEED,
                "format": FORMAT_VERSION,
                "sumo": sumo_version(),
            }
        )

    @property
    def store(self) -> Path:
        """The folder holding the build (``store/sunnyvale/``) and its lock file."""
        return cache_root() / "builtin" / f"{NAME}-{self.key}"

    def built(self) -> OsmScenario:
        """The built scenario, building it first if this cache has none."""
        from crosslight.scenarios.osm import build_osm_scenario, load_stored_scenario

        folder = self.store / NAME
        found = load_stored_scenario(folder, NAME)
        if found is None:
            with _locked(self.store / ".lock"):
                found = load_stored_scenario(folder, NAME)  # another process may have built it
                if found is None:
                    _check_shipped(self.osm_file)
                    build_osm_scenario(
                        self.osm_file, NAME, profile=PEMS_I280, window=self.window, seed=SEED,
                        store=self.store,
                    )  # fmt: skip
                    found = load_stored_scenario(folder, NAME)
        if found is None:  # pragma: no cover - build_osm_scenario writes the manifest or raises
            raise ScenarioError(f"building the built-in {NAME} scenario left no manifest")
        return replace(found, description=self.description, attribution=self.attribution)

    def report(self) -> BuildReport:
        """What the build made (edges, signals, crosswalks, timings), as ``scenario build``."""
        return self.built().report()

    def network(self) -> Path:
        return self.built().network()

    def content_key(self) -> str:
        return self.key  # the shipped map's bytes and every build parameter

    def materialise(self, demand: DemandSpec) -> Scenario:
        return self.built().materialise(demand)


def _check_shipped(osm_file: Path) -> None:
    """Fail with one clear line if the package data is missing or damaged."""
    try:
        with lzma.open(osm_file, "rb") as handle:
            handle.read(64)
    except (OSError, EOFError, lzma.LZMAError) as exc:
        raise ScenarioError(
            f"the shipped Sunnyvale map {osm_file} is missing or damaged ({exc}): reinstall "
            "crosslight"
        ) from None


@contextmanager
def _locked(path: Path) -> Iterator[None]:
    """An exclusive lock on ``path`` across processes (POSIX flock; none elsewhere)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    try:
        import fcntl
    except ImportError:  # pragma: no cover - Windows: builds may then run twice, still atomic
        yield
        return
    with path.open("a") as handle:
        fcntl.flock(handle, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(handle, fcntl.LOCK_UN)

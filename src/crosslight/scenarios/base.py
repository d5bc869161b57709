"""What a scenario is: a network, its demand for one pedestrian rate and seed, and metadata.

A scenario *family* (the built-in ``grid``, one built from OpenStreetMap, a RESCO map) is a
:class:`ScenarioSource` in the registry; asking it for a :class:`DemandSpec` materialises the
route files (cached by their parameters) and returns a ready-to-run :class:`Scenario`.
"""

from __future__ import annotations

import hashlib
import json
import os
from dataclasses import dataclass, field
from enum import StrEnum
from pathlib import Path
from typing import Protocol

from crosslight.errors import ConfigError


class PedRate(StrEnum):
    """The seed paper's three pedestrian rates, as a ratio of pedestrian to vehicle arrivals;
    ``files``: the persons of the user's route files, none generated."""

    HIGH = "high"
    MEDIUM = "medium"
    LOW = "low"
    NONE = "none"
    FILES = "files"

    @property
    def ratio(self) -> float:
        """Generated pedestrians per vehicle: high 1:1, medium 3:5, low 1:10 (section V);
        none for ``none`` and ``files``."""
        return {"high": 1.0, "medium": 0.6, "low": 0.1}.get(self.value, 0.0)

    @classmethod
    def parse(cls, text: str) -> PedRate:
        try:
            return cls(text.strip().lower())
        except ValueError:
            choices = ", ".join(r.value for r in cls)
            raise ConfigError(f"unknown pedestrian rate {text!r}: use one of {choices}") from None


@dataclass(frozen=True)
class DemandSpec:
    """Everything that decides a scenario's generated demand (and so its cache key)."""

    ped_rate: PedRate = PedRate.HIGH
    seed: int = 1
    duration_s: int = 5400
    scale: float = 1.0

    def key(self) -> str:
        return f"{self.ped_rate.value}-s{self.seed}-d{self.duration_s}-x{self.scale:g}"


@dataclass(frozen=True)
class Scenario:
    """A ready-to-run simulation input: SUMO files plus what the report needs to say about it."""

    name: str
    net_file: Path
    route_files: tuple[Path, ...]
    additional_files: tuple[Path, ...] = ()
    junction_taz: bool = False  # trips start or end at junctions (SUMO's --junction-taz)
    begin_s: int = 0
    duration_s: int = 5400
    demand: DemandSpec = field(default_factory=DemandSpec)
    description: str = ""
    attribution: str = ""
    vehicles_only: bool = False
    # Clock time (seconds after midnight) of simulation time 0, when the demand follows a
    # time-of-day profile (the grid's 07:00); None when SUMO's time has no clock meaning.
    clock_start_s: int | None = None

    @property
    def end_s(self) -> int:
        return self.begin_s + self.duration_s


# Scenario names the registry resolves to a built-in source before anything the user stored;
# ``scenario build`` refuses them (a user's build under one of these names would be hidden).
BUILTIN_NAMES: frozenset[str] = frozenset({"grid", "sunnyvale"})


class ScenarioSource(Protocol):
    """A family of scenarios sharing one network; registered by name."""

    name: str
    description: str  # the network and its own demand, for `scenario list` and run.json

    @property
    def network_description(self) -> str:
        """The network alone, without its demand: what stays when the user brings demand."""
        ...

    @property
    def attribution(self) -> str:
        """The licence and attribution line of the map data ("" when none is needed)."""
        ...

    def network(self) -> Path:
        """Build (or find in the cache) the network file and return its path."""
        ...

    def materialise(self, demand: DemandSpec) -> Scenario:
        """Build (or find in the cache) the demand for ``demand`` and return the scenario."""
        ...

    def content_key(self) -> str:
        """A hash of what decides this family's files: the bytes of the files the user gave
        (a network, a map's routes, a stored build's manifest) or the parameters that
        generate them. Part of every run id, so a changed input is never resumed."""
        ...


MODEL_CACHE = "network-models"  # under the cache root: pickled intersection models


def cache_root() -> Path:
    """Where generated scenarios live: ``$CROSSLIGHT_CACHE`` or ``~/.cache/crosslight``."""
    env = os.environ.get("CROSSLIGHT_CACHE")
    if env:
        return Path(env).absolute()
    xdg = os.environ.get("XDG_CACHE_HOME")
    return (Path(xdg) if xdg else Path.home() / ".cache") / "crosslight"


def params_key(params: dict[str, object]) -> str:
    """A short stable hash of build parameters, used as a cache folder name."""
    blob = json.dumps(params, sort_keys=True, default=str).encode()
    return hashlib.sha256(blob).hexdigest()[:12]


def files_key(*paths: Path) -> str:
    """SHA-256 (hex) of the bytes of ``paths``, in order; a changed byte changes it."""
    sha = hashlib.sha256()
    for path in paths:
        try:
            sha.update(path.read_bytes())
        except OSError as exc:
            raise ConfigError(f"cannot read {path} ({exc.strerror}): check the file") from None
        sha.update(b"\0")
    return sha.hexdigest()


COMPLETE_MARKER = ".complete"


def mark_complete(work: Path) -> None:
    """Write the marker of a finished cache folder: the SHA-256 of each of its files, so a
    later reader can tell a damaged (e.g. truncated) cached file from a good one."""
    digests = {
        p.name: hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(work.iterdir())
        if p.is_file() and p.name != COMPLETE_MARKER
    }
    (work / COMPLETE_MARKER).write_text(json.dumps(digests, indent=1), encoding="utf-8")


def cache_complete(folder: Path) -> bool:
    """Whether ``folder`` is a finished, intact cache folder. A damaged one is moved aside
    and removed (the caller builds it again); a marker of an older version (no digests) is
    trusted if its XML files parse, and upgraded."""
    marker = folder / COMPLETE_MARKER
    if not marker.is_file():
        return False
    try:
        digests = json.loads(marker.read_text(encoding="utf-8"))
        intact = isinstance(digests, dict) and all(
            hashlib.sha256((folder / name).read_bytes()).hexdigest() == digest
            for name, digest in digests.items()
        )
    except ValueError:  # "ok": written before digests; check the XML instead
        intact = _xml_files_parse(folder)
        if intact:
            mark_complete(folder)
    except OSError:
        intact = False
    if not intact:
        _discard(folder)
    return intact


def _xml_files_parse(folder: Path) -> bool:
    import xml.etree.ElementTree as ET

    try:
        for path in folder.glob("*.xml"):
            for _event, elem in ET.iterparse(path):
                elem.clear()
    except (ET.ParseError, OSError):
        return False
    return True


def _discard(folder: Path) -> None:
    import shutil

    aside = folder.with_name(f".{folder.name}.damaged-{os.getpid()}")
    try:
        folder.rename(aside)  # atomic: a parallel reader sees the folder whole or not at all
    except OSError:
        return  # another process moved it first
    shutil.rmtree(aside, ignore_errors=True)

"""What a scenario build produced, and its plain-text rendering for the CLI."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any


@dataclass(frozen=True)
class SignalTimings:
    """Transition times given to netconvert, each from docs/safety.md (see ``osm.py``)."""

    yellow_s: int
    all_red_s: int
    crossing_walk_s: int
    crossing_clearance_s: int


@dataclass(frozen=True)
class DroppedParts:
    """What the build left out of the OSM data."""

    ways_by_type: dict[str, int] = field(default_factory=dict)  # OSM highway=... not imported
    edges_outside_largest_part: int = 0
    signals_outside_largest_part: int = 0


@dataclass(frozen=True)
class WalkNetwork:
    """How connected the pedestrian network is (see ``walknet.py``)."""

    parts: int = 1  # connected parts of sidewalks, walking areas and crosswalks
    crossings_added: int = 0  # crosswalks added to join parts cut off by fast ramps
    parts_before: int = 1
    sidewalk_edges_cut_off: int = 0  # walkable edges outside the largest part


@dataclass(frozen=True)
class BuildReport:
    """Counts and settings of one built scenario."""

    name: str
    folder: Path
    net_file: Path
    osm_file: Path
    edges: int
    signalised_by_shape: dict[str, int]  # "+", "T", "other" → number of traffic lights
    signalised_crosswalks: int  # crossings controlled by a traffic light
    crossings: int  # all pedestrian crossings, signalised or not
    entry_lanes: int  # vehicle lanes entering the network at its fringe
    peak_veh_per_hour: float
    peak_rule: str  # how the peak level was chosen
    timings: SignalTimings
    dropped: DroppedParts
    walk: WalkNetwork = field(default_factory=WalkNetwork)
    warnings: tuple[str, ...] = ()  # netconvert's warnings (first of each kind)
    warning_count: int = 0  # all of netconvert's warnings, repeats included
    lefthand: bool = False  # built for traffic driving on the left (``--lefthand``)

    @property
    def signals(self) -> int:
        return sum(self.signalised_by_shape.values())

    def to_json(self) -> dict[str, Any]:
        data = asdict(self)
        for key in ("folder", "net_file", "osm_file"):
            data[key] = str(data[key])
        return data

    @classmethod
    def from_json(cls, data: dict[str, Any]) -> BuildReport:
        return cls(
            name=str(data["name"]),
            folder=Path(data["folder"]),
            net_file=Path(data["net_file"]),
            osm_file=Path(data["osm_file"]),
            edges=int(data["edges"]),
            signalised_by_shape={str(k): int(v) for k, v in data["signalised_by_shape"].items()},
            signalised_crosswalks=int(data["signalised_crosswalks"]),
            crossings=int(data["crossings"]),
            entry_lanes=int(data["entry_lanes"]),
            peak_veh_per_hour=float(data["peak_veh_per_hour"]),
            peak_rule=str(data["peak_rule"]),
            timings=SignalTimings(**data["timings"]),
            dropped=DroppedParts(**data["dropped"]),
            walk=WalkNetwork(**data.get("walk", {})),
            warnings=tuple(data.get("warnings", ())),
            warning_count=int(data.get("warning_count", 0)),
            lefthand=bool(data.get("lefthand", False)),
        )


def _walk_line(walk: WalkNetwork) -> str:
    joined = (
        f"{walk.crossings_added} crosswalks added to join {walk.parts_before} parts; "
        if walk.crossings_added
        else ""
    )
    if walk.parts == 1:
        return f"{joined}one connected part"
    return (
        f"{joined}{walk.parts} parts, {walk.sidewalk_edges_cut_off} walkable edges cut off from "
        "the largest (pedestrians starting there cannot leave)"
    )


def render_build_report(report: BuildReport, *, max_warnings: int = 8) -> list[str]:
    """Plain lines for the terminal: what was built, what was left out, what to look at."""
    shapes = ", ".join(f"{n} {shape}" for shape, n in sorted(report.signalised_by_shape.items()))
    t = report.timings
    dropped_types = ", ".join(f"{k} {v}" for k, v in sorted(report.dropped.ways_by_type.items()))
    lines = [
        f"scenario {report.name!r} built from {report.osm_file.name}",
        f"  stored in       {report.folder}",
        f"  edges           {report.edges}",
        f"  traffic lights  {report.signals} ({shapes or 'none'})",
        f"  crosswalks      {report.signalised_crosswalks} signalised, {report.crossings} in all",
        f"  entry lanes     {report.entry_lanes}",
        f"  peak demand     {report.peak_veh_per_hour:g} veh/h ({report.peak_rule})",
        f"  timings         yellow {t.yellow_s} s, all-red {t.all_red_s} s, "
        f"WALK {t.crossing_walk_s} s, ped clearance {t.crossing_clearance_s} s",
        f"  dropped         OSM ways: {dropped_types or 'none'}; outside the largest part: "
        f"{report.dropped.edges_outside_largest_part} edges, "
        f"{report.dropped.signals_outside_largest_part} traffic lights",
        f"  walk network    {_walk_line(report.walk)}",
        f"  traffic drives  on the {'left' if report.lefthand else 'right'}",
    ]
    if report.warning_count:
        lines.append(f"  netconvert      {report.warning_count} warnings; first of each kind:")
    elif report.warnings:  # crosslight's own checks of the built network found something
        lines.append("  warnings        from the checks of the built network:")
    if report.warnings:
        lines.extend(f"    {w}" for w in report.warnings[:max_warnings])
        if len(report.warnings) > max_warnings:
            lines.append(f"    ... {len(report.warnings) - max_warnings} more kinds")
    lines.append("  Map data © OpenStreetMap contributors, ODbL 1.0")
    return lines

"""Demand from an hourly profile, the seed paper's method (section V).

Vehicle insertion is scaled hour by hour by each hour's share of daily traffic; pedestrian
insertion is the pedestrian rate's ratio of it (high 1:1, medium 3:5, low 1:10). Trips are drawn
by SUMO's ``randomTrips.py`` (the paper's tool) and validated by duarouter.
"""

from __future__ import annotations

import json
import math
import shutil
import tempfile
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from crosslight.errors import ConfigError, CrosslightError, ScenarioError
from crosslight.files import give_default_folder_mode
from crosslight.scenarios.base import COMPLETE_MARKER, cache_complete, mark_complete
from crosslight.scenarios.routes import count_departures
from crosslight.sim.sumo_home import run_tool

TRIP_MIN_DISTANCE_M = 300.0  # randomTrips' --min-distance for vehicles: trips that cross signals

# Caltrans PeMS typical weekday (Tue-Thu, Mar-May and Sep-Nov 2017), mean of the four I-280
# mainline stations 400292, 400414, 400429 and 400560 next to the seed paper's Sunnyvale box,
# percent of daily flow per hour 0..23. Source: Caltrans PeMS via the Metropolitan Transportation
# Commission's pems-typical-weekday data set (see README, "Demand").
PEMS_I280_2017_PCT: tuple[float, ...] = (
    0.56, 0.27, 0.25, 0.24, 0.73, 2.39, 4.71, 6.25, 6.52, 6.67, 6.21, 5.26,
    5.28, 5.63, 6.65, 6.47, 6.44, 6.59, 6.35, 5.70, 4.18, 3.24, 2.19, 1.23,
)  # fmt: skip

SLICE_S = 900  # insertion rates change every 15 min so any window aligns with hour boundaries


@dataclass(frozen=True)
class HourlyProfile:
    """Share of daily traffic per hour of day, 24 values (any unit; only ratios matter)."""

    shares: tuple[float, ...]
    name: str = "pems-i280"

    def __post_init__(self) -> None:
        if len(self.shares) != 24:
            raise ConfigError(
                f"hourly profile {self.name!r} has {len(self.shares)} hours, needs 24 (0..23)"
            )
        if any(s < 0 for s in self.shares) or max(self.shares) <= 0:
            raise ConfigError(f"hourly profile {self.name!r} needs non-negative shares, some > 0")

    def share_at(self, second_of_day: float) -> float:
        return self.shares[int(second_of_day // 3600) % 24]


PEMS_I280 = HourlyProfile(PEMS_I280_2017_PCT, "pems-i280")


@dataclass(frozen=True)
class DemandWindow:
    """The simulated window: it starts at ``start_s`` seconds after midnight."""

    start_s: int = 7 * 3600
    duration_s: int = 5400


def slice_rates(profile: HourlyProfile, window: DemandWindow, peak_per_hour: float) -> list[float]:
    """Insertion rate (per hour) for each 15-min slice of the window.

    The busiest hour of the window gets ``peak_per_hour``; the others are scaled by their
    share relative to it, as the paper scales freeway counts hour by hour.
    """
    if window.duration_s <= 0:
        raise ConfigError("the simulated duration must be positive (e.g. --duration 5400)")
    if peak_per_hour < 0:
        raise ConfigError("the demand level must not be negative")
    n = max(1, -(-window.duration_s // SLICE_S))
    shares = [profile.share_at(window.start_s + k * SLICE_S) for k in range(n)]
    top = max(shares)
    if top <= 0:
        return [0.0] * n
    return [peak_per_hour * s / top for s in shares]


def expected_count(rates: Sequence[float], duration_s: int) -> float:
    """Expected number of insertions for ``rates`` (per hour, one per 15-min slice)."""
    total = 0.0
    for k, rate in enumerate(rates):
        length = min(SLICE_S, duration_s - k * SLICE_S)
        total += rate * max(0, length) / 3600
    return total


def _rate_args(rates: Sequence[float], duration_s: int, begin_s: int = 0) -> list[str]:
    # randomTrips splits [begin, end) into equal parts, one per rate; pad the last slice so
    # every part is SLICE_S long, then cut the end back to the window.
    positive = [f"{max(r, 1e-6):.6f}" for r in rates]
    end = begin_s + len(rates) * SLICE_S
    return ["--begin", str(begin_s), "--end", str(end), "--insertion-rate", *positive]


def vehicle_trips(
    net: Path,
    out: Path,
    rates: Sequence[float],
    duration_s: int,
    seed: int,
    *,
    fringe_factor: float = 10.0,
    min_distance_m: float = TRIP_MIN_DISTANCE_M,
    prefix: str = "veh",
) -> Path:
    """Random vehicle trips at the given 15-min rates, routed and validated."""
    try:
        run_tool(
            "randomTrips.py",
            [
                "-n", str(net), "-r", str(out), "-o", str(out.with_suffix(".trips.xml")),
                "--seed", str(seed), "--prefix", prefix,
                "--fringe-factor", str(fringe_factor), "--min-distance", str(min_distance_m),
                "--validate", "--remove-loops", "--random-depart",
                "--trip-attributes", 'departLane="best" departSpeed="max"',
                *_rate_args(rates, duration_s),
            ],
            cwd=out.parent,
            what="generating vehicle trips",
        )  # fmt: skip
    except CrosslightError as exc:  # randomTrips' own hint names its options, not ours
        raise ScenarioError(
            f"{exc} (on {net.name}; give your own demand with --routes FILE.rou.xml)"
        ) from None
    _truncate(out, duration_s)
    return out


def pedestrian_trips(
    net: Path,
    out: Path,
    rates: Sequence[float],
    duration_s: int,
    seed: int,
    *,
    max_distance_m: float = 900.0,
    min_distance_m: float = 150.0,
    prefix: str = "ped",
    begin_s: int = 0,
) -> Path:
    """Random walks along sidewalks and crosswalks at the given 15-min rates, departing in
    ``[begin_s, begin_s + duration_s)``."""
    run_tool(
        "randomTrips.py",
        [
            "-n", str(net), "-r", str(out), "-o", str(out.with_suffix(".trips.xml")),
            "--seed", str(seed + 7919), "--prefix", prefix, "--pedestrians",
            "--max-distance", str(max_distance_m), "--min-distance", str(min_distance_m),
            "--random-depart",
            *_rate_args(rates, duration_s, begin_s),
        ],
        cwd=out.parent,
        what="generating pedestrian trips",
    )  # fmt: skip
    _truncate(out, begin_s + duration_s)
    return out


def _truncate(route_file: Path, end_s: int) -> None:
    """Drop departures at or after the window's end (the last slice was padded)."""
    import xml.etree.ElementTree as ET

    tree = ET.parse(route_file)
    root = tree.getroot()
    for child in list(root):
        depart = child.get("depart")
        if depart is not None and float(depart) >= end_s:
            root.remove(child)
    tree.write(route_file, encoding="utf-8", xml_declaration=True)


def write_demand(
    net: Path,
    folder: Path,
    rates: Sequence[float],
    duration_s: int,
    seed: int,
    ped_ratio: float,
    *,
    min_distance_m: float = TRIP_MIN_DISTANCE_M,
) -> tuple[Path, ...]:
    """Vehicle (and, if ``ped_ratio`` > 0, pedestrian) routes in ``folder``, built once;
    ``min_distance_m``: the shortest straight-line distance between a vehicle trip's ends.

    A demand whose vehicles come out as none (a network too small for the distance, or
    without a route between its fringe edges) is refused with the fix: every result of it
    would be an empty vehicle column.

    The files are generated in a private folder beside ``folder`` and renamed into place with
    a ``.complete`` marker, so parallel runs asking for the same demand never see half of it.
    """
    vehicles, pedestrians = folder / "vehicles.rou.xml", folder / "pedestrians.rou.xml"
    routes = (vehicles, pedestrians) if ped_ratio > 0 else (vehicles,)
    if cache_complete(folder):
        return routes
    folder.parent.mkdir(parents=True, exist_ok=True)
    work = Path(tempfile.mkdtemp(prefix=".gen-", dir=folder.parent))
    give_default_folder_mode(work)
    try:
        vehicle_trips(
            net, work / vehicles.name, rates, duration_s, seed, min_distance_m=min_distance_m
        )
        made, _ = count_departures((work / vehicles.name,), 0.0, math.inf)
        if max(rates, default=0.0) > 0 and made == 0:
            raise ScenarioError(
                f"no vehicle trip could be generated on {net.name}: SUMO's randomTrips found "
                f"no two edges {min_distance_m:g} m apart with a route between them; give "
                "your own demand with --routes FILE.rou.xml"
            )
        ped_rates = [r * ped_ratio for r in rates]
        if ped_ratio > 0:
            pedestrian_trips(net, work / pedestrians.name, ped_rates, duration_s, seed)
        (work / "rates.json").write_text(
            json.dumps({"vehicle_per_hour": list(rates), "person_per_hour": ped_rates})
        )
        mark_complete(work)
        try:
            work.rename(folder)
        except OSError:
            if not (folder / COMPLETE_MARKER).exists():  # not another process's finished copy
                raise
    finally:
        if work.exists():
            shutil.rmtree(work, ignore_errors=True)
    return routes

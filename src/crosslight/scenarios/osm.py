"""Scenarios built from any OpenStreetMap area: the seed paper's Sunnyvale set-up, for any city.

``build_osm_scenario`` turns an OSM XML export (``.osm``, ``.osm.gz``, ``.osm.bz2``, ``.osm.xz``)
into a named scenario stored under ``cache_root()/scenarios/NAME/`` (network + ``scenario.json``
manifest); the built-in ``sunnyvale`` (``sunnyvale.py``) is the same build of a shipped file.
The stored scenario is a :class:`ScenarioSource`: ``materialise(DemandSpec)`` draws vehicle and
pedestrian trips with ``randomTrips.py`` (the paper's tool), cached per demand spec.

Network (netconvert, two passes over the OSM file):
  drive roads only (OSM ``highway=service`` incl. parking aisles, ``track``, ``path``, ``steps``,
  ``footway``, ``cycleway``, ``bridleway``, ``pedestrian`` are dropped unless kept); sidewalks on
  every road that allows pedestrians and crosswalks guessed; signals from OSM
  ``highway=traffic_signals`` (``--tls.guess-signals`` turns the signal nodes around a junction
  into one light); clustered signals and junctions joined; ramps guessed; only the largest
  connected part kept. The first pass measures the network, the second applies the transition
  times of docs/safety.md:

  * yellow: ITE ``Y = t + v/(2a)``, t = 1 s, a = 3.05 m/s², v = the fastest approach to any
    signal, rounded up and kept in MUTCD's 3-6 s;
  * all-red: ``R = (W + L)/v``, L = 6.1 m, W = the junction's width, v = its slowest
    approach, worst signal of the network, rounded up, at most MUTCD's 6 s;
  * pedestrians: WALK 7 s (MUTCD §4E.06), clearance = the longest signalised crossing /
    1.07 m/s, rounded up (at least SUMO's 5 s); the ≥ 3 s buffer is the yellow + all-red that
    follows it.

Demand (the paper's method, section V): the hourly profile's share of daily traffic scales the
insertion rate every 15 min over the window; the busiest hour of the window runs at the peak
level. Pedestrians are inserted at the pedestrian rate's ratio of the vehicle rate
(high 1:1, medium 3:5, low 1:10).

Default peak level, a rule of thumb: ``PEAK_PER_ENTRY_LANE`` = 120 veh/h for every vehicle lane
entering the network at its fringe (≈ 1/15 of a lane's 1,800 veh/h saturation flow: trips meet
and turn inside the area, so interior approaches carry several entry lanes' worth), capped at
``PEAK_PER_SIGNAL`` = 100 veh/h per traffic light so that a small area with many entries stays
under fixed-time capacity with pedestrians at 1:1, and at least ``PEAK_MIN`` = 200 veh/h. For
north-east Sunnyvale (39 entry lanes, 15 signals) this gives 1,500 veh/h, which runs a full
5,400 s day at 1:1 pedestrians under fixed-time control without gridlock (docs/scenarios.md);
at 150 veh/h per signal (2,250 veh/h) some seeds jam.

Map data © OpenStreetMap contributors, ODbL 1.0: the attribution is stored with the scenario.
"""

from __future__ import annotations

import bz2
import gzip
import json
import lzma
import math
import os
import re
import shutil
import tempfile
import xml.etree.ElementTree as ET
from collections import Counter
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Final

from crosslight.errors import CrosslightError, NetworkError, ScenarioError
from crosslight.files import give_default_folder_mode
from crosslight.model.build import build_network_model
from crosslight.model.topology import is_vehicle_lane
from crosslight.model.traffic_engineering import (
    ALL_RED_RANGE_S,
    MIN_WALK_S,
    ite_yellow_s,
    ped_clearance_s,
    red_clearance_ratio_s,
)
from crosslight.scenarios.base import (
    BUILTIN_NAMES,
    DemandSpec,
    Scenario,
    cache_root,
    files_key,
    params_key,
)
from crosslight.scenarios.build_report import (
    BuildReport,
    DroppedParts,
    SignalTimings,
    WalkNetwork,
)
from crosslight.scenarios.demand import DemandWindow, HourlyProfile, slice_rates, write_demand
from crosslight.scenarios.walknet import (
    crossings_at,
    junctions_joining_parts,
    lane_allows,
    signal_junctions,
    walk_parts,
    write_crossings,
)
from crosslight.sim.sumo_home import run_tool, sumo_version

ATTRIBUTION = "Map data © OpenStreetMap contributors, ODbL 1.0"
MANIFEST = "scenario.json"
NET_NAME = "network.net.xml"
WALK_LINKS_NAME = "walk-links.con.xml"
_NO_SPEED_THRESHOLD_MPS = 100.0
FORMAT_VERSION = 1

# OSM highway=... kinds left out of a drive network unless asked for (``keep_types``).
DROPPED_HIGHWAY_KINDS: frozenset[str] = frozenset(
    {"service", "track", "path", "steps", "footway", "cycleway", "bridleway", "pedestrian"}
)
# The netconvert typemap ids each kind is imported as (osmNetconvert.typ.xml).
_TYPEMAP_IDS: dict[str, tuple[str, ...]] = {
    "service": ("highway.service", "highway.service|psv", "highway.service|bus"),
    "steps": ("highway.steps", "highway.step", "highway.stairs"),
}

PEAK_PER_ENTRY_LANE = 120.0
PEAK_PER_SIGNAL = 100.0
PEAK_MIN = 200.0
# The busiest hour's vehicles for a whole area: about 60 arterial lanes at 1,800 veh/h each,
# beyond any signalised area crosslight builds (and a bound that keeps randomTrips finite).
MAX_PEAK_VEH_PER_HOUR: Final = 100_000

# Transition times (docs/safety.md) come from crosslight.model.traffic_engineering; SUMO's own
# crossing clearance default is kept as a floor.
WALK_S = int(MIN_WALK_S)
_SUMO_MIN_CLEARANCE_S = 5

_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,63}$")


def scenarios_dir() -> Path:
    """Where ``scenario build`` stores scenarios: ``$CROSSLIGHT_SCENARIOS``, else the cache's
    ``scenarios/`` (the test suite points it at a temporary folder: it never adds to the
    user's scenario list)."""
    env = os.environ.get("CROSSLIGHT_SCENARIOS")
    return Path(env).absolute() if env else cache_root() / "scenarios"


# --------------------------------------------------------------------------- build


def check_window_has_demand(profile: HourlyProfile, window: DemandWindow) -> None:
    """Refuse a window in which the profile has no traffic at all (every share 0): SUMO's
    trip generator would make a vehicle up, and the day would end when it arrived."""
    if not any(slice_rates(profile, window, 1.0)):
        raise ScenarioError(
            f"the demand profile {profile.name} has no traffic from {_clock(window.start_s)} "
            f"to {_clock(window.start_s + window.duration_s)}: choose a --window (or a "
            "--duration) with traffic, or another --profile"
        )


def _clock(seconds: int) -> str:
    return f"{seconds // 3600 % 24:02d}:{seconds % 3600 // 60:02d}"


def build_osm_scenario(
    osm: Path,
    name: str,
    *,
    profile: HourlyProfile,
    window: DemandWindow,
    peak_veh_per_hour: float | None = None,
    seed: int = 1,
    keep_types: Iterable[str] = (),
    store: Path | None = None,
    force: bool = False,
    lefthand: bool = False,
) -> BuildReport:
    """Build ``osm`` into the stored scenario ``name`` and report what was built.

    ``lefthand``: traffic drives on the left (netconvert's ``--lefthand``). An OSM export
    does not say so (OpenStreetMap tags the driving side on the country, not on its roads),
    and netconvert builds for the right unless told.

    The scenario goes to ``store/name`` (default: the user's ``scenarios_dir()``, where the
    names of built-in scenarios are refused: a build there would be hidden by the built-in).
    An existing scenario of that name is replaced only with ``force``.
    """
    if store is None:
        check_user_scenario_name(name)
    else:
        _check_name(name)
    if not force and ((scenarios_dir() if store is None else store) / name / MANIFEST).exists():
        raise ScenarioError(
            f"scenario {name!r} exists already: add --force to replace it, or choose another --name"
        )
    if peak_veh_per_hour is not None and not 0 < peak_veh_per_hour <= MAX_PEAK_VEH_PER_HOUR:
        raise ScenarioError(
            f"--peak-veh-per-hour must be more than 0 and at most {MAX_PEAK_VEH_PER_HOUR:,} "
            f"(vehicles entering the whole area in its busiest hour), not {peak_veh_per_hour:g}"
        )
    check_window_has_demand(profile, window)
    kept = {k.strip().lower() for k in keep_types}
    unknown = kept - DROPPED_HIGHWAY_KINDS
    if unknown:
        raise ScenarioError(
            f"cannot keep {', '.join(sorted(unknown))}: only dropped kinds can be kept "
            f"({', '.join(sorted(DROPPED_HIGHWAY_KINDS))})"
        )
    dropped_kinds = DROPPED_HIGHWAY_KINDS - kept
    osm = Path(osm).absolute()  # netconvert runs in the work folder
    root = scenarios_dir() if store is None else store
    root.mkdir(parents=True, exist_ok=True)
    work = Path(tempfile.mkdtemp(prefix=f".{name}-", dir=root))
    give_default_folder_mode(work)
    try:
        plain = _plain_osm(osm, work)
        census = _osm_census(plain, osm, dropped_kinds)
        remove = sorted(
            t for kind in dropped_kinds for t in _TYPEMAP_IDS.get(kind, (f"highway.{kind}",))
        )
        side = ["--lefthand", "true"] if lefthand else []
        probe = work / "probe.net.xml"
        _run_netconvert(plain, probe, remove, timings=None, largest_part=False, shown=osm,
                        extra=side)  # fmt: skip
        probe_facts = _net_facts(probe)
        timings = _timings(probe_facts)
        net = work / NET_NAME
        log = _run_netconvert(plain, net, remove, timings=timings, largest_part=True, shown=osm,
                              extra=side)  # fmt: skip
        walk, walk_log = _join_walk_parts(plain, net, remove, timings, shown=osm, side=side)
        log += walk_log
        facts = _net_facts(net)
        if not facts.tls_ids:
            raise ScenarioError(
                f"{osm.name}: no traffic light is left in the largest connected part of the "
                "network; choose an area with signalised intersections"
            )
        warnings, warning_count = _warning_kinds(log)
        warnings = warnings + _unserved_crossings(net)
        shapes = _shape_counts(net)
        entry_lanes = _entry_lanes(net)
        rule_peak = _rule_of_thumb_peak(entry_lanes, len(facts.tls_ids))
        peak = float(peak_veh_per_hour) if peak_veh_per_hour is not None else rule_peak
        rule = (
            "given" if peak_veh_per_hour is not None else
            f"rule of thumb: {PEAK_PER_ENTRY_LANE:g}/entry lane x {entry_lanes}, "
            f"cap {PEAK_PER_SIGNAL:g}/signal x {len(facts.tls_ids)}, min {PEAK_MIN:g}"
        )  # fmt: skip
        final = root / name
        report = BuildReport(
            name=name,
            folder=final,
            net_file=final / NET_NAME,
            osm_file=osm.resolve(),
            edges=facts.edges,
            signalised_by_shape=shapes,
            signalised_crosswalks=facts.signalised_crossings,
            crossings=facts.crossings,
            entry_lanes=entry_lanes,
            peak_veh_per_hour=peak,
            peak_rule=rule,
            timings=timings,
            dropped=DroppedParts(
                ways_by_type=census.dropped_ways,
                edges_outside_largest_part=max(0, probe_facts.edges - facts.edges),
                signals_outside_largest_part=max(0, len(probe_facts.tls_ids) - len(facts.tls_ids)),
            ),
            walk=walk,
            warnings=tuple(warnings),
            warning_count=warning_count,
            lefthand=lefthand,
        )
        manifest = {
            "format": FORMAT_VERSION,
            "kind": "osm",
            "name": name,
            "description": f"OpenStreetMap area from {osm.name}",
            "attribution": ATTRIBUTION,
            "sumo_version": sumo_version(),
            "profile": {"name": profile.name, "shares": list(profile.shares)},
            "window": {"start_s": window.start_s, "duration_s": window.duration_s},
            "peak_veh_per_hour": peak,
            "seed": seed,
            "report": report.to_json(),
        }
        (work / MANIFEST).write_text(json.dumps(manifest, indent=2), encoding="utf-8")
        for scratch in (probe, plain if plain != osm else None):
            if scratch is not None and scratch.parent == work:
                scratch.unlink(missing_ok=True)
        # Replace any earlier build (and its demand cache) in one step.
        if final.exists():
            shutil.rmtree(final)
        work.rename(final)
        return report
    finally:
        if work.exists():
            shutil.rmtree(work, ignore_errors=True)


def check_user_scenario_name(name: str) -> None:
    """Refuse a name the user cannot store a scenario under: malformed, or a built-in's."""
    _check_name(name)
    if name in BUILTIN_NAMES:
        raise ScenarioError(
            f"scenario name {name!r} is taken by the built-in scenario {name!r}: choose another "
            f"name (e.g. {name}-mine)"
        )


def _check_name(name: str) -> None:
    if not _NAME.match(name) or ":" in name:
        raise ScenarioError(
            f"scenario name {name!r}: use letters, digits, '-', '_' or '.', starting with a "
            "letter or digit (e.g. sunnyvale)"
        )


def _plain_osm(osm: Path, work: Path) -> Path:
    """The OSM file itself, or a decompressed copy of a ``.gz``/``.bz2`` export."""
    if not osm.is_file():
        raise ScenarioError(f"OSM file {osm} not found: check the path")
    suffix = osm.suffix.lower()
    opener: Any = {".gz": gzip.open, ".bz2": bz2.open, ".xz": lzma.open}.get(suffix)
    if opener is None:
        return osm
    target = work / "input.osm"
    try:
        with opener(osm, "rb") as src, target.open("wb") as dst:
            shutil.copyfileobj(src, dst)
    except (OSError, EOFError, lzma.LZMAError) as exc:
        raise ScenarioError(f"cannot decompress {osm}: {exc}; check the file") from None
    return target


_MAGIC: Final = ((b"\x1f\x8b", "gzip", ".gz"), (b"BZh", "bzip2", ".bz2"),
                 (b"\xfd7zXZ\x00", "xz", ".xz"))  # fmt: skip


def _compression_of(path: Path) -> tuple[str, str] | None:
    """(name, suffix) of the compression ``path``'s first bytes show, if any."""
    with path.open("rb") as handle:
        head = handle.read(6)
    return next(((name, suffix) for magic, name, suffix in _MAGIC if head.startswith(magic)), None)


@dataclass(frozen=True)
class _OsmCensus:
    signal_nodes: int
    dropped_ways: dict[str, int]


def _osm_census(plain: Path, shown: Path, dropped_kinds: frozenset[str] | set[str]) -> _OsmCensus:
    """Check that the file is OSM XML with signals; count the ways the build will drop."""
    signals = 0
    dropped: Counter[str] = Counter()
    hint = "export the area from openstreetmap.org or use `crosslight scenario fetch`"
    try:
        with plain.open("rb") as handle:
            events = ET.iterparse(handle, events=("start", "end"))
            _, first = next(events)
            if first.tag != "osm":
                raise ScenarioError(f"{shown} is not OSM XML (root element <{first.tag}>): {hint}")
            for event, elem in events:
                if event != "end" or elem.tag not in ("node", "way"):
                    continue
                tags = {t.get("k"): t.get("v") for t in elem.iter("tag")}
                highway = tags.get("highway")
                if elem.tag == "node" and highway == "traffic_signals":
                    signals += 1
                elif elem.tag == "way" and highway in dropped_kinds:
                    dropped[str(highway)] += 1
                elem.clear()
    except ET.ParseError as exc:
        packed = _compression_of(plain)
        if packed:
            raise ScenarioError(
                f"{shown} is {packed[0]}-compressed but not named so: rename it "
                f"{shown.name}{packed[1]} (or decompress it)"
            ) from None
        raise ScenarioError(f"{shown} is not OSM XML ({exc}): {hint}") from None
    except StopIteration:
        raise ScenarioError(f"{shown} is empty: {hint}") from None
    except OSError as exc:
        raise ScenarioError(f"cannot read {shown}: {exc}") from None
    if signals == 0:
        raise ScenarioError(
            f"{shown} has no traffic signals (no node tagged highway=traffic_signals): "
            "choose an area with signalised intersections"
        )
    return _OsmCensus(signals, dict(dropped))


def _netconvert_args(
    osm: Path,
    out: Path,
    remove_types: list[str],
    timings: SignalTimings | None,
    largest_part: bool,
    extra: Sequence[str] = (),
) -> list[str]:
    args = [
        "--osm-files", str(osm), "-o", str(out),
        "--geometry.remove", "--roundabouts.guess", "--ramps.guess",
        "--junctions.join", "--tls.guess-signals", "--tls.join",
        # Sidewalks wherever the typemap lets pedestrians walk (not on motorways and trunks),
        # whatever the speed limit: US arterials above 50 km/h have sidewalks and crosswalks.
        "--sidewalks.guess.from-permissions", "--crossings.guess",
        "--output.street-names", "--no-turnarounds.except-deadend",
    ]  # fmt: skip
    if remove_types:
        args += ["--remove-edges.by-type", ",".join(remove_types)]
    if largest_part:
        args += ["--keep-edges.components", "1"]
    if timings is not None:
        args += [
            "--tls.yellow.time", str(timings.yellow_s),
            "--tls.allred.time", str(timings.all_red_s),
            "--tls.crossing-min.time", str(timings.crossing_walk_s),
            "--tls.crossing-clearance.time", str(timings.crossing_clearance_s),
        ]  # fmt: skip
    return args + list(extra)


def _run_netconvert(
    osm: Path,
    out: Path,
    remove_types: list[str],
    *,
    timings: SignalTimings | None,
    largest_part: bool,
    shown: Path,
    extra: Sequence[str] = (),
) -> str:
    try:
        return run_tool(
            "netconvert",
            _netconvert_args(osm, out, remove_types, timings, largest_part, extra),
            cwd=out.parent,
            what=f"converting {shown.name} to a SUMO network",
        )
    except CrosslightError as exc:
        raise ScenarioError(f"{exc}; check that {shown.name} is a complete OSM export") from None


def _join_walk_parts(
    plain: Path,
    net: Path,
    remove: list[str],
    timings: SignalTimings,
    *,
    shown: Path,
    side: Sequence[str] = (),
) -> tuple[WalkNetwork, str]:
    """Add to ``net`` the crosswalks that join cut-off parts of its walk network.

    Where parts meet at an unsignalised junction, the crosswalks netconvert guesses there with
    no speed threshold are declared in a connection file (``walk-links.con.xml``, kept with the
    scenario) and ``net`` is converted once more with it (``netconvert -s``: at load time of
    the OSM pass, ramp guessing has not yet named the edges they cross).
    """
    root = _parse_net(net)
    before = walk_parts(root)
    if not before.islands:
        return WalkNetwork(), ""
    junctions = junctions_joining_parts(root, before)
    unlimited = net.with_name("walk-probe.net.xml")
    extra = ["--crossings.guess.speed-threshold", str(_NO_SPEED_THRESHOLD_MPS), *side]
    _run_netconvert(plain, unlimited, remove, timings=timings, largest_part=True, shown=shown,
                    extra=extra)  # fmt: skip
    known = set(crossings_at(root, junctions))
    wanted = [c for c in crossings_at(_parse_net(unlimited), junctions) if c not in known]
    unlimited.unlink(missing_ok=True)
    if not wanted:
        parts = len(before.parts)
        cut_off = before.sidewalk_edges_outside_main()
        return WalkNetwork(parts, 0, parts, cut_off), ""
    # only the new ones: netconvert keeps the crossings it loads with the network, and one
    # declared again is an error ("Crossing with edges ... already exists at node")
    links = write_crossings(net.with_name(WALK_LINKS_NAME), wanted)
    joined = net.with_name("walk-joined.net.xml")
    try:
        log = run_tool(
            "netconvert",
            ["-s", str(net), "--connection-files", str(links), "-o", str(joined),
             "--output.street-names", "--no-turnarounds.except-deadend"],
            cwd=net.parent,
            what=f"adding {len(wanted)} crosswalks to the walk network of {shown.name}",
        )  # fmt: skip
    except CrosslightError as exc:
        raise ScenarioError(f"{exc}; please report this with the OSM file") from None
    joined.replace(net)
    after = walk_parts(_parse_net(net))
    walk = WalkNetwork(
        parts=len(after.parts),
        crossings_added=len(wanted),
        parts_before=len(before.parts),
        sidewalk_edges_cut_off=after.sidewalk_edges_outside_main(),
    )
    return walk, log


# --------------------------------------------------------------------------- measuring


@dataclass(frozen=True)
class _NetFacts:
    """What the build needs to know about a converted network, read with ElementTree."""

    edges: int
    tls_ids: tuple[str, ...]
    crossings: int
    signalised_crossings: int
    longest_signalised_crossing_m: float
    fastest_signal_approach_mps: float
    worst_clearance_ratio_s: float  # max over signals of (W + L) / slowest approach speed


def _is_vehicle_lane(lane: ET.Element) -> bool:
    return is_vehicle_lane(lambda vclass: lane_allows(lane, vclass))


def _net_facts(net: Path) -> _NetFacts:
    root = _parse_net(net)
    edges = [e for e in root.iter("edge") if e.get("function") is None]
    tls_ids = tuple(sorted(tl.get("id", "") for tl in root.iter("tlLogic")))
    crossing_len = {
        e.get("id", ""): max(float(ln.get("length", "0")) for ln in e.iter("lane"))
        for e in root.iter("edge")
        if e.get("function") == "crossing"
    }
    signalised = {
        c.get("to", "")
        for c in root.iter("connection")
        if c.get("tl") is not None and c.get("to", "") in crossing_len
    }
    signal_nodes = signal_junctions(root)
    speeds: dict[str, list[float]] = {}
    for edge in edges:
        to = edge.get("to", "")
        if to in signal_nodes:
            lanes = [ln for ln in edge.iter("lane") if _is_vehicle_lane(ln)]
            speeds.setdefault(to, []).extend(float(ln.get("speed", "13.89")) for ln in lanes)
    fastest = max((max(v) for v in speeds.values() if v), default=13.89)
    worst = 0.0
    for node_id, node in signal_nodes.items():
        node_speeds = [v for v in speeds.get(node_id, []) if v > 0]
        if node_speeds:
            worst = max(worst, red_clearance_ratio_s(_width_m(node), min(node_speeds)))
    return _NetFacts(
        edges=len(edges),
        tls_ids=tls_ids,
        crossings=len(crossing_len),
        signalised_crossings=len(signalised),
        longest_signalised_crossing_m=max((crossing_len[c] for c in signalised), default=0.0),
        fastest_signal_approach_mps=fastest,
        worst_clearance_ratio_s=worst,
    )


def _parse_net(net: Path) -> ET.Element:
    try:
        return ET.parse(net).getroot()
    except (ET.ParseError, OSError) as exc:
        raise ScenarioError(f"netconvert wrote an unreadable network {net}: {exc}") from None


def _width_m(junction: ET.Element) -> float:
    """The junction's widest extent: the distance a clearing vehicle must cover (all-red)."""
    points = []
    for pair in (junction.get("shape") or "").split():
        x, _, y = pair.partition(",")
        points.append((float(x), float(y)))
    return max((math.dist(a, b) for a in points for b in points), default=0.0)


def _timings(facts: _NetFacts) -> SignalTimings:
    """Yellow, all-red and pedestrian times (docs/safety.md); see the module docstring."""
    # whole seconds, rounded up after clamping to MUTCD's integer bounds (the same as before)
    yellow = math.ceil(ite_yellow_s(facts.fastest_signal_approach_mps) - 1e-9)
    low, high = ALL_RED_RANGE_S
    all_red = math.ceil(min(high, max(low, facts.worst_clearance_ratio_s)) - 1e-9)
    clearance = math.ceil(ped_clearance_s(facts.longest_signalised_crossing_m) - 1e-9)
    return SignalTimings(
        yellow_s=yellow,
        all_red_s=all_red,
        crossing_walk_s=WALK_S,
        crossing_clearance_s=max(clearance, _SUMO_MIN_CLEARANCE_S),
    )


_CROSSING_ID = re.compile(r"^:.+_c\d+$")  # SUMO names crossings ":JUNCTION_cN"
_QUOTED = re.compile(r"'[^']*'")
_NUMBER = re.compile(r"-?\d+(?:\.\d+)?")


def _warning_kinds(log: str) -> tuple[list[str], int]:
    """netconvert's warnings: the first line of each kind, and how many there were."""
    first: dict[str, str] = {}
    count = 0
    for line in log.splitlines():
        if not line.startswith("Warning:") or "total messages of type" in line:
            continue
        count += 1
        text = line.removeprefix("Warning:").strip()
        first.setdefault(_NUMBER.sub("#", _QUOTED.sub("'%'", text)), text)
    return list(first.values()), count


def _unserved_crossings(net: Path) -> list[str]:
    """Signalised crossings that never get WALK in the static program (a netconvert limit)."""
    root = _parse_net(net)
    green: dict[str, set[int]] = {}
    for tl in root.iter("tlLogic"):
        served: set[int] = set()
        for phase in tl.iter("phase"):
            served.update(i for i, s in enumerate(phase.get("state", "")) if s in "Gg")
        green[tl.get("id", "")] = served
    out = []
    for conn in root.iter("connection"):
        tl_id, index, source = conn.get("tl"), conn.get("linkIndex"), conn.get("to", "")
        if tl_id is None or index is None or not _CROSSING_ID.match(source):
            continue
        if int(index) not in green.get(tl_id, set()):
            out.append(f"crossing {source} of traffic light {tl_id} never gets WALK in its program")
    return sorted(set(out))


def _shape_counts(net: Path) -> dict[str, int]:
    try:
        model = build_network_model(net)
    except NetworkError as exc:
        raise ScenarioError(f"the built network cannot be modelled: {exc}") from None
    counts = Counter(inter.shape.value for inter in model.intersections.values())
    return {shape: counts.get(shape, 0) for shape in ("+", "T", "other")}


def _entry_lanes(net: Path) -> int:
    """Vehicle lanes on edges that start at the fringe (no way in except the reverse edge)."""
    root = _parse_net(net)
    vehicle_edges = [
        e
        for e in root.iter("edge")
        if e.get("function") is None and any(_is_vehicle_lane(ln) for ln in e.iter("lane"))
    ]
    into: dict[str, list[ET.Element]] = {}
    for edge in vehicle_edges:
        into.setdefault(edge.get("to", ""), []).append(edge)
    lanes = 0
    for edge in vehicle_edges:
        feeders = [e for e in into.get(edge.get("from", ""), []) if e.get("from") != edge.get("to")]
        if not feeders:
            lanes += sum(1 for ln in edge.iter("lane") if _is_vehicle_lane(ln))
    return lanes


def _rule_of_thumb_peak(entry_lanes: int, signals: int) -> float:
    level = min(PEAK_PER_ENTRY_LANE * entry_lanes, PEAK_PER_SIGNAL * signals)
    return float(max(PEAK_MIN, round(level, -1)))


# --------------------------------------------------------------------------- stored scenarios


@dataclass
class OsmScenario:
    """A built OSM scenario: its network, demand settings and cached trips (a ScenarioSource)."""

    name: str
    description: str
    folder: Path
    profile: HourlyProfile
    window: DemandWindow
    peak_veh_per_hour: float
    seed: int = 1
    attribution: str = ATTRIBUTION

    @property
    def network_description(self) -> str:
        return self.description  # the build's description names the area, not its demand

    def network(self) -> Path:
        net = self.folder / NET_NAME
        if not net.is_file():
            raise ScenarioError(
                f"scenario {self.name!r} has no network at {net}: rebuild it with "
                "`crosslight scenario build`"
            )
        return net

    def content_key(self) -> str:
        # the manifest holds the demand settings (a rebuild with another peak differs)
        return files_key(self.network(), self.folder / MANIFEST)

    def report(self) -> BuildReport:
        return BuildReport.from_json(_read_manifest(self.folder)["report"])

    def rates(self, demand: DemandSpec) -> list[float]:
        """Vehicle insertions per hour for each 15-min slice of ``demand``'s window."""
        window = DemandWindow(self.window.start_s, demand.duration_s)
        check_window_has_demand(self.profile, window)
        return slice_rates(self.profile, window, self.peak_veh_per_hour * demand.scale)

    def trip_seed(self, demand: DemandSpec) -> int:
        # The build's seed shifts every demand seed, so two builds can differ on purpose.
        return demand.seed + (self.seed - 1) * 10007

    def materialise(self, demand: DemandSpec) -> Scenario:
        net = self.network()
        key = params_key(
            {
                "shares": self.profile.shares,
                "start": self.window.start_s,
                "peak": self.peak_veh_per_hour,
                "seed": self.seed,
                "format": FORMAT_VERSION,
            }
        )
        folder = self.folder / "demand" / f"{demand.key()}-{key}"
        routes = write_demand(
            net, folder, self.rates(demand), demand.duration_s, self.trip_seed(demand),
            demand.ped_rate.ratio,
        )  # fmt: skip
        start = self.window.start_s
        return Scenario(
            name=self.name,
            net_file=net,
            route_files=routes,
            begin_s=0,
            duration_s=demand.duration_s,
            demand=demand,
            description=(
                f"{self.description}; demand {self.profile.name} from "
                f"{_clock(start)}, peak {self.peak_veh_per_hour:g} "
                f"veh/h x {demand.scale:g}, pedestrians {demand.ped_rate.value}"
            ),
            attribution=self.attribution,
            vehicles_only=False,
            clock_start_s=start,
        )


def _read_manifest(folder: Path) -> dict[str, Any]:
    path = folder / MANIFEST
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError) as exc:
        raise ScenarioError(
            f"scenario manifest {path} is unreadable ({exc}): rebuild it with "
            "`crosslight scenario build`"
        ) from None
    if not isinstance(data, dict):
        raise ScenarioError(f"scenario manifest {path} is not a JSON object: rebuild the scenario")
    return data


def load_built_scenario(name: str) -> OsmScenario | None:
    """The scenario ``name`` stored by the user, or None if nothing was built under that name."""
    if not _NAME.match(name):
        return None
    return load_stored_scenario(scenarios_dir() / name, name)


def load_stored_scenario(folder: Path, name: str) -> OsmScenario | None:
    """The scenario built into ``folder`` (by ``build_osm_scenario``), or None if there is none."""
    if not (folder / MANIFEST).is_file():
        return None
    data = _read_manifest(folder)
    try:
        if data.get("kind") != "osm" or data.get("format") != FORMAT_VERSION:
            raise KeyError("kind/format")
        profile = data["profile"]
        window = data["window"]
        return OsmScenario(
            name=name,
            description=str(data.get("description", "")),
            folder=folder,
            profile=HourlyProfile(tuple(float(v) for v in profile["shares"]), profile["name"]),
            window=DemandWindow(int(window["start_s"]), int(window["duration_s"])),
            peak_veh_per_hour=float(data["peak_veh_per_hour"]),
            seed=int(data.get("seed", 1)),
            attribution=str(data.get("attribution", ATTRIBUTION)),
        )
    except (KeyError, TypeError, ValueError) as exc:
        raise ScenarioError(
            f"scenario manifest {folder / MANIFEST} is incomplete ({exc}): rebuild it with "
            "`crosslight scenario build`"
        ) from None


def list_built_scenarios() -> list[str]:
    """Names of the scenarios stored under ``cache_root()/scenarios``."""
    root = scenarios_dir()
    if not root.is_dir():
        return []
    return sorted(
        p.name for p in root.iterdir() if p.is_dir() and not p.name.startswith(".")
        and (p / MANIFEST).is_file()
    )  # fmt: skip

"""The user's own vehicle demand on any scenario's network: SUMO route files (``--routes``) or
edge counts per interval (``--counts``) turned into routes by SUMO's ``routeSampler.py``.

Pedestrians come from the user's route files when they hold any person; otherwise they are
generated as for the built-in scenarios, at the pedestrian rate's ratio of the vehicle
departures of every 15-minute slice (high 1:1, medium 3:5, low 1:10,
:mod:`crosslight.scenarios.demand`). Times are SUMO seconds: the simulated day is
``[0, duration)`` and departures after it are never inserted, unless no vehicle departs in
it at all: then the day starts at the first vehicle's departure (whole seconds), as for
route files written in seconds of the day (7:00 is 25,200 s).

The counts file is a CSV with a header and one row per counted edge and interval::

    begin,end,edge,count
    0,900,A0B0,120
    0,900,B1B0,80
    900,1800,A0B0,150

(``begin``/``end`` in seconds, ``edge`` an edge id of the network, ``count`` vehicles entering
the edge in that interval). routeSampler draws routes from random candidate routes of the
network until the counts are met as closely as it can.
"""

from __future__ import annotations

import csv
import hashlib
import shutil
import tempfile
import xml.etree.ElementTree as ET
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Any, Final, NamedTuple

from crosslight.errors import ConfigError
from crosslight.files import give_default_folder_mode
from crosslight.scenarios.base import (
    COMPLETE_MARKER,
    DemandSpec,
    Scenario,
    ScenarioSource,
    cache_complete,
    cache_root,
    mark_complete,
    params_key,
)
from crosslight.scenarios.demand import SLICE_S, pedestrian_trips
from crosslight.scenarios.profile import other_separator
from crosslight.scenarios.routes import (
    PERSON_TAGS,
    VEHICLE_TAGS,
    departure_times,
    open_route_file,
    sumo_seconds,
)
from crosslight.sim.sumo_home import run_tool

COUNT_COLUMNS = ("begin", "end", "edge", "count")


def _digest(paths: Iterable[Path]) -> str:
    h = hashlib.sha256()
    for path in paths:
        h.update(path.read_bytes())
    return h.hexdigest()[:8]


@dataclass(frozen=True)
class UserDemand:
    """The user's vehicle demand: route files, or an edge-counts CSV (not both)."""

    routes: tuple[Path, ...] = ()
    counts: Path | None = None
    _key: str = field(default="", compare=False, repr=False)

    def __post_init__(self) -> None:
        if bool(self.routes) == (self.counts is not None):
            raise ConfigError("give either --routes FILE... or --counts CSV, not both")
        files = (*self.routes, *((self.counts,) if self.counts is not None else ()))
        resolved = []
        for path in files:
            if not Path(path).is_file():
                raise ConfigError(f"demand file {path} not found")
            resolved.append(Path(path).resolve())
        twice = next((p for k, p in enumerate(resolved) if p in resolved[:k]), None)
        if twice is not None:
            raise ConfigError(f"demand file {twice} is given twice: give each file once")
        object.__setattr__(self, "routes", tuple(resolved[: len(self.routes)]))
        if self.counts is not None:
            object.__setattr__(self, "counts", resolved[-1])
        object.__setattr__(self, "_key", _digest(resolved))

    @classmethod
    def from_options(
        cls, routes: Sequence[str | Path] | None = None, counts: str | Path | None = None
    ) -> UserDemand | None:
        """From ``--routes`` (repeated or comma-separated) and ``--counts``; ``None`` if
        neither was given."""
        files = [Path(p.strip()) for r in routes or () for p in str(r).split(",") if p.strip()]
        if not files and counts is None:
            return None
        return cls(tuple(files), Path(counts) if counts is not None else None)

    @property
    def key(self) -> str:
        """A short hash of the files' contents: part of the run id and the cache key."""
        return self._key

    @cached_property
    def holds_persons(self) -> bool:
        """The route files hold persons (``<person>``, ``<personFlow>``): they are then the
        pedestrians, and none are generated (:attr:`PedRate.FILES`)."""
        return bool(self.routes) and bool(_scan_route_files(self.routes).persons)

    def describe(self) -> dict[str, Any]:
        return {
            "routes": [str(p) for p in self.routes],
            "counts": str(self.counts) if self.counts else None,
            "key": self.key,
        }

    def text(self) -> str:
        if self.counts is not None:
            return f"vehicles from edge counts {self.counts.name} (routeSampler)"
        return f"demand from route files {', '.join(p.name for p in self.routes)}"


def with_user_demand(source: ScenarioSource, demand: UserDemand | None) -> ScenarioSource:
    """``source`` itself, or its network with the user's demand."""
    return source if demand is None else UserDemandSource(source, demand)


class UserDemandSource:
    """A scenario's network with the user's vehicle demand (module docstring)."""

    def __init__(self, base: ScenarioSource, demand: UserDemand) -> None:
        self.base = base
        self.demand = demand
        self.name = base.name
        self.network_description = base.network_description
        # the base's own demand is replaced: only its network is described
        self.description = f"{base.network_description}; {demand.text()}"

    @property
    def attribution(self) -> str:
        return self.base.attribution

    def network(self) -> Path:
        return self.base.network()

    def content_key(self) -> str:
        return params_key({"base": self.base.content_key(), "demand": self.demand.key})

    def materialise(self, demand: DemandSpec) -> Scenario:
        net = self.network()
        key = params_key({"net": str(net), "demand": self.content_key()})
        folder = cache_root() / "user-demand" / key
        out = folder / f"{demand.ped_rate.value}-s{demand.seed}-d{demand.duration_s}"
        routes, begin, has_persons, places = _materialise(net, out, self.demand, demand)
        peds = "persons from the route files" if has_persons else (
            f"pedestrians at {demand.ped_rate.value} ({demand.ped_rate.ratio:g} per vehicle)"
        )  # fmt: skip
        window = f"; from the first departure, {begin:,} s" if begin else ""
        place_files = tuple(p for p in routes if p in places.files)  # additional files to SUMO
        return Scenario(
            name=self.name,
            net_file=net,
            route_files=tuple(p for p in routes if p not in place_files),
            additional_files=place_files,
            junction_taz=places.junction_trips,
            begin_s=begin,
            duration_s=demand.duration_s,
            demand=demand,
            description=f"{self.description}; {peds}{window}",
            attribution=self.attribution,
            vehicles_only=demand.ped_rate.ratio == 0 and not has_persons,
        )


class _Materialised(NamedTuple):
    route_files: tuple[Path, ...]
    begin_s: int  # the day's first second (window_begin)
    has_persons: bool  # the user's route files hold persons (then no pedestrians are made)
    places: _PlaceUse  # the files defining zones and stops, and whether trips start at junctions


def _materialise(net: Path, out: Path, user: UserDemand, spec: DemandSpec) -> _Materialised:
    """The route files of one (demand, pedestrian rate, seed, duration), built once; the
    vehicle files are read once for their departures."""
    vehicles = out / "vehicles.rou.xml"
    pedestrians = out / "pedestrians.rou.xml"

    def result(scan: _Scan) -> _Materialised:
        own = user.routes if user.routes else (vehicles,)
        files = (*own, *((pedestrians,) if pedestrians.exists() else ()))
        begin = _begin_of(scan.vehicles, spec.duration_s)
        return _Materialised(files, begin, bool(scan.persons), scan.places)

    if cache_complete(out):
        return result(_scan_route_files(user.routes if user.routes else (vehicles,)))
    out.parent.mkdir(parents=True, exist_ok=True)
    work = Path(tempfile.mkdtemp(prefix=".gen-", dir=out.parent))
    give_default_folder_mode(work)
    try:
        if user.counts is not None:
            sample_counts(net, user.counts, work / vehicles.name, spec.seed)
            vehicle_files: tuple[Path, ...] = (work / vehicles.name,)
        else:
            vehicle_files = user.routes
        # the sampled vehicles of counts hold no person: persons only come from route files
        scan = _scan_route_files(vehicle_files)
        vehicle_times, person_times = scan.vehicles, scan.persons
        if not vehicle_times:
            raise ConfigError(_no_vehicles(user, bool(person_times)))
        if spec.ped_rate.ratio > 0 and not person_times:
            begin = _begin_of(vehicle_times, spec.duration_s)
            rates = _rates_of(vehicle_times, spec.duration_s, begin)
            if sum(rates) > 0:
                ped = [r * spec.ped_rate.ratio for r in rates]
                pedestrian_trips(
                    net, work / pedestrians.name, ped, spec.duration_s, spec.seed, begin_s=begin
                )
        mark_complete(work)
        try:
            work.rename(out)
        except OSError:
            if not (out / COMPLETE_MARKER).exists():  # not another process's finished copy
                raise
    finally:
        if work.exists():
            shutil.rmtree(work, ignore_errors=True)
    return result(scan)


# what SUMO reads only from an additional file: zones and the places vehicles stop at
_PLACE_TAGS: Final = frozenset(
    {"taz", "busStop", "trainStop", "containerStop", "parkingArea", "chargingStation"}
)


# what an <additional> (or <tazs>) file given as --routes may hold: demand, as SUMO's route
# files do (SUMO loads such a file as route file, with a warning about its root element), and
# the places of _PLACE_TAGS (a file defining some is given to SUMO as an additional file)
_DEMAND_TAGS: Final = frozenset(
    {"vType", "vTypeDistribution", "route", "routeDistribution", "vehicle", "trip", "flow",
     "person", "personFlow", "container", "containerFlow", "interval", *_PLACE_TAGS}
)  # fmt: skip

# signal programs and their switching (WAUT), which belong in the network, not in --routes
_PROGRAM_TAGS: Final = frozenset({"tlLogic", "WAUT", "wautJunction"})

# the attributes of route-file elements that name edges (space-separated where several)
_EDGE_ATTRIBUTES: Final = ("edges", "from", "to", "via")


def check_route_files(net: Path, user: UserDemand | None) -> None:
    """Refuse, before any work, route files that cannot run on ``net``: not readable, not
    SUMO routes, naming an edge the network does not have, out of departure order (SUMO
    would drop part of the demand), or holding no vehicle. What a
    run would otherwise learn from SUMO's start (or from an empty day), one run at a time."""
    if user is None or not user.routes:
        return
    scan = _scan_route_files(user.routes, net)
    if not scan.vehicles:
        raise ConfigError(_no_vehicles(user, bool(scan.persons)))


def _edge_ids(net: Path) -> set[str]:
    edges: set[str] = set()
    for _event, elem in ET.iterparse(net):
        if elem.tag == "edge":
            edges.add(elem.get("id", ""))
        elem.clear()
    return edges


def _no_vehicles(user: UserDemand, has_persons: bool) -> str:
    if user.counts is not None:
        return (
            f"edge counts {user.counts} gave no vehicle (routeSampler found no route for "
            "them): check the counts' edges and intervals"
        )
    names = ", ".join(p.name for p in user.routes)
    held = "only persons" if has_persons else "no vehicle, trip or flow"
    return (
        f"route files {names} hold {held}: give vehicle demand too "
        "(--routes vehicles.rou.xml,persons.rou.xml)"
    )


class _Scan(NamedTuple):
    vehicles: list[float]  # departure times, flows expanded
    persons: list[float]
    places: _PlaceUse  # zones, stops and junction trips


def _scan_route_files(paths: Iterable[Path], net: Path | None = None) -> _Scan:
    """The departure times of the vehicles and of the persons in ``paths``, flows expanded,
    in one reading of each file, which also refuses a file that is not readable XML or not
    a SUMO ``<routes>`` file and, with ``net``, one naming an edge ``net`` does not have,
    one out of departure order (:class:`_DepartOrder`), or a vehicle type or zone no file
    defines."""
    edges = _edge_ids(net) if net is not None else None
    vehicles: list[float] = []
    persons: list[float] = []
    use = _DemandUse()
    files = list(paths)
    for path in files:
        try:
            _scan_route_file(
                path, edges, net.name if net is not None else "", vehicles, persons, use
            )
        except ET.ParseError as exc:
            raise ConfigError(f"route file {path}: not readable XML ({exc})") from None
        except (OSError, EOFError) as exc:  # gzip.BadGzipFile is an OSError
            raise ConfigError(
                f"route file {path}: cannot read it ({exc}); give the plain XML or a complete "
                "gzip-compressed file"
            ) from None
    if net is not None:  # the check before any run: a type or zone no file defines
        use.types.check(files)
        use.places.check(files)
    return _Scan(vehicles, persons, use.places)


# the vehicle types SUMO defines itself (a vehicle, person or container may name them)
_SUMO_TYPES: Final = frozenset(
    {"DEFAULT_VEHTYPE", "DEFAULT_PEDTYPE", "DEFAULT_BIKETYPE", "DEFAULT_CONTAINERTYPE",
     "DEFAULT_TAXITYPE", "DEFAULT_RAILTYPE"}
)  # fmt: skip
_TYPE_DEFINITIONS: Final = ("vType", "vTypeDistribution")


@dataclass
class _TypeUse:
    """The vehicle types the route files define, and the first user of each type named."""

    defined: set[str] = field(default_factory=set)
    used: dict[str, tuple[Path, str]] = field(default_factory=dict)  # type -> (file, owner)

    def note(self, path: Path, elem: ET.Element) -> None:
        if elem.tag in _TYPE_DEFINITIONS:
            self.defined.add(elem.get("id", ""))
        elif (kind := elem.get("type")) and (elem.tag in VEHICLE_TAGS or elem.tag in PERSON_TAGS):
            self.used.setdefault(kind, (path, f"{elem.tag} {elem.get('id')!r}"))

    def check(self, files: Sequence[Path]) -> None:
        for kind, (path, owner) in self.used.items():
            if kind not in self.defined and kind not in _SUMO_TYPES:
                names = ", ".join(p.name for p in files)
                raise ConfigError(
                    f"route file {path.name}: vehicle type {kind!r} ({owner}) is defined in "
                    f"none of {names}: give the file with its <vType> too, before the routes "
                    "(--routes types.add.xml,routes.rou.xml)"
                )


_ORDERED_TAGS: Final = (*VEHICLE_TAGS, *PERSON_TAGS, "container", "containerFlow")


@dataclass
class _DepartOrder:
    """SUMO's rule for a route file read ahead in time: a vehicle, flow or person departing
    before the latest departure above it in the file is dropped with a warning (``Route file
    should be sorted by departure time, ignoring ...``), which crosslight's SUMO does not
    print. A departure of a public transport line (``line=``) does not move the latest one,
    as SUMO reads those in advance; one at no time of its own (``triggered``) is never
    dropped. Each file is read on its own, so the order counts within a file."""

    path: Path
    latest: tuple[float, str] | None = None  # (seconds, what departed then)

    def note(self, elem: ET.Element) -> None:
        if elem.tag not in _ORDERED_TAGS:
            return
        given = elem.get("begin" if elem.tag.endswith(("flow", "Flow")) else "depart")
        if given is None:  # a flow from the simulation's begin: left to SUMO
            return
        try:
            depart = sumo_seconds(given)
        except ValueError:
            return  # triggered, containerTriggered, now, ...
        what = f"{elem.tag} {elem.get('id')!r}"
        if self.latest is not None and depart < self.latest[0]:
            raise ConfigError(
                f"route file {self.path.name}: {what} departs at {depart:g} s after "
                f"{self.latest[1]} at {self.latest[0]:g} s, and SUMO drops every departure "
                "earlier than one above it in the file: sort it by departure time, e.g. "
                f"python $SUMO_HOME/tools/route/sort_routes.py {self.path} -o sorted.rou.xml"
            )
        if not elem.get("line"):
            self.latest = (depart, what)


_TAZ_REFERENCES: Final = ("fromTaz", "toTaz")
_JUNCTION_REFERENCES: Final = ("fromJunction", "toJunction", "viaJunctions")


@dataclass
class _PlaceUse:
    """Traffic assignment zones (``<taz>``, e.g. od2trips' districts) the files define and
    the trips that name them, the files that define places SUMO reads only from additional
    files (zones, bus stops, parking areas, charging stations), and whether a trip starts or
    ends at a junction (``fromJunction``, which SUMO runs only with ``--junction-taz``)."""

    defined: set[str] = field(default_factory=set)
    files: list[Path] = field(default_factory=list)  # the files defining places, in order
    used: dict[str, tuple[Path, str]] = field(default_factory=dict)  # zone -> (file, owner)
    junction_trips: bool = False
    with_demand: set[Path] = field(default_factory=set)  # files holding vehicles or persons

    def note(self, path: Path, elem: ET.Element) -> None:
        if elem.tag in _PLACE_TAGS:
            if elem.tag == "taz":
                self.defined.add(elem.get("id", ""))
            if path not in self.files:
                self.files.append(path)
            return
        if elem.tag in VEHICLE_TAGS or elem.tag in PERSON_TAGS:
            self.with_demand.add(path)
        for attribute in _TAZ_REFERENCES:
            if zone := elem.get(attribute):
                self.used.setdefault(zone, (path, f"{elem.tag} {elem.get('id')!r}"))
        if any(elem.get(attribute) for attribute in _JUNCTION_REFERENCES):
            self.junction_trips = True

    def check(self, files: Sequence[Path]) -> None:
        for path in self.files:
            if path in self.with_demand:  # SUMO reads zones from an additional file
                raise ConfigError(
                    f"route file {path.name} defines places SUMO reads from an additional "
                    "file (zones, stops, parking areas) and holds vehicles or persons too: "
                    "give the places in a file of their own "
                    "(--routes stops.add.xml,trips.rou.xml)"
                )
        for zone, (path, owner) in self.used.items():
            if zone not in self.defined:
                names = ", ".join(p.name for p in files)
                raise ConfigError(
                    f"route file {path.name}: zone {zone!r} ({owner}) is defined in none of "
                    f"{names}: give the file with its <taz> elements too "
                    "(--routes districts.taz.xml,trips.rou.xml)"
                )


# SUMO's id spaces among a route file's top-level elements, as SUMO 1.28 refuses a second
# id ("Another vehicle type (or distribution) with the id ... exists"): a trip is a vehicle,
# distributions share their kind's; flows, persons and the rest have their own
_ID_SPACE: Final = {
    "trip": "vehicle",
    "vTypeDistribution": "vType",
    "routeDistribution": "route",
}


@dataclass
class _IdUse:
    """The ids of the route files' top-level elements (vehicles, flows, routes, types,
    persons, zones, ...): SUMO refuses to start on a second one of the same kind, so every
    run of a study would fail alike."""

    seen: dict[tuple[str, str], Path] = field(default_factory=dict)  # (space, id) -> file

    def note(self, path: Path, elem: ET.Element) -> None:
        ident = elem.get("id")
        if ident is None:
            return
        key = (_ID_SPACE.get(elem.tag, elem.tag), ident)
        first = self.seen.get(key)
        if first is None:
            self.seen[key] = path
        else:
            where = f"twice in {path}" if first == path else f"in {first} and in {path}"
            raise ConfigError(
                f"route files: {elem.tag} {ident!r} is defined {where}, and SUMO does not "
                "start with two of the same id: give each file once, or give the "
                "elements ids of their own"
            )


@dataclass
class _DemandUse:
    """What the route files define and name: vehicle types, zones and stops (every element,
    :meth:`note`), and the ids of the top-level elements (``ids``, noted by the check before
    any run)."""

    types: _TypeUse = field(default_factory=_TypeUse)
    places: _PlaceUse = field(default_factory=_PlaceUse)
    ids: _IdUse = field(default_factory=_IdUse)

    def note(self, path: Path, elem: ET.Element) -> None:
        self.types.note(path, elem)
        self.places.note(path, elem)


def _scan_route_file(
    path: Path,
    edges: set[str] | None,  # the network's, to check the file's edges against (None: no check)
    net_name: str,
    vehicles: list[float],
    persons: list[float],
    use: _DemandUse,
) -> None:
    owner = ""  # the vehicle, person or route an element belongs to, for the message
    root: str | None = None
    depth = 0
    order = _DepartOrder(path) if edges is not None else None  # the check before any run
    with open_route_file(path) as xml:
        for event, elem in ET.iterparse(xml, events=("start", "end")):
            if event == "start":
                depth += 1
                if root is None:
                    root = elem.tag
                    if root not in ("routes", "additional", "tazs"):
                        raise ConfigError(
                            f"route file {path}: expected a SUMO <routes> file, found <{elem.tag}>"
                        )
                elif root != "routes" and depth == 2 and elem.tag not in _DEMAND_TAGS:
                    if elem.tag in _PROGRAM_TAGS:  # the user's own signal timing plans
                        raise ConfigError(
                            f"route file {path}: <{elem.tag}> is a signal program, not "
                            "demand; programs go into the network: netconvert -s NET "
                            f"--tllogic-files {path.name} -o NEW.net.xml, then --scenario "
                            "NEW.net.xml (sumo-static runs the last program the file gives "
                            "a light)"
                        )
                    raise ConfigError(
                        f"route file {path}: <{elem.tag}> is not demand; --routes files are loaded "
                        "as SUMO route files (vehicle types, routes, vehicles and persons) or, "
                        "defining zones and stops, as additional files: give a file with only "
                        "those, or leave it out"
                    )
                if elem.get("id"):
                    owner = f" ({elem.tag} {elem.get('id')!r})"
                use.note(path, elem)
                if depth == 2 and order is not None:  # the check before any run
                    order.note(elem)
                    use.ids.note(path, elem)
                continue
            depth -= 1
            if edges is not None:
                for attribute in _EDGE_ATTRIBUTES:
                    for edge in (elem.get(attribute) or "").split():
                        if edge not in edges:
                            raise ConfigError(
                                f"route file {path.name}: edge {edge!r}{owner} is not in the "
                                f"network {net_name}: give routes made for the scenario's network"
                            )
            tag = elem.tag
            times = vehicles if tag in VEHICLE_TAGS else persons if tag in PERSON_TAGS else None
            if times is not None:
                departs = departure_times(elem)
                times.extend([0.0] if departs is None else departs)  # "triggered": at 0
            elem.clear()


def window_begin(route_files: Iterable[Path], duration_s: int) -> int:
    """The simulated day's first second: 0, unless no vehicle of ``route_files`` departs
    in ``[0, duration_s)`` and one departs later; then the first vehicle's departure, in
    whole seconds (route files written in seconds of the day: 7:00 is 25,200 s)."""
    return _begin_of(_scan_route_files(route_files).vehicles, duration_s)


def vehicle_rates(route_files: Iterable[Path], duration_s: int, begin_s: int = 0) -> list[float]:
    """Vehicle departures per hour in each 15-minute slice of ``[begin_s, begin_s +
    duration_s)``."""
    return _rates_of(_scan_route_files(route_files).vehicles, duration_s, begin_s)


def _begin_of(vehicle_times: list[float], duration_s: int) -> int:
    if not vehicle_times or any(0 <= t < duration_s for t in vehicle_times):
        return 0
    return max(0, int(min(vehicle_times)))


def _rates_of(vehicle_times: list[float], duration_s: int, begin_s: int) -> list[float]:
    n = max(1, -(-duration_s // SLICE_S))
    counts = [0] * n
    for t in vehicle_times:
        if 0 <= t - begin_s < duration_s:
            counts[int((t - begin_s) // SLICE_S)] += 1
    return [c * 3600 / max(1, min(SLICE_S, duration_s - k * SLICE_S)) for k, c in enumerate(counts)]


def read_counts(path: Path) -> list[tuple[float, float, str, float]]:
    """Rows of a counts CSV (module docstring), validated. The header is read in any letter
    case, and a spreadsheet's UTF-8 byte-order mark is skipped (Excel writes one)."""
    try:
        with path.open(newline="", encoding="utf-8-sig") as f:
            reader = csv.DictReader(f)
            names = {h.strip().lower(): h for h in reader.fieldnames or () if h is not None}
            missing = [c for c in COUNT_COLUMNS if c not in names]
            if missing:
                raise ConfigError(_counts_header_problem(path, list(names), missing))
            rows = []
            for number, raw in enumerate(reader, start=2):
                row = {c: (raw.get(names[c]) or "").strip() for c in COUNT_COLUMNS}
                try:
                    begin, end = float(row["begin"]), float(row["end"])
                    count = float(row["count"])
                except ValueError:
                    raise ConfigError(
                        f"counts file {path}, line {number}: begin, end and count must be numbers"
                    ) from None
                if end <= begin or count < 0 or not row["edge"]:
                    raise ConfigError(
                        f"counts file {path}, line {number}: needs end > begin, count >= 0 "
                        "and an edge id"
                    )
                rows.append((begin, end, row["edge"], count))
    except (OSError, csv.Error) as exc:
        raise ConfigError(f"counts file {path}: {exc}") from None
    except UnicodeDecodeError:
        raise ConfigError(f"counts file {path} is not UTF-8 text: save it as UTF-8 CSV") from None
    if not rows:
        raise ConfigError(f"counts file {path} has no rows")
    return rows


def _counts_header_problem(path: Path, header: list[str], missing: list[str]) -> str:
    """What is wrong with a counts file's header: another separator, or missing columns."""
    other = other_separator(header)
    if other is not None:
        return (
            f"counts file {path} separates its columns with {other!r}: give a comma-separated "
            f"CSV ({','.join(COUNT_COLUMNS)})"
        )
    return (
        f"counts file {path}: missing column(s) {', '.join(missing)}; "
        f"the header must be {','.join(COUNT_COLUMNS)}"
    )


def counts_to_edgedata(rows: Sequence[tuple[float, float, str, float]], out: Path) -> Path:
    """routeSampler's input: one ``<interval>`` per (begin, end), ``entered`` per edge."""
    root = ET.Element("data")
    intervals: dict[tuple[float, float], ET.Element] = {}
    for begin, end, edge, count in sorted(rows):
        interval = intervals.get((begin, end))
        if interval is None:
            interval = ET.SubElement(
                root, "interval", id=f"i{len(intervals)}", begin=f"{begin:g}", end=f"{end:g}"
            )
            intervals[begin, end] = interval
        ET.SubElement(interval, "edge", id=edge, entered=f"{count:g}")
    ET.ElementTree(root).write(out, encoding="utf-8", xml_declaration=True)
    return out


def sample_counts(net: Path, counts: Path, out: Path, seed: int) -> Path:
    """Vehicle routes meeting the edge counts: random candidate routes, then routeSampler."""
    import sumolib

    rows = read_counts(counts)
    network = sumolib.net.readNet(str(net))
    unknown = sorted({edge for _b, _e, edge, _c in rows if not network.hasEdge(edge)})
    if unknown:
        shown = ", ".join(unknown[:5]) + (" ..." if len(unknown) > 5 else "")
        raise ConfigError(f"counts file {counts}: edges not in the network {net.name}: {shown}")
    edgedata = counts_to_edgedata(rows, out.with_name("counts.edgedata.xml"))
    candidates = out.with_name("candidates.rou.xml")
    run_tool(
        "randomTrips.py",
        [
            "-n", str(net), "-r", str(candidates), "-o", str(out.with_name("candidates.trips.xml")),
            "--seed", str(seed), "--prefix", "cand", "--fringe-factor", "10",
            "--min-distance", "100", "--begin", "0", "--end", "2000", "--period", "0.5",
            "--validate", "--remove-loops",
        ],
        cwd=out.parent,
        what="generating candidate routes for the counts",
    )  # fmt: skip
    run_tool(
        "routeSampler.py",
        [
            "-r", str(candidates), "--edgedata-files", str(edgedata), "-o", str(out),
            "--seed", str(seed), "--prefix", "cnt",
            "--attributes", 'departLane="best" departSpeed="max"',
        ],
        cwd=out.parent,
        what="sampling routes for the counts",
    )  # fmt: skip
    return out

"""A user's own ``.net.xml`` as a scenario: random demand from the built-in hourly profile."""

from __future__ import annotations

import gzip
import math
import os
import shutil
from dataclasses import dataclass
from pathlib import Path

from crosslight.errors import NetworkError
from crosslight.model.topology import TURNAROUNDS, NetworkModel
from crosslight.scenarios.base import (
    MODEL_CACHE,
    DemandSpec,
    Scenario,
    cache_root,
    files_key,
    params_key,
)
from crosslight.scenarios.demand import (
    PEMS_I280,
    TRIP_MIN_DISTANCE_M,
    DemandWindow,
    slice_rates,
    write_demand,
)
from crosslight.scenarios.grid import REFERENCE, VEHICLE_EXPONENT

VEH_PER_HOUR_PER_SIGNAL = 250.0  # rule of thumb: real queues without gridlock on city grids


def trip_min_distance_m(net: Path) -> float:
    """The vehicle trips' shortest distance on ``net``: 300 m, or half the diagonal of the
    network's extent (SUMO's ``convBoundary``) where that is shorter. On a network less than
    300 m across no two edges lie 300 m apart, and randomTrips would write no trip at all."""
    import xml.etree.ElementTree as ET

    for _, element in ET.iterparse(net, events=("start",)):
        if element.tag == "location":
            bounds = [float(v) for v in (element.get("convBoundary") or "").split(",") if v]
            if len(bounds) == 4:
                width, height = bounds[2] - bounds[0], bounds[3] - bounds[1]
                return min(TRIP_MIN_DISTANCE_M, round(0.5 * math.hypot(width, height), 1))
            break
        if element.tag == "edge":  # past the header: no location element
            break
    return TRIP_MIN_DISTANCE_M


def fringe_entries(net: Path) -> int:
    """Roads by which vehicles enter the network from outside: edges leaving a node that no
    vehicle passes through (a dead end, e.g. the far end of a road cut by the map's edge:
    at most a turnaround leads on from it), whatever its junction type (netgenerate's ``-j
    traffic_light`` signalises those too). Read from the network's plain edges and their
    connections (no internal, crossing or walking area). A node that only splits a road
    (netgenerate's ``--turn-lanes`` starts the turn lanes at one) is passed through, so
    it does not hide the dead end behind it."""
    import xml.etree.ElementTree as ET

    edge_to: dict[str, str] = {}  # a plain edge -> the node it leads into
    starts: list[str] = []  # the from-node of each plain edge
    passed: set[str] = set()  # nodes some connection leads through, turnarounds aside
    through: list[tuple[str, str]] = []  # (from edge, dir) of each plain connection
    for _, element in ET.iterparse(net, events=("end",)):
        tag = element.tag
        if tag == "edge" and element.get("function") is None:
            start, end = element.get("from"), element.get("to")
            if start is not None and end is not None and start != end:
                edge_to[element.get("id", "")] = end
                starts.append(start)
        elif tag == "connection":
            frm, to = element.get("from", ""), element.get("to", "")
            if not frm.startswith(":") and not to.startswith(":"):
                through.append((frm, element.get("dir", "")))
        if tag in ("edge", "junction", "connection"):
            element.clear()
    for frm, direction in through:
        if direction not in TURNAROUNDS and frm in edge_to:
            passed.add(edge_to[frm])
    return sum(1 for start in starts if start not in passed)


@dataclass(frozen=True)
class DemandSize:
    """How a network file's random demand is sized: :func:`demand_size`."""

    signals: int  # where two or more approaches meet (:func:`demand_signals`)
    entries: int  # roads coming in from outside (:func:`fringe_entries`)
    worth: float  # the signals' worth of demand it gets


def demand_size(model: NetworkModel, net: Path) -> DemandSize:
    """How many signals' worth of demand the network gets: :func:`demand_signals`, at most
    what its entries carry on the built-in grid.

    randomTrips starts and ends most trips on the fringe (fringe factor 10), and a trip
    crosses the network, so a bigger network's trips cross more signals each: per signal the
    load would grow with the network's size. The built-in grid keeps it level by scaling its
    vehicles with its entries (``grid_demand_scales``: 9 signals' worth for 12 entries,
    exponent 1.2); a network file gets the same where that is less. netgenerate's 6x6 grid
    (36 intersections, 24 entries): 20.7 signals' worth, not 36. At 36 every controller
    jammed (waits of 186 s and 237 s); at 20.7 fixed-4 waited 81 s and max-pressure 49 s.
    """
    signals = demand_signals(model)
    entries = fringe_entries(net)
    if entries == 0:  # no dead end: trips start anywhere
        return DemandSize(signals, entries, float(signals))
    by_entries = float(
        REFERENCE.signals * (entries / REFERENCE.boundary_entries) ** VEHICLE_EXPONENT
    )
    return DemandSize(signals, entries, min(float(signals), round(by_entries, 2)))


def demand_signals(model: NetworkModel) -> int:
    """The signals the random demand is sized by: those where two or more approaches meet.

    A traffic light on one approach (netgenerate's ``-j traffic_light`` puts one on every
    dead end, where it controls only the turn-around) crosses no flows: counted, it would
    size the demand as if for intersections that are not there (12 of a 3x3 grid's 21 lights,
    2.3 times the demand, a gridlock under every controller). A network with no such signal
    counts every one.
    """
    meeting = sum(1 for tls_id in model.ids if len(model[tls_id].approaches) >= 2)
    return meeting or len(model)


class NetFileSource:
    """Any SUMO network file; demand by randomTrips, scaled by the PeMS I-280 profile."""

    def __init__(self, net_file: Path) -> None:
        self.net_file = Path(net_file).resolve()
        self.name = str(net_file)
        self.network_description = f"network file {self.net_file.name}"
        self.description = f"{self.network_description} with random demand"
        self.attribution = ""  # the user's own network: its licence is theirs to state

    @property
    def folder(self) -> Path:
        """Demand cache of this network: keyed by its path and its bytes (a different network
        at the same path gets its own demand)."""
        key = params_key({"net": str(self.net_file), "bytes": self.content_key()})
        return cache_root() / "netfile" / key

    def _given(self) -> Path:
        if not self.net_file.is_file():
            raise NetworkError(
                f"network file {self.net_file} not found: check the path (a SUMO .net.xml)"
            )
        return self.net_file

    def network(self) -> Path:
        """The network file; a compressed one (``.gz``) as a plain copy in the cache, keyed by
        its bytes (every reader of a network then reads it as it reads any other)."""
        if not self._given().name.lower().endswith(".gz"):
            return self.net_file
        plain = self.folder / "network.net.xml"
        if not plain.is_file():
            self.folder.mkdir(parents=True, exist_ok=True)
            tmp = plain.with_name(f"{plain.name}.{os.getpid()}.tmp")  # private: parallel runs
            try:
                with gzip.open(self.net_file, "rb") as src, tmp.open("wb") as dst:
                    shutil.copyfileobj(src, dst)
            except (OSError, EOFError) as exc:  # gzip.BadGzipFile is an OSError
                tmp.unlink(missing_ok=True)
                raise NetworkError(
                    f"network file {self.net_file} could not be decompressed ({exc}): "
                    "give a gzip-compressed .net.xml.gz or the plain .net.xml"
                ) from None
            tmp.replace(plain)
        return plain

    def has_crossings(self) -> bool:
        """Whether the network has a pedestrian crossing (an edge of function "crossing")."""
        marker, tail = b'function="crossing"', b""
        with self.network().open("rb") as handle:
            while chunk := handle.read(1 << 20):
                if marker in tail + chunk:
                    return True
                tail = chunk[-len(marker) :]
        return False

    def content_key(self) -> str:
        return files_key(self._given())

    def demand_summary(self, model: NetworkModel) -> str:
        """One line on how the random demand is sized (``scenario show``)."""
        net = self.network()
        size = demand_size(model, net)
        return (
            f"random demand: {VEH_PER_HOUR_PER_SIGNAL * size.worth:,.0f} vehicles an hour at "
            f"the peak ({VEH_PER_HOUR_PER_SIGNAL:g} per signal's worth x {size.worth:g}: "
            f"{_count(size.signals, 'signal')} where approaches meet, "
            f"{_count(size.entries, 'entry', 'entries')} from outside); trips' ends at least "
            f"{trip_min_distance_m(net):g} m apart"
        )

    def materialise(self, demand: DemandSpec) -> Scenario:
        from crosslight.model.build import cached_network_model

        net = self.network()
        # validates (a readable net with traffic lights), from the model cache the run reads
        # too: no second parse of the network, nor sumolib's import, at every run's start
        model = cached_network_model(net, cache_root() / MODEL_CACHE)
        peak = VEH_PER_HOUR_PER_SIGNAL * demand_size(model, net).worth * demand.scale
        rates = slice_rates(PEMS_I280, DemandWindow(7 * 3600, demand.duration_s), peak)
        distance = trip_min_distance_m(net)
        key = f"{demand.key()}-p{peak:g}"  # the folder names the peak and the distance
        if distance != TRIP_MIN_DISTANCE_M:
            key += f"-m{distance:g}"
        routes = write_demand(
            net, self.folder / key, rates, demand.duration_s, demand.seed,
            demand.ped_rate.ratio, min_distance_m=distance,
        )  # fmt: skip
        return Scenario(
            name=self.name,
            net_file=net,
            route_files=routes,
            duration_s=demand.duration_s,
            demand=demand,
            description=self.description,
            clock_start_s=7 * 3600,
        )


def _count(n: int, one: str, many: str | None = None) -> str:
    return f"{n} {one if n == 1 else (many or one + 's')}"

"""The user's own demand end to end on the grid and on Sunnyvale: a route file of their own
and an edge-counts CSV (routeSampler), pedestrians at the paper's ratio of their vehicles."""

from __future__ import annotations

import gzip
import re
from pathlib import Path

import pytest

import crosslight
from crosslight.api import RunResult
from crosslight.errors import ConfigError
from crosslight.model.topology import NetworkModel

pytestmark = pytest.mark.integration


def _movements(network: NetworkModel, n: int) -> list[tuple[str, str]]:
    """(from edge, to edge) of ``n`` signalised through movements: two-edge routes."""
    pairs: list[tuple[str, str]] = []
    for tls in network.ids:
        for link in network[tls].links:
            if link.turn is not None and link.from_lane and link.to_lane:
                pair = (link.from_lane.rsplit("_", 1)[0], link.to_lane.rsplit("_", 1)[0])
                if pair not in pairs and not pair[0].startswith(":"):
                    pairs.append(pair)
                    break
        if len(pairs) == n:
            break
    return pairs


def _route_file(path: Path, pairs: list[tuple[str, str]], per_flow: int, begin: int = 0) -> Path:
    flows = "\n".join(
        f'    <flow id="f{k}" begin="{begin}" end="{begin + 150}" number="{per_flow}" '
        f'from="{a}" to="{b}" '
        'departLane="best"/>'
        for k, (a, b) in enumerate(pairs)
    )
    path.write_text(f"<routes>\n{flows}\n</routes>\n", encoding="utf-8")
    return path


def _vehicles_only(tmp_path: Path, routes: list[Path], duration_s: int) -> RunResult:
    """fixed-4 on the grid with ``routes`` alone (no pedestrians)."""
    return crosslight.run("grid", "fixed-4", ped_rate="none", duration_s=duration_s,
                          routes=routes, out=tmp_path / "out")  # fmt: skip


def _vehicle_flows(result: RunResult) -> tuple[int, set[str]]:
    """How many vehicles the run's trips hold, and the flows they came from."""
    vehicles = result.trips[result.trips["kind"] == "vehicle"]
    return len(vehicles), set(vehicles["id"].str.rsplit(".", n=1).str[0])


@pytest.mark.parametrize("scenario", ["grid", "sunnyvale"])
def test_own_route_file(scenario: str, tmp_path: Path) -> None:
    pairs = _movements(crosslight.load_network(scenario), 3)
    routes = _route_file(tmp_path / "mine.rou.xml", pairs, per_flow=8)
    result = crosslight.run(scenario, "fixed-4", ped_rate="high", duration_s=180,
                            routes=[routes], out=tmp_path / "out")  # fmt: skip
    summary = result.summary
    assert summary["veh_loaded"] == 3 * 8
    assert summary["ped_loaded"] > 0  # generated at 1:1 of the file's vehicles
    assert summary["shield_violations"] == 0
    trips = result.trips
    assert set(trips[trips["kind"] == "vehicle"]["id"].str.rsplit(".", n=1).str[0]) <= {
        f"f{k}" for k in range(3)
    }
    assert "mine.rou.xml" in result.meta["scenario_description"]
    assert "PeMS" not in result.meta["scenario_description"]  # the map's own demand is gone
    assert result.meta["settings"]["user_demand"]["routes"] == [str(routes.resolve())]


def test_a_gzip_compressed_route_file_runs_as_the_plain_one(tmp_path: Path) -> None:
    """SUMO reads route files gzip-compressed; crosslight's checks and counts read them too
    (before: refused as "not readable XML")."""
    pairs = _movements(crosslight.load_network("grid"), 3)
    plain = _route_file(tmp_path / "mine.rou.xml", pairs, per_flow=8)
    packed = tmp_path / "mine.rou.xml.gz"
    packed.write_bytes(gzip.compress(plain.read_bytes()))
    summaries = [
        crosslight.run(
            "grid",
            "fixed-4",
            ped_rate="high",
            duration_s=180,
            routes=[routes],
            out=tmp_path / f"out-{routes.suffix}",
        ).summary
        for routes in (plain, packed)
    ]
    assert summaries[1]["veh_loaded"] == summaries[0]["veh_loaded"] == 3 * 8
    for column in ("ped_loaded", "veh_wait_mean_s", "ped_wait_mean_s"):
        assert summaries[1][column] == summaries[0][column]


def test_a_study_of_route_files_with_persons_runs_them_once(tmp_path: Path) -> None:
    """The files' persons are the pedestrians: one rate, ``files``, not the same people at
    high, medium and low (before: three identical studies under three names)."""
    pairs = _movements(crosslight.load_network("grid"), 2)
    routes = _route_file(tmp_path / "cars.rou.xml", pairs, per_flow=6)
    walkers = tmp_path / "walkers.rou.xml"
    walkers.write_text(
        '<routes><personFlow id="w" begin="0" end="120" number="12">'
        '<walk from="A1B1" to="B1C1"/></personFlow></routes>',
        encoding="utf-8",
    )
    study = crosslight.compare("grid", ["fixed-4", "max-pressure"], seeds=1, duration_s=180,
                               routes=[routes, walkers], out=tmp_path / "out")  # fmt: skip
    summary = study.summary
    assert list(summary["ped_rate"].unique()) == ["files"] and len(summary) == 2
    assert (summary["ped_loaded"] == 12).all() and (summary["veh_loaded"] == 12).all()
    report = (tmp_path / "out" / "report.md").read_text(encoding="utf-8")
    assert "grid, pedestrians from the route files" in report
    assert "high pedestrian rate" not in report
    with pytest.raises(ConfigError, match="hold persons, and they are the pedestrians"):
        crosslight.compare("grid", ["fixed-4"], ped_rates=["high"], seeds=1, duration_s=180,
                           routes=[routes, walkers], out=tmp_path / "again")  # fmt: skip


def test_route_file_in_seconds_of_the_day_starts_the_day_at_its_first_departure(
    tmp_path: Path,
) -> None:
    """Departures from 7:00 (25,200 s) and a 180 s day: without the shift nothing would
    depart in [0, 180) and the run would measure an empty network."""
    pairs = _movements(crosslight.load_network("grid"), 3)
    routes = _route_file(tmp_path / "mine.rou.xml", pairs, per_flow=8, begin=25200)
    result = crosslight.run("grid", "fixed-4", ped_rate="high", duration_s=180,
                            routes=[routes], out=tmp_path / "out")  # fmt: skip
    assert result.meta["begin_s"] == 25200
    assert result.summary["veh_loaded"] == 3 * 8
    assert result.summary["ped_loaded"] > 0  # generated in the same window
    trips = result.trips
    vehicles = trips[trips["kind"] == "vehicle"]
    assert len(vehicles) == 3 * 8 and (vehicles["depart_s"] >= 25200).all()
    assert "from the first departure, 25,200 s" in result.meta["scenario_description"]


@pytest.mark.parametrize("scenario", ["grid", "sunnyvale"])
def test_counts_csv(scenario: str, tmp_path: Path) -> None:
    pairs = _movements(crosslight.load_network(scenario), 3)
    rows = [f"0,180,{a},{6 + 2 * k}" for k, (a, _b) in enumerate(pairs)]
    counts = tmp_path / "counts.csv"
    counts.write_text("begin,end,edge,count\n" + "\n".join(rows) + "\n", encoding="utf-8")
    result = crosslight.run(scenario, "max-pressure", ped_rate="none", duration_s=180,
                            counts=counts, out=tmp_path / "out")  # fmt: skip
    summary = result.summary
    assert 6 <= summary["veh_loaded"] <= 6 + 8 + 10  # routes meet the counts, a route may
    assert summary["ped_loaded"] == 0  # pass several counted edges
    assert summary["shield_violations"] == 0
    assert "routeSampler" in result.meta["scenario_description"]


def test_bad_demand_files_are_one_config_error(tmp_path: Path) -> None:
    counts = tmp_path / "counts.csv"
    counts.write_text("begin,end,edge,count\n0,100,no-such-edge,5\n", encoding="utf-8")
    with pytest.raises(ConfigError, match="edges not in the network"):
        crosslight.load_scenario("grid", duration_s=100, counts=counts)
    bad = tmp_path / "bad.rou.xml"
    bad.write_text("<net/>", encoding="utf-8")
    with pytest.raises(ConfigError, match="expected a SUMO <routes> file, found <net>"):
        crosslight.load_scenario("grid", duration_s=100, routes=[bad])
    empty = tmp_path / "empty.add.xml"  # an additional file is read as SUMO reads it: no demand
    empty.write_text("<additional/>", encoding="utf-8")
    with pytest.raises(ConfigError, match="hold no vehicle"):
        crosslight.load_scenario("grid", duration_s=100, routes=[empty])
    detectors = tmp_path / "det.add.xml"
    detectors.write_text(
        '<additional><e1Detector id="d" lane="A1B1_0" pos="5" period="60" file="d.xml"/>'
        "</additional>",
        encoding="utf-8",
    )
    with pytest.raises(ConfigError, match="<e1Detector> is not demand"):
        crosslight.load_scenario("grid", duration_s=100, routes=[detectors])


def test_vehicle_types_from_an_additional_file(tmp_path: Path) -> None:
    """A vType file with an <additional> root (as SUMO's tools write them) goes before the
    routes that use it, as SUMO loads it among route files."""
    types = tmp_path / "types.add.xml"
    types.write_text(
        '<additional><vType id="bus" vClass="bus" length="12"/></additional>', encoding="utf-8"
    )
    buses = tmp_path / "buses.rou.xml"
    buses.write_text(
        '<routes><flow id="b" type="bus" begin="0" end="120" number="6" from="A1B1" '
        'to="B1C1" departLane="best"/></routes>',
        encoding="utf-8",
    )
    result = _vehicles_only(tmp_path, [types, buses], 180)
    assert result.summary["veh_loaded"] == 6
    assert _vehicle_flows(result) == (6, {"b"})


def test_trips_between_zones_from_a_districts_file(tmp_path: Path) -> None:
    """od2trips' kind of demand: trips from zone to zone (``fromTaz``), the zones in a file
    of their own, which SUMO reads as an additional file (as a route file, it stops)."""
    zones = tmp_path / "districts.taz.xml"
    zones.write_text(
        '<tazs><taz id="west" edges="A1B1"/><taz id="east" edges="B1C1"/></tazs>',
        encoding="utf-8",
    )
    trips = tmp_path / "od.rou.xml"
    trips.write_text(
        '<routes><flow id="od" begin="0" end="120" number="6" fromTaz="west" toTaz="east"/>'
        "</routes>",
        encoding="utf-8",
    )
    result = _vehicles_only(tmp_path, [zones, trips], 240)
    assert result.summary["veh_loaded"] == 6
    assert _vehicle_flows(result) == (6, {"od"})


def test_trips_from_junction_to_junction(tmp_path: Path) -> None:
    """Trips that start and end at junctions (``fromJunction``) run: SUMO is started with
    ``--junction-taz``, without which it refuses them ("Source junction ... not known")."""
    trips = tmp_path / "junctions.rou.xml"
    trips.write_text(
        '<routes><flow id="j" begin="0" end="120" number="6" fromJunction="A1" '
        'toJunction="C1"/></routes>',
        encoding="utf-8",
    )
    result = _vehicles_only(tmp_path, [trips], 300)
    assert result.summary["veh_loaded"] == 6
    assert _vehicle_flows(result) == (6, {"j"})


def test_buses_stop_at_stops_from_an_additional_file(tmp_path: Path) -> None:
    """Bus stops and parking areas are read by SUMO from additional files only: given among
    the route files, their file is handed to SUMO as one."""
    stops = tmp_path / "stops.add.xml"
    stops.write_text(
        '<additional><busStop id="s1" lane="A1B1_1" startPos="20" endPos="60"/>'
        '<parkingArea id="p1" lane="B1C1_1" startPos="10" endPos="60" roadsideCapacity="5"/>'
        "</additional>",
        encoding="utf-8",
    )
    buses = tmp_path / "buses.rou.xml"
    buses.write_text(
        '<routes><vType id="bus" vClass="bus" length="12"/>'
        '<flow id="b" type="bus" begin="0" end="120" number="5" from="A1B1" to="B1C1">'
        '<stop busStop="s1" duration="15"/><stop parkingArea="p1" duration="20"/></flow>'
        "</routes>",
        encoding="utf-8",
    )
    result = _vehicles_only(tmp_path, [stops, buses], 400)
    assert result.summary["veh_loaded"] == 5
    tripinfo = (result.folder / "tripinfo.xml").read_text()
    stop_times = [float(t) for t in re.findall(r'stopTime="([0-9.]+)"', tripinfo)]
    # 15 s at the stop and 20 s parked, each (a bus blocked on leaving stands a little longer)
    assert len(stop_times) == 5 and all(35.0 <= t < 60.0 for t in stop_times), stop_times


def test_a_person_riding_a_bus_waits_only_on_foot(tmp_path: Path) -> None:
    """A person who walks to a stop, rides a bus line and walks on: the pedestrian waiting
    the report gives is that of the walks (crosswalks, junctions), not the wait for the bus
    that SUMO's personinfo total includes."""
    import xml.etree.ElementTree as ET

    stops = tmp_path / "stops.add.xml"
    stops.write_text(
        '<additional><busStop id="s1" lane="A1B1_1" startPos="20" endPos="60"/>'
        '<busStop id="s2" lane="B1C1_1" startPos="20" endPos="60"/></additional>',
        encoding="utf-8",
    )
    line = tmp_path / "line.rou.xml"
    line.write_text(
        '<routes><vType id="bus" vClass="bus" length="12"/>'
        '<flow id="line7" type="bus" line="7" begin="0" end="600" period="60" from="A1B1" '
        'to="B1C1"><stop busStop="s1" duration="15"/><stop busStop="s2" duration="10"/></flow>'
        '<flow id="cars" begin="0" end="600" number="60" from="A1B1" to="B1C1"/>'
        '<person id="rider" depart="10"><walk from="A1B1" busStop="s1"/>'
        '<ride busStop="s2" lines="7"/><walk to="C1C2"/></person></routes>',
        encoding="utf-8",
    )
    result = crosslight.run("grid", "fixed-4", duration_s=600, routes=[stops, line],
                            out=tmp_path / "out")  # fmt: skip
    (info,) = ET.parse(result.folder / "tripinfo.xml").getroot().iter("personinfo")
    on_foot = sum(float(w.get("waitingTime", "0")) for w in info.iter("walk"))
    (ride,) = info.iter("ride")
    assert float(ride.get("waitingTime", "0")) > 0  # the bus came later than the rider
    assert result.summary["ped_wait_mean_s"] == on_foot < float(info.get("waitingTime", "0"))

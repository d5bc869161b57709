"""Run metrics of short real SUMO runs agree with SUMO's own tripinfo and statistics output."""

from __future__ import annotations

import subprocess
import sys
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import pandas as pd
import pytest

from crosslight.experiment import store
from crosslight.experiment.metrics import (
    RunMetrics,
    compute_run_metrics,
    read_collision_count,
    read_statistics,
)
from crosslight.sim.sumo_home import sumo_binary, sumo_home

pytestmark = pytest.mark.integration


@dataclass(frozen=True)
class RealRun:
    run_dir: Path
    metrics: RunMetrics
    statistics: ET.Element
    trips: list[ET.Element]
    persons: list[ET.Element]


def _random_trips(net: Path, out: Path, end: int, period: float, seed: int, *peds: str) -> None:
    tool = sumo_home() / "tools" / "randomTrips.py"
    args: list[str | Path] = [
        "-n",
        net,
        "-o",
        out,
        "--end",
        str(end),
        "--period",
        str(period),
        "--seed",
        str(seed),
    ]
    # randomTrips also writes routes.rou.xml into the working directory: keep it in the run.
    subprocess.run(
        [sys.executable, tool, *args, *peds], check=True, capture_output=True, cwd=out.parent
    )


def _count_departing(route_file: Path, tag: str, end_s: float) -> int:
    return sum(
        1 for e in ET.parse(route_file).getroot().iter(tag) if float(e.get("depart", 0)) < end_s
    )


def _make_run(root: Path, name: str, trips_end: int, period: float, sim_end: int) -> RealRun:
    run_dir = root / "runs" / name
    run_dir.mkdir(parents=True)
    net = root / "net.net.xml"
    veh, ped = run_dir / "veh.rou.xml", run_dir / "ped.rou.xml"
    _random_trips(net, veh, trips_end, period, 11)
    _random_trips(net, ped, trips_end, period * 2, 12, "--pedestrians", "--prefix", "p")
    (run_dir / "noise.add.xml").write_text(
        '<additional><edgeData id="noise" type="harmonoise" file="noise.xml"/></additional>'
    )
    subprocess.run(
        [
            sumo_binary("sumo"),
            *("-n", net, "-r", f"{veh},{ped}", "-a", run_dir / "noise.add.xml"),
            *("--begin", "0", "--end", str(sim_end), "--seed", "7"),
            *("--tripinfo-output", run_dir / "tripinfo.xml"),
            *("--tripinfo-output.write-unfinished", "true"),
            *("--device.emissions.probability", "1"),
            *("--statistic-output", run_dir / "statistics.xml"),
            *("--collision-output", run_dir / "collisions.xml", "--collision.check-junctions"),
            *("--no-step-log", "--no-warnings"),
        ],
        check=True,
        capture_output=True,
    )
    # The runner writes the timeseries from TraCI; here a plausible stand-in with known sums.
    steps = list(range(sim_end))
    pd.DataFrame(
        {
            "time": [float(t) for t in steps for _ in ("A0", "B1")],
            "tls_id": [tls for _ in steps for tls in ("A0", "B1")],
            "veh_queue": [t % 3 for t in steps for _ in ("A0", "B1")],
            "ped_waiting": [1 for _ in steps for _ in ("A0", "B1")],
            "ped_crossing": [0 for _ in steps for _ in ("A0", "B1")],
            "action": [-1 for _ in steps for _ in ("A0", "B1")],
        }
    ).to_parquet(run_dir / "timeseries.parquet")
    run = {
        "run_id": name,
        "scenario": "grid2",
        "controller": "sumo-static",
        "ped_rate": "high",
        "seed": 7,
        "begin_s": 0,
        "duration_s": sim_end,
        "train_days": 0,
        "settings": {},
        "versions": {"crosslight": "0.1.0", "sumo": "1.28.0"},
        "wall_s": 1.5,
        "veh_loaded": _count_departing(veh, "trip", sim_end),
        "ped_loaded": _count_departing(ped, "person", sim_end),
        "shield": {"overrides": 3, "violations": 0, "by_reason": {"min_green": 3}},
        "status": "done",
    }
    store.write_record(run_dir, run)
    tripinfo = ET.parse(run_dir / "tripinfo.xml").getroot()
    return RealRun(
        run_dir=run_dir,
        metrics=compute_run_metrics(run_dir),
        statistics=ET.parse(run_dir / "statistics.xml").getroot(),
        trips=tripinfo.findall("tripinfo"),
        persons=tripinfo.findall("personinfo"),
    )


@pytest.fixture(scope="session")
def real_runs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, RealRun]:
    root = tmp_path_factory.mktemp("real_runs")
    subprocess.run(
        [
            sumo_binary("netgenerate"),
            *("--grid", "--grid.number", "2", "--grid.length", "200"),
            *("--grid.attach-length", "150", "--default-junction-type", "traffic_light"),
            *("--sidewalks.guess", "--crossings.guess", "--seed", "1"),
            *("-o", root / "net.net.xml"),
        ],
        check=True,
        capture_output=True,
    )
    return {
        # Light demand, long enough for every vehicle to arrive.
        "light": _make_run(root, "light", trips_end=200, period=4, sim_end=700),
        # Saturating demand: vehicles still running and vehicles never inserted at the end.
        "heavy": _make_run(root, "heavy", trips_end=300, period=1, sim_end=400),
    }


def _emission(trip: ET.Element, name: str) -> float:
    emissions = trip.find("emissions")
    assert emissions is not None, trip.get("id")
    return float(emissions.get(name, "nan"))


def _stat(run: RealRun, tag: str, attr: str) -> float:
    elem = run.statistics.find(tag)
    assert elem is not None, tag
    return float(elem.get(attr, "nan"))


def test_light_run_means_equal_sumo_trip_statistics(real_runs: dict[str, RealRun]) -> None:
    run = real_runs["light"]
    m = run.metrics
    assert m.veh_unfinished == 0 and m.veh_never_inserted == 0
    assert m.veh_arrived == _stat(run, "vehicles", "inserted") == m.veh_loaded
    assert m.veh_wait_mean_s == pytest.approx(
        _stat(run, "vehicleTripStatistics", "waitingTime"), abs=0.006
    )
    assert m.veh_travel_mean_s == pytest.approx(
        _stat(run, "vehicleTripStatistics", "duration"), abs=0.006
    )
    resco = _stat(run, "vehicleTripStatistics", "timeLoss") + _stat(
        run, "vehicleTripStatistics", "departDelay"
    )
    assert m.veh_delay_mean_s == pytest.approx(resco, abs=0.012)


def test_heavy_run_counts_unfinished_and_never_inserted(real_runs: dict[str, RealRun]) -> None:
    run = real_runs["heavy"]
    m = run.metrics
    waiting = int(_stat(run, "vehicles", "waiting"))
    assert waiting > 0 and m.veh_unfinished > 0, "demand should saturate the grid"
    assert m.veh_never_inserted == waiting
    assert m.veh_arrived == _stat(run, "vehicles", "inserted") - _stat(run, "vehicles", "running")
    assert m.veh_arrived + m.veh_unfinished == len(run.trips)
    assert m.veh_loaded == len(run.trips) + waiting == _stat(run, "vehicles", "loaded")
    # Never-inserted vehicles wait (end − depart): SUMO's own mean for them, times their count.
    trip_wait = sum(float(t.get("waitingTime", 0)) for t in run.trips)
    never_inserted_wait = m.veh_wait_total_s - trip_wait
    expected = waiting * _stat(run, "vehicleTripStatistics", "departDelayWaiting")
    assert never_inserted_wait == pytest.approx(expected, abs=0.005 * waiting)
    assert m.veh_wait_mean_s == pytest.approx(m.veh_wait_total_s / (len(run.trips) + waiting))
    assert m.veh_wait_mean_s > _stat(run, "vehicleTripStatistics", "waitingTime")
    # With write-unfinished, SUMO's trip statistics cover all inserted vehicles.
    assert trip_wait / len(run.trips) == pytest.approx(
        _stat(run, "vehicleTripStatistics", "waitingTime"), abs=0.006
    )


@pytest.mark.parametrize("name", ["light", "heavy"])
def test_persons_and_safety_counters_match_sumo(real_runs: dict[str, RealRun], name: str) -> None:
    run = real_runs[name]
    m = run.metrics
    assert m.ped_arrived + m.ped_unfinished == _stat(run, "persons", "loaded") == len(run.persons)
    assert m.ped_loaded == len(run.persons)
    assert m.ped_wait_total_s == pytest.approx(
        sum(float(p.get("waitingTime", 0)) for p in run.persons)
    )
    assert 0 < m.ped_travel_mean_s < 700
    stats = read_statistics(run.run_dir / "statistics.xml")
    assert m.teleports == stats.teleports == _stat(run, "teleports", "total")
    assert m.collisions == read_collision_count(run.run_dir / "collisions.xml")
    assert 0 <= m.ped_hits_moving <= m.collisions
    assert m.emergency_stops == _stat(run, "safety", "emergencyStops")
    assert (m.shield_overrides, m.shield_violations, m.wall_s) == (3, 0, 1.5)


@pytest.mark.parametrize("name", ["light", "heavy"])
def test_emissions_fuel_and_noise_are_physically_plausible(
    real_runs: dict[str, RealRun], name: str
) -> None:
    run = real_runs[name]
    m = run.metrics
    co2_mg = sum(_emission(t, "CO2_abs") for t in run.trips)
    assert m.co2_kg == pytest.approx(co2_mg / 1e6)
    assert 0 < m.co_kg < m.co2_kg
    # Burning a litre of petrol emits about 2.3 kg CO2: fuel mg -> l conversion is right.
    assert 2.0 < m.co2_kg / m.fuel_l < 2.6
    edges = [
        float(e.get("noise", "nan"))
        for e in ET.parse(run.run_dir / "noise.xml").getroot().iter("edge")
        if float(e.get("sampledSeconds", 0)) > 0
    ]
    assert min(edges) <= m.noise_db <= max(edges)
    assert m.noise_db >= sum(edges) / len(edges)  # energetic mean ≥ arithmetic mean


def test_queue_totals_sum_the_timeseries(real_runs: dict[str, RealRun]) -> None:
    run = real_runs["light"]
    series = pd.read_parquet(run.run_dir / "timeseries.parquet")
    assert run.metrics.veh_queue_cum == int(series["veh_queue"].sum()) > 0
    assert run.metrics.ped_queue_cum == 2 * 700

"""Build north-east Sunnyvale from its 2013 OSM export; demand follows the profile.

Map data © OpenStreetMap contributors, ODbL 1.0: the export ships with crosslight
(``crosslight/scenarios/data/sunnyvale_NE_2013.osm.xz``) and is the built-in ``sunnyvale``.
Documented ranges (SUMO 1.28): 15 traffic lights, 35 signalised crosswalks, 178 crossings
(17 of them added to join the walk network), 296 edges; the ranges below leave room for
netconvert changes within 1.28.x.
"""

from __future__ import annotations

import gzip
import json
import lzma
import os
import shutil
import subprocess
import sys
import xml.etree.ElementTree as ET
from collections.abc import Iterator
from pathlib import Path

import pandas as pd
import pytest

from crosslight.errors import ScenarioError
from crosslight.experiment.metrics import read_statistics
from crosslight.experiment.runner import RunSettings, run
from crosslight.model.build import build_network_model
from crosslight.scenarios.base import DemandSpec, PedRate
from crosslight.scenarios.build_report import BuildReport, render_build_report
from crosslight.scenarios.demand import PEMS_I280, SLICE_S, DemandWindow, expected_count
from crosslight.scenarios.osm import (
    OsmScenario,
    build_osm_scenario,
    list_built_scenarios,
    load_built_scenario,
)
from crosslight.scenarios.registry import get_source, list_sources, shadowed_builds
from crosslight.scenarios.sunnyvale import OSM_FILE, SunnyvaleSource
from crosslight.sim.sumo_home import run_tool

pytestmark = pytest.mark.integration


@pytest.fixture(scope="module")
def cache(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Path]:
    root = tmp_path_factory.mktemp("cache")
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("CROSSLIGHT_CACHE", str(root))
        mp.delenv("CROSSLIGHT_SCENARIOS", raising=False)  # builds go to this private cache
        yield root


@pytest.fixture(scope="module")
def builtin(cache: Path) -> SunnyvaleSource:
    source = get_source("sunnyvale")
    assert isinstance(source, SunnyvaleSource)
    return source


@pytest.fixture(scope="module")
def sunnyvale(builtin: SunnyvaleSource) -> BuildReport:
    return builtin.report()  # builds the shipped map into this module's private cache


@pytest.fixture(scope="module")
def source(builtin: SunnyvaleSource, sunnyvale: BuildReport) -> OsmScenario:
    return builtin.built()


def _departs(route_file: Path, tag: str) -> list[float]:
    root = ET.parse(route_file).getroot()
    return [float(e.get("depart", "nan")) for e in root.iter(tag)]


def test_build_counts_are_in_the_documented_range(sunnyvale: BuildReport) -> None:
    assert 12 <= sunnyvale.signals <= 18
    assert sunnyvale.signalised_by_shape["+"] >= 3
    assert sunnyvale.signalised_by_shape["T"] >= 1
    assert 25 <= sunnyvale.signalised_crosswalks <= 60
    assert 120 <= sunnyvale.crossings <= 260
    assert 220 <= sunnyvale.edges <= 400
    assert sunnyvale.dropped.ways_by_type["service"] > 300  # parking aisles and driveways
    # Fast ramps cut the sidewalks into 8 parts; the added crosswalks leave one edge apart.
    assert sunnyvale.walk.parts_before > 2 and sunnyvale.walk.crossings_added > 0
    assert sunnyvale.walk.parts <= 2 and sunnyvale.walk.sidewalk_edges_cut_off <= 2
    assert (sunnyvale.folder / "walk-links.con.xml").is_file()
    assert sunnyvale.net_file.is_file()
    lines = render_build_report(sunnyvale)
    assert any("traffic lights" in ln and str(sunnyvale.signals) in ln for ln in lines)
    assert lines[-1].endswith("ODbL 1.0")


def test_timings_follow_safety_md(sunnyvale: BuildReport) -> None:
    t = sunnyvale.timings
    assert 3 <= t.yellow_s <= 6  # MUTCD, ITE kinematic formula (I2)
    assert 1 <= t.all_red_s <= 6  # (W + L)/v, MUTCD ≤ 6 s (I3)
    assert t.crossing_walk_s == 7  # MUTCD §4E.06 (I5)
    assert t.crossing_clearance_s >= 12  # longest signalised crossing 12.8 m / 1.07 m/s
    root = ET.parse(sunnyvale.net_file).getroot()
    yellows = {
        float(p.get("duration", "0"))
        for p in root.iter("phase")
        if "y" in p.get("state", "") and "G" not in p.get("state", "")
    }
    assert yellows == {float(t.yellow_s)}
    # every signalised crossing gets WALK somewhere in its static program
    assert not [w for w in sunnyvale.warnings if "never gets WALK" in w]


def test_built_once_from_the_shipped_file_and_found_again(
    builtin: SunnyvaleSource, source: OsmScenario, sunnyvale: BuildReport, cache: Path
) -> None:
    assert sunnyvale.osm_file == OSM_FILE.resolve()
    assert sunnyvale.folder.is_relative_to(cache / "builtin")
    assert sunnyvale.folder.parent.name == f"sunnyvale-{builtin.key}"
    assert source.attribution == "Map data © OpenStreetMap contributors, ODbL 1.0"
    built_at = source.network().stat().st_mtime_ns
    again = SunnyvaleSource().built()  # a new process's view: found in the cache, not rebuilt
    assert again.network() == source.network()
    assert again.network().stat().st_mtime_ns == built_at
    assert again.report().signals == sunnyvale.signals
    # the built-in is not a user build: it is not listed (nor loaded) as one
    assert "sunnyvale" not in list_built_scenarios()
    assert load_built_scenario("sunnyvale") is None
    assert load_built_scenario("no-such-scenario") is None


def test_vehicles_per_hour_follow_the_profile(source: OsmScenario) -> None:
    demand = DemandSpec(PedRate.HIGH, seed=1, duration_s=5400)
    scenario = source.materialise(demand)
    rates = source.rates(demand)
    # 07:00-08:30: hour 7 runs at 6.25/6.52 of the peak hour 8.
    assert rates[0] == pytest.approx(source.peak_veh_per_hour * 6.25 / 6.52)
    vehicles = _departs(scenario.route_files[0], "vehicle")
    for hour in (0, 1):
        lo, hi = hour * 3600, min((hour + 1) * 3600, demand.duration_s)
        n = sum(lo <= d < hi for d in vehicles)
        slices = rates[lo // SLICE_S : hi // SLICE_S]
        target = expected_count(slices, hi - lo)
        assert n == pytest.approx(target, rel=0.10), (hour, n, target)
    assert max(vehicles) < demand.duration_s
    persons = _departs(scenario.route_files[1], "person")
    assert len(persons) / len(vehicles) == pytest.approx(1.0, rel=0.10)
    # cached: the same spec gives the same files
    assert source.materialise(demand).route_files == scenario.route_files


def test_medium_pedestrian_ratio(source: OsmScenario) -> None:
    scenario = source.materialise(DemandSpec(PedRate.MEDIUM, seed=2, duration_s=3600))
    vehicles = _departs(scenario.route_files[0], "vehicle")
    persons = _departs(scenario.route_files[1], "person")
    assert len(persons) / len(vehicles) == pytest.approx(0.6, rel=0.10)


def test_runs_600_s_under_static_programs_without_teleports(
    source: OsmScenario, tmp_path: Path
) -> None:
    scenario = source.materialise(DemandSpec(PedRate.HIGH, seed=1, duration_s=5400))
    stats = tmp_path / "stats.xml"
    run_tool(
        "sumo",
        [
            "-n", str(scenario.net_file), "-r", ",".join(map(str, scenario.route_files)),
            "-b", "0", "-e", "600", "--statistic-output", str(stats), "--no-step-log",
            "--collision.check-junctions",
        ],
        cwd=tmp_path,
        what="running Sunnyvale",
    )  # fmt: skip
    root = ET.parse(stats).getroot()
    vehicles, teleports = root.find("vehicles"), root.find("teleports")
    safety, persons = root.find("safety"), root.find("persons")
    assert vehicles is not None and teleports is not None
    assert safety is not None and persons is not None
    assert teleports.get("total") == "0"
    assert persons.get("jammed") == "0"
    assert int(vehicles.get("waiting", "1")) <= 5  # no queue spilling back to the entries
    assert int(vehicles.get("inserted", "0")) > 200  # 1,438 veh/h in the first 10 min


def test_full_day_under_fixed_time_at_the_default_level_has_no_gridlock(
    source: OsmScenario, tmp_path: Path
) -> None:
    """The issue's "clean, runnable": 5,400 s, pedestrians 1:1, Webster fixed-time control."""
    assert source.peak_veh_per_hour == 1500  # the rule of thumb: 100 veh/h x 15 signals
    settings = RunSettings(scenario="sunnyvale", controller="fixed-4", ped_rate=PedRate.HIGH)
    run_dir = run(settings, tmp_path)
    stats = read_statistics(run_dir / "statistics.xml")
    persons = ET.parse(run_dir / "statistics.xml").getroot().find("persons")
    assert persons is not None
    # A yield deadlock at one unsignalised priority junction teleports 3 vehicles at ~4,980 s
    # of this seed (docs/scenarios.md, "Is the Sunnyvale scenario clean?"); a gridlock
    # teleports hundreds and leaves vehicles waiting to enter.
    assert stats.teleports <= 5
    assert persons.get("jammed") == "0"
    # every vehicle due got into the network but for a few due in the last seconds, still
    # waiting for a gap at their entry (a gridlock leaves hundreds waiting)
    assert stats.veh_waiting <= 5
    assert stats.veh_running < 0.05 * stats.veh_inserted  # the last 15 min drained
    assert stats.veh_inserted > 2000
    frame = pd.read_parquet(run_dir / "timeseries.parquet")
    pedestrians = frame.groupby("tls_id")[["ped_waiting", "ped_crossing"]].sum().sum(axis=1)
    model = build_network_model(source.network())
    with_crosswalks = [tls for tls, i in model.intersections.items() if i.crosswalks]
    assert len(with_crosswalks) >= 6
    unused = [tls for tls in with_crosswalks if pedestrians[tls] == 0]
    assert not unused  # pedestrians reach every signalised crosswalk
    assert json.loads((run_dir / "run.json").read_text())["shield"]["violations"] == 0


def test_gzipped_export_builds_the_same_network(sunnyvale: BuildReport, tmp_path: Path) -> None:
    """A user's own build of the same map (``scenario build``), from a .gz, is the same."""
    packed = tmp_path / "sunnyvale.osm.gz"
    with lzma.open(OSM_FILE, "rb") as src, gzip.open(packed, "wb") as dst:
        shutil.copyfileobj(src, dst)
    again = build_osm_scenario(
        packed, "sunnyvale-gz", profile=PEMS_I280, window=DemandWindow(), seed=1
    )
    assert (again.edges, again.signals) == (sunnyvale.edges, sunnyvale.signals)
    assert "sunnyvale-gz" in list_built_scenarios()


def test_not_osm_xml_is_a_scenario_error(cache: Path, tmp_path: Path) -> None:
    net = tmp_path / "a.net.xml"
    net.write_text('<?xml version="1.0"?><net version="1.20"></net>')
    with pytest.raises(ScenarioError, match="is not OSM XML"):
        build_osm_scenario(net, "bad", profile=PEMS_I280, window=DemandWindow())
    text = tmp_path / "notes.osm"
    text.write_text("this is not xml at all")
    with pytest.raises(ScenarioError, match="is not OSM XML"):
        build_osm_scenario(text, "bad", profile=PEMS_I280, window=DemandWindow())
    with pytest.raises(ScenarioError, match="not found"):
        build_osm_scenario(
            tmp_path / "missing.osm", "bad", profile=PEMS_I280, window=DemandWindow()
        )
    assert "bad" not in list_built_scenarios()


def test_area_without_signals_is_a_scenario_error(cache: Path, tmp_path: Path) -> None:
    osm = tmp_path / "quiet.osm"
    osm.write_text(
        '<?xml version="1.0"?><osm version="0.6">'
        '<node id="1" lat="37.38" lon="-122.00"/><node id="2" lat="37.381" lon="-122.00"/>'
        '<way id="10"><nd ref="1"/><nd ref="2"/><tag k="highway" v="residential"/></way>'
        "</osm>"
    )
    with pytest.raises(ScenarioError, match="no traffic signals"):
        build_osm_scenario(osm, "quiet", profile=PEMS_I280, window=DemandWindow())


def test_bad_names_and_levels_are_refused(cache: Path, tmp_path: Path) -> None:
    osm = tmp_path / "x.osm"
    with pytest.raises(ScenarioError, match="scenario name"):
        build_osm_scenario(osm, "resco:x", profile=PEMS_I280, window=DemandWindow())
    for level in (0.0, float("inf"), 1e9):
        with pytest.raises(ScenarioError, match="more than 0 and at most 100,000"):
            build_osm_scenario(
                osm, "x", profile=PEMS_I280, window=DemandWindow(), peak_veh_per_hour=level
            )
    with pytest.raises(ScenarioError, match="cannot keep"):
        build_osm_scenario(
            osm, "x", profile=PEMS_I280, window=DemandWindow(), keep_types=["motorway"]
        )


def _crosslight(cache: Path, *args: str) -> subprocess.CompletedProcess[str]:
    env = {**os.environ, "CROSSLIGHT_CACHE": str(cache), "COLUMNS": "250"}
    env.pop("CROSSLIGHT_SCENARIOS", None)
    return subprocess.run(
        [sys.executable, "-m", "crosslight.cli", *args],
        capture_output=True, text=True, env=env, check=False,
    )  # fmt: skip


def test_scenario_list_shows_sunnyvale_with_its_licence(cache: Path) -> None:
    """Listing does not build anything: description and licence line come without SUMO."""
    proc = _crosslight(cache, "scenario", "list")
    assert proc.returncode == 0, proc.stderr
    lines = proc.stdout.splitlines()
    at = next(i for i, ln in enumerate(lines) if ln.startswith("│ sunnyvale "))
    row = "\n".join(lines[at : at + 4])
    assert "north-east Sunnyvale" in row
    assert "Map data © OpenStreetMap contributors, ODbL 1.0" in row
    assert "note:" not in proc.stdout


def test_built_in_names_are_refused_for_user_builds(cache: Path, tmp_path: Path) -> None:
    osm = tmp_path / "mine.osm"
    osm.write_text('<?xml version="1.0"?><osm version="0.6"></osm>')
    for name in ("sunnyvale", "grid"):
        with pytest.raises(ScenarioError, match="taken by the built-in"):
            build_osm_scenario(osm, name, profile=PEMS_I280, window=DemandWindow())
        proc = _crosslight(cache, "scenario", "build", "--osm", str(osm), "--name", name)
        assert proc.returncode == 2
        assert proc.stderr.strip().splitlines() == [
            f"error: scenario name {name!r} is taken by the built-in scenario {name!r}: "
            f"choose another name (e.g. {name}-mine)"
        ]


def test_an_older_user_build_named_sunnyvale_is_hidden_by_the_built_in(
    source: OsmScenario, cache: Path, tmp_path: Path
) -> None:
    """Built with ``scenario build --name sunnyvale`` before the name was reserved."""
    old = cache / "scenarios" / "sunnyvale"
    shutil.copytree(source.folder, old)
    try:
        assert isinstance(get_source("sunnyvale"), SunnyvaleSource)
        assert list_sources().count("sunnyvale") == 1
        assert shadowed_builds() == ["sunnyvale"]
        proc = _crosslight(cache, "scenario", "list")
        assert proc.returncode == 0, proc.stderr
        assert "note: the scenario you stored as 'sunnyvale' is hidden by the built-in" in (
            proc.stdout.replace("\n", " ")
        )
    finally:
        shutil.rmtree(old)


def test_fetch_under_a_built_in_name_fails_before_downloading(cache: Path, tmp_path: Path) -> None:
    proc = _crosslight(
        cache, "scenario", "fetch", "--bbox", "-122.0116,37.3779,-121.9956,37.3905",
        "--name", "sunnyvale", "--out", str(tmp_path / "maps"),
    )  # fmt: skip
    assert proc.returncode == 2
    assert "taken by the built-in scenario 'sunnyvale'" in proc.stderr
    assert not (tmp_path / "maps").exists()

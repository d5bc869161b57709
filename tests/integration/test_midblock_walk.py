"""A mid-block pedestrian signal whose own program never gives WALK.

netconvert writes, for a signalised crossing in the middle of a road (an OSM node tagged
``highway=traffic_signals`` + ``crossing=traffic_signals``), the program green, yellow,
all-red, with the crossing red throughout. Before, ``sumo-actuated`` and ``sumo-delay``
adapted those phases as they were, so their pedestrians waited for a gap in the traffic
as under ``sumo-static`` (89.7 s on a roundabout's four entry crossings, against 5.5 s
under actuated-4), and the build report dropped crosslight's own warning about it
whenever netconvert itself had warned of nothing."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import pytest

import crosslight
from crosslight.control.native import (
    ADDED_ALL_RED_S,
    SumoAdaptiveSettings,
    program_with_walks,
    unserved_crosswalks,
)
from crosslight.model.build import build_network_model
from crosslight.model.topology import ProgramPhase
from crosslight.scenarios.build_report import BuildReport, render_build_report
from crosslight.scenarios.demand import PEMS_I280, DemandWindow
from crosslight.scenarios.osm import build_osm_scenario

pytestmark = pytest.mark.integration

_OSM = """<?xml version="1.0"?>
<osm version="0.6">
<node id="1" lat="51.5000000" lon="-0.1045000" version="1"/>
<node id="2" lat="51.5000000" lon="-0.1000000" version="1">
<tag k="highway" v="traffic_signals"/><tag k="crossing" v="traffic_signals"/></node>
<node id="3" lat="51.5000000" lon="-0.0955000" version="1"/>
<way id="10" version="1"><nd ref="1"/><nd ref="2"/><nd ref="3"/>
<tag k="highway" v="secondary"/><tag k="lanes" v="2"/></way>
</osm>
"""


@pytest.fixture(scope="module")
def built(tmp_path_factory: pytest.TempPathFactory) -> BuildReport:
    folder = tmp_path_factory.mktemp("midblock")
    osm = folder / "midblock.osm"
    osm.write_text(_OSM)
    return build_osm_scenario(osm, "midblock", profile=PEMS_I280, window=DemandWindow(),
                              store=folder / "store")  # fmt: skip


def test_the_program_never_gives_walk_and_the_build_report_says_so(built: BuildReport) -> None:
    inter = build_network_model(built.net_file)["2"]
    assert unserved_crosswalks(inter) == (0,)
    lines = render_build_report(built)
    assert built.warning_count == 0  # netconvert warned of nothing ...
    assert any("never gets WALK" in line for line in lines)  # ... and the report still says it


def test_the_adaptive_programs_add_a_walk_phase(built: BuildReport) -> None:
    inter = build_network_model(built.net_file)["2"]
    (crossing,) = inter.crosswalks[0].links
    phases = program_with_walks(inter, SumoAdaptiveSettings())
    added = [phase for phase, k in phases if k is None]
    assert [k for _, k in phases if k is not None] == list(range(len(inter.program)))
    walks = [p for p in added if p.state[crossing] == "G"]
    assert len(walks) == 1 and walks[0].duration_s >= 7  # the MUTCD WALK
    vehicles = [i for i in range(inter.n_links) if not inter.links[i].is_pedestrian]
    assert all(walks[0].state[i] == "r" for i in vehicles)
    # it follows a phase with every vehicle red, and a clearance with everything red follows
    states = [p.state for p, _ in phases]
    at = states.index(walks[0].state)
    assert all(states[at - 1][i] == "r" for i in vehicles)
    assert set(states[at + 1]) == {"r"}


def test_pedestrians_get_walk_under_sumo_actuated(
    built: BuildReport, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("CROSSLIGHT_SCENARIOS", str(built.folder.parent))
    waits = {}
    for controller in ("sumo-static", "sumo-actuated", "sumo-delay"):
        summary = crosslight.run("midblock", controller, duration_s=600,
                                 out=tmp_path / controller).summary  # fmt: skip
        assert summary["monitor_latches"] == 0 and summary["ped_loaded"] > 0
        waits[controller] = summary["ped_wait_mean_s"]
    assert waits["sumo-actuated"] < waits["sumo-static"] / 2, waits
    assert waits["sumo-delay"] < waits["sumo-static"] / 2, waits


def test_without_an_all_red_the_walk_follows_a_full_yellow_or_nothing(built: BuildReport) -> None:
    inter = build_network_model(built.net_file)["2"]
    settings = SumoAdaptiveSettings()
    no_all_red = replace(inter, program=(ProgramPhase("GGr", 72), ProgramPhase("yyr", 6)))
    states = [(p.state, p.duration_s) for p, _ in program_with_walks(no_all_red, settings)]
    assert states[:3] == [("GGr", 72), ("yyr", 6), ("rrr", ADDED_ALL_RED_S)]
    assert states[3] == ("rrG", settings.min_walk_s) and states[4][0] == "rrr"
    # a yellow that leaves a vehicle green is no place to stop every vehicle: no WALK added
    partial = replace(inter, program=(ProgramPhase("GGr", 72), ProgramPhase("Gyr", 6)))
    assert [k for _, k in program_with_walks(partial, settings)] == [0, 1]

"""The crossing watch on real SUMO: netconvert's own programs give vehicles green across wide
crossings that people are still on; the shield never does (same map, same demand)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from _small_nets import clean_run, netgenerate_grid

pytestmark = pytest.mark.integration


def _cut_offs(line: str) -> dict[str, object]:
    folder = Path(line.rsplit("files in ", 1)[1])
    watch = json.loads((folder / "run.json").read_text())["crossing_watch"]
    assert isinstance(watch, dict)
    return watch


def test_sumo_programs_cut_pedestrians_off_and_the_shield_does_not(tmp_path: Path) -> None:
    # two lanes each way and a turn lane: crossings of ~16 m, longer than the program's
    # pedestrian clearance (its 5 s of red crossings before the vehicle yellow, plus the yellow)
    net = netgenerate_grid(tmp_path / "wide.net.xml", 2, "-L", "2", "--turn-lanes", "1",
                           "--sidewalks.guess", "--crossings.guess")  # fmt: skip
    options = ("--ped-rate", "high", "--duration", "900")
    programs = clean_run(net, "sumo-static", tmp_path / "static", *options)
    shielded = clean_run(net, "max-pressure", tmp_path / "mp", *options)
    by_programs, by_shield = _cut_offs(programs), _cut_offs(shielded)
    assert by_programs["intersections_watched"] == by_shield["intersections_watched"] == 4
    events = by_programs["pedestrian_cut_offs"]
    assert isinstance(events, int) and events > 0
    persons = by_programs["persons_cut_off"]
    assert isinstance(persons, int) and persons >= events
    assert f"pedestrians cut off {events};" in programs
    assert by_shield["pedestrian_cut_offs"] == 0 and "pedestrians cut off 0;" in shielded

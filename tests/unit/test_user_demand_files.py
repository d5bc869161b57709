"""Reading the user's demand files (no SUMO): counts CSV, departures per slice, file keys."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from crosslight.errors import ConfigError
from crosslight.scenarios.user_demand import (
    UserDemand,
    counts_to_edgedata,
    read_counts,
    vehicle_rates,
)


def test_counts_become_routesampler_intervals(tmp_path: Path) -> None:
    path = tmp_path / "c.csv"
    path.write_text("begin,end,edge,count\n0,900,a,10\n900,1800,a,12\n0,900,b,3\n")
    rows = read_counts(path)
    assert rows[0] == (0.0, 900.0, "a", 10.0)
    root = ET.parse(counts_to_edgedata(rows, tmp_path / "e.xml")).getroot()
    intervals = root.findall("interval")
    assert [(i.get("begin"), i.get("end")) for i in intervals] == [("0", "900"), ("900", "1800")]
    assert {e.get("id"): e.get("entered") for e in intervals[0]} == {"a": "10", "b": "3"}


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("begin,end,count\n0,1,2\n", "missing column"),
        ("begin,end,edge,count\n0,x,a,1\n", "must be numbers"),
        ("begin,end,edge,count\n5,1,a,1\n", "end > begin"),
        ("begin,end,edge,count\n", "no rows"),
    ],
)
def test_bad_counts_are_config_errors(tmp_path: Path, text: str, message: str) -> None:
    path = tmp_path / "c.csv"
    path.write_text(text)
    with pytest.raises(ConfigError, match=message):
        read_counts(path)


def test_vehicle_rates_per_slice_count_vehicles_and_flows(tmp_path: Path) -> None:
    routes = tmp_path / "r.rou.xml"
    routes.write_text(
        "<routes>"
        '<vehicle id="v1" depart="10"><route edges="a"/></vehicle>'
        '<trip id="t1" depart="950" from="a" to="b"/>'
        '<flow id="f" begin="0" end="900" number="9" from="a" to="b"/>'
        '<person id="p" depart="5"><walk edges="a"/></person>'
        "</routes>"
    )
    rates = vehicle_rates([routes], 1200)
    assert rates == [pytest.approx(10 * 4), pytest.approx(1 * 3600 / 300)]


def test_user_demand_needs_exactly_one_existing_source(tmp_path: Path) -> None:
    assert UserDemand.from_options(None, None) is None
    with pytest.raises(ConfigError, match="not found"):
        UserDemand.from_options(["missing.rou.xml"])
    a = tmp_path / "a.rou.xml"
    a.write_text("<routes/>")
    c = tmp_path / "c.csv"
    c.write_text("begin,end,edge,count\n")
    with pytest.raises(ConfigError, match="not both"):
        UserDemand.from_options([a], c)
    first = UserDemand.from_options([f"{a},{a}"])
    assert first is not None and first.routes == (a.resolve(), a.resolve())
    a.write_text("<routes></routes>")
    second = UserDemand.from_options([a])
    assert second is not None and second.key != first.key  # contents decide the key

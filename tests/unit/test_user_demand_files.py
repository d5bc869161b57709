"""Reading the user's demand files (no SUMO): counts CSV, departures per slice, file keys."""

from __future__ import annotations

import gzip
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from crosslight.errors import ConfigError
from crosslight.scenarios.demand import SLICE_S
from crosslight.scenarios.routes import count_departures, sumo_seconds
from crosslight.scenarios.user_demand import (
    UserDemand,
    check_route_files,
    counts_to_edgedata,
    read_counts,
    vehicle_rates,
    window_begin,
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


def test_the_day_starts_at_the_first_departure_only_when_none_falls_in_it(
    tmp_path: Path,
) -> None:
    late = tmp_path / "late.rou.xml"  # seconds of the day: 7:00 onwards
    late.write_text(
        "<routes>"
        '<trip id="t1" depart="25230.5" from="a" to="b"/>'
        '<flow id="f" begin="25800" end="26700" number="9" from="a" to="b"/>'
        '<person id="p" depart="100"><walk edges="a"/></person>'
        "</routes>"
    )
    assert window_begin([late], 600) == 25230
    # its departures counted from there, per 15-minute slice
    # slice 1: t1 and the flow at 25800-26100; slice 2 (300 s): the flow at 26200-26400
    assert vehicle_rates([late], 1200, 25230) == [pytest.approx(5 * 4), pytest.approx(3 * 12)]
    assert window_begin([late], 26000) == 0  # a vehicle departs in [0, 26000): from 0
    early = tmp_path / "early.rou.xml"
    early.write_text('<routes><trip id="t" depart="599" from="a" to="b"/></routes>')
    assert window_begin([early], 600) == 0
    assert window_begin([tmp_path / "late.rou.xml", early], 600) == 0
    nobody = tmp_path / "nobody.rou.xml"
    nobody.write_text('<routes><person id="p" depart="9000"><walk edges="a"/></person></routes>')
    assert window_begin([nobody], 600) == 0  # no vehicle at all: nothing to follow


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
    b = tmp_path / "b.rou.xml"
    b.write_text("<routes/>")
    first = UserDemand.from_options([f"{a},{b}"])
    assert first is not None and first.routes == (a.resolve(), b.resolve())
    # one file twice: SUMO would refuse its ids the second time, in every run of a study
    with pytest.raises(ConfigError, match=r"a\.rou\.xml is given twice"):
        UserDemand.from_options([f"{a},{tmp_path}/../{tmp_path.name}/a.rou.xml"])
    a.write_text("<routes></routes>")
    second = UserDemand.from_options([a])
    assert second is not None and second.key != first.key  # contents decide the key


NET = (
    '<net><edge id="a"><lane id="a_0"/></edge><edge id="b"><lane id="b_0"/></edge>'
    '<edge id=":j_0" function="internal"/></net>'
)


def _written(path: Path, text: str) -> Path:
    path.write_text(text)
    return path


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("<routes><vehicle", "not readable XML"),
        ("<net/>", r"expected a SUMO <routes> file, found <net>"),
        ("<additional/>", "hold no vehicle, trip or flow"),  # read as SUMO reads it
        (
            '<additional><inductionLoop id="d" lane="a_0" pos="1" period="60" file="NUL"/>'
            "</additional>",
            "<inductionLoop> is not demand",
        ),
        (
            '<routes><vehicle id="v" depart="0"><route edges="a zz"/></vehicle></routes>',
            r"edge 'zz' \(vehicle 'v'\) is not in the network n.net.xml",
        ),
        ('<routes><flow id="f" begin="0" end="9" number="1" from="a" to="q"/></routes>', "'q'"),
        ('<routes><vType id="car"/></routes>', "hold no vehicle, trip or flow"),
        ('<routes><person id="p" depart="0"><walk edges="a"/></person></routes>', "only persons"),
        (
            '<routes><flow id="f" begin="0" end="9" number="1" fromTaz="w" toTaz="e"/></routes>',
            r"zone 'w' \(flow 'f'\) is defined in none of r.rou.xml",
        ),
        (
            '<additional><taz id="w" edges="a"/>'
            '<flow id="f" begin="0" end="9" number="1" fromTaz="w" toTaz="w"/></additional>',
            "defines places SUMO reads from an additional file .* and holds vehicles",
        ),
        ('<tazs><taz id="w" edges="a zz"/></tazs>', r"edge 'zz' \(taz 'w'\) is not in"),
    ],
)
def test_route_files_are_refused_before_work(tmp_path: Path, text: str, message: str) -> None:
    routes = _written(tmp_path / "r.rou.xml", text)
    with pytest.raises(ConfigError, match=message):
        check_route_files(_written(tmp_path / "n.net.xml", NET), UserDemand(routes=(routes,)))


def _vehicle(vid: str, depart: str, extra: str = "") -> str:
    return f'<vehicle id="{vid}" depart="{depart}"{extra}><route edges="a b"/></vehicle>'


@pytest.mark.parametrize(
    ("body", "message"),
    [
        (_vehicle("v1", "10") + _vehicle("v2", "5"),
         r"vehicle 'v2' departs at 5 s after vehicle 'v1' at 10 s"),
        ('<flow id="f" begin="60" end="90" number="2" from="a" to="b"/>' + _vehicle("v", "0"),
         r"vehicle 'v' departs at 0 s after flow 'f' at 60 s"),
        (_vehicle("v", "0:01:00") + '<person id="p" depart="30"><walk edges="a"/></person>',
         r"person 'p' departs at 30 s after vehicle 'v' at 60 s"),
        # a public transport line does not move the latest departure; a later one still counts
        (_vehicle("bus", "50", ' line="7"') + _vehicle("v", "10") + _vehicle("w", "5"),
         r"vehicle 'w' departs at 5 s after vehicle 'v' at 10 s"),
    ],
)  # fmt: skip
def test_a_route_file_out_of_departure_order_is_refused(
    tmp_path: Path, body: str, message: str
) -> None:
    """SUMO reads a route file ahead in time and drops, with a warning crosslight's SUMO
    does not print, whatever departs before a departure above it in the file."""
    routes = _written(tmp_path / "r.rou.xml", f"<routes>{body}</routes>")
    with pytest.raises(ConfigError, match=message) as refused:
        check_route_files(_written(tmp_path / "n.net.xml", NET), UserDemand(routes=(routes,)))
    assert "sort_routes.py" in str(refused.value)


@pytest.mark.parametrize(
    "body",
    [
        _vehicle("v1", "5") + _vehicle("v2", "5") + _vehicle("v3", "6"),  # ties keep their order
        _vehicle("bus", "50", ' line="7"') + _vehicle("v", "10"),  # a line is read in advance
        _vehicle("v", "10") + _vehicle("t", "triggered"),  # no time of its own
        _vehicle("v", "10") + '<flow id="f" end="90" number="2" from="a" to="b"/>',  # no begin
    ],
)
def test_route_files_in_departure_order_pass(tmp_path: Path, body: str) -> None:
    routes = _written(tmp_path / "r.rou.xml", f"<routes>{body}</routes>")
    check_route_files(_written(tmp_path / "n.net.xml", NET), UserDemand(routes=(routes,)))


def test_the_order_counts_within_each_file(tmp_path: Path) -> None:
    """SUMO reads each route file with its own reader: two files may interleave."""
    early = _written(tmp_path / "a.rou.xml", f"<routes>{_vehicle('a', '100')}</routes>")
    late = _written(tmp_path / "b.rou.xml", f"<routes>{_vehicle('b', '0')}</routes>")
    net = _written(tmp_path / "n.net.xml", NET)
    check_route_files(net, UserDemand(routes=(early, late)))


@pytest.mark.parametrize(
    ("first", "second", "message"),
    [
        (_vehicle("v", "0"), _vehicle("v", "5"), r"vehicle 'v' is defined in .*a\.rou\.xml and in"),
        (_vehicle("v", "0"), '<trip id="v" depart="5" from="a" to="b"/>', r"trip 'v'"),
        ('<vType id="car"/>', '<vTypeDistribution id="car"/>', r"vTypeDistribution 'car'"),
        ('<route id="r" edges="a b"/>', '<route id="r" edges="a"/>', r"route 'r'"),
    ],
)  # fmt: skip
def test_an_id_defined_twice_across_route_files_is_refused(
    tmp_path: Path, first: str, second: str, message: str
) -> None:
    """SUMO does not start with two of one id ("Another vehicle with the id 'v' exists"):
    before, every run of a study failed alike."""
    a = _written(tmp_path / "a.rou.xml", f"<routes>{first}</routes>")
    b = _written(tmp_path / "b.rou.xml", f"<routes>{second}</routes>")
    net = _written(tmp_path / "n.net.xml", NET)
    with pytest.raises(ConfigError, match=message):
        check_route_files(net, UserDemand(routes=(a, b)))


def test_ids_of_different_kinds_may_be_equal(tmp_path: Path) -> None:
    """As in SUMO: a route, a vehicle, a flow and a person may all be called 'x'."""
    body = (
        '<route id="x" edges="a b"/><vehicle id="x" depart="0" route="x"/>'
        '<flow id="x" begin="0" end="5" number="1" route="x"/>'
        '<person id="x" depart="0"><walk edges="a"/></person>'
    )
    routes = _written(tmp_path / "r.rou.xml", f"<routes>{body}</routes>")
    check_route_files(_written(tmp_path / "n.net.xml", NET), UserDemand(routes=(routes,)))


def test_route_files_on_their_network_pass(tmp_path: Path) -> None:
    routes = _written(
        tmp_path / "r.rou.xml",
        '<routes><vehicle id="v" depart="0"><route edges="a b"/></vehicle>'
        '<trip id="t" depart="3" from="a" to="b" via="b"/></routes>',
    )
    check_route_files(_written(tmp_path / "n.net.xml", NET), UserDemand(routes=(routes,)))


def test_a_source_with_the_users_demand_describes_only_its_network(tmp_path: Path) -> None:
    from crosslight.scenarios.grid import GridSource
    from crosslight.scenarios.netfile import NetFileSource
    from crosslight.scenarios.user_demand import with_user_demand

    routes = _written(tmp_path / "r.rou.xml", "<routes/>")
    net = _written(tmp_path / "n.net.xml", NET)
    for base, own_demand in ((GridSource(), "PeMS"), (NetFileSource(net), "random demand")):
        assert own_demand in base.description
        described = with_user_demand(base, UserDemand(routes=(routes,))).description
        assert described.startswith(base.network_description), described
        assert own_demand not in described
        assert described.endswith("demand from route files r.rou.xml")


SLICE_HOURS = SLICE_S / 3600


@pytest.mark.parametrize(
    ("flow", "expected"),
    [
        ('begin="0" end="1000" probability="0.1"', 100),  # binomial: 0.1 a second
        ('begin="0" end="1000" period="exp(0.05)"', 50),  # Poisson: 0.05 a second
        ('begin="0" end="1000" period="20"', 50),
        ('begin="0" end="1000" vehsPerHour="360"', 100),
        ('begin="0" end="1000" number="7"', 7),
        ('begin="0:00:00" end="0:16:40" number="7"', 7),  # H:M:S, as SUMO reads it
        ('begin="0" vehsPerHour="10"', 240),  # no end: SUMO's default, a day
    ],
)
def test_every_kind_of_flow_counts_its_expected_vehicles(
    tmp_path: Path, flow: str, expected: int
) -> None:
    routes = tmp_path / "f.rou.xml"
    routes.write_text(f'<routes><flow id="f" {flow} from="a" to="b"/></routes>')
    rates = vehicle_rates([routes], 86_400)
    assert sum(rates) * SLICE_HOURS == pytest.approx(expected)


def test_a_flow_of_probabilities_is_vehicle_demand(tmp_path: Path) -> None:
    # sumo-rl's 2x2 grid gives its demand this way; it was once refused as holding none
    net = tmp_path / "n.net.xml"
    net.write_text('<net><edge id="a"/><edge id="b"/></net>')
    routes = tmp_path / "p.rou.xml"
    routes.write_text(
        '<routes><flow id="f" from="a" to="b" begin="0" end="100000" probability="0.1"/></routes>'
    )
    check_route_files(net, UserDemand(routes=(routes,)))  # no error


def test_departures_in_clock_time_place_the_window(tmp_path: Path) -> None:
    routes = tmp_path / "c.rou.xml"
    routes.write_text('<routes><trip id="t" depart="07:00:30" from="a" to="b"/></routes>')
    assert window_begin([routes], 600) == 25_230


@pytest.mark.parametrize(
    ("text", "seconds"),
    [("12.5", 12.5), ("07:00:00", 25_200.0), ("1:00:00:01", 86_401.0), (" 3 ", 3.0)],
)
def test_sumo_times_read_as_sumo_reads_them(text: str, seconds: float) -> None:
    assert sumo_seconds(text) == seconds


@pytest.mark.parametrize("text", ["1:30", "triggered", ""])
def test_what_is_not_a_sumo_time_is_a_value_error(text: str) -> None:
    with pytest.raises(ValueError):
        sumo_seconds(text)


def test_a_vehicle_type_no_file_defines_is_refused_before_work(tmp_path: Path) -> None:
    net = _written(tmp_path / "n.net.xml", NET)
    buses = _written(
        tmp_path / "buses.rou.xml",
        '<routes><flow id="b" type="bus" begin="0" end="60" number="2" from="a" to="b"/></routes>',
    )
    with pytest.raises(ConfigError, match=r"vehicle type 'bus' \(flow 'b'\) is defined in none"):
        check_route_files(net, UserDemand(routes=(buses,)))
    types = _written(
        tmp_path / "types.add.xml",
        '<additional><vTypeDistribution id="mix"><vType id="bus" vClass="bus"/>'
        "</vTypeDistribution></additional>",
    )
    check_route_files(net, UserDemand(routes=(types, buses)))  # defined: no error
    sumo_own = _written(
        tmp_path / "own.rou.xml",
        '<routes><trip id="t" type="DEFAULT_VEHTYPE" depart="0" from="a" to="b"/>'
        '<trip id="u" type="mix" depart="1" from="a" to="b"/></routes>',
    )
    check_route_files(net, UserDemand(routes=(types, sumo_own)))  # SUMO's own, a distribution


def test_gzip_compressed_route_files_are_read_as_sumo_reads_them(tmp_path: Path) -> None:
    """SUMO reads a gzip-compressed route file whatever its name (``.rou.xml.gz``, as demand
    often comes); before, crosslight refused one as "not readable XML"."""
    body = (
        '<routes><vehicle id="v" depart="1000"><route edges="a b"/></vehicle>'
        '<flow id="f" begin="1000" end="1900" number="9" from="a" to="b"/></routes>'
    )
    plain = _written(tmp_path / "r.rou.xml", body)
    packed = tmp_path / "r.rou.xml.gz"
    packed.write_bytes(gzip.compress(body.encode()))
    unnamed = tmp_path / "r2.rou.xml"  # compressed under a plain name: SUMO reads it too
    unnamed.write_bytes(packed.read_bytes())
    net = _written(tmp_path / "n.net.xml", NET)
    for routes in (packed, unnamed):
        check_route_files(net, UserDemand(routes=(routes,)))
        assert window_begin([routes], 900) == window_begin([plain], 900) == 1000
        assert vehicle_rates([routes], 900, 1000) == vehicle_rates([plain], 900, 1000)
        assert count_departures((routes,), 1000, 1900) == count_departures((plain,), 1000, 1900)
    assert count_departures((packed,), 1000, 1900) == (10, 0)
    # what a gzip file hides is checked like the rest: here an edge the network lacks
    wrong = tmp_path / "w.rou.xml.gz"
    wrong.write_bytes(gzip.compress(body.replace('"a b"', '"a zz"').encode()))
    with pytest.raises(ConfigError, match="edge 'zz'"):
        check_route_files(net, UserDemand(routes=(wrong,)))


def test_a_broken_gzip_route_file_is_refused(tmp_path: Path) -> None:
    broken = tmp_path / "r.rou.xml.gz"
    broken.write_bytes(gzip.compress(b"<routes></routes>")[:12])
    with pytest.raises(ConfigError, match=r"cannot read it .*complete gzip-compressed file"):
        check_route_files(_written(tmp_path / "n.net.xml", NET), UserDemand(routes=(broken,)))


def test_counts_from_a_spreadsheet_read_as_written(tmp_path: Path) -> None:
    """Excel's "CSV UTF-8" starts with a byte-order mark, and headers come capitalised:
    before, the first read as a missing 'begin' column, the second as four."""
    for name, data in (
        ("bom.csv", b"\xef\xbb\xbfbegin,end,edge,count\r\n0,900,a,10\r\n"),
        ("caps.csv", b"Begin,End,Edge,Count\n0,900,a,10\n"),
    ):
        path = tmp_path / name
        path.write_bytes(data)
        assert read_counts(path) == [(0.0, 900.0, "a", 10.0)]


@pytest.mark.parametrize(
    ("data", "message"),
    [
        (b"begin;end;edge;count\n0;900;a;10\n", "separates its columns with ';'"),
        (b"begin,end,edge,count\n0,900,caf\xe9,10\n", "is not UTF-8 text"),  # was a traceback
    ],
)
def test_counts_files_a_spreadsheet_may_write_are_one_error(
    tmp_path: Path, data: bytes, message: str
) -> None:
    path = tmp_path / "c.csv"
    path.write_bytes(data)
    with pytest.raises(ConfigError, match=message):
        read_counts(path)

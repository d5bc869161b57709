"""The bad-input catalogue: every command and every file type crosslight reads.

Each case must end with exit code 2, exactly one ``error:`` line on stderr naming the
problem, no traceback, and leave an existing results folder byte-identical. The command line
runs in this process (``crosslight.cli.main``) so that the catalogue takes seconds: nearly
every case fails before any simulation starts; a few run through the real entry point as a
subprocess at the end.
"""

from __future__ import annotations

import gzip
import hashlib
import shutil
import signal
import subprocess
import sys
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest

from crosslight.cli import main
from crosslight.experiment import store

pytestmark = pytest.mark.integration


@dataclass(frozen=True)
class Paths:
    """What a case may point at: the shared finished results and its own scratch folder."""

    results: Path  # a real compare's results: never to change
    tmp: Path

    @property
    def run(self) -> Path:
        """The one run folder of ``results``."""
        (folder,) = (p for p in store.runs_dir(self.results).iterdir() if p.is_dir())
        return folder

    def file(self, name: str, text: str | bytes) -> str:
        path = self.tmp / name
        path.parent.mkdir(parents=True, exist_ok=True)
        if isinstance(text, bytes):
            path.write_bytes(text)
        else:
            path.write_text(text)
        return str(path)

    def copy(self) -> Path:
        """A private copy of the results, for cases that damage one."""
        copy = self.tmp / "copy"
        if not copy.exists():
            shutil.copytree(self.results, copy)
        return copy

    def summary(self, content: bytes | None, damage: tuple[str, bytes] | None = None) -> str:
        """A copy of the results with summary.csv replaced (or removed), and optionally one
        run file damaged."""
        copy = self.copy()
        if content is None:
            (copy / store.SUMMARY_CSV).unlink()
        else:
            (copy / store.SUMMARY_CSV).write_bytes(content)
        if damage is not None:
            self.damaged(*damage)
        return str(copy)

    def damaged(self, name: str, content: bytes | None) -> str:
        """A copy of the results with one file of its run replaced (or removed)."""
        copy = self.copy()
        (run,) = (p for p in store.runs_dir(copy).iterdir() if p.is_dir())
        if content is None:
            (run / name).unlink()
        else:
            (run / name).write_bytes(content)
        return str(copy)


Args = Callable[[Paths], list[str]]
RUN = ["run", "--scenario", "grid", "--duration", "60"]
COMPARE = ["compare", "--scenario", "grid", "--controllers", "sumo-static", "--seeds", "1",
           "--duration", "60", "--ped-rates", "high"]  # fmt: skip
NET = '<net version="1.20"><location netOffset="0,0"/></net>'  # valid XML, no junctions


def _out(p: Paths) -> list[str]:
    return ["--out", str(p.tmp / "out")]


def _build(osm: str, name: str, *options: str) -> list[str]:
    """``crosslight scenario build`` of the OSM file ``osm`` under ``name``."""
    return ["scenario", "build", "--osm", osm, "--name", name, *options]


def _net_without_crossings(p: Paths) -> str:
    """A 2x2 signalised grid with no sidewalk or crossing (netgenerate's plain roads)."""
    net = p.tmp / "plain.net.xml"
    netgenerate = Path(sys.executable).with_name("netgenerate")
    subprocess.run(
        [str(netgenerate), "--grid", "--grid.number", "2", "--grid.attach-length", "100",
         "-j", "traffic_light", "--no-turnarounds", "true", "-o", str(net)],
        check=True, capture_output=True,
    )  # fmt: skip
    return str(net)


def _two_files_one_car(p: Paths) -> str:
    """Two route files with the same vehicle id, comma-separated as --routes takes them."""
    return f"{p.file('a.rou.xml', ONE_CAR)},{p.file('b.rou.xml', ONE_CAR)}"


def _net_unregulated(p: Paths) -> str:
    """A 2x2 grid of traffic_light_unregulated junctions: no right of way in the network."""
    net = p.tmp / "unregulated.net.xml"
    netgenerate = Path(sys.executable).with_name("netgenerate")
    subprocess.run(
        [str(netgenerate), "--grid", "--grid.number", "2", "--grid.attach-length", "100",
         "-j", "traffic_light_unregulated", "-o", str(net)],
        check=True, capture_output=True,
    )  # fmt: skip
    return str(net)


def _net_for_buses_only(p: Paths) -> str:
    """A 2x2 signalised grid whose roads only buses may use: no car trip can be made."""
    net = p.tmp / "buses.net.xml"
    netgenerate = Path(sys.executable).with_name("netgenerate")
    subprocess.run(
        [str(netgenerate), "--grid", "--grid.number", "2", "--grid.attach-length", "100",
         "-j", "traffic_light", "--no-turnarounds", "true", "--default.allow", "bus",
         "-o", str(net)],
        check=True, capture_output=True,
    )  # fmt: skip
    return str(net)


def _net_with_only_rail_lights(p: Paths) -> str:
    """A road crossing a railway at a level crossing between two rail signals: sumolib
    lists three traffic lights, none of them with a program crosslight could drive."""
    nodes = [("W", -300, 0, "priority"), ("E", 300, 0, "priority"), ("R", 0, 0, "rail_crossing"),
             ("N", 0, 400, "priority"), ("NS", 0, 150, "rail_signal"),
             ("SS", 0, -150, "rail_signal"), ("S", 0, -400, "priority")]  # fmt: skip
    edges = [("WR", "W", "R", ""), ("RE", "R", "E", ""), ("ER", "E", "R", ""),
             ("RW", "R", "W", ""), ("r1", "N", "NS", "rail"), ("r2", "NS", "R", "rail"),
             ("r3", "R", "SS", "rail"), ("r4", "SS", "S", "rail")]  # fmt: skip
    nod = p.file(
        "rail.nod.xml",
        "<nodes>"
        + "".join(f'<node id="{i}" x="{x}" y="{y}" type="{t}"/>' for i, x, y, t in nodes)
        + "</nodes>",
    )
    edg = p.file("rail.edg.xml", "<edges>" + "".join(
        f'<edge id="{i}" from="{a}" to="{b}"' + (f' allow="{c}"' if c else "") + "/>"
        for i, a, b, c in edges) + "</edges>")  # fmt: skip
    net = p.tmp / "railway.net.xml"
    netconvert = Path(sys.executable).with_name("netconvert")
    subprocess.run([str(netconvert), "-n", nod, "-e", edg, "-o", str(net)], check=True,
                   capture_output=True)  # fmt: skip
    return str(net)


PERSON = '<person id="p" depart="0"><walk from="A0B0" to="B0A0"/></person>'
VTYPE_ONLY = '<routes><vType id="car"/></routes>'
ONE_CAR = '<routes><vehicle id="v1" depart="0"><route edges="A1B1"/></vehicle></routes>'
ELSEWHERE = '<routes><vehicle id="v1" depart="0"><route edges="A1B1 Nowhere1"/></vehicle></routes>'
PLAIN_COMPARE = ["compare", "--scenario"]
# a stop on A1B1's sidewalk (lane 0): SUMO's error when the flow's vehicle is inserted
BAD_STOP = (
    '<routes><flow id="b" begin="0" end="60" number="1" from="A1B1" to="B1C1">'
    '<stop lane="A1B1_0" endPos="40" duration="5"/></flow></routes>'
)
# SUMO would drop v2 (it departs before v1, above it in the file) without a word
UNSORTED = (
    '<routes><vehicle id="v1" depart="20"><route edges="A1B1"/></vehicle>'
    '<vehicle id="v2" depart="10"><route edges="A1B1"/></vehicle></routes>'
)


CASES: dict[str, tuple[Args, str]] = {
    # --- run: options ---------------------------------------------------------------------
    "run-unknown-scenario": (lambda p: ["run", "--scenario", "nowhere", *_out(p)], "nowhere"),
    "run-bad-grid-size": (lambda p: ["run", "--scenario", "grid:5by5", *_out(p)], "grid:5by5"),
    "run-grid-too-big": (lambda p: ["run", "--scenario", "grid:30x30", *_out(p)], "26"),
    "run-unknown-controller": (lambda p: [*RUN, "--controller", "nope", *_out(p)], "nope"),
    "run-bad-ped-rate": (lambda p: [*RUN, "--ped-rate", "extreme", *_out(p)], "extreme"),
    "run-duration-zero": (lambda p: ["run", "--duration", "0", *_out(p)], "--duration"),
    "run-duration-negative": (lambda p: ["run", "--duration", "-5", *_out(p)], "--duration"),
    "run-duration-huge": (
        lambda p: ["run", "--duration", "1000000000000", *_out(p)],
        "one day",
    ),
    "run-duration-not-int": (lambda p: ["run", "--duration", "abc", *_out(p)], "duration"),
    "run-seed-negative": (lambda p: [*RUN, "--seed", "-1", *_out(p)], "--seed"),
    "run-train-days-negative": (
        lambda p: [*RUN, "--controller", "maql", "--train-days", "-1", *_out(p)],
        "--train-days",
    ),
    "run-bad-actions": (
        lambda p: [*RUN, "--controller", "max-pressure", "--actions", "5", *_out(p)],
        "5",
    ),
    "run-bad-timing": (lambda p: [*RUN, "--timing", "sometimes", *_out(p)], "sometimes"),
    "run-bad-backend": (lambda p: [*RUN, "--backend", "carrier-pigeon", *_out(p)], "backend"),
    "run-gui-delay-negative": (lambda p: [*RUN, "--gui-delay", "-1", *_out(p)], "--gui-delay"),
    "run-teleport-negative": (
        lambda p: [*RUN, "--time-to-teleport", "-5", *_out(p)],
        "--time-to-teleport",
    ),
    "run-unknown-option": (lambda p: [*RUN, "--colour", "red", *_out(p)], "--colour"),
    "run-interval-longer-than-day": (
        lambda p: [*RUN, "--controller", "maql", "--decision-interval", "100", *_out(p)],
        "longer than the day",
    ),
    "run-train-days-for-baseline": (
        lambda p: [*RUN, "--controller", "fixed-4", "--train-days", "3", *_out(p)],
        "--train-days",
    ),
    "run-epsilon-for-baseline": (
        lambda p: [*RUN, "--controller", "fixed-4", "--epsilon", "0.1", *_out(p)],
        "--epsilon",
    ),
    "run-weights-for-max-pressure": (
        lambda p: [*RUN, "--controller", "max-pressure", "--weights", "1,1,1", *_out(p)],
        "--weights",
    ),
    "run-load-policy-for-baseline": (
        lambda p: [
            *RUN,
            "--controller",
            "fixed-4",
            "--load-policy",
            p.file("p.npz", b"x"),
            *_out(p),
        ],
        "--load-policy",
    ),
    "run-ped-rate-on-vehicle-only-map": (
        lambda p: ["run", "--scenario", "resco:cologne8", "--ped-rate", "high", *_out(p)],
        "vehicle-only",
    ),
    "run-bad-exploration": (
        lambda p: [*RUN, "--controller", "maql", "--exploration", "foo", *_out(p)],
        "foo",
    ),
    # --- run: paths and files -------------------------------------------------------------
    "run-load-policy-missing": (
        lambda p: [
            *RUN,
            "--controller",
            "maql",
            "--load-policy",
            str(p.tmp / "none.npz"),
            *_out(p),
        ],
        "not found",
    ),
    "run-load-policy-garbage": (
        lambda p: [
            *RUN,
            "--controller",
            "maql",
            "--load-policy",
            p.file("g.npz", b"garbage"),
            *_out(p),
        ],
        "g.npz",
    ),
    "run-save-policy-no-folder": (
        lambda p: [
            *RUN,
            "--controller",
            "maql",
            "--save-policy",
            str(p.tmp / "no/p.npz"),
            *_out(p),
        ],
        "--save-policy",
    ),
    "run-save-policy-is-folder": (
        lambda p: [*RUN, "--controller", "maql", "--save-policy", str(p.tmp), *_out(p)],
        "is a folder",
    ),
    "run-out-is-a-file": (lambda p: [*RUN, "--out", p.file("f", "x")], "is a file"),
    "run-out-under-a-file": (lambda p: [*RUN, "--out", p.file("f", "x") + "/sub"], "is a file"),
    "run-finished-without-force": (
        lambda p: [
            "run",
            "--scenario",
            "grid",
            "--controller",
            "sumo-static",
            "--seed",
            "1",
            "--duration",
            "60",
            "--ped-rate",
            "high",
            "--out",
            str(p.results),
        ],
        "--force",
    ),
    "run-network-missing": (
        lambda p: ["run", "--scenario", str(p.tmp / "gone.net.xml"), *_out(p)],
        "gone.net.xml",
    ),
    "run-network-garbage": (
        lambda p: ["run", "--scenario", p.file("bad.net.xml", "<net><edge"), *_out(p)],
        "bad.net.xml",
    ),
    "run-network-without-signals": (
        lambda p: ["run", "--scenario", p.file("empty.net.xml", NET), *_out(p)],
        "empty.net.xml",
    ),
    "run-network-with-only-rail-signals": (
        lambda p: ["run", "--scenario", _net_with_only_rail_lights(p), *_out(p)],
        "rail signals or level crossings",
    ),
    "run-network-unregulated-signals": (  # nothing says which movements conflict
        lambda p: ["run", "--scenario", _net_unregulated(p), *_out(p)],
        "are traffic_light_unregulated",
    ),
    "compare-network-unregulated-signals": (
        lambda p: [*PLAIN_COMPARE, _net_unregulated(p), "--controllers", "sumo-static", *_out(p)],
        "junction type traffic_light",
    ),
    "run-routes-missing": (
        lambda p: [*RUN, "--routes", str(p.tmp / "gone.rou.xml"), *_out(p)],
        "gone.rou.xml",
    ),
    "run-routes-garbage": (
        lambda p: [*RUN, "--routes", p.file("bad.rou.xml", "<routes><vehicle"), *_out(p)],
        "bad.rou.xml",
    ),
    "run-counts-missing": (
        lambda p: [*RUN, "--counts", str(p.tmp / "gone.csv"), *_out(p)],
        "gone.csv",
    ),
    "run-counts-garbage": (
        lambda p: [*RUN, "--counts", p.file("bad.csv", "what,ever\n1,2\n"), *_out(p)],
        "bad.csv",
    ),
    "run-routes-unknown-edge": (
        lambda p: [*RUN, "--routes", p.file("e.rou.xml", ELSEWHERE), *_out(p)],
        "'Nowhere1' (vehicle 'v1') is not in the network",
    ),
    "run-routes-out-of-departure-order": (
        lambda p: [*RUN, "--routes", p.file("late.rou.xml", UNSORTED), *_out(p)],
        "sort it by departure time",
    ),
    "run-routes-stop-on-a-sidewalk": (  # SUMO stops during the run, not at its start
        lambda p: [
            *RUN,
            "--ped-rate",
            "none",
            "--routes",
            p.file("bus.rou.xml", BAD_STOP),
            *_out(p),
        ],
        "SUMO stopped the simulation at t = 1 s",
    ),
    "run-routes-stop-on-a-sidewalk-traci": (  # the socket is closed by then: no time asked
        lambda p: [
            *RUN,
            "--ped-rate",
            "none",
            "--backend",
            "traci",
            "--routes",
            p.file("bus.rou.xml", BAD_STOP),
            *_out(p),
        ],
        "SUMO stopped the simulation",
    ),
    "run-routes-without-vehicles": (
        lambda p: [*RUN, "--routes", p.file("t.rou.xml", VTYPE_ONLY), *_out(p)],
        "hold no vehicle",
    ),
    "run-routes-only-persons": (
        lambda p: [*RUN, "--routes", p.file("p.rou.xml", f"<routes>{PERSON}</routes>"), *_out(p)],
        "only persons",
    ),
    "run-no-car-may-drive-the-net": (
        lambda p: ["run", "--scenario", _net_for_buses_only(p), *_out(p)],
        "--routes",
    ),
    "compare-no-car-may-drive-the-net": (
        lambda p: [*PLAIN_COMPARE, _net_for_buses_only(p), "--controllers", "fixed-4", *_out(p)],
        "--routes",
    ),
    "run-peds-on-a-net-without-crossings": (
        lambda p: ["run", "--scenario", _net_without_crossings(p), "--ped-rate", "low", *_out(p)],
        "no pedestrian crossing",
    ),
    "run-routes-and-counts": (
        lambda p: [
            *RUN,
            "--routes",
            p.file("r.rou.xml", "<routes/>"),
            "--counts",
            p.file("c.csv", "begin,end,edge,count\n"),
            *_out(p),
        ],
        "",
    ),
    # --- compare --------------------------------------------------------------------------
    "compare-no-scenario": (lambda p: ["compare", *_out(p)], "--scenario"),
    "compare-unknown-scenario": (
        lambda p: ["compare", "--scenario", "nowhere", *_out(p)],
        "nowhere",
    ),
    "compare-grid-too-small": (
        lambda p: ["compare", "--scenario", "grid:1x4", *_out(p)],
        "grid:1x4",
    ),
    "compare-unknown-controller": (
        lambda p: [*COMPARE, "--controllers", "nope", *_out(p)],
        "nope",
    ),
    "compare-empty-controllers": (lambda p: [*COMPARE, "--controllers", ",", *_out(p)], "empty"),
    "compare-bad-ped-rate": (lambda p: [*COMPARE, "--ped-rates", "lots", *_out(p)], "lots"),
    "compare-ped-rate-on-vehicle-only-map": (
        lambda p: ["compare", "--scenario", "resco:cologne8", "--ped-rates", "high", *_out(p)],
        "vehicle-only",
    ),
    "compare-seeds-zero": (lambda p: [*COMPARE, "--seeds", "0", *_out(p)], "--seeds"),
    "compare-duration-zero": (lambda p: [*COMPARE, "--duration", "0", *_out(p)], "--duration"),
    "compare-duration-huge": (
        lambda p: [*COMPARE, "--duration", "100000000", *_out(p)],
        "one day",
    ),
    "compare-train-days-negative": (
        lambda p: [*COMPARE, "--controllers", "maql", "--train-days", "-1", *_out(p)],
        "--train-days",
    ),
    "compare-jobs-zero": (lambda p: [*COMPARE, "--jobs", "0", *_out(p)], "--jobs"),
    "compare-unknown-preset": (lambda p: [*COMPARE, "--preset", "huge", *_out(p)], "huge"),
    "compare-bad-eval": (lambda p: [*COMPARE, "--eval", "sometimes", *_out(p)], "--eval"),
    "compare-train-runs-zero": (
        lambda p: [*COMPARE, "--controllers", "maql", "--train-runs", "0", *_out(p)],
        "--train-runs",
    ),
    "compare-bad-exploration": (
        lambda p: [*COMPARE, "--controllers", "maql", "--exploration", "foo", *_out(p)],
        "foo",
    ),
    "compare-train-days-for-baselines": (
        lambda p: [*COMPARE, "--controllers", "fixed-4", "--train-days", "3", *_out(p)],
        "--train-days",
    ),
    "compare-exploration-for-baselines": (
        lambda p: [*COMPARE, "--controllers", "fixed-4", "--exploration", "ucb", *_out(p)],
        "--exploration",
    ),
    "compare-bad-actions": (lambda p: [*COMPARE, "--actions", "7", *_out(p)], "7"),
    "compare-bad-timing": (lambda p: [*COMPARE, "--timing", "whenever", *_out(p)], "whenever"),
    "compare-ped-max-wait-not-seconds": (
        lambda p: [*COMPARE, "--ped-max-wait", "soon", *_out(p)],
        "--ped-max-wait",
    ),
    "run-ped-max-wait-below-min-green": (
        lambda p: [*RUN, "--ped-max-wait", "2", *_out(p)],
        "--ped-max-wait",
    ),
    "compare-out-is-a-file": (lambda p: [*COMPARE, "--out", p.file("f", "x")], "is a file"),
    "compare-peds-on-a-net-without-crossings": (
        lambda p: [*PLAIN_COMPARE, _net_without_crossings(p), "--ped-rates", "none,high", *_out(p)],
        "no pedestrian crossing",
    ),
    "compare-routes-unknown-edge": (
        lambda p: [*COMPARE, "--routes", p.file("e.rou.xml", ELSEWHERE), *_out(p)],
        "'Nowhere1' (vehicle 'v1') is not in the network",
    ),
    "compare-routes-without-vehicles": (
        lambda p: [*COMPARE, "--routes", p.file("t.rou.xml", VTYPE_ONLY), *_out(p)],
        "hold no vehicle",
    ),
    "compare-routes-same-id-in-two-files": (  # SUMO would refuse to start every run
        lambda p: [*COMPARE, "--routes", _two_files_one_car(p), *_out(p)],
        "vehicle 'v1' is defined in",
    ),
    "compare-routes-missing": (
        lambda p: [*COMPARE, "--routes", str(p.tmp / "gone.rou.xml"), *_out(p)],
        "gone.rou.xml",
    ),
    "compare-config-missing": (
        lambda p: ["compare", "--config", str(p.tmp / "gone.toml"), *_out(p)],
        "gone.toml not found: check the --config path",
    ),
    "compare-config-binary": (
        lambda p: ["compare", "--config", p.file("b.toml", b"\xff\xfe\x00bad"), *_out(p)],
        "not a text file",
    ),
    "compare-config-garbage": (
        lambda p: ["compare", "--config", p.file("s.toml", "scenario = [unclosed"), *_out(p)],
        "TOML",
    ),
    "compare-config-unknown-key": (
        lambda p: [
            "compare",
            "--config",
            p.file("s.toml", 'scenario = "grid"\ncolour = 1\n'),
            *_out(p),
        ],
        "colour",
    ),
    "compare-config-wrong-type": (
        lambda p: ["compare", "--config", p.file("s.toml", "scenario = 3\n"), *_out(p)],
        "scenario",
    ),
    # --- report: every file it reads ------------------------------------------------------
    "report-missing-folder": (lambda p: ["report", str(p.tmp / "nothing")], "not found"),
    "report-zero-jobs": (lambda p: ["report", str(p.tmp), "--jobs", "0"], "--jobs must be 1"),
    "report-on-a-file": (lambda p: ["report", p.file("f", "x")], "f"),
    "report-empty-folder": (lambda p: ["report", str(p.tmp)], "no finished runs"),
    "report-garbage-summary": (
        lambda p: ["report", p.summary(b'\x00\xff\xfe garbage \x00\n"unclosed')],
        "summary",
    ),
    "report-summary-missing-columns": (
        lambda p: ["report", p.summary(b"run_id,seed\nx,1\n")],
        "lacks columns",
    ),
    "report-summary-bad-value": (
        lambda p: [
            "report",
            p.summary((p.results / "summary.csv").read_bytes().replace(b",1,", b",one,", 1)),
        ],
        "summary",
    ),
    "report-summary-empty": (lambda p: ["report", p.summary(b"\n")], "empty"),
    "report-corrupt-run-json": (
        lambda p: ["report", p.damaged("run.json", b"{not json")],
        "run.json",
    ),
    "report-old-schema-run-json": (
        lambda p: ["report", p.damaged("run.json", b'{"status": "done"}')],
        "schema version",
    ),
    "report-garbage-timeseries": (
        lambda p: ["report", p.damaged("timeseries.parquet", b"PAR1 garbage")],
        "timeseries.parquet",
    ),
    "report-truncated-tripinfo": (
        lambda p: ["report", p.damaged("tripinfo.xml", b"<tripinfos><tripinfo id=")],
        "tripinfo.xml",
    ),
    "report-missing-statistics": (
        lambda p: ["report", p.damaged("statistics.xml", None)],
        "statistics.xml",
    ),
    "report-rebuild-with-corrupt-run-json": (
        lambda p: ["report", p.summary(None, damage=("run.json", b"[]"))],
        "run.json",
    ),
    # --- scenario ---------------------------------------------------------------------------
    "scenario-show-unknown": (lambda p: ["scenario", "show", "nowhere"], "nowhere"),
    "scenario-show-bad-actions": (
        lambda p: ["scenario", "show", "grid", "--actions", "9"],
        "9",
    ),
    "scenario-build-missing-osm": (
        lambda p: _build(str(p.tmp / "gone.osm"), "x1"),
        "gone.osm",
    ),
    "scenario-build-garbage-osm": (
        lambda p: _build(p.file("bad.osm", "<osm><node"), "x2"),
        "bad.osm",
    ),
    "scenario-build-builtin-name": (
        lambda p: _build(p.file("a.osm", "<osm/>"), "grid"),
        "built-in",
    ),
    "scenario-build-compressed-osm": (
        lambda p: _build(p.file("a.osm", gzip.compress(b"<osm/>")), "x4"),
        "a.osm is gzip-compressed but not named so: rename it a.osm.gz",
    ),
    "scenario-build-infinite-peak": (
        lambda p: _build(p.file("a.osm", "<osm/>"), "x3", "--peak-veh-per-hour=inf"),
        "--peak-veh-per-hour must be more than 0 and at most 100,000",
    ),
    "scenario-build-bad-name": (
        lambda p: _build(p.file("a.osm", "<osm/>"), "a b!"),
        "scenario name",
    ),
    "scenario-build-bad-window": (
        lambda p: _build(p.file("a.osm", "<osm/>"), "x3", "--window", "25:00-26:00"),
        "",
    ),
    "scenario-build-bad-profile": (
        lambda p: _build(
            p.file("a.osm", "<osm/>"), "x4", "--profile", p.file("prof.csv", "nothing,here\n")
        ),
        "prof.csv",
    ),
    "scenario-fetch-bad-bbox": (
        lambda p: ["scenario", "fetch", "--bbox", "1,2,3", "--name", "x5"],
        "bbox",
    ),
}


def _tree(folder: Path) -> dict[str, str]:
    """Every file under ``folder`` by relative path, with the SHA-256 of its bytes."""
    return {
        str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(folder.rglob("*"))
        if p.is_file()
    }


@pytest.fixture(scope="module")
def results(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A real (short) compare's results folder."""
    out = tmp_path_factory.mktemp("results")
    proc = subprocess.run(
        [
            sys.executable,
            "-c",
            "from crosslight.cli import main; main()",
            *COMPARE,
            "--jobs",
            "1",
            "--out",
            str(out),
        ],
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr
    assert (out / "report.html").is_file()
    return out


def _cli(args: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    saved = {s: signal.getsignal(s) for s in (signal.SIGTERM, signal.SIGHUP)}
    argv = sys.argv
    sys.argv = ["crosslight", *args]
    try:
        main()
        code = 0
    except SystemExit as exc:
        code = exc.code if isinstance(exc.code, int) else 1
    finally:
        sys.argv = argv
        for s, handler in saved.items():
            signal.signal(s, handler)
    out = capsys.readouterr()
    return code, out.out, out.err


def _assert_refused(code: int, err: str, word: str) -> None:
    lines = err.splitlines()  # blank lines count: the error is all that is printed
    assert code == 2, err
    assert len(lines) == 1, err
    assert lines[0].startswith("error: "), err
    assert "Traceback" not in err
    assert word in lines[0], err


@pytest.fixture
def paths(results: Path, tmp_path: Path) -> Iterator[Paths]:
    before = _tree(results)
    yield Paths(results, tmp_path)
    assert _tree(results) == before, "the results folder changed"


def test_the_catalogue_is_large() -> None:
    assert len(CASES) >= 60
    commands = {name.split("-")[0] for name in CASES}
    assert commands == {"run", "compare", "report", "scenario"}


@pytest.mark.parametrize("case", sorted(CASES))
def test_bad_input_is_refused(case: str, paths: Paths, capsys: pytest.CaptureFixture[str]) -> None:
    make_args, word = CASES[case]
    args = make_args(paths)
    assert args
    copy = paths.tmp / "copy"
    copied = _tree(copy) if copy.exists() else None
    code, _out_text, err = _cli(args, capsys)
    _assert_refused(code, err, word)
    if copied is not None:  # a damaged copy is reported, not repaired or deleted
        assert _tree(copy) == copied
    runs = paths.tmp / "out" / "runs"
    assert not runs.exists() or not any(runs.iterdir())  # no run, not even half of one
    out = paths.tmp / "out"  # a folder the command made for nothing is not left behind
    left = [f for f in out.rglob("*") if f.is_file() and f.name != store.LOCK_FILE]
    assert not out.is_dir() or left


def test_a_locked_results_folder_is_refused(
    paths: Paths, capsys: pytest.CaptureFixture[str]
) -> None:
    with store.locked(paths.results):
        for args in (
            [*COMPARE, "--out", str(paths.results)],
            ["report", str(paths.results)],
            [*RUN, "--controller", "fixed-4", "--out", str(paths.results)],
        ):
            code, _out_text, err = _cli(args, capsys)
            _assert_refused(code, err, "in use by another crosslight process")


def test_an_unwritable_cache_is_refused(
    paths: Paths, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("CROSSLIGHT_CACHE", paths.file("cache-file", "x") + "/cache")
    for args in ([*RUN, *_out(paths)], [*COMPARE, *_out(paths)]):
        code, _out_text, err = _cli(args, capsys)
        _assert_refused(code, err, "CROSSLIGHT_CACHE")


@pytest.mark.parametrize(
    "args",
    [
        ["run", "--duration", "0"],
        ["compare", "--scenario", "nowhere"],
        ["report", "/nonexistent/results"],
        ["scenario", "show", "nowhere"],
    ],
)
def test_the_installed_entry_point_refuses_in_one_line(args: list[str], tmp_path: Path) -> None:
    proc = subprocess.run(
        [sys.executable, "-m", "crosslight.cli", *args],
        capture_output=True, text=True, cwd=tmp_path, timeout=120, check=False,
    )  # fmt: skip
    _assert_refused(proc.returncode, proc.stderr, "")
    assert list(tmp_path.iterdir()) == []


def test_a_full_disk_during_the_report_keeps_the_old_report(
    paths: Paths, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    results = paths.copy()
    before = _tree(results)
    original = Path.write_text

    def full_disk(self: Path, data: str, *args: object, **kwargs: object) -> int:
        if "report" in self.name:  # the temporary file of report.md / report.html
            original(self, data[: len(data) // 2], encoding="utf-8")
            raise OSError(28, "No space left on device", str(self))
        return original(self, data, *args, **kwargs)  # type: ignore[arg-type]

    monkeypatch.setattr(Path, "write_text", full_disk)
    code, _out_text, err = _cli(["report", str(results)], capsys)
    monkeypatch.undo()
    _assert_refused(code, err, "No space left on device")
    after = _tree(results)
    # the figures may be redrawn (identical or not); the reports are the old ones, whole
    for name in ("report.md", "report.html", "summary.csv"):
        assert after[name] == before[name], name
    assert not [name for name in after if ".tmp" in name]  # no temporary file left behind

"""Faults and fail-safe operation on real SUMO: nothing a controller does aborts a run,
failed detectors are diagnosed, and ``crosslight faults`` writes its matrix and report."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import Any

import pandas as pd
import pytest

from crosslight.control.actions import ActionSet
from crosslight.control.base import Observation
from crosslight.control.options import ControllerOptions
from crosslight.control.registry import register
from crosslight.experiment.runner import RunSettings, run
from crosslight.model.topology import NetworkModel
from crosslight.scenarios.base import PedRate

pytestmark = pytest.mark.integration


def crosslight(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "crosslight.cli", *args],
        capture_output=True, text=True, env=dict(os.environ), check=False,
    )  # fmt: skip


class _Misbehaving:
    """Raises from t0 + 30 s on (``crash``), or proposes actions outside the set (``wild``)."""

    drives_signals = True

    def __init__(self, mode: str) -> None:
        self.name = f"misbehaving-{mode}"
        self.mode = mode
        self.t0: float | None = None

    def reset(self, network: NetworkModel, action_sets: Mapping[str, ActionSet], seed: int) -> None:
        self.t0 = None

    def decide(self, time: float, observations: Mapping[str, Observation]) -> Mapping[str, int]:
        self.t0 = time if self.t0 is None else self.t0
        if self.mode == "crash" and time - self.t0 >= 30:
            raise ZeroDivisionError("agent bug")
        if self.mode == "wild":
            return {tls: (99, -1, 7)[int(time) % 3] for tls in observations}
        return {}

    def end_day(self) -> None:
        return None


@pytest.fixture
def misbehaving(monkeypatch: pytest.MonkeyPatch) -> Iterator[None]:
    from crosslight.control import registry

    monkeypatch.setattr(registry, "_ENTRIES", dict(registry._ENTRIES))
    monkeypatch.setattr(registry, "_REGISTERED", {})
    register("misbehaving-crash", lambda _o: _Misbehaving("crash"))
    register("misbehaving-wild", lambda _o: _Misbehaving("wild"))
    yield


def _run(tmp_path: Path, controller: str, **kw: Any) -> dict[str, Any]:
    settings = RunSettings(
        scenario="grid", controller=controller, ped_rate=PedRate.HIGH, seed=1, duration_s=200,
        options=ControllerOptions(), **kw,
    )  # fmt: skip
    folder = run(settings, tmp_path)
    info: dict[str, Any] = json.loads((folder / "run.json").read_text())
    info["_series"] = pd.read_parquet(folder / "timeseries.parquet")
    return info


def test_a_throwing_agent_falls_back_and_the_run_goes_on(tmp_path: Path, misbehaving: None) -> None:
    info = _run(tmp_path, "misbehaving-crash")
    agents = info["failsafe"]["agents"]
    assert info["status"] == "done"
    assert agents["exceptions"] >= 9  # every intersection, again after each 60 s recovery
    assert agents["fallback_steps"] > 9 * 100
    assert "ZeroDivisionError: agent bug" in agents["events"][0]["detail"]
    assert info["shield"]["violations"] == 0
    series = info["_series"]
    assert series["action"].nunique() > 1  # the fallback plan switched phases


def test_actions_outside_the_set_are_dropped(tmp_path: Path, misbehaving: None) -> None:
    info = _run(tmp_path, "misbehaving-wild")
    agents = info["failsafe"]["agents"]
    assert agents["exceptions"] == 0
    assert agents["invalid_actions"] >= 9 * 100  # 99 and -1 are not in any set of 4
    assert info["shield"]["violations"] == 0


def test_stuck_off_detectors_are_diagnosed_and_recorded(tmp_path: Path) -> None:
    proc = crosslight(
        "run", "--scenario", "grid", "--controller", "max-pressure", "--duration", "330",
        "--fault", "stuck-off:share=0.2", "--fault", "stuck-on:share=0.1", "--out", str(tmp_path),
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    (folder,) = (tmp_path / "runs").iterdir()
    info = json.loads((folder / "run.json").read_text())
    faults = info["faults"]
    picked = {
        f["fault"].split(":")[0]: {(a["tls_id"], a["approach"]) for a in f["approaches"]}
        for f in faults["detectors"]
    }
    assert len(picked["stuck-off"]) == 7 and len(picked["stuck-on"]) == 4  # of 36 approaches
    events = info["failsafe"]["detectors"]["events"]
    by_reason: dict[str, set[tuple[str, int]]] = {}
    for e in events:
        by_reason.setdefault(e["reason"], set()).add((e["tls_id"], e["approach"]))
    assert by_reason["max_presence"] == picked["stuck-on"]  # caught after 120 s
    assert picked["stuck-off"] - picked["stuck-on"] <= by_reason.get("no_activity", set())
    assert info["shield"]["violations"] == 0
    assert info["settings"]["faults"]["faults"][0]["kind"] == "stuck-off"


def test_the_fault_matrix_command(tmp_path: Path) -> None:
    out = tmp_path / "matrix"
    proc = crosslight(
        "faults", "--scenario", "grid", "--controllers", "max-pressure,maql", "--seeds", "1",
        "--duration", "150", "--train-days", "1", "--fault", "dropout",
        "--fault", "message-loss:0.5", "--fault", "agent-exception:every=10", "--jobs", "2",
        "--out", str(out),
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    frame = pd.read_csv(out / "faults.csv")
    assert list(frame.columns) == [
        "fault", "controller", "seed", "degradation_pct", "shield_violations",
        "monitor_latches", "aborted",
    ]  # fmt: skip
    assert len(frame) == 3 * 2
    assert set(frame["fault"]) == {"dropout:share=0.3,rate=0.5", "message-loss:p=0.5",
                                   "agent-exception:every=10"}  # fmt: skip
    assert not frame["aborted"].any() and (frame["shield_violations"] == 0).all()
    mp = frame[(frame["controller"] == "max-pressure") & frame["fault"].str.startswith("message")]
    assert mp["degradation_pct"].tolist() == [0.0]  # max-pressure exchanges no messages
    summary = pd.read_csv(out / "summary.csv")
    assert sorted(summary["controller"]) == ["maql", "max-pressure"]  # the fault-free runs
    report = (out / "report.md").read_text()
    assert "## Faults" in report and "agent-exception:every=10" in report
    runs = [json.loads(p.read_text()) for p in (out / "runs").glob("*/run.json")]
    lossy = [r for r in runs if (r.get("faults") or {}).get("label") == "message-loss:p=0.5"
             and r["controller"] == "maql"]  # fmt: skip
    assert lossy[0]["faults"]["messages"]["lost"] > 0
    thrown = [r for r in runs if (r.get("faults") or {}).get("agent_faults_injected")]
    assert {r["controller"] for r in thrown} == {"max-pressure", "maql"}
    assert all(r["failsafe"]["agents"]["exceptions"] >= 1 for r in thrown)


def test_the_fault_matrix_runs_the_users_own_demand(tmp_path: Path) -> None:
    """--routes reaches every run of the matrix, fault-free and faulty alike."""
    routes = tmp_path / "mine.rou.xml"
    routes.write_text(
        '<routes><flow id="we" begin="0" end="200" number="40" from="A1B1" to="B1C1"/>'
        '<flow id="sn" begin="0" end="200" period="10" from="B0B1" to="B1B2"/></routes>'
    )
    out = tmp_path / "matrix"
    proc = crosslight(
        "faults", "--scenario", "grid", "--controllers", "max-pressure", "--seeds", "1",
        "--duration", "200", "--ped-rate", "none", "--fault", "stuck-on:share=1",
        "--routes", str(routes), "--jobs", "2", "--out", str(out),
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    runs = [json.loads(p.read_text()) for p in (out / "runs").glob("*/run.json")]
    assert len(runs) == 2  # fault-free and stuck-on
    for info in runs:
        assert "mine.rou.xml" in info["scenario_description"]
        assert info["veh_loaded"] == 40 + 20


def test_the_fault_matrix_on_a_map_without_pedestrians(tmp_path: Path) -> None:
    """A vehicle-only map runs without pedestrians by default, and the degradation is that
    of the vehicles' waiting (no pedestrian trip: nothing to add), not NaN."""
    out = tmp_path / "matrix"
    proc = crosslight(
        "faults", "--scenario", "resco:cologne1", "--controllers", "max-pressure",
        "--seeds", "1", "--duration", "300", "--fault", "stuck-off:share=1", "--jobs", "1",
        "--out", str(out),
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    frame = pd.read_csv(out / "faults.csv")
    assert len(frame) == 1 and frame["degradation_pct"].notna().all(), frame
    assert all("_none_" in p.name for p in (out / "runs").iterdir())


@pytest.mark.parametrize(
    ("args", "words"),
    [
        (("faults", "--scenario", "resco:cologne1", "--ped-rate", "high"), ("vehicle-only",)),
        (("run", "--fault", "bogus"), ("unknown fault 'bogus'",)),
        (("run", "--fault", "stuck-on:share=2"), ("share",)),
        (("run", "--controller", "fixed-4", "--fault", "stuck-on:at=Q7"), ("no traffic light Q7",)),
        (("run", "--fault", "stuck-on"), ("runs SUMO's own programs",)),
        (("faults", "--controllers", "sumo-actuated"), ("runs SUMO's own programs",)),
        (("run", "--faults", "missing.toml"), ("cannot read fault file",)),
        (("run", "--fallback-plan", "pray"), ("fallback plan",)),
        (("faults", "--fault", "dropout:p=1"), ("unknown key 'p'",)),
        (("faults", "--controllers", ""), ("--controllers is empty",)),
        (("faults", "--routes", "missing.rou.xml"), ("demand file missing.rou.xml not found",)),
    ],
)
def test_bad_fault_options_are_one_line_errors(
    tmp_path: Path, args: tuple[str, ...], words: tuple[str, ...]
) -> None:
    proc = crosslight(*args, "--out", str(tmp_path / "out"))
    assert proc.returncode == 2, proc.stderr
    lines = [ln for ln in proc.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: "), proc.stderr
    for word in words:
        assert word in lines[0]
    runs = tmp_path / "out" / "runs"
    assert not runs.exists() or not any(runs.iterdir())  # nothing written

"""The signal monitor on real SUMO: injected faults are caught within one step and latch.

A conflicting state, a green cut to red without yellow, and a link the monitor has no
right-of-way data for are each put in front of SUMO at one intersection of the grid, under a
shield-driven controller and under SUMO's own static program. Each is caught in the step it
is shown, latches that intersection (flash) for the rest of the run, and appears in
``run.json``, ``summary.csv`` and the report. The states are set on the running simulation
through the same call the runner uses; nothing of SUMO is mocked.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Mapping
from dataclasses import replace
from pathlib import Path
from typing import Any

import pandas as pd
import pytest

from crosslight.control.signal_monitor import MonitorConfig, SignalMonitor
from crosslight.experiment.metrics import compute_run_metrics
from crosslight.experiment.runner import Day, RunSettings, run
from crosslight.experiment.summary import write_summary
from crosslight.model.right_of_way import SignalRightOfWay, read_right_of_way
from crosslight.model.topology import Turn
from crosslight.report.build import build_report
from crosslight.scenarios.base import PedRate
from crosslight.sim.simulation import SimConfig, Simulation

pytestmark = pytest.mark.integration

TLS = "B1"
AFTER_S = 40.0  # inject at the first step from here on where the fault can be shown
Injector = Callable[[str, Day], str | None]


def _conflict(shown: str, day: Day) -> str | None:
    return "G" * len(shown)  # every movement and every crosswalk at once


def _skip_yellow(shown: str, day: Day) -> str | None:
    links = day.network[TLS].links
    green = [i for i, c in enumerate(shown) if c in "Gg" and not links[i].is_pedestrian]
    if not green or day.monitor[TLS].last_state != shown:
        return None  # wait for a vehicle green that SUMO showed in the step before
    return "".join("r" if i in green else c for i, c in enumerate(shown))


def _install(monkeypatch: pytest.MonkeyPatch, injector: Injector | None) -> dict[str, Any]:
    """Inject once just before the monitor reads back; record what SUMO shows afterwards."""
    record: dict[str, Any] = {"after": []}
    original = Day._check_signals

    def patched(self: Day, sim: Simulation, now: float) -> Any:
        if injector is not None and "time" not in record and now >= AFTER_S:
            bad = injector(sim.signal_state(TLS), self)
            if bad is not None:
                sim.set_signal_state(TLS, bad)
                record.update(time=now, state=bad)
        events = original(self, sim, now)
        if self.out_dir is not None:
            record["after"].append((now, sim.signal_state(TLS)))
        return events

    monkeypatch.setattr(Day, "_check_signals", patched)
    return record


def _through_link(net_file: Path) -> int:
    from crosslight.model.build import build_network_model

    inter = build_network_model(net_file)[TLS]
    return next(lk.index for lk in inter.links if lk.turn is Turn.STRAIGHT)


def _forget_link(monkeypatch: pytest.MonkeyPatch, link: int) -> None:
    """The monitor's right-of-way data lose one link of TLS (SUMO keeps it)."""

    def for_network(
        cls: type[SignalMonitor], net_file: Path, tls_ids: Any, config: MonitorConfig | None = None
    ) -> SignalMonitor:
        data: Mapping[str, SignalRightOfWay] = read_right_of_way(net_file)
        row = data[TLS]
        rows = tuple(() if i == link else r for i, r in enumerate(row.rows))
        tampered = {**data, TLS: replace(row, rows=rows)}
        return cls(tampered, tls_ids, config)

    monkeypatch.setattr(SignalMonitor, "for_network", classmethod(for_network))


def _run(tmp_path: Path, controller: str) -> Path:
    settings = RunSettings(scenario="grid", controller=controller, ped_rate=PedRate.LOW,
                           seed=2, duration_s=150)  # fmt: skip
    return run(settings, tmp_path)


def _latch_of(run_dir: Path) -> dict[str, Any]:
    meta = json.loads((run_dir / "run.json").read_text())
    latches = meta["monitor"]["latches"]
    assert [latch["tls_id"] for latch in latches] == [TLS]  # nothing else latched
    assert meta["shield"]["latched"] == [TLS]
    latch: dict[str, Any] = latches[0]
    return latch


def _assert_latched_for_the_rest(record: dict[str, Any], since: float, n_links: int) -> None:
    after = [state for t, state in record["after"] if t >= since]
    assert after and all(state == "o" * n_links for state in after), after[:3]


@pytest.mark.parametrize("controller", ["max-pressure", "sumo-static"])
@pytest.mark.parametrize(
    ("kind", "injector"),
    [("conflicting_greens", _conflict), ("skipped_yellow", _skip_yellow)],
)
def test_an_injected_state_is_caught_in_the_step_it_is_shown_and_latches(
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    controller: str,
    kind: str,
    injector: Injector,
) -> None:
    record = _install(monkeypatch, injector)
    run_dir = _run(tmp_path, controller)
    assert "time" in record, "nothing was injected"
    latch = _latch_of(run_dir)
    assert latch["time"] == record["time"]  # caught in the step it was shown
    event = latch["events"][0]
    assert event["kind"] == kind and event["state"] == record["state"] and event["links"]
    _assert_latched_for_the_rest(record, record["time"], len(record["state"]))
    if controller == "max-pressure":
        frame = pd.read_parquet(run_dir / "timeseries.parquet")
        mine = frame[(frame["tls_id"] == TLS) & (frame["time"] > record["time"])]
        assert (mine["action"] == -1).all()  # the shield stopped proposing
    # summary.csv and the report carry it
    metrics = compute_run_metrics(run_dir)
    assert metrics.monitor_latches == 1
    write_summary([metrics], tmp_path / "summary.csv")
    md, _ = build_report(tmp_path)
    text = md.read_text()
    assert "### Signal monitor" in text
    row = next(line for line in text.splitlines() if line.startswith(f"| {run_dir.name} | {TLS}"))
    assert kind in row and f"{record['time']:g}" in row


@pytest.mark.parametrize("controller", ["max-pressure", "sumo-static"])
def test_an_unknown_link_conflicts_with_every_other_link(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, grid_net: Path, controller: str
) -> None:
    link = _through_link(grid_net)
    _forget_link(monkeypatch, link)
    record = _install(monkeypatch, None)
    run_dir = _run(tmp_path, controller)
    latch = _latch_of(run_dir)
    event = latch["events"][0]
    assert event["kind"] == "unknown_link" and link in event["links"]
    state, previous = event["state"], event["previous_state"]
    active = "GgyYs"
    assert state[link] in active and sum(c in active for c in state) > 1
    # caught at the first state showing it active with another link
    assert previous is None or not (
        previous[link] in active and sum(c in active for c in previous) > 1
    )
    _assert_latched_for_the_rest(record, latch["time"], len(state))


def test_without_the_start_up_state_sumo_s_first_step_would_skip_yellow(grid_net: Path) -> None:
    """What the runner now prevents: SUMO shows the network's program for the first step."""
    from crosslight.model.build import build_network_model

    network = build_network_model(grid_net)
    with Simulation(SimConfig(net_file=grid_net, end_s=10)) as sim:
        monitor = SignalMonitor.for_network(grid_net, network.ids)
        monitor.start(sim, sim.time)
        sim.step()
        for tls in network.ids:
            sim.set_signal_state(tls, "r" * network[tls].n_links)  # a start-up all-red
        events = monitor.step(sim, sim.time)
    assert {e.kind.value for e in events} == {"skipped_yellow"}
    assert {e.tls_id for e in events} == set(network.ids)
    assert all(len(e.links) == 8 for e in events)  # the "8 vehicle links"

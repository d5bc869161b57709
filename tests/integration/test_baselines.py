"""The baselines on real SUMO, short runs of the grid (no mocks).

- actuated: a green ends early when its approaches are empty and is extended while vehicles
  keep arriving within the gap (hand-written trips through B1);
- push buttons: a pedestrian at a red crosswalk gets WALK within one cycle of pressing, and
  no WALK is shown without a request;
- fixed-time: the cycle repeats exactly (vehicles only: a person on a crosswalk may hold it);
- ``crosslight run --controller X`` for every baseline at each pedestrian rate, with zero
  shield violations.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import xml.etree.ElementTree as ET
from collections.abc import Mapping
from dataclasses import replace
from pathlib import Path

import pytest

from crosslight.control.actions import ActionSet
from crosslight.control.actuated import Actuated, ActuatedSettings
from crosslight.control.base import Observation, Stage
from crosslight.control.fixed import FixedTime
from crosslight.experiment.runner import Day, RunSettings
from crosslight.model.topology import NetworkModel
from crosslight.scenarios.base import DemandSpec, PedRate, Scenario
from crosslight.scenarios.grid import GridSource

pytestmark = pytest.mark.integration

BASELINES = ("fixed-4", "actuated-4", "actuated-6", "actuated-8", "max-pressure",
             "sumo-actuated", "sumo-delay")  # fmt: skip
EW_THROUGH = 3  # nema-4


def _actuated_settings(rec: Recorder) -> ActuatedSettings:
    settings = rec.inner.settings
    assert isinstance(settings, ActuatedSettings)
    return settings


class Recorder:
    """Wraps a controller and records what it saw at one intersection."""

    def __init__(self, inner: Actuated | FixedTime, tls: str) -> None:
        self.inner = inner
        self.tls = tls
        self.name = inner.name
        self.drives_signals = True
        self.n_actions = inner.n_actions
        self.shield_options = inner.shield_options
        self.seen: list[Observation] = []

    def reset(self, network: NetworkModel, action_sets: Mapping[str, ActionSet], seed: int) -> None:
        self.inner.reset(network, action_sets, seed)

    def decide(self, time: float, observations: Mapping[str, Observation]) -> Mapping[str, int]:
        self.seen.append(observations[self.tls])
        return self.inner.decide(time, observations)

    def end_day(self) -> None:
        self.inner.end_day()


def _scenario(tmp: Path, grid: Scenario, vehicles: str, persons: str = "") -> Scenario:
    routes = tmp / "hand.rou.xml"
    routes.write_text(f"<routes>\n{vehicles}\n{persons}\n</routes>\n")
    return replace(grid, route_files=(routes,), duration_s=240, begin_s=0)


def _trips(*flows: tuple[str, str, str, int, int, int]) -> str:
    """Trips (prefix, from, to, start, stop, every), sorted by departure as SUMO reads them."""
    trips = [
        (t, f'<trip id="{prefix}{t}" depart="{t}" from="{frm}" to="{to}" departSpeed="max"/>')
        for prefix, frm, to, start, stop, every in flows
        for t in range(start, stop, every)
    ]
    return "\n".join(xml for _, xml in sorted(trips))


def _day(scenario: Scenario, network: NetworkModel, controller: object, out: Path) -> Day:
    settings = RunSettings(controller="actuated-4", duration_s=scenario.duration_s)
    day = Day(scenario, network, controller, settings, day=0, out_dir=out)  # type: ignore[arg-type]
    day.run()
    return day


def _waiting_time(out: Path, vehicle: str) -> float:
    for trip in ET.parse(out / "tripinfo.xml").getroot().iter("tripinfo"):
        if trip.get("id") == vehicle:
            return float(trip.get("waitingTime", "nan"))
    raise AssertionError(f"{vehicle} did not finish")


@pytest.mark.parametrize(("ew_until", "ns_depart"), [(60, 90), (240, 50)])
def test_actuated_gaps_out_on_empty_approaches_and_extends_on_arrivals(
    tmp_path: Path, grid_short: Scenario, grid_model: NetworkModel, ew_until: int, ns_depart: int
) -> None:
    # east-west through traffic at B1 every 2 s (well within the 3 s gap) until ew_until,
    # one north-south vehicle: after the EW traffic ended, or just after the EW green began
    # (about 40 s in: start-up green, then NS-through and EW-through by the state diagram)
    ns = ("ns", "B2B1", "B1B0", ns_depart, ns_depart + 1, 1)
    trips = _trips(("ew", "A1B1", "B1C1", 0, ew_until, 2), ns)
    scenario = _scenario(tmp_path, grid_short, trips)
    rec = Recorder(Actuated(4), "B1")
    day = _day(scenario, grid_model, rec, tmp_path)
    wait = _waiting_time(tmp_path, f"ns{ns_depart}")
    assert day.monitor.events == [] and not any(s.self_check.total for s in day.shields.values())
    max_green = _actuated_settings(rec).max_green_s
    # how long each EW-through green lasted
    ew_greens, elapsed = [], 0.0
    for o in rec.seen:
        s = o.signal
        if s.action == EW_THROUGH and s.stage is Stage.GREEN:
            elapsed = s.green_elapsed_s
        elif elapsed:
            ew_greens.append(elapsed + 1)
            elapsed = 0.0
    if ew_until == 60:
        # the EW green rests without demand elsewhere; the NS car halts and the EW green,
        # empty for more than the gap, ends at once: change interval and start-up only
        assert wait <= 15, wait
    else:
        # arrivals every 2 s keep the EW green extended to its maximum, the NS car waits
        assert ew_greens and ew_greens[0] == pytest.approx(max_green, abs=1), ew_greens
        assert wait >= 10, wait


def _walk(state: str, links: tuple[int, ...]) -> bool:
    return all(state[p] == "G" for p in links)


def test_push_button_pedestrian_is_served_within_one_cycle(
    tmp_path: Path, grid_short: Scenario, grid_model: NetworkModel
) -> None:
    # an empty network but one person crossing at B1 (north leg to south leg: a crosswalk)
    person = '<person id="p" depart="30"><walk from="B2B1.170.00" to="B1C1"/></person>'
    scenario = _scenario(tmp_path, grid_short, "", person)
    rec = Recorder(Actuated(4), "B1")
    _day(scenario, grid_model, rec, tmp_path)
    inter = grid_model["B1"]
    pressed = next((k for k, o in enumerate(rec.seen) if o.snapshot.total_ped_waiting > 0), None)
    assert pressed is not None, "the person never waited at B1"
    waited = [
        c.index for c in inter.crosswalks if sum(rec.seen[pressed].snapshot.ped_waiting[c.index])
    ]
    links = inter.crosswalks[waited[0]].links
    # no WALK anywhere before the button was pressed (WALK only on request)
    for o in rec.seen[2:pressed]:  # (at the first step SUMO still shows its own program)
        assert not any(_walk(o.snapshot.signal_state, c.links) for c in inter.crosswalks)
    served = next(k for k in range(pressed, len(rec.seen))
                  if _walk(rec.seen[k].snapshot.signal_state, links))  # fmt: skip
    assert served - pressed <= 30, served - pressed  # no traffic: min green and changes only
    assert any(o.snapshot.any_ped_crossing for o in rec.seen[served:])


def test_push_button_requests_under_traffic_are_served_within_one_cycle(
    tmp_path: Path, grid_short: Scenario, grid_model: NetworkModel
) -> None:
    rec = Recorder(Actuated(4), "B1")
    scenario = replace(grid_short, duration_s=400)
    day = _day(scenario, grid_model, rec, tmp_path)
    inter = grid_model["B1"]
    cycle = 4 * (_actuated_settings(rec).max_green_s + 10)  # every action at max green + change
    presses = 0
    for c in inter.crosswalks:
        request_at: int | None = None
        for k, o in enumerate(rec.seen):
            walk = _walk(o.snapshot.signal_state, c.links)
            if walk:
                if request_at is not None:
                    assert k - request_at <= cycle, (c.index, request_at, k)
                request_at = None
            elif request_at is None and sum(o.snapshot.ped_waiting[c.index]) > 0:
                request_at = k
                presses += 1
        if request_at is not None:
            assert len(rec.seen) - request_at <= cycle
    assert presses >= 3
    assert day.monitor.events == [] and not any(s.self_check.total for s in day.shields.values())


def test_fixed_time_repeats_its_cycle_exactly(tmp_path: Path, grid_model: NetworkModel) -> None:
    scenario = GridSource().materialise(DemandSpec(PedRate.NONE, seed=3, duration_s=600))
    ctrl = FixedTime()
    day = Day(scenario, grid_model, ctrl, RunSettings(controller="fixed-4", duration_s=600),
              day=0, out_dir=None)  # fmt: skip
    series = day.run().frame()
    for tls in ("A0", "B1", "C2"):
        actions = series[series["tls_id"] == tls]["action"].tolist()
        runs: list[list[int]] = []
        for a in actions:
            if runs and runs[-1][0] == a:
                runs[-1][1] += 1
            else:
                runs.append([a, 1])
        full = runs[1:-1]  # the start-up green and the one cut by the end
        plan = ctrl.plans[tls]
        n = len(plan.sequence)
        assert len(full) >= 2 * n
        # the same greens (changes into them included) in the same order, cycle after cycle
        assert all(full[i] == full[i + n] for i in range(len(full) - n)), full
        for action, seconds in full:
            green = plan.green_of(action)
            assert green is not None and green <= seconds <= green + 10
    assert day.monitor.events == [] and not any(s.self_check.total for s in day.shields.values())


def crosslight(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "crosslight.cli", *args],
        capture_output=True,
        text=True,
        env=dict(os.environ),
        check=False,
    )


@pytest.mark.parametrize("rate", ["high", "medium", "low"])
@pytest.mark.parametrize("controller", BASELINES)
def test_crosslight_run_every_baseline(tmp_path: Path, controller: str, rate: str) -> None:
    proc = crosslight("run", "--scenario", "grid", "--controller", controller,
                      "--ped-rate", rate, "--duration", "120", "--out", str(tmp_path))  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    (run_dir,) = (tmp_path / "runs").iterdir()
    meta = json.loads((run_dir / "run.json").read_text())
    assert meta["controller"] == controller and meta["status"] == "done"
    assert meta["shield"]["violations"] == 0
    assert (run_dir / "tripinfo.xml").stat().st_size > 0

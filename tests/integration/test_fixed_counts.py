"""fixed-4 times its Webster plan from the day's counted demand: the runner counts the day
under the network's own programs, and the plan's splits follow what was counted."""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path

import pytest

import crosslight
from crosslight.control import registry
from crosslight.control.actions import ActionSet, build_action_set
from crosslight.control.fixed import FixedTime, FixedTimeSettings, webster_plan
from crosslight.control.maxpressure import MaxPressure, MaxPressureSettings
from crosslight.control.options import ControllerOptions
from crosslight.control.registry import ControllerEntry, builtin_names, counts_demand
from crosslight.errors import ConfigError
from crosslight.experiment.intersections import stop_line_lanes
from crosslight.experiment.runner import RunSettings, StepProgress, run
from crosslight.scenarios.base import PedRate

pytestmark = pytest.mark.integration

EAST_VPH, NORTH_VPH = 1000, 100


def _routes(path: Path) -> Path:
    """Through the grid's centre B1: heavy eastbound, light northbound."""
    path.write_text(
        "<routes>"
        f'<flow id="east" begin="0" end="900" vehsPerHour="{EAST_VPH}" from="A1B1" to="B1C1"/>'
        f'<flow id="north" begin="0" end="900" vehsPerHour="{NORTH_VPH}" from="B0B1" to="B1B2"/>'
        "</routes>",
        encoding="utf-8",
    )
    return path


def test_the_plan_follows_the_counted_flows(tmp_path: Path) -> None:
    routes = [_routes(tmp_path / "two.rou.xml")]
    result = crosslight.run(
        "grid", "fixed-4", ped_rate="none", duration_s=900, routes=routes, out=tmp_path / "out"
    )
    stats = json.loads((result.folder / "run.json").read_text())["controller_stats"]
    assert stats["design_flows"].startswith("counted")
    centre = crosslight.load_network("grid")["B1"]
    flows = stats["lane_flows_vph"]
    assert set(stop_line_lanes(centre)) <= set(flows)  # every stop line of B1 counted
    east = sum(q for lane, q in flows.items() if lane.startswith("A1B1"))
    north = sum(q for lane, q in flows.items() if lane.startswith("B0B1"))
    # the counting day's 900 s in veh/h: what crossed B1's stop lines on each flow's approach
    # (less the first vehicles' time to get there); nothing came from the west or south
    assert 0.75 * EAST_VPH <= east <= 1.05 * EAST_VPH
    assert 0.6 * NORTH_VPH <= north <= 1.1 * NORTH_VPH
    assert sum(q for lane, q in flows.items() if lane.startswith(("C1B1", "B2B1"))) == 0
    aset = build_action_set(centre, 4)
    plan = stats["plans"]["B1"]
    greens = _by_name(aset, plan["sequence"], plan["greens_s"])
    assert greens["EW-through"] > greens["NS-through"]  # split by the counted flows
    uniform = webster_plan(centre, aset, FixedTimeSettings())  # 200 veh/h on every lane
    same = _by_name(aset, uniform.sequence, uniform.greens_s)
    assert same["EW-through"] == same["NS-through"]


def _by_name(aset: ActionSet, sequence: Sequence[int], greens: Sequence[float]) -> dict[str, float]:
    """Each action's green by the action's name."""
    return dict(zip([aset.actions[a].name for a in sequence], greens, strict=True))


def test_only_a_plan_timed_by_counts_names_them_in_its_run_id() -> None:
    timed = [name for name in sorted(builtin_names()) if counts_demand(name)]
    assert timed == ["fixed-4"]
    fixed = RunSettings(scenario="grid", controller="fixed-4")
    assert fixed.identity()["design_flows"] == "counted"
    for other in ("max-pressure", "maql", "actuated-4", "sumo-static"):
        assert "design_flows" not in RunSettings(scenario="grid", controller=other).identity()


def test_the_counting_day_is_shown_and_counted_as_a_day_of_the_run(tmp_path: Path) -> None:
    settings = RunSettings(scenario="grid", controller="fixed-4", ped_rate=PedRate.NONE,
                           duration_s=120)  # fmt: skip
    assert settings.days_simulated == 2  # what compare's ETA and its bar count
    assert RunSettings(scenario="grid", controller="max-pressure").days_simulated == 1
    steps: list[StepProgress] = []
    run(settings, tmp_path, progress=steps.append)
    shown = [(s.day, s.days) for s in steps]
    assert shown[0] == (0, 1) and shown[-1] == (1, 1)  # counting first, then the measured day
    assert shown == sorted(shown) and set(shown) == {(0, 1), (1, 1)}
    assert max(s.sim_time_s for s in steps if s.day == 0) == pytest.approx(120, abs=1)


class _TimedPlugin(FixedTime):
    """A third party's plan timed from counts: it has use_design_flows, and no entry."""


def _timed_plugin(options: ControllerOptions) -> _TimedPlugin:
    del options
    return _TimedPlugin(FixedTimeSettings())


def test_a_plugin_timed_by_counts_gets_them_its_day_and_its_run_id() -> None:
    name = f"{__name__}:_timed_plugin"
    assert counts_demand(name)  # what it makes has use_design_flows
    settings = RunSettings(scenario="grid", controller=name, ped_rate=PedRate.NONE)
    assert settings.days_simulated == 2
    assert settings.identity()["design_flows"] == "counted"
    assert not counts_demand(f"{__name__}:_untimed_plugin")


def _untimed_plugin(options: ControllerOptions) -> MaxPressure:
    del options
    return MaxPressure(MaxPressureSettings())


def test_an_entry_that_counts_without_taking_the_counts_is_refused_before_work(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    entry = ControllerEntry(_untimed_plugin, counts_demand=True)
    monkeypatch.setitem(registry._ENTRIES, "counts-nothing", entry)  # this test's only
    settings = RunSettings(scenario="grid", controller="counts-nothing", ped_rate=PedRate.NONE,
                           duration_s=60)  # fmt: skip
    with pytest.raises(ConfigError, match="use_design_flows"):
        run(settings, tmp_path)
    assert not (tmp_path / "runs").exists()  # nothing simulated, nothing written

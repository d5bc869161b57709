"""The runner's step loop on the scripted in-memory simulation (no SUMO).

The same ``Day`` the runner uses on SUMO (observer, controller, shields, signal monitor,
timeseries, day totals) runs against :class:`ScriptedSimulation`, and the test checks what
reached the signals and what the day counted. The integration tests run it on real SUMO.
"""

from __future__ import annotations

import itertools
import math
from pathlib import Path

import pandas as pd
import pytest
from _hand_made import plus_intersection, right_of_way_of
from hypothesis import given, settings
from hypothesis import strategies as st

from crosslight.control.base import SumoProgram
from crosslight.control.maxpressure import MaxPressure
from crosslight.control.options import ControllerOptions
from crosslight.control.registry import make_controller
from crosslight.errors import CrosslightError
from crosslight.experiment.metrics import read_queue_totals
from crosslight.experiment.runner import Day, RunSettings
from crosslight.model.observe import Observer
from crosslight.model.topology import NetworkModel
from crosslight.scenarios.base import Scenario
from crosslight.sim.scripted import ScriptedPerson, ScriptedSimulation, ScriptedStep

STEPS = 120
NORTH = ("N2C_0", "N2C_1")  # the north approach's lanes
EAST = ("E2C_0", "E2C_1")


def _network() -> NetworkModel:
    return NetworkModel("scripted.net.xml", {"C": plus_intersection("C", neighbours=())})


def _scenario(steps: int = STEPS) -> Scenario:
    return Scenario("scripted", Path("scripted.net.xml"), (), begin_s=0, duration_s=steps)


def _script(steps: int = STEPS) -> list[ScriptedStep]:
    """Traffic on north for the first half, on east after it; one person waiting to cross
    crosswalk 1 (from walking area w1) throughout, and one walking past (not waiting)."""
    script = []
    for t in range(steps):
        lanes = NORTH if t < steps // 2 else EAST
        script.append(
            ScriptedStep(
                halting={lanes[0]: 3, lanes[1]: 1},
                persons={
                    ":C_w1": (
                        ScriptedPerson("p1", 0.0, ":C_c1"),
                        ScriptedPerson("p2", 1.2, ":C_c1"),
                    )
                },
                vehicle_count=4,
            )
        )
    return script


def _day(controller: object, sim: ScriptedSimulation, steps: int = STEPS) -> Day:
    settings = RunSettings(scenario="scripted", controller="max-pressure", duration_s=steps)
    network = _network()
    return Day(_scenario(steps), network, controller, settings, day=0, out_dir=None,  # type: ignore[arg-type]
               simulator=sim.open, right_of_way=right_of_way_of(network))  # fmt: skip


def test_the_loop_counts_every_step_and_sends_only_changed_states() -> None:
    sim = ScriptedSimulation(_script())
    day = _day(MaxPressure(n_actions=4), sim)
    series = day.run().frame()
    assert sim.opened and sim.closed and sim.config is not None
    assert sim.config.out_dir is None  # a day without outputs
    result = day.result
    assert result.steps == STEPS
    assert result.veh_queue_cum == 4 * STEPS  # 3 + 1 halting on one approach every step
    assert result.ped_queue_cum == STEPS  # p1 stands and waits; p2 walks past
    assert len(series) == STEPS and set(series["tls_id"]) == {"C"}
    assert series["veh_queue"].tolist() == [4] * STEPS
    # every state sent differs from the one before, and covers every link of C
    states = [s.state for s in sim.sent]
    assert states and all(a != b for a, b in itertools.pairwise(states))
    assert {len(s) for s in states} == {_network()["C"].n_links}
    # the start-up all-red goes out before the first step (SUMO would show its program)
    assert (sim.sent[0].time, sim.sent[0].state) == (0.0, "r" * 16)
    assert sim.sent[1].time > 1.0
    assert day.shield_summary()["violations"] == 0
    assert day.monitor.steps == STEPS and day.monitor.events == []


def _green_for(state: str, approach: int) -> bool:
    links = [k.index for k in _network()["C"].links if k.approach == approach]
    return any(state[i] in "Gg" for i in links)


def test_max_pressure_turns_to_where_the_queue_moves() -> None:
    sim = ScriptedSimulation(_script())
    _day(MaxPressure(n_actions=4), sim).run()
    north, east = 0, 1
    before = [s.state for s in sim.sent if s.time <= STEPS // 2][-1]
    assert _green_for(before, north) and not _green_for(before, east)
    assert _green_for(sim.states["C"], east) and not _green_for(sim.states["C"], north)


class _ProgramOnly:
    """A controller SUMO runs: it only names the program to switch to."""

    name = "program-only"
    drives_signals = False
    program = SumoProgram(program_id="night")

    def reset(self, network: object, action_sets: object, seed: int) -> None:
        raise AssertionError("a SUMO-run controller is never reset")

    def decide(self, time: float, observations: object) -> dict[str, int]:
        raise AssertionError("a SUMO-run controller is never asked")

    def end_day(self) -> None:
        pass


def test_a_sumo_run_controller_gets_its_program_and_no_states() -> None:
    sim = ScriptedSimulation(_script(10), signal_states={"C": "r" * 16})  # what SUMO shows
    day = _day(_ProgramOnly(), sim, 10)
    day.run()
    assert sim.programs == {"C": "night"}
    assert sim.sent == []  # the monitor read it back and found nothing to latch
    assert day.monitor.steps == 10 and not day.monitor.latched("C")
    assert day.result.steps == 10


def test_a_sumo_run_day_records_the_same_series_as_a_driven_one_from_totals_alone() -> None:
    """SUMO's own programs need no snapshots: the loop reads only the observer's totals,
    which must count what the snapshots of the same steps count."""
    script = _script()
    by_program = _day(_ProgramOnly(), ScriptedSimulation(script, signal_states={"C": "r" * 16}))
    driven = _day(MaxPressure(n_actions=4), ScriptedSimulation(script))
    program_series, driven_series = by_program.run().frame(), driven.run().frame()
    columns = ["time", "tls_id", "veh_queue", "ped_waiting", "ped_crossing"]
    assert program_series[columns].equals(driven_series[columns])
    assert program_series["action"].eq(-1).all()
    assert by_program.result.veh_queue_cum == driven.result.veh_queue_cum == 4 * STEPS
    assert by_program.result.ped_queue_cum == driven.result.ped_queue_cum == STEPS


def test_observer_totals_add_up_the_snapshots() -> None:
    sim = ScriptedSimulation(_script(4))
    observer = Observer(sim, _network())
    for _ in range(4):
        sim.step()
        snaps, totals = observer.observe(), observer.totals()
        assert totals.veh_queue == [snaps["C"].total_veh_queue]
        assert totals.ped_waiting == [snaps["C"].total_ped_waiting] == [1]
        assert totals.ped_crossing == [sum(snaps["C"].ped_crossing)]
        assert observer.step_totals == totals


def test_the_time_series_parquet_reads_back_as_its_frame(tmp_path: Path) -> None:
    day = _day(MaxPressure(n_actions=4), ScriptedSimulation(_script(30)), 30)
    series = day.run()
    series.write_parquet(tmp_path / "timeseries.parquet")
    back = pd.read_parquet(tmp_path / "timeseries.parquet")
    assert back.equals(series.frame())
    assert back.dtypes.to_dict() == series.frame().dtypes.to_dict()
    assert read_queue_totals(tmp_path / "timeseries.parquet") == (4 * 30, 30)


def test_a_learner_records_its_mean_reward_on_the_scripted_day() -> None:
    sim = ScriptedSimulation(_script())
    learner = make_controller("maql", ControllerOptions())
    day = _day(learner, sim)
    day.run()
    assert math.isfinite(day.result.mean_reward) and day.result.mean_reward < 0


def test_stepping_past_the_script_is_an_error() -> None:
    sim = ScriptedSimulation([ScriptedStep()])
    sim.step()
    assert sim.is_done()
    with pytest.raises(RuntimeError, match="past the end"):
        sim.step()


def test_a_damaged_time_series_is_one_error_line_naming_it(tmp_path: Path) -> None:
    damaged = tmp_path / "timeseries.parquet"
    damaged.write_bytes(b"not parquet")
    with pytest.raises(CrosslightError, match="is not a readable Parquet file with columns"):
        read_queue_totals(damaged)


@given(
    rows=st.lists(
        st.fixed_dictionaries(
            {
                "day": st.integers(0, 40),
                "steps": st.integers(0, 10**6),
                "mean_reward": st.one_of(
                    st.floats(allow_nan=True, allow_infinity=False, width=64), st.integers(-5, 5)
                ),
                "emergency_stops": st.integers(0, 9),
            }
        ),
        min_size=1,
        max_size=6,
    )
)
@settings(max_examples=150, deadline=None)
def test_training_csv_is_what_pandas_writes(
    rows: list[dict[str, float]], tmp_path_factory: pytest.TempPathFactory
) -> None:
    from crosslight.experiment.runner import _write_training_csv

    folder = tmp_path_factory.mktemp("csv")
    _write_training_csv(folder / "ours.csv", rows)
    pd.DataFrame(rows).to_csv(folder / "pandas.csv", index=False)
    assert (folder / "ours.csv").read_bytes() == (folder / "pandas.csv").read_bytes()

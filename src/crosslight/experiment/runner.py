"""Run one controller on one scenario: optional training days, then the measured day.

Writes ``run.json``, ``timeseries.parquet``, SUMO's ``tripinfo.xml`` / ``statistics.xml`` /
``collisions.xml`` / ``noise.xml`` and, for learning controllers, ``training.csv`` into the run
folder (layout documented in README, "Outputs"; names and the record in
:mod:`crosslight.experiment.store`).

A run is known by its content: :attr:`RunSettings.run_id` is a readable prefix plus a hash
of everything that can change the result (:meth:`RunSettings.identity`): the scenario's
content key (the bytes of the user's files, or the parameters that generate them), every
setting that reaches the simulation, the loaded policy, the crosslight and SUMO versions.
"""

from __future__ import annotations

import contextlib
import csv
import json
import math
import os
import re
import shutil
import socket
import tempfile
import time as wallclock
from collections.abc import Callable, Iterator, Mapping
from dataclasses import asdict, dataclass, field, replace
from functools import cached_property
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal, Protocol, cast

import numpy as np
import numpy.typing as npt

from crosslight import __version__
from crosslight.control.base import (
    Controller,
    CountsTrainingDays,
    Learner,
    Observation,
    PreparesProgram,
    ReportsStats,
    RunsSumoProgram,
    ShapesShield,
    TimedByCounts,
)
from crosslight.control.crossing_watch import CrossingWatch
from crosslight.control.failsafe import WatchdogSettings
from crosslight.control.options import (
    ControllerOptions,
    LearnerOptions,
    SignalOptions,
    learner_fields,
)
from crosslight.control.registry import counts_demand, make_controller, result_families
from crosslight.control.signal_monitor import MonitorConfig, MonitorEvent, SignalMonitor
from crosslight.control.timing import (
    DEFAULT_PED_MAX_WAIT_S,
    ShieldConfig,
    TimingProfile,
    parse_ped_max_wait,
)
from crosslight.errors import ConfigError
from crosslight.experiment import store
from crosslight.experiment.design_flows import COUNT_INTERVAL_S, design_flows
from crosslight.experiment.intersections import DETECTORS_XML, write_detectors
from crosslight.faults.plan import FaultPlan
from crosslight.model.build import cached_network_model
from crosslight.model.observe import Observer
from crosslight.model.right_of_way import SignalRightOfWay
from crosslight.model.snapshot import IntersectionSnapshot
from crosslight.model.topology import NetworkModel
from crosslight.scenarios.base import (
    MODEL_CACHE,
    DemandSpec,
    PedRate,
    Scenario,
    ScenarioSource,
    cache_root,
    files_key,
    params_key,
)
from crosslight.scenarios.registry import get_source, is_net_file
from crosslight.scenarios.routes import count_departures
from crosslight.scenarios.user_demand import UserDemand, with_user_demand
from crosslight.sim.port import OpenSimulator, SimulatorPort
from crosslight.sim.simulation import Backend, SimConfig, Simulation
from crosslight.sim.sumo_home import sumo_version

if TYPE_CHECKING:
    import pandas as pd

    from crosslight.control.actions import ActionSet
    from crosslight.control.shield import Shield
    from crosslight.experiment.training_pool import TrainingPool
    from crosslight.faults.cabinet import Cabinet
    from crosslight.learn.policy import Policy

# What only driven signals, faults and learners use (the shield, the fault cabinet, the
# Q-tables, the training pool) is imported where they start: a run of SUMO's own programs
# never loads it (~17 ms of its start-up, docs/benchmarks.md; a test keeps it so).

ProgressFn = Callable[["StepProgress"], None]
Role = Literal["run", "train"]
TRAINING_DIR = store.TRAINING_DIR
TRAIN_JSON = store.TRAIN_JSON
# One simulated day at most: the demand profiles cover one day, and a run's per-step series
# is held in memory (a longer --duration would grow it without bound).
MAX_DURATION_S = 86_400


@dataclass(frozen=True)
class StepProgress:
    """What a progress display shows about a running simulation."""

    day: int
    days: int
    sim_time_s: float
    duration_s: float
    vehicles: int
    veh_queue: int
    ped_waiting: int


@dataclass(frozen=True)
class RunSettings:
    """One run: which scenario, controller, pedestrian rate and seed, and how."""

    scenario: str = "grid"
    controller: str = "sumo-static"
    ped_rate: PedRate = PedRate.HIGH
    seed: int = 1
    duration_s: int = 5400
    train_days: int = 0
    demand_scale: float = 1.0
    options: ControllerOptions = field(default_factory=ControllerOptions)
    backend: Backend = Backend.LIBSUMO
    gui: bool = False
    gui_delay_ms: float = 0.0
    gui_quit_on_end: bool = False
    time_to_teleport_s: int = 300
    timing: TimingProfile = TimingProfile.MUTCD
    # the shield's bound on a pedestrian request's wait (ShieldConfig.max_ped_wait_s); None: none
    ped_max_wait_s: float | None = DEFAULT_PED_MAX_WAIT_S
    load_policy: Path | None = None
    save_policy: Path | None = None
    # "train": only the training days, into TRAINING_DIR, checkpointed after each day (the
    # frozen-evaluation protocol trains once per training run and evaluates the policy many
    # times); "run": optional training days, then the measured day.
    role: Role = "run"
    trained_by: str = ""  # the training run whose policy this run loads (part of the run id)
    label: str = ""  # the name results show (e.g. "maql-online"); the controller's by default
    user_demand: UserDemand | None = None  # --routes / --counts: the user's own vehicles
    faults: FaultPlan | None = None  # injected faults (crosslight.faults), every day of the run
    watchdog: WatchdogSettings = field(default_factory=WatchdogSettings)  # agent fail-safe
    # NTCIP 1202-style detector checks, a constant call on failure. None: on when faults are
    # injected; off otherwise, because on Sunnyvale 7 approaches see no vehicle for 300 s
    # in a fault-free day and would get a constant call (docs/safety.md).
    detector_diagnostics: bool | None = None

    def __post_init__(self) -> None:
        if not 0 < self.duration_s <= MAX_DURATION_S:
            raise ConfigError(
                f"--duration must be 1 to {MAX_DURATION_S} seconds (one day: the demand "
                f"profiles cover one day), not {self.duration_s}"
            )
        learns = LearnerOptions in result_families(self.controller)
        if learns and self.options.decision_interval_s > self.duration_s:
            raise ConfigError(
                f"--decision-interval {self.options.decision_interval_s} s is longer than the "
                f"day (--duration {self.duration_s} s): give a shorter interval"
            )
        if self.demand_scale <= 0:
            raise ConfigError(f"the demand scale must be positive, not {self.demand_scale:g}")
        if self.train_days < 0:
            raise ConfigError("--train-days must be 0 or more")
        if self.seed < 0:
            raise ConfigError("--seed must be 0 or more")
        if self.role == "train" and self.train_days < 1:
            raise ConfigError("a training run needs --train-days 1 or more")
        parse_ped_max_wait(self.ped_max_wait_s)  # at least the minimum green, or None

    @property
    def diagnostics_on(self) -> bool:
        """Whether the detector diagnostics run (by default: when faults are injected)."""
        if self.detector_diagnostics is None:
            return self.faults is not None
        return self.detector_diagnostics

    @property
    def shown_as(self) -> str:
        """The controller name results and reports show."""
        return self.label or self.controller

    @property
    def days_simulated(self) -> int:
        """Days this run steps through: training days, plus the measured day of a run, and
        before it the counting day of a plan timed by counts (fixed-4)."""
        if self.role == "train":
            return self.train_days
        return self.train_days + 1 + (1 if counts_demand(self.controller) else 0)

    def result_options(self) -> dict[str, Any]:
        """The controller options that change this controller's result (for the identity)."""
        families = result_families(self.controller)  # the registry entry's
        fields = ["actions"] if SignalOptions in families else []
        fields += learner_fields() if LearnerOptions in families else []
        values = asdict(self.options)
        chosen = {name: values[name] for name in fields}
        # one worker is how every run trained before the option existed (run ids unchanged);
        # more change the result of a run that trains, and nothing else
        if chosen.get("train_workers") == 1 or self.train_days == 0:
            chosen.pop("train_workers", None)
        return chosen

    @property
    def train_workers(self) -> int:
        """Processes the training days are simulated in (1: this one, day after day)."""
        return self.options.train_workers if self.train_days > 0 else 1

    def identity(self) -> dict[str, Any]:
        """Everything that can change this run's result, as plain JSON values."""
        policy = self.trained_by
        if not policy and self.load_policy is not None:  # a missing file fails its own check
            loaded = self.load_policy
            policy = files_key(loaded) if loaded.is_file() else f"missing {loaded}"
        return {
            "role": self.role,
            "scenario": _scenario_label(self.scenario),
            "scenario_content": scenario_content_key(self.scenario),
            "controller": self.controller,
            "label": self.label,
            "ped_rate": self.ped_rate.value,
            "seed": self.seed,
            "duration_s": self.duration_s,
            "train_days": self.train_days,
            "demand_scale": self.demand_scale,
            "options": self.result_options(),
            "backend": self.backend.value,
            "time_to_teleport_s": self.time_to_teleport_s,
            "timing": self.timing.value,
            "policy": policy,
            "user_demand": self.user_demand.key if self.user_demand else "",
            "faults": self.faults.describe() if self.faults is not None else None,
            "failsafe": {**asdict(self.watchdog), "diagnostics": self.detector_diagnostics},
            "versions": {"crosslight": __version__, "sumo": sumo_version()},
            # fixed-4's plan from counted flows (its runs before that had a uniform one)
            **({"design_flows": "counted"} if counts_demand(self.controller) else {}),
            # the bound's default is how every run ran since it came (run ids unchanged)
            **(
                {"ped_max_wait_s": self.ped_max_wait_s}
                if self.ped_max_wait_s != DEFAULT_PED_MAX_WAIT_S
                else {}
            ),
        }

    @cached_property
    def run_id(self) -> str:
        """A readable prefix (what ran) and a hash of :meth:`identity` (how, on what)."""
        parts = [
            *(["train"] if self.role == "train" else []),
            _scenario_label(self.scenario),
            _safe(self.label or self.controller),  # a plugin's module:Name
            self.ped_rate.value,
            f"s{self.seed}",
            f"d{self.duration_s}",
            f"t{self.train_days}" + (f"w{self.train_workers}" if self.train_workers > 1 else ""),
            params_key(self.identity())[:10],
        ]
        return "_".join(parts)

    def describe(self) -> dict[str, Any]:
        data = asdict(self)
        data["ped_rate"] = self.ped_rate.value
        data["backend"] = self.backend.value
        data["timing"] = self.timing.value
        for key in ("load_policy", "save_policy"):
            data[key] = str(data[key]) if data[key] else None
        data["user_demand"] = self.user_demand.describe() if self.user_demand else None
        data["faults"] = self.faults.describe() if self.faults else None
        return data


@dataclass
class DayResult:
    """Totals of one simulated day, for the learning curve."""

    day: int
    steps: int = 0
    veh_queue_cum: int = 0
    ped_queue_cum: int = 0
    mean_reward: float = float("nan")
    emergency_stops: int = 0
    sumo_s: float = 0.0  # wall time inside SUMO's simulationStep
    observe_s: float = 0.0  # building the snapshots
    control_s: float = 0.0  # controller decisions + shield + sending states
    monitor_s: float = 0.0  # the signal monitor: reading back and checking every signal


class _Timeseries:
    """Per-step, per-intersection rows kept in numpy arrays until written to Parquet."""

    def __init__(self, ids: tuple[str, ...], steps: int) -> None:
        self.ids = ids
        n = len(ids) * max(steps, 1)
        self.time = np.zeros(n, dtype=np.float64)
        self.tls = np.zeros(n, dtype=np.int32)
        self.veh = np.zeros(n, dtype=np.int32)
        self.ped = np.zeros(n, dtype=np.int32)
        self.crossing = np.zeros(n, dtype=np.int32)
        self.action = np.zeros(n, dtype=np.int32)
        self._codes = np.arange(len(ids), dtype=np.int32)
        self.rows = 0

    def add_step(
        self, t: float, veh: list[int], ped: list[int], crossing: list[int], action: list[int]
    ) -> None:
        """One step's rows, one per intersection in ``ids`` order."""
        r, n = self.rows, len(self.ids)
        while r + n > len(self.time):
            self._grow()
        rows = slice(r, r + n)
        self.time[rows] = t
        self.tls[rows] = self._codes
        self.veh[rows], self.ped[rows], self.crossing[rows] = veh, ped, crossing
        self.action[rows] = action
        self.rows += n

    def _grow(self) -> None:
        for name in ("time", "tls", "veh", "ped", "crossing", "action"):
            arr = getattr(self, name)
            setattr(self, name, np.concatenate([arr, np.zeros_like(arr)]))

    def frame(self) -> pd.DataFrame:
        import pandas as pd

        r = self.rows
        return pd.DataFrame(
            {
                "time": self.time[:r],
                "tls_id": pd.Categorical.from_codes(self.tls[:r], categories=pd.Index(self.ids)),
                "veh_queue": self.veh[:r],
                "ped_waiting": self.ped[:r],
                "ped_crossing": self.crossing[:r],
                "action": self.action[:r],
            }
        )

    def write_parquet(self, path: Path) -> None:
        """The rows as Parquet, read back by pandas as :meth:`frame` (``tls_id`` categorical).

        Written with pyarrow alone, its arrays made from buffers (``pa.array`` would import
        pandas to check its argument): a run then never loads pandas (~0.4 s, ~45 MiB).
        """
        import pyarrow as pa
        import pyarrow.parquet as pq

        def column(values: npt.NDArray[Any]) -> pa.Array:
            values = np.ascontiguousarray(values)
            kind = pa.from_numpy_dtype(values.dtype)
            return pa.Array.from_buffers(kind, len(values), [None, pa.py_buffer(values)])

        names = [tls_id.encode() for tls_id in self.ids]
        offsets = np.cumsum([0, *map(len, names)], dtype=np.int32)
        buffers = [None, pa.py_buffer(offsets), pa.py_buffer(b"".join(names))]
        ids = pa.Array.from_buffers(pa.string(), len(names), buffers)
        r = self.rows
        table = pa.Table.from_arrays(
            [
                column(self.time[:r]),
                pa.DictionaryArray.from_arrays(column(self.tls[:r]), ids),
                column(self.veh[:r]),
                column(self.ped[:r]),
                column(self.crossing[:r]),
                column(self.action[:r]),
            ],
            names=["time", "tls_id", "veh_queue", "ped_waiting", "ped_crossing", "action"],
        )
        pq.write_table(table, store.local_path(path), filesystem=store.local_files())


def _noise_additional(out_dir: Path, scenario: Scenario) -> Path:
    path = out_dir / "noise.add.xml"
    path.write_text(
        "<additional>\n"
        f'    <edgeData id="noise" type="harmonoise" file="{store.NOISE_XML}" '
        f'begin="{scenario.begin_s}" end="{scenario.end_s}"/>\n'
        "</additional>\n"
    )
    return path


class Day:
    """One simulated day of one controller on one scenario."""

    def __init__(
        self,
        scenario: Scenario,
        network: NetworkModel,
        controller: Controller,
        settings: RunSettings,
        *,
        day: int,
        out_dir: Path | None,
        progress: ProgressFn | None = None,
        simulator: OpenSimulator = Simulation,
        monitor: MonitorConfig | None = None,
        right_of_way: Mapping[str, SignalRightOfWay] | None = None,
        keep_series: bool = True,
    ) -> None:
        self.scenario = scenario
        # the per-step time series run() returns (a training day's is not kept: it writes
        # no outputs)
        self.keep_series = keep_series
        self.network = network
        self.controller = controller
        self.settings = settings
        self.day = day
        self.out_dir = out_dir
        self.progress = progress
        self.simulator = simulator  # SUMO; a scripted in-memory one in unit tests
        self.result = DayResult(day=day)
        self.shields: dict[str, Shield] = {}
        self.monitor_config = monitor if monitor is not None else MonitorConfig()
        # SUMO's right-of-way data for the monitor: from the scenario's network file, or given
        # (a scripted simulation has no network file)
        self._right_of_way = right_of_way
        self.monitor = SignalMonitor({}, (), self.monitor_config)  # built when signals start
        # pedestrians cut off by what SUMO shows, for every controller (SUMO's programs too);
        # built when the day runs
        self.crossings: CrossingWatch | None = None
        self.cabinet: Cabinet | None = None  # faults, detector diagnostics, watchdog

    def sim_config(self) -> SimConfig:
        extra: list[Path] = list(self.scenario.additional_files)
        if isinstance(self.controller, PreparesProgram):  # depends on the network
            folder = self.out_dir or Path(tempfile.mkdtemp(prefix="crosslight-program-"))
            self.controller.prepare(self.network, folder)
        if isinstance(self.controller, RunsSumoProgram) and self.controller.program is not None:
            extra.extend(self.controller.program.additional)
        if self.out_dir is not None:
            extra.append(_noise_additional(self.out_dir, self.scenario))
            # per-intersection counts for the report's delay and level of service
            sc = self.scenario
            extra.append(write_detectors(self.out_dir, self.network, sc.begin_s, sc.end_s))
        return SimConfig(
            net_file=self.scenario.net_file,
            route_files=self.scenario.route_files,
            additional_files=tuple(extra),
            begin_s=self.scenario.begin_s,
            end_s=self.scenario.end_s,
            seed=self.scenario.demand.seed,
            out_dir=self.out_dir,
            backend=self.settings.backend,
            gui=self.settings.gui,
            gui_delay_ms=self.settings.gui_delay_ms,
            # only the measured day's window stays open at the end: training days go on
            gui_quit_on_end=self.settings.gui_quit_on_end or self.out_dir is None,
            time_to_teleport_s=self.settings.time_to_teleport_s,
            junction_taz=self.scenario.junction_taz,
        )

    def run(self) -> _Timeseries:
        """Simulate the day; returns its time series (empty unless ``keep_series``)."""
        ids = self.network.ids
        series = _Timeseries(ids, self.scenario.duration_s if self.keep_series else 0)
        with self.simulator(self.sim_config()) as sim:
            observer = Observer(sim, self.network)
            self._prepare_signals(sim)
            actions = dict.fromkeys(ids, -1)
            no_actions = [-1] * len(ids)
            last_state = {tls_id: s.start_state for tls_id, s in self.shields.items()}
            every = max(1, self.scenario.duration_s // 200)
            clock = wallclock.perf_counter
            result = self.result
            drives = self.controller.drives_signals
            keep = self.keep_series
            crossings = self.crossings = CrossingWatch(self.network)
            watch_crossings = crossings.active
            while not sim.is_done():
                t0 = clock()
                sim.step()
                t1 = clock()
                now = sim.time
                if drives:
                    snaps = observer.observe()
                    totals = observer.step_totals
                else:  # SUMO runs its programs: the time series needs only the totals
                    totals = observer.totals()
                veh, ped, crossing = totals.veh_queue, totals.ped_waiting, totals.ped_crossing
                t2 = clock()
                if drives:
                    actions = self._control(sim, now, snaps, last_state)
                t3 = clock()
                self._check_signals(sim, now)
                if watch_crossings:
                    crossings.step(self.monitor.shown, observer.persons_on_edges)
                t4 = clock()
                result.sumo_s += t1 - t0
                result.observe_s += t2 - t1
                result.control_s += t3 - t2
                result.monitor_s += t4 - t3
                veh_total, ped_total = sum(veh), sum(ped)
                if keep:
                    series.add_step(
                        now, veh, ped, crossing, [actions[i] for i in ids] if drives else no_actions
                    )
                self.result.steps += 1
                self.result.veh_queue_cum += veh_total
                self.result.ped_queue_cum += ped_total
                self.result.emergency_stops += sim.emergency_stops()
                if self.progress is not None and self.result.steps % every == 0:
                    self.progress(
                        StepProgress(
                            self.day,
                            self.settings.train_days,
                            now - self.scenario.begin_s,
                            self.scenario.duration_s,
                            sim.vehicle_count(),
                            veh_total,
                            ped_total,
                        )
                    )
        self.controller.end_day()
        if isinstance(self.controller, Learner):
            self.result.mean_reward = float(self.controller.mean_reward())
        return series

    # Hooks for step-by-step drivers (crosslight.env): the same set-up and control step as run().
    def start_signals(self, sim: SimulatorPort) -> None:
        """Build action sets and shields, reset the controller (or switch SUMO's programs)."""
        self._prepare_signals(sim)

    def control_step(
        self,
        sim: SimulatorPort,
        now: float,
        snaps: Mapping[str, IntersectionSnapshot],
        last_state: dict[str, str],
    ) -> dict[str, int]:
        """One step of proposals through the shields into SUMO, then the signal monitor."""
        actions = self._control(sim, now, snaps, last_state)
        self._check_signals(sim, now)
        return actions

    def shield_summary(self) -> dict[str, Any]:
        """The shield audit so far, as ``run.json`` stores it."""
        return _shield_summary(self)

    def _prepare_signals(self, sim: SimulatorPort) -> None:
        if self._right_of_way is not None:
            self.monitor = SignalMonitor(self._right_of_way, self.network.ids, self.monitor_config)
        else:
            self.monitor = SignalMonitor.for_network(
                self.scenario.net_file, self.network.ids, self.monitor_config
            )
        controller = self.controller
        if not controller.drives_signals:
            program = controller.program if isinstance(controller, RunsSumoProgram) else None
            if program is not None and program.program_id is not None:
                for tls_id in self.network.ids:
                    sim.set_program(tls_id, program.program_id)
            self.monitor.start(sim, sim.time)  # no shields to stop
            return
        from crosslight.control.actions import build_action_set
        from crosslight.control.shield import Shield
        from crosslight.faults.cabinet import Cabinet

        config = ShieldConfig(
            timing=self.settings.timing, max_ped_wait_s=self.settings.ped_max_wait_s
        )
        n_actions = self.settings.options.actions
        if isinstance(controller, ShapesShield):  # its own set size, push buttons, ...
            config = replace(config, **dict(controller.shield_options))
            n_actions = controller.n_actions or n_actions
        action_sets: dict[str, ActionSet] = {}
        for tls_id in self.network.ids:
            inter = self.network[tls_id]
            action_sets[tls_id] = build_action_set(inter, n_actions)
            shield = self.shields[tls_id] = Shield(inter, action_sets[tls_id], config)
            # before the first step: SUMO would otherwise show the network's program for one
            # step and the shield's start-up all-red would cut its greens without yellow
            sim.set_signal_state(tls_id, shield.start_state)
        self._latch_shields(self.monitor.start(sim, sim.time), sim.time)
        st = self.settings
        self.cabinet = Cabinet(
            self.network, self.controller, faults=st.faults, watchdog=st.watchdog,
            diagnostics=st.diagnostics_on, run_seed=st.seed, day=self.day,
            begin_s=self.scenario.begin_s,
        )  # fmt: skip
        self.cabinet.reset(action_sets, st.seed * 1000 + self.day)  # resets the controller

    def _control(
        self,
        sim: SimulatorPort,
        now: float,
        snaps: Mapping[str, IntersectionSnapshot],
        last_state: dict[str, str],
    ) -> dict[str, int]:
        # The controller and the shields see what the cabinet's detectors report (faults,
        # diagnostics); the metrics and the monitor keep the true snapshots.
        cabinet = self.cabinet
        seen = cabinet.observe(snaps) if cabinet is not None else snaps
        # each status worked out only if the controller reads it (Observation.deferred)
        deferred = Observation.deferred
        observations = {
            tls_id: deferred(seen[tls_id], shield, now) for tls_id, shield in self.shields.items()
        }
        decide = cabinet.decide if cabinet is not None else self.controller.decide
        proposals = decide(now, observations)
        actions: dict[str, int] = {}
        monitor = self.monitor
        for tls_id, shield in self.shields.items():
            state = shield.step(now, proposals.get(tls_id), seen[tls_id])
            actions[tls_id] = shield.action
            if monitor.latched(tls_id):
                continue  # the signal monitor drives a latched signal
            if last_state.get(tls_id) != state:
                sim.set_signal_state(tls_id, state)
                last_state[tls_id] = state
        return actions

    def _check_signals(self, sim: SimulatorPort, now: float) -> list[MonitorEvent]:
        """The signal monitor reads back what SUMO shows; a latch stops the shield too."""
        return self._latch_shields(self.monitor.step(sim, now), now)

    def _latch_shields(self, events: list[MonitorEvent], now: float) -> list[MonitorEvent]:
        for event in events:
            shield = self.shields.get(event.tls_id)
            if shield is not None:
                shield.latch(now)
        return events


def check_faults(settings: RunSettings, network: NetworkModel, controller: Controller) -> None:
    """Faults act on what crosslight drives: the run's fault plan must name intersections of
    the network and the controller must be one whose decisions pass through crosslight."""
    if settings.faults is None:
        return
    if not controller.drives_signals:
        raise ConfigError(
            f"faults need a controller crosslight drives; {settings.controller!r} runs SUMO's "
            "own programs (use e.g. max-pressure, actuated-4 or maql)"
        )
    settings.faults.check_intersections(network.ids)


def _safe(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9.+-]+", "-", text).strip("-") or "x"


def _scenario_label(scenario: str) -> str:
    """The readable part of a scenario in a run id: a path scenario by its file's stem (its
    folder stays out: run folders always live under --out)."""
    if is_net_file(scenario):
        name = Path(scenario).name
        stem = name[: -len(".gz")] if name.lower().endswith(".gz") else name
        return _safe(stem[: -len(".net.xml")])
    return _safe(scenario)


_CONTENT_KEYS: dict[str, str] = {}


def scenario_content_key(scenario: str) -> str:
    """The scenario family's :meth:`~ScenarioSource.content_key`. Cached per process, except
    for a network file given by path, which is hashed afresh (it may change between runs)."""
    if is_net_file(scenario):
        return get_source(scenario).content_key()
    if scenario not in _CONTENT_KEYS:
        _CONTENT_KEYS[scenario] = get_source(scenario).content_key()
    return _CONTENT_KEYS[scenario]


def _training_seed(seed: int, day: int) -> int:
    """Demand seed of training day ``day`` (0-based); the measured day uses ``seed`` itself."""
    return 1000 * (seed + 1) + day


def _day_shown(progress: ProgressFn | None, later_by: int) -> ProgressFn | None:
    """``progress`` of a run with one more day than its settings say (the counting day):
    each step's day ``later_by`` later, the days one more."""
    if progress is None:
        return None
    shown = progress

    def shifted(step: StepProgress) -> None:
        shown(replace(step, day=step.day + later_by, days=step.days + 1))

    return shifted


def count_design_flows(
    scenario: Scenario,
    network: NetworkModel,
    settings: RunSettings,
    progress: ProgressFn | None = None,
) -> dict[str, float]:
    """Every stop-line lane's design flow (veh/h) for a plan timed by counts
    (:class:`~crosslight.control.base.TimedByCounts`): the day simulated once under the
    network's own programs, its vehicles counted at every stop line
    (:mod:`crosslight.experiment.design_flows`)."""
    with tempfile.TemporaryDirectory(prefix="crosslight-counts-") as tmp:
        folder = Path(tmp)
        counters = write_detectors(
            folder, network, scenario.begin_s, scenario.end_s,
            period_s=COUNT_INTERVAL_S, persons=False,
        )  # fmt: skip
        counting = replace(scenario, additional_files=(*scenario.additional_files, counters))
        programs = make_controller("sumo-static", settings.options)
        quiet = replace(settings, gui=False)  # counted unseen: only the measured day is watched
        Day(counting, network, programs, quiet, day=settings.train_days, out_dir=None,
            progress=progress, keep_series=False).run()  # fmt: skip
        return design_flows(folder / DETECTORS_XML, network)


def _training_day(
    source: ScenarioSource,
    network: NetworkModel,
    controller: Controller,
    settings: RunSettings,
    day: int,
    progress: ProgressFn | None,
) -> DayResult:
    """Simulate training day ``day`` (0-based) on its own demand seed; no outputs written."""
    demand = DemandSpec(
        settings.ped_rate, _training_seed(settings.seed, day), settings.duration_s,
        settings.demand_scale,
    )  # fmt: skip
    scenario = source.materialise(demand)
    trainer = Day(scenario, network, controller, settings, day=day, out_dir=None,
                  progress=progress, keep_series=False)  # fmt: skip
    trainer.run()
    return trainer.result


def training_dir(out_root: Path, settings: RunSettings) -> Path:
    """Where a training run keeps its checkpoint, policy and learning curve."""
    return store.training_folder(out_root, settings.run_id)


def run_dir(out_root: Path, settings: RunSettings) -> Path:
    """Where a measured run's folder goes."""
    return store.run_folder(out_root, settings.run_id)


def job_damage(out_root: Path, settings: RunSettings) -> str:
    """Why a training or measured run cannot be resumed from disk ("" if it is finished and
    intact): see :func:`crosslight.experiment.store.check_run`."""
    if settings.role == "train":
        return store.check_training(training_dir(out_root, settings), settings.run_id)
    return store.check_run(run_dir(out_root, settings), settings.run_id)


def job_finished(out_root: Path, settings: RunSettings) -> bool:
    """A training run or a measured run already done and intact (resume skips it)."""
    return not job_damage(out_root, settings)


def _day_row(result: DayResult) -> dict[str, Any]:
    # wall times stay out: training.csv is a result and must not differ between runs
    timing = {"sumo_s", "observe_s", "control_s", "monitor_s"}
    return {k: v for k, v in asdict(result).items() if k not in timing}


def _write_training_csv(path: Path, rows: list[dict[str, Any]]) -> None:
    """One row per day, as ``pandas.DataFrame(rows).to_csv(path, index=False)`` writes it
    (a test compares the bytes), with the csv module where every row has the same columns
    of plain numbers: importing pandas for it cost a training run 0.2 s."""
    columns = list(rows[0]) if rows else []
    plain = (int, float, str)
    if not rows or any(
        list(row) != columns or not all(type(v) in plain for v in row.values()) for row in rows
    ):
        import pandas as pd  # ragged rows: pandas's own rules for the gaps

        pd.DataFrame(rows).to_csv(path, index=False)
        return
    float_columns = {c for c in columns if any(type(row[c]) is float for row in rows)}

    def cell(column: str, value: int | float | str) -> str | int | float:
        if column in float_columns and not isinstance(value, str):
            number = float(value)  # pandas writes a column holding a float as floats
            return "" if math.isnan(number) else repr(number)
        return value

    with path.open("w", newline="") as f:
        writer = csv.writer(f, lineterminator="\n")
        writer.writerow(columns)
        for row in rows:
            writer.writerow([cell(c, row[c]) for c in columns])


class _LearningController(Controller, Learner, Protocol):
    """A controller that learns: what :func:`train` drives."""


def _learner(settings: RunSettings) -> _LearningController:
    controller = make_controller(settings.controller, settings.options)
    if not isinstance(controller, Learner):
        raise ConfigError(f"controller {settings.controller!r} does not learn: nothing to train")
    return cast(_LearningController, controller)


def train(
    settings: RunSettings,
    out_root: Path,
    *,
    progress: ProgressFn | None = None,
    pool: TrainingPool | None = None,
) -> Path:
    """Train a learner for ``settings.train_days`` days on training demand seeds.

    Writes ``out_root/training/<run id>/``: ``checkpoint.npz`` and ``progress.json`` after
    every day, or every round of parallel days (atomically: a killed training resumes from
    its last finished one), ``policy_day<N>.npz`` (the tables after day N), ``policy.npz``
    and ``training.csv`` (one row per day) at the end, and ``train.json`` (settings,
    training budget in simulated, wall and CPU seconds, throughput, ``status: done``) last.

    With ``train_workers`` W > 1 the days are simulated in rounds of W at once
    (:func:`_training_rounds`), in W spawned processes
    (:class:`~crosslight.experiment.training_pool.ProcessPool`) or in ``pool`` when given
    (it must offer W processes). With one worker the days run here, one after another,
    unless a ``pool`` is given (then in rounds of one day: the same result, tested).
    """
    from crosslight.experiment.training_pool import ProcessPool, SerialPool

    started, cpu_started = wallclock.perf_counter(), wallclock.process_time()
    folder = training_dir(out_root, settings)
    folder.mkdir(parents=True, exist_ok=True)
    checkpoint, progress_file = folder / "checkpoint.npz", folder / "progress.json"
    first_day, rows = _saved_progress(progress_file, checkpoint)
    worker_cpu_s = 0.0
    if settings.train_workers == 1 and pool is None:
        source = get_source(settings.scenario)
        network = cached_network_model(source.network(), cache_root() / MODEL_CACHE)
        controller = _learner(settings)
        if first_day > 0:
            controller.load_policy(checkpoint)
            if isinstance(controller, CountsTrainingDays):  # ε of the day it resumes on
                controller.start_at_day(first_day)
        for day in range(first_day, settings.train_days):
            result = _training_day(source, network, controller, settings, day, progress)
            rows.append(_day_row(result))
            controller.save_policy(_day_policy(folder, day))
            controller.save_policy(checkpoint)
            store.atomic_write_json(progress_file, {"days_done": day + 1, "rows": rows})
        _write_frozen_policy(folder, settings, controller.save_policy)
    else:
        start = checkpoint.read_bytes() if first_day > 0 else None
        for done in _training_rounds(settings, first_day, start, progress, pool):
            rows.extend(done.rows)
            worker_cpu_s += done.cpu_s
            for path in (_day_policy(folder, done.last_day), checkpoint):
                with store.atomic_path(path) as tmp:
                    tmp.write_bytes(done.tables)
            store.atomic_write_json(progress_file, {"days_done": done.last_day + 1, "rows": rows})

        def final_tables(path: Path) -> None:
            path.write_bytes(checkpoint.read_bytes())

        _write_frozen_policy(folder, settings, final_tables)
    with store.atomic_path(folder / store.TRAINING_CSV) as tmp:
        _write_training_csv(tmp, rows)
    wall_s = wallclock.perf_counter() - started
    simulated_now = (settings.train_days - first_day) * settings.duration_s
    meta = {
        "run_id": settings.run_id,
        "scenario": settings.scenario,
        "controller": settings.controller,
        "ped_rate": settings.ped_rate.value,
        "seed": settings.seed,
        "train_days": settings.train_days,
        "train_workers": settings.train_workers,
        # where the days ran: here, spawned processes or the pool given (e.g. Ray tasks)
        "days_ran_in": (
            pool.kind
            if pool is not None
            else (ProcessPool.kind if settings.train_workers > 1 else SerialPool.kind)
        ),
        "simulated_s": settings.train_days * settings.duration_s,
        "resumed_at_day": first_day,
        # this call's days (a resumed training's earlier days took earlier wall time)
        "simulated_s_this_call": simulated_now,
        "wall_s": round(wall_s, 3),
        "cpu_s": round(wallclock.process_time() - cpu_started + worker_cpu_s, 3),
        "sim_s_per_wall_s": round(simulated_now / wall_s, 2) if wall_s > 0 else None,
        "settings": settings.describe(),
        "identity": settings.identity(),
        "versions": {"crosslight": __version__, "sumo": sumo_version()},
        "status": "done",
    }
    store.write_record(folder, meta, TRAIN_JSON)
    return folder


def _saved_progress(progress_file: Path, checkpoint: Path) -> tuple[int, list[dict[str, Any]]]:
    """Days done and their rows from a killed training's last checkpoint; (0, []) if there
    is none or it is damaged (start again)."""
    from crosslight.learn.policy import load_policy

    if not (checkpoint.is_file() and progress_file.is_file()):
        return 0, []
    try:
        saved = json.loads(progress_file.read_text(encoding="utf-8"))
        first_day, rows = int(saved["days_done"]), list(saved["rows"])
        load_policy(checkpoint)
    except (OSError, ValueError, KeyError, TypeError, ConfigError):
        return 0, []
    return first_day, rows


@dataclass(frozen=True)
class DayJob:
    """One day of a parallel-training round, as a worker process gets it (picklable)."""

    settings: RunSettings
    day: int  # 0-based training day: its demand seed and ε
    worker: int  # position in the round (worker 0 continues the shared random streams)
    start: bytes | None  # the round's shared tables (a policy file); None: empty tables


@dataclass(frozen=True)
class DayOutcome:
    """What a worker hands back: the day's training.csv row and end-of-day tables."""

    row: dict[str, Any]
    tables: bytes
    wall_s: float
    cpu_s: float
    process: str = ""  # "host/pid" of the process it ran in (see :func:`this_process`)


def this_process() -> str:
    """This process, as a day's outcome names where it ran: a day simulated in the
    training's own process is already in that process's CPU time."""
    return f"{socket.gethostname()}/{os.getpid()}"


def simulate_training_day(job: DayJob) -> DayOutcome:
    """Simulate one training day from the round's tables (the function pools map).

    Workers after the first get fresh random streams from (run seed, day, worker): all
    start from the same tables, and identical streams would explore alike."""
    from crosslight.experiment.training_pool import worker_progress
    from crosslight.learn.policy import policy_from_bytes, reseed_policy, write_policy

    started, cpu_started = wallclock.perf_counter(), wallclock.process_time()
    settings = job.settings
    source = get_source(settings.scenario)
    if settings.role == "run":  # as run() trains: on the user's demand (train() does not)
        source = with_user_demand(source, settings.user_demand)
    network = cached_network_model(source.network(), cache_root() / MODEL_CACHE)
    controller = _learner(settings)
    with tempfile.TemporaryDirectory(prefix="crosslight-day-") as tmp:
        if job.start is not None:
            start = policy_from_bytes(job.start)
            if job.worker > 0:
                start = reseed_policy(start, (settings.seed, job.day, job.worker))
            controller.load_policy(write_policy(Path(tmp) / "start.npz", start))
        if isinstance(controller, CountsTrainingDays):
            controller.start_at_day(job.day)
        result = _training_day(source, network, controller, settings, job.day, worker_progress())
        end = Path(tmp) / "end.npz"
        controller.save_policy(end)
        tables = end.read_bytes()
    return DayOutcome(
        _day_row(result), tables, wallclock.perf_counter() - started,
        wallclock.process_time() - cpu_started, this_process(),
    )  # fmt: skip


@dataclass(frozen=True)
class _Round:
    rows: list[dict[str, Any]]
    last_day: int
    tables: bytes  # merged, as a policy file
    cpu_s: float  # of the days simulated in other processes


def _training_rounds(
    settings: RunSettings,
    first_day: int,
    start: bytes | None,
    progress: ProgressFn | None,
    pool: TrainingPool | None,
) -> Iterator[_Round]:
    """Days ``first_day``… in rounds of ``train_workers``: every day of a round starts from
    the same tables (``start``, then the last round's merge), simulated at once, merged by
    :func:`~crosslight.learn.policy.merge_policies`. Day ``d`` keeps its demand seed and ε,
    so only the tables a day starts from differ from training day after day."""
    from crosslight.experiment.training_pool import ProcessPool
    from crosslight.learn.policy import merge_policies, policy_from_bytes, policy_to_bytes

    workers = settings.train_workers
    report = _RoundProgress(progress)
    own = ProcessPool(workers, progress=report) if pool is None else None
    with own if own is not None else contextlib.nullcontext():
        mapper: TrainingPool = own if own is not None else cast("TrainingPool", pool)
        for first in range(first_day, settings.train_days, workers):
            days = range(first, min(first + workers, settings.train_days))
            report.start_round(first)
            jobs = [DayJob(settings, day, w, start) for w, day in enumerate(days)]
            outcomes = mapper.map(simulate_training_day, jobs)
            shared: Policy | None = policy_from_bytes(start) if start is not None else None
            ends = [policy_from_bytes(o.tables) for o in outcomes]
            start = policy_to_bytes(merge_policies(shared, ends))
            here = this_process()
            elsewhere_cpu_s = sum(o.cpu_s for o in outcomes if o.process != here)
            yield _Round([o.row for o in outcomes], days[-1], start, elsewhere_cpu_s)


class _RoundProgress:
    """The workers' progress as one: the round's first day, and the simulated seconds of
    all its days so far (a display's share of the work done stays right)."""

    def __init__(self, progress: ProgressFn | None) -> None:
        self.progress = progress
        self.first_day = 0
        self._times: dict[int, float] = {}

    def start_round(self, first_day: int) -> None:
        self.first_day, self._times = first_day, {}

    def __call__(self, worker: int, step: Any) -> None:
        if self.progress is None or not isinstance(step, StepProgress):
            return
        self._times[worker] = step.sim_time_s
        self.progress(replace(step, day=self.first_day, sim_time_s=sum(self._times.values())))


def _day_policy(folder: Path, day: int) -> Path:
    return folder / f"policy_day{day}.npz"


def _write_frozen_policy(
    folder: Path, settings: RunSettings, write_last: Callable[[Path], None]
) -> None:
    """``policy.npz``: the tail average (learn/policy.py, :func:`average_policies`) of the
    tables saved after each of the last ``average_days`` days, or the last tables alone
    (``write_last``). Parallel training saves tables after each round only (after its last
    day): the average takes the rounds that end within the last ``average_days`` days."""
    from crosslight.learn.policy import average_policies, load_policy, write_policy

    k = min(settings.options.average_days, settings.train_days)
    days = [d for d in _snapshot_days(settings) if d >= settings.train_days - k]
    files = [_day_policy(folder, day) for day in days]
    if len(files) <= 1 or not all(f.is_file() for f in files):
        with store.atomic_path(folder / store.POLICY_NPZ) as tmp:
            write_last(tmp)
        return
    with store.atomic_path(folder / store.POLICY_NPZ) as tmp:
        write_policy(tmp, average_policies([load_policy(f) for f in files]))


def _snapshot_days(settings: RunSettings) -> list[int]:
    """The days after which a training saves its tables: every day, or each round's last."""
    workers, days = settings.train_workers, settings.train_days
    return [min(first + workers, days) - 1 for first in range(0, days, workers)]


def _timed_by_counts(name: str, controller: Controller) -> TimedByCounts | None:
    """The controller to give the day's counts to, if its entry says its plan is timed from
    them (the trait that also puts the counts in its run id and the counting day in its
    days); a :class:`ConfigError` before any work if it cannot take them."""
    if not counts_demand(name):
        return None
    if not isinstance(controller, TimedByCounts):
        raise ConfigError(
            f"controller {name!r} is registered with counts_demand but has no "
            "use_design_flows(flows_vph) to take the counts: add the method or register it "
            "without counts_demand"
        )
    return controller


def run(
    settings: RunSettings,
    out_root: Path,
    *,
    progress: ProgressFn | None = None,
    pool: TrainingPool | None = None,
) -> Path:
    """Run ``settings`` and write its folder under ``out_root/runs/``; return that folder.

    A training run (``role="train"``) goes to :func:`train` instead (with ``pool``, where its
    parallel days run: e.g. Ray tasks)."""
    if settings.role == "train":
        return train(settings, out_root, progress=progress, pool=pool)
    started = wallclock.perf_counter()
    source = with_user_demand(get_source(settings.scenario), settings.user_demand)
    network = cached_network_model(source.network(), cache_root() / MODEL_CACHE)
    controller = make_controller(settings.controller, settings.options)
    check_faults(settings, network, controller)
    timed = _timed_by_counts(settings.controller, controller)
    learner = controller if isinstance(controller, Learner) else None
    if settings.load_policy is not None:
        if learner is None:
            raise ConfigError(f"controller {settings.controller!r} has no policy to load")
        learner.load_policy(settings.load_policy)

    folder = run_dir(out_root, settings)
    partial = store.partial_run_folder(out_root, settings.run_id)
    shutil.rmtree(partial, ignore_errors=True)
    partial.mkdir(parents=True)

    try:
        if settings.train_workers > 1 and learner is not None:
            rows = _train_in_rounds(settings, learner, partial, progress)
        else:
            rows = [
                _day_row(_training_day(source, network, controller, settings, day, progress))
                for day in range(settings.train_days)
            ]

        demand = DemandSpec(
            settings.ped_rate, settings.seed, settings.duration_s, settings.demand_scale
        )
        scenario = source.materialise(demand)
        if timed is not None:  # fixed-4: a plan timed for the demand
            counted = count_design_flows(scenario, network, settings, _day_shown(progress, 0))
            timed.use_design_flows(counted)
            progress = _day_shown(progress, 1)  # the measured day comes after the counting day
        measured = Day(scenario, network, controller, settings, day=settings.train_days,
                       out_dir=partial, progress=progress)  # fmt: skip
        series = measured.run()
        rows.append(_day_row(measured.result))
        (partial / _TRAINED_NPZ).unlink(missing_ok=True)
        series.write_parquet(partial / store.TIMESERIES_PARQUET)

        if settings.save_policy is not None:
            if learner is None:
                raise ConfigError(f"controller {settings.controller!r} has no policy to save")
            learner.save_policy(settings.save_policy)
        if learner is not None:
            learner.save_policy(partial / store.POLICY_NPZ)
        if settings.train_days > 0 or learner is not None:
            _write_training_csv(partial / store.TRAINING_CSV, rows)

        veh_loaded, ped_loaded = count_departures(
            scenario.route_files, scenario.begin_s, scenario.end_s
        )
        meta = {
            "run_id": settings.run_id,
            "scenario": settings.scenario,
            "controller": settings.shown_as,
            "ped_rate": settings.ped_rate.value,
            "seed": settings.seed,
            "begin_s": scenario.begin_s,
            "clock_start_s": scenario.clock_start_s,
            "net_file": str(scenario.net_file),
            "duration_s": scenario.duration_s,
            "train_days": settings.train_days,
            "settings": settings.describe(),
            "identity": settings.identity(),
            "versions": {"crosslight": __version__, "sumo": sumo_version()},
            "wall_s": round(wallclock.perf_counter() - started, 3),
            "veh_loaded": veh_loaded,
            "ped_loaded": ped_loaded,
            "scenario_description": scenario.description,
            "attribution": scenario.attribution,
            "shield": _shield_summary(measured),
            "monitor": measured.monitor.summary(),
            "crossing_watch": measured.crossings.summary() if measured.crossings else {},
            "failsafe": measured.cabinet.failsafe_summary() if measured.cabinet else {},
            "faults": measured.cabinet.faults_summary() if measured.cabinet else None,
            "emergency_stops_steps": measured.result.emergency_stops,
            "timing_s": {
                "sumo_step": round(measured.result.sumo_s, 3),
                "observe": round(measured.result.observe_s, 3),
                "control": round(measured.result.control_s, 3),
                "monitor": round(measured.result.monitor_s, 3),
                "steps": measured.result.steps,
            },
            "status": "done",
        }
        if isinstance(controller, ReportsStats):  # learners: fallback share, state visits
            meta["controller_stats"] = controller.stats()
        store.write_record(partial, meta)  # last: with the digests of every file above
        if folder.exists():
            shutil.rmtree(folder)
        partial.replace(folder)  # a run folder exists only once complete: resume can trust it
    except BaseException:  # failed or interrupted: leave no half-written run behind
        shutil.rmtree(partial, ignore_errors=True)
        raise
    return folder


_TRAINED_NPZ = ".trained.npz"  # a run's parallel-trained tables until its measured day starts


def _train_in_rounds(
    settings: RunSettings, learner: Learner, partial: Path, progress: ProgressFn | None
) -> list[dict[str, Any]]:
    """A run's training days in rounds of parallel days (:func:`_training_rounds`); the
    learner then starts the measured day from the merged tables, with that day's ε."""
    start = settings.load_policy.read_bytes() if settings.load_policy is not None else None
    rows: list[dict[str, Any]] = []
    for done in _training_rounds(settings, 0, start, progress, None):
        rows.extend(done.rows)
        start = done.tables
    assert start is not None  # train_days > 0: at least one round
    trained = partial / _TRAINED_NPZ
    trained.write_bytes(start)
    learner.load_policy(trained)  # installed when the measured day resets the learner
    if isinstance(learner, CountsTrainingDays):
        learner.start_at_day(settings.train_days)
    return rows


def _shield_summary(day: Day) -> dict[str, Any]:
    """The shields' audits; ``violations`` are what each shield's self-check found in its own
    output, ``latched`` the intersections the signal monitor latched (``run.json`` →
    ``monitor`` has the events)."""
    latched = [tls for tls in day.network.ids if day.monitor.latched(tls)]
    if not day.shields:
        return {"overrides": 0, "violations": 0, "by_reason": {}, "by_intersection": {},
                "latched": latched}  # fmt: skip
    by_intersection: dict[str, Any] = {}
    by_reason: dict[str, int] = {}
    by_kind: dict[str, int] = {}
    for tls_id, shield in day.shields.items():
        audit = shield.audit.as_dict()
        by_intersection[tls_id] = audit
        for reason, count in audit["overrides"].items():
            by_reason[reason] = by_reason.get(reason, 0) + int(count)
        for kind, count in audit["violations"].items():
            by_kind[kind] = by_kind.get(kind, 0) + int(count)
    return {
        "overrides": sum(by_reason.values()),
        "violations": sum(by_kind.values()),
        "by_reason": by_reason,
        "violations_by_kind": by_kind,
        "latched": latched,
        "by_intersection": by_intersection,
    }

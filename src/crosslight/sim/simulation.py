"""Start, step and observe one SUMO simulation, in-process through libsumo by default.

libsumo is the default because it is the fastest path here (docs/benchmarks.md: per-lane
getters through libsumo cost ~1.4x raw SUMO time, through traci ~21x). traci is used for
``sumo-gui`` and when several simulations must live in one process; with traci the observation
calls use subscriptions, which win there (1.5-7x), while with libsumo plain getters win.
"""

from __future__ import annotations

import itertools
import os
import shutil
import sys
import tempfile
import weakref
from collections.abc import Sequence
from dataclasses import dataclass, field
from enum import StrEnum
from pathlib import Path
from types import ModuleType, TracebackType
from typing import Any, ClassVar

import numpy as np
import numpy.typing as npt

from crosslight.errors import ConfigError, CrosslightError, SumoNotFoundError
from crosslight.sim.sumo_home import sumo_binary, sumo_home

# SUMO's outputs of a measured day, in SimConfig.out_dir (the results store names them too)
TRIPINFO_XML = "tripinfo.xml"
STATISTICS_XML = "statistics.xml"
COLLISIONS_XML = "collisions.xml"

_labels = itertools.count()


class Backend(StrEnum):
    LIBSUMO = "libsumo"
    TRACI = "traci"


@dataclass(frozen=True)
class SimConfig:
    """Everything that decides one SUMO run (the same config and seed give the same run)."""

    net_file: Path
    route_files: tuple[Path, ...] = ()
    additional_files: tuple[Path, ...] = ()
    begin_s: int = 0
    end_s: int = 3600
    seed: int = 1
    step_length_s: float = 1.0
    out_dir: Path | None = None  # where tripinfo, statistics and collisions go
    backend: Backend = Backend.LIBSUMO
    gui: bool = False
    gui_delay_ms: float = 0.0  # sumo-gui --delay: pause between steps, so one can watch
    gui_quit_on_end: bool = False  # sumo-gui --quit-on-end: by default the window stays open
    time_to_teleport_s: int = 300
    junction_taz: bool = False  # --junction-taz: trips may start and end at junctions
    extra_args: tuple[str, ...] = field(default_factory=tuple)

    def command(self, out_as: Path | None = None) -> list[str]:
        """The SUMO command line for this run; ``out_as``: the path SUMO is given for
        ``out_dir`` and the files in it (an alias of it, see :func:`_colon_free_alias`)."""
        binary = sumo_binary("sumo-gui" if self.gui else "sumo")
        cmd = [
            str(binary),
            "--net-file", str(self.net_file),
            "--begin", str(self.begin_s),
            "--end", str(self.end_s),
            "--seed", str(self.seed),
            "--step-length", str(self.step_length_s),
            "--time-to-teleport", str(self.time_to_teleport_s),
            "--collision.action", "warn",
            "--no-step-log", "true",
            "--duration-log.disable", "true",
            "--no-warnings", "true",
        ]  # fmt: skip
        if self.route_files:
            cmd += ["--route-files", ",".join(str(p) for p in self.route_files)]
        if self.junction_taz:
            cmd += ["--junction-taz", "true"]
        if self.additional_files:
            told = [self._told(p, out_as) for p in self.additional_files]
            cmd += ["--additional-files", ",".join(str(p) for p in told)]
        if self.out_dir is not None:
            # Only a day whose outputs are kept pays for what they report: the emissions
            # device feeds tripinfo, the junction checks feed collisions.xml (a training
            # day writes neither; with ``--collision.action warn`` neither changes how
            # vehicles move, and the device is drawn from SUMO's own equipment RNG).
            out = out_as or self.out_dir
            cmd += [
                "--collision.check-junctions", "true",
                "--device.emissions.probability", "1",
                "--tripinfo-output", str(out / TRIPINFO_XML),
                "--tripinfo-output.write-unfinished", "true",
                "--statistic-output", str(out / STATISTICS_XML),
                "--collision-output", str(out / COLLISIONS_XML),
            ]  # fmt: skip
        if self.gui:
            cmd += [
                "--start", "true",
                "--delay", f"{self.gui_delay_ms:g}",
                "--quit-on-end", "true" if self.gui_quit_on_end else "false",
            ]  # fmt: skip
        return cmd + list(self.extra_args)

    def _told(self, path: Path, out_as: Path | None) -> Path:
        """``path`` as SUMO is given it: through ``out_as`` when it lies in ``out_dir`` (an
        additional file there names its output by a bare file name, which SUMO reads
        relative to the additional file)."""
        if out_as is None or self.out_dir is None or not path.is_relative_to(self.out_dir):
            return path
        return out_as / path.relative_to(self.out_dir)


def _colon_free_alias(out_dir: Path) -> Path:
    """A path to ``out_dir`` without ``:``, a symbolic link in a new temporary folder.

    SUMO reads an output path with a ``:`` after its first two characters as ``host:port``
    and writes to a socket (``FileHelpers::isSocket``): a results folder named like a
    scenario, ``results/resco:cologne8``, would fail to start. Input files are not read that
    way."""
    folder = Path(tempfile.mkdtemp(prefix="crosslight-sumo-"))
    if ":" in str(folder):
        shutil.rmtree(folder, ignore_errors=True)
        raise ConfigError(
            f"SUMO cannot write to {out_dir}: it reads a ':' in an output path as host:port, "
            f"and the temporary folder {folder.parent} has one too: give --out a folder "
            "without ':' (or set TMPDIR to one)"
        )
    link = folder / "out"
    link.symlink_to(out_dir.resolve(), target_is_directory=True)
    return link


def _load_backend(backend: Backend) -> ModuleType:
    sumo_home()  # sets SUMO_HOME for the bindings, or raises SumoNotFoundError
    try:
        if backend is Backend.LIBSUMO:
            import libsumo

            module: ModuleType = libsumo
        else:
            import traci

            module = traci
    except ImportError as exc:
        raise SumoNotFoundError(
            f"the SUMO Python binding {backend.value!r} is not installed ({exc}): "
            f"pip install '{backend.value}>=1.28,<1.29'"
        ) from None
    return module


class Simulation:
    """One running SUMO simulation with batched observation calls: the simulator port
    (:class:`crosslight.sim.port.SimulatorPort`) on SUMO.

    ``Simulation(config)`` makes the implementation of the config's backend:
    :class:`LibsumoSimulation` (in-process, plain compiled getters) or
    :class:`TraciSimulation` (socket, subscriptions; ``--gui`` implies it). Use as a context
    manager; :meth:`close` is idempotent and always writes SUMO's outputs.
    """

    # the simulation libsumo runs now, if any (one per process: _claim_libsumo)
    _libsumo_owner: ClassVar[weakref.ref[Simulation] | None] = None

    def __new__(cls, config: SimConfig) -> Simulation:
        made = cls
        if cls is Simulation:
            traci = config.gui or config.backend is Backend.TRACI
            made = TraciSimulation if traci else LibsumoSimulation
        return super().__new__(made)

    def __init__(self, config: SimConfig) -> None:
        if config.gui and config.backend is not Backend.TRACI:
            config = SimConfig(**{**config.__dict__, "backend": Backend.TRACI})
        if config.end_s <= config.begin_s:
            raise ConfigError(f"simulation end {config.end_s} must be after begin {config.begin_s}")
        self.config = config
        self._api: Any = None
        self._conn: Any = None
        self._out_alias: Path | None = None  # out_dir as SUMO is told it, if it has a ':'
        self._watched_lanes: tuple[str, ...] = ()
        self._watched_edges: tuple[str, ...] = ()
        self._lane_results: dict[str, dict[int, Any]] = {}
        self._edge_results: dict[str, dict[int, Any]] = {}

    # -- lifecycle ---------------------------------------------------------------------------
    def start(self) -> Simulation:
        if (
            self.config.gui
            and sys.platform.startswith("linux")
            and not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))
        ):
            raise ConfigError(
                "--gui needs a display and none is set (DISPLAY is empty): run without --gui, "
                "or under a virtual display (xvfb-run crosslight run --gui ...)"
            )
        api = _load_backend(self.config.backend)
        if self.config.backend is Backend.LIBSUMO:
            self._claim_libsumo()
        out_dir = self.config.out_dir
        if out_dir is not None:
            out_dir.mkdir(parents=True, exist_ok=True)
            if ":" in str(out_dir):
                self._out_alias = _colon_free_alias(out_dir)
        cmd = self.config.command(out_as=self._out_alias)
        try:
            if self.config.backend is Backend.TRACI:
                label = f"crosslight-{next(_labels)}"
                api.start(cmd, label=label)
                self._conn = api.getConnection(label)
            else:
                api.start(cmd)
                self._conn = api
        except Exception as exc:  # SUMO reports bad inputs as a generic exception
            self._drop_out_alias()
            raise CrosslightError(f"SUMO could not start: {_sumo_said(exc)}") from None
        self._api = api
        self._person_speed = self._getter("person", "getSpeed")
        self._person_next = self._getter("person", "getNextEdge")
        self._edge_persons = self._getter("edge", "getLastStepPersonIDs")
        self._tls_state = self._getter("trafficlight", "getRedYellowGreenState")
        return self

    def _claim_libsumo(self) -> None:
        """libsumo holds one simulation per process: starting a second one while another
        is open would silently take over the first (its next step would run in the second's
        simulation). That is refused; the same simulation started again is not."""
        held = Simulation._libsumo_owner
        owner = held() if held is not None else None
        if owner is not None and owner is not self and owner._conn is not None:
            raise ConfigError(
                "libsumo runs one simulation per process and another one is open here: "
                "close it first (env.close()), or give backend='traci' to keep several open"
            )
        Simulation._libsumo_owner = weakref.ref(self)

    def _getter(self, domain: str, name: str) -> Any:
        """libsumo's compiled function for ``domain.name`` (skipping its Python wrapper)."""
        raw = getattr(self._api, "_libsumo", None)
        fast = getattr(raw, f"{domain}_{name}", None) if raw is not None else None
        return fast if fast is not None else getattr(getattr(self.conn, domain), name)

    def close(self) -> None:
        if self._conn is not None:
            try:
                self._conn.close()
            finally:
                self._conn = None
                self._drop_out_alias()  # SUMO has written its outputs: the alias is done

    def _drop_out_alias(self) -> None:
        if self._out_alias is not None:
            shutil.rmtree(self._out_alias.parent, ignore_errors=True)  # the link, not its target
            self._out_alias = None

    def __enter__(self) -> Simulation:
        return self.start()

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()

    @property
    def conn(self) -> Any:
        if self._conn is None:
            raise CrosslightError("the simulation is not running: call start() first")
        return self._conn

    # -- time --------------------------------------------------------------------------------
    def step(self) -> None:
        try:
            self.conn.simulationStep()
        except Exception as exc:  # SUMO stops on what it cannot simulate (a bad stop, ...)
            raise _stopped(exc, None) from None  # traci's connection is closed by then

    @property
    def time(self) -> float:
        return float(self.conn.simulation.getTime())

    def is_done(self) -> bool:
        """True at the end time, or when nothing is left to simulate."""
        return self.time >= self.config.end_s or self.conn.simulation.getMinExpectedNumber() <= 0

    # -- observation -------------------------------------------------------------------------
    def watch(self, lanes: Sequence[str], edges: Sequence[str]) -> None:
        """Declare the lanes and (walking area / crossing) edges observed every step."""
        self._watched_lanes = tuple(dict.fromkeys(lanes))
        self._watched_edges = tuple(dict.fromkeys(edges))

    def lane_counts(self) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.int64]]:
        """(halting, vehicles) on every watched lane, in :meth:`watch` order, as arrays."""
        lanes = self._watched_lanes
        n = len(lanes)
        halting_map, vehicle_map = self.lane_halting(), self.lane_vehicles()
        halting = np.fromiter((halting_map.get(ln, 0) for ln in lanes), np.int64, n)
        vehicles = np.fromiter((vehicle_map.get(ln, 0) for ln in lanes), np.int64, n)
        return halting, vehicles

    def halting_sums(self, groups: Sequence[Sequence[str]]) -> list[int]:
        """Halting vehicles summed over each group of watched lanes."""
        halting = self.lane_halting()
        return [sum(halting.get(ln, 0) for ln in lanes) for lanes in groups]

    @property
    def watched_lanes(self) -> tuple[str, ...]:
        return self._watched_lanes

    def lane_halting(self) -> dict[str, int]:
        """Halting vehicles (speed < 0.1 m/s) on every watched lane."""
        get = self.conn.lane.getLastStepHaltingNumber
        return {ln: get(ln) for ln in self._watched_lanes}

    def lane_vehicles(self) -> dict[str, int]:
        """Vehicles on every watched lane."""
        get = self.conn.lane.getLastStepVehicleNumber
        return {ln: get(ln) for ln in self._watched_lanes}

    def edge_persons(self) -> dict[str, tuple[str, ...]]:
        """Person ids on every watched edge (walking areas and crossings)."""
        get = self._edge_persons
        return {e: tuple(get(e)) for e in self._watched_edges}

    def person_next_edge(self, person: str) -> str:
        return str(self._person_next(person))

    def person_speed(self, person: str) -> float:
        return float(self._person_speed(person))

    def person_position(self, person: str) -> tuple[float, float]:
        x, y = self.conn.person.getPosition(person)
        return float(x), float(y)

    # -- signals -----------------------------------------------------------------------------
    def signal_state(self, tls_id: str) -> str:
        return str(self._tls_state(tls_id))

    def set_signal_state(self, tls_id: str, state: str) -> None:
        self.conn.trafficlight.setRedYellowGreenState(tls_id, state)

    def set_program(self, tls_id: str, program_id: str) -> None:
        self.conn.trafficlight.setProgram(tls_id, program_id)

    def controlled_links(self, tls_id: str) -> list[list[tuple[str, str, str]]]:
        """SUMO's own view: per link index, the (from lane, to lane, via lane) it controls."""
        return [
            [(str(a), str(b), str(c)) for a, b, c in links]
            for links in self.conn.trafficlight.getControlledLinks(tls_id)
        ]

    def traffic_lights(self) -> tuple[str, ...]:
        return tuple(self.conn.trafficlight.getIDList())

    # -- counters ----------------------------------------------------------------------------
    def vehicle_count(self) -> int:
        return int(self.conn.vehicle.getIDCount())

    def person_count(self) -> int:
        return int(self.conn.person.getIDCount())

    def emergency_stops(self) -> int:
        """Vehicles that braked harder than their decel this step (a skipped yellow shows here)."""
        return int(self.conn.simulation.getEmergencyStoppingVehiclesNumber())

    def collisions(self) -> int:
        return int(self.conn.simulation.getCollidingVehiclesNumber())


class LibsumoSimulation(Simulation):
    """SUMO in this process through libsumo (the default: the fastest path here)."""

    def start(self) -> LibsumoSimulation:
        super().start()
        self._lane_halting = self._getter("lane", "getLastStepHaltingNumber")
        self._lane_vehicles = self._getter("lane", "getLastStepVehicleNumber")
        self._next_switch = self._getter("trafficlight", "getNextSwitch")
        self._get_time = self._getter("simulation", "getTime")
        self._min_expected = self._getter("simulation", "getMinExpectedNumber")
        self._emergency_stops = self._getter("simulation", "getEmergencyStoppingVehiclesNumber")
        self._watched_array = np.array(self._watched_lanes, dtype=object)  # see watch
        # tls id -> (state shown, when SUMO next runs its switch): see signal_state
        self._shown: dict[str, tuple[str, float]] = {}
        self._now = float(self._get_time())
        return self

    def step(self) -> None:
        try:
            self.conn.simulationStep()
        except Exception as exc:  # SUMO stops on what it cannot simulate (a bad stop, ...)
            raise _stopped(exc, self._now + self.config.step_length_s) from None
        self._now = float(self._get_time())

    def is_done(self) -> bool:
        if self._conn is None:
            return super().is_done()  # not running: the base class's error
        return self._now >= self.config.end_s or self._min_expected() <= 0

    def emergency_stops(self) -> int:
        if self._conn is None:
            return super().emergency_stops()  # not running: the base class's error
        return int(self._emergency_stops())

    @property
    def time(self) -> float:
        if self._conn is None:
            return super().time  # not running: the base class's error
        return self._now  # SUMO's clock moves only in step()

    def signal_state(self, tls_id: str) -> str:
        """The state SUMO shows, read back from SUMO when it can have changed since the last
        read: SUMO changes a signal's state only when its program's switch falls due
        (``getNextSwitch``: static, actuated and delay-based programs alike) or when a
        client sets a state or program, which here goes through this adapter and forgets
        the state read. Otherwise the read would repeat the last one (one getter per signal
        per step for the observer and again for the signal monitor)."""
        shown = self._shown.get(tls_id)
        if shown is not None and self._now < shown[1] - 1e-3:
            return shown[0]
        state = str(self._tls_state(tls_id))
        self._shown[tls_id] = (state, float(self._next_switch(tls_id)))
        return state

    def set_signal_state(self, tls_id: str, state: str) -> None:
        self._shown.pop(tls_id, None)
        super().set_signal_state(tls_id, state)

    def set_program(self, tls_id: str, program_id: str) -> None:
        self._shown.pop(tls_id, None)
        super().set_program(tls_id, program_id)

    def lane_counts(self) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.int64]]:
        """(halting, vehicles) on every watched lane, in :meth:`watch` order, as arrays.

        Calls the compiled getters directly: the Python wrappers around them cost as much as
        the calls themselves at 200+ lanes per step. The halting count is asked only of a
        lane with a vehicle on it: SUMO counts a lane's halting vehicles among the vehicles
        its vehicle count counts (both walk the lane's own vehicles), so an empty lane has
        none, and about four lane-steps in five are empty on the RESCO maps (a test reads
        both counts of every lane against the getters on a real run).
        """
        lanes = self._watched_lanes
        vehicles = np.fromiter(map(self._lane_vehicles, lanes), np.int64, len(lanes))
        where = np.flatnonzero(vehicles)  # the lanes with a vehicle on them
        halting = np.zeros(len(lanes), dtype=np.int64)
        occupied = self._watched_array[where]
        halting[where] = np.fromiter(map(self._lane_halting, occupied), np.int64, len(where))
        return halting, vehicles

    def watch(self, lanes: Sequence[str], edges: Sequence[str]) -> None:
        super().watch(lanes, edges)
        self._watched_array = np.array(self._watched_lanes, dtype=object)  # for lane_counts

    def halting_sums(self, groups: Sequence[Sequence[str]]) -> list[int]:
        """Halting vehicles summed over each group of lanes, one compiled getter per lane
        and group: cheaper than an array of every watched lane summed with numpy."""
        get = self._lane_halting
        return [sum(map(get, lanes)) for lanes in groups]

    def edge_persons(self) -> dict[str, tuple[str, ...]]:
        """Person ids on every watched edge (libsumo's getter already returns tuples)."""
        edges = self._watched_edges
        return dict(zip(edges, map(self._edge_persons, edges), strict=True))


def _sumo_said(exc: Exception) -> str:
    """The first line of what SUMO reported (its exceptions carry SUMO's own message)."""
    message = str(exc).strip().splitlines()
    return message[0] if message else type(exc).__name__


def _stopped(exc: Exception, time: float | None) -> CrosslightError:
    """SUMO's error in a step as one line: what SUMO said, when (``None``: not known), and
    where to look. SUMO reads vehicles, stops and routes as they come due, so a demand
    file's error can stop a run that started well."""
    when = f" at t = {time:g} s" if time is not None else ""
    return CrosslightError(
        f"SUMO stopped the simulation{when}: {_sumo_said(exc)} (check the route and "
        "additional files for what SUMO names)"
    )


class TraciSimulation(Simulation):
    """SUMO as a separate process through the traci socket (sumo-gui; several simulations
    in one process). Observations use subscriptions, which win over getters here."""

    def step(self) -> None:
        super().step()
        self._lane_results = self.conn.lane.getAllSubscriptionResults()
        self._edge_results = self.conn.edge.getAllSubscriptionResults()

    def watch(self, lanes: Sequence[str], edges: Sequence[str]) -> None:
        super().watch(lanes, edges)
        from traci import constants as tc

        for lane in self._watched_lanes:
            self.conn.lane.subscribe(
                lane, [tc.LAST_STEP_VEHICLE_HALTING_NUMBER, tc.LAST_STEP_VEHICLE_NUMBER]
            )
        for edge in self._watched_edges:
            self.conn.edge.subscribe(edge, [tc.LAST_STEP_PERSON_ID_LIST])

    def lane_halting(self) -> dict[str, int]:
        from traci import constants as tc

        key = tc.LAST_STEP_VEHICLE_HALTING_NUMBER
        return {ln: int(r.get(key, 0)) for ln, r in self._lane_results.items()}

    def lane_vehicles(self) -> dict[str, int]:
        from traci import constants as tc

        key = tc.LAST_STEP_VEHICLE_NUMBER
        return {ln: int(r.get(key, 0)) for ln, r in self._lane_results.items()}

    def edge_persons(self) -> dict[str, tuple[str, ...]]:
        from traci import constants as tc

        key = tc.LAST_STEP_PERSON_ID_LIST
        return {e: tuple(r.get(key, ())) for e, r in self._edge_results.items()}

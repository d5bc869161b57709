"""The built-in ``grid`` scenario: generated at run time by netgenerate, nothing downloaded.

``grid`` is the 3x3 grid; ``grid:ROWSxCOLS`` (e.g. ``grid:15x15``) is the same design at
another size, its demand scaled so that each intersection sees about the 3x3 grid's
(:func:`grid_demand_scales`).

A grid of four-way signalised intersections, two through lanes plus a left-turn lane on every
approach, sidewalks and signalised crosswalks on every leg, 50 km/h. Signal timings follow
docs/safety.md: yellow by the ITE formula at 50 km/h (1 + 13.9/6.1 = 3.3 s, rounded up to 4 s),
all-red (W + 6.1)/v ≈ 2 s, WALK 7 s, pedestrian clearance 16 m / 1.07 m/s = 15 s.
"""

from __future__ import annotations

import math
import os
import re
import string
from dataclasses import asdict, dataclass
from pathlib import Path

from crosslight.errors import ConfigError, ScenarioError
from crosslight.model.traffic_engineering import MIN_WALK_S, ite_yellow_s
from crosslight.scenarios.base import DemandSpec, Scenario, cache_root, params_key
from crosslight.scenarios.demand import PEMS_I280, DemandWindow, slice_rates, write_demand
from crosslight.sim.sumo_home import run_tool


@dataclass(frozen=True)
class GridParams:
    """Shape and demand level of the generated grid."""

    rows: int = 3
    cols: int = 3
    block_m: float = 250.0
    attach_m: float = 200.0  # border roads, so corner intersections are four-way too
    through_lanes: int = 2
    left_lane_m: float = 80.0
    speed_mps: float = 13.89
    # Corner radius. netconvert's 4 m default leaves 0.3 m between a right turner's waiting
    # point (before the crosswalk it turns into) and the crosswalk it has just crossed, so a
    # car of 5 m waiting for pedestrians stands on the near crosswalk and people walk through
    # it after SUMO's 10 s crossing jam time (0-3 "collisions" per 900 s at 1:1 under every
    # controller). At 8 m the waiting car is clear of it (docs/results.md, "Collisions").
    junction_radius_m: float = 8.0
    # Busiest hour of the window, whole 3x3 network; other sizes scale it (grid_demand_scales)
    peak_veh_per_hour: float = 2400.0
    window_start_s: int = 7 * 3600  # the morning peak, 07:00

    def __post_init__(self) -> None:
        if not (2 <= self.rows <= 26 and 2 <= self.cols <= 26):
            raise ConfigError("grid rows and columns must be between 2 and 26")

    @property
    def signals(self) -> int:
        return self.rows * self.cols

    @property
    def boundary_entries(self) -> int:
        """Roads entering the grid from outside: one per border intersection side."""
        return 2 * (self.rows + self.cols)

    @property
    def tls_ids(self) -> tuple[str, ...]:
        letters = string.ascii_uppercase
        return tuple(f"{letters[c]}{r}" for c in range(self.cols) for r in range(self.rows))


# The 3x3 grid is the reference every other size keeps per intersection.
REFERENCE = GridParams()
GRID_SIZE = re.compile(r"grid:(\d{1,2})x(\d{1,2})")


# Vehicles grow a little faster than the border: measured (docs/benchmarks.md, "Scale"), a
# randomTrips trip crosses 3.45 signals on 3x3 but 12.4 (not 17) on 15x15, as more trips start
# or end inside a bigger grid; the exponent keeps each signal's vehicles within a few percent.
VEHICLE_EXPONENT = 1.2


def grid_demand_scales(params: GridParams) -> tuple[float, float]:
    """(vehicle, pedestrian) multipliers of the 3x3 grid's network-wide demand for ``params``.

    Vehicles scale with the roads entering the grid (12 on the 3x3 grid), raised to
    :data:`VEHICLE_EXPONENT`: randomTrips starts and ends most trips on the border (fringe
    factor 10) and a trip crosses the grid, so the vehicles passing each intersection stay
    about the same while entries grow with the perimeter and intersections with the area.
    Pedestrians walk 150-900 m whatever the size, so they scale with the intersections (the
    crosswalks): each crosswalk keeps its rate. Both are exactly 1 on the 3x3 grid.
    """
    vehicles = (params.boundary_entries / REFERENCE.boundary_entries) ** VEHICLE_EXPONENT
    pedestrians = params.signals / REFERENCE.signals
    return vehicles, pedestrians


def parse_grid_size(name: str) -> GridParams:
    """``grid:5x5`` → the 5x5 grid's parameters, or one :class:`ScenarioError` naming the fix."""
    match = GRID_SIZE.fullmatch(name)
    if match is None:
        raise ScenarioError(
            f"unknown grid size {name!r}: write grid:ROWSxCOLS with whole numbers, "
            "e.g. grid:5x5 (or grid for the 3x3 grid)"
        )
    rows, cols = int(match[1]), int(match[2])
    try:
        return GridParams(rows=rows, cols=cols)
    except ConfigError:
        raise ScenarioError(
            f"grid size {name!r}: rows and columns must be between 2 and 26, e.g. grid:15x15"
        ) from None


class GridSource:
    """The ``grid`` scenario family (one network, demand per pedestrian rate and seed)."""

    attribution = ""  # generated: no map data

    def __init__(self, params: GridParams | None = None) -> None:
        self.params = params or GridParams()
        p = self.params
        size = f"{p.rows}x{p.cols}"
        self.name = "grid" if (p.rows, p.cols) == (3, 3) else f"grid:{size}"
        self.network_description = (
            f"generated {size} grid of four-way signalised intersections, 2 through + 1 "
            "left-turn lane per approach, sidewalks and signalised crosswalks on every leg, "
            "50 km/h"
        )
        self.description = (
            f"{self.network_description}; PeMS I-280 morning-peak profile from 07:00"
            + ("" if self.name == "grid" else "; the 3x3 grid's demand per intersection")
        )
        self.folder = cache_root() / "grid" / params_key(asdict(self.params))

    def content_key(self) -> str:
        # netgenerate's inputs, and for other sizes than 3x3 the demand's scaling too (the
        # 3x3 grid's key is the one it always had)
        return params_key({"grid": asdict(self.params), **self._scaling()})

    def _scaling(self) -> dict[str, object]:
        vehicles, pedestrians = grid_demand_scales(self.params)
        if (vehicles, pedestrians) == (1.0, 1.0):
            return {}
        return {"demand_scales": {"vehicles": vehicles, "pedestrians": pedestrians}}

    def _demand_folder(self, demand: DemandSpec) -> Path:
        scaling = self._scaling()
        suffix = f"-g{params_key(scaling)[:8]}" if scaling else ""
        return self.folder / "demand" / f"{demand.key()}{suffix}"

    def network(self) -> Path:
        net = self.folder / "grid.net.xml"
        if net.exists():
            return net
        self.folder.mkdir(parents=True, exist_ok=True)
        p = self.params
        tmp = net.with_suffix(f".{os.getpid()}.tmp.xml")  # private: parallel builders
        run_tool(
            "netgenerate",
            [
                "--grid", "--grid.x-number", str(p.cols), "--grid.y-number", str(p.rows),
                "--grid.length", str(p.block_m), "--grid.attach-length", str(p.attach_m),
                "--default.lanenumber", str(p.through_lanes),
                "--turn-lanes", "1", "--turn-lanes.length", str(p.left_lane_m),
                "--default.speed", str(p.speed_mps),
                "--default.junctions.radius", str(p.junction_radius_m),
                "--tls.set", ",".join(p.tls_ids), "--tls.layout", "opposites",
                "--sidewalks.guess", "--crossings.guess", "--no-turnarounds", "true",
                "--tls.yellow.time", str(math.ceil(ite_yellow_s(p.speed_mps) - 1e-9)),
                # all-red and clearance for the grid's 16 m crossings (module docstring)
                "--tls.allred.time", "2",
                "--tls.crossing-min.time", str(int(MIN_WALK_S)),
                "--tls.crossing-clearance.time", "15",
                "--seed", "1", "--no-warnings", "true",
                "-o", str(tmp),
            ],
            cwd=self.folder,
            what="building the grid network",
        )  # fmt: skip
        tmp.replace(net)  # atomic: parallel runs never see half a network
        return net

    def materialise(self, demand: DemandSpec) -> Scenario:
        net = self.network()
        window = DemandWindow(self.params.window_start_s, demand.duration_s)
        vehicles, pedestrians = grid_demand_scales(self.params)
        peak = self.params.peak_veh_per_hour * demand.scale * vehicles
        rates = slice_rates(PEMS_I280, window, peak)
        files = write_demand(
            net, self._demand_folder(demand), rates, demand.duration_s, demand.seed,
            demand.ped_rate.ratio * pedestrians / vehicles,
        )  # fmt: skip
        return Scenario(
            name=self.name,
            net_file=net,
            route_files=files,
            begin_s=0,
            duration_s=demand.duration_s,
            demand=demand,
            description=self.description,
            clock_start_s=self.params.window_start_s,
        )

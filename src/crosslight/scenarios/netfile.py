"""A user's own ``.net.xml`` as a scenario: random demand from the built-in hourly profile."""

from __future__ import annotations

from pathlib import Path

from crosslight.errors import NetworkError
from crosslight.scenarios.base import DemandSpec, Scenario, cache_root, files_key, params_key
from crosslight.scenarios.demand import PEMS_I280, DemandWindow, slice_rates, write_demand

VEH_PER_HOUR_PER_SIGNAL = 250.0  # rule of thumb: real queues without gridlock on city grids


class NetFileSource:
    """Any SUMO network file; demand by randomTrips, scaled by the PeMS I-280 profile."""

    def __init__(self, net_file: Path) -> None:
        self.net_file = Path(net_file).resolve()
        self.name = str(net_file)
        self.description = f"network file {self.net_file.name} with random demand"
        self.attribution = ""  # the user's own network: its licence is theirs to state

    @property
    def folder(self) -> Path:
        """Demand cache of this network: keyed by its path and its bytes (a different network
        at the same path gets its own demand)."""
        key = params_key({"net": str(self.net_file), "bytes": self.content_key()})
        return cache_root() / "netfile" / key

    def network(self) -> Path:
        if not self.net_file.is_file():
            raise NetworkError(
                f"network file {self.net_file} not found: check the path (a SUMO .net.xml)"
            )
        return self.net_file

    def content_key(self) -> str:
        return files_key(self.network())

    def materialise(self, demand: DemandSpec) -> Scenario:
        from crosslight.model.build import build_network_model

        net = self.network()
        model = build_network_model(net)  # validates: a readable net with traffic lights
        peak = VEH_PER_HOUR_PER_SIGNAL * len(model) * demand.scale
        rates = slice_rates(PEMS_I280, DemandWindow(7 * 3600, demand.duration_s), peak)
        routes = write_demand(
            net, self.folder / demand.key(), rates, demand.duration_s, demand.seed,
            demand.ped_rate.ratio,
        )  # fmt: skip
        return Scenario(
            name=self.name,
            net_file=net,
            route_files=routes,
            duration_s=demand.duration_s,
            demand=demand,
            description=self.description,
            clock_start_s=7 * 3600,
        )

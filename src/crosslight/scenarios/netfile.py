"""A user's own ``.net.xml`` as a scenario: random demand from the built-in hourly profile."""

from __future__ import annotations

import gzip
import os
import shutil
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
        self.network_description = f"network file {self.net_file.name}"
        self.description = f"{self.network_description} with random demand"
        self.attribution = ""  # the user's own network: its licence is theirs to state

    @property
    def folder(self) -> Path:
        """Demand cache of this network: keyed by its path and its bytes (a different network
        at the same path gets its own demand)."""
        key = params_key({"net": str(self.net_file), "bytes": self.content_key()})
        return cache_root() / "netfile" / key

    def _given(self) -> Path:
        if not self.net_file.is_file():
            raise NetworkError(
                f"network file {self.net_file} not found: check the path (a SUMO .net.xml)"
            )
        return self.net_file

    def network(self) -> Path:
        """The network file; a compressed one (``.gz``) as a plain copy in the cache, keyed by
        its bytes (every reader of a network then reads it as it reads any other)."""
        if not self._given().name.lower().endswith(".gz"):
            return self.net_file
        plain = self.folder / "network.net.xml"
        if not plain.is_file():
            self.folder.mkdir(parents=True, exist_ok=True)
            tmp = plain.with_name(f"{plain.name}.{os.getpid()}.tmp")  # private: parallel runs
            try:
                with gzip.open(self.net_file, "rb") as src, tmp.open("wb") as dst:
                    shutil.copyfileobj(src, dst)
            except (OSError, EOFError) as exc:  # gzip.BadGzipFile is an OSError
                tmp.unlink(missing_ok=True)
                raise NetworkError(
                    f"network file {self.net_file} could not be decompressed ({exc}): "
                    "give a gzip-compressed .net.xml.gz or the plain .net.xml"
                ) from None
            tmp.replace(plain)
        return plain

    def has_crossings(self) -> bool:
        """Whether the network has a pedestrian crossing (an edge of function "crossing")."""
        marker, tail = b'function="crossing"', b""
        with self.network().open("rb") as handle:
            while chunk := handle.read(1 << 20):
                if marker in tail + chunk:
                    return True
                tail = chunk[-len(marker) :]
        return False

    def content_key(self) -> str:
        return files_key(self._given())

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
